//! Hausdorff distance between two triangle meshes, the figure of merit of the
//! evaluation in Colas et al., "Fat Pad Cages for Facial Posing": the RMS of the
//! Hausdorff distances between a user's result and the reference model.
//!
//! Definitions used throughout (A, B triangle meshes, |·| Euclidean, metres):
//!
//! - the distance of a point `p` to a surface: `d(p, B) = min over q ∈ B of |p − q|`,
//!   where B is the union of its triangles (closed, interiors included);
//! - the one-way distance A → B is sampled at the vertices of A that some triangle
//!   uses: `max_v d(v, B)` (the vertex-sampled one-sided Hausdorff distance), their
//!   mean and their RMS `sqrt(mean d²)`. Unreferenced vertices are not part of the
//!   surface A, so they are skipped: a stray vertex must not set the maximum;
//! - the symmetric figures take the larger direction: `max = max(h(A,B), h(B,A))`
//!   is the Hausdorff distance, `rms = max(rms(A→B), rms(B→A))`.
//!
//! Vertex sampling is exact against B (B is the whole polygonal surface, not its
//! vertices) but only samples A. Because `d(·, B)` is 1-Lipschitz, the continuous
//! one-sided distance `sup over x ∈ A of d(x, B)` exceeds the vertex-sampled one by
//! at most the longest edge of A.
//!
//! Point-to-surface queries go through [`TriangleBvh`], an axis-aligned bounding
//! volume hierarchy built once per target mesh; [`closest_point_on_triangle`] is
//! the exact primitive under it.

use glam::DVec3;

use crate::mesh::{MeshError, TriMesh};

/// `|n|² ≤ FLAT · L⁴` (n = (b−a)×(c−a), L the longest edge) marks a triangle as too
/// flat for its own plane: its area is below 5·10⁻⁷·L², its normal is noise-prone,
/// and [`closest_point_on_triangle`] treats it as its three edges. Treating a
/// triangle as its edges errs by at most its width (≤ 10⁻⁶·L), while above the
/// threshold the barycentric weights stay accurate to about 10⁻¹⁶·L²/|n| ≤ 2·10⁻¹⁰.
const FLAT: f64 = 1e-12;

/// Triangles per BVH leaf. Four keeps leaves within two cache lines of corners
/// while halving the node count relative to one per leaf.
const LEAF_SIZE: usize = 4;

/// Traversal stack depth. Median splits make the tree depth at most
/// ⌈log₂(n)⌉ ≤ 32 for `n ≤ u32::MAX` triangles, and a depth-first traversal that
/// pushes two children and pops one holds at most depth + 1 entries.
const STACK_SIZE: usize = 64;

/// The point of triangle `abc` closest to `p` (triangle interior included).
///
/// Exact in the sense of geometry: the answer is the true closest point up to
/// floating-point rounding, not a sampled one. Inside the triangle's prism the
/// point is the orthogonal projection; outside it lies on an edge whose line
/// separates `p` from the triangle (or on a vertex), found by clamped segment
/// projection.
///
/// Degenerate triangles (coincident corners, collinear corners, slivers with area
/// below 5·10⁻⁷ × longest edge²) are handled as the union of their three edges,
/// which is what they are: the result is finite and lies on the triangle.
///
/// Numeric limits: the flatness test uses the fourth power of the longest edge, so
/// triangles with edges between about 10⁻⁷⁵ m and 10⁷⁵ m get the full treatment;
/// beyond that they are treated as their edges. Finite inputs whose squared
/// coordinate differences do not overflow (|coordinates| below about 10¹⁵⁰) give
/// a finite result; a non-finite `p` gives a non-finite result.
pub fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let ab = b - a;
    let bc = c - b;
    let ca = a - c;
    let ac = c - a;
    let n = ab.cross(ac);
    let nn = n.length_squared();
    let longest = ab.length_squared().max(bc.length_squared()).max(ca.length_squared());
    // Written as `>` so that a NaN or overflowed norm counts as flat and takes the edge path.
    let has_plane = nn > FLAT * longest * longest;
    if !has_plane {
        return closest_point_on_edges(p, a, b, c);
    }
    // Edge functions: n·(edge × (p − edge start)) is |n|² times the barycentric
    // weight of the opposite corner; the normal component of p drops out, so p need
    // not be projected first. They sum to |n|².
    let wa = n.dot(bc.cross(p - b));
    let wb = n.dot(ca.cross(p - c));
    let wc = n.dot(ab.cross(p - a));
    if wa >= 0.0 && wb >= 0.0 && wc >= 0.0 {
        let s = wa + wb + wc;
        if s > 0.0 {
            // Anchored at a, so a plane of constant z gives that z exactly: a grid
            // shifted by d along z measures d to the last bit.
            return a + ab * (wb / s) + ac * (wc / s);
        }
    }
    // p projects outside: the closest point is on an edge whose line has p on its
    // outer side (at a vertex, the normal cone meets the outer side of at least one
    // of the two edges there). At least one weight is negative here.
    let mut best: Option<DVec3> = None;
    for (w, s0, s1) in [(wa, b, c), (wb, c, a), (wc, a, b)] {
        if w < 0.0 {
            let q = closest_point_on_segment(p, s0, s1);
            if best.is_none_or(|b| (p - q).length_squared() < (p - b).length_squared()) {
                best = Some(q);
            }
        }
    }
    // `None` only when every weight is zero yet |n|² is not: rounding cannot do that
    // above the flatness threshold, but the edges are a correct answer regardless.
    best.unwrap_or_else(|| closest_point_on_edges(p, a, b, c))
}

