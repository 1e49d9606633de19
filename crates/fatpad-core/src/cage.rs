//! Fat Pad cages built automatically from handle positions (paper, section 3,
//! "Cage Construction"; docs/design.md, "Cages").
//!
//! **Why this file is long** (~1,050 lines): `build_cage` is one construction in the steps
//! listed below, and its private helpers (offsets, helpers on the sheet, the outline, the
//! closed back, the push off the skin) share the same intermediate state; cut apart they would
//! only pass it around. What is separable lives beside it: the checks and the triangle
//! predicates in `cage/check.rs`, the unit tests in `cage/tests.rs`.
//!
//! The paper takes the convex hull of a 3D Delaunay tetrahedralisation of the
//! handles. A 3D hull drops every handle that sits in a concave place (beside the
//! nose, at the mouth corners), so this module triangulates in the *front view*
//! instead, where every handle stays a vertex:
//!
//! 1. **Offset.** Each handle is pushed away from the skin (paper condition (2)):
//!    by `k` on the upper face and `2k` on the lower face ([`CageRegion`]), along
//!    its normal, along depth only (nose), or along the view direction (hole
//!    borders, whose vertex normals are useless) — see [`OffsetRule`].
//! 2. **Front sheet.** The offset handles are projected to the view plane (x, y)
//!    and Delaunay-triangulated with `spade`. The sheet is a height field over the
//!    view plane, so it cannot fold, and its outline is the 2D convex hull. spade's
//!    refinement is not used: its Steiner points would be cage vertices that are no
//!    handle; [`CageReport::min_front_angle_deg`] reports the slivers instead.
//!    A few **helper vertices** join the sheet (movable, but driven by no handle, so
//!    they never move in a pose): if the handles are mirror-symmetric, one on the
//!    midline wherever Delaunay had to break a tie between two mirror diagonals, and
//!    one splitting each outline edge across the midline, so that a symmetric face
//!    gets a symmetric cage; and, after a first build, one [`CageParams::helper_margin`]
//!    outside each outline handle that was pushed off the skin by more than
//!    [`CageParams::helper_threshold`]: that handle then no longer carries the rim
//!    strip over the rest of the face (on the default face the mouth corners had been
//!    pushed 4–8 cm in front of the lower lip, leaving them φ_h ≈ 0.02).
//! 3. **Rim** (paper condition (1)). Every outline vertex is duplicated, pushed
//!    outward in the view plane along the outline's miter direction (by
//!    [`CageParams::rim_margin`] beyond the skin's extent in that direction, if the
//!    skin is given) and back in depth, and fixed. Outline and rim are joined by a
//!    strip of two triangles per outline edge (each quad's diagonal chosen by the side
//!    of the mirror plane it lies on, so that mirror edges get mirror diagonals).
//! 4. **Back** (paper condition (3)). Two fixed vertices behind the head
//!    ([`CageParams::back_depth`] behind its deepest point), a quarter of the head's
//!    height above and below its centre (of the outline's, without a skin), joined by
//!    an edge, close the rim: rim vertices at or above the outline's centroid fan to
//!    the upper back vertex, those below to the lower one, and on each side (left,
//!    right) the rim edge where the arcs meet gets one fan triangle plus one triangle
//!    on the back edge, from its lower rim vertex on both sides. The back is a disc
//!    of `m + 2` triangles for `m` rim vertices.
//! 5. **Clearing the skin.** If the skin is given, offending vertices are pushed
//!    further, in rounds, until no cage triangle crosses the skin and no skin vertex
//!    (nor handle) is in front of the sheet: sheet vertices along +Z only (so the sheet
//!    stays a height field and x, y stay as offset) — each skin point in front of a
//!    sheet triangle lifts its three vertices by the weighted least-norm share of what
//!    it lacks (by barycentric weight, handles 25× stiffer than helpers), so the
//!    vertices near it rise, not the whole triangle — rim vertices of a crossing strip
//!    triangle forward, rim vertices of a crossing back triangle outward and its back
//!    vertex further back. A cage that crosses no part of a closed head encloses all
//!    of it; the lower cage's top rim therefore rises in front of the nose.
//!
//! Vertex order of a [`BuiltCage`]: the handles first, in input order (cage vertex
//! `i` is handle `i`), then the helpers, then the rim vertices in outline order
//! (counter-clockwise seen from the front), then the upper and the lower back vertex.
//! Triangles are counter-clockwise seen from outside (outward normals).

use std::ops::ControlFlow;

use glam::{DVec2, DVec3};
use spade::{DelaunayTriangulation, Point2, Triangulation};

use crate::green::winding_number;
use crate::mesh::{signed_volume, MeshError, TriMesh};
use crate::rig::SkinPoint;

/// Which of the two cages a handle set builds. Two cages, so that the lips part:
/// moving an upper-lip handle must not drag the lower lip with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CageRegion {
    /// Forehead, brows, eyelids, nose, cheeks, upper lip: offset `k`.
    Upper,
    /// Jaw, lower lip, chin: offset `2k` (paper: "a double uniform one to the lower
    /// part due to smaller and tightener number of handles on the jaws").
    Lower,
}

impl CageRegion {
    /// The factor applied to [`CageParams::offset`]: 1 for the upper face, 2 for the lower.
    pub fn offset_scale(self) -> f64 {
        match self {
            CageRegion::Upper => 1.0,
            CageRegion::Lower => 2.0,
        }
    }
}

/// How a handle is pushed away from the skin to become a cage vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OffsetRule {
    /// Along the handle's unit normal by the region's offset `k'`.
    Normal,
    /// Along +Z only (paper: nose handles "are only scaled according to z-axis ... to
    /// keep them in the middle of the face"), by `k' / max(n_z, 1/2)`: the clearance
    /// measured along the normal is `k'` as for [`OffsetRule::Normal`], capped at `2k'`
    /// on steep sides. The handle's x and y do not change.
    DepthOnly,
    /// Along the view direction +Z by exactly `k'`, ignoring the normal: for lip,
    /// nostril and eyelid borders, whose vertex normals point along the hole (docs/design.md,
    /// prototype notes). [`smoothed_normals`] with [`OffsetRule::Normal`] is the alternative.
    ViewDirection,
}

