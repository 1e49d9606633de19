//! Remeshing for tests and benchmarks: the same surface (or its smoothed version)
//! with another topology and density.
//!
//! - [`loop_subdivide`]: one step of Loop subdivision (Warren's weights, boundary
//!   rules), every triangle split in four: a smooth surface near the input with
//!   `V + E` vertices;
//! - [`split_longest_edges`]: splits the longest edge (at its midpoint, so the surface
//!   is unchanged) until the mesh has at least `n` vertices: an irregular, denser
//!   topology of exactly the same surface.

use std::collections::{BinaryHeap, HashMap};

use glam::DVec3;

use crate::mesh::{Topology, TriMesh};

/// One step of Loop subdivision. Boundary edges get their midpoint, boundary vertices
/// `¾ v + ⅛ (their two boundary neighbours)`; interior edges `⅜ (a + b) + ⅛ (c + d)`,
/// interior vertices `(1 − nβ) v + β Σ neighbours` with β = 3/(8n) (3/16 for n = 3).
/// Vertex `i < V` of the result is input vertex `i` moved; edge vertices follow.
/// Indices must be valid ([`TriMesh::validate`]); edges on more than two triangles are
/// treated as boundary.
pub fn loop_subdivide(mesh: &TriMesh) -> TriMesh {
    let topology = Topology::new(mesh);
    let n = mesh.positions.len();
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut boundary_neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut edges: Vec<(u32, u32)> = topology.edge_triangles.keys().copied().collect();
    edges.sort_unstable();
    let mut edge_vertex: HashMap<(u32, u32), u32> = HashMap::with_capacity(edges.len());
    let mut positions = Vec::with_capacity(n + edges.len());
    positions.extend_from_slice(&mesh.positions);
    for &(a, b) in &edges {
        neighbours[a as usize].push(b);
        neighbours[b as usize].push(a);
        let tris = &topology.edge_triangles[&(a, b)];
        let (pa, pb) = (mesh.positions[a as usize], mesh.positions[b as usize]);
        let p = if tris.len() == 2 {
            let opposite = |t: u32| {
                let t = mesh.triangles[t as usize];
                t.into_iter().find(|&v| v != a && v != b).unwrap_or(a)
            };
            let (c, d) = (opposite(tris[0]), opposite(tris[1]));
            0.375 * (pa + pb) + 0.125 * (mesh.positions[c as usize] + mesh.positions[d as usize])
        } else {
            boundary_neighbours[a as usize].push(b);
            boundary_neighbours[b as usize].push(a);
            0.5 * (pa + pb)
        };
        edge_vertex.insert((a, b), positions.len() as u32);
        positions.push(p);
    }
    for v in 0..n {
        let p = mesh.positions[v];
        let bn = &boundary_neighbours[v];
        positions[v] = if bn.len() == 2 {
            0.75 * p + 0.125 * (mesh.positions[bn[0] as usize] + mesh.positions[bn[1] as usize])
        } else if !bn.is_empty() {
            p // a corner of a non-manifold boundary: keep it
        } else if !neighbours[v].is_empty() {
            let k = neighbours[v].len();
            let beta = if k == 3 { 3.0 / 16.0 } else { 3.0 / (8.0 * k as f64) };
            let sum = neighbours[v].iter().fold(DVec3::ZERO, |s, &u| s + mesh.positions[u as usize]);
            (1.0 - k as f64 * beta) * p + beta * sum
        } else {
            p
        };
    }
    let mid = |a: u32, b: u32| edge_vertex[&(a.min(b), a.max(b))];
    let mut triangles = Vec::with_capacity(4 * mesh.triangles.len());
    for &[a, b, c] in &mesh.triangles {
        let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
        triangles.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
    }
    TriMesh::new(positions, triangles)
}