/// The distance of `p` to `mesh` over every triangle, one by one: the oracle of
/// [`TriangleBvh`] in its tests and benchmarks (linear in the triangle count).
pub fn distance_exhaustive(mesh: &TriMesh, p: DVec3) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
            (p - closest_point_on_triangle(p, a, b, c)).length_squared()
        })
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// The point of the three edges of `abc` closest to `p`: the whole answer for a
/// triangle without a usable plane.
fn closest_point_on_edges(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let mut best = closest_point_on_segment(p, a, b);
    for q in [closest_point_on_segment(p, b, c), closest_point_on_segment(p, c, a)] {
        if (p - q).length_squared() < (p - best).length_squared() {
            best = q;
        }
    }
    best
}

/// The point of segment `s0 s1` closest to `p`; `s0` for a zero-length segment.
fn closest_point_on_segment(p: DVec3, s0: DVec3, s1: DVec3) -> DVec3 {
    let d = s1 - s0;
    let dd = d.length_squared();
    if dd.is_nan() || dd <= 0.0 {
        return s0;
    }
    let t = (p - s0).dot(d) / dd;
    // Not `clamp`: a NaN parameter (infinite dot product) must become 0, not propagate.
    let t = if t > 0.0 { t.min(1.0) } else { 0.0 };
    s0 + d * t
}

/// A point on a mesh surface with the triangle it lies on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// The closest point of the surface, metres.
    pub point: DVec3,
    /// The triangle of the mesh it lies on (one of them where triangles meet).
    pub triangle: u32,
    /// Distance from the query point to `point`, metres.
    pub distance: f64,
}

/// One node of the flattened hierarchy; depth-first order, left child next.
#[derive(Clone, Copy, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first slot in `corners`; inner node: index of the right child.
    start: u32,
    /// Leaf: number of triangles (≥ 1); inner node: 0.
    count: u32,
}

/// A bounding volume hierarchy over a mesh's triangles for closest-point queries,
/// built once and queried many times (every vertex of the other mesh).
///
/// Axis-aligned boxes, binary, split at the median centroid along the longest axis
/// of the centroid bounds, up to four triangles per leaf. The median split keeps the
/// depth logarithmic whatever the input (even many coincident triangles). Building
/// takes O(n log n); a query visits O(log n) nodes on well-shaped meshes. Queries
/// are read-only, so one hierarchy can serve any number of callers.
#[derive(Clone, Debug)]
pub struct TriangleBvh {
    nodes: Vec<Node>,
    /// Triangle corners in leaf order, copied so a leaf's triangles sit together.
    corners: Vec<[DVec3; 3]>,
    /// The mesh triangle of each slot of `corners`.
    triangles: Vec<u32>,
    /// The slot of each mesh triangle (the inverse of `triangles`).
    slots: Vec<u32>,
}

/// A triangle during the build: its box, centroid and mesh number.
#[derive(Clone, Copy)]
struct BuildItem {
    lo: DVec3,
    hi: DVec3,
    centroid: DVec3,
    triangle: u32,
}

