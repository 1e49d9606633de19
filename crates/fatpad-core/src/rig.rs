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
use std::ops::ControlFlow;

use glam::{DMat3, DVec3};

use crate::attenuation::{
    attenuation_at, attenuation_with, movable_ramp, AttenuationError, Falloff, PadRegion, PadSurface,
};
use crate::cage::{
    build_cage, build_cage_with, smoothed_normals, smoothed_normals_at_points, BuiltCage, CageError,
    CageHandle, CageParams, CageRegion, OffsetRule,
};
use crate::green::{scaled_normal, Cage, CoordinateTable, DeformedCage, GreenError};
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
    /// The jaw cannot be built or its stored data does not fit the rig.
    #[error(transparent)]
    Jaw(#[from] JawError),
    /// The progress callback of [`bake_with`] answered `Break`.
    #[error("cancelled")]
    Cancelled,
}

/// `Err(Cancelled)` where a progress callback answered `Break`.
fn go_on(flow: ControlFlow<()>) -> Result<(), RigError> {
    match flow {
        ControlFlow::Continue(()) => Ok(()),
        ControlFlow::Break(()) => Err(RigError::Cancelled),
    }
}

/// Chunks of points per cage whose Green coordinates [`bake_with`] computes between two
/// progress reports.
const COORDINATE_CHUNKS: usize = 100;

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

/// A handle's point on the skin: the point `Σ_k weights[k]·V(corners[k])` of a face
/// triangle, given by its three (welded) corner vertices and barycentric weights, so
/// that it moves with the skin (V the rest or the posed positions). A vertex is the
/// special case [`SkinPoint::vertex`]: weight 1 on it, 0 on the others; every
/// computation then takes the vertex itself, bit for bit what a vertex handle gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkinPoint {
    /// The triangle's (welded) vertices.
    pub corners: [u32; 3],
    /// Barycentric weights, non-negative, summing to 1.
    pub weights: [f64; 3],
}

impl SkinPoint {
    /// The point on vertex `v`.
    pub fn vertex(v: u32) -> Self {
        Self { corners: [v; 3], weights: [1.0, 0.0, 0.0] }
    }

    /// The vertex the point is on: one weight exactly 1, the two others exactly 0.
    pub fn as_vertex(&self) -> Option<u32> {
        let zeros = self.weights.iter().filter(|&&w| w == 0.0).count();
        (0..3).find(|&k| self.weights[k] == 1.0 && zeros == 2).map(|k| self.corners[k])
    }

    /// The corner of the largest weight (the first of equal ones).
    pub fn nearest_vertex(&self) -> u32 {
        let mut k = 0;
        for (j, &w) in self.weights.iter().enumerate().skip(1) {
            if w > self.weights[k] {
                k = j;
            }
        }
        self.corners[k]
    }

    /// The point on `positions` (one per welded vertex; the corners must be in range).
    pub fn at(&self, positions: &[DVec3]) -> DVec3 {
        match self.as_vertex() {
            Some(v) => positions[v as usize],
            None => (0..3).map(|k| positions[self.corners[k] as usize] * self.weights[k]).sum(),
        }
    }

    /// Why the point is unusable on a face of `n` vertices: a corner out of range, or
    /// weights not finite, negative or not summing to 1 (within 10⁻⁶); `None` if usable.
    pub fn problem(&self, n: usize) -> Option<String> {
        if let Some(&c) = self.corners.iter().find(|&&c| c as usize >= n) {
            return Some(format!("corner {c} is not one of the {n} vertices"));
        }
        if self.weights.iter().any(|&w| !(w >= 0.0 && w.is_finite())) {
            return Some(format!("weights {:?} are not finite and non-negative", self.weights));
        }
        let sum: f64 = self.weights.iter().sum();
        if (sum - 1.0).abs().is_nan() || (sum - 1.0).abs() > 1e-6 {
            return Some(format!("weights {:?} sum to {sum}, not 1", self.weights));
        }
        if self.as_vertex().is_none() {
            let [a, b, c] = self.corners;
            if a == b || b == c || a == c {
                return Some(format!("corners {:?} are not three vertices", self.corners));
            }
        }
        None
    }
}

