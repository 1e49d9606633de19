//! The rig and its poses: fat pads, handles, the two cages and, per handle, the
//! sparse coordinates a pose needs (Colas et al., "Fat Pad Cages"; docs/design.md,
//! "Deformation with several handles").
//!
//! A pose is a pure function of the handle offsets δ_h (offsets of the handles'
//! cage vertices, metres, model space):
//!
//! ```text
//! V'(v) = V0(v) + Σ_h W_h(v) · Δ_h(v)
//! Δ_h(v) = φ_h(v)·δ_h + Σ_{j ∋ h} ψ_j(v)·(s'_j n'_j − n_j)
//! ```
//!
//! where Δ_h is the Green-coordinate displacement caused by moving cage vertex h
//! alone. It equals the paper's `V' = V + (V_gc − V)·W_h` for a single handle,
//! moves only pad vertices, is exactly the rest mesh when every δ is 0, and does
//! not depend on the order in which handles were moved. Handles are summed in rig
//! order, so a pose gives bit-identical vertices however it was built.

use std::collections::{BTreeMap, HashMap};

use glam::{DMat3, DVec3};

use crate::attenuation::{attenuation_with, movable_ramp, AttenuationError, Falloff, PadRegion, PadSurface};
use crate::cage::{
    build_cage, smoothed_normals, smoothed_normals_at, BuiltCage, CageError, CageHandle, CageParams,
    CageRegion, OffsetRule,
};
use crate::green::{Cage, CoordinateTable, DeformedCage, GreenError};
use crate::mesh::{MeshError, Topology, TriMesh};

/// Why a rig cannot be built or posed.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The face mesh is unusable.
    #[error("face mesh: {0}")]
    Mesh(#[from] MeshError),
    /// A pad's weights failed.
    #[error("pad `{pad}`: {source}")]
    Attenuation {
        /// Pad name.
        pad: String,
        /// Cause.
        source: AttenuationError,
    },
    /// A cage could not be built.
    #[error("{cage} cage: {source}")]
    Cage {
        /// Cage name.
        cage: &'static str,
        /// Cause.
        source: CageError,
    },
    /// Green coordinates failed.
    #[error("green coordinates: {0}")]
    Green(#[from] GreenError),
    /// The specification is inconsistent.
    #[error("rig specification: {0}")]
    Spec(String),
    /// A pose names a handle the rig does not have.
    #[error("pose: no handle named `{0}`")]
    UnknownHandle(String),
    /// A pose offset or a target is NaN or infinite.
    #[error("pose: offset of `{0}` is not finite")]
    NonFiniteOffset(String),
    /// Parts given to [`GcBaseline::from_parts`] that do not fit the rig or each other.
    #[error("plain GC baseline: {0}")]
    Baseline(String),
}

/// A fat pad as the bake takes it: face vertices, cage, movable border, handles.
#[derive(Clone, Debug, PartialEq)]
pub struct PadSpec {
    /// Name, e.g. `upperLip.L`.
    pub name: String,
    /// The cage its handles belong to.
    pub cage: CageRegion,
    /// Face (welded) vertices.
    pub vertices: Vec<u32>,
    /// Border vertices on an opening (lips, eyelids, nostril rims): they move with the handle.
    pub movable_border: Vec<u32>,
    /// Handles of the pad.
    pub handles: Vec<HandleSpec>,
}

/// A handle as the bake takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct HandleSpec {
    /// Unique name.
    pub name: String,
    /// Face (welded) vertex: the handle's point on the skin.
    pub vertex: u32,
    /// Name of the mirror twin (itself for a midline handle).
    pub twin: Option<String>,
}

/// Bake settings.
#[derive(Clone, Debug)]
pub struct BakeParams {
    /// Cage construction distances.
    pub cage: CageParams,
    /// Radius of the normal smoothing used on opening borders and for handle normals, metres.
    /// docs/design.md: hole-border vertex normals are useless; ~1.5 cm works.
    pub normal_radius: f64,
    /// Border edges over which the movable-border scalar ramps from 1 to 0.
    pub movable_ramp_edges: usize,
    /// The weights' fall-off from handle to pad border. Default [`Falloff::Quadratic`],
    /// the paper's equation 1.
    pub falloff: Falloff,
}

impl Default for BakeParams {
    fn default() -> Self {
        Self {
            cage: CageParams::default(),
            normal_radius: 0.015,
            movable_ramp_edges: 3,
            falloff: Falloff::Quadratic,
        }
    }
}

/// A baked pad.
#[derive(Clone, Debug, PartialEq)]
pub struct Pad {
    /// Name.
    pub name: String,
    /// Index into [`Rig::cages`].
    pub cage: u32,
    /// Face vertices.
    pub vertices: Vec<u32>,
    /// Movable-border scalar m of border vertices (vertex, m), m in (0, 1].
    pub movable: Vec<(u32, f64)>,
}

/// A baked handle.
#[derive(Clone, Debug, PartialEq)]
pub struct Handle {
    /// Unique name.
    pub name: String,
    /// Face vertex of its point on the skin.
    pub vertex: u32,
    /// Index of its mirror twin in [`Rig::handles`] (itself on the midline).
    pub twin: Option<u32>,
    /// Index into [`Rig::pads`].
    pub pad: u32,
    /// Index into [`Rig::cages`].
    pub cage: u32,
    /// Its vertex in that cage.
    pub cage_vertex: u32,
    /// φ_h at its own skin vertex: how much of a cage move the skin point follows.
    /// Small or negative values make direct manipulation hard (docs/design.md, "The pose rule").
    pub skin_factor: f64,
}

/// A baked cage: the rest geometry plus fixed flags.
#[derive(Clone, Debug)]
pub struct RigCage {
    /// `"upper"` or `"lower"` (or `"gc"` for the baseline).
    pub name: String,
    /// The rest cage (vertices, triangles, normals).
    pub cage: Cage,
    /// Rim and back vertices never move.
    pub fixed: Vec<bool>,
}