/// A handle as the cage builder sees it: a point on the skin and how to push it out.
#[derive(Clone, Debug, PartialEq)]
pub struct CageHandle {
    /// The handle's name (for errors and the rig), e.g. `"mouthCornerLeft"`.
    pub name: String,
    /// Its point on the skin, metres.
    pub position: DVec3,
    /// The skin's outward normal there (any length but zero; ignored by
    /// [`OffsetRule::ViewDirection`]).
    pub normal: DVec3,
    /// How it is pushed out.
    pub rule: OffsetRule,
}

impl CageHandle {
    /// A handle from its parts.
    pub fn new(name: impl Into<String>, position: DVec3, normal: DVec3, rule: OffsetRule) -> Self {
        Self { name: name.into(), position, normal, rule }
    }
}

/// The distances of cage construction, metres. [`Default`] suits a human head.
#[derive(Clone, Debug, PartialEq)]
pub struct CageParams {
    /// `k`: how far an upper-face handle is pushed off the skin; the lower face uses
    /// `2k`. Default 1 cm (the prototype's value).
    pub offset: f64,
    /// How far a rim vertex lies outside its outline vertex in the view plane — and,
    /// when the skin is given, outside the skin's extent in that direction. Default 2 cm.
    pub rim_margin: f64,
    /// How far a rim vertex lies behind its outline vertex in depth. Default 3 cm.
    pub rim_depth: f64,
    /// How far the two back vertices lie behind the deepest point known (the skin's
    /// back if given, else the deepest cage vertex). Far enough that the fans from the
    /// rim pass around a head, not through it. Default 20 cm.
    pub back_depth: f64,
    /// The smallest gap kept between the front sheet and the skin (and the handles)
    /// behind it, when pushing. Default 2 mm.
    pub clearance: f64,
    /// Handles closer than this (in 3D, or in the front view once offset) are
    /// duplicates: their triangles would be slivers. Default 0.1 mm.
    pub min_spacing: f64,
    /// Bound on the rounds of pushing vertices off the skin. Default 100.
    pub max_push_iterations: usize,
    /// How far outside the handles' front-view outline the ring of helper vertices
    /// lies (see the module documentation); 0 for none, which puts the outline
    /// handles on the rim strip. Default 3 cm (on the default face 1 cm left the mouth
    /// corners φ_h 0.12 and the jaw handles 0.04; 3 cm gives 0.18 and 0.08).
    pub helper_margin: f64,
    /// An outline handle gets an outer helper if, without one, it is pushed off the
    /// skin by more than this beyond its offset. Default 5 mm.
    pub helper_threshold: f64,
}

impl Default for CageParams {
    fn default() -> Self {
        Self {
            offset: 0.01,
            rim_margin: 0.02,
            rim_depth: 0.03,
            back_depth: 0.2,
            clearance: 0.002,
            min_spacing: 1e-4,
            max_push_iterations: 100,
            helper_margin: 0.03,
            helper_threshold: 0.005,
        }
    }
}

/// A closed, outward-oriented triangle cage with its fixed flags.
///
/// Vertex order: handles (vertex `i` is handle `i`), helpers, rim vertices in outline order,
/// then the upper and the lower back vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct BuiltCage {
    /// Which face region it was built for.
    pub region: CageRegion,
    /// Cage vertex positions, metres.
    pub vertices: Vec<DVec3>,
    /// Triangles, counter-clockwise seen from outside. The front sheet comes first,
    /// then the rim strip, then the back.
    pub triangles: Vec<[u32; 3]>,
    /// Per vertex: `true` for the rim and back vertices, which never move. Helpers are
    /// not fixed (they belong to the front sheet) but no handle moves them either.
    pub fixed: Vec<bool>,
    /// The cage vertex of each input handle, in input order (currently `0..n`).
    pub handle_vertex: Vec<u32>,
}

impl BuiltCage {
    /// The cage as a [`TriMesh`] (for Green coordinates, rendering, export).
    pub fn to_mesh(&self) -> TriMesh {
        TriMesh::new(self.vertices.clone(), self.triangles.clone())
    }

    /// Signed volume, cubic metres: positive for an outward-oriented closed cage.
    pub fn signed_volume(&self) -> f64 {
        signed_volume(&self.vertices, &self.triangles)
    }
}