impl TriangleBvh {
    /// Builds the hierarchy over every triangle of `mesh`.
    ///
    /// The mesh is validated first ([`TriMesh::validate`]); its warnings (degenerate
    /// triangles, non-manifold edges, unreferenced vertices) are tolerated, since
    /// closest points are well defined on any triangle soup.
    pub fn new(mesh: &TriMesh) -> Result<Self, MeshError> {
        mesh.validate()?;
        let mut items: Vec<BuildItem> = mesh
            .triangles
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
                BuildItem {
                    lo: a.min(b).min(c),
                    hi: a.max(b).max(c),
                    centroid: (a + b + c) / 3.0,
                    triangle: i as u32,
                }
            })
            .collect();
        let mut nodes = Vec::with_capacity(2 * items.len() / LEAF_SIZE + 1);
        build(&mut nodes, &mut items, 0);
        let corners = items
            .iter()
            .map(|it| mesh.triangles[it.triangle as usize].map(|v| mesh.positions[v as usize]))
            .collect();
        let triangles: Vec<u32> = items.iter().map(|it| it.triangle).collect();
        let mut slots = vec![0u32; triangles.len()];
        for (slot, &t) in triangles.iter().enumerate() {
            slots[t as usize] = slot as u32;
        }
        Ok(Self { nodes, corners, triangles, slots })
    }

    /// Number of triangles in the hierarchy.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The point of the surface closest to `p`, its triangle and its distance.
    ///
    /// Exact up to rounding (the same answer as [`closest_point_on_triangle`] over
    /// every triangle, to within ties). A non-finite `p` gives a NaN point and
    /// distance on triangle 0.
    pub fn closest_point(&self, p: DVec3) -> SurfacePoint {
        self.closest_point_hinted(p, None)
    }

    /// [`Self::closest_point`], starting from the distance to mesh triangle `hint`
    /// (e.g. the previous answer for a point that moved a little): the same answer
    /// (to within ties), found visiting fewer nodes when the hint is close. A hint
    /// that is no triangle of the mesh is ignored.
    pub fn closest_point_hinted(&self, p: DVec3, hint: Option<u32>) -> SurfacePoint {
        if !p.is_finite() {
            return SurfacePoint { point: DVec3::NAN, triangle: 0, distance: f64::NAN };
        }
        let mut best_slot = 0;
        let mut best_point = DVec3::NAN;
        let mut best2 = f64::INFINITY;
        if let Some(&slot) = hint.and_then(|t| self.slots.get(t as usize)) {
            let [a, b, c] = self.corners[slot as usize];
            let q = closest_point_on_triangle(p, a, b, c);
            best2 = (p - q).length_squared();
            best_point = q;
            best_slot = slot as usize;
        }
        let mut stack = [(0u32, 0.0f64); STACK_SIZE];
        stack[0] = (0, box_distance2(p, self.nodes[0].lo, self.nodes[0].hi));
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (index, d2) = stack[len];
            if d2 >= best2 {
                continue;
            }
            let node = self.nodes[index as usize];
            if node.count > 0 {
                let first = node.start as usize;
                for slot in first..first + node.count as usize {
                    let [a, b, c] = self.corners[slot];
                    let q = closest_point_on_triangle(p, a, b, c);
                    let q2 = (p - q).length_squared();
                    if q2 < best2 {
                        best2 = q2;
                        best_point = q;
                        best_slot = slot;
                    }
                }
                continue;
            }
            let (left, right) = (index + 1, node.start);
            let dl = box_distance2(p, self.nodes[left as usize].lo, self.nodes[left as usize].hi);
            let dr = box_distance2(p, self.nodes[right as usize].lo, self.nodes[right as usize].hi);
            // Push the farther child first so the nearer one is searched first and
            // tightens the bound before the farther one is popped.
            let (near, far) = if dl <= dr { ((left, dl), (right, dr)) } else { ((right, dr), (left, dl)) };
            if far.1 < best2 {
                stack[len] = far;
                len += 1;
            }
            if near.1 < best2 {
                stack[len] = near;
                len += 1;
            }
        }
        SurfacePoint { point: best_point, triangle: self.triangles[best_slot], distance: best2.sqrt() }
    }
}

/// Builds the subtree over `items` (which start at slot `first`), reordering them
/// into leaf order; returns the subtree's root index.
fn build(nodes: &mut Vec<Node>, items: &mut [BuildItem], first: usize) -> u32 {
    let (lo, hi) = items
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), it| (lo.min(it.lo), hi.max(it.hi)));
    let index = nodes.len() as u32;
    nodes.push(Node { lo, hi, start: first as u32, count: items.len() as u32 });
    if items.len() <= LEAF_SIZE {
        return index;
    }
    let (clo, chi) = items.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), it| {
        (lo.min(it.centroid), hi.max(it.centroid))
    });
    let extent = chi - clo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |u, v| u.centroid[axis].total_cmp(&v.centroid[axis]));
    let (left_items, right_items) = items.split_at_mut(mid);
    build(nodes, left_items, first);
    let right = build(nodes, right_items, first + mid);
    nodes[index as usize].start = right;
    nodes[index as usize].count = 0;
    index
}

