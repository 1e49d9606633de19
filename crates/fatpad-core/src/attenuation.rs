//! Per-pad attenuation weights (Colas et al., "Fat Pad Cages", section "Fat Pads",
//! equation 1): for handle `h` of pad `p` and vertex `v` of `p`,
//!
//! ```text
//! w(v, h) = (d(v,h) − d(i,h))² / d(i,h)²
//! ```
//!
//! with `d` the exact geodesic distance inside the pad and `i` the point where the
//! pad border meets the plane P through `h` spanned by the line h→v and the handle
//! normal N. Movable borders (lip, nostril, eyelid openings) carry a scalar
//! `m ∈ [0, 1]` that ramps along the border, and docs/design.md's blend applies:
//! `w = m(i) + (1 − m(i))·(d(v,h) − d(i,h))²/d(i,h)²`.
//!
//! The fall-off from the handle to the border is a [`Falloff`] of `r = d(v,h)/d(i,h)`:
//! the paper's `(1 − r)²` ([`Falloff::Quadratic`], the expression above) or the
//! smooth step `1 − 3r² + 2r³` ([`Falloff::Smooth`], what the bake uses). Both are 1
//! at the handle and reach 0 at the border with zero slope, as the paper asks ("the
//! weight must decrease slowly to zero at the border"); the quadratic also has slope
//! −2 at the handle, so a drag raises a cone-tipped bump, and it keeps only a quarter
//! of the weight half-way to the border, so where two pads overlap both weights are
//! small and the skin between their handles lags (rings in the fits' heat maps). The
//! smooth step is flat at the handle (a round bump) and keeps half the weight half-way.
//! With a movable border, `w = m(i) + (1 − m(i))·f(r)`.
//!
//! The paper's `m` is 1 along the whole movable border, so every handle of an eyelid or
//! a lip moves that pad's whole margin by its full weight: the lid margin travels as a
//! bar, its corners with it, and a second handle on the same lid moves the margin the
//! first one placed. [`PadRegion::movable_falloff`] `s > 0` (what the bake uses, 1.5)
//! makes the border's scalar the handle's own: `m_h(i) = m(i)·S(d(h,i) / (s·D_h))`, with
//! `S` the smooth step above and `D_h` the geodesic distance from the handle to the
//! farthest movable border vertex. The margin then moves most where the handle is and
//! less toward the pad's corners, as a lid does in a blink (docs/design.md, "Movable
//! borders"; measured by the scripted person, docs/rig-candidates.md). `s = 0` is the
//! paper's `m`, bit for bit.
//!
//! Decisions where the paper is silent (all tested below):
//! - Distances are geodesic on the pad's own surface (the triangles whose three
//!   corners are pad vertices), so a concave pad's distances go around its notch
//!   and the bake needs no distance bound.
//! - Candidates `i` are border edges crossed by P, kept when they lie on v's side
//!   of h (the tangential direction h→v) and beyond v (`d(h,v) < d(h,i)`); of those
//!   the one nearest to v (Euclidean, in the plane P) is selected. `d(i,h)` is read
//!   exactly off the geodesic windows on that edge.
//! - `v = h`: w = 1. Border vertices: w = m(v) (0 on fixed borders).
//! - No candidate (P grazes the border, numerical corner cases): the border vertex
//!   beyond v (`d(h,b) > d(h,v)`) nearest to v stands in for `i`; if no border
//!   vertex is farther than v, w = 0.

use std::collections::HashMap;

use glam::DVec3;

use crate::geodesic::{GeodesicError, GeodesicSolver};
use crate::mesh::{MeshError, TriMesh};
use crate::rig::SkinPoint;