/// Why a cage could not be built. Each variant names the offending input.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CageError {
    /// The progress callback of [`build_cage_with`] answered `Break`.
    #[error("cancelled")]
    Cancelled,
    /// A cage needs at least three handles to span a front sheet.
    #[error("a cage needs at least {min} handles, got {count}")]
    TooFewHandles {
        /// Handles given.
        count: usize,
        /// Handles needed.
        min: usize,
    },
    /// Two handles coincide (in 3D, or in the front view once pushed out).
    #[error("handles {first} ({first_name}) and {second} ({second_name}) are {distance:e} m apart")]
    DuplicateHandle {
        /// Index of the first handle.
        first: usize,
        /// Its name.
        first_name: String,
        /// Index of the second handle.
        second: usize,
        /// Its name.
        second_name: String,
        /// Their distance, metres.
        distance: f64,
    },
    /// A handle's position or normal is NaN or infinite.
    #[error("handle {handle} ({name}) has a non-finite {what}")]
    NonFinite {
        /// Handle index.
        handle: usize,
        /// Its name.
        name: String,
        /// `"position"` or `"normal"`.
        what: &'static str,
    },
    /// A handle whose rule needs a normal has a zero normal.
    #[error("handle {handle} ({name}) has a zero normal but its offset rule needs one")]
    ZeroNormal {
        /// Handle index.
        handle: usize,
        /// Its name.
        name: String,
    },
    /// A parameter is out of its range (negative, zero where it must not be, NaN).
    #[error("cage parameter {name} = {value} is out of range")]
    InvalidParameter {
        /// Field of [`CageParams`].
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// spade refused a point (a coordinate beyond its limits).
    #[error("front-view triangulation failed: {0}")]
    Triangulation(spade::InsertionError),
    /// All handles lie on one line in the front view: no sheet can be spanned.
    #[error("the handles are collinear in the front view")]
    Collinear,
    /// The construction did not give a closed 2-manifold (a bug, never expected).
    #[error("cage is not a closed 2-manifold ({open_edges} open, {non_manifold_edges} non-manifold edges)")]
    NotClosed {
        /// Edges with one triangle or with inconsistent orientation.
        open_edges: usize,
        /// Edges with more than two triangles, or vertices whose link is not one cycle.
        non_manifold_edges: usize,
    },
    /// The cage's signed volume is not positive (inside out).
    #[error("cage is inside out (signed volume {volume:e} m³)")]
    Inverted {
        /// Its signed volume.
        volume: f64,
    },
    /// Two non-adjacent cage triangles intersect.
    #[error("cage intersects itself ({pairs} triangle pairs)")]
    SelfIntersecting {
        /// Intersecting pairs.
        pairs: usize,
    },
    /// The skin could not be cleared within [`CageParams::max_push_iterations`].
    #[error("{crossings} cage triangles still cross the skin after {iterations} rounds")]
    SkinCrossings {
        /// Cage triangles still crossing the skin (or with skin in front of them).
        crossings: usize,
        /// Rounds run.
        iterations: usize,
        /// The best cage reached, for inspection.
        cage: Box<BuiltCage>,
    },
    /// The skin mesh is invalid.
    #[error("invalid skin mesh: {0}")]
    Skin(#[from] MeshError),
}

/// The displacement that turns a handle into its cage vertex before any pushing off
/// the skin (paper, "Cage Construction", condition (2)): `k' = k · region scale`,
/// applied as [`OffsetRule`] says.
pub fn handle_offset(handle: &CageHandle, region: CageRegion, params: &CageParams) -> DVec3 {
    let k = params.offset * region.offset_scale();
    let n = handle.normal.normalize_or_zero();
    match handle.rule {
        OffsetRule::Normal => n * k,
        OffsetRule::DepthOnly => DVec3::Z * (k / n.z.max(0.5)),
        OffsetRule::ViewDirection => DVec3::Z * k,
    }
}

/// Builds the cage of one face region from its handles (paper, section 3, "Cage
/// Construction"; topology per docs/design.md "Cages" and the module documentation).
///
/// Every handle becomes a movable cage vertex, whatever the shape of the face; rim
/// and back vertices are fixed. If `skin` is given, vertices are pushed until no cage
/// triangle crosses it and no skin vertex lies in front of the front sheet, or
/// [`CageError::SkinCrossings`] says how many crossings remain. Without a skin only
/// the handles themselves are kept behind the sheet.
pub fn build_cage(
    handles: &[CageHandle],
    region: CageRegion,
    params: &CageParams,
    skin: Option<&TriMesh>,
) -> Result<BuiltCage, CageError> {
    build_cage_with(handles, region, params, skin, &mut || ControlFlow::Continue(()))
}

/// [`build_cage`], calling `tick` before each round of pushing the cage off the skin (a
/// round tests every cage triangle against the skin); answering `Break` stops it with
/// [`CageError::Cancelled`].
pub fn build_cage_with(
    handles: &[CageHandle],
    region: CageRegion,
    params: &CageParams,
    skin: Option<&TriMesh>,
    tick: &mut dyn FnMut() -> ControlFlow<()>,
) -> Result<BuiltCage, CageError> {
    validate_params(params)?;
    validate_handles(handles)?;
    if let Some(skin) = skin {
        skin.validate()?;
    }
    // First without outer helpers; then with one outside each outline handle that the
    // first pass pushed off the skin by more than `helper_threshold` (it carried the
    // rim strip over some other part of the face).
    let none = vec![false; handles.len()];
    let first = build_with_helpers(handles, region, params, skin, &none, tick);
    if params.helper_margin <= 0.0 {
        return first;
    }
    let outer: Vec<bool> = match &first {
        Ok(cage) => handles
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let rest = h.position + handle_offset(h, region, params);
                cage.vertices[cage.handle_vertex[i] as usize].z - rest.z > params.helper_threshold
            })
            .collect(),
        Err(CageError::SkinCrossings { .. }) => vec![true; handles.len()],
        Err(_) => return first,
    };
    if !outer.contains(&true) {
        return first;
    }
    match build_with_helpers(handles, region, params, skin, &outer, tick) {
        Ok(cage) => Ok(cage),
        Err(CageError::Cancelled) => Err(CageError::Cancelled),
        Err(e) => first.map_err(|_| e),
    }
}

