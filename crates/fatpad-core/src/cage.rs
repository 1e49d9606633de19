//! Fat Pad cages built automatically from handle positions (paper, section 3,
//! "Cage Construction"; docs/design.md, "Cages").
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

use glam::{DVec2, DVec3};
use spade::{DelaunayTriangulation, Point2, Triangulation};

use crate::mesh::{MeshError, TriMesh};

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
    validate_params(params)?;
    validate_handles(handles)?;
    if let Some(skin) = skin {
        skin.validate()?;
    }
    // First without outer helpers; then with one outside each outline handle that the
    // first pass pushed off the skin by more than `helper_threshold` (it carried the
    // rim strip over some other part of the face).
    let none = vec![false; handles.len()];
    let first = build_with_helpers(handles, region, params, skin, &none);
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
    match build_with_helpers(handles, region, params, skin, &outer) {
        Ok(cage) => Ok(cage),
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
    let axis = mirror_axis(&front[..handle_count]);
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

/// What [`check_cage`] found: the properties docs/design.md says matter.
#[derive(Clone, Debug, PartialEq)]
pub struct CageReport {
    /// Every edge has exactly two triangles.
    pub closed: bool,
    /// Closed, every edge in two triangles, every vertex's triangles form one fan,
    /// no repeated or out-of-range index.
    pub manifold: bool,
    /// Consistent orientation (each edge traversed once each way) and positive
    /// signed volume: the normals point outward.
    pub outward: bool,
    /// Every handle has its own movable cage vertex, used by a triangle.
    pub handles_present: bool,
    /// Every handle's skin point is inside the cage (winding number ≈ 1).
    pub handles_inside: bool,
    /// Cage triangles intersected by a skin triangle, or (front-sheet triangles: all
    /// three vertices movable) with a skin vertex in front of them within their
    /// footprint in the view plane. 0 without a skin.
    pub skin_crossings: usize,
    /// Skin vertices outside the cage (winding number < 1/2). 0 without a skin.
    pub skin_outside: usize,
    /// Pairs of cage triangles without a common vertex that intersect.
    pub self_intersections: usize,
    /// The smallest interior angle of any cage triangle, degrees.
    pub min_angle_deg: f64,
    /// The smallest interior angle of the front sheet (triangles whose three vertices
    /// move), degrees: slivers there make a handle's influence lopsided.
    pub min_front_angle_deg: f64,
}

/// Checks a cage against what docs/design.md says matters: closed, 2-manifold,
/// consistently outward, every handle present and inside, no cage triangle crossing
/// the skin. Works on any [`BuiltCage`] (also one read back from a rig).
pub fn check_cage(cage: &BuiltCage, handles: &[CageHandle], skin: Option<&TriMesh>) -> CageReport {
    let in_range = cage.triangles.iter().flatten().all(|&i| (i as usize) < cage.vertices.len());
    if !in_range || cage.fixed.len() != cage.vertices.len() {
        return CageReport {
            closed: false,
            manifold: false,
            outward: false,
            handles_present: false,
            handles_inside: false,
            skin_crossings: 0,
            skin_outside: 0,
            self_intersections: 0,
            min_angle_deg: 0.0,
            min_front_angle_deg: 0.0,
        };
    }
    let topo = topology_check(&cage.vertices, &cage.triangles);
    let outward = topo.closed && topo.consistent && cage.signed_volume() > 0.0;

    let mut used = vec![false; cage.vertices.len()];
    for &i in cage.triangles.iter().flatten() {
        used[i as usize] = true;
    }
    let mut seen = vec![false; cage.vertices.len()];
    let handles_present = cage.handle_vertex.len() == handles.len()
        && cage.handle_vertex.iter().all(|&v| {
            let v = v as usize;
            let ok = v < cage.vertices.len() && used[v] && !cage.fixed[v] && !seen[v];
            if ok {
                seen[v] = true;
            }
            ok
        });
    // Winding numbers are integers up to rounding (~1e-12 here); 1/2 separates them.
    let inside = |p: DVec3| winding_number(&cage.vertices, &cage.triangles, p) > 0.5;
    let handles_inside = handles.iter().all(|h| inside(h.position));

    let (skin_crossings, skin_outside) = match skin {
        Some(skin) if skin.validate().is_ok() => {
            let boxes = triangle_boxes(skin);
            let in_front = sheet_violations(cage, &[], Some(skin), 0.0);
            let crossings = cage
                .triangles
                .iter()
                .enumerate()
                .filter(|&(t, tri)| {
                    in_front.get(t).is_some_and(|need| *need > 0.0)
                        || triangle_crosses_mesh(&cage.vertices, tri, skin, &boxes)
                })
                .count();
            let outside = skin.positions.iter().filter(|&&p| !inside(p)).count();
            (crossings, outside)
        }
        _ => (0, 0),
    };
    let smallest = |front_only: bool| {
        cage.triangles
            .iter()
            .filter(|t| !front_only || t.iter().all(|&i| !cage.fixed[i as usize]))
            .map(|t| min_angle(t.map(|i| cage.vertices[i as usize])))
            .fold(f64::INFINITY, f64::min)
            .to_degrees()
    };
    let (min_angle_deg, min_front_angle_deg) = (smallest(false), smallest(true));
    CageReport {
        closed: topo.closed,
        manifold: topo.closed && topo.manifold,
        outward,
        handles_present,
        handles_inside,
        skin_crossings,
        skin_outside,
        self_intersections: self_intersections(&cage.vertices, &cage.triangles),
        min_angle_deg,
        min_front_angle_deg,
    }
}

/// Area-weighted vertex normals averaged over every vertex within `radius`
/// (Euclidean, metres) of each vertex, unit length. For handles on lip, nostril and
/// eyelid borders, whose own vertex normals point along the hole (docs/design.md: use
/// ~1.5 cm); averaging across the hole is intended. A `radius` that is not positive
/// and finite gives the plain area-weighted vertex normals.
pub fn smoothed_normals(mesh: &TriMesh, radius: f64) -> Vec<DVec3> {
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

/// [`smoothed_normals`] at the vertices `at` only (in that order), bit for bit the
/// same values: neighbours are summed in the order the grid of the full version visits
/// them. What the bake needs (handle normals) without the cost of every vertex on a
/// dense head.
pub fn smoothed_normals_at(mesh: &TriMesh, radius: f64, at: &[u32]) -> Vec<DVec3> {
    let count = mesh.positions.len();
    let mut weighted = vec![DVec3::ZERO; count];
    for t in &mesh.triangles {
        if t.iter().any(|&i| i as usize >= count) {
            continue;
        }
        let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in t {
            weighted[i as usize] += n;
        }
    }
    let plain = !(radius > 0.0 && radius.is_finite());
    let cell = |p: DVec3| (p / radius).floor().as_i64vec3().to_array();
    let r2 = radius * radius;
    at.iter()
        .map(|&v| {
            let Some(&p) = mesh.positions.get(v as usize) else { return DVec3::ZERO };
            if plain {
                return weighted[v as usize].normalize_or_zero();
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
    let Some(x0) = mirror_axis(&front[..handles]) else { return Ok(()) };
    let scale = front.iter().map(|p| p.truncate().length()).fold(1.0f64, f64::max);
    let tol = 1e-9 * scale;
    let side = |p: DVec3| {
        if (p.x - x0).abs() <= tol {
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
/// extent), if any: every point has a mirror image among them.
fn mirror_axis(points: &[DVec3]) -> Option<f64> {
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
    symmetric.then_some(x0)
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

// ---------------------------------------------------------------------------
// Checks

struct TopologyFacts {
    closed: bool,
    manifold: bool,
    consistent: bool,
    open_edges: usize,
    non_manifold_edges: usize,
}

fn topology_check(vertices: &[DVec3], triangles: &[[u32; 3]]) -> TopologyFacts {
    use std::collections::HashMap;
    let mut edges: HashMap<(u32, u32), (usize, i32)> = HashMap::new();
    let mut repeated = false;
    for t in triangles {
        repeated |= t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
        for k in 0..3 {
            let (u, v) = (t[k], t[(k + 1) % 3]);
            let e = edges.entry((u.min(v), u.max(v))).or_insert((0, 0));
            e.0 += 1;
            e.1 += if u < v { 1 } else { -1 };
        }
    }
    let open_edges = edges.values().filter(|(c, _)| *c < 2).count();
    let mut non_manifold_edges = edges.values().filter(|(c, _)| *c > 2).count();
    let consistent = edges.values().all(|(c, d)| *c != 2 || *d == 0);
    // Vertex manifoldness: the triangles around each vertex form a single fan.
    let mut around: Vec<Vec<(u32, u32)>> = vec![Vec::new(); vertices.len()];
    for t in triangles {
        for k in 0..3 {
            if let Some(list) = around.get_mut(t[k] as usize) {
                list.push((t[(k + 1) % 3], t[(k + 2) % 3]));
            }
        }
    }
    for fan in around.iter().filter(|f| !f.is_empty()) {
        // Walk the link from the first edge; a single cycle visits every edge.
        let mut at = fan[0].1;
        let mut steps = 1;
        while at != fan[0].0 && steps <= fan.len() {
            match fan.iter().find(|(a, _)| *a == at) {
                Some(&(_, b)) => at = b,
                None => break,
            }
            steps += 1;
        }
        if at != fan[0].0 || steps != fan.len() {
            non_manifold_edges += 1;
        }
    }
    let closed = open_edges == 0 && !triangles.is_empty();
    TopologyFacts {
        closed,
        manifold: closed && non_manifold_edges == 0 && !repeated,
        consistent,
        open_edges,
        non_manifold_edges,
    }
}

fn signed_volume(vertices: &[DVec3], triangles: &[[u32; 3]]) -> f64 {
    triangles
        .iter()
        .filter(|t| t.iter().all(|&i| (i as usize) < vertices.len()))
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            a.dot(b.cross(c))
        })
        .sum::<f64>()
        / 6.0
}

/// Generalised winding number of a closed triangle surface about `p` (sum of signed
/// solid angles, Van Oosterom & Strackee 1983, over 4π): 1 inside an outward cage.
fn winding_number(vertices: &[DVec3], triangles: &[[u32; 3]], p: DVec3) -> f64 {
    let total: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize] - p);
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c));
            let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
            2.0 * num.atan2(den)
        })
        .sum();
    total / (4.0 * std::f64::consts::PI)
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

type Aabb = (DVec3, DVec3);

fn triangle_boxes(mesh: &TriMesh) -> Vec<Aabb> {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            (a.min(b).min(c), a.max(b).max(c))
        })
        .collect()
}

