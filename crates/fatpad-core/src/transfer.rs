//! Carrying the fat pad template over onto a face of any topology (docs/transfer.md).
//!
//! **Why this file is long** (~1100 lines): one transfer in the steps listed below (closest
//! points, pads, movable borders matched to openings, handles, units), each step reading the
//! previous one's correspondence; being optimised at the time of writing, so not cut up.
//!
//! Input: the template face (its welded mesh, its pads as [`PadSpec`]s on its own
//! vertices, its expression units as per-vertex offsets), the template's vertices
//! fitted onto the user's surface (`deformed`, from a registration; the template's own
//! positions when the user's mesh is the template's surface remeshed), and the user's
//! welded mesh. Output: pads, handles and movable borders as [`PadSpec`]s on the
//! *user's* vertices (ready for [`crate::rig::bake`]) and the units as offsets of the
//! user's vertices. Nothing is resampled: the user's vertex order is kept.
//!
//! Per user vertex, the closest point of the deformed template (a triangle and
//! barycentric coordinates) is its correspondence. Then:
//! - **pads**: the pad indicator (1 on the template pad's vertices) interpolated at the
//!   correspondence, ≥ [`TransferParams::membership`]; each pad is kept as its largest
//!   edge-connected patch of pad triangles (islands are dropped and counted);
//! - **movable borders** on an opening (lips, eyelids): each template opening (a
//!   boundary loop holding movable vertices) is matched to a boundary loop of the
//!   user's mesh; the movable indicator is interpolated along the template loop at each
//!   user loop vertex. No matching loop (lips or eyelids fused in a sculpt): those
//!   borders become fixed and [`PadTransfer::fused`] says so. Movable borders not on
//!   an opening (HM08's nostril rims) go to the user pad's border vertices within half
//!   a rim edge of the template rim;
//! - **handles**: the closest point of the user pad's surface (its triangles) to the
//!   deformed template handle point, a triangle and barycentric weights (a vertex when
//!   it is on one); two handles of one cage never share a point (the second then takes
//!   the nearest free interior vertex);
//! - **units**: each corner's offset rotated by the fit's rotation round that template
//!   vertex (the least-squares rotation of the vertices within two edges of it, rest to
//!   deformed; [`TransferParams::rotate_units`]), then interpolated barycentrically. A
//!   triangle's own frame change is not used: where the registration lets a vertex slide
//!   (the free rims of the openings) its triangles shear, and their frames turn in the
//!   plane by the shear's angle (docs/transfer.md, "Units").
//!
//! User vertices farther than [`TransferParams::max_distance`] from the deformed
//! template, or facing away from it, correspond to nothing: static, no unit offset. A
//! closest point on an edge or a corner is held by every triangle meeting there, and a
//! vertex faces the surface when it faces one of them (`facing_holder`: on a fold of the
//! template the closest-point query may name any of them).

use std::collections::{HashMap, HashSet};
use std::ops::ControlFlow;

pub use glam::DMat3;
use glam::DVec3;

use crate::attenuation::PadSurface;
use crate::green::Cage;
use crate::hausdorff::closest_point_on_triangle;
use crate::hausdorff::TriangleBvh;
use crate::mesh::{MeshError, Topology, TriMesh};
use crate::rig::{HandleSpec, Jaw, PadSpec, Rig, RigCage, RigError, SkinPoint};

/// Why a transfer cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    /// The template's or the user's mesh is unusable.
    #[error("{which} mesh: {source}")]
    Mesh {
        /// `"template"`, `"deformed template"` or `"user"`.
        which: &'static str,
        /// Cause.
        source: MeshError,
    },
    /// `deformed` or a unit does not have one entry per template vertex.
    #[error("{what} has {found} entries for {expected} template vertices")]
    Count {
        /// What.
        what: String,
        /// Template vertices.
        expected: usize,
        /// Entries given.
        found: usize,
    },
    /// A pad of the template refers to a vertex the template does not have.
    #[error("template pad `{pad}`: vertex {vertex} out of range")]
    TemplatePad {
        /// Pad name.
        pad: String,
        /// The vertex.
        vertex: u32,
    },
    /// A pad has no triangle on the user's mesh: the mesh does not cover that part of the face.
    #[error("pad `{0}` came out empty: the mesh does not cover that part of the face")]
    EmptyPad(String),
    /// A pad has no interior vertex to put its handles on.
    #[error("pad `{0}` has no interior vertex for its handles (too coarse or too small there)")]
    NoHandleVertex(String),
    /// The progress callback of [`transfer_with`] answered `Break`.
    #[error("cancelled")]
    Cancelled,
}

/// The template side of a transfer.
#[derive(Clone, Copy, Debug)]
pub struct TemplateFace<'a> {
    /// The template's welded mesh at rest (the frame its units are in).
    pub mesh: &'a TriMesh,
    /// Its pads on its welded vertices.
    pub pads: &'a [PadSpec],
    /// Its expression units: a name and an offset per welded vertex.
    pub units: &'a [(String, Vec<DVec3>)],
}

/// Transfer settings; lengths in the meshes' units.
#[derive(Clone, Debug)]
pub struct TransferParams {
    /// User vertices farther than this from the deformed template correspond to
    /// nothing. Default 1 cm.
    pub max_distance: f64,
    /// Smallest cosine between a user vertex's normal and the normal of the template
    /// triangle it corresponds to (so the inside of a mouth does not take the lips'); of
    /// the triangles holding a closest point on an edge or a corner, the one facing it
    /// most. Default 0 (facing the same half-space).
    pub min_normal_dot: f64,
    /// Interpolated pad indicator at which a user vertex joins a pad. Default 0.75: a
    /// pad's area is its triangles with three pad corners, and an edge midpoint between
    /// a pad vertex and another has 0.5, so any refinement of the template's own
    /// triangles gets exactly the template's pad areas.
    pub membership: f64,
    /// A user boundary loop matches a template opening when the mean distance of
    /// each loop's vertices to the other loop is below this. Default 5 mm.
    pub opening_distance: f64,
    /// Rotate unit offsets by the fit's local rotation (see `unit_rotation_rings`).
    /// Default true.
    pub rotate_units: bool,
    /// The neighbourhood a template vertex's rotation is fitted over: the vertices
    /// within this many edges of it, rest → deformed (the least-squares rotation).
    /// Default 2.
    pub unit_rotation_rings: usize,
    /// Unit offsets shorter than this (metres, the template's frame) become zero: the
    /// rounding noise of interpolating and rotating a zero offset, and a fringe no one
    /// sees, which would otherwise be stored (a morph target is stored sparse, only
    /// the vertices it moves). Default 10 µm, 30 times below the 0.3 mm a unit must
    /// reproduce (measured on the 50k-vertex bench head: 2 % of the stored offsets).
    pub min_unit_offset: f64,
}

impl Default for TransferParams {
    fn default() -> Self {
        Self {
            max_distance: 0.01,
            min_normal_dot: 0.0,
            membership: 0.75,
            opening_distance: 0.005,
            rotate_units: true,
            unit_rotation_rings: 2,
            min_unit_offset: 1e-5,
        }
    }
}

/// Where a user vertex lands on the deformed template.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correspondence {
    /// The template triangle.
    pub triangle: u32,
    /// Barycentric coordinates on it (non-negative, summing to 1).
    pub bary: [f64; 3],
    /// Distance from the user vertex to the point.
    pub distance: f64,
    /// Whether the vertex takes part (near enough and facing the same way).
    pub matched: bool,
}