/// Squared distance from `p` to the box `[lo, hi]` (0 inside).
#[inline]
fn box_distance2(p: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    let d = (lo - p).max(p - hi).max(DVec3::ZERO);
    d.length_squared()
}

/// The distance from every vertex of `from` to the surface of the mesh behind `to`,
/// metres, indexed like `from.positions`: the data of a heat map.
///
/// Every vertex gets its distance, unreferenced ones included (they are points in
/// space like any other); [`OneWayDistance::from_distances`] leaves those out of
/// the summary. `from` is not validated: a non-finite position gives NaN.
pub fn one_way_distances(from: &TriMesh, to: &TriangleBvh) -> Vec<f64> {
    from.positions.iter().map(|&p| to.closest_point(p).distance).collect()
}

/// Summary of the distances from the vertices of one mesh to the other's surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneWayDistance {
    /// Root mean square distance, `sqrt(mean d²)`, metres.
    pub rms: f64,
    /// Largest distance (the vertex-sampled one-sided Hausdorff distance), metres.
    pub max: f64,
    /// Mean distance, metres.
    pub mean: f64,
    /// The vertex at the largest distance (the first one in case of ties).
    pub max_vertex: u32,
}

impl OneWayDistance {
    /// Summarises per-vertex distances (as from [`one_way_distances`]) over the
    /// vertices of `from` that some triangle uses; unreferenced vertices, and
    /// vertices past the end of `distances`, are skipped. With no vertex left, all
    /// figures are 0 and `max_vertex` is 0.
    ///
    /// Sums are taken of `d / max`, compensated (Neumaier), so that equal distances
    /// give `rms = mean = max` exactly and no square overflows.
    pub fn from_distances(from: &TriMesh, distances: &[f64]) -> Self {
        let mut used = vec![false; distances.len()];
        for t in &from.triangles {
            for &v in t {
                if let Some(u) = used.get_mut(v as usize) {
                    *u = true;
                }
            }
        }
        let referenced =
            || distances.iter().zip(&used).enumerate().filter_map(|(v, (&d, &u))| u.then_some((v, d)));
        let mut max = 0.0;
        let mut max_vertex = 0u32;
        let mut count = 0usize;
        for (v, d) in referenced() {
            if count == 0 || d > max {
                max = d;
                max_vertex = v as u32;
            }
            count += 1;
        }
        if count == 0 || max == 0.0 {
            return Self { rms: 0.0, max: 0.0, mean: 0.0, max_vertex };
        }
        let mut sum = CompensatedSum::default();
        let mut sum2 = CompensatedSum::default();
        for (_, d) in referenced() {
            let x = d / max;
            sum.add(x);
            sum2.add(x * x);
        }
        let n = count as f64;
        Self { rms: max * (sum2.value() / n).sqrt(), max, mean: max * (sum.value() / n), max_vertex }
    }
}

/// Neumaier's compensated summation: the error of a sum of n terms stays at a few
/// ulps instead of growing with n.
#[derive(Default)]
struct CompensatedSum {
    sum: f64,
    carry: f64,
}

impl CompensatedSum {
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.carry += (self.sum - t) + x;
        } else {
            self.carry += (x - t) + self.sum;
        }
        self.sum = t;
    }

    fn value(&self) -> f64 {
        self.sum + self.carry
    }
}

/// The distances between two meshes, both ways, and the symmetric figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HausdorffReport {
    /// From the vertices of A to the surface of B.
    pub a_to_b: OneWayDistance,
    /// From the vertices of B to the surface of A.
    pub b_to_a: OneWayDistance,
    /// Symmetric RMS: the larger of the two directions' RMS, metres.
    pub rms: f64,
    /// Symmetric Hausdorff distance: the larger of the two directions' maxima, metres.
    pub max: f64,
}