/// Splits edges, longest first, at their midpoints (both triangles on an edge split in
/// two) until the mesh has at least `n` vertices. The surface is unchanged; the result
/// is irregular (vertices of degree 4 to 8 and more). Indices must be valid.
pub fn split_longest_edges(mesh: &TriMesh, n: usize) -> TriMesh {
    #[derive(PartialEq)]
    struct Item(f64, u32, u32);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(other))
        }
    }
    impl Ord for Item {
        fn cmp(&self, other: &Self) -> std::cmp::Ordering {
            self.0.total_cmp(&other.0).then((other.1, other.2).cmp(&(self.1, self.2)))
        }
    }
    let mut positions = mesh.positions.clone();
    let mut triangles = mesh.triangles.clone();
    let mut edge_tris: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    let key = |a: u32, b: u32| (a.min(b), a.max(b));
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            edge_tris.entry(key(tri[k], tri[(k + 1) % 3])).or_default().push(t as u32);
        }
    }
    let len = |p: &[DVec3], a: u32, b: u32| (p[a as usize] - p[b as usize]).length_squared();
    let mut heap: BinaryHeap<Item> =
        edge_tris.keys().map(|&(a, b)| Item(len(&positions, a, b), a, b)).collect();
    while positions.len() < n {
        let Some(Item(_, a, b)) = heap.pop() else { break };
        let Some(tris) = edge_tris.remove(&(a, b)) else { continue };
        let m = positions.len() as u32;
        positions.push(0.5 * (positions[a as usize] + positions[b as usize]));
        for t in tris {
            let tri = triangles[t as usize];
            // Rotate so the edge is (tri[0], tri[1]) in the triangle's own order.
            let k = (0..3).find(|&k| key(tri[k], tri[(k + 1) % 3]) == (a, b)).unwrap_or(0);
            let (u, v, w) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
            let new_t = triangles.len() as u32;
            triangles[t as usize] = [u, m, w];
            triangles.push([m, v, w]);
            // Edge bookkeeping: (v, w) moves to the new triangle; (u, m), (m, v), (m, w) appear.
            if let Some(list) = edge_tris.get_mut(&key(v, w)) {
                for x in list.iter_mut() {
                    if *x == t {
                        *x = new_t;
                    }
                }
            }
            for (p, q, tris) in [(u, m, vec![t]), (m, v, vec![new_t]), (m, w, vec![t, new_t])] {
                let entry = edge_tris.entry(key(p, q)).or_default();
                let fresh = entry.is_empty();
                entry.extend(tris);
                if fresh {
                    heap.push(Item(len(&positions, p, q), p.min(q), p.max(q)));
                }
            }
        }
    }
    TriMesh::new(positions, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hausdorff::hausdorff;
    use crate::shapes;

    #[test]
    fn loop_subdivision_counts_and_smoothness() {
        let sphere = shapes::icosphere(2, 1.0);
        let s = loop_subdivide(&sphere);
        assert_eq!(s.positions.len(), 162 + 480);
        assert_eq!(s.triangles.len(), 4 * 320);
        assert!(s.validate().expect("valid").is_empty());
        // Loop shrinks a sphere slightly but stays close to it.
        for p in &s.positions {
            assert!((p.length() - 1.0).abs() < 0.03, "{}", p.length());
        }
        // Open meshes: boundary vertices stay on the boundary curve (a flat grid stays flat).
        let grid = shapes::grid(6, 6, 1.0, 0.0, 1);
        let g = loop_subdivide(&grid);
        assert!(g.positions.iter().all(|p| p.z.abs() < 1e-15));
        assert_eq!(Topology::new(&g).boundary_loops(&g).len(), 1);
    }

    #[test]
    fn splitting_keeps_the_surface_and_reaches_the_count() {
        let sphere = shapes::icosphere(2, 1.0);
        let s = split_longest_edges(&sphere, 1000);
        assert_eq!(s.positions.len(), 1000);
        assert!(s.validate().expect("valid").is_empty(), "manifold and consistently oriented");
        let h = hausdorff(&sphere, &s).expect("distance");
        assert!(h.max < 1e-12, "{}", h.max);
        let area = |m: &TriMesh| {
            m.triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|v| m.positions[v as usize]);
                    0.5 * (b - a).cross(c - a).length()
                })
                .sum::<f64>()
        };
        assert!((area(&s) - area(&sphere)).abs() < 1e-12);
    }
}