/// What happened to one pad.
#[derive(Clone, Debug, PartialEq)]
pub struct PadTransfer {
    /// Pad name.
    pub name: String,
    /// Vertices on the template.
    pub template_vertices: usize,
    /// Vertices on the user's mesh.
    pub vertices: usize,
    /// Vertices dropped because they were not on the pad's largest patch.
    pub dropped: usize,
    /// Movable-border vertices on the template and on the user's mesh.
    pub template_movable: usize,
    /// Movable-border vertices on the user's mesh.
    pub movable: usize,
    /// The pad's movable border was on an opening the user's mesh does not have
    /// (fused lips or eyelids): it is fixed.
    pub fused: bool,
}

/// What happened to one handle.
#[derive(Clone, Debug, PartialEq)]
pub struct HandleTransfer {
    /// Handle name.
    pub name: String,
    /// Its skin point on the user's mesh (a point of a pad triangle, or a vertex).
    pub point: SkinPoint,
    /// Distance from that point to the deformed template handle point.
    pub distance: f64,
}

/// A template opening and the user boundary loop it was matched to.
#[derive(Clone, Debug, PartialEq)]
pub struct OpeningMatch {
    /// Template vertices of the opening loop.
    pub template_loop: Vec<u32>,
    /// Pads with movable vertices on it.
    pub pads: Vec<String>,
    /// The matched user loop, if any.
    pub user_loop: Option<Vec<u32>>,
    /// Mean distance between the two loops (the larger way); infinite if none.
    pub distance: f64,
}

/// The result of [`transfer`].
#[derive(Clone, Debug)]
pub struct Transfer {
    /// Pads on the user's welded vertices, in template order, for [`crate::rig::bake`].
    pub pads: Vec<PadSpec>,
    /// Units as offsets of the user's welded vertices, in template order.
    pub units: Vec<(String, Vec<DVec3>)>,
    /// Per user vertex.
    pub correspondence: Vec<Correspondence>,
    /// Per pad, in template order.
    pub pad_report: Vec<PadTransfer>,
    /// Per handle, in template order.
    pub handle_report: Vec<HandleTransfer>,
    /// Template openings (boundary loops with movable vertices).
    pub openings: Vec<OpeningMatch>,
    /// Mean length of the template's movable-border edges over the user's (1 where
    /// either has none): how many user edges span one template edge along a border.
    pub border_edge_ratio: f64,
}

impl Transfer {
    /// `base` with the movable-border ramp measured in the user's edges, so it spans the
    /// same length on the skin as `base.movable_ramp_edges` template edges.
    pub fn bake_params(&self, base: &crate::rig::BakeParams) -> crate::rig::BakeParams {
        let edges = (base.movable_ramp_edges as f64 * self.border_edge_ratio).round();
        crate::rig::BakeParams {
            movable_ramp_edges: if edges.is_finite() {
                edges.clamp(1.0, 64.0) as usize
            } else {
                base.movable_ramp_edges
            },
            ..base.clone()
        }
    }
}

/// Mean length of the mesh edges whose two ends are movable in one pad.
fn movable_edge_length(mesh: &TriMesh, positions: &[DVec3], pads: &[PadSpec]) -> Option<f64> {
    let (mut sum, mut count) = (0.0, 0usize);
    for p in pads {
        let m: HashSet<u32> = p.movable_border.iter().copied().collect();
        if m.is_empty() {
            continue;
        }
        let mut seen = HashSet::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if m.contains(&a) && m.contains(&b) && seen.insert((a.min(b), a.max(b))) {
                    sum += (positions[a as usize] - positions[b as usize]).length();
                    count += 1;
                }
            }
        }
    }
    (count > 0).then(|| sum / count as f64)
}

/// Two handle points of one cage closer than this (metres) are the same place.
const SAME_POINT: f64 = 1e-9;

/// The handle point of `corners` with barycentric weights `bary`: weights under 10⁻⁹
/// (round-off of a closest point on an edge or a vertex) are 0, and a point with one
/// weight left is that vertex ([`SkinPoint::vertex`]), so a handle on a vertex of the
/// user's mesh is a vertex handle.
fn skin_point(corners: [u32; 3], bary: [f64; 3]) -> SkinPoint {
    let w = bary.map(|b| if b < 1e-9 { 0.0 } else { b });
    let sum = w[0] + w[1] + w[2];
    let kept = w.iter().filter(|&&b| b > 0.0).count();
    if kept <= 1 || sum.is_nan() || sum <= 0.0 {
        let k = (0..3).max_by(|&i, &j| bary[i].total_cmp(&bary[j])).unwrap_or(0);
        return SkinPoint::vertex(corners[k]);
    }
    SkinPoint { corners, weights: w.map(|b| b / sum) }
}