/// Per handle, the sparse coordinates of the vertices of its pad.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HandleCoordinates {
    /// Face vertices (those of the handle's pad with a non-zero weight).
    pub vertices: Vec<u32>,
    /// Attenuation weight W_h of each.
    pub weights: Vec<f64>,
    /// φ of the handle's cage vertex at each.
    pub phi: Vec<f64>,
    /// Cage faces around the handle's cage vertex.
    pub faces: Vec<u32>,
    /// ψ of those faces at each vertex, row-major (`vertices.len() × faces.len()`).
    pub psi: Vec<f64>,
}

/// The whole rig of a face.
#[derive(Clone, Debug)]
pub struct Rig {
    /// Rest positions of the face (welded vertices).
    pub rest: Vec<DVec3>,
    /// Triangles of the face (welded vertices).
    pub triangles: Vec<[u32; 3]>,
    /// Pads.
    pub pads: Vec<Pad>,
    /// Handles.
    pub handles: Vec<Handle>,
    /// Cages: upper (0) and lower (1).
    pub cages: Vec<RigCage>,
    /// Per handle, in the order of `handles`.
    pub coordinates: Vec<HandleCoordinates>,
}

/// A pose: offsets of handle cage vertices by handle name, metres, model space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pose {
    /// Offset per handle; missing handles are at rest.
    pub offsets: BTreeMap<String, DVec3>,
}

/// Stages reported by [`bake`]'s progress callback.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BakeStage {
    /// Building the cages.
    Cages,
    /// Attenuation weights (geodesics), one step per handle.
    Weights,
    /// Green coordinates, one step per cage.
    Coordinates,
}

/// Which offset rule a pad's handles use: nose handles move in depth only (paper,
/// "Cage Construction"); handles of pads with an opening use the smoothed normal.
fn offset_rule(pad_name: &str) -> OffsetRule {
    let lower = pad_name.to_ascii_lowercase();
    if lower.contains("nose") || lower.contains("nasal") || lower.contains("nostril") {
        OffsetRule::DepthOnly
    } else {
        OffsetRule::Normal
    }
}

/// Bakes the rig of `face` from its pad specification (paper sections "Fat Pads" and
/// "Cage Construction"): cages from the handles, attenuation weights from exact
/// geodesics, and the sparse Green coordinates of every handle over its pad.
pub fn bake(
    face: &TriMesh,
    spec: &[PadSpec],
    params: &BakeParams,
    progress: &mut dyn FnMut(BakeStage, usize, usize),
) -> Result<Rig, RigError> {
    face.validate()?;
    let n = face.positions.len();
    // Smoothed normals are needed at the handles only (cages and cutting planes).
    let mut at: Vec<u32> =
        spec.iter().flat_map(|p| p.handles.iter().map(|h| h.vertex)).filter(|&v| (v as usize) < n).collect();
    at.sort_unstable();
    at.dedup();
    let normals: HashMap<u32, DVec3> =
        at.iter().copied().zip(smoothed_normals_at(face, params.normal_radius, &at)).collect();

    // Handles, in template order, with their pads.
    let mut handles: Vec<Handle> = Vec::new();
    let mut by_name: HashMap<String, u32> = HashMap::new();
    let mut pads = Vec::with_capacity(spec.len());
    for (pi, p) in spec.iter().enumerate() {
        if let Some(&v) = p.vertices.iter().find(|&&v| v as usize >= n) {
            return Err(MeshError::NoSuchVertex { vertex: v, vertex_count: n }.into());
        }
        for h in &p.handles {
            if h.vertex as usize >= n {
                return Err(MeshError::NoSuchVertex { vertex: h.vertex, vertex_count: n }.into());
            }
            if by_name.insert(h.name.clone(), handles.len() as u32).is_some() {
                return Err(RigError::Spec(format!("handle name `{}` is used twice", h.name)));
            }
            handles.push(Handle {
                name: h.name.clone(),
                vertex: h.vertex,
                twin: None,
                pad: pi as u32,
                cage: cage_index(p.cage),
                cage_vertex: 0,
                skin_factor: 0.0,
            });
        }
        pads.push(Pad {
            name: p.name.clone(),
            cage: cage_index(p.cage),
            vertices: p.vertices.clone(),
            movable: vec![],
        });
    }
    for (spec_h, h) in spec.iter().flat_map(|p| p.handles.iter()).zip(0..) {
        if let Some(twin) = &spec_h.twin {
            let &t = by_name.get(twin).ok_or_else(|| {
                RigError::Spec(format!("handle `{}` names unknown twin `{twin}`", spec_h.name))
            })?;
            handles[h].twin = Some(t);
        }
    }

    // Cages: every handle of a region is a vertex of that region's cage.
    progress(BakeStage::Cages, 0, 2);
    let mut cages = Vec::new();
    for (ci, region) in [CageRegion::Upper, CageRegion::Lower].into_iter().enumerate() {
        let members: Vec<usize> = (0..handles.len()).filter(|&h| handles[h].cage == ci as u32).collect();
        let cage_handles: Vec<CageHandle> = members
            .iter()
            .map(|&h| {
                let v = handles[h].vertex as usize;
                let rule = offset_rule(&spec[handles[h].pad as usize].name);
                CageHandle::new(handles[h].name.clone(), face.positions[v], normals[&(v as u32)], rule)
            })
            .collect();
        let name = if ci == 0 { "upper" } else { "lower" };
        let built = build_cage(&cage_handles, region, &params.cage, Some(face))
            .map_err(|source| RigError::Cage { cage: name, source })?;
        for (k, &h) in members.iter().enumerate() {
            handles[h].cage_vertex = built.handle_vertex[k];
        }
        cages.push(rig_cage(name, built)?);
        progress(BakeStage::Cages, ci + 1, 2);
    }

    // Weights per handle over its pad (geodesics inside the pad).
    let mut weights: Vec<(Vec<u32>, Vec<f64>)> = Vec::with_capacity(handles.len());
    // Per pad: its surface, region and geodesic solver (built once for its handles).
    let mut surfaces: HashMap<u32, (PadSurface, PadRegion, crate::geodesic::GeodesicSolver)> = HashMap::new();
    for (hi, h) in handles.iter().enumerate() {
        progress(BakeStage::Weights, hi, handles.len());
        let p = &spec[h.pad as usize];
        if let std::collections::hash_map::Entry::Vacant(slot) = surfaces.entry(h.pad) {
            let surface = PadSurface::new(face, &p.vertices)
                .map_err(|source| RigError::Attenuation { pad: p.name.clone(), source })?;
            let movable = movable_ramp(&surface, &p.movable_border, params.movable_ramp_edges);
            let mut m: Vec<(u32, f64)> = movable.iter().map(|(&v, &m)| (v, m)).collect();
            m.sort_unstable_by_key(|&(v, _)| v);
            pads[h.pad as usize].movable = m;
            let solver = crate::geodesic::GeodesicSolver::new(&surface.mesh).map_err(|e| {
                RigError::Attenuation { pad: p.name.clone(), source: AttenuationError::from(e) }
            })?;
            slot.insert((
                surface,
                PadRegion { vertices: p.vertices.clone(), movable, falloff: params.falloff },
                solver,
            ));
        }
        let (surface, region, solver) = &surfaces[&h.pad];
        let map = attenuation_with(solver, surface, region, h.vertex, normals[&h.vertex])
            .map_err(|source| RigError::Attenuation { pad: p.name.clone(), source })?;
        let kept: Vec<(u32, f64)> =
            map.vertices.iter().copied().zip(map.weights).filter(|&(_, w)| w > 0.0).collect();
        weights.push(kept.into_iter().unzip());
    }
    progress(BakeStage::Weights, handles.len(), handles.len());

    // Green coordinates of every weighted vertex, once per cage.
    let mut coordinates = vec![HandleCoordinates::default(); handles.len()];
    for (ci, rc) in cages.iter().enumerate() {
        // A hundred steps per cage (the coordinates of a 20k-vertex head take seconds).
        let steps = 100 * cages.len();
        progress(BakeStage::Coordinates, 100 * ci, steps);
        let members: Vec<usize> = (0..handles.len()).filter(|&h| handles[h].cage == ci as u32).collect();
        let mut points: Vec<u32> = members.iter().flat_map(|&h| weights[h].0.iter().copied()).collect();
        points.sort_unstable();
        points.dedup();
        let row: HashMap<u32, usize> = points.iter().enumerate().map(|(r, &v)| (v, r)).collect();
        let table = rc.cage.coordinates_many_with_progress(
            &points.iter().map(|&v| face.positions[v as usize]).collect::<Vec<_>>(),
            &mut |f| progress(BakeStage::Coordinates, 100 * ci + (f.clamp(0.0, 1.0) * 100.0) as usize, steps),
        )?;
        let around = faces_around(rc.cage.triangles(), rc.cage.vertex_count());
        for &h in &members {
            let k = handles[h].cage_vertex as usize;
            let faces = around[k].clone();
            let (vertices, w) = &weights[h];
            let mut c = HandleCoordinates {
                vertices: vertices.clone(),
                weights: w.clone(),
                phi: Vec::with_capacity(vertices.len()),
                faces: faces.clone(),
                psi: Vec::with_capacity(vertices.len() * faces.len()),
            };
            for v in vertices {
                let r = row[v];
                c.phi.push(table.phi(r)[k]);
                c.psi.extend(faces.iter().map(|&f| table.psi(r)[f as usize]));
            }
            handles[h].skin_factor =
                c.vertices.iter().position(|&v| v == handles[h].vertex).map_or(0.0, |i| c.phi[i]);
            coordinates[h] = c;
        }
    }
    progress(BakeStage::Coordinates, 100 * cages.len(), 100 * cages.len());

    Ok(Rig {
        rest: face.positions.clone(),
        triangles: face.triangles.clone(),
        pads,
        handles,
        cages,
        coordinates,
    })
}