/// Why the weights of a pad cannot be computed.
#[derive(Debug, thiserror::Error)]
pub enum AttenuationError {
    /// The handle vertex is not one of the pad's vertices.
    #[error("handle vertex {handle} is not in the pad")]
    HandleNotInPad {
        /// The handle vertex.
        handle: u32,
    },
    /// A handle point's triangle is not a triangle of the pad's surface.
    #[error("handle point on triangle {corners:?} is not on the pad's surface")]
    PointNotInPad {
        /// The triangle's face vertices.
        corners: [u32; 3],
    },
    /// The pad has no triangle (fewer than three connected pad vertices).
    #[error("the pad has no triangle: its {vertices} vertices do not span any face of the mesh")]
    EmptyPad {
        /// Number of pad vertices.
        vertices: usize,
    },
    /// The handle normal is zero or not finite.
    #[error("handle normal ({x}, {y}, {z}) is not a usable direction")]
    BadNormal {
        /// x.
        x: f64,
        /// y.
        y: f64,
        /// z.
        z: f64,
    },
    /// A pad vertex index is out of range.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The geodesic solve failed.
    #[error(transparent)]
    Geodesic(#[from] GeodesicError),
}

/// How a handle's weight falls from 1 at the handle to 0 at the pad border, as a
/// function of `r = d(v,h)/d(i,h)` in [0, 1] (module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Falloff {
    /// The paper's equation 1, `(1 − r)²`: zero slope at the border, slope −2 at the handle.
    #[default]
    Quadratic,
    /// The smooth step `1 − 3r² + 2r³`: zero slope at the handle and at the border,
    /// 1/2 half-way (the quadratic: 1/4).
    Smooth,
}

impl Falloff {
    /// The weight at `r = d(v,h)/d(i,h)` (clamped to [0, 1]), before the movable-border blend.
    pub fn weight(self, r: f64) -> f64 {
        let r = r.clamp(0.0, 1.0);
        match self {
            Falloff::Quadratic => (1.0 - r) * (1.0 - r),
            Falloff::Smooth => 1.0 - r * r * (3.0 - 2.0 * r),
        }
    }
}

/// A pad as the weight computation sees it: a vertex set of the face, the
/// movable-border scalar of its border vertices and the fall-off of its weights.
#[derive(Clone, Debug, Default)]
pub struct PadRegion {
    /// Face vertices of the pad (any order, no duplicates).
    pub vertices: Vec<u32>,
    /// `m` of border vertices on movable borders (1 = moves freely with the handle);
    /// vertices absent here are fixed (m = 0).
    pub movable: HashMap<u32, f64>,
    /// The fall-off from handle to border ([`Falloff::Quadratic`], the paper's, by default).
    pub falloff: Falloff,
    /// How far along the movable border the handle's own border scalar reaches, as a
    /// multiple `s` of the geodesic distance from the handle to the farthest movable border
    /// vertex: `m_h(i) = m(i)·S(d(h,i)/(s·D_h))` (module documentation). 0 (the default
    /// here): the paper's `m`, the same for every handle of the pad.
    pub movable_falloff: f64,
}

/// The weights of one handle over its pad.
#[derive(Clone, Debug, PartialEq)]
pub struct AttenuationMap {
    /// Face vertices of the pad, in the order of [`PadRegion::vertices`].
    pub vertices: Vec<u32>,
    /// `w(v, h)` for each of them, in [0, 1].
    pub weights: Vec<f64>,
}

/// The pad's own surface: triangles whose corners are all pad vertices, with local indices.
#[derive(Clone, Debug)]
pub struct PadSurface {
    /// Local mesh (vertex k is face vertex `to_face[k]`).
    pub mesh: TriMesh,
    /// Face vertex of each local vertex.
    pub to_face: Vec<u32>,
    /// Local index of each face vertex (absent: not on the pad surface).
    pub to_local: HashMap<u32, u32>,
    /// Border edges (local indices): edges of exactly one pad triangle.
    pub border_edges: Vec<[u32; 2]>,
}

impl PadSurface {
    /// Extracts the pad's surface from the face. Pad vertices in no pad triangle are dropped.
    pub fn new(face: &TriMesh, pad_vertices: &[u32]) -> Result<Self, AttenuationError> {
        let n = face.positions.len();
        let mut in_pad = vec![false; n];
        for &v in pad_vertices {
            let slot =
                in_pad.get_mut(v as usize).ok_or(MeshError::NoSuchVertex { vertex: v, vertex_count: n })?;
            *slot = true;
        }
        let mut to_local = HashMap::new();
        let mut to_face = Vec::new();
        let mut triangles = Vec::new();
        for t in &face.triangles {
            if t.iter().all(|&i| in_pad.get(i as usize).copied().unwrap_or(false)) {
                triangles.push(t.map(|i| {
                    *to_local.entry(i).or_insert_with(|| {
                        to_face.push(i);
                        (to_face.len() - 1) as u32
                    })
                }));
            }
        }
        if triangles.is_empty() {
            return Err(AttenuationError::EmptyPad { vertices: pad_vertices.len() });
        }
        let positions = to_face.iter().map(|&i| face.positions[i as usize]).collect();
        let mesh = TriMesh::new(positions, triangles);
        let mut count: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        let mut border_edges: Vec<[u32; 2]> =
            count.into_iter().filter(|&(_, c)| c == 1).map(|((a, b), _)| [a, b]).collect();
        border_edges.sort_unstable();
        Ok(Self { mesh, to_face, to_local, border_edges })
    }

