//! Other topologies of the same surface, for known-truth tests of the template
//! transfer (docs/transfer.md) and its benchmarks: midpoint subdivision and
//! quadric-error edge-collapse decimation (Garland & Heckbert 1997).
//!
//! Both keep every vertex exactly on the input surface: subdivision adds edge
//! midpoints; a collapse keeps one endpoint or the edge's midpoint, whichever has the
//! smaller quadric error (no free optimal position), so a remeshed copy of a face has
//! the face's own surface up to the chords of collapsed regions. Boundaries (eye and
//! mouth openings, the neck) are kept by boundary constraint planes and never pinched.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap, HashSet};

use glam::DVec3;

use crate::mesh::TriMesh;

/// Every triangle into four through its edge midpoints (the same surface, four times
/// the triangles, about four times the vertices). Vertex `i < n` stays vertex `i`.
pub fn subdivide(mesh: &TriMesh) -> TriMesh {
    let mut positions = mesh.positions.clone();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut triangles = Vec::with_capacity(4 * mesh.triangles.len());
    for t in &mesh.triangles {
        let mut e = [0u32; 3];
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            e[k] = *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((mesh.positions[a as usize] + mesh.positions[b as usize]) * 0.5);
                (positions.len() - 1) as u32
            });
        }
        triangles.push([t[0], e[0], e[2]]);
        triangles.push([t[1], e[1], e[0]]);
        triangles.push([t[2], e[2], e[1]]);
        triangles.push(e);
    }
    TriMesh::new(positions, triangles)
}

/// A symmetric 4×4 quadric stored as its 10 upper entries.
#[derive(Clone, Copy, Debug, Default)]
struct Quadric([f64; 10]);

impl Quadric {
    fn plane(n: DVec3, d: f64, w: f64) -> Self {
        let (a, b, c) = (n.x, n.y, n.z);
        Self([a * a, a * b, a * c, a * d, b * b, b * c, b * d, c * c, c * d, d * d].map(|x| x * w))
    }

    fn add(&mut self, o: &Self) {
        for (x, y) in self.0.iter_mut().zip(o.0) {
            *x += y;
        }
    }

    fn error(&self, p: DVec3) -> f64 {
        let q = &self.0;
        let (x, y, z) = (p.x, p.y, p.z);
        q[0] * x * x
            + 2.0 * q[1] * x * y
            + 2.0 * q[2] * x * z
            + 2.0 * q[3] * x
            + q[4] * y * y
            + 2.0 * q[5] * y * z
            + 2.0 * q[6] * y
            + q[7] * z * z
            + 2.0 * q[8] * z
            + q[9]
    }
}

#[derive(PartialEq)]
struct Candidate {
    cost: f64,
    a: u32,
    b: u32,
    stamp: (u32, u32),
}

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        // Smallest cost first (BinaryHeap is a max-heap), then a deterministic order.
        other.cost.total_cmp(&self.cost).then_with(|| (other.a, other.b).cmp(&(self.a, self.b)))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Decimates `mesh` by edge collapses of least quadric error until it has at most
/// `target_vertices` used vertices (or no collapse is allowed). Collapses that would
/// flip a triangle, break the link condition (make the surface non-manifold), pinch
/// a boundary or leave a sliver are refused. Deterministic. Unused vertices are
/// dropped from the output; vertex order follows the input's.
pub fn decimate(mesh: &TriMesh, target_vertices: usize) -> TriMesh {
    collapse(mesh, target_vertices, false)
}

/// The same surface in another topology of about `target_vertices` vertices: the mesh
/// subdivided once, decimated with every collapse to the edge's midpoint (so vertices
/// move off the input's own vertices), then every vertex projected onto the input's
/// surface (closest point). Unlike [`decimate`] of a subdivided mesh, which undoes the
/// subdivision exactly on flat parts, this gives new vertices everywhere.
pub fn remesh(mesh: &TriMesh, target_vertices: usize) -> Result<TriMesh, crate::mesh::MeshError> {
    let bvh = crate::hausdorff::TriangleBvh::new(mesh)?;
    let mut out = collapse(&subdivide(mesh), target_vertices, true);
    for p in &mut out.positions {
        *p = bvh.closest_point(*p).point;
    }
    Ok(out)
}