/// [`build_cage`] with an outer helper outside each outline handle `i` with `outer[i]`.
fn build_with_helpers(
    handles: &[CageHandle],
    region: CageRegion,
    params: &CageParams,
    skin: Option<&TriMesh>,
    outer: &[bool],
    tick: &mut dyn FnMut() -> ControlFlow<()>,
) -> Result<BuiltCage, CageError> {
    let n = handles.len();
    let mut front: Vec<DVec3> =
        handles.iter().map(|h| h.position + handle_offset(h, region, params)).collect();
    check_duplicates(handles, &front, params.min_spacing)?;
    let handle_count = n;
    add_helpers(&mut front, params.helper_margin, outer)?;
    // From here on the front sheet is the handles followed by the helpers.
    let n = front.len();

    let front_triangles = triangulate_front_view(&front)?;
    let outline = outline_loop(&front_triangles, n)
        .ok_or(CageError::NotClosed { open_edges: 0, non_manifold_edges: 1 })?;
    let miters = outline_miters(&front, &outline);

    // Rim: outward in the view plane (beyond the skin's extent in that direction if
    // known) and back in depth.
    let mut rim: Vec<DVec3> = outline
        .iter()
        .zip(&miters)
        .map(|(&i, &m)| {
            let h = front[i];
            let reach = skin.map_or(0.0, |s| support(s, h, m)).max(0.0);
            let xy = DVec2::new(h.x, h.y) + m * (reach + params.rim_margin);
            DVec3::new(xy.x, xy.y, h.z - params.rim_depth)
        })
        .collect();

    // Back: behind the deepest point known.
    let centroid =
        outline.iter().map(|&i| DVec2::new(front[i].x, front[i].y)).sum::<DVec2>() / outline.len() as f64;
    let (y_lo, y_hi) = outline
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &i| (lo.min(front[i].y), hi.max(front[i].y)));
    let deepest = front
        .iter()
        .chain(&rim)
        .chain(skin.map_or(&[][..], |s| &s.positions[..]))
        .fold(f64::INFINITY, |z, p| z.min(p.z));
    let z_back = deepest - params.back_depth;
    // Centred on the head if it is known (the fans must go around all of it), else on
    // the outline; a quarter of the height above and below the centre.
    let (centre, y_lo, y_hi) = match skin.and_then(TriMesh::bounds) {
        Some((lo, hi)) => (0.5 * (lo + hi).truncate(), lo.y, hi.y),
        None => (centroid, y_lo, y_hi),
    };
    let mut back = [
        DVec3::new(centre.x, centre.y + 0.25 * (y_hi - y_lo), z_back),
        DVec3::new(centre.x, centre.y - 0.25 * (y_hi - y_lo), z_back),
    ];

    let upper: Vec<bool> = outline.iter().map(|&i| front[i].y >= centroid.y).collect();
    let axis = mirror_axis(&front[..handle_count]).map(|(x0, _)| x0);
    let right: Vec<bool> = (0..outline.len())
        .map(|k| {
            let mid = 0.5 * (front[outline[k]].x + front[outline[(k + 1) % outline.len()]].x);
            axis.is_none_or(|x0| mid < x0)
        })
        .collect();
    let triangles = close_cage(&front_triangles, &outline, &upper, &right, n)?;

    let assemble = |front: &[DVec3], rim: &[DVec3], back: &[DVec3; 2]| {
        let mut vertices = front.to_vec();
        vertices.extend_from_slice(rim);
        vertices.extend_from_slice(back);
        let mut fixed = vec![false; n];
        fixed.resize(vertices.len(), true);
        BuiltCage {
            region,
            vertices,
            triangles: triangles.clone(),
            fixed,
            handle_vertex: (0..handle_count as u32).collect(),
        }
    };

    // Push offending vertices until the skin (and the handles) are clear. A sheet
    // triangle with something in front rises by what it lacks there, shared by its
    // vertices as `sheet_raises` says; one that only
    // cuts skin triangles rises by half the offset. A strip triangle turns outward
    // about its outline edge (its rim vertices go forward); a back triangle
    // widens (rim out, back vertex further back).
    let skin_boxes = skin.map(triangle_boxes);
    let rim_step = params.rim_margin.max(params.offset);
    let back_step = 0.25 * params.back_depth;
    let front_step = 0.5 * params.offset * region.offset_scale();
    let handle_points: Vec<DVec3> = handles.iter().map(|h| h.position).collect();
    let mut rounds = 0;
    loop {
        if tick().is_break() {
            return Err(CageError::Cancelled);
        }
        let cage = assemble(&front, &rim, &back);
        let mut raise = vec![0.0f64; n];
        let mut rim_out = vec![0.0f64; rim.len()];
        let mut rim_forward = vec![0.0f64; rim.len()];
        let mut back_push = [false; 2];
        let mut offending = 0usize;
        let in_front = sheet_violations(&cage, &handle_points, skin, params.clearance);
        offending += in_front.iter().filter(|need| **need > 0.0).count();
        let raises = sheet_raises(&cage, &handle_points, skin, params.clearance, handle_count);
        for (v, r) in raises.into_iter().enumerate().take(n) {
            raise[v] = raise[v].max(r);
        }
        if let (Some(skin), Some(boxes)) = (skin, &skin_boxes) {
            for (t, tri) in cage.triangles.iter().enumerate() {
                if !triangle_crosses_mesh(&cage.vertices, tri, skin, boxes) {
                    continue;
                }
                if in_front.get(t).is_none_or(|need| *need <= 0.0) {
                    offending += 1;
                }
                let fronts = tri.iter().filter(|&&v| (v as usize) < n).count();
                for &v in tri {
                    let v = v as usize;
                    if v < n {
                        if fronts == 3 {
                            raise[v] = raise[v].max(front_step);
                        }
                    } else if v < n + rim.len() {
                        if fronts > 0 {
                            rim_forward[v - n] = 0.5 * rim_step;
                        } else {
                            rim_out[v - n] = rim_step;
                        }
                    } else {
                        back_push[v - n - rim.len()] = true;
                    }
                }
            }
        }
        if offending == 0 {
            break;
        }
        if rounds >= params.max_push_iterations {
            return Err(CageError::SkinCrossings {
                crossings: offending,
                iterations: rounds,
                cage: Box::new(cage),
            });
        }
        rounds += 1;
        for (p, r) in front.iter_mut().zip(&raise) {
            p.z += r;
        }
        for (k, p) in rim.iter_mut().enumerate() {
            p.x += miters[k].x * rim_out[k];
            p.y += miters[k].y * rim_out[k];
            p.z += rim_forward[k];
        }
        for (p, push) in back.iter_mut().zip(back_push) {
            if push {
                p.z -= back_step;
            }
        }
    }

    let cage = assemble(&front, &rim, &back);
    let topo = topology_check(&cage.vertices, &cage.triangles);
    if !(topo.closed && topo.manifold) {
        return Err(CageError::NotClosed {
            open_edges: topo.open_edges,
            non_manifold_edges: topo.non_manifold_edges,
        });
    }
    let volume = cage.signed_volume();
    if !(volume > 0.0 && topo.consistent) {
        return Err(CageError::Inverted { volume });
    }
    let pairs = self_intersections(&cage.vertices, &cage.triangles);
    if pairs > 0 {
        return Err(CageError::SelfIntersecting { pairs });
    }
    Ok(cage)
}