/// A handle as the bake takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct HandleSpec {
    /// Unique name.
    pub name: String,
    /// The handle's point on the skin (a face vertex, or a point of a pad triangle).
    pub point: SkinPoint,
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
    /// The weights' fall-off from handle to pad border. Default [`Falloff::Smooth`]
    /// (docs/evaluation.md, the scripted person); [`Falloff::Quadratic`] is the paper's
    /// equation 1.
    pub falloff: Falloff,
    /// [`PadRegion::movable_falloff`]: how far along a movable border (lip, nostril and
    /// eyelid margins) a handle's own share of it reaches, as a multiple of the distance
    /// to the border's farthest vertex. Default [`BakeParams::MOVABLE_FALLOFF`]; 0 is the
    /// paper's movable border, which every handle of the pad moves whole.
    pub movable_falloff: f64,
    /// What a handle's cage move does to its pad (docs/design.md, "The handle's field").
    /// Default [`HandleField::Vertex`]; [`HandleField::Green`] is the paper's.
    pub field: HandleField,
}

/// The displacement `Δ_h` a handle's cage move gives its pad (docs/design.md, "The
/// handle's field"): the paper's full Green-coordinate displacement, or its vertex term.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum HandleField {
    /// `Δ_h = φ_h·δ`: the vertex term of the Green coordinates alone. The face-normal term
    /// is left out: a drag moves the handle's cage vertex 5–10 times as far as its skin
    /// point, the cage faces around it turn by tens of degrees, and that term then swells
    /// the pad out of the surface (measured by the scripted person, docs/evaluation.md).
    /// The rig stores no ψ.
    #[default]
    Vertex,
    /// `Δ_h = φ_h·δ + Σ_{j∋h} ψ_j·(s'_j n'_j − n_j)`: the paper's Green coordinates.
    Green,
}

impl Default for BakeParams {
    fn default() -> Self {
        Self {
            cage: CageParams::default(),
            normal_radius: 0.015,
            movable_ramp_edges: 3,
            falloff: Falloff::Smooth,
            movable_falloff: Self::MOVABLE_FALLOFF,
            field: HandleField::default(),
        }
    }
}

impl BakeParams {
    /// The default [`BakeParams::movable_falloff`]: of 1, 1.15, 1.3, 1.45, 1.7 and 2.5 the
    /// scripted person does about as well from 1.3 to 1.7 (docs/rig-candidates.md).
    pub const MOVABLE_FALLOFF: f64 = 1.5;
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
    /// Its point on the skin (a face vertex, or a point of a triangle of its pad).
    pub point: SkinPoint,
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
    /// For a point inside a triangle, `Σ_k b_k·W_h(c_k)·φ_h(c_k)` over its corners (what
    /// the interpolated skin point follows; at a vertex W_h = 1 and this is φ_h there).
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
    /// The cage vertices the handle moves and the share of its offset each takes
    /// (`(cage vertex, share)`). Empty: its own cage vertex alone, by the whole offset
    /// (the paper's rule; what a bake makes). [`Rig::with_reach`] fills it with a
    /// neighbourhood; `phi` is then `Σ share·φ` of those vertices and `faces` the faces
    /// around any of them. The rig file (schema 3) does not store it: a rig with moved
    /// neighbourhoods is refused by the writer.
    pub moved: Vec<(u32, f64)>,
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
    /// The jaw (docs/design.md, "The jaw"): a rotation of the lower face about the jaw
    /// joint, posed by the [`JAW_HANDLE`] entry of a pose. `None`: a rig without one.
    pub jaw: Option<Jaw>,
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
    /// Green coordinates, a hundred steps per cage.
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
    bake_with(face, spec, params, &mut |stage, done, total| {
        progress(stage, done, total);
        ControlFlow::Continue(())
    })
}