fn collapse(mesh: &TriMesh, target_vertices: usize, midpoints: bool) -> TriMesh {
    let n = mesh.positions.len();
    let mut pos = mesh.positions.clone();
    let mut tris: Vec<[u32; 3]> = mesh.triangles.clone();
    let mut alive = vec![true; tris.len()];
    let mut around: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (t, tri) in tris.iter().enumerate() {
        for &v in tri {
            around[v as usize].push(t as u32);
        }
    }
    // Boundary edges and vertices.
    let mut edge_count: HashMap<(u32, u32), u32> = HashMap::new();
    for tri in &tris {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            *edge_count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut boundary_vertex = vec![false; n];
    let mut quadric = vec![Quadric::default(); n];
    let scale = mesh.bounds().map_or(1.0, |(lo, hi)| (hi - lo).length().max(f64::MIN_POSITIVE));
    for tri in &tris {
        let [p, q, r] = tri.map(|v| pos[v as usize]);
        let c = (q - p).cross(r - p);
        let area = 0.5 * c.length();
        let nrm = c.normalize_or_zero();
        let plane = Quadric::plane(nrm, -nrm.dot(p), area);
        for &v in tri {
            quadric[v as usize].add(&plane);
        }
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if edge_count[&(a.min(b), a.max(b))] == 1 {
                boundary_vertex[a as usize] = true;
                boundary_vertex[b as usize] = true;
                let e = pos[b as usize] - pos[a as usize];
                let side = e.cross(nrm).normalize_or_zero();
                // A stiff plane through the boundary edge, across the surface.
                let w = 100.0 * e.length_squared().max(1e-12 * scale * scale);
                let plane = Quadric::plane(side, -side.dot(pos[a as usize]), w);
                quadric[a as usize].add(&plane);
                quadric[b as usize].add(&plane);
            }
        }
    }
    let mut used: usize = around.iter().filter(|a| !a.is_empty()).count();
    let mut stamp = vec![0u32; n];
    let mut heap = BinaryHeap::new();
    let best_position = |quadric: &[Quadric], pos: &[DVec3], a: u32, b: u32| -> (f64, DVec3) {
        let mut q = quadric[a as usize];
        q.add(&quadric[b as usize]);
        let (pa, pb) = (pos[a as usize], pos[b as usize]);
        let choices: &[DVec3] = if midpoints { &[(pa + pb) * 0.5] } else { &[pa, pb, (pa + pb) * 0.5] };
        choices
            .iter()
            .copied()
            .map(|p| (q.error(p).max(0.0), p))
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .unwrap_or((f64::INFINITY, pa))
    };
    let push_edges_of = |v: u32,
                         heap: &mut BinaryHeap<Candidate>,
                         around: &[Vec<u32>],
                         tris: &[[u32; 3]],
                         quadric: &[Quadric],
                         pos: &[DVec3],
                         stamp: &[u32]| {
        let mut seen = HashSet::new();
        for &t in &around[v as usize] {
            for &w in &tris[t as usize] {
                if w != v && seen.insert(w) {
                    let (a, b) = (v.min(w), v.max(w));
                    let (cost, _) = best_position(quadric, pos, a, b);
                    heap.push(Candidate { cost, a, b, stamp: (stamp[a as usize], stamp[b as usize]) });
                }
            }
        }
    };
    for v in 0..n as u32 {
        push_edges_of(v, &mut heap, &around, &tris, &quadric, &pos, &stamp);
    }
    while used > target_vertices {
        let Some(c) = heap.pop() else { break };
        let (a, b) = (c.a, c.b);
        if c.stamp != (stamp[a as usize], stamp[b as usize])
            || around[a as usize].is_empty()
            || around[b as usize].is_empty()
        {
            continue;
        }
        // The triangles on the edge, and the link condition.
        let shared: Vec<u32> =
            around[a as usize].iter().copied().filter(|t| around[b as usize].contains(t)).collect();
        if shared.is_empty() || shared.len() > 2 {
            continue;
        }
        let (na, nb) = (neighbours(&around, &tris, a), neighbours(&around, &tris, b));
        let common = na.intersection(&nb).count();
        if common != shared.len() {
            continue;
        }
        let boundary_edge = shared.len() == 1;
        if !boundary_edge && boundary_vertex[a as usize] && boundary_vertex[b as usize] {
            continue; // would pinch the surface across
        }
        if boundary_edge && na.len() + nb.len() <= 4 {
            continue; // would close a triangle-sized opening
        }
        let (_, p) = best_position(&quadric, &pos, a, b);
        // No flip, no sliver among the triangles that stay.
        let mut ok = true;
        for &v in &[a, b] {
            for &t in &around[v as usize] {
                if shared.contains(&t) {
                    continue;
                }
                let tri = tris[t as usize];
                let old = tri.map(|i| pos[i as usize]);
                let new = tri.map(|i| if i == a || i == b { p } else { pos[i as usize] });
                let n0 = (old[1] - old[0]).cross(old[2] - old[0]);
                let n1 = (new[1] - new[0]).cross(new[2] - new[0]);
                let l = [(new[1] - new[0]).length(), (new[2] - new[1]).length(), (new[0] - new[2]).length()];
                let longest = l[0].max(l[1]).max(l[2]);
                if n1.dot(n0) <= 0.2 * n0.length() * n1.length() || n1.length() < 0.02 * longest * longest {
                    ok = false;
                }
            }
        }
        if !ok {
            continue;
        }
        // Collapse b into a.
        for &t in &shared {
            alive[t as usize] = false;
            for &v in &tris[t as usize] {
                around[v as usize].retain(|&x| x != t);
            }
        }
        let moved: Vec<u32> = std::mem::take(&mut around[b as usize]);
        for &t in &moved {
            for v in &mut tris[t as usize] {
                if *v == b {
                    *v = a;
                }
            }
            around[a as usize].push(t);
        }
        pos[a as usize] = p;
        let qb = quadric[b as usize];
        quadric[a as usize].add(&qb);
        boundary_vertex[a as usize] |= boundary_vertex[b as usize];
        used -= 1;
        stamp[a as usize] += 1;
        stamp[b as usize] += 1;
        // Neighbours' edges to a change cost too; their stamps stay, so refresh a's edges.
        for w in neighbours(&around, &tris, a) {
            stamp[w as usize] += 1;
            push_edges_of(w, &mut heap, &around, &tris, &quadric, &pos, &stamp);
        }
        push_edges_of(a, &mut heap, &around, &tris, &quadric, &pos, &stamp);
    }
    // Compact.
    let mut remap = vec![u32::MAX; n];
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for (t, tri) in tris.iter().enumerate() {
        if !alive[t] {
            continue;
        }
        triangles.push(tri.map(|v| {
            if remap[v as usize] == u32::MAX {
                remap[v as usize] = positions.len() as u32;
                positions.push(pos[v as usize]);
            }
            remap[v as usize]
        }));
    }
    // First-appearance order by triangles; re-sort to input order for stability.
    let mut order: Vec<u32> = (0..n as u32).filter(|&v| remap[v as usize] != u32::MAX).collect();
    order.sort_unstable();
    let mut final_index = vec![u32::MAX; positions.len()];
    for (i, &v) in order.iter().enumerate() {
        final_index[remap[v as usize] as usize] = i as u32;
    }
    let positions_sorted = order.iter().map(|&v| pos[v as usize]).collect();
    let triangles = triangles.into_iter().map(|t: [u32; 3]| t.map(|i| final_index[i as usize])).collect();
    TriMesh::new(positions_sorted, triangles)
}