/// Area-weighted vertex normals averaged over every vertex within `radius`
/// (Euclidean, metres) of each vertex, unit length. For handles on lip, nostril and
/// eyelid borders, whose own vertex normals point along the hole (docs/design.md: use
/// ~1.5 cm); averaging across the hole is intended. A `radius` that is not positive
/// and finite gives the plain area-weighted vertex normals.
pub fn smoothed_normals(mesh: &TriMesh, radius: f64) -> Vec<DVec3> {
    let weighted = area_weighted_normals(mesh);
    if !(radius > 0.0 && radius.is_finite()) {
        return weighted.iter().map(|n| n.normalize_or_zero()).collect();
    }
    // Uniform grid of cell `radius`: the neighbours lie in the 27 cells around.
    let cell = |p: DVec3| (p / radius).floor().as_i64vec3().to_array();
    let mut grid: std::collections::HashMap<[i64; 3], Vec<u32>> = std::collections::HashMap::new();
    for (i, p) in mesh.positions.iter().enumerate() {
        if p.is_finite() {
            grid.entry(cell(*p)).or_default().push(i as u32);
        }
    }
    let r2 = radius * radius;
    mesh.positions
        .iter()
        .map(|&p| {
            if !p.is_finite() {
                return DVec3::ZERO;
            }
            let c = cell(p);
            let mut sum = DVec3::ZERO;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else { continue };
                        for &j in list {
                            if mesh.positions[j as usize].distance_squared(p) <= r2 {
                                sum += weighted[j as usize];
                            }
                        }
                    }
                }
            }
            sum.normalize_or_zero()
        })
        .collect()
}

/// Per vertex, the sum of its triangles' cross products (twice their areas along their
/// normals: area weighting), not normalised; triangles with an index out of range skipped.
fn area_weighted_normals(mesh: &TriMesh) -> Vec<DVec3> {
    let count = mesh.positions.len();
    let mut weighted = vec![DVec3::ZERO; count];
    for t in &mesh.triangles {
        if t.iter().any(|&i| i as usize >= count) {
            continue;
        }
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let n = (b - a).cross(c - a); // length = twice the area: area weighting
        for &i in t {
            weighted[i as usize] += n;
        }
    }
    weighted
}

/// [`smoothed_normals`] at the vertices `at` only (in that order), bit for bit the
/// same values: neighbours are summed in the order the grid of the full version visits
/// them. What the bake needs (handle normals) without the cost of every vertex on a
/// dense head.
pub fn smoothed_normals_at(mesh: &TriMesh, radius: f64, at: &[u32]) -> Vec<DVec3> {
    let points: Vec<SkinPoint> = at.iter().map(|&v| SkinPoint::vertex(v)).collect();
    smoothed_normals_at_points(mesh, radius, &points)
}

/// [`smoothed_normals_at`] at skin points (a triangle and barycentric weights): at each,
/// the sum of the
/// area-weighted normals of the vertices within `radius` of it, normalised; with no
/// usable radius, the corners' area-weighted normals mixed by the weights. A point on a
/// vertex (weight 1 there, 0 elsewhere) gives exactly that vertex's [`smoothed_normals_at`].
pub fn smoothed_normals_at_points(mesh: &TriMesh, radius: f64, at: &[SkinPoint]) -> Vec<DVec3> {
    let weighted = area_weighted_normals(mesh);
    let plain = !(radius > 0.0 && radius.is_finite());
    let cell = |p: DVec3| (p / radius).floor().as_i64vec3().to_array();
    let r2 = radius * radius;
    at.iter()
        .map(|point| {
            if point.corners.iter().any(|&v| v as usize >= mesh.positions.len()) {
                return DVec3::ZERO;
            }
            let p = point.at(&mesh.positions);
            if plain {
                return point.at(&weighted).normalize_or_zero();
            }
            if !p.is_finite() {
                return DVec3::ZERO;
            }
            let c = cell(p);
            let mut near: Vec<([i64; 3], u32)> = mesh
                .positions
                .iter()
                .enumerate()
                .filter(|(_, q)| q.is_finite() && q.distance_squared(p) <= r2)
                .map(|(j, q)| {
                    let d = cell(*q);
                    ([d[0] - c[0], d[1] - c[1], d[2] - c[2]], j as u32)
                })
                .collect();
            near.sort_unstable();
            near.iter().fold(DVec3::ZERO, |s, &(_, j)| s + weighted[j as usize]).normalize_or_zero()
        })
        .collect()
}

// ---------------------------------------------------------------------------
// Construction steps

fn validate_params(p: &CageParams) -> Result<(), CageError> {
    let positive = [("offset", p.offset), ("rim_margin", p.rim_margin), ("back_depth", p.back_depth)];
    for (name, value) in positive {
        if !(value > 0.0 && value.is_finite()) {
            return Err(CageError::InvalidParameter { name, value });
        }
    }
    let non_negative = [
        ("rim_depth", p.rim_depth),
        ("clearance", p.clearance),
        ("min_spacing", p.min_spacing),
        ("helper_margin", p.helper_margin),
        ("helper_threshold", p.helper_threshold),
    ];
    for (name, value) in non_negative {
        if !(value >= 0.0 && value.is_finite()) {
            return Err(CageError::InvalidParameter { name, value });
        }
    }
    Ok(())
}