/// Barycentric coordinates of `p` (a point of the triangle) on `a, b, c`, clamped
/// non-negative and normalised; the nearest corner for a degenerate triangle.
pub fn barycentric(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> [f64; 3] {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
    let (d20, d21) = (v2.dot(v0), v2.dot(v1));
    let den = d00 * d11 - d01 * d01;
    if den.is_finite() && den > 1e-30 * (d00 * d11).max(f64::MIN_POSITIVE) {
        let v = (d11 * d20 - d01 * d21) / den;
        let w = (d00 * d21 - d01 * d20) / den;
        let l = [(1.0 - v - w).max(0.0), v.max(0.0), w.max(0.0)];
        let s = l[0] + l[1] + l[2];
        if s > 0.0 && s.is_finite() {
            return l.map(|x| x / s);
        }
    }
    let d = [a, b, c].map(|q| (q - p).length_squared());
    let k = (0..3).min_by(|&i, &j| d[i].total_cmp(&d[j])).unwrap_or(0);
    let mut l = [0.0; 3];
    l[k] = 1.0;
    l
}

fn triangle_normal(m: &[DVec3], t: [u32; 3]) -> DVec3 {
    let [a, b, c] = t.map(|i| m[i as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

/// Barycentric coordinates under this are round-off: the closest point lies on the
/// triangle's edge or corner (what [`closest_point_on_triangle`] returns off the
/// interior, recomputed by [`barycentric`], differs from 0 by about 10⁻¹⁴).
const ON_EDGE: f64 = 1e-9;

/// Of the template triangles holding the closest point `sp` (its triangle, or every
/// triangle round the edge or corner it lies on), the one facing the user vertex (normal
/// `n`) most, and whether it faces it ([`TransferParams::min_normal_dot`]).
///
/// A closest point on an edge or a corner is a tie between the triangles meeting there,
/// and the hierarchy returns any one of them. At a fold of the template (a mouth corner,
/// where the lip rolls in; an eye's corner) the triangles round the point face many ways,
/// so the one returned may face away from a user vertex lying on the surface
/// there: on the default face decimated to 2k vertices, three mouth-corner vertices 27 to
/// 87 µm from the template (closest points on a corner or an edge) faced away from the
/// triangle returned (cosines −0.04 and −0.80), took no unit offset and put mouthClose at
/// 0.329 mm RMS Hausdorff (docs/transfer.md, "Units"). The surface's normals at an edge or
/// a corner are those of all its triangles, so the vertex faces it when it faces one of
/// them; the point, and so every value interpolated at it, is the same on each.
fn facing_holder(
    topology: &Topology,
    tm: &TriMesh,
    deformed: &[DVec3],
    sp: &crate::hausdorff::SurfacePoint,
    n: DVec3,
    params: &TransferParams,
) -> (u32, bool) {
    if n == DVec3::ZERO {
        return (sp.triangle, true);
    }
    let cosine = |t: u32| triangle_normal(deformed, tm.triangles[t as usize]).dot(n);
    let own = cosine(sp.triangle);
    if own >= params.min_normal_dot {
        return (sp.triangle, true);
    }
    let t = tm.triangles[sp.triangle as usize];
    let [a, b, c] = t.map(|i| deformed[i as usize]);
    let bary = barycentric(sp.point, a, b, c);
    let zero: Vec<usize> = (0..3).filter(|&k| bary[k] < ON_EDGE).collect();
    let holders: &[u32] = match zero.as_slice() {
        // On the edge opposite corner k.
        [k] => {
            let (u, v) = (t[(k + 1) % 3], t[(k + 2) % 3]);
            topology.edge_triangles.get(&(u.min(v), u.max(v))).map_or(&[], Vec::as_slice)
        }
        // On the corner left.
        [i, j] => topology.vertex_triangles.get(t[3 - i - j] as usize).map_or(&[], Vec::as_slice),
        _ => &[],
    };
    let best =
        holders
            .iter()
            .map(|&h| (h, cosine(h)))
            .fold((sp.triangle, own), |best, x| if x.1 > best.1 { x } else { best });
    (best.0, best.1 >= params.min_normal_dot)
}

/// Carries the template over onto the user's mesh (module documentation).
pub fn transfer(
    template: &TemplateFace<'_>,
    deformed: &[DVec3],
    user: &TriMesh,
    params: &TransferParams,
) -> Result<Transfer, TransferError> {
    transfer_with(template, deformed, user, params, &mut |_, _| ControlFlow::Continue(()))
}

/// Steps [`transfer_with`] reports for a template of `pads` pads: the correspondence,
/// each pad's patch, the openings, each pad's movable border, each pad's handles, the
/// units' rotations and the units.
pub fn transfer_steps(pads: usize) -> usize {
    4 + 3 * pads
}

/// [`transfer`], reporting `progress(done, total)` after each of its
/// [`transfer_steps`] steps; answering `Break` stops it with [`TransferError::Cancelled`].
pub fn transfer_with(
    template: &TemplateFace<'_>,
    deformed: &[DVec3],
    user: &TriMesh,
    params: &TransferParams,
    progress: &mut dyn FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<Transfer, TransferError> {
    let total = transfer_steps(template.pads.len());
    let mut done = 0;
    let mut step = || {
        done += 1;
        match progress(done.min(total), total) {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(()) => Err(TransferError::Cancelled),
        }
    };
    let tm = template.mesh;
    tm.validate().map_err(|source| TransferError::Mesh { which: "template", source })?;
    user.validate().map_err(|source| TransferError::Mesh { which: "user", source })?;
    let nt = tm.positions.len();
    if deformed.len() != nt {
        return Err(TransferError::Count {
            what: "the deformed template".into(),
            expected: nt,
            found: deformed.len(),
        });
    }
    for (name, u) in template.units {
        if u.len() != nt {
            return Err(TransferError::Count {
                what: format!("unit `{name}`"),
                expected: nt,
                found: u.len(),
            });
        }
    }
    for p in template.pads {
        let bad =
            p.vertices.iter().chain(&p.movable_border).chain(p.handles.iter().flat_map(|h| &h.point.corners));
        if let Some(&v) = bad.into_iter().find(|&&v| v as usize >= nt) {
            return Err(TransferError::TemplatePad { pad: p.name.clone(), vertex: v });
        }
    }
    let dmesh = TriMesh::new(deformed.to_vec(), tm.triangles.clone());
    let bvh = TriangleBvh::new(&dmesh)
        .map_err(|source| TransferError::Mesh { which: "deformed template", source })?;

    // Correspondence of every user vertex.
    let user_normals = user.vertex_normals();
    let template_topology = Topology::new(tm);
    // Consecutive vertices of a mesh are mostly neighbours: each query starts from the
    // previous vertex's triangle.
    let mut hint = None;
    let correspondence: Vec<Correspondence> = user
        .positions
        .iter()
        .zip(&user_normals)
        .map(|(&p, &n)| {
            let sp = bvh.closest_point_hinted(p, hint);
            hint = Some(sp.triangle);
            let (triangle, facing) = facing_holder(&template_topology, tm, deformed, &sp, n, params);
            let t = tm.triangles[triangle as usize];
            let [a, b, c] = t.map(|i| deformed[i as usize]);
            Correspondence {
                triangle,
                bary: barycentric(sp.point, a, b, c),
                distance: sp.distance,
                matched: sp.distance <= params.max_distance && facing,
            }
        })
        .collect();
    step()?;
    let interpolate = |c: &Correspondence, f: &dyn Fn(u32) -> f64| -> f64 {
        let t = tm.triangles[c.triangle as usize];
        (0..3).map(|k| c.bary[k] * f(t[k])).sum()
    };

    let user_topology = Topology::new(user);
    let user_loops = user_topology.boundary_loops(user);
    let template_loops = template_topology.boundary_loops(tm);

    // Pads: interpolated indicator, largest edge-connected patch.
    let mut pads: Vec<PadSpec> = Vec::with_capacity(template.pads.len());
    let mut pad_report = Vec::with_capacity(template.pads.len());
    for p in template.pads {
        step()?;
        let members: HashSet<u32> = p.vertices.iter().copied().collect();
        let chosen: Vec<bool> = correspondence
            .iter()
            .map(|c| {
                c.matched
                    && interpolate(c, &|v| f64::from(u8::from(members.contains(&v)))) >= params.membership
            })
            .collect();
        let (kept, total) = largest_patch(user, &chosen);
        if kept.is_empty() {
            return Err(TransferError::EmptyPad(p.name.clone()));
        }
        pad_report.push(PadTransfer {
            name: p.name.clone(),
            template_vertices: p.vertices.len(),
            vertices: kept.len(),
            dropped: total - kept.len(),
            template_movable: p.movable_border.len(),
            movable: 0,
            fused: false,
        });
        pads.push(PadSpec {
            name: p.name.clone(),
            cage: p.cage,
            vertices: kept,
            movable_border: vec![],
            handles: vec![],
        });
    }

    // Openings: template loops holding movable vertices, matched to user loops.
    let mut on_template_loop: HashMap<u32, usize> = HashMap::new();
    for (l, lp) in template_loops.iter().enumerate() {
        for &v in lp {
            on_template_loop.insert(v, l);
        }
    }
    let mut openings = Vec::new();
    let mut opening_of_loop: HashMap<usize, usize> = HashMap::new();
    for (l, lp) in template_loops.iter().enumerate() {
        let with: Vec<String> = template
            .pads
            .iter()
            .filter(|p| p.movable_border.iter().any(|v| on_template_loop.get(v) == Some(&l)))
            .map(|p| p.name.clone())
            .collect();
        if with.is_empty() {
            continue;
        }
        let tpoints: Vec<DVec3> = lp.iter().map(|&v| deformed[v as usize]).collect();
        let mut best: Option<(usize, f64)> = None;
        for (u, ul) in user_loops.iter().enumerate() {
            let upoints: Vec<DVec3> = ul.iter().map(|&v| user.positions[v as usize]).collect();
            let d = mean_distance_to_polyline(&tpoints, &upoints)
                .max(mean_distance_to_polyline(&upoints, &tpoints));
            if d < params.opening_distance && best.is_none_or(|(_, bd)| d < bd) {
                best = Some((u, d));
            }
        }
        opening_of_loop.insert(l, openings.len());
        openings.push(OpeningMatch {
            template_loop: lp.clone(),
            pads: with,
            user_loop: best.map(|(u, _)| user_loops[u].clone()),
            distance: best.map_or(f64::INFINITY, |(_, d)| d),
        });
    }

    step()?;

    // Movable borders.
    for (pi, p) in template.pads.iter().enumerate() {
        step()?;
        if p.movable_border.is_empty() {
            continue;
        }
        let movable: HashSet<u32> = p.movable_border.iter().copied().collect();
        let in_pad: HashSet<u32> = pads[pi].vertices.iter().copied().collect();
        let mut out: Vec<u32> = Vec::new();
        // On openings.
        let mut loops_used: Vec<usize> =
            p.movable_border.iter().filter_map(|v| on_template_loop.get(v).copied()).collect();
        loops_used.sort_unstable();
        loops_used.dedup();
        for l in loops_used {
            let opening = &openings[opening_of_loop[&l]];
            let Some(ul) = &opening.user_loop else {
                pad_report[pi].fused = true;
                continue;
            };
            let tl = &opening.template_loop;
            let tpoints: Vec<DVec3> = tl.iter().map(|&v| deformed[v as usize]).collect();
            let ind: Vec<f64> = tl.iter().map(|v| f64::from(u8::from(movable.contains(v)))).collect();
            for &v in ul.iter().filter(|v| in_pad.contains(v)) {
                let (seg, t) = nearest_on_closed_polyline(user.positions[v as usize], &tpoints);
                let m = ind[seg] * (1.0 - t) + ind[(seg + 1) % ind.len()] * t;
                if m >= params.membership {
                    out.push(v);
                }
            }
        }
        // Off openings (rims of closed pits): the pad border near the template rim.
        let rim: Vec<u32> =
            p.movable_border.iter().copied().filter(|v| !on_template_loop.contains_key(v)).collect();
        if !rim.is_empty() {
            let rim_set: HashSet<u32> = rim.iter().copied().collect();
            let mut segments: Vec<(DVec3, DVec3)> = Vec::new();
            for t in &tm.triangles {
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    if a < b && rim_set.contains(&a) && rim_set.contains(&b) {
                        segments.push((deformed[a as usize], deformed[b as usize]));
                    }
                }
            }
            let mean_edge = if segments.is_empty() {
                0.0
            } else {
                segments.iter().map(|(a, b)| (*a - *b).length()).sum::<f64>() / segments.len() as f64
            };
            let tolerance = 0.5 * mean_edge.max(1e-9);
            let on_user_loop: HashSet<u32> = user_loops.iter().flatten().copied().collect();
            if let Ok(surface) = PadSurface::new(user, &pads[pi].vertices) {
                for (k, &b) in surface.border_vertices().iter().enumerate() {
                    let v = surface.to_face[k];
                    if !b || on_user_loop.contains(&v) {
                        continue;
                    }
                    let q = user.positions[v as usize];
                    let d = segments
                        .iter()
                        .map(|&(a, b)| (segment_point(q, a, b) - q).length())
                        .chain(rim.iter().map(|&r| (deformed[r as usize] - q).length()))
                        .fold(f64::INFINITY, f64::min);
                    if d <= tolerance {
                        out.push(v);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        pad_report[pi].movable = out.len();
        pads[pi].movable_border = out;
    }

    // Handles: the closest point of the pad's surface, never shared within a cage.
    let mut taken: Vec<(u8, DVec3)> = Vec::new();
    let mut handle_report = Vec::new();
    for (pi, p) in template.pads.iter().enumerate() {
        step()?;
        let surface =
            PadSurface::new(user, &pads[pi].vertices).map_err(|_| TransferError::EmptyPad(p.name.clone()))?;
        let border = surface.border_vertices();
        let cage = u8::from(p.cage == crate::cage::CageRegion::Lower);
        for h in &p.handles {
            let target = h.point.at(deformed);
            let free = |q: DVec3| !taken.iter().any(|&(c, t)| c == cage && (t - q).length() <= SAME_POINT);
            let closest = surface
                .mesh
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|k| surface.mesh.positions[k as usize]);
                    let q = closest_point_on_triangle(target, a, b, c);
                    (*t, q, (q - target).length())
                })
                .min_by(|a, b| a.2.total_cmp(&b.2))
                .filter(|&(_, q, _)| free(q));
            let point = match closest {
                Some((t, q, _)) => {
                    let [a, b, c] = t.map(|k| surface.mesh.positions[k as usize]);
                    skin_point(t.map(|k| surface.to_face[k as usize]), barycentric(q, a, b, c))
                }
                None => {
                    // The place is taken: the nearest free interior vertex.
                    let v = (0..surface.to_face.len())
                        .filter(|&k| !border[k])
                        .map(|k| surface.to_face[k])
                        .filter(|&v| free(user.positions[v as usize]))
                        .min_by(|&a, &b| {
                            let d = |v: u32| (user.positions[v as usize] - target).length();
                            d(a).total_cmp(&d(b))
                        })
                        .ok_or_else(|| TransferError::NoHandleVertex(p.name.clone()))?;
                    SkinPoint::vertex(v)
                }
            };
            let at = point.at(&user.positions);
            taken.push((cage, at));
            handle_report.push(HandleTransfer {
                name: h.name.clone(),
                point,
                distance: (at - target).length(),
            });
            pads[pi].handles.push(HandleSpec { name: h.name.clone(), point, twin: h.twin.clone() });
        }
    }

    // Units: each corner's offset rotated by its vertex's fitted rotation, then
    // interpolated barycentrically.
    let rotations = if params.rotate_units {
        vertex_rotations(tm, deformed, params.unit_rotation_rings)
    } else {
        vec![DMat3::IDENTITY; nt]
    };
    step()?;
    let units = template
        .units
        .iter()
        .map(|(name, offsets)| {
            let per_user = correspondence
                .iter()
                .map(|c| {
                    if !c.matched {
                        return DVec3::ZERO;
                    }
                    let t = tm.triangles[c.triangle as usize];
                    let o: DVec3 =
                        (0..3).map(|k| rotations[t[k] as usize] * offsets[t[k] as usize] * c.bary[k]).sum();
                    if o.length() < params.min_unit_offset {
                        DVec3::ZERO
                    } else {
                        o
                    }
                })
                .collect();
            (name.clone(), per_user)
        })
        .collect();

    step()?;
    let border_edge_ratio = match (
        movable_edge_length(tm, deformed, template.pads),
        movable_edge_length(user, &user.positions, &pads),
    ) {
        (Some(t), Some(u)) if u > 0.0 => t / u,
        _ => 1.0,
    };
    Ok(Transfer { pads, units, correspondence, pad_report, handle_report, openings, border_edge_ratio })
}

/// Per template vertex, the rotation that best carries the vertices within `rings`
/// edges of it from rest to deformed: the least-squares rotation (Kabsch's, as Horn's
/// [`crate::register::fit_rigid`] gives it), taken as the orthogonal polar factor of
/// the cross-covariance `Σ d′ s′ᵀ` (centred deformed and rest positions) by Newton's
/// iteration, a few 3×3 inversions where Horn's 4×4 eigenproblem took about 50 µs a
/// vertex (0.17 s of CPU a rig). A surface patch is nearly flat, so the covariance is nearly
/// of rank 2; the vertex's normals (rest and deformed), weighted by the patch's spread,
/// make it full rank. The identity where the result is not a proper rotation (a patch
/// folded over, or degenerate).
fn vertex_rotations(mesh: &TriMesh, deformed: &[DVec3], rings: usize) -> Vec<DMat3> {
    let n = mesh.positions.len();
    let rest_normals = mesh.vertex_normals();
    let deformed_normals = TriMesh::new(deformed.to_vec(), mesh.triangles.clone()).vertex_normals();
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
        }
    }
    for l in &mut neighbours {
        l.sort_unstable();
        l.dedup();
    }
    let mut stamp = vec![usize::MAX; n];
    let mut ring: Vec<u32> = Vec::new();
    (0..n)
        .map(|v| {
            ring.clear();
            ring.push(v as u32);
            stamp[v] = v;
            let mut start = 0;
            for _ in 0..rings {
                let end = ring.len();
                for i in start..end {
                    for &w in &neighbours[ring[i] as usize] {
                        if stamp[w as usize] != v {
                            stamp[w as usize] = v;
                            ring.push(w);
                        }
                    }
                }
                start = end;
            }
            let k = ring.len() as f64;
            let cs = ring.iter().map(|&w| mesh.positions[w as usize]).sum::<DVec3>() / k;
            let cd = ring.iter().map(|&w| deformed[w as usize]).sum::<DVec3>() / k;
            let mut m = DMat3::ZERO;
            let mut spread = 0.0;
            for &w in &ring {
                let (s, d) = (mesh.positions[w as usize] - cs, deformed[w as usize] - cd);
                m += outer(d, s);
                spread += s.length_squared();
            }
            m += outer(deformed_normals[v], rest_normals[v]) * (spread / k);
            polar_rotation(m).unwrap_or(DMat3::IDENTITY)
        })
        .collect()
}

/// `a bᵀ`.
fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// The orthogonal polar factor of `m` (the rotation `R` maximising `tr(Rᵀ m)`) by
/// Newton's iteration `X ← (X + X⁻ᵀ)/2` (Higham, *Computing the polar decomposition —
/// with applications*, 1986), or `None` when `m` is (nearly) singular, the iteration
/// ends off an orthogonal matrix, or the factor is a reflection.
fn polar_rotation(m: DMat3) -> Option<DMat3> {
    let norm = |x: DMat3| x.to_cols_array().iter().map(|c| c * c).sum::<f64>().sqrt();
    let size = norm(m);
    if !size.is_finite() || size <= 0.0 {
        return None;
    }
    let mut x = m * (3f64.sqrt() / size);
    for _ in 0..40 {
        let det = x.determinant();
        if !det.is_finite() || det.abs() <= 1e-12 {
            return None;
        }
        let next = (x + x.inverse().transpose()) * 0.5;
        let step = norm(next - x);
        x = next;
        if step < 1e-12 {
            break;
        }
    }
    let off = norm(x.transpose() * x - DMat3::IDENTITY);
    (x.determinant() > 0.0 && off < 1e-9).then_some(x)
}

/// The vertices of the largest (by area) edge-connected patch of triangles whose
/// corners are all chosen, ascending, and the number of chosen vertices.
fn largest_patch(mesh: &TriMesh, chosen: &[bool]) -> (Vec<u32>, usize) {
    let total = chosen.iter().filter(|&&c| c).count();
    let tris: Vec<usize> = (0..mesh.triangles.len())
        .filter(|&t| mesh.triangles[t].iter().all(|&v| chosen[v as usize]))
        .collect();
    let mut parent: Vec<usize> = (0..tris.len()).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let mut by_edge: HashMap<(u32, u32), usize> = HashMap::new();
    for (k, &t) in tris.iter().enumerate() {
        let tri = mesh.triangles[t];
        for e in 0..3 {
            let (a, b) = (tri[e], tri[(e + 1) % 3]);
            match by_edge.entry((a.min(b), a.max(b))) {
                std::collections::hash_map::Entry::Occupied(o) => {
                    let (ra, rb) = (find(&mut parent, *o.get()), find(&mut parent, k));
                    parent[ra] = rb;
                }
                std::collections::hash_map::Entry::Vacant(slot) => {
                    slot.insert(k);
                }
            }
        }
    }
    let mut area: HashMap<usize, f64> = HashMap::new();
    for (k, &t) in tris.iter().enumerate() {
        let [a, b, c] = mesh.triangles[t].map(|v| mesh.positions[v as usize]);
        *area.entry(find(&mut parent, k)).or_default() += 0.5 * (b - a).cross(c - a).length();
    }
    let Some(root) = area.iter().max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(a.0))).map(|(&r, _)| r) else {
        return (Vec::new(), total);
    };
    let mut out: Vec<u32> = Vec::new();
    for (k, &t) in tris.iter().enumerate() {
        if find(&mut parent, k) == root {
            out.extend(mesh.triangles[t]);
        }
    }
    out.sort_unstable();
    out.dedup();
    (out, total)
}

/// The point of segment `a b` nearest to `p`.
fn segment_point(p: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    let d = b - a;
    let dd = d.length_squared();
    let t = if dd > 0.0 { ((p - a).dot(d) / dd).clamp(0.0, 1.0) } else { 0.0 };
    a + d * t
}

/// Mean distance of `points` to the closed polyline through `line`.
fn mean_distance_to_polyline(points: &[DVec3], line: &[DVec3]) -> f64 {
    if points.is_empty() || line.is_empty() {
        return f64::INFINITY;
    }
    let sum: f64 = points
        .iter()
        .map(|&p| {
            let (s, t) = nearest_on_closed_polyline(p, line);
            let q = line[s].lerp(line[(s + 1) % line.len()], t);
            (q - p).length()
        })
        .sum();
    sum / points.len() as f64
}

/// The segment (from vertex `s` to `s + 1`, closed) of the polyline nearest to `p`,
/// and the parameter of the nearest point on it.
fn nearest_on_closed_polyline(p: DVec3, line: &[DVec3]) -> (usize, f64) {
    let n = line.len();
    let mut best = (0, 0.0, f64::INFINITY);
    for s in 0..n {
        let (a, b) = (line[s], line[(s + 1) % n]);
        let d = b - a;
        let dd = d.length_squared();
        let t = if dd > 0.0 { ((p - a).dot(d) / dd).clamp(0.0, 1.0) } else { 0.0 };
        let q = a + d * t;
        let dist = (q - p).length_squared();
        if dist < best.2 {
            best = (s, t, dist);
        }
    }
    (best.0, best.1)
}

pub use crate::register::Similarity;

fn proper_similarity(s: &Similarity) -> bool {
    let r = s.rotation;
    s.is_valid()
        && (r * r.transpose() - DMat3::IDENTITY).to_cols_array().iter().all(|x| x.abs() < 1e-9)
        && (r.determinant() - 1.0).abs() < 1e-9
}

/// A rig baked in one frame moved into another: `frame` maps the frame it was baked
/// in to the new one, and `rest` are the rest positions in the new frame (the file's
/// own, kept bit for bit). Cage vertices are mapped, ψ scales with the length unit, φ
/// and the weights are unchanged: Green coordinates are similarity-invariant, so a
/// pose offset `δ'` in the new frame deforms exactly as `frame⁻¹(δ')` did in the old.
pub fn map_rig(rig: Rig, frame: &Similarity, rest: Vec<DVec3>) -> Result<Rig, RigError> {
    if rest.len() != rig.rest.len() {
        return Err(RigError::Spec(format!(
            "{} rest positions for a rig of {} vertices",
            rest.len(),
            rig.rest.len()
        )));
    }
    if !proper_similarity(frame) {
        return Err(RigError::Spec("the frame is not a proper similarity".into()));
    }
    let cages = rig
        .cages
        .into_iter()
        .map(|rc| {
            let vertices = rc.cage.vertices().iter().map(|&p| frame.apply(p)).collect();
            let cage = Cage::new(TriMesh::new(vertices, rc.cage.triangles().to_vec()))?;
            Ok(RigCage { name: rc.name, cage, fixed: rc.fixed })
        })
        .collect::<Result<Vec<_>, RigError>>()?;
    let coordinates = rig
        .coordinates
        .into_iter()
        .map(|mut c| {
            for x in &mut c.psi {
                *x *= frame.scale;
            }
            c
        })
        .collect();
    // The jaw turns about the mapped pivot and axes; its weights are per vertex.
    let jaw = rig.jaw.map(|j| Jaw {
        pivot: frame.apply(j.pivot),
        axes: j.axes.map(|a| (frame.rotation * a).normalize()),
        ..j
    });
    Ok(Rig { rest, triangles: rig.triangles, pads: rig.pads, handles: rig.handles, cages, coordinates, jaw })
}

/// Sub-triangles per edge of each triangle in [`pad_area_jaccard`]'s lattice (16 samples per triangle).
const JACCARD_LATTICE: usize = 4;

/// The Jaccard index `|a ∩ b| / |a ∪ b|` of two pad regions on two meshes of the same
/// surface: region `a` given by its vertices on mesh `ma`, `b` by its vertices on
/// `mb`.
///
/// A pad given as a vertex set covers, on its mesh, the part of the surface where its
/// indicator (1 on its vertices, 0 elsewhere, linear over each triangle) is at least
/// ½: the region its vertices' triangles deform, with its border halfway between a
/// pad vertex and the next vertex out. Measured so, a region's area does not depend on
/// the mesh's density (counting whole triangles with three pad corners instead shrinks
/// a pad by half an edge all round, far more on a coarse mesh than on a fine one, and
/// penalises a coarse head for its edges rather than for where its pad lies). Each
/// triangle is cut into a lattice of 16 sub-triangles whose centroids are tested: in
/// `a` by `a`'s indicator there, in `b` by `b`'s indicator at the closest point of
/// `mb`, and the other way round; the shared area is the mean of the two directions.
pub fn pad_area_jaccard(ma: &TriMesh, a: &[u32], mb: &TriMesh, b: &[u32]) -> Result<f64, MeshError> {
    let indicator = |m: &TriMesh, vs: &[u32]| -> Vec<f64> {
        let mut x = vec![0.0; m.positions.len()];
        for &v in vs {
            if let Some(slot) = x.get_mut(v as usize) {
                *slot = 1.0;
            }
        }
        x
    };
    let (xa, xb) = (indicator(ma, a), indicator(mb, b));
    let (bvh_a, bvh_b) = (TriangleBvh::new(ma)?, TriangleBvh::new(mb)?);
    // (area of `from`'s region, the part of it inside `to`'s region).
    let inside = |from: &TriMesh, xf: &[f64], to: &TriMesh, bvh: &TriangleBvh, xt: &[f64]| -> (f64, f64) {
        let (mut total, mut shared) = (0.0, 0.0);
        let s = JACCARD_LATTICE;
        let cell = 1.0 / (s * s) as f64;
        let mut hint = None;
        for tri in &from.triangles {
            let c = tri.map(|v| xf[v as usize]);
            if c.iter().all(|&x| x == 0.0) {
                continue;
            }
            let [p, q, r] = tri.map(|v| from.positions[v as usize]);
            let area = 0.5 * (q - p).cross(r - p).length() * cell;
            // Centroids of the s² lattice sub-triangles, in barycentric coordinates.
            for i in 0..s {
                for j in 0..s - i {
                    let mut centroids = vec![[(3 * i + 1) as f64, (3 * j + 1) as f64]];
                    if i + j + 1 < s {
                        centroids.push([(3 * i + 2) as f64, (3 * j + 2) as f64]);
                    }
                    for [u, v] in centroids {
                        let (u, v) = (u / (3 * s) as f64, v / (3 * s) as f64);
                        let w = [1.0 - u - v, u, v];
                        if w[0] * c[0] + w[1] * c[1] + w[2] * c[2] < 0.5 {
                            continue;
                        }
                        total += area;
                        let point = w[0] * p + w[1] * q + w[2] * r;
                        let hit = bvh.closest_point_hinted(point, hint);
                        hint = Some(hit.triangle);
                        let t = to.triangles[hit.triangle as usize];
                        let [ta, tb, tc] = t.map(|k| to.positions[k as usize]);
                        let bw = barycentric(hit.point, ta, tb, tc);
                        if (0..3).map(|k| bw[k] * xt[t[k] as usize]).sum::<f64>() >= 0.5 {
                            shared += area;
                        }
                    }
                }
            }
        }
        (total, shared)
    };
    let (area_a, a_in_b) = inside(ma, &xa, mb, &bvh_b, &xb);
    let (area_b, b_in_a) = inside(mb, &xb, ma, &bvh_a, &xa);
    let shared = 0.5 * (a_in_b + b_in_a);
    let union = area_a + area_b - shared;
    Ok(if union > 0.0 { shared / union } else { 1.0 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::remesh::subdivide;
    use crate::rig::{bake, dome_fixture, BakeParams, Pose};

    /// The dome with a slot cut between the lower pads' movable rows and the upper pads
    /// (an opening), and a unit that lifts the lower half.
    type Units = Vec<(String, Vec<DVec3>)>;

    fn dome_with_mouth() -> (TriMesh, Vec<PadSpec>, Units) {
        let (face, pads) = dome_fixture(41);
        // Remove the triangles of the grid row strip between rows 19 and 20, columns 8..32.
        let n = 41u32;
        let triangles: Vec<[u32; 3]> = face
            .triangles
            .iter()
            .copied()
            .filter(|t| {
                let rows: Vec<u32> = t.iter().map(|v| v / n).collect();
                let cols: Vec<u32> = t.iter().map(|v| v % n).collect();
                let in_slot = rows.iter().all(|&r| (19..=20).contains(&r))
                    && cols.iter().all(|&c| (8..=32).contains(&c));
                !in_slot
            })
            .collect();
        let face = TriMesh::new(face.positions, triangles);
        let unit =
            face.positions.iter().map(|p| DVec3::new(0.0, 0.004 * (-p.y / 0.08).max(0.0), 0.0)).collect();
        (face, pads, vec![("jawOpen".to_string(), unit)])
    }

    fn movable_on_slot(face: &TriMesh, pads: &mut [PadSpec]) {
        // The lower pads' movable rows are on the slot's lower edge (row 19, columns 8..32).
        let loops = Topology::new(face).boundary_loops(face);
        let on_loop: HashSet<u32> = loops.iter().filter(|l| l.len() < 100).flatten().copied().collect();
        for p in pads.iter_mut() {
            p.movable_border.retain(|v| on_loop.contains(v));
        }
    }

    #[test]
    fn the_identity_transfer_gives_the_template_back() {
        let (face, mut pads, units) = dome_with_mouth();
        movable_on_slot(&face, &mut pads);
        assert!(pads.iter().any(|p| !p.movable_border.is_empty()));
        let t = TemplateFace { mesh: &face, pads: &pads, units: &units };
        let out = transfer(&t, &face.positions, &face, &TransferParams::default()).expect("transfer");
        for (a, b) in out.pads.iter().zip(&pads) {
            let mut want = b.vertices.clone();
            want.sort_unstable();
            assert_eq!(a.vertices, want, "pad {}", a.name);
            let mut m = b.movable_border.clone();
            m.sort_unstable();
            assert_eq!(a.movable_border, m, "pad {} movable", a.name);
            for (ha, hb) in a.handles.iter().zip(&b.handles) {
                assert_eq!((ha.point, &ha.twin), (hb.point, &hb.twin));
            }
        }
        for (v, o) in out.units[0].1.iter().enumerate() {
            assert!((*o - units[0].1[v]).length() < 1e-12, "vertex {v}");
        }
        assert!(out.openings.iter().all(|o| o.user_loop.is_some()));
        assert!(out.pad_report.iter().all(|p| !p.fused && p.dropped == 0));
    }

    /// A registration's free vertex may slide along the surface (the openings' rims are
    /// free, docs/registration.md): the triangles round it shear, and each one's own
    /// frame change turns in the plane by up to the shear's angle (about 22° here). The
    /// units turn with the fit's rotation over the neighbourhood instead: the head's
    /// turn, within a few degrees, however the triangles under the slide shear.
    #[test]
    fn units_turn_with_the_fit_not_with_a_sheared_triangle() {
        let (face, pads, units) = dome_with_mouth();
        let turn = DMat3::from_axis_angle(DVec3::new(0.3, 1.0, 0.2).normalize(), 25f64.to_radians());
        // Row 18, column 20: just under the slot's rim, where the unit moves the skin.
        let slid = 18 * 41 + 20;
        let edge = (face.positions[slid + 1] - face.positions[slid]).length();
        let mut deformed = face.positions.clone();
        deformed[slid].x += 0.4 * edge;
        let deformed: Vec<DVec3> = deformed.iter().map(|&p| turn * p).collect();
        let user = TriMesh::new(face.positions.iter().map(|&p| turn * p).collect(), face.triangles.clone());
        let t = TemplateFace { mesh: &face, pads: &pads, units: &units };
        let plain = TransferParams { rotate_units: false, ..TransferParams::default() };
        let unturned = transfer(&t, &deformed, &user, &plain).expect("transfer");
        let out = transfer(&t, &deformed, &user, &TransferParams::default()).expect("transfer");
        let (mut compared, mut worst) = (0, 0.0f64);
        for (got, u) in out.units[0].1.iter().zip(&unturned.units[0].1) {
            if *got == DVec3::ZERO {
                continue;
            }
            let want = turn * *u;
            let angle = got.normalize().dot(want.normalize()).clamp(-1.0, 1.0).acos().to_degrees();
            worst = worst.max(angle);
            assert!((*got - want).length() <= 0.05 * want.length(), "{got} vs {want}");
            compared += 1;
        }
        assert!(compared > 100, "{compared} offsets compared");
        assert!(worst < 3.0, "turned {worst}° off the head's turn");
    }

    #[test]
    fn the_polar_factor_of_a_turned_stretch_is_the_turn() {
        let mut rng = crate::rng::SplitMix64::new(7);
        for _ in 0..200 {
            let axis = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            let turn = DMat3::from_axis_angle(axis.normalize(), rng.range(-3.0, 3.0));
            // A symmetric positive definite stretch, as far as 1 : 50.
            let q = DMat3::from_axis_angle(DVec3::new(0.2, -0.5, 1.0).normalize(), rng.range(0.0, 6.0));
            let scales = DVec3::new(rng.range(0.02, 1.0), rng.range(0.02, 1.0), rng.range(0.02, 1.0));
            let stretch = q * DMat3::from_diagonal(scales) * q.transpose();
            let r = polar_rotation(turn * stretch * rng.range(1e-6, 1e3)).expect("a rotation");
            let off = (r - turn).to_cols_array().iter().fold(0.0f64, |a, c| a.max(c.abs()));
            assert!(off < 1e-9, "{off}");
        }
        assert_eq!(polar_rotation(DMat3::from_diagonal(DVec3::new(1.0, 1.0, -1.0))), None, "a reflection");
        assert_eq!(polar_rotation(DMat3::from_diagonal(DVec3::new(1.0, 1.0, 0.0))), None, "singular");
        assert_eq!(polar_rotation(DMat3::ZERO), None);
        assert_eq!(polar_rotation(DMat3::IDENTITY * f64::NAN), None);
    }

    #[test]
    fn a_subdivided_copy_gets_the_same_pads_handles_units_and_poses() {
        let (face, mut pads, units) = dome_with_mouth();
        movable_on_slot(&face, &mut pads);
        let fine = subdivide(&face);
        let t = TemplateFace { mesh: &face, pads: &pads, units: &units };
        let out = transfer(&t, &face.positions, &fine, &TransferParams::default()).expect("transfer");
        for (a, b) in out.pads.iter().zip(&pads) {
            let j = pad_area_jaccard(&fine, &a.vertices, &face, &b.vertices).expect("jaccard");
            assert!(j >= 0.85, "pad {}: Jaccard {j}", a.name);
            // Subdivision keeps the original vertices: handles land on the same points.
            for (ha, hb) in a.handles.iter().zip(&b.handles) {
                let d = (ha.point.at(&fine.positions) - hb.point.at(&face.positions)).length();
                assert!(ha.point.as_vertex().is_some(), "handle {} is on a vertex", ha.name);
                assert!(d < 1e-12, "handle {}: {d}", ha.name);
            }
            // Movable borders double (edge midpoints join) and stay on the opening.
            if !b.movable_border.is_empty() {
                assert!(a.movable_border.len() >= 2 * b.movable_border.len() - 2, "pad {}", a.name);
            }
        }
        assert!((out.border_edge_ratio - 2.0).abs() < 1e-2, "{}", out.border_edge_ratio);
        // Units are linear on the surface: exact on the midpoints.
        for (v, o) in out.units[0].1.iter().enumerate() {
            let p = fine.positions[v];
            let want = DVec3::new(0.0, 0.004 * (-p.y / 0.08).max(0.0), 0.0);
            assert!((*o - want).length() < 2e-4, "vertex {v}: {o} vs {want}");
        }
        // The two rigs pose the shared vertices alike.
        let params = BakeParams::default();
        let coarse = bake(&face, &pads, &params, &mut |_, _, _| {}).expect("coarse bake");
        let dense = bake(&fine, &out.pads, &out.bake_params(&params), &mut |_, _, _| {}).expect("dense bake");
        let pose = Pose {
            offsets: [("u.L.a", DVec3::new(0.0, 0.006, 0.002)), ("l.R.b", DVec3::new(0.0, -0.005, 0.0))]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
        };
        let (pc, pd) = (coarse.deform(&pose).expect("pose"), dense.deform(&pose).expect("pose"));
        let mut worst: f64 = 0.0;
        for v in 0..face.positions.len() {
            worst = worst.max((pc[v] - pd[v]).length());
        }
        let moved = (0..face.positions.len()).map(|v| (pc[v] - coarse.rest[v]).length()).fold(0.0, f64::max);
        assert!(moved > 0.001, "the pose moves the face ({moved})");
        assert!(worst < 0.15 * moved, "shared vertices pose alike: {worst} of {moved}");
    }

    #[test]
    fn a_fused_opening_fixes_its_borders_and_says_so() {
        let (face, mut pads, units) = dome_with_mouth();
        movable_on_slot(&face, &mut pads);
        let (closed, _) = dome_fixture(41);
        let t = TemplateFace { mesh: &face, pads: &pads, units: &units };
        let out = transfer(&t, &face.positions, &closed, &TransferParams::default()).expect("transfer");
        assert!(out.openings.iter().all(|o| o.user_loop.is_none()));
        for (r, p) in out.pad_report.iter().zip(&pads) {
            assert_eq!(r.fused, !p.movable_border.is_empty(), "pad {}", r.name);
            assert_eq!(r.movable, 0);
        }
        bake(&closed, &out.pads, &BakeParams::default(), &mut |_, _, _| {})
            .expect("bakes with fixed borders");
    }

    #[test]
    fn a_moved_and_scaled_copy_maps_back_exactly() {
        let (face, pads) = dome_fixture(21);
        let rig = bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("bake");
        let frame = Similarity {
            scale: 100.0,                                                   // centimetres
            rotation: DMat3::from_rotation_x(-std::f64::consts::FRAC_PI_2), // Z up
            translation: DVec3::new(3.0, -2.0, 150.0),
        };
        assert!(proper_similarity(&frame));
        let back = frame.inverse();
        let p = DVec3::new(0.01, 0.02, -0.03);
        assert!((back.apply(frame.apply(p)) - p).length() < 1e-15);
        let rest: Vec<DVec3> = rig.rest.iter().map(|&p| frame.apply(p)).collect();
        let mapped = map_rig(rig.clone(), &frame, rest.clone()).expect("map");
        assert_eq!(mapped.deform(&Pose::default()).expect("rest"), rest);
        let d = DVec3::new(0.001, 0.004, 0.002);
        let a = rig.deform(&Pose { offsets: [("u.L.a".to_string(), d)].into() }).expect("pose");
        let b = mapped
            .deform(&Pose { offsets: [("u.L.a".to_string(), frame.apply_vector(d))].into() })
            .expect("pose");
        for (x, y) in a.iter().zip(&b) {
            assert!((frame.apply(*x) - *y).length() < 1e-9, "{x} {y}");
        }
        assert!(map_rig(rig.clone(), &Similarity { scale: -1.0, ..frame }, rest.clone()).is_err());
        assert!(map_rig(rig, &frame, rest[1..].to_vec()).is_err());
    }

    #[test]
    fn far_and_back_facing_vertices_take_nothing_and_bad_input_is_typed() {
        let (face, pads, units) = dome_with_mouth();
        let t = TemplateFace { mesh: &face, pads: &pads, units: &units };
        // A copy 5 cm in front: nothing matches, pads come out empty.
        let far: Vec<DVec3> = face.positions.iter().map(|p| *p + DVec3::new(0.0, 0.0, 0.05)).collect();
        let err = transfer(
            &t,
            &face.positions,
            &TriMesh::new(far, face.triangles.clone()),
            &TransferParams::default(),
        );
        assert!(matches!(err, Err(TransferError::EmptyPad(_))), "{err:?}");
        // Flipped triangles face away.
        let flipped =
            TriMesh::new(face.positions.clone(), face.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect());
        assert!(matches!(
            transfer(&t, &face.positions, &flipped, &TransferParams::default()),
            Err(TransferError::EmptyPad(_))
        ));
        assert!(matches!(
            transfer(&t, &face.positions[1..], &face, &TransferParams::default()),
            Err(TransferError::Count { .. })
        ));
        let mut bad = pads.clone();
        bad[0].vertices.push(1_000_000);
        let tb = TemplateFace { mesh: &face, pads: &bad, units: &units };
        assert!(matches!(
            transfer(&tb, &face.positions, &face, &TransferParams::default()),
            Err(TransferError::TemplatePad { .. })
        ));
    }

    /// A template folded back on itself along one edge (a lip rolling in at the mouth's
    /// corner): the upper triangle faces +Z, the lower one, almost under it, −Z. A user
    /// vertex just outside the fold, facing +Z, is equally close to both (the point on the
    /// edge): it faces the surface there whichever of the two the closest-point query
    /// names, and lands on the triangle facing it; a point of the lower triangle's inside
    /// still faces away.
    #[test]
    fn a_vertex_on_a_fold_faces_the_surface_whichever_tied_triangle_is_returned() {
        let positions = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, 1.0, 0.0),
            DVec3::new(0.5, 0.9, -0.1),
        ];
        let fold = TriMesh::new(positions.clone(), vec![[0, 1, 2], [1, 0, 3]]);
        let topology = Topology::new(&fold);
        let params = TransferParams::default();
        assert!(triangle_normal(&positions, [0, 1, 2]).z > 0.99);
        assert!(triangle_normal(&positions, [1, 0, 3]).z < -0.99);
        let p = DVec3::new(0.4, -1e-3, 0.0);
        let on_edge = DVec3::new(0.4, 0.0, 0.0);
        for returned in [0, 1] {
            let sp = crate::hausdorff::SurfacePoint { point: on_edge, triangle: returned, distance: 1e-3 };
            assert!(
                (closest_point_on_triangle(p, positions[0], positions[1], positions[3 - returned as usize])
                    - on_edge)
                    .length()
                    < 1e-15
            );
            assert_eq!(
                facing_holder(&topology, &fold, &positions, &sp, DVec3::Z, &params),
                (0, true),
                "returned {returned}"
            );
        }
        // On a corner: the same.
        let sp = crate::hausdorff::SurfacePoint { point: positions[0], triangle: 1, distance: 1e-3 };
        assert_eq!(facing_holder(&topology, &fold, &positions, &sp, DVec3::Z, &params), (0, true));
        // Inside the lower triangle: no tie, it faces away.
        let inside = (positions[0] + positions[1] + positions[3]) / 3.0;
        let sp = crate::hausdorff::SurfacePoint { point: inside, triangle: 1, distance: 1e-3 };
        assert!(!facing_holder(&topology, &fold, &positions, &sp, DVec3::Z, &params).1);
        // Through the transfer: a user triangle just outside the fold takes the offset.
        let unit = vec![DVec3::new(0.0, 0.002, 0.0); 4];
        let units = vec![("u".to_string(), unit)];
        let pads = [PadSpec {
            name: "p".into(),
            cage: crate::cage::CageRegion::Upper,
            vertices: vec![0, 1, 2, 3],
            movable_border: vec![],
            handles: vec![],
        }];
        let template = TemplateFace { mesh: &fold, pads: &pads, units: &units };
        let user = TriMesh::new(
            vec![DVec3::new(0.3, -1e-3, 0.0), DVec3::new(0.7, -1e-3, 0.0), DVec3::new(0.5, 0.5, 1e-4)],
            vec![[0, 1, 2]],
        );
        let out = transfer(&template, &positions, &user, &params).expect("transfer");
        for (v, c) in out.correspondence.iter().enumerate() {
            assert!(c.matched, "vertex {v}: {c:?}");
            assert!((out.units[0].1[v] - DVec3::new(0.0, 0.002, 0.0)).length() < 1e-12, "vertex {v}");
        }
    }

    #[test]
    fn barycentric_coordinates_reproduce_the_point() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        let p = DVec3::new(0.2, 0.3, 0.0);
        let l = barycentric(p, a, b, c);
        assert!((a * l[0] + b * l[1] + c * l[2] - p).length() < 1e-15);
        assert_eq!(barycentric(DVec3::X, DVec3::ZERO, DVec3::ZERO, DVec3::X), [0.0, 0.0, 1.0]);
    }
}