/// The Hausdorff distance between meshes `a` and `b` (vertex-sampled, exact against
/// each surface; see the module documentation), both directions and symmetric.
///
/// Both meshes are validated; the first error found is returned, `a`'s before
/// `b`'s. Builds one [`TriangleBvh`] per mesh; to compare many meshes against one
/// reference, build the reference's hierarchy once and use [`one_way_distances`].
pub fn hausdorff(a: &TriMesh, b: &TriMesh) -> Result<HausdorffReport, MeshError> {
    let bvh_a = TriangleBvh::new(a)?;
    let bvh_b = TriangleBvh::new(b)?;
    let a_to_b = OneWayDistance::from_distances(a, &one_way_distances(a, &bvh_b));
    let b_to_a = OneWayDistance::from_distances(b, &one_way_distances(b, &bvh_a));
    Ok(HausdorffReport { a_to_b, b_to_a, rms: a_to_b.rms.max(b_to_a.rms), max: a_to_b.max.max(b_to_a.max) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::shapes;

    fn random_point(rng: &mut SplitMix64, lo: DVec3, hi: DVec3) -> DVec3 {
        DVec3::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y), rng.range(lo.z, hi.z))
    }

    use super::distance_exhaustive as brute_force;

    /// Minimum distance from `p` to the points `a + (i·ab + j·ac)/n`, `i + j ≤ n`: at
    /// least the true distance and at most the true distance + longest edge / n
    /// (every point of the triangle lies in a lattice cell whose diameter is that).
    fn lattice_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3, n: usize) -> f64 {
        let mut best = f64::INFINITY;
        for i in 0..=n {
            for j in 0..=n - i {
                let q = a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64);
                best = best.min((p - q).length());
            }
        }
        best
    }

    /// Distance from `q` to the triangle's plane and its barycentric coordinates,
    /// to check that a result lies on the triangle.
    fn on_triangle(q: DVec3, a: DVec3, b: DVec3, c: DVec3, tol: f64) -> bool {
        let n = (b - a).cross(c - a);
        let nn = n.length_squared();
        let off_plane = n.dot(q - a).abs() / nn.sqrt();
        let u = n.dot((c - b).cross(q - b)) / nn;
        let v = n.dot((a - c).cross(q - c)) / nn;
        let w = n.dot((b - a).cross(q - a)) / nn;
        off_plane <= tol && [u, v, w].iter().all(|&x| x >= -tol && x <= 1.0 + tol)
    }

    /// A jittered grid with smooth bumps: non-flat, irregular triangles.
    fn bumpy_grid(n: usize, seed: u64, amplitude: f64) -> TriMesh {
        let mut mesh = shapes::grid(n, n, 1.0, 0.3, seed);
        for p in &mut mesh.positions {
            p.z = amplitude * ((7.0 * p.x).sin() * (5.0 * p.y).cos() + 0.5 * (13.0 * (p.x + p.y)).sin());
        }
        mesh
    }

    /// Rotation about a fixed, non-axis direction, so flat tests are not axis aligned.
    fn rotate(p: DVec3) -> DVec3 {
        let axis = DVec3::new(1.0, 2.0, 3.0).normalize();
        let (s, c) = 0.7f64.sin_cos();
        p * c + axis.cross(p) * s + axis * axis.dot(p) * (1.0 - c)
    }

    #[test]
    fn closest_point_regions_by_hand() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        let cases = [
            (DVec3::new(0.25, 0.25, 2.0), DVec3::new(0.25, 0.25, 0.0)), // above the interior
            (DVec3::new(0.2, 0.3, 0.0), DVec3::new(0.2, 0.3, 0.0)),     // on the triangle
            (DVec3::new(-1.0, -1.0, 0.5), a),                           // beyond vertex a
            (DVec3::new(3.0, -1.0, 0.0), b),                            // beyond vertex b
            (DVec3::new(-0.5, 4.0, -1.0), c),                           // beyond vertex c
            (DVec3::new(0.5, -1.0, 1.0), DVec3::new(0.5, 0.0, 0.0)),    // beyond edge ab
            (DVec3::new(-2.0, 0.75, 0.0), DVec3::new(0.0, 0.75, 0.0)),  // beyond edge ca
            (DVec3::new(2.0, 2.0, 0.0), DVec3::new(0.5, 0.5, 0.0)),     // beyond edge bc
            (DVec3::new(1.0, 0.5, 3.0), DVec3::new(0.75, 0.25, 0.0)),   // beyond bc, off plane
        ];
        for (p, expected) in cases {
            let q = closest_point_on_triangle(p, a, b, c);
            // 1e-15: a few roundings of unit-sized numbers.
            assert!((q - expected).length() < 1e-15, "p {p}: got {q}, expected {expected}");
            // The answer does not depend on the order of the corners.
            for (u, v, w) in [(b, c, a), (c, a, b), (a, c, b)] {
                let r = closest_point_on_triangle(p, u, v, w);
                assert!((r - expected).length() < 1e-15, "p {p}, permuted: got {r}");
            }
        }
    }

    #[test]
    fn closest_point_matches_lattice_oracle_on_random_triangles() {
        const N: usize = 100;
        let mut rng = SplitMix64::new(0x5eed_0001);
        let box_lo = DVec3::splat(-1.0);
        for _ in 0..300 {
            let a = random_point(&mut rng, box_lo, -box_lo);
            let b = random_point(&mut rng, box_lo, -box_lo);
            // Every fourth triangle is thin: c close to the line ab.
            let c = if rng.below(4) == 0 {
                a + (b - a) * rng.range(-0.5, 1.5) + random_point(&mut rng, box_lo, -box_lo) * 0.02
            } else {
                random_point(&mut rng, box_lo, -box_lo)
            };
            let longest = (b - a).length().max((c - b).length()).max((a - c).length());
            for _ in 0..4 {
                let p = random_point(&mut rng, box_lo * 2.0, -box_lo * 2.0);
                let q = closest_point_on_triangle(p, a, b, c);
                let d = (p - q).length();
                let oracle = lattice_distance(p, a, b, c, N);
                // The result lies on the triangle (1e-12: rounding of O(1) numbers,
                // divided by at most the thin triangles' |n| ≈ 1e-2)...
                assert!(on_triangle(q, a, b, c, 1e-12), "{q} not on {a} {b} {c}");
                // ...so it is no closer than the true distance, which the lattice
                // brackets within longest / N; and it is no farther than any lattice point.
                assert!(d <= oracle + 1e-12, "d {d} > lattice {oracle}");
                assert!(d >= oracle - longest / N as f64 - 1e-12, "d {d} << lattice {oracle}");
            }
        }
    }

    #[test]
    fn degenerate_triangles_give_finite_closest_points() {
        let mut rng = SplitMix64::new(7);
        let (a, b) = (DVec3::new(0.1, -0.2, 0.3), DVec3::new(1.3, 0.4, -0.5));
        let triangles = [
            (a, a, a),                                    // one point
            (a, a, b),                                    // two coincident corners
            (a, b, b),                                    // two coincident corners
            (a, b, (a + b) * 0.5),                        // collinear, third corner inside
            (a, (a + b) * 0.5, b),                        // collinear, middle corner inside
            (a, b, a + (b - a) * 2.0),                    // collinear, third corner beyond
            (a, b, a + (b - a) * 0.3 + DVec3::Z * 1e-13), // sliver below the flatness threshold
            (a, b, a + (b - a) * 0.3 + DVec3::Z * 1e-5),  // sliver above it
        ];
        for (t, (u, v, w)) in triangles.into_iter().enumerate() {
            let longest = (v - u).length().max((w - v).length()).max((u - w).length());
            for _ in 0..50 {
                let p = random_point(&mut rng, DVec3::splat(-2.0), DVec3::splat(2.0));
                let q = closest_point_on_triangle(p, u, v, w);
                assert!(q.is_finite(), "triangle {t}: {q}");
                let d = (p - q).length();
                let oracle = lattice_distance(p, u, v, w, 200);
                // 1e-6·longest: what treating a sliver as its edges may cost (its width).
                let slack = 1e-6 * longest + 1e-12;
                assert!(d <= oracle + slack, "triangle {t}: d {d} > lattice {oracle}");
                assert!(d >= oracle - longest / 200.0 - slack, "triangle {t}: d {d} << lattice {oracle}");
            }
        }
        // One point: the answer is that point.
        assert_eq!(closest_point_on_triangle(DVec3::ONE, a, a, a), a);
    }

    #[test]
    fn bvh_matches_brute_force() {
        let meshes = [shapes::icosphere(3, 1.0), bumpy_grid(25, 11, 0.05)];
        let mut rng = SplitMix64::new(0x5eed_0002);
        for mesh in &meshes {
            let bvh = TriangleBvh::new(mesh).expect("valid mesh");
            assert_eq!(bvh.triangle_count(), mesh.triangles.len());
            let (lo, hi) = mesh.bounds().expect("non-empty");
            let margin = (hi - lo) * 0.5;
            let mut queries: Vec<DVec3> =
                (0..400).map(|_| random_point(&mut rng, lo - margin, hi + margin)).collect();
            // Points on the surface (vertices) and just off it.
            queries.extend(mesh.positions.iter().step_by(7).map(|&p| p + DVec3::splat(1e-4)));
            queries.extend(mesh.positions.iter().step_by(11).copied());
            for p in queries {
                let sp = bvh.closest_point(p);
                let expected = brute_force(mesh, p);
                // 1e-12: both evaluate the same primitive; only ties may pick another triangle.
                assert!((sp.distance - expected).abs() <= 1e-12, "p {p}: {} vs {expected}", sp.distance);
                let [a, b, c] = mesh.triangles[sp.triangle as usize].map(|v| mesh.positions[v as usize]);
                assert_eq!(sp.point, closest_point_on_triangle(p, a, b, c));
                assert_eq!(sp.distance, (p - sp.point).length());
            }
        }
    }

    #[test]
    fn bvh_tolerates_degenerate_triangles_and_rejects_invalid_meshes() {
        let mut mesh = shapes::grid(6, 6, 1.0, 0.0, 1);
        let n = mesh.positions.len() as u32;
        mesh.positions.push(DVec3::new(0.5, 0.0, 0.0)); // collinear with vertices 0 and 1
        mesh.positions.push(DVec3::new(0.1, 0.1, 0.2)); // coincides with the next one
        mesh.positions.push(DVec3::new(0.1, 0.1, 0.2));
        mesh.triangles.push([0, 1, n]);
        mesh.triangles.push([n + 1, n + 2, 7]);
        assert!(!mesh.validate().expect("indices valid").is_empty());
        let bvh = TriangleBvh::new(&mesh).expect("warnings are tolerated");
        let mut rng = SplitMix64::new(3);
        for _ in 0..200 {
            let p = random_point(&mut rng, DVec3::splat(-0.5), DVec3::splat(1.5));
            let sp = bvh.closest_point(p);
            assert!(sp.distance.is_finite() && sp.point.is_finite());
            assert!((sp.distance - brute_force(&mesh, p)).abs() <= 1e-12);
        }
        let q = bvh.closest_point(DVec3::new(f64::NAN, 0.0, 0.0));
        assert!(q.distance.is_nan(), "a NaN query has no distance, and does not panic");

        assert_eq!(
            TriangleBvh::new(&TriMesh::default()).err(),
            Some(MeshError::Empty { vertices: 0, triangles: 0 })
        );
        let grid = shapes::grid(3, 3, 1.0, 0.0, 1);
        let mut bad = grid.clone();
        bad.triangles[2][0] = 42;
        assert_eq!(
            hausdorff(&grid, &bad),
            Err(MeshError::IndexOutOfRange { triangle: 2, index: 42, vertex_count: 9 })
        );
        bad = grid.clone();
        bad.positions[4].x = f64::INFINITY;
        assert!(matches!(hausdorff(&bad, &grid), Err(MeshError::NonFinitePosition { vertex: 4, .. })));
        let no_triangles = TriMesh::new(grid.positions.clone(), Vec::new());
        assert!(matches!(hausdorff(&grid, &no_triangles), Err(MeshError::Empty { triangles: 0, .. })));
    }

    #[test]
    fn grid_shifted_along_z_measures_exactly_d() {
        // The CLI prints these figures; a plane shifted by d must read d to the last bit.
        let a = shapes::grid(12, 12, 1.0, 0.3, 5);
        let d = 0.0125;
        let mut b = a.clone();
        for p in &mut b.positions {
            p.z += d;
        }
        let r = hausdorff(&a, &b).expect("valid");
        for w in [r.a_to_b, r.b_to_a] {
            assert_eq!((w.rms, w.max, w.mean), (d, d, d));
        }
        assert_eq!((r.rms, r.max), (d, d));
    }

    #[test]
    fn rotated_grid_shifted_along_its_normal_measures_d() {
        let d = 0.037;
        let flat = shapes::grid(15, 15, 1.0, 0.3, 9);
        let normal = rotate(DVec3::Z);
        let a = TriMesh::new(flat.positions.iter().map(|&p| rotate(p)).collect(), flat.triangles.clone());
        // The copy has its own jitter, so its vertices project inside B's triangles.
        let other = shapes::grid(15, 15, 1.0, 0.3, 10);
        let b =
            TriMesh::new(other.positions.iter().map(|&p| rotate(p) + normal * d).collect(), other.triangles);
        let r = hausdorff(&a, &b).expect("valid");
        // 1e-12: rounding of unit-sized coordinates through a rotation and a projection.
        for x in [r.a_to_b.rms, r.a_to_b.max, r.a_to_b.mean, r.b_to_a.rms, r.b_to_a.max, r.rms, r.max] {
            assert!((x - d).abs() < 1e-12, "{x} vs {d}");
        }
    }

    #[test]
    fn mesh_against_itself_is_zero() {
        let grid = shapes::grid(10, 10, 1.0, 0.3, 2);
        let r = hausdorff(&grid, &grid).expect("valid");
        assert_eq!((r.rms, r.max), (0.0, 0.0), "a flat grid's vertices project onto themselves exactly");
        let sphere = shapes::icosphere(3, 1.0);
        let r = hausdorff(&sphere, &sphere).expect("valid");
        // 1e-15: a unit vertex compared with its own reconstruction through barycentrics.
        assert!(r.max < 1e-15, "{}", r.max);
    }

    #[test]
    fn spheres_of_radius_1_and_1_1() {
        // Icospheres of one level share vertex directions u: B's vertex 1.1·u and A's u.
        // B→A: A lies inside the unit ball and contains u, so d(1.1u, A) = 0.1 exactly.
        // A→B: B contains 1.1u, so d(u, B) ≤ 0.1; B lies outside the ball of radius
        // 1.1·c (c the smallest distance from the origin to a face plane of A), so
        // d(u, B) ≥ 1.1·c − 1. Level 3: c ≈ 0.9965, the bound is 0.0961 ≤ d ≤ 0.1.
        let a = shapes::icosphere(3, 1.0);
        let b = shapes::icosphere(3, 1.1);
        let c = a
            .triangles
            .iter()
            .map(|t| {
                let [p, q, r] = t.map(|v| a.positions[v as usize]);
                let n = (q - p).cross(r - p).normalize();
                n.dot(p).abs()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(c > 0.99 && c < 1.0, "{c}");
        let r = hausdorff(&a, &b).expect("valid");
        // 1e-12: rounding at unit scale.
        assert!((r.b_to_a.max - 0.1).abs() < 1e-12 && (r.b_to_a.rms - 0.1).abs() < 1e-12, "{:?}", r.b_to_a);
        let lower = 1.1 * c - 1.0 - 1e-12;
        for x in [r.a_to_b.max, r.a_to_b.rms, r.a_to_b.mean] {
            assert!(x >= lower && x <= 0.1 + 1e-12, "{x} outside [{lower}, 0.1]");
        }
        assert!((r.max - 0.1).abs() < 1e-12);
    }

    #[test]
    fn small_patch_against_large_grid_is_asymmetric() {
        // Same cell size (1/20): the patch [0, 0.25]² is part of the grid's surface.
        let grid = shapes::grid(21, 21, 1.0, 0.0, 0);
        let patch = shapes::grid(6, 6, 0.25, 0.0, 0);
        let r = hausdorff(&patch, &grid).expect("valid");
        assert_eq!((r.a_to_b.max, r.a_to_b.rms), (0.0, 0.0), "the patch lies on the grid");
        // Grid → patch: the distance from (x, y) to the square [0, 0.25]², by hand.
        let expected: Vec<f64> = grid
            .positions
            .iter()
            .map(|p| DVec3::new((p.x - 0.25).max(0.0), (p.y - 0.25).max(0.0), 0.0).length())
            .collect();
        let expected_rms = (expected.iter().map(|d| d * d).sum::<f64>() / expected.len() as f64).sqrt();
        let far = 0.75 * 2f64.sqrt();
        // 1e-12: exact arithmetic on grid coordinates up to a few roundings.
        assert!((r.b_to_a.max - far).abs() < 1e-12, "{}", r.b_to_a.max);
        assert_eq!(r.b_to_a.max_vertex, 21 * 21 - 1, "the far corner");
        assert!((r.b_to_a.rms - expected_rms).abs() < 1e-12, "{} vs {expected_rms}", r.b_to_a.rms);
        assert_eq!(
            (r.max, r.rms),
            (r.b_to_a.max, r.b_to_a.rms),
            "the symmetric figures take the larger direction"
        );
        let per_vertex = one_way_distances(&grid, &TriangleBvh::new(&patch).expect("valid"));
        for (d, e) in per_vertex.iter().zip(&expected) {
            assert!((d - e).abs() < 1e-12);
        }
    }

    #[test]
    fn swapping_the_meshes_swaps_the_directions() {
        let a = bumpy_grid(20, 1, 0.05);
        let b = bumpy_grid(17, 2, 0.06);
        let ab = hausdorff(&a, &b).expect("valid");
        let ba = hausdorff(&b, &a).expect("valid");
        assert_eq!((ab.a_to_b, ab.b_to_a), (ba.b_to_a, ba.a_to_b));
        assert_eq!((ab.rms, ab.max), (ba.rms, ba.max));
        assert!(ab.max > 0.0 && ab.rms <= ab.max && ab.a_to_b.mean <= ab.a_to_b.rms);
    }

    #[test]
    fn unreferenced_vertices_are_measured_but_not_summarised() {
        let b = shapes::grid(8, 8, 1.0, 0.2, 4);
        let mut a = b.clone();
        a.positions.push(DVec3::new(0.5, 0.5, 10.0)); // a stray vertex far above
        let bvh = TriangleBvh::new(&b).expect("valid");
        let d = one_way_distances(&a, &bvh);
        assert_eq!(d.len(), a.positions.len());
        assert!((d[d.len() - 1] - 10.0).abs() < 1e-12, "the heat map still has its distance");
        let summary = OneWayDistance::from_distances(&a, &d);
        assert_eq!(summary.max, 0.0, "but it is not part of surface A");
        assert_eq!(hausdorff(&a, &b).expect("warnings tolerated").max, 0.0);
    }
}