fn neighbours(around: &[Vec<u32>], tris: &[[u32; 3]], v: u32) -> HashSet<u32> {
    around[v as usize].iter().flat_map(|&t| tris[t as usize]).filter(|&w| w != v).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hausdorff::hausdorff;
    use crate::mesh::Topology;
    use crate::shapes::{grid_with_hole, icosphere};

    #[test]
    fn subdivision_keeps_the_surface_and_quadruples_the_triangles() {
        let m = icosphere(2, 1.0);
        let s = subdivide(&m);
        assert_eq!(s.triangles.len(), 4 * m.triangles.len());
        assert!(s.validate().expect("valid").is_empty());
        assert_eq!(&s.positions[..m.positions.len()], &m.positions[..]);
        let h = hausdorff(&m, &s).expect("hausdorff");
        assert!(h.max < 1e-12, "{}", h.max);
    }

    #[test]
    fn decimation_reaches_the_target_stays_on_the_surface_and_keeps_the_holes() {
        let fine = subdivide(&subdivide(&grid_with_hole(21, 21, 0.2, 8, 12)));
        let loops = Topology::new(&fine).boundary_loops(&fine).len();
        let coarse = decimate(&fine, 800);
        assert!(coarse.positions.len() <= 800 && coarse.positions.len() > 700, "{}", coarse.positions.len());
        let warnings = coarse.validate().expect("valid");
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(Topology::new(&coarse).boundary_loops(&coarse).len(), loops, "holes kept");
        // Every kept vertex is on the plane of the grid; the outline is kept.
        let h = hausdorff(&fine, &coarse).expect("hausdorff");
        assert!(h.max < 1e-9, "flat stays flat: {}", h.max);

        let sphere = subdivide(&icosphere(3, 1.0));
        let d = decimate(&sphere, 500);
        assert!(d.positions.len() <= 500);
        assert!(d.validate().expect("valid").is_empty());
        let h = hausdorff(&sphere, &d).expect("hausdorff");
        assert!(h.max < 0.05, "the sphere stays round: {}", h.max);
        // Orientation is kept: outward normals.
        let outward = d
            .triangles
            .iter()
            .filter(|t| {
                let [a, b, c] = t.map(|v| d.positions[v as usize]);
                (b - a).cross(c - a).dot(a + b + c) > 0.0
            })
            .count();
        assert_eq!(outward, d.triangles.len());
        assert_eq!(decimate(&sphere, 500).positions, d.positions, "deterministic");
    }

    #[test]
    fn a_remesh_has_new_vertices_on_the_same_surface() {
        let m = subdivide(&icosphere(2, 1.0));
        let r = remesh(&m, m.positions.len()).expect("remesh");
        assert!(r.validate().expect("valid").is_empty());
        let n = r.positions.len();
        assert!(n <= m.positions.len() && n > m.positions.len() * 9 / 10, "{n}");
        let kept = r.positions.iter().filter(|p| m.positions.contains(p)).count();
        assert!(kept < n / 5, "{kept} of {n} vertices are the input's");
        let h = hausdorff(&m, &r).expect("hausdorff");
        assert!(h.rms < 0.01 && h.max < 0.05, "{} {}", h.rms, h.max);
        for p in &r.positions {
            assert!((p.length() - 1.0).abs() < 0.02, "on the surface: {}", p.length());
        }
    }
}