fn cage_index(region: CageRegion) -> u32 {
    match region {
        CageRegion::Upper => 0,
        CageRegion::Lower => 1,
    }
}

fn rig_cage(name: &str, built: BuiltCage) -> Result<RigCage, RigError> {
    let fixed = built.fixed.clone();
    let cage = Cage::new(built.to_mesh())?;
    Ok(RigCage { name: name.to_string(), cage, fixed })
}

/// For each cage vertex, the faces that contain it, ascending.
fn faces_around(triangles: &[[u32; 3]], vertex_count: usize) -> Vec<Vec<u32>> {
    let mut around = vec![Vec::new(); vertex_count];
    for (f, t) in triangles.iter().enumerate() {
        for &v in t {
            around[v as usize].push(f as u32);
        }
    }
    around
}

impl Rig {
    /// Index of the handle with this name.
    pub fn handle_index(&self, name: &str) -> Option<usize> {
        self.handles.iter().position(|h| h.name == name)
    }

    /// `s'_j n'_j − n_j` for the faces around handle `h` when its cage vertex alone moves by `delta`.
    fn normal_change(&self, h: usize, delta: DVec3) -> Vec<DVec3> {
        let handle = &self.handles[h];
        let cage = &self.cages[handle.cage as usize].cage;
        let (verts, tris, normals, areas) = (cage.vertices(), cage.triangles(), cage.normals(), cage.areas());
        let k = handle.cage_vertex;
        self.coordinates[h]
            .faces
            .iter()
            .map(|&f| {
                let t = tris[f as usize];
                let [a, b, c] = t.map(|i| verts[i as usize]);
                let moved = t.map(|i| if i == k { verts[i as usize] + delta } else { verts[i as usize] });
                let (u, v) = (b - a, c - a);
                let (u2, v2) = (moved[1] - moved[0], moved[2] - moved[0]);
                let radicand = u2.length_squared() * v.length_squared() - 2.0 * u2.dot(v2) * u.dot(v)
                    + v2.length_squared() * u.length_squared();
                let s = radicand.max(0.0).sqrt() / (8f64.sqrt() * areas[f as usize]);
                let n2 = u2.cross(v2).normalize_or_zero();
                n2 * s - normals[f as usize]
            })
            .collect()
    }