fn validate_handles(handles: &[CageHandle]) -> Result<(), CageError> {
    if handles.len() < 3 {
        return Err(CageError::TooFewHandles { count: handles.len(), min: 3 });
    }
    for (i, h) in handles.iter().enumerate() {
        let name = || h.name.clone();
        if !h.position.is_finite() {
            return Err(CageError::NonFinite { handle: i, name: name(), what: "position" });
        }
        if h.rule != OffsetRule::ViewDirection {
            if !h.normal.is_finite() {
                return Err(CageError::NonFinite { handle: i, name: name(), what: "normal" });
            }
            if h.normal.normalize_or_zero() == DVec3::ZERO {
                return Err(CageError::ZeroNormal { handle: i, name: name() });
            }
        }
    }
    Ok(())
}

fn check_duplicates(handles: &[CageHandle], front: &[DVec3], min_spacing: f64) -> Result<(), CageError> {
    // Quadratic, but handle sets are tens, not thousands.
    for i in 0..handles.len() {
        for j in i + 1..handles.len() {
            let d3 = handles[i].position.distance(handles[j].position);
            let d2 = front[i].truncate().distance(front[j].truncate());
            let distance = d3.min(d2);
            // `<=` so that min_spacing = 0 still rejects exact duplicates.
            if distance <= min_spacing {
                return Err(CageError::DuplicateHandle {
                    first: i,
                    first_name: handles[i].name.clone(),
                    second: j,
                    second_name: handles[j].name.clone(),
                    distance,
                });
            }
        }
    }
    Ok(())
}

/// Appends the helper vertices of the front sheet to `front` (the offset handles):
///
/// - an **outer ring**, one helper `margin` outside each outline vertex of the
///   handles' triangulation along its miter (none if `margin` is 0), so that every
///   handle is an inner vertex of the sheet and the rim strip hangs from helpers;
///   a handle on the outline would otherwise carry the strip, and be pushed as far
///   forward as the strip must go to clear the rest of the face (the mouth corners
///   and jaw handles of the upper cage went 4–8 cm in front of the lower lip);
/// - **midline helpers**, if the handles are mirror-symmetric about a plane x = x₀:
///   the front view of a symmetric set is full of isosceles trapezoids (two mirror
///   pairs are always cocircular), where Delaunay picks one of two mirror diagonals
///   by tie-breaking. A helper at the point where such a diagonal crosses the
///   midline (its mirror crosses there too) splits the tie symmetrically; an outline
///   edge across the midline is split at its middle (its rim-strip quad would have
///   the same problem).
///
/// Helpers are movable sheet vertices (not fixed: the skin check treats them as
/// sheet) that no handle drives; they are pushed off the skin like handles.
fn add_helpers(front: &mut Vec<DVec3>, margin: f64, outer: &[bool]) -> Result<(), CageError> {
    let handles = front.len();
    if margin > 0.0 && outer.contains(&true) {
        let triangles = triangulate_front_view(front)?;
        let outline = outline_loop(&triangles, handles)
            .ok_or(CageError::NotClosed { open_edges: 0, non_manifold_edges: 1 })?;
        let miters = outline_miters(front, &outline);
        for (&i, m) in outline.iter().zip(miters) {
            if !outer[i] {
                continue;
            }
            let p = front[i];
            front.push(DVec3::new(p.x + m.x * margin, p.y + m.y * margin, p.z));
        }
    }
    let Some((x0, mirror_tol)) = mirror_axis(&front[..handles]) else { return Ok(()) };
    let scale = front.iter().map(|p| p.truncate().length()).fold(1.0f64, f64::max);
    let tol = 1e-9 * scale;
    // On the midline within the tolerance the symmetry was found with: handles a
    // fraction of a micrometre off it (a handle at the closest point of a head that holds
    // the template's own vertices) are on it, not split from it by a helper a
    // fraction of a micrometre away (a degenerate cage face once stored in f32).
    let on_midline = tol.max(mirror_tol);
    let side = |p: DVec3| {
        if (p.x - x0).abs() <= on_midline {
            0
        } else if p.x > x0 {
            1
        } else {
            -1
        }
    };
    // An outline edge across the midline joins a mirror pair: its rim-strip quad has
    // no symmetric diagonal, so the edge is split at its middle.
    let triangles = triangulate_front_view(front)?;
    let outline = outline_loop(&triangles, front.len())
        .ok_or(CageError::NotClosed { open_edges: 0, non_manifold_edges: 1 })?;
    for k in 0..outline.len() {
        let (a, b) = (front[outline[k]], front[outline[(k + 1) % outline.len()]]);
        if side(a) * side(b) < 0 {
            // Slightly outside the edge (a hundredth of its length), so that the
            // outline stays strictly convex.
            let d = (b - a).truncate();
            let out = DVec2::new(d.y, -d.x) * 0.01;
            let mid = a.lerp(b, 0.5);
            front.push(DVec3::new(x0, mid.y + out.y, mid.z));
        }
    }
    for _ in 0..8 {
        let triangles = triangulate_front_view(front)?;
        let mut cuts: Vec<DVec3> = Vec::new();
        for t in &triangles {
            for k in 0..3 {
                let (a, b) = (front[t[k] as usize], front[t[(k + 1) % 3] as usize]);
                if side(a) * side(b) >= 0 {
                    continue; // does not cross the midline
                }
                let mirrored = DVec2::new(2.0 * x0 - a.x, a.y);
                if mirrored.distance(b.truncate()) <= 1e3 * tol {
                    continue; // a mirror pair's own edge: symmetric
                }
                let s = (x0 - a.x) / (b.x - a.x);
                let cut = a.lerp(b, s);
                if !cuts.iter().any(|c| (c.y - cut.y).abs() <= 1e3 * tol) {
                    cuts.push(DVec3::new(x0, cut.y, cut.z));
                }
            }
        }
        if cuts.is_empty() {
            break;
        }
        front.extend(cuts);
    }
    Ok(())
}