    /// Whether local vertex `k` lies on the pad border.
    pub fn border_vertices(&self) -> Vec<bool> {
        let mut b = vec![false; self.mesh.positions.len()];
        for e in &self.border_edges {
            b[e[0] as usize] = true;
            b[e[1] as usize] = true;
        }
        b
    }
}

/// Weights of one handle over its pad (paper eq. 1, docs/design.md's movable-border blend).
///
/// `normal` is the handle normal N that spans the cutting plane P with h→v.
pub fn attenuation(
    face: &TriMesh,
    pad: &PadRegion,
    handle: u32,
    normal: DVec3,
) -> Result<AttenuationMap, AttenuationError> {
    let surface = PadSurface::new(face, &pad.vertices)?;
    attenuation_on(&surface, pad, handle, normal)
}

/// As [`attenuation`], on a pad surface extracted once (several handles share a pad).
pub fn attenuation_on(
    surface: &PadSurface,
    pad: &PadRegion,
    handle: u32,
    normal: DVec3,
) -> Result<AttenuationMap, AttenuationError> {
    attenuation_with(&GeodesicSolver::new(&surface.mesh)?, surface, pad, handle, normal)
}

/// As [`attenuation_on`], with the geodesic solver of `surface.mesh` built once
/// (`GeodesicSolver::new(&surface.mesh)`) for all the handles of a pad.
pub fn attenuation_with(
    solver: &GeodesicSolver,
    surface: &PadSurface,
    pad: &PadRegion,
    handle: u32,
    normal: DVec3,
) -> Result<AttenuationMap, AttenuationError> {
    let n = unit_normal(normal)?;
    let &h = surface.to_local.get(&handle).ok_or(AttenuationError::HandleNotInPad { handle })?;
    let field = solver.solve(&[h], None)?;
    let ph = surface.mesh.positions[h as usize];
    weights_from(&field, surface, pad, Some(h), ph, n)
}