    /// Adds `W_h·Δ_h` of handle `h` with offset `delta` to `out` (face vertices).
    fn add_handle(&self, h: usize, delta: DVec3, out: &mut [DVec3]) {
        let c = &self.coordinates[h];
        let dn = self.normal_change(h, delta);
        let nf = c.faces.len();
        for (i, &v) in c.vertices.iter().enumerate() {
            let mut d = delta * c.phi[i];
            for (j, n) in dn.iter().enumerate() {
                d += *n * c.psi[i * nf + j];
            }
            out[v as usize] += d * c.weights[i];
        }
    }

    /// Displacement of one face vertex by handle `h` alone (`W_h(v)·Δ_h(v)`), zero off its pad.
    fn handle_displacement_at(&self, h: usize, delta: DVec3, vertex: u32) -> DVec3 {
        let c = &self.coordinates[h];
        let Some(i) = c.vertices.iter().position(|&v| v == vertex) else { return DVec3::ZERO };
        let dn = self.normal_change(h, delta);
        let mut d = delta * c.phi[i];
        for (j, n) in dn.iter().enumerate() {
            d += *n * c.psi[i * c.faces.len() + j];
        }
        d * c.weights[i]
    }

    fn resolve(&self, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        let mut deltas = vec![DVec3::ZERO; self.handles.len()];
        for (name, &d) in &pose.offsets {
            let h = self.handle_index(name).ok_or_else(|| RigError::UnknownHandle(name.clone()))?;
            if !d.is_finite() {
                return Err(RigError::NonFiniteOffset(name.clone()));
            }
            deltas[h] = d;
        }
        Ok(deltas)
    }

    /// The posed face: `V0 + Σ_h W_h·Δ_h`, handles summed in rig order.
    pub fn deform(&self, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        let deltas = self.resolve(pose)?;
        let mut out = self.rest.clone();
        for (h, &d) in deltas.iter().enumerate() {
            if d != DVec3::ZERO {
                self.add_handle(h, d, &mut out);
            }
        }
        Ok(out)
    }

    /// Where handle `h`'s skin point is under `pose`.
    pub fn skin_point(&self, pose: &Pose, h: usize) -> Result<DVec3, RigError> {
        let deltas = self.resolve(pose)?;
        let v = self.handles[h].vertex;
        let mut p = self.rest[v as usize];
        for (g, &d) in deltas.iter().enumerate() {
            if d != DVec3::ZERO {
                p += self.handle_displacement_at(g, d, v);
            }
        }
        Ok(p)
    }

    /// Direct manipulation: the offset of handle `h` that puts its skin point at
    /// `target`, the other offsets of `pose` unchanged (a 3×3 Newton solve with a
    /// finite-difference Jacobian; docs/design.md: the skin moves a fraction of the cage
    /// move, so the solve is required). Returns the offset and the residual distance.
    pub fn solve_handle(&self, pose: &Pose, h: usize, target: DVec3) -> Result<(DVec3, f64), RigError> {
        if !target.is_finite() {
            return Err(RigError::NonFiniteOffset(self.handles[h].name.clone()));
        }
        let name = &self.handles[h].name;
        let mut others = pose.clone();
        let start = others.offsets.remove(name).unwrap_or(DVec3::ZERO);
        let v = self.handles[h].vertex;
        let base = self.skin_point(&others, h)?;
        let f = |d: DVec3| base + self.handle_displacement_at(h, d, v) - target;
        solve3(f, start, self.handles[h].skin_factor, SOLVE_ITERATIONS)
    }
}

/// The work bound of the direct-manipulation solve ([`Rig::solve_handle`],
/// [`GcBaseline::solve_handle`]): Levenberg–Marquardt iterations at most. Each costs a
/// central-difference Jacobian (6 evaluations of the skin point) and at most
/// [`SOLVE_DAMPING_STEPS`] trial steps, so a drag evaluates the skin point at most
/// `1 + 60 × 36` times, whatever the rig or the target; past the bound the point of
/// least residual found is returned (with that residual), never an endless loop.
pub const SOLVE_ITERATIONS: usize = 60;
/// Trial steps (the damping raised tenfold each) per solve iteration at most.
pub const SOLVE_DAMPING_STEPS: usize = 30;