/// The plane x = x₀ about which the points are mirror-symmetric (to 10⁻⁶ of their
/// extent), if any: every point has a mirror image among them. Returns x₀ and that
/// tolerance.
fn mirror_axis(points: &[DVec3]) -> Option<(f64, f64)> {
    let (lo, hi) =
        points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.x), hi.max(p.x)));
    let extent =
        points.iter().map(|p| p.truncate()).fold(0.0f64, |e, q| e.max((q - points[0].truncate()).length()));
    if !(hi > lo && extent > 0.0) {
        return None;
    }
    let x0 = 0.5 * (lo + hi);
    let tol = 1e-6 * extent;
    let symmetric = points.iter().all(|p| {
        let m = DVec3::new(2.0 * x0 - p.x, p.y, p.z);
        points.iter().any(|q| q.distance(m) <= tol)
    });
    symmetric.then_some((x0, tol))
}

/// Delaunay triangulation of the front vertices' (x, y), counter-clockwise seen from +Z.
fn triangulate_front_view(front: &[DVec3]) -> Result<Vec<[u32; 3]>, CageError> {
    // spade rejects |c| below 2^-142; such a coordinate means 0 in metres.
    let snap = |c: f64| if c.abs() < 1e-30 { 0.0 } else { c };
    let mut dt: DelaunayTriangulation<Point2<f64>> = DelaunayTriangulation::new();
    for p in front {
        let handle = dt.insert(Point2::new(snap(p.x), snap(p.y))).map_err(CageError::Triangulation)?;
        if handle.index() + 1 != dt.num_vertices() {
            return Err(CageError::Collinear); // merged: unreachable after check_duplicates
        }
    }
    if dt.num_inner_faces() == 0 {
        return Err(CageError::Collinear);
    }
    let triangles = dt
        .inner_faces()
        .map(|f| {
            let [a, b, c] = f.vertices().map(|v| v.fix().index() as u32);
            let [pa, pb, pc] = [a, b, c].map(|i| front[i as usize].truncate());
            if (pb - pa).perp_dot(pc - pa) >= 0.0 {
                [a, b, c]
            } else {
                [a, c, b]
            }
        })
        .collect();
    Ok(triangles)
}

/// The outline of the front sheet: its boundary loop, counter-clockwise seen from +Z.
fn outline_loop(triangles: &[[u32; 3]], n: usize) -> Option<Vec<usize>> {
    let mut directed = std::collections::HashSet::new();
    for t in triangles {
        for k in 0..3 {
            directed.insert((t[k], t[(k + 1) % 3]));
        }
    }
    let mut next = vec![u32::MAX; n];
    let mut start = None;
    for &(a, b) in &directed {
        if !directed.contains(&(b, a)) {
            if next[a as usize] != u32::MAX {
                return None; // two outgoing boundary edges: not a single simple loop
            }
            next[a as usize] = b;
            start = Some(start.map_or(a, |s: u32| s.min(a)));
        }
    }
    let start = start?;
    let mut outline = vec![start as usize];
    let mut at = next[start as usize];
    while at != start {
        if at == u32::MAX || outline.len() > n {
            return None;
        }
        outline.push(at as usize);
        at = next[at as usize];
    }
    Some(outline)
}

/// Outward miter directions (unit, view plane) at each outline vertex: the
/// normalised sum of the outward normals of its two outline edges. On a convex
/// outline the miter rays never cross, so rim vertices on them form a simple loop.
fn outline_miters(front: &[DVec3], outline: &[usize]) -> Vec<DVec2> {
    let m = outline.len();
    let p = |k: usize| front[outline[k % m]].truncate();
    // Counter-clockwise loop: the outside is to the right of each edge.
    let normal = |k: usize| {
        let d = p(k + 1) - p(k);
        DVec2::new(d.y, -d.x).normalize_or_zero()
    };
    (0..m)
        .map(|k| {
            let (before, after) = (normal(k + m - 1), normal(k));
            (before + after).try_normalize().unwrap_or(after)
        })
        .collect()
}

/// How far the skin reaches beyond `h` along the view-plane direction `m`.
fn support(skin: &TriMesh, h: DVec3, m: DVec2) -> f64 {
    skin.positions.iter().map(|q| (q.truncate() - h.truncate()).dot(m)).fold(f64::NEG_INFINITY, f64::max)
}

/// Triangles of the whole cage: front sheet, rim strip, and the back closing.
///
/// Vertices: front `0..n`, rim `n..n+m` (rim `k` duplicates outline vertex `k`),
/// back `n+m` (upper) and `n+m+1` (lower). `upper[k]`: outline vertex `k` lies at or
/// above the outline centroid; `right[k]`: which diagonal the strip quad of outline
/// edge `k` takes. The outline is convex, so the upper vertices form
/// one contiguous arc and the lower ones the other.
fn close_cage(
    front_triangles: &[[u32; 3]],
    outline: &[usize],
    upper: &[bool],
    right: &[bool],
    n: usize,
) -> Result<Vec<[u32; 3]>, CageError> {
    let m = outline.len();
    let h = |k: usize| outline[k % m] as u32;
    let r = |k: usize| (n + k % m) as u32;
    let (b_up, b_down) = ((n + m) as u32, (n + m + 1) as u32);
    let mut triangles = front_triangles.to_vec();
    // Strip: the sheet traverses outline edge h_k → h_{k+1}; the strip takes it back.
    // Each quad's diagonal is chosen by side, `right[k]` (edge k's middle right of
    // the mirror plane, or always without one), so that mirror edges get mirror
    // diagonals.
    for (k, &right) in right.iter().enumerate() {
        if right {
            triangles.push([h(k + 1), h(k), r(k)]);
            triangles.push([h(k + 1), r(k), r(k + 1)]);
        } else {
            triangles.push([h(k + 1), h(k), r(k + 1)]);
            triangles.push([h(k), r(k), r(k + 1)]);
        }
    }
    // Transitions: `left` is the last upper vertex before the lower arc (counter-
    // clockwise goes right → top → left → bottom), `right` the last lower one.
    let left: Vec<usize> = (0..m).filter(|&k| upper[k] && !upper[(k + 1) % m]).collect();
    let right: Vec<usize> = (0..m).filter(|&k| !upper[k] && upper[(k + 1) % m]).collect();
    let (&[left], &[right]) = (&left[..], &right[..]) else {
        return Err(CageError::NotClosed { open_edges: 0, non_manifold_edges: left.len() + right.len() });
    };
    // Back: the strip traverses rim edge r_k → r_{k+1}; the back takes it back.
    for (k, &is_upper) in upper.iter().enumerate() {
        let (a, b) = (r(k + 1), r(k));
        if k == left {
            // Upper arc meets lower arc on the left: bridge across the back edge.
            triangles.push([a, b, b_up]);
            triangles.push([a, b_up, b_down]);
        } else if k == right {
            // The mirror image of the left bridge: there the lower rim vertex joins
            // both back vertices, so here too (symmetric handles, symmetric cage).
            triangles.push([a, b, b_up]);
            triangles.push([b, b_down, b_up]);
        } else if is_upper {
            triangles.push([a, b, b_up]);
        } else {
            triangles.push([a, b, b_down]);
        }
    }
    Ok(triangles)
}