/// As [`attenuation_with`] for a handle at a point of the pad's surface: `point`, on a
/// face triangle (face vertices and barycentric weights) of the pad's surface. The distances are exact geodesics from that point
/// ([`GeodesicSolver::solve_from_point`]); no vertex is the handle, so none gets the
/// weight 1 unless the point is on it. A point on a vertex (one weight 1, the others
/// 0) is [`attenuation_with`] from that vertex, bit for bit.
pub fn attenuation_at(
    solver: &GeodesicSolver,
    surface: &PadSurface,
    pad: &PadRegion,
    point: &SkinPoint,
    normal: DVec3,
) -> Result<AttenuationMap, AttenuationError> {
    if let Some(v) = point.as_vertex() {
        return attenuation_with(solver, surface, pad, v, normal);
    }
    let SkinPoint { corners, weights } = *point;
    let n = unit_normal(normal)?;
    let not_in_pad = || AttenuationError::PointNotInPad { corners };
    let mut local = [0u32; 3];
    for (l, c) in local.iter_mut().zip(&corners) {
        *l = *surface.to_local.get(c).ok_or_else(not_in_pad)?;
    }
    // The pad triangle with these corners, and the weights in its corner order.
    let (face, t) = surface
        .mesh
        .triangles
        .iter()
        .enumerate()
        .find(|(_, t)| local.iter().all(|c| t.contains(c)) && t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
        .ok_or_else(not_in_pad)?;
    let mut bary = [0.0; 3];
    for (k, c) in t.iter().enumerate() {
        let j = local.iter().position(|l| l == c).ok_or_else(not_in_pad)?;
        bary[k] = weights[j];
    }
    let field = solver.solve_from_point(face as u32, bary, None)?;
    let p = &surface.mesh.positions;
    let ph: DVec3 = (0..3).map(|k| p[t[k] as usize] * bary[k]).sum();
    weights_from(&field, surface, pad, None, ph, n)
}

fn unit_normal(normal: DVec3) -> Result<DVec3, AttenuationError> {
    let n = normal.normalize_or_zero();
    if n == DVec3::ZERO || !n.is_finite() {
        return Err(AttenuationError::BadNormal { x: normal.x, y: normal.y, z: normal.z });
    }
    Ok(n)
}

/// The weights of a pad from the geodesic field of its handle at `ph` (local vertex
/// `h` when the handle is a vertex, which gets the weight 1), unit handle normal `n`.
fn weights_from(
    field: &crate::geodesic::GeodesicField,
    surface: &PadSurface,
    pad: &PadRegion,
    h: Option<u32>,
    ph: DVec3,
    n: DVec3,
) -> Result<AttenuationMap, AttenuationError> {
    let dist = field.distances();
    let p = &surface.mesh.positions;
    let on_border = surface.border_vertices();
    let m_shared = |local: u32| pad.movable.get(&surface.to_face[local as usize]).copied().unwrap_or(0.0);
    // The handle's own share of the movable border (`movable_falloff`; 1 everywhere when 0).
    let reach = pad.movable_falloff
        * (0..p.len())
            .filter(|&k| on_border[k] && m_shared(k as u32) > 0.0 && dist[k].is_finite())
            .map(|k| dist[k])
            .fold(0.0, f64::max);
    let own = |d: f64| if reach > 0.0 { Falloff::Smooth.weight(d / reach) } else { 1.0 };
    let m_of = |local: u32| {
        let m = m_shared(local);
        if m > 0.0 {
            m * own(dist[local as usize])
        } else {
            m
        }
    };

    // Geodesic distance and movable scalar at every border crossing, computed lazily per edge.
    let weights = pad
        .vertices
        .iter()
        .map(|&fv| -> Result<f64, AttenuationError> {
            let Some(&v) = surface.to_local.get(&fv) else { return Ok(0.0) };
            if Some(v) == h {
                return Ok(1.0);
            }
            if on_border[v as usize] {
                return Ok(m_of(v).clamp(0.0, 1.0));
            }
            let dv = dist[v as usize];
            if !dv.is_finite() {
                return Ok(0.0); // not connected to the handle inside the pad
            }
            let pv = p[v as usize];
            // Tangential direction h→v and the normal of plane P = span(h→v, N).
            let tangent = (pv - ph) - n * (pv - ph).dot(n);
            let plane_normal = (pv - ph).cross(n).normalize_or_zero();
            let mut best: Option<(f64, f64, f64)> = None; // (|v−i|, d(h,i), m(i))
            if plane_normal != DVec3::ZERO {
                for &[a, b] in &surface.border_edges {
                    let (pa, pb) = (p[a as usize], p[b as usize]);
                    let (sa, sb) = ((pa - ph).dot(plane_normal), (pb - ph).dot(plane_normal));
                    if (sa > 0.0 && sb > 0.0) || (sa < 0.0 && sb < 0.0) || sa == sb {
                        continue;
                    }
                    let t = (sa / (sa - sb)).clamp(0.0, 1.0);
                    let pi = pa + (pb - pa) * t;
                    if (pi - ph).dot(tangent) <= 0.0 {
                        continue; // the other side of h
                    }
                    let di = field.on_edge(a, b, t)?;
                    if di.is_nan() || di <= dv {
                        continue; // v must lie between h and i
                    }
                    let gap = (pi - pv).length();
                    if best.is_none_or(|(g, _, _)| gap < g) {
                        let mi = (m_shared(a) * (1.0 - t) + m_shared(b) * t) * own(di);
                        best = Some((gap, di, mi));
                    }
                }
            }
            if best.is_none() {
                // Fallback: the border vertex beyond v nearest to v.
                for (k, &is_border) in on_border.iter().enumerate() {
                    let db = dist[k];
                    if is_border && db > dv && db.is_finite() {
                        let gap = (p[k] - pv).length();
                        if best.is_none_or(|(g, _, _)| gap < g) {
                            best = Some((gap, db, m_of(k as u32)));
                        }
                    }
                }
            }
            Ok(match best {
                Some((_, di, mi)) => {
                    let falloff = match pad.falloff {
                        // The paper's expression as written (bit for bit).
                        Falloff::Quadratic => ((dv - di) / di).powi(2),
                        smooth => smooth.weight(dv / di),
                    };
                    let mi = mi.clamp(0.0, 1.0);
                    (mi + (1.0 - mi) * falloff).clamp(0.0, 1.0)
                }
                None => 0.0,
            })
        })
        .collect::<Result<Vec<f64>, AttenuationError>>()?;
    Ok(AttenuationMap { vertices: pad.vertices.clone(), weights })
}

/// The movable-border scalar `m` along the pad border: 1 on `movable` vertices,
/// ramping linearly to 0 over `ramp_edges` border edges away from them (docs/design.md:
/// a hard switch tears the skin where movable and fixed borders meet).
pub fn movable_ramp(surface: &PadSurface, movable: &[u32], ramp_edges: usize) -> HashMap<u32, f64> {
    let nv = surface.mesh.positions.len();
    let mut adjacency = vec![Vec::new(); nv];
    for &[a, b] in &surface.border_edges {
        adjacency[a as usize].push(b);
        adjacency[b as usize].push(a);
    }
    // Breadth-first hop count along the border from the movable set.
    let mut hops = vec![usize::MAX; nv];
    let mut queue = std::collections::VecDeque::new();
    for fv in movable {
        if let Some(&l) = surface.to_local.get(fv) {
            if !adjacency[l as usize].is_empty() {
                hops[l as usize] = 0;
                queue.push_back(l);
            }
        }
    }
    while let Some(u) = queue.pop_front() {
        for &w in &adjacency[u as usize] {
            if hops[w as usize] == usize::MAX {
                hops[w as usize] = hops[u as usize] + 1;
                queue.push_back(w);
            }
        }
    }
    let mut m = HashMap::new();
    for (l, &k) in hops.iter().enumerate() {
        if k == usize::MAX {
            continue;
        }
        let value = if ramp_edges == 0 {
            if k == 0 {
                1.0
            } else {
                0.0
            }
        } else {
            (1.0 - k as f64 / (ramp_edges + 1) as f64).max(0.0)
        };
        if value > 0.0 {
            m.insert(surface.to_face[l], value);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;

    /// A flat disc of radius `r` (a grid clipped to the disc), handle at the centre vertex.
    fn disc(n: usize, r: f64) -> (TriMesh, Vec<u32>, u32) {
        let mesh = shapes::grid(n, n, 2.0 * r, 0.0, 0);
        let c = DVec3::new(r, r, 0.0);
        let pad: Vec<u32> = (0..mesh.positions.len() as u32)
            .filter(|&i| (mesh.positions[i as usize] - c).length() <= r + 1e-12)
            .collect();
        let centre = ((n / 2) * n + n / 2) as u32;
        (mesh, pad, centre)
    }

    #[test]
    fn flat_disc_with_central_handle_gives_the_quadratic_falloff() {
        let (mesh, pad, h) = disc(41, 1.0);
        let region = PadRegion { vertices: pad.clone(), ..Default::default() };
        let map = attenuation(&mesh, &region, h, DVec3::Z).expect("weights");
        let c = mesh.positions[h as usize];
        let surface = PadSurface::new(&mesh, &pad).expect("surface");
        let border = surface.border_vertices();
        for (k, &v) in map.vertices.iter().enumerate() {
            let w = map.weights[k];
            assert!((0.0..=1.0).contains(&w));
            let l = surface.to_local[&v];
            if border[l as usize] {
                assert_eq!(w, 0.0, "border vertex {v}");
                continue;
            }
            // The clipped grid's border is a staircase inside the circle, so R is the
            // border crossing along the ray, between R_in and 1; check the formula
            // with the true crossing distance bracketed by the staircase.
            // The clipped grid's border is a staircase between radius 0.9 (two cells of
            // 0.05 inside) and 1, so the crossing R lies in [0.9, 1] and
            // w = (1 − r/R)² lies between its values at those two radii.
            let r = (mesh.positions[v as usize] - c).length();
            let f = |big_r: f64| (1.0 - r / big_r).powi(2);
            if r < 0.9 {
                assert!(w >= f(0.9) - 1e-9 && w <= f(1.0) + 1e-9, "v {v} r {r}: w {w}");
            }
        }
        let at_h = map.vertices.iter().position(|&v| v == h).expect("handle in pad");
        assert_eq!(map.weights[at_h], 1.0);
    }

    /// The square pad [0,1]² on a 21 × 21 grid, all of it one pad: (n, mesh, pad, the centre handle).
    fn square_pad() -> (usize, TriMesh, Vec<u32>, u32) {
        let n = 21;
        let mesh = shapes::grid(n, n, 1.0, 0.0, 0);
        let pad: Vec<u32> = (0..mesh.positions.len() as u32).collect();
        (n, mesh, pad, (10 * n + 10) as u32)
    }

    #[test]
    fn square_pad_axis_rays_hit_the_border_exactly() {
        // Square pad [0,1]² on a grid of 0.05; handle at the centre; along the axes the
        // border crossing is at distance 0.5 exactly: w = (r − 0.5)²/0.25.
        let (n, mesh, pad, h) = square_pad();
        let map = attenuation(&mesh, &PadRegion { vertices: pad, ..Default::default() }, h, DVec3::Z)
            .expect("weights");
        for i in 11..20 {
            let v = 10 * n + i;
            let r = (i as f64 - 10.0) * 0.05;
            let expect = (r - 0.5).powi(2) / 0.25;
            assert!((map.weights[v] - expect).abs() < 1e-9, "i {i}: {} vs {expect}", map.weights[v]);
        }
        // Diagonal: crossing at the corner, distance √0.5.
        let v = 15 * n + 15;
        let r = 5.0 * 0.05 * 2f64.sqrt();
        let d = 0.5f64.sqrt();
        assert!((map.weights[v] - (r - d).powi(2) / (d * d)).abs() < 1e-9);
    }

    #[test]
    fn a_handle_inside_a_face_gets_the_quadratic_falloff_along_its_own_rays() {
        // The square pad, the handle at a point inside a triangle (no vertex): flat and
        // convex, so d(v, h) = |v − h| and the ray from h through v leaves the square at
        // d(i, h), where w = (1 − d(v,h)/d(i,h))².
        let (_, mesh, pad, _) = square_pad();
        let surface = PadSurface::new(&mesh, &pad).expect("surface");
        let solver = GeodesicSolver::new(&surface.mesh).expect("solver");
        let region = PadRegion { vertices: pad.clone(), ..Default::default() };
        for (f, b) in [(300usize, [0.2, 0.5, 0.3]), (123, [0.6, 0.1, 0.3]), (511, [0.45, 0.0, 0.55])] {
            let corners = mesh.triangles[f];
            let map =
                attenuation_at(&solver, &surface, &region, &SkinPoint { corners, weights: b }, DVec3::Z)
                    .expect("weights");
            let h: DVec3 = (0..3).map(|k| mesh.positions[corners[k] as usize] * b[k]).sum();
            for (k, &v) in map.vertices.iter().enumerate() {
                let q = mesh.positions[v as usize];
                let on_border = [q.x, q.y].iter().any(|&c| c.abs() < 1e-12 || (c - 1.0).abs() < 1e-12);
                if on_border {
                    assert_eq!(map.weights[k], 0.0, "border vertex {v}");
                    continue;
                }
                let dir = (q - h).normalize();
                // The exit of the ray h + s·dir from [0, 1]².
                let exit = [(dir.x, h.x), (dir.y, h.y)]
                    .iter()
                    .filter(|(d, _)| d.abs() > 1e-15)
                    .map(|&(d, c)| if d > 0.0 { (1.0 - c) / d } else { -c / d })
                    .fold(f64::INFINITY, f64::min);
                let expect = (1.0 - (q - h).length() / exit).powi(2);
                assert!(
                    (map.weights[k] - expect).abs() < 1e-9,
                    "face {f} vertex {v}: {} vs {expect}",
                    map.weights[k]
                );
            }
        }
        // On a vertex: the vertex handle's weights, bit for bit; the corner order is free.
        let t = mesh.triangles[200];
        let at = attenuation_at(
            &solver,
            &surface,
            &region,
            &SkinPoint { corners: [t[1], t[2], t[0]], weights: [0.0, 1.0, 0.0] },
            DVec3::Z,
        )
        .expect("weights");
        assert_eq!(at, attenuation_with(&solver, &surface, &region, t[2], DVec3::Z).expect("weights"));
        // A triangle that is not the pad's is refused.
        let half: Vec<u32> = pad.iter().copied().filter(|&v| mesh.positions[v as usize].x <= 0.5).collect();
        let small = PadSurface::new(&mesh, &half).expect("surface");
        let small_solver = GeodesicSolver::new(&small.mesh).expect("solver");
        let far = *mesh
            .triangles
            .iter()
            .find(|t| t.iter().all(|&v| mesh.positions[v as usize].x > 0.6))
            .expect("a face");
        let region = PadRegion { vertices: half, ..Default::default() };
        assert!(matches!(
            attenuation_at(
                &small_solver,
                &small,
                &region,
                &SkinPoint { corners: far, weights: [0.3, 0.3, 0.4] },
                DVec3::Z
            ),
            Err(AttenuationError::PointNotInPad { .. })
        ));
    }

    #[test]
    fn smooth_falloff_is_the_smooth_step_of_the_same_ratio() {
        // The square pad of the test above: along the axis r = d/0.5 exactly.
        let (n, mesh, pad, h) = square_pad();
        let region = PadRegion { vertices: pad, falloff: Falloff::Smooth, ..Default::default() };
        let map = attenuation(&mesh, &region, h, DVec3::Z).expect("weights");
        for i in 11..20 {
            let r = (i as f64 - 10.0) * 0.05 / 0.5;
            let expect = 1.0 - 3.0 * r * r + 2.0 * r * r * r;
            let w = map.weights[10 * n + i];
            assert!((w - expect).abs() < 1e-9, "i {i}: {w} vs {expect}");
            // Never below the paper's quadratic: more weight between handle and border.
            assert!(w >= Falloff::Quadratic.weight(r) - 1e-12);
        }
        assert_eq!(map.weights[h as usize], 1.0);
        assert_eq!(map.weights[10 * n + 20], 0.0, "border");
        // Flat at the handle (no cone tip) and at the border; half the weight half-way.
        let f = Falloff::Smooth;
        assert!((1.0 - f.weight(1e-4)) < 1e-7 && f.weight(1.0 - 1e-4) < 1e-7);
        assert!((f.weight(0.5) - 0.5).abs() < 1e-15 && (Falloff::Quadratic.weight(0.5) - 0.25).abs() < 1e-15);
        assert_eq!((f.weight(-1.0), f.weight(2.0)), (1.0, 0.0));
    }

    #[test]
    fn concave_pad_takes_the_crossing_just_beyond_v() {
        // A U-shaped pad (the paper's nostril case): the ray from the handle crosses the
        // notch; vertices before the notch use the notch's border, not the far one.
        let n = 21;
        let mesh = shapes::grid(n, n, 1.0, 0.0, 0);
        let pad: Vec<u32> = (0..mesh.positions.len() as u32)
            .filter(|&k| {
                let (i, j) = (k as usize % n, k as usize / n);
                !(8..=12).contains(&i) || j <= 6 // a notch from the top, x in [0.4, 0.6], y > 0.3
            })
            .collect();
        let h = (2 * n + 10) as u32; // below the notch, (0.5, 0.1)
        let map = attenuation(&mesh, &PadRegion { vertices: pad.clone(), ..Default::default() }, h, DVec3::Z)
            .expect("weights");
        let idx = |k: usize| pad.iter().position(|&v| v == k as u32).expect("in pad");
        // Vertex (0.5, 0.25) lies between h and the notch bottom at y = 0.3: d(h,i) = 0.2.
        let v = 5 * n + 10;
        let expect = (0.15f64 - 0.2).powi(2) / 0.04;
        assert!((map.weights[idx(v)] - expect).abs() < 1e-9, "{} vs {expect}", map.weights[idx(v)]);
        for w in &map.weights {
            assert!((0.0..=1.0).contains(w));
        }
    }

    /// A 21 × 21 square pad over the unit square whose top edge (y = 1) is movable from
    /// column 4 to 16, ramping into the fixed border over three edges, as a lip edge at
    /// the mouth opening: `(n, pad, surface, top, movable)`.
    fn square_with_movable_top() -> (usize, Vec<u32>, PadSurface, Vec<u32>, HashMap<u32, f64>) {
        let n = 21;
        let mesh = shapes::grid(n, n, 1.0, 0.0, 0);
        let pad: Vec<u32> = (0..mesh.positions.len() as u32).collect();
        let surface = PadSurface::new(&mesh, &pad).expect("surface");
        let top: Vec<u32> = (4..=16).map(|i| ((n - 1) * n + i) as u32).collect();
        let movable = movable_ramp(&surface, &top, 3);
        (n, pad, surface, top, movable)
    }

    #[test]
    fn movable_border_moves_with_the_handle_and_ramps_into_the_fixed_one() {
        let (n, pad, surface, top, movable) = square_with_movable_top();
        assert_eq!(movable[&top[0]], 1.0);
        let left_of = ((n - 1) * n + 3) as u32;
        assert!((movable[&left_of] - 0.75).abs() < 1e-12, "one edge into the ramp");
        assert!(!movable.contains_key(&(((n - 1) * n) as u32)), "four edges away: fixed");
        let region = PadRegion { vertices: pad, movable, ..Default::default() };
        let h = (10 * n + 10) as u32;
        let map = attenuation_on(&surface, &region, h, DVec3::Z).expect("weights");
        // Top-edge vertices move freely; the vertex just below the movable border is ~1.
        assert_eq!(map.weights[(n - 1) * n + 10], 1.0);
        assert!(map.weights[(n - 2) * n + 10] > 0.999);
        // The bottom border stays fixed; weights along the ray upward never decrease to 0.
        assert_eq!(map.weights[10], 0.0);
        for j in 10..n {
            assert!(map.weights[j * n + 10] >= 0.999, "j {j}: {}", map.weights[j * n + 10]);
        }
    }

    #[test]
    fn each_handle_moves_its_own_part_of_a_movable_border() {
        // The square pad above; a handle on its movable edge at column 6, as a lid handle
        // on the margin.
        let (n, pad, surface, _, movable) = square_with_movable_top();
        let h = ((n - 1) * n + 6) as u32;
        let weights = |movable_falloff: f64| {
            let region = PadRegion {
                vertices: pad.clone(),
                movable: movable.clone(),
                movable_falloff,
                ..Default::default()
            };
            attenuation_on(&surface, &region, h, DVec3::Z).expect("weights").weights
        };
        let (own, paper) = (weights(1.5), weights(0.0));
        let edge = |w: &[f64], i: usize| w[(n - 1) * n + i];
        // The paper's m: the handle moves the whole movable edge by its full weight.
        assert!((4..=16).all(|i| edge(&paper, i) == 1.0));
        // Its own share: 1 at the handle, falling along the edge away from it, to under
        // half at the far end of the movable part, and still 0 on the fixed border.
        assert_eq!(edge(&own, 6), 1.0);
        for i in 6..19 {
            assert!(
                edge(&own, i + 1) <= edge(&own, i),
                "column {i}: {} then {}",
                edge(&own, i),
                edge(&own, i + 1)
            );
        }
        assert!(edge(&own, 7) > 0.95, "beside the handle the margin follows: {}", edge(&own, 7));
        assert!(edge(&own, 16) < 0.55 && edge(&own, 16) > 0.2, "far end: {}", edge(&own, 16));
        assert_eq!(edge(&own, 0), 0.0);
        assert_eq!(own[6], 0.0, "the opposite, fixed border");
        // Inside, the weight never exceeds the paper's, and both stay in [0, 1].
        for (a, b) in own.iter().zip(&paper) {
            assert!((0.0..=1.0).contains(a) && a <= &(b + 1e-12), "{a} vs {b}");
        }
    }

    #[test]
    fn handle_on_the_border_and_bad_inputs() {
        let n = 11;
        let mesh = shapes::grid(n, n, 1.0, 0.0, 0);
        let pad: Vec<u32> = (0..mesh.positions.len() as u32).collect();
        let region = PadRegion { vertices: pad, ..Default::default() };
        // A handle on the border: finite weights in [0, 1], handle itself 1.
        let map = attenuation(&mesh, &region, 5, DVec3::Z).expect("weights");
        assert!(map.weights.iter().all(|w| w.is_finite() && (0.0..=1.0).contains(w)));
        assert_eq!(map.weights[5], 1.0);
        assert!(matches!(
            attenuation(&mesh, &region, 999, DVec3::Z),
            Err(AttenuationError::HandleNotInPad { .. })
        ));
        assert!(matches!(
            attenuation(&mesh, &region, 60, DVec3::ZERO),
            Err(AttenuationError::BadNormal { .. })
        ));
        let tiny = PadRegion { vertices: vec![0, 1], ..Default::default() };
        assert!(matches!(attenuation(&mesh, &tiny, 0, DVec3::Z), Err(AttenuationError::EmptyPad { .. })));
    }

    #[test]
    fn no_candidate_falls_back_to_the_nearest_border_vertex_beyond() {
        // A handle normal lying in the surface makes P the surface's own plane: no edge
        // crosses P transversally for most v, so the fallback must give sane weights.
        let n = 11;
        let mesh = shapes::grid(n, n, 1.0, 0.0, 0);
        let pad: Vec<u32> = (0..mesh.positions.len() as u32).collect();
        let region = PadRegion { vertices: pad, ..Default::default() };
        let h = (5 * n + 5) as u32;
        let map = attenuation(&mesh, &region, h, DVec3::X).expect("weights");
        assert!(map.weights.iter().all(|w| w.is_finite() && (0.0..=1.0).contains(w)));
        // Next to the handle, still near 1; at the border 0.
        assert!(map.weights[5 * n + 6] > 0.5);
        assert_eq!(map.weights[0], 0.0);
    }
}