/// Levenberg–Marquardt on a smooth map R³ → R³ with a central-difference Jacobian:
/// Newton steps where the map is well conditioned, gradient-like steps near a fold
/// (a single cage vertex cannot push the skin arbitrarily far). Returns the point of
/// least residual found and that residual. `gain` (φ_h at the skin point) scales the
/// finite-difference step. At most `max_iterations` iterations (see [`SOLVE_ITERATIONS`]).
fn solve3(
    f: impl Fn(DVec3) -> DVec3,
    start: DVec3,
    gain: f64,
    max_iterations: usize,
) -> Result<(DVec3, f64), RigError> {
    let mut x = start;
    let mut r = f(x);
    let mut lambda = 1e-6;
    let step = 1e-7 / gain.abs().clamp(1e-2, 1.0);
    for _ in 0..max_iterations {
        if r.length() < 1e-12 {
            break;
        }
        let cols = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| (f(x + e * step) - f(x - e * step)) / (2.0 * step));
        let jac = DMat3::from_cols(cols[0], cols[1], cols[2]);
        let jtj = jac.transpose() * jac;
        let g = jac.transpose() * r;
        let scale = jtj.x_axis.x.max(jtj.y_axis.y).max(jtj.z_axis.z).max(1e-300);
        let mut improved = false;
        for _ in 0..SOLVE_DAMPING_STEPS {
            let damped = jtj + DMat3::from_diagonal(DVec3::splat(lambda * scale));
            if damped.determinant().abs() <= f64::MIN_POSITIVE {
                lambda *= 10.0;
                continue;
            }
            let next = x - damped.inverse() * g;
            let rn = f(next);
            if rn.is_finite() && rn.length() < r.length() {
                x = next;
                r = rn;
                lambda = (lambda * 0.1).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Ok((x, r.length()))
}

/// The paper's baseline: one plain Green-coordinate cage over the whole face built
/// from the same handles, every vertex deformed by dense coordinates, no attenuation.
#[derive(Clone, Debug)]
pub struct GcBaseline {
    /// The single cage.
    pub cage: RigCage,
    /// Cage vertex of each rig handle (same order as [`Rig::handles`]).
    pub handle_vertex: Vec<u32>,
    /// Dense coordinates of every face vertex.
    pub table: CoordinateTable,
}

/// A [`GcBaseline`] as flat arrays ([`GcBaseline::to_parts`], [`GcBaseline::from_parts`]):
/// what a worker thread sends back after the expensive build.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GcParts {
    /// Rest positions of the cage vertices.
    pub cage_vertices: Vec<DVec3>,
    /// Cage triangles, counter-clockwise seen from outside.
    pub cage_triangles: Vec<[u32; 3]>,
    /// Cage vertex of each rig handle, in rig order.
    pub handle_vertex: Vec<u32>,
    /// φ of every face vertex, point-major (`rig.rest.len() × cage_vertices.len()`).
    pub phi: Vec<f64>,
    /// ψ of every face vertex, point-major (`rig.rest.len() × cage_triangles.len()`).
    pub psi: Vec<f64>,
}

impl GcBaseline {
    /// Builds the single cage from every handle of the rig (upper-face offset) and the
    /// dense coordinates of every face vertex.
    pub fn new(rig: &Rig, params: &BakeParams) -> Result<Self, RigError> {
        Self::new_with_progress(rig, params, &mut |_| {})
    }

    /// [`GcBaseline::new`], reporting progress: `progress(fraction)` non-decreasing in
    /// [0, 1], 1 last on success. The dense coordinates are nearly all of the work, so
    /// the fraction is that of the face vertices done.
    pub fn new_with_progress(
        rig: &Rig,
        params: &BakeParams,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Self, RigError> {
        let face = TriMesh::new(rig.rest.clone(), rig.triangles.clone());
        let normals = smoothed_normals(&face, params.normal_radius);
        let handles: Vec<CageHandle> = rig
            .handles
            .iter()
            .map(|h| {
                let rule = offset_rule(&rig.pads[h.pad as usize].name);
                CageHandle::new(h.name.clone(), rig.rest[h.vertex as usize], normals[h.vertex as usize], rule)
            })
            .collect();
        let built = build_cage(&handles, CageRegion::Upper, &params.cage, Some(&face))
            .map_err(|source| RigError::Cage { cage: "gc", source })?;
        let handle_vertex = built.handle_vertex.clone();
        let cage = rig_cage("gc", built)?;
        let table = cage.cage.coordinates_many_with_progress(&rig.rest, progress)?;
        Ok(Self { cage, handle_vertex, table })
    }

    /// The baseline as flat arrays; [`GcBaseline::from_parts`] takes them back.
    pub fn to_parts(&self) -> GcParts {
        GcParts {
            cage_vertices: self.cage.cage.vertices().to_vec(),
            cage_triangles: self.cage.cage.triangles().to_vec(),
            handle_vertex: self.handle_vertex.clone(),
            phi: self.table.phi_flat().to_vec(),
            psi: self.table.psi_flat().to_vec(),
        }
    }

    /// A baseline from the parts [`GcBaseline::to_parts`] gives, checked against `rig`;
    /// it deforms exactly (bit for bit) as the baseline the parts came from. Only the
    /// cage's normals and areas are recomputed ([`Cage::new`]), no coordinate.
    ///
    /// The cage's `fixed` flags are not among the parts: every vertex but the handles'
    /// is marked fixed, which is what the baseline does with them (the plain-GC helpers
    /// and rim never move).
    ///
    /// Errors: [`RigError::Baseline`] if the handle count is not the rig's, a handle
    /// vertex is out of range or used twice, or the table is not `rig.rest.len()` rows of
    /// the cage's vertex and face counts; [`RigError::Green`] if the cage is not a valid
    /// cage (indices out of range, non-finite vertices, open, inward…) or a coordinate is
    /// not finite.
    pub fn from_parts(
        cage_vertices: Vec<DVec3>,
        cage_triangles: Vec<[u32; 3]>,
        handle_vertex: Vec<u32>,
        phi: Vec<f64>,
        psi: Vec<f64>,
        rig: &Rig,
    ) -> Result<GcBaseline, RigError> {
        if handle_vertex.len() != rig.handles.len() {
            return Err(RigError::Baseline(format!(
                "{} handle vertices for a rig of {} handles",
                handle_vertex.len(),
                rig.handles.len()
            )));
        }
        let (nv, nf, n) = (cage_vertices.len(), cage_triangles.len(), rig.rest.len());
        let mut fixed = vec![true; nv];
        for (h, &v) in handle_vertex.iter().enumerate() {
            match fixed.get_mut(v as usize) {
                Some(f) if *f => *f = false,
                Some(_) => {
                    return Err(RigError::Baseline(format!(
                        "handle {h} (`{}`) shares cage vertex {v} with another handle",
                        rig.handles[h].name
                    )))
                }
                None => {
                    return Err(RigError::Baseline(format!(
                        "handle {h} (`{}`) is cage vertex {v}, the cage has {nv}",
                        rig.handles[h].name
                    )))
                }
            }
        }
        if nv.checked_mul(n) != Some(phi.len()) || nf.checked_mul(n) != Some(psi.len()) {
            return Err(RigError::Baseline(format!(
                "{} φ and {} ψ values do not make {n} face vertices × ({nv} cage vertices, {nf} faces)",
                phi.len(),
                psi.len()
            )));
        }
        let cage = Cage::new(TriMesh::new(cage_vertices, cage_triangles))?;
        let table = CoordinateTable::from_parts(nv, nf, phi, psi)?;
        Ok(GcBaseline { cage: RigCage { name: "gc".into(), cage, fixed }, handle_vertex, table })
    }

    /// The posed face under plain GC: the cage's handle vertices moved by the pose.
    pub fn deform(&self, rig: &Rig, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        let deltas = rig.resolve(pose)?;
        let mut verts = self.cage.cage.vertices().to_vec();
        for (h, d) in deltas.iter().enumerate() {
            verts[self.handle_vertex[h] as usize] += *d;
        }
        let deformed = DeformedCage::new(&self.cage.cage, verts)?;
        Ok(deformed.deform_table(&self.table)?)
    }

    /// Where handle `h`'s skin point is under `pose` with plain GC.
    pub fn skin_point(&self, rig: &Rig, pose: &Pose, h: usize) -> Result<DVec3, RigError> {
        let deltas = rig.resolve(pose)?;
        self.skin_point_with(rig, &deltas, h)
    }

    fn skin_point_with(&self, rig: &Rig, deltas: &[DVec3], h: usize) -> Result<DVec3, RigError> {
        let mut verts = self.cage.cage.vertices().to_vec();
        for (g, d) in deltas.iter().enumerate() {
            verts[self.handle_vertex[g] as usize] += *d;
        }
        let deformed = DeformedCage::new(&self.cage.cage, verts)?;
        let v = rig.handles[h].vertex as usize;
        Ok(deformed.deform_slices(self.table.phi(v), self.table.psi(v)))
    }

    /// Direct manipulation under plain GC, like [`Rig::solve_handle`]: the offset of handle
    /// `h` that puts its skin point (deformed by the single cage) at `target`, the other
    /// offsets of `pose` unchanged. Returns the offset and the residual distance.
    pub fn solve_handle(
        &self,
        rig: &Rig,
        pose: &Pose,
        h: usize,
        target: DVec3,
    ) -> Result<(DVec3, f64), RigError> {
        let handle = rig.handles.get(h).ok_or_else(|| RigError::UnknownHandle(format!("#{h}")))?;
        if !target.is_finite() {
            return Err(RigError::NonFiniteOffset(handle.name.clone()));
        }
        let deltas = rig.resolve(pose)?;
        let start = deltas[h];
        let gain = self.table.phi(handle.vertex as usize)[self.handle_vertex[h] as usize];
        let f = |d: DVec3| {
            let mut moved = deltas.clone();
            moved[h] = d;
            // A cage that cannot be deformed (degenerate faces) counts as far off.
            self.skin_point_with(rig, &moved, h).map_or(DVec3::splat(f64::INFINITY), |p| p - target)
        };
        solve3(f, start, gain, SOLVE_ITERATIONS)
    }
}

/// Boundary loops of a face (eyes, mouth, neck), for templates that mark openings.
pub fn face_openings(face: &TriMesh) -> Vec<Vec<u32>> {
    Topology::new(face).boundary_loops(face)
}

/// A face-like test fixture: an `n × n` grid over 16 cm bent into a dome toward +Z,
/// with four overlapping pads (upper/lower × left/right, two handles each, mirror
/// twins; the lower pads' top rows are movable borders). Used by the tests of the
/// rig, the fit and the rig file; `n = 41` is the reference size.
pub fn dome_fixture(n: usize) -> (TriMesh, Vec<PadSpec>) {
    let mut face = crate::shapes::grid(n, n, 0.16, 0.0, 0);
    for p in &mut face.positions {
        p.x -= 0.08;
        p.y -= 0.08;
        p.z = 0.1 * (1.0 - (p.x * p.x + p.y * p.y) / 0.04).max(0.0).sqrt();
    }
    // Grid indices are given for n = 41 and scaled to other sizes.
    let s = |k: usize| (k as f64 * (n - 1) as f64 / 40.0).round() as usize;
    let at = |i: usize, j: usize| (s(j) * n + s(i)) as u32;
    let region = |i0: usize, i1: usize, j0: usize, j1: usize| -> Vec<u32> {
        (s(j0)..=s(j1)).flat_map(|j| (s(i0)..=s(i1)).map(move |i| (j * n + i) as u32)).collect()
    };
    let row = |i0: usize, i1: usize, j: usize| -> Vec<u32> {
        (s(i0)..=s(i1)).map(|i| (s(j) * n + i) as u32).collect()
    };
    let handle = |name: &str, i, j, twin: &str| HandleSpec {
        name: name.into(),
        vertex: at(i, j),
        twin: Some(twin.into()),
    };
    let pads = vec![
        PadSpec {
            name: "upper.L".into(),
            cage: CageRegion::Upper,
            vertices: region(4, 21, 21, 36),
            movable_border: vec![],
            handles: vec![handle("u.L.a", 12, 28, "u.R.a"), handle("u.L.b", 16, 24, "u.R.b")],
        },
        PadSpec {
            name: "upper.R".into(),
            cage: CageRegion::Upper,
            vertices: region(19, 36, 21, 36),
            movable_border: vec![],
            handles: vec![handle("u.R.a", 28, 28, "u.L.a"), handle("u.R.b", 24, 24, "u.L.b")],
        },
        PadSpec {
            name: "lower.L".into(),
            cage: CageRegion::Lower,
            vertices: region(4, 21, 4, 19),
            movable_border: row(4, 21, 19),
            handles: vec![handle("l.L.a", 12, 12, "l.R.a"), handle("l.L.b", 16, 16, "l.R.b")],
        },
        PadSpec {
            name: "lower.R".into(),
            cage: CageRegion::Lower,
            vertices: region(19, 36, 4, 19),
            movable_border: row(19, 36, 19),
            handles: vec![handle("l.R.a", 28, 12, "l.L.a"), handle("l.R.b", 24, 16, "l.L.b")],
        },
    ];
    (face, pads)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let (face, pads) = dome_fixture(41);
        bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("the dome bakes")
    }

    fn pose(entries: &[(&str, DVec3)]) -> Pose {
        Pose { offsets: entries.iter().map(|(k, v)| (k.to_string(), *v)).collect() }
    }

    #[test]
    fn rest_pose_is_the_rest_mesh_exactly() {
        let rig = rig();
        assert_eq!(rig.deform(&Pose::default()).expect("pose"), rig.rest);
        assert_eq!(rig.deform(&pose(&[("u.L.a", DVec3::ZERO)])).expect("pose"), rig.rest);
        assert_eq!(
            rig.handles[rig.handle_index("u.L.a").expect("handle")].twin,
            rig.handle_index("u.R.a").map(|i| i as u32)
        );
    }

    #[test]
    fn a_handle_moves_only_its_pad_and_vertices_elsewhere_are_untouched_bit_for_bit() {
        let rig = rig();
        let h = rig.handle_index("u.L.a").expect("handle");
        let out = rig.deform(&pose(&[("u.L.a", DVec3::new(0.0, 0.01, 0.0))])).expect("pose");
        let pad: std::collections::HashSet<u32> =
            rig.pads[rig.handles[h].pad as usize].vertices.iter().copied().collect();
        let mut moved = 0;
        for (v, (a, b)) in out.iter().zip(&rig.rest).enumerate() {
            if pad.contains(&(v as u32)) {
                moved += usize::from(a != b);
            } else {
                assert_eq!(a.to_array().map(f64::to_bits), b.to_array().map(f64::to_bits), "vertex {v}");
            }
        }
        assert!(moved > 20, "the pad moved ({moved} vertices)");
        // The handle's skin point moved upward, by a fraction of the cage move.
        let dy = out[rig.handles[h].vertex as usize].y - rig.rest[rig.handles[h].vertex as usize].y;
        assert!(dy > 0.0 && dy < 0.01 + 1e-9, "dy = {dy}");
    }

    #[test]
    fn handles_superpose_and_the_lower_lip_ignores_the_upper() {
        let rig = rig();
        let a = ("u.L.a", DVec3::new(0.002, 0.01, 0.003));
        let b = ("l.L.a", DVec3::new(0.0, -0.01, 0.0));
        let both = rig.deform(&pose(&[a, b])).expect("pose");
        let only_a = rig.deform(&pose(&[a])).expect("pose");
        let only_b = rig.deform(&pose(&[b])).expect("pose");
        for v in 0..rig.rest.len() {
            let sum = only_a[v] - rig.rest[v] + (only_b[v] - rig.rest[v]);
            // One rounding per handle term: 1e-15 m on a 10 cm face.
            assert!((both[v] - rig.rest[v] - sum).length() < 1e-15, "vertex {v}");
        }
        // Lower-pad vertices that are in no upper pad do not follow the upper handle.
        let upper: std::collections::HashSet<u32> =
            rig.pads.iter().filter(|p| p.cage == 0).flat_map(|p| p.vertices.iter().copied()).collect();
        let lower_pad = &rig.pads[rig.handles[rig.handle_index("l.L.a").expect("handle")].pad as usize];
        for &v in lower_pad.vertices.iter().filter(|v| !upper.contains(v)) {
            assert_eq!(only_a[v as usize], rig.rest[v as usize]);
        }
    }

    #[test]
    fn one_handle_equals_the_papers_formula() {
        // V' = V + (V_gc − V)·W_h with V_gc the dense GC deformation of the cage with
        // only h's cage vertex moved.
        let rig = rig();
        let h = rig.handle_index("u.R.b").expect("handle");
        let delta = DVec3::new(-0.004, 0.006, 0.002);
        let out = rig.deform(&pose(&[("u.R.b", delta)])).expect("pose");
        let rc = &rig.cages[rig.handles[h].cage as usize];
        let mut verts = rc.cage.vertices().to_vec();
        verts[rig.handles[h].cage_vertex as usize] += delta;
        let deformed = DeformedCage::new(&rc.cage, verts).expect("deformed cage");
        let c = &rig.coordinates[h];
        for (i, &v) in c.vertices.iter().enumerate() {
            let p = rig.rest[v as usize];
            let gc = deformed.deform(&rc.cage.coordinates(p).expect("coordinates"));
            let expect = p + (gc - p) * c.weights[i];
            // GC reproduce p to ~1e-15; the sparse form drops exact zeros only.
            assert!((out[v as usize] - expect).length() < 1e-12, "vertex {v}");
        }
    }

    #[test]
    fn direct_manipulation_puts_the_skin_point_on_the_target() {
        let rig = rig();
        let h = rig.handle_index("l.R.a").expect("handle");
        let others = pose(&[("u.R.a", DVec3::new(0.0, 0.004, 0.0)), ("l.R.b", DVec3::new(0.001, 0.0, 0.0))]);
        let start = rig.skin_point(&others, h).expect("point");
        let target = start + DVec3::new(0.002, -0.004, 0.001);
        let (offset, residual) = rig.solve_handle(&others, h, target).expect("solve");
        assert!(residual < 1e-9, "residual {residual}");
        let mut posed = others.clone();
        posed.offsets.insert("l.R.a".into(), offset);
        let out = rig.deform(&posed).expect("pose");
        assert!((out[rig.handles[h].vertex as usize] - target).length() < 1e-9);
        assert!(offset.length() > 0.0046, "the cage moves more than the skin (φ_h < 1): {offset}");
        // Out of reach (a single cage vertex cannot drag the skin 5 cm): the closest
        // reachable point, never worse than not moving.
        let far = start + DVec3::new(0.0, -0.05, 0.0);
        let (_, residual) = rig.solve_handle(&others, h, far).expect("solve");
        assert!(residual.is_finite() && residual < 0.05, "residual {residual}");
    }

    #[test]
    fn the_drag_solve_stops_at_its_iteration_bound() {
        // A map whose residual e^(−x) never reaches zero and whose Jacobian fades with
        // it (the damping, scaled by the largest diagonal, soon dominates): every
        // iteration improves a little, none converges, so the solve runs to its bound.
        let calls = std::cell::Cell::new(0usize);
        let f = |x: DVec3| {
            calls.set(calls.get() + 1);
            DVec3::new((-x.x).exp(), x.y, x.z)
        };
        let mut previous = f64::INFINITY;
        for bound in [0, 1, 3, SOLVE_ITERATIONS] {
            calls.set(0);
            let (x, residual) = solve3(f, DVec3::ZERO, 1.0, bound).expect("solve");
            // Each iteration: a Jacobian (6 calls) and at most SOLVE_DAMPING_STEPS trials.
            assert!(calls.get() <= 1 + bound * (6 + SOLVE_DAMPING_STEPS), "{bound}: {} calls", calls.get());
            // Every iteration ran (one Jacobian and at least one trial each): the bound stopped it.
            assert!(calls.get() > bound * 7, "{bound}: {} calls", calls.get());
            // The documented bounded result: the best point so far and its residual.
            assert!(x.is_finite() && (residual - (-x.x).exp()).abs() < 1e-15, "{bound}: {x} {residual}");
            assert!(residual > 1e-12 && residual <= previous, "{bound}: {residual} after {previous}");
            previous = residual;
        }
        assert!(previous < 1e-5, "60 iterations get close: {previous}");
        // A map that is NaN everywhere: no step improves, the start comes back at once.
        calls.set(0);
        let (x, residual) = solve3(|_| DVec3::NAN, DVec3::ONE, 1.0, SOLVE_ITERATIONS).expect("solve");
        assert!(x == DVec3::ONE && residual.is_nan());
    }

    #[test]
    fn plain_gc_moves_the_whole_face() {
        let rig = rig();
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        assert_eq!(gc.deform(&rig, &Pose::default()).expect("rest").len(), rig.rest.len());
        let rest = gc.deform(&rig, &Pose::default()).expect("rest");
        for (a, b) in rest.iter().zip(&rig.rest) {
            assert!((*a - *b).length() < 1e-12, "GC reproduces the rest face");
        }
        let moved = gc.deform(&rig, &pose(&[("u.L.a", DVec3::new(0.0, 0.01, 0.0))])).expect("pose");
        let pad: std::collections::HashSet<u32> = rig.pads[0].vertices.iter().copied().collect();
        let outside = (0..rig.rest.len())
            .filter(|&v| !pad.contains(&(v as u32)) && (moved[v] - rig.rest[v]).length() > 1e-5)
            .count();
        assert!(outside > 100, "plain GC is global: {outside} vertices outside the pad moved");
    }

    #[test]
    fn a_plain_gc_drag_puts_the_skin_point_on_the_target() {
        let rig = rig();
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        let h = rig.handle_index("u.L.a").expect("handle");
        let others = pose(&[("l.R.a", DVec3::new(0.0, -0.003, 0.001))]);
        let start = gc.skin_point(&rig, &others, h).expect("point");
        let target = start + DVec3::new(0.002, 0.004, 0.001);
        let (offset, residual) = gc.solve_handle(&rig, &others, h, target).expect("solve");
        assert!(residual < 1e-9, "residual {residual}");
        let mut posed = others.clone();
        posed.offsets.insert("u.L.a".into(), offset);
        let v = rig.handles[h].vertex as usize;
        let deformed = gc.deform(&rig, &posed).expect("pose");
        assert!((deformed[v] - target).length() < 1e-9, "the deformed face agrees with the solve");
        assert!(gc.solve_handle(&rig, &others, h, DVec3::splat(f64::NAN)).is_err());
    }

    #[test]
    fn a_baseline_rebuilt_from_its_parts_deforms_bit_for_bit_the_same() {
        let rig = rig();
        let mut seen = Vec::new();
        let gc = GcBaseline::new_with_progress(&rig, &BakeParams::default(), &mut |f| seen.push(f))
            .expect("baseline");
        assert!(seen.windows(2).all(|w| w[0] <= w[1]) && seen.last() == Some(&1.0), "{seen:?}");
        let parts = gc.to_parts();
        let GcParts { cage_vertices, cage_triangles, handle_vertex, phi, psi } = parts.clone();
        let back = GcBaseline::from_parts(cage_vertices, cage_triangles, handle_vertex, phi, psi, &rig)
            .expect("its own parts");
        assert_eq!(back.to_parts(), parts);
        assert_eq!(back.table, gc.table);
        for (v, f) in back.cage.fixed.iter().enumerate() {
            assert_eq!(*f, !gc.handle_vertex.contains(&(v as u32)), "cage vertex {v}");
        }
        let p = pose(&[("u.L.a", DVec3::new(0.002, 0.01, 0.0)), ("l.R.b", DVec3::new(0.0, -0.006, 0.003))]);
        let bits = |v: Vec<DVec3>| v.iter().flat_map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(back.deform(&rig, &p).expect("pose")), bits(gc.deform(&rig, &p).expect("pose")));

        let rebuild = |f: &dyn Fn(&mut GcParts)| {
            let mut q = parts.clone();
            f(&mut q);
            GcBaseline::from_parts(q.cage_vertices, q.cage_triangles, q.handle_vertex, q.phi, q.psi, &rig)
        };
        let baseline = |r: Result<GcBaseline, RigError>| matches!(r, Err(RigError::Baseline(_)));
        assert!(baseline(rebuild(&|q| {
            q.handle_vertex.pop();
        })));
        assert!(baseline(rebuild(&|q| q.handle_vertex[0] = 10_000)));
        assert!(baseline(rebuild(&|q| q.handle_vertex[1] = q.handle_vertex[0])));
        assert!(baseline(rebuild(&|q| {
            q.phi.pop();
        })));
        assert!(baseline(rebuild(&|q| q.psi.truncate(q.psi.len() - q.cage_triangles.len()))));
        assert!(matches!(
            rebuild(&|q| q.phi[q.cage_vertices.len() + 1] = f64::INFINITY),
            Err(RigError::Green(GreenError::NonFiniteCoordinate { point: 1 }))
        ));
        assert!(matches!(
            rebuild(&|q| q.cage_vertices[2].y = f64::NAN),
            Err(RigError::Green(GreenError::InvalidCage(_)))
        ));
        assert!(matches!(
            rebuild(&|q| q.cage_triangles[0][1] = 9_999),
            Err(RigError::Green(GreenError::InvalidCage(_)))
        ));
        assert!(matches!(
            rebuild(&|q| q.cage_triangles[0].swap(1, 2)),
            Err(RigError::Green(GreenError::InconsistentOrientation { .. }))
        ));
    }

    #[test]
    fn bad_poses_are_typed_errors() {
        let rig = rig();
        assert!(matches!(rig.deform(&pose(&[("nope", DVec3::X)])), Err(RigError::UnknownHandle(_))));
        assert!(matches!(
            rig.deform(&pose(&[("u.L.a", DVec3::new(f64::NAN, 0.0, 0.0))])),
            Err(RigError::NonFiniteOffset(_))
        ));
        let (face, mut pads) = dome_fixture(41);
        pads[1].handles[0].name = "u.L.a".into();
        assert!(matches!(
            bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}),
            Err(RigError::Spec(_))
        ));
    }
}