/// [`bake`] with a progress callback that may stop it: `progress(stage, done, total)`
/// is heard before every round of a cage's construction, twice per handle's weights and
/// a hundred times per cage's coordinates; answering `Break` ends the bake there with
/// [`RigError::Cancelled`].
pub fn bake_with(
    face: &TriMesh,
    spec: &[PadSpec],
    params: &BakeParams,
    progress: &mut dyn FnMut(BakeStage, usize, usize) -> ControlFlow<()>,
) -> Result<Rig, RigError> {
    face.validate()?;
    if !(params.movable_falloff.is_finite() && params.movable_falloff >= 0.0) {
        return Err(RigError::Spec(format!(
            "movable-border fall-off {} is not a non-negative number",
            params.movable_falloff
        )));
    }
    let n = face.positions.len();
    // Smoothed normals are needed at the handles only (cages and cutting planes), in
    // handle order (checked below before use).
    let points: Vec<SkinPoint> = spec.iter().flat_map(|p| p.handles.iter().map(|h| h.point)).collect();
    let normals = smoothed_normals_at_points(face, params.normal_radius, &points);

    // Handles, in template order, with their pads.
    let mut handles: Vec<Handle> = Vec::new();
    let mut by_name: HashMap<String, u32> = HashMap::new();
    let mut pads = Vec::with_capacity(spec.len());
    for (pi, p) in spec.iter().enumerate() {
        if let Some(&v) = p.vertices.iter().find(|&&v| v as usize >= n) {
            return Err(MeshError::NoSuchVertex { vertex: v, vertex_count: n }.into());
        }
        for h in &p.handles {
            if let Some(&v) = h.point.corners.iter().find(|&&v| v as usize >= n) {
                return Err(MeshError::NoSuchVertex { vertex: v, vertex_count: n }.into());
            }
            if let Some(why) = h.point.problem(n) {
                return Err(RigError::Spec(format!("handle `{}`: {why}", h.name)));
            }
            if by_name.insert(h.name.clone(), handles.len() as u32).is_some() {
                return Err(RigError::Spec(format!("handle name `{}` is used twice", h.name)));
            }
            handles.push(Handle {
                name: h.name.clone(),
                point: h.point,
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
    go_on(progress(BakeStage::Cages, 0, 2))?;
    let mut cages = Vec::new();
    for (ci, region) in [CageRegion::Upper, CageRegion::Lower].into_iter().enumerate() {
        let members: Vec<usize> = (0..handles.len()).filter(|&h| handles[h].cage == ci as u32).collect();
        let cage_handles: Vec<CageHandle> = members
            .iter()
            .map(|&h| {
                let rule = offset_rule(&spec[handles[h].pad as usize].name);
                CageHandle::new(
                    handles[h].name.clone(),
                    handles[h].point.at(&face.positions),
                    normals[h],
                    rule,
                )
            })
            .collect();
        let name = if ci == 0 { "upper" } else { "lower" };
        let built = build_cage_with(&cage_handles, region, &params.cage, Some(face), &mut || {
            progress(BakeStage::Cages, ci, 2)
        })
        .map_err(|source| match source {
            CageError::Cancelled => RigError::Cancelled,
            source => RigError::Cage { cage: name, source },
        })?;
        for (k, &h) in members.iter().enumerate() {
            handles[h].cage_vertex = built.handle_vertex[k];
        }
        cages.push(rig_cage(name, built)?);
        go_on(progress(BakeStage::Cages, ci + 1, 2))?;
    }

    // Weights per handle over its pad (geodesics inside the pad).
    let mut weights: Vec<(Vec<u32>, Vec<f64>)> = Vec::with_capacity(handles.len());
    // Per pad: its surface, region and geodesic solver (built once for its handles).
    let mut surfaces: HashMap<u32, (PadSurface, PadRegion, crate::geodesic::GeodesicSolver)> = HashMap::new();
    for (hi, h) in handles.iter().enumerate() {
        go_on(progress(BakeStage::Weights, hi, handles.len()))?;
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
                PadRegion {
                    vertices: p.vertices.clone(),
                    movable,
                    falloff: params.falloff,
                    movable_falloff: params.movable_falloff,
                },
                solver,
            ));
            go_on(progress(BakeStage::Weights, hi, handles.len()))?;
        }
        let (surface, region, solver) = &surfaces[&h.pad];
        let map = match h.point.as_vertex() {
            Some(v) => attenuation_with(solver, surface, region, v, normals[hi]),
            None => attenuation_at(solver, surface, region, &h.point, normals[hi]),
        }
        .map_err(|source| RigError::Attenuation { pad: p.name.clone(), source })?;
        let kept: Vec<(u32, f64)> =
            map.vertices.iter().copied().zip(map.weights).filter(|&(_, w)| w > 0.0).collect();
        weights.push(kept.into_iter().unzip());
    }
    go_on(progress(BakeStage::Weights, handles.len(), handles.len()))?;

    // Green coordinates of every weighted vertex, once per cage.
    let mut coordinates = vec![HandleCoordinates::default(); handles.len()];
    for (ci, rc) in cages.iter().enumerate() {
        // A hundred steps per cage (the coordinates of a 20k-vertex head take seconds).
        let steps = 100 * cages.len();
        go_on(progress(BakeStage::Coordinates, 100 * ci, steps))?;
        let members: Vec<usize> = (0..handles.len()).filter(|&h| handles[h].cage == ci as u32).collect();
        let mut points: Vec<u32> = members.iter().flat_map(|&h| weights[h].0.iter().copied()).collect();
        points.sort_unstable();
        points.dedup();
        let row: HashMap<u32, usize> = points.iter().enumerate().map(|(r, &v)| (v, r)).collect();
        // In chunks, a report before each (every point's coordinates are its own: the
        // table is the same as in one call).
        let at: Vec<DVec3> = points.iter().map(|&v| face.positions[v as usize]).collect();
        let chunk = at.len().div_ceil(COORDINATE_CHUNKS).max(1);
        let mut tables: Vec<CoordinateTable> = Vec::with_capacity(COORDINATE_CHUNKS);
        for (k, part) in at.chunks(chunk).enumerate() {
            go_on(progress(BakeStage::Coordinates, 100 * ci + 100 * k * chunk / at.len(), steps))?;
            tables.push(rc.cage.coordinates_many(part)?);
        }
        let around = faces_around(rc.cage.triangles(), rc.cage.vertex_count());
        for &h in &members {
            let k = handles[h].cage_vertex as usize;
            let faces = match params.field {
                HandleField::Green => around[k].clone(),
                HandleField::Vertex => Vec::new(),
            };
            let (vertices, w) = &weights[h];
            let mut c = HandleCoordinates {
                vertices: vertices.clone(),
                weights: w.clone(),
                phi: Vec::with_capacity(vertices.len()),
                faces: faces.clone(),
                psi: Vec::with_capacity(vertices.len() * faces.len()),
                moved: Vec::new(),
            };
            for v in vertices {
                let r = row[v];
                let (table, r) = (&tables[r / chunk], r % chunk);
                c.phi.push(table.phi(r)[k]);
                c.psi.extend(faces.iter().map(|&f| table.psi(r)[f as usize]));
            }
            handles[h].skin_factor = c.skin_factor(&handles[h].point);
            coordinates[h] = c;
        }
    }
    go_on(progress(BakeStage::Coordinates, 100 * cages.len(), 100 * cages.len()))?;

    Ok(Rig {
        rest: face.positions.clone(),
        triangles: face.triangles.clone(),
        pads,
        handles,
        cages,
        coordinates,
        jaw: None,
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

impl HandleCoordinates {
    /// How much of its cage vertex's move the skin point `point` follows: φ at a
    /// vertex (0 off these coordinates), `Σ_k b_k·W(c_k)·φ(c_k)` at a point of a triangle.
    pub fn skin_factor(&self, point: &SkinPoint) -> f64 {
        let at = |v: u32| self.vertices.iter().position(|&u| u == v);
        match point.as_vertex() {
            Some(v) => at(v).map_or(0.0, |i| self.phi[i]),
            None => (0..3)
                .filter_map(|k| {
                    at(point.corners[k]).map(|i| point.weights[k] * self.weights[i] * self.phi[i])
                })
                .sum(),
        }
    }

    /// `W_h(v)·Δ_h(v)` at the `i`-th vertex of these coordinates, `Δ_h(v) = φ_h(v)·δ +
    /// Σ_{j∋h} ψ_j(v)·(s'_j n'_j − n_j)`, with `dn` the normal changes of [`Rig::normal_change`].
    fn term_at(&self, i: usize, delta: DVec3, dn: &[DVec3]) -> DVec3 {
        let nf = self.faces.len();
        let mut d = delta * self.phi[i];
        for (j, n) in dn.iter().enumerate() {
            d += *n * self.psi[i * nf + j];
        }
        d * self.weights[i]
    }
}

impl Rig {
    /// A pose that moves every handle, handle `k` (rig order) by `offset(k)`.
    pub fn pose_of_all(&self, offset: impl Fn(usize) -> DVec3) -> Pose {
        Pose { offsets: self.handles.iter().enumerate().map(|(k, h)| (h.name.clone(), offset(k))).collect() }
    }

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
        let c = &self.coordinates[h];
        let share = |i: u32| -> f64 {
            if c.moved.is_empty() {
                f64::from(u8::from(i == k))
            } else {
                c.moved.iter().find(|&&(v, _)| v == i).map_or(0.0, |&(_, s)| s)
            }
        };
        c.faces
            .iter()
            .map(|&f| {
                let t = tris[f as usize];
                let rest = t.map(|i| verts[i as usize]);
                // Shares of 0 and 1 are `v` and `v + δ` exactly: the paper's rule, bit for bit.
                let moved = t.map(|i| {
                    let (v, s) = (verts[i as usize], share(i));
                    if s == 0.0 {
                        v
                    } else if s == 1.0 {
                        v + delta
                    } else {
                        v + delta * s
                    }
                });
                scaled_normal(rest, areas[f as usize], moved) - normals[f as usize]
            })
            .collect()
    }

    /// Adds `W_h·Δ_h` of handle `h` with offset `delta` to `out` (face vertices).
    fn add_handle(&self, h: usize, delta: DVec3, out: &mut [DVec3]) {
        let c = &self.coordinates[h];
        let dn = self.normal_change(h, delta);
        for (i, &v) in c.vertices.iter().enumerate() {
            out[v as usize] += c.term_at(i, delta, &dn);
        }
    }

    /// `W_h·Δ_h(δ)` of handle `h` at each vertex of its coordinates (the pose is `V0 + Σ_h`
    /// of these): the per-handle term the fit differentiates.
    pub(crate) fn handle_term(&self, h: usize, delta: DVec3) -> Vec<DVec3> {
        let c = &self.coordinates[h];
        let dn = self.normal_change(h, delta);
        (0..c.vertices.len()).map(|i| c.term_at(i, delta, &dn)).collect()
    }

    /// Displacement of one face vertex by handle `h` alone (`W_h(v)·Δ_h(v)`), zero off its pad.
    fn handle_displacement_at(&self, h: usize, delta: DVec3, vertex: u32) -> DVec3 {
        let c = &self.coordinates[h];
        let Some(i) = c.vertices.iter().position(|&v| v == vertex) else { return DVec3::ZERO };
        c.term_at(i, delta, &self.normal_change(h, delta))
    }

    /// Displacement of a skin point by handle `h` alone: its corners' displacements
    /// mixed by its weights (at a vertex, [`Rig::handle_displacement_at`] itself).
    fn handle_displacement_at_point(&self, h: usize, delta: DVec3, point: &SkinPoint) -> DVec3 {
        if let Some(v) = point.as_vertex() {
            return self.handle_displacement_at(h, delta, v);
        }
        let c = &self.coordinates[h];
        let rows: Vec<(usize, f64)> = (0..3)
            .filter_map(|k| {
                c.vertices.iter().position(|&v| v == point.corners[k]).map(|i| (i, point.weights[k]))
            })
            .collect();
        if rows.is_empty() {
            return DVec3::ZERO;
        }
        let dn = self.normal_change(h, delta);
        rows.iter().map(|&(i, b)| c.term_at(i, delta, &dn) * b).sum()
    }

    /// The offset of every handle under `pose`, in rig order (zero where the pose has none).
    pub(crate) fn resolve(&self, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        let mut deltas = vec![DVec3::ZERO; self.handles.len()];
        for (name, &d) in &pose.offsets {
            if name == JAW_HANDLE && self.jaw.is_some() {
                continue;
            }
            let h = self.handle_index(name).ok_or_else(|| RigError::UnknownHandle(name.clone()))?;
            if !d.is_finite() {
                return Err(RigError::NonFiniteOffset(name.clone()));
            }
            deltas[h] = d;
        }
        Ok(deltas)
    }

    /// The posed face: `V0 + Σ_h W_h·Δ_h`, handles summed in rig order, then the jaw's
    /// displacement `J` when the rig has a jaw and the pose turns it.
    pub fn deform(&self, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        let deltas = self.resolve(pose)?;
        let mut out = self.rest.clone();
        for (h, &d) in deltas.iter().enumerate() {
            if d != DVec3::ZERO {
                self.add_handle(h, d, &mut out);
            }
        }
        self.add_jaw(pose, &mut out)?;
        Ok(out)
    }

    /// Where grab `h`'s skin point is under `pose`: handle `h`'s, or the chin for the jaw
    /// ([`Rig::grab_count`]).
    pub fn skin_point(&self, pose: &Pose, h: usize) -> Result<DVec3, RigError> {
        let point = self.grab_point(h).ok_or_else(|| RigError::UnknownHandle(format!("#{h}")))?;
        self.point_at(pose, &point)
    }

    /// Where the face's surface point `point` is under `pose`.
    fn point_at(&self, pose: &Pose, point: &SkinPoint) -> Result<DVec3, RigError> {
        let deltas = self.resolve(pose)?;
        let mut p = point.at(&self.rest);
        for (g, &d) in deltas.iter().enumerate() {
            if d != DVec3::ZERO {
                p += self.handle_displacement_at_point(g, d, point);
            }
        }
        Ok(p + self.jaw_displacement_at_point(pose, point)?)
    }

    /// Direct manipulation: the offset of handle `h` that puts its skin point at
    /// `target`, the other offsets of `pose` unchanged (a 3×3 Newton solve with a
    /// finite-difference Jacobian; docs/design.md: the skin moves a fraction of the cage
    /// move, so the solve is required). Returns the offset and the residual distance.
    pub fn solve_handle(&self, pose: &Pose, h: usize, target: DVec3) -> Result<(DVec3, f64), RigError> {
        if self.is_jaw(h) {
            let mut still = pose.clone();
            still.offsets.remove(JAW_HANDLE);
            let chin = self.skin_point(&still, h)?;
            return self.solve_jaw(pose, chin, target);
        }
        if h >= self.handles.len() {
            return Err(RigError::UnknownHandle(format!("#{h}")));
        }
        if !target.is_finite() {
            return Err(RigError::NonFiniteOffset(self.handles[h].name.clone()));
        }
        let name = &self.handles[h].name;
        let mut others = pose.clone();
        let start = others.offsets.remove(name).unwrap_or(DVec3::ZERO);
        let point = self.handles[h].point;
        let base = self.skin_point(&others, h)?;
        let f = |d: DVec3| base + self.handle_displacement_at_point(h, d, &point) - target;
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

/// [`dome_fixture`]`(n)` baked with the default settings (the unit tests' rig).
#[cfg(test)]
pub(crate) fn dome_rig(n: usize) -> Rig {
    let (face, pads) = dome_fixture(n);
    bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("the dome bakes")
}

/// [`dome_fixture`]`(n)` baked with the paper's handle field ([`HandleField::Green`]).
#[cfg(test)]
pub(crate) fn dome_rig_green(n: usize) -> Rig {
    let (face, pads) = dome_fixture(n);
    let params = BakeParams { field: HandleField::Green, ..BakeParams::default() };
    bake(&face, &pads, &params, &mut |_, _, _| {}).expect("the dome bakes")
}

/// A pose of `(handle, offset)` entries (the unit tests' poses).
#[cfg(test)]
pub(crate) fn pose_of(entries: &[(&str, DVec3)]) -> Pose {
    Pose { offsets: entries.iter().map(|(k, v)| (k.to_string(), *v)).collect() }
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
        point: SkinPoint::vertex(at(i, j)),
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

mod baseline;
pub use baseline::{GcBaseline, GcParts};
mod reach;
pub use reach::{ReachError, ReachParams};
mod jaw;
pub use jaw::{Jaw, JawError, JawSpec, JAW_HANDLE};
mod moving;
pub use moving::MovingDeform;

#[cfg(test)]
mod tests;
