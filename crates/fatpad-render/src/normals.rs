//! Smooth per-vertex normals recomputed from positions and triangles.
//!
//! Normals are area weighted: each triangle adds its unnormalised cross product to its three
//! corners, so large triangles count more and slivers barely count. glTF splits vertices at UV
//! seams; to keep the shading smooth across a seam, vertices at exactly the same rest position
//! share one normal (welded by bit pattern, `-0.0` equal to `0.0`).

use std::collections::HashMap;

/// The normal given to a vertex that no non-degenerate triangle touches. It is never seen on
/// screen (such a vertex is not drawn, or only by zero-area triangles) but it must be finite.
const FALLBACK_NORMAL: [f32; 3] = [0.0, 1.0, 0.0];

/// Area-weighted smooth normals, one per position, unit length.
///
/// Vertices with exactly equal positions share a normal (smooth across UV seams). Triangles that
/// reference a vertex out of range are ignored rather than panicking: validate meshes at the
/// boundary. For repeated calls on the same topology, build a [`SmoothNormals`] once.
pub fn smooth_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    SmoothNormals::new(positions, triangles).compute(positions)
}

/// Precomputed topology for recomputing smooth normals every frame while a mesh deforms.
///
/// The weld map (which render vertices share a position) is taken from the rest positions once;
/// a deformation moves welded duplicates together, so the map stays valid.
#[derive(Clone, Debug)]
pub struct SmoothNormals {
    /// The triangles as given, with out-of-range ones dropped.
    triangles: Vec<[u32; 3]>,
    /// For each render vertex, the index of its welded group.
    group_of: Vec<u32>,
    /// Number of welded groups.
    group_count: usize,
}

impl SmoothNormals {
    /// Builds the weld map from the rest `positions` and keeps the valid `triangles`.
    pub fn new(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Self {
        let key = |p: &[f32; 3]| p.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() });
        let mut groups: HashMap<[u32; 3], u32> = HashMap::with_capacity(positions.len());
        let group_of: Vec<u32> = positions
            .iter()
            .map(|p| {
                let next = groups.len() as u32;
                *groups.entry(key(p)).or_insert(next)
            })
            .collect();
        let n = positions.len() as u64;
        let triangles = triangles.iter().copied().filter(|t| t.iter().all(|&i| u64::from(i) < n)).collect();
        Self { triangles, group_of, group_count: groups.len() }
    }

    /// Number of render vertices this was built for.
    pub fn vertex_count(&self) -> usize {
        self.group_of.len()
    }

    /// Unit normals for `positions` (same length and order as at construction; extra positions
    /// get the fallback normal, missing ones are treated as absent).
    pub fn compute(&self, positions: &[[f32; 3]]) -> Vec<[f32; 3]> {
        let mut sums = vec![[0.0f64; 3]; self.group_count];
        for t in &self.triangles {
            let (Some(a), Some(b), Some(c)) =
                (positions.get(t[0] as usize), positions.get(t[1] as usize), positions.get(t[2] as usize))
            else {
                continue;
            };
            // f64 accumulation: a vertex of a dense face mesh sums a dozen tiny cross products.
            let e1 = [f64::from(b[0] - a[0]), f64::from(b[1] - a[1]), f64::from(b[2] - a[2])];
            let e2 = [f64::from(c[0] - a[0]), f64::from(c[1] - a[1]), f64::from(c[2] - a[2])];
            let n =
                [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
            for &i in t {
                let s = &mut sums[self.group_of[i as usize] as usize];
                s[0] += n[0];
                s[1] += n[1];
                s[2] += n[2];
            }
        }
        let unit: Vec<[f32; 3]> = sums
            .iter()
            .map(|s| {
                let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
                if len > 0.0 && len.is_finite() {
                    [(s[0] / len) as f32, (s[1] / len) as f32, (s[2] / len) as f32]
                } else {
                    FALLBACK_NORMAL
                }
            })
            .collect();
        (0..positions.len())
            .map(|i| self.group_of.get(i).map_or(FALLBACK_NORMAL, |&g| unit[g as usize]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tolerance for unit-vector comparisons: f32 rounding of a normalised f64 sum.
    const EPS: f32 = 1e-6;

    fn close(a: [f32; 3], b: [f32; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < EPS)
    }

    #[test]
    fn flat_quad_points_along_ccw_normal() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let t = [[0, 1, 2], [0, 2, 3]];
        for n in smooth_normals(&p, &t) {
            assert!(close(n, [0.0, 0.0, 1.0]), "{n:?}");
        }
        // Reversed winding flips the normal.
        for n in smooth_normals(&p, &[[0, 2, 1], [0, 3, 2]]) {
            assert!(close(n, [0.0, 0.0, -1.0]), "{n:?}");
        }
    }

    #[test]
    fn octahedron_normals_point_outward_radially() {
        let p = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let t = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        let n = smooth_normals(&p, &t);
        for (pi, ni) in p.iter().zip(&n) {
            assert!(close(*pi, *ni), "vertex {pi:?} normal {ni:?}");
        }
    }

    #[test]
    fn area_weighting_prefers_the_big_triangle() {
        // A shared vertex at the origin: a big triangle in z=0 and a small one in x=0.
        let p = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]];
        let n = smooth_normals(&p, &[[0, 1, 2], [0, 3, 4]]);
        // Cross products: (0,0,100) and (0.01,0,0): the normal is almost +Z.
        assert!(n[0][2] > 0.999 && n[0][0] > 0.0, "{:?}", n[0]);
    }

    #[test]
    fn seam_duplicates_share_one_normal() {
        // Two triangles folded at the x=0 edge, the edge vertices duplicated as at a UV seam.
        let p = [
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 1.0],
            [-0.0, 0.0, 0.0], // duplicate of 0, with a negative zero
            [0.0, 1.0, 0.0],  // duplicate of 1
            [1.0, 0.0, 1.0],
        ];
        let t = [[0, 2, 1], [3, 4, 5]];
        let n = smooth_normals(&p, &t);
        assert!(close(n[0], n[3]) && close(n[1], n[4]));
        // The fold is symmetric: the shared normal has no x component.
        assert!(n[0][0].abs() < EPS, "{:?}", n[0]);
    }

    #[test]
    fn degenerate_isolated_and_out_of_range_are_finite() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [5.0, 5.0, 5.0]];
        // A zero-area triangle, and one pointing past the end.
        let n = smooth_normals(&p, &[[0, 1, 2], [0, 1, 99]]);
        assert_eq!(n.len(), 4);
        for v in n {
            assert_eq!(v, FALLBACK_NORMAL);
        }
    }

    #[test]
    fn precomputed_topology_follows_deformation() {
        let rest = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let solver = SmoothNormals::new(&rest, &[[0, 1, 2]]);
        assert_eq!(solver.vertex_count(), 3);
        // Rotate the triangle into the y=0 plane: (x,y,z) -> (x,0,y) flips nothing but the axis.
        let moved = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        for n in solver.compute(&moved) {
            assert!(close(n, [0.0, -1.0, 0.0]), "{n:?}");
        }
    }
}