/// Whether `t` is a front-sheet triangle (all three vertices movable).
fn is_sheet_triangle(cage: &BuiltCage, t: &[u32; 3]) -> bool {
    t.iter().all(|&i| cage.fixed.get(i as usize).is_some_and(|f| !*f))
}

/// The points among `points` inside the view-plane footprint of the triangle
/// `[a, b, c]`, each with its barycentric weights and its lack: how far the sheet
/// must rise there (along +Z) for the point to lie `clearance` behind it (≤ 0: none).
fn points_under_sheet<'a>(
    [a, b, c]: [DVec3; 3],
    points: impl Iterator<Item = &'a DVec3> + 'a,
    clearance: f64,
) -> impl Iterator<Item = ([f64; 3], f64)> + 'a {
    let (lo, hi) =
        (a.truncate().min(b.truncate()).min(c.truncate()), a.truncate().max(b.truncate()).max(c.truncate()));
    let area = (b - a).truncate().perp_dot((c - a).truncate());
    points.filter(move |_| area.abs() >= f64::MIN_POSITIVE).filter_map(move |q| {
        let xy = q.truncate();
        if xy.cmplt(lo).any() || xy.cmpgt(hi).any() {
            return None;
        }
        let wa = (b - *q).truncate().perp_dot((c - *q).truncate()) / area;
        let wb = (c - *q).truncate().perp_dot((a - *q).truncate()) / area;
        let wc = 1.0 - wa - wb;
        if wa < 0.0 || wb < 0.0 || wc < 0.0 {
            return None;
        }
        Some(([wa, wb, wc], q.z + clearance - (wa * a.z + wb * b.z + wc * c.z)))
    })
}

/// For each cage triangle of the front sheet (all three vertices movable), how far
/// the sheet must rise so that every point of `extra` and of the skin inside its
/// view-plane footprint lies at least `clearance` behind it; 0 where nothing is in
/// front, and for all other triangles.
fn sheet_violations(cage: &BuiltCage, extra: &[DVec3], skin: Option<&TriMesh>, clearance: f64) -> Vec<f64> {
    let skin_points = skin.map_or(&[][..], |s| &s.positions[..]);
    cage.triangles
        .iter()
        .map(|t| {
            if !is_sheet_triangle(cage, t) {
                return 0.0;
            }
            let corners = t.map(|i| cage.vertices[i as usize]);
            points_under_sheet(corners, extra.iter().chain(skin_points), clearance)
                .fold(0.0f64, |need, (_, lack)| need.max(lack))
        })
        .collect()
}

/// Per cage vertex, how far it must rise (along +Z) so that every point of `extra`
/// and of the skin in front of a front-sheet triangle ends at least `clearance`
/// behind it. Each such point's lack `need` is shared by the triangle's vertices in
/// proportion to its barycentric weights `w` (the least-norm lift, `need · w_i / Σ w²`,
/// which raises the sheet there by exactly `need`), and each vertex takes the largest
/// share asked of it: the vertices near an offending point rise, those far across
/// the triangle hardly move (a handle must not be pushed centimetres off its skin
/// because a long sheet triangle passes in front of some other part of the face).
/// Handles (vertices below `handles`) are [`HANDLE_STIFFNESS`] times stiffer than
/// helpers (a weighted least-norm lift): where a helper is at hand, it rises instead.
fn sheet_raises(
    cage: &BuiltCage,
    extra: &[DVec3],
    skin: Option<&TriMesh>,
    clearance: f64,
    handles: usize,
) -> Vec<f64> {
    let skin_points = skin.map_or(&[][..], |s| &s.positions[..]);
    let mut raise = vec![0.0f64; cage.vertices.len()];
    let give = |v: u32| if (v as usize) < handles { 1.0 / HANDLE_STIFFNESS } else { 1.0 };
    for t in cage.triangles.iter().filter(|t| is_sheet_triangle(cage, t)) {
        let corners = t.map(|i| cage.vertices[i as usize]);
        for (w, need) in points_under_sheet(corners, extra.iter().chain(skin_points), clearance) {
            if need <= 0.0 {
                continue;
            }
            let norm: f64 = (0..3).map(|k| w[k] * w[k] * give(t[k])).sum();
            for k in 0..3 {
                let r = &mut raise[t[k] as usize];
                *r = r.max(need * w[k] * give(t[k]) / norm + 1e-9);
            }
        }
    }
    raise
}

/// How much stiffer a handle is than a helper when the sheet is lifted off the skin
/// ([`sheet_raises`]).
const HANDLE_STIFFNESS: f64 = 25.0;

mod check;
#[cfg(test)]
use check::triangles_intersect;
pub use check::{check_cage, CageReport};
use check::{self_intersections, topology_check, triangle_boxes, triangle_crosses_mesh};

#[cfg(test)]
mod tests;