/// Whether the cage triangle `tri` intersects any skin triangle (brute force with a
/// bounding-box prefilter: ~100 cage triangles against ~10⁴ skin triangles).
fn triangle_crosses_mesh(vertices: &[DVec3], tri: &[u32; 3], skin: &TriMesh, boxes: &[Aabb]) -> bool {
    let t = tri.map(|i| vertices[i as usize]);
    let (lo, hi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
    skin.triangles.iter().zip(boxes).any(|(s, (slo, shi))| {
        if slo.cmpgt(hi).any() || shi.cmplt(lo).any() {
            return false;
        }
        triangles_intersect(t, s.map(|i| skin.positions[i as usize]))
    })
}

/// Pairs of cage triangles that share no vertex and intersect.
fn self_intersections(vertices: &[DVec3], triangles: &[[u32; 3]]) -> usize {
    let tris: Vec<[DVec3; 3]> = triangles
        .iter()
        .filter(|t| t.iter().all(|&i| (i as usize) < vertices.len()))
        .map(|t| t.map(|i| vertices[i as usize]))
        .collect();
    let mut pairs = 0;
    for i in 0..triangles.len().min(tris.len()) {
        for j in i + 1..tris.len() {
            if triangles[i].iter().any(|v| triangles[j].contains(v)) {
                continue;
            }
            if triangles_intersect(tris[i], tris[j]) {
                pairs += 1;
            }
        }
    }
    pairs
}

fn orient3d(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> f64 {
    (b - a).cross(c - a).dot(d - a)
}

/// Whether segment `pq` meets triangle `abc` (touching counts). Coplanar segments
/// are left to the coplanar test of [`triangles_intersect`].
fn segment_meets_triangle(p: DVec3, q: DVec3, [a, b, c]: [DVec3; 3]) -> bool {
    let (dp, dq) = (orient3d(a, b, c, p), orient3d(a, b, c, q));
    if (dp > 0.0 && dq > 0.0) || (dp < 0.0 && dq < 0.0) || (dp == 0.0 && dq == 0.0) {
        return false;
    }
    let s = [orient3d(p, q, a, b), orient3d(p, q, b, c), orient3d(p, q, c, a)];
    s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
}

/// Triangle–triangle intersection (touching counts). Two non-coplanar triangles meet
/// iff an edge of one meets the other: their intersection is a segment whose ends lie
/// on edges. Coplanar triangles are tested in 2D in the plane's dominant projection.
fn triangles_intersect(t: [DVec3; 3], u: [DVec3; 3]) -> bool {
    let n = (t[1] - t[0]).cross(t[2] - t[0]);
    let scale = (t[1] - t[0]).length_squared().max((t[2] - t[0]).length_squared());
    let coplanar = u.iter().all(|&p| {
        let d = n.dot(p - t[0]);
        d.abs() <= 1e-12 * n.length() * scale.sqrt()
    });
    if coplanar && n.length_squared() > 0.0 {
        return coplanar_triangles_intersect(t, u, n);
    }
    (0..3).any(|k| segment_meets_triangle(t[k], t[(k + 1) % 3], u))
        || (0..3).any(|k| segment_meets_triangle(u[k], u[(k + 1) % 3], t))
}

fn coplanar_triangles_intersect(t: [DVec3; 3], u: [DVec3; 3], n: DVec3) -> bool {
    let a = n.abs();
    let project = |p: DVec3| {
        if a.x >= a.y && a.x >= a.z {
            DVec2::new(p.y, p.z)
        } else if a.y >= a.z {
            DVec2::new(p.z, p.x)
        } else {
            DVec2::new(p.x, p.y)
        }
    };
    let (t2, u2) = (t.map(project), u.map(project));
    let cross = |o: DVec2, p: DVec2, q: DVec2| (p - o).perp_dot(q - o);
    let segments_meet = |p1: DVec2, p2: DVec2, q1: DVec2, q2: DVec2| {
        let (d1, d2) = (cross(q1, q2, p1), cross(q1, q2, p2));
        let (d3, d4) = (cross(p1, p2, q1), cross(p1, p2, q2));
        // The box test rules out disjoint collinear segments, where all four are 0.
        let boxes = p1.min(p2).cmple(q1.max(q2)).all() && q1.min(q2).cmple(p1.max(p2)).all();
        boxes && d1 * d2 <= 0.0 && d3 * d4 <= 0.0
    };
    let inside = |p: DVec2, tri: [DVec2; 3]| {
        let s = [cross(tri[0], tri[1], p), cross(tri[1], tri[2], p), cross(tri[2], tri[0], p)];
        s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
    };
    (0..3).any(|i| (0..3).any(|j| segments_meet(t2[i], t2[(i + 1) % 3], u2[j], u2[(j + 1) % 3])))
        || inside(t2[0], u2)
        || inside(u2[0], t2)
}

fn min_angle([a, b, c]: [DVec3; 3]) -> f64 {
    let angle = |p: DVec3, q: DVec3, r: DVec3| (q - p).angle_between(r - p);
    angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothed_normals_at_some_vertices_are_the_full_ones_bit_for_bit() {
        let mesh = crate::shapes::icosphere(3, 0.1);
        for radius in [0.0, 0.015, 0.05] {
            let all = smoothed_normals(&mesh, radius);
            let at: Vec<u32> = (0..mesh.positions.len() as u32).step_by(7).collect();
            let some = smoothed_normals_at(&mesh, radius, &at);
            for (k, &v) in at.iter().enumerate() {
                assert_eq!(
                    some[k].to_array().map(f64::to_bits),
                    all[v as usize].to_array().map(f64::to_bits)
                );
            }
        }
    }
    use crate::rng::SplitMix64;
    use crate::shapes;

    /// A synthetic head: an ellipsoid of semi-axes 9 × 12 × 10 cm with a nose bump
    /// (2.5 cm high, σ = 1.2 cm) and a mouth dent (6 mm deep, 4 cm wide, at y = −5 cm)
    /// and a mentolabial sulcus (8 mm deep, σ = 5 mm, at y = −7 cm) on its front half. Closed,
    /// 10242 vertices, edges ~3.5 mm.
    fn head() -> TriMesh {
        let mut mesh = shapes::icosphere(5, 1.0);
        for p in &mut mesh.positions {
            *p *= DVec3::new(0.09, 0.12, 0.10);
            if p.z > 0.0 {
                let front = (p.z / 0.10).powi(2); // fades the features out towards the sides
                let nose = 0.025 * (-(p.x * p.x + (p.y + 0.005).powi(2)) / (2.0 * 0.012f64.powi(2))).exp();
                let mouth = 0.006
                    * (-(p.x * p.x) / (2.0 * 0.02f64.powi(2))
                        - (p.y + 0.05).powi(2) / (2.0 * 0.005f64.powi(2)))
                    .exp();
                let sulcus = 0.008
                    * (-(p.x * p.x) / (2.0 * 0.02f64.powi(2))
                        - (p.y + 0.07).powi(2) / (2.0 * 0.005f64.powi(2)))
                    .exp();
                p.z += front * (nose - mouth - sulcus);
            }
        }
        mesh
    }

    /// The front skin vertex nearest to `(x, y)` in the view plane.
    fn front_vertex(skin: &TriMesh, x: f64, y: f64) -> usize {
        let target = DVec2::new(x, y);
        (0..skin.positions.len())
            .filter(|&i| skin.positions[i].z > 0.0)
            .min_by(|&a, &b| {
                let da = skin.positions[a].truncate().distance(target);
                let db = skin.positions[b].truncate().distance(target);
                da.total_cmp(&db)
            })
            .expect("the head has a front")
    }

    /// Kinds of handle in the test sets: plain, nose (depth only), hole border with
    /// a smoothed normal, hole border along the view direction.
    #[derive(Clone, Copy)]
    enum Kind {
        Plain,
        Nose,
        Border,
        View,
    }

    fn handles(skin: &TriMesh, specs: &[(&str, f64, f64, Kind)]) -> Vec<CageHandle> {
        let normals = skin.vertex_normals();
        let smooth = smoothed_normals(skin, 0.015);
        specs
            .iter()
            .map(|&(name, x, y, kind)| {
                let v = front_vertex(skin, x, y);
                let (normal, rule) = match kind {
                    Kind::Plain => (normals[v], OffsetRule::Normal),
                    Kind::Nose => (normals[v], OffsetRule::DepthOnly),
                    Kind::Border => (smooth[v], OffsetRule::Normal),
                    Kind::View => (normals[v], OffsetRule::ViewDirection),
                };
                CageHandle::new(name, skin.positions[v], normal, rule)
            })
            .collect()
    }

    const UPPER: &[(&str, f64, f64, Kind)] = &[
        ("foreheadLeft", -0.045, 0.075, Kind::Plain),
        ("foreheadCentre", 0.0, 0.08, Kind::Plain),
        ("foreheadRight", 0.045, 0.075, Kind::Plain),
        ("templeLeft", -0.075, 0.035, Kind::Plain),
        ("templeRight", 0.075, 0.035, Kind::Plain),
        ("browLeft", -0.035, 0.045, Kind::Plain),
        ("browRight", 0.035, 0.045, Kind::Plain),
        ("upperLidLeft", -0.035, 0.028, Kind::View),
        ("upperLidRight", 0.035, 0.028, Kind::View),
        ("lowerLidLeft", -0.035, 0.012, Kind::View),
        ("lowerLidRight", 0.035, 0.012, Kind::View),
        ("noseDorsum", 0.0, 0.02, Kind::Nose),
        ("noseTip", 0.0, -0.005, Kind::Nose),
        ("besideNoseLeft", -0.02, -0.005, Kind::Plain), // concave: foot of the nose bump
        ("besideNoseRight", 0.02, -0.005, Kind::Plain),
        ("nostrilLeft", -0.011, -0.022, Kind::View),
        ("nostrilRight", 0.011, -0.022, Kind::View),
        ("cheekLeft", -0.06, -0.01, Kind::Plain),
        ("cheekRight", 0.06, -0.01, Kind::Plain),
        ("nasolabialLeft", -0.035, -0.03, Kind::Plain),
        ("nasolabialRight", 0.035, -0.03, Kind::Plain),
        ("upperLipLeft", -0.014, -0.043, Kind::Border),
        ("upperLipCentre", 0.0, -0.044, Kind::Border),
        ("upperLipRight", 0.014, -0.043, Kind::Border),
    ];

    const LOWER: &[(&str, f64, f64, Kind)] = &[
        ("mouthCornerLeft", -0.024, -0.05, Kind::Border), // concave: inside the mouth dent
        ("mouthCornerRight", 0.024, -0.05, Kind::Border),
        ("lowerLipLeft", -0.013, -0.056, Kind::Border),
        ("lowerLipCentre", 0.0, -0.057, Kind::Border),
        ("lowerLipRight", 0.013, -0.056, Kind::Border),
        ("jowlLeft", -0.06, -0.06, Kind::Plain),
        ("jowlRight", 0.06, -0.06, Kind::Plain),
        ("mentolabialSulcus", 0.0, -0.07, Kind::Plain), // concave: the groove above the chin
        ("chinLeft", -0.025, -0.08, Kind::Plain),
        ("chin", 0.0, -0.09, Kind::Plain),
        ("chinRight", 0.025, -0.08, Kind::Plain),
        ("jawLeft", -0.045, -0.09, Kind::Plain),
        ("jawRight", 0.045, -0.09, Kind::Plain),
    ];

    /// Whether handle `i` lies behind the plane of some three other handles whose
    /// front-view triangle contains it.
    fn hidden_behind_others(hs: &[CageHandle], i: usize) -> bool {
        let p = hs[i].position;
        let others: Vec<DVec3> =
            hs.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, h)| h.position).collect();
        let m = others.len();
        (0..m).any(|a| {
            (a + 1..m).any(|b| {
                (b + 1..m).any(|c| {
                    let [ta, tb, tc] = [others[a], others[b], others[c]];
                    let area = (tb - ta).truncate().perp_dot((tc - ta).truncate());
                    if area.abs() < 1e-8 {
                        return false;
                    }
                    let wa = (tb - p).truncate().perp_dot((tc - p).truncate()) / area;
                    let wb = (tc - p).truncate().perp_dot((ta - p).truncate()) / area;
                    let wc = 1.0 - wa - wb;
                    wa > 0.0 && wb > 0.0 && wc > 0.0 && wa * ta.z + wb * tb.z + wc * tc.z > p.z + 1e-4
                })
            })
        })
    }

    fn assert_sound(cage: &BuiltCage, handles: &[CageHandle], skin: Option<&TriMesh>) -> CageReport {
        let report = check_cage(cage, handles, skin);
        assert!(report.closed && report.manifold && report.outward, "{report:?}");
        assert!(report.handles_present && report.handles_inside, "{report:?}");
        assert_eq!(report.self_intersections, 0, "{report:?}");
        assert!(cage.signed_volume() > 0.0);
        // The cage mesh passes the crate's own validation without a warning.
        assert_eq!(cage.to_mesh().validate(), Ok(vec![]));
        // Handles first, movable; then the helpers (movable sheet vertices that no
        // handle drives); everything after them fixed (rim and back).
        assert_eq!(cage.handle_vertex, (0..handles.len() as u32).collect::<Vec<_>>());
        assert!(cage.fixed[..handles.len()].iter().all(|f| !f));
        let sheet = cage.fixed.iter().position(|f| *f).expect("a rim");
        assert!(sheet >= handles.len());
        assert!(cage.fixed[sheet..].iter().all(|f| *f));
        report
    }

    #[test]
    fn both_cages_on_the_head_are_closed_outward_and_clear_the_skin() {
        let skin = head();
        let params = CageParams::default();
        for (region, specs) in [(CageRegion::Upper, UPPER), (CageRegion::Lower, LOWER)] {
            let hs = handles(&skin, specs);
            let cage = build_cage(&hs, region, &params, Some(&skin)).expect("cage");
            let report = assert_sound(&cage, &hs, Some(&skin));
            assert_eq!(report.skin_crossings, 0, "{region:?}: {report:?}");
            // A closed head that no cage triangle crosses lies wholly inside.
            assert_eq!(report.skin_outside, 0, "{region:?}: {report:?}");
            // The front region near the handles, explicitly: winding number 1. The sum
            // of solid angles is an integer up to rounding, ~1e-13 for 100 triangles.
            for p in skin.positions.iter().filter(|p| hs.iter().any(|h| h.position.distance(**p) < 0.02)) {
                let w = winding_number(&cage.vertices, &cage.triangles, *p);
                assert!((w - 1.0).abs() < 1e-9, "{region:?}: winding {w} at {p}");
            }
            // Two back vertices, behind the whole head.
            let back = &cage.vertices[cage.vertices.len() - 2..];
            assert!(back.iter().all(|b| b.z < -0.10 - params.back_depth + 1e-12));
            // Rim vertices lie outside the outline in the view plane and behind it.
            // The front sheet is the handles and helpers, the movable vertices.
            let sheet = cage.fixed.iter().position(|f| *f).expect("a rim");
            let rim_count = cage.vertices.len() - sheet - 2;
            assert!(rim_count >= 3);
            // The outline is convex and each rim vertex lies on an outward miter at
            // least rim_margin out, so it is that far from every front vertex.
            for r in &cage.vertices[sheet..sheet + rim_count] {
                for f in &cage.vertices[..sheet] {
                    assert!(r.truncate().distance(f.truncate()) >= params.rim_margin - 1e-12);
                }
            }
            // Plain Delaunay of scattered handles leaves hull slivers of a few degrees;
            // 2° only guards against degenerate triangles.
            assert!(report.min_angle_deg > 2.0 && report.min_front_angle_deg > 2.0, "{region:?}: {report:?}");
        }
    }

    #[test]
    fn concave_handles_stay_cage_vertices() {
        let skin = head();
        let hs = handles(&skin, UPPER);
        let cage = build_cage(&hs, CageRegion::Upper, &CageParams::default(), Some(&skin)).expect("cage");
        for name in ["besideNoseLeft", "besideNoseRight"] {
            let i = hs.iter().position(|h| h.name == name).expect("named");
            let v = cage.handle_vertex[i];
            assert!(cage.triangles.iter().flatten().any(|&t| t == v), "{name} dropped");
            // It really sits in a concave place: some three other handles span, in the
            // front view, a triangle over it whose plane passes in front of it — the
            // front of a 3D convex hull through them would skip it.
            assert!(hidden_behind_others(&hs, i), "{name} is not in a concave place");
        }
        let lower = handles(&skin, LOWER);
        let i = lower.iter().position(|h| h.name == "mentolabialSulcus").expect("named");
        assert!(hidden_behind_others(&lower, i), "the sulcus is not in a concave place");
        let cage = build_cage(&lower, CageRegion::Lower, &CageParams::default(), Some(&skin)).expect("cage");
        assert_sound(&cage, &lower, Some(&skin));
    }

    #[test]
    fn nose_moves_in_depth_only_and_lower_offset_is_twice_upper() {
        let skin = head();
        let params = CageParams::default();
        let hs = handles(&skin, UPPER);
        let cage = build_cage(&hs, CageRegion::Upper, &params, Some(&skin)).expect("cage");
        for (h, &v) in hs.iter().zip(&cage.handle_vertex) {
            let moved = cage.vertices[v as usize] - h.position;
            if h.rule != OffsetRule::Normal {
                assert_eq!(moved.truncate(), DVec2::ZERO, "{} moved sideways", h.name);
                assert!(moved.z >= params.offset - 1e-15, "{}", h.name);
            } else {
                // Pushing off the skin only ever adds depth to the normal offset.
                let offset = handle_offset(h, CageRegion::Upper, &params);
                assert!((moved.truncate() - offset.truncate()).length() < 1e-15, "{}", h.name);
                assert!(moved.z >= offset.z - 1e-15, "{}", h.name);
            }
        }
        for h in &hs {
            let up = handle_offset(h, CageRegion::Upper, &params);
            let low = handle_offset(h, CageRegion::Lower, &params);
            assert!((low - 2.0 * up).length() < 1e-15, "{}", h.name);
            let expected = match h.rule {
                OffsetRule::Normal | OffsetRule::ViewDirection => params.offset,
                OffsetRule::DepthOnly => params.offset / h.normal.normalize().z.max(0.5),
            };
            assert!((up.length() - expected).abs() < 1e-15, "{}", h.name);
        }
        // Without a skin nothing is pushed on a convex set of handles: the built cage
        // shows the raw offsets, twice as large on the lower face.
        let sphere = shapes::icosphere(3, 0.1);
        let normals = sphere.vertex_normals();
        let hs: Vec<CageHandle> = (0..sphere.positions.len())
            .filter(|&i| sphere.positions[i].z > 0.06)
            .map(|i| CageHandle::new(format!("h{i}"), sphere.positions[i], normals[i], OffsetRule::Normal))
            .collect();
        let up = build_cage(&hs, CageRegion::Upper, &params, None).expect("upper");
        let low = build_cage(&hs, CageRegion::Lower, &params, None).expect("lower");
        assert_sound(&up, &hs, None);
        assert_sound(&low, &hs, None);
        for (i, h) in hs.iter().enumerate() {
            let du = up.vertices[i] - h.position;
            let dl = low.vertices[i] - h.position;
            // 1e-15 m: a few ulps of 0.1 m coordinates.
            assert!((dl - 2.0 * du).length() < 1e-15, "{}", h.name);
            assert!((du.length() - params.offset).abs() < 1e-15);
        }
    }

    #[test]
    fn random_handle_sets_give_sound_cages() {
        // Random handles on the head's front, seeded; with and without the skin.
        let skin = head();
        let normals = smoothed_normals(&skin, 0.01);
        let mut rng = SplitMix64::new(0x0CA6E);
        let front: Vec<usize> = (0..skin.positions.len()).filter(|&i| skin.positions[i].z > 0.04).collect();
        for round in 0..6 {
            let count = 3 + rng.below(30) as usize;
            let mut chosen: Vec<usize> = Vec::new();
            while chosen.len() < count {
                let v = front[rng.below(front.len() as u64) as usize];
                if !chosen.contains(&v) {
                    chosen.push(v);
                }
            }
            let hs: Vec<CageHandle> = chosen
                .iter()
                .map(|&v| CageHandle::new(format!("v{v}"), skin.positions[v], normals[v], OffsetRule::Normal))
                .collect();
            let region = if round % 2 == 0 { CageRegion::Upper } else { CageRegion::Lower };
            let bare = build_cage(&hs, region, &CageParams::default(), None).expect("bare cage");
            assert_sound(&bare, &hs, None);
            let cage = build_cage(&hs, region, &CageParams::default(), Some(&skin)).expect("cage");
            let report = assert_sound(&cage, &hs, Some(&skin));
            assert_eq!((report.skin_crossings, report.skin_outside), (0, 0), "round {round}: {report:?}");
        }
    }

    #[test]
    fn mirror_symmetric_handles_give_a_mirror_symmetric_cage() {
        // The upper handle layout on a symmetric surface: two mirror pairs are always
        // cocircular in the front view, so plain Delaunay tie-breaking picks one of
        // two mirror diagonals (the default face's L/R skin factors differed by 2.5×).
        // Also the smallest case: an isosceles trapezoid, whose two diagonals are
        // mirror images of each other.
        let trapezoid: &[(&str, f64, f64, Kind)] = &[
            ("a", -0.03, 0.0, Kind::Plain),
            ("b", 0.03, 0.0, Kind::Plain),
            ("c", -0.015, 0.03, Kind::Plain),
            ("d", 0.015, 0.03, Kind::Plain),
        ];
        for specs in [UPPER, trapezoid] {
            assert_mirror_symmetric(specs);
        }
    }

    fn assert_mirror_symmetric(specs: &[(&str, f64, f64, Kind)]) {
        let surface = |x: f64, y: f64| DVec3::new(x, y, 0.1 - 3.0 * x * x - y * y);
        let hs: Vec<CageHandle> = specs
            .iter()
            .map(|&(name, x, y, _)| {
                let normal = DVec3::new(6.0 * x, 2.0 * y, 1.0);
                CageHandle::new(name, surface(x, y), normal, OffsetRule::Normal)
            })
            .collect();
        let cage = build_cage(&hs, CageRegion::Upper, &CageParams::default(), None).expect("cage");
        assert_sound(&cage, &hs, None);
        let mirror = |p: DVec3| DVec3::new(-p.x, p.y, p.z);
        let twin: Vec<usize> = cage
            .vertices
            .iter()
            .map(|&p| {
                let m = mirror(p);
                cage.vertices.iter().position(|q| q.distance(m) < 1e-12).expect("a mirror vertex")
            })
            .collect();
        let mut triangles: Vec<[u32; 3]> = cage.triangles.iter().map(|t| canonical(*t)).collect();
        triangles.sort_unstable();
        for t in &cage.triangles {
            // Mirroring reverses orientation.
            let m = canonical([t[0], t[2], t[1]].map(|v| twin[v as usize] as u32));
            assert!(triangles.binary_search(&m).is_ok(), "{t:?} has no mirror triangle");
        }
        for (i, &j) in twin.iter().enumerate().take(hs.len()) {
            assert_eq!(cage.fixed[i], cage.fixed[j]);
        }
    }

    /// A triangle's rotation that starts at its smallest index.
    fn canonical(t: [u32; 3]) -> [u32; 3] {
        let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
        [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
    }

    #[test]
    fn three_handles_make_a_cage() {
        let hs = [DVec3::new(-0.03, 0.0, 0.0), DVec3::new(0.03, 0.0, 0.0), DVec3::new(0.0, 0.04, 0.0)]
            .iter()
            .enumerate()
            .map(|(i, &p)| CageHandle::new(format!("h{i}"), p, DVec3::Z, OffsetRule::Normal))
            .collect::<Vec<_>>();
        let cage = build_cage(&hs, CageRegion::Upper, &CageParams::default(), None).expect("cage");
        assert_sound(&cage, &hs, None);
        // The two lower handles are mirror images about x = 0: their outline edge
        // crosses the mirror plane and gets a midline helper. 4 front + 4 rim + 2
        // back; 2 front + 8 strip + 4 + 2 back triangles.
        assert_eq!((cage.vertices.len(), cage.triangles.len()), (10, 16));
        assert!(cage.vertices[3].x.abs() < 1e-15 && !cage.fixed[3]);
        // Without the mirror image there is nothing to split: 3 front + 3 rim + 2
        // back; 1 front + 6 strip + 3 + 2 back triangles.
        let mut skew = hs.clone();
        skew[1].position.x = 0.031;
        let cage = build_cage(&skew, CageRegion::Upper, &CageParams::default(), None).expect("cage");
        assert_sound(&cage, &skew, None);
        assert_eq!((cage.vertices.len(), cage.triangles.len()), (8, 12));
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let skin = head();
        let hs = handles(&skin, UPPER);
        let params = CageParams::default();
        let build = |hs: &[CageHandle]| build_cage(hs, CageRegion::Upper, &params, None);
        assert!(matches!(build(&hs[..2]), Err(CageError::TooFewHandles { count: 2, min: 3 })));
        assert!(matches!(build(&[]), Err(CageError::TooFewHandles { count: 0, .. })));

        let mut dup = hs.clone();
        dup[5].position = dup[2].position;
        dup[5].normal = dup[2].normal;
        assert!(matches!(build(&dup), Err(CageError::DuplicateHandle { first: 2, second: 5, .. })));

        let mut nan = hs.clone();
        nan[3].position.y = f64::NAN;
        assert!(matches!(build(&nan), Err(CageError::NonFinite { handle: 3, what: "position", .. })));
        let mut nan = hs.clone();
        nan[0].normal = DVec3::new(0.0, f64::INFINITY, 1.0);
        assert!(matches!(build(&nan), Err(CageError::NonFinite { handle: 0, what: "normal", .. })));
        let mut zero = hs.clone();
        zero[1].normal = DVec3::ZERO;
        assert!(matches!(build(&zero), Err(CageError::ZeroNormal { handle: 1, .. })));
        // ViewDirection ignores the normal, so a zero one is fine there.
        let mut view = hs.clone();
        view[7].normal = DVec3::ZERO;
        assert!(build(&view).is_ok());

        let line: Vec<CageHandle> = (0..5)
            .map(|i| {
                CageHandle::new("l", DVec3::new(0.01 * i as f64, 0.0, 0.0), DVec3::Z, OffsetRule::Normal)
            })
            .collect();
        assert_eq!(build(&line), Err(CageError::Collinear));

        let bad = CageParams { offset: -0.01, ..CageParams::default() };
        assert!(matches!(
            build_cage(&hs, CageRegion::Upper, &bad, None),
            Err(CageError::InvalidParameter { name: "offset", .. })
        ));
        let bad = CageParams { clearance: f64::NAN, ..CageParams::default() };
        assert!(matches!(
            build_cage(&hs, CageRegion::Upper, &bad, None),
            Err(CageError::InvalidParameter { name: "clearance", .. })
        ));
        let mut broken = skin.clone();
        broken.triangles[0][0] = 1_000_000;
        assert!(matches!(
            build_cage(&hs, CageRegion::Upper, &params, Some(&broken)),
            Err(CageError::Skin(MeshError::IndexOutOfRange { .. }))
        ));
    }

    #[test]
    fn impossible_clearing_is_reported_with_the_cage() {
        let skin = head();
        let hs = handles(&skin, UPPER);
        let params = CageParams { max_push_iterations: 0, ..CageParams::default() };
        // A skin that pokes far through the front: the head moved 5 cm forward.
        let mut forward = skin.clone();
        for p in &mut forward.positions {
            p.z += 0.05;
        }
        match build_cage(&hs, CageRegion::Upper, &params, Some(&forward)) {
            Err(CageError::SkinCrossings { crossings, iterations: 0, cage }) => {
                assert!(crossings > 0);
                assert!(check_cage(&cage, &hs, Some(&forward)).skin_crossings > 0);
            }
            other => panic!("expected SkinCrossings, got {other:?}"),
        }
    }

    #[test]
    fn smoothed_normals_straighten_a_hole_border() {
        // A flat sheet facing +Z: every smoothed normal is +Z, however small the radius.
        let grid = shapes::grid(9, 9, 0.08, 0.3, 3);
        for n in smoothed_normals(&grid, 0.015) {
            assert!((n - DVec3::Z).length() < 1e-12);
        }
        // A lip rolling into a mouth: a flat sheet (5 mm cells) whose hole border is
        // sunk 4 mm. The border's vertex normals tilt ~40° into the hole; averaged over
        // 1.5 cm (both sides of the hole, the flat around) they are within 15° of +Z.
        let mut lip = shapes::grid_with_hole(17, 17, 0.08, 6, 10);
        let topo = crate::mesh::Topology::new(&lip);
        let border = topo.boundary_loops(&lip).into_iter().find(|l| l.len() == 16).expect("hole loop");
        for &v in &border {
            lip.positions[v as usize].z = -0.004;
        }
        let plain = lip.vertex_normals();
        let smooth = smoothed_normals(&lip, 0.015);
        for &v in &border {
            let (p, s) = (plain[v as usize], smooth[v as usize]);
            assert!((s.length() - 1.0).abs() < 1e-12);
            assert!(p.angle_between(DVec3::Z) > 25f64.to_radians(), "plain {p}");
            assert!(s.angle_between(DVec3::Z) < 15f64.to_radians(), "smooth {s}");
        }
        let skin = head();
        // A radius that is not positive falls back to the vertex normals.
        assert_eq!(smoothed_normals(&skin, 0.0), skin.vertex_normals());
    }

    #[test]
    fn winding_number_and_triangle_intersection() {
        let cube = shapes::unit_cube();
        let w = |p| winding_number(&cube.positions, &cube.triangles, p);
        assert!((w(DVec3::splat(0.5)) - 1.0).abs() < 1e-12);
        assert!(w(DVec3::splat(1.5)).abs() < 1e-12);
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        // Piercing, touching at a vertex, parallel, coplanar overlapping, coplanar apart.
        assert!(triangles_intersect(
            t,
            [DVec3::new(0.2, 0.2, -1.0), DVec3::new(0.2, 0.2, 1.0), DVec3::new(2.0, 2.0, 0.5)]
        ));
        assert!(triangles_intersect(
            t,
            [DVec3::new(0.0, 0.0, 0.0), DVec3::new(-1.0, 0.0, 1.0), DVec3::new(0.0, -1.0, 1.0)]
        ));
        assert!(!triangles_intersect(t, t.map(|p| p + DVec3::Z * 0.1)));
        assert!(triangles_intersect(t, t.map(|p| p + DVec3::new(0.2, 0.2, 0.0))));
        assert!(!triangles_intersect(t, t.map(|p| p + DVec3::new(2.0, 0.0, 0.0))));
        assert!(!triangles_intersect(
            t,
            [DVec3::new(0.6, 0.6, -1.0), DVec3::new(0.6, 0.6, 1.0), DVec3::new(2.0, 2.0, 0.0)]
        ));
    }

    #[test]
    fn green_coordinates_accept_the_cages_and_each_handle_pulls_its_skin() {
        // The prototype's failure: a handle pushed along a useless normal ended up
        // outside its cage and φ_h at its own skin point was −0.42. With the cage
        // here every handle's φ_h at its skin point is positive.
        let skin = head();
        for (region, specs) in [(CageRegion::Upper, UPPER), (CageRegion::Lower, LOWER)] {
            let hs = handles(&skin, specs);
            let built = build_cage(&hs, region, &CageParams::default(), Some(&skin)).expect("cage");
            let cage = crate::green::Cage::new(built.to_mesh()).expect("Green cage");
            for (h, &v) in hs.iter().zip(&built.handle_vertex) {
                let w = cage.winding_number(h.position);
                let ours = winding_number(&built.vertices, &built.triangles, h.position);
                assert!((w - 1.0).abs() < 1e-9 && (ours - w).abs() < 1e-9, "{}: {w} {ours}", h.name);
                let phi = cage.coordinates(h.position).expect("finite").phi[v as usize];
                assert!(phi > 0.0, "{region:?} {}: φ_h = {phi}", h.name);
            }
        }
    }
}
