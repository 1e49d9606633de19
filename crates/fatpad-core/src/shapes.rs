//! Procedural meshes with known geometry: the fixtures of the numeric tests and
//! benchmarks (flat grids, spheres, cylinders, cones, cubes). All in metres,
//! counter-clockwise triangles seen from outside (+Z for grids).

use glam::DVec3;

use crate::mesh::TriMesh;
use crate::rng::SplitMix64;

/// A flat grid in the z = 0 plane with `nx × ny` vertices spanning `[0, size]` in x
/// and `[0, size·(ny−1)/(nx−1)]` in y (square cells). Interior vertices are moved
/// by up to `jitter` × cell size in x and y (seeded), boundary vertices stay on the
/// outline. Vertex `(i, j)` has index `j·nx + i`.
pub fn grid(nx: usize, ny: usize, size: f64, jitter: f64, seed: u64) -> TriMesh {
    let h = size / (nx.max(2) - 1) as f64;
    let mut rng = SplitMix64::new(seed);
    let mut positions = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let mut p = DVec3::new(i as f64 * h, j as f64 * h, 0.0);
            if i > 0 && j > 0 && i + 1 < nx && j + 1 < ny && jitter > 0.0 {
                p.x += rng.range(-jitter, jitter) * h;
                p.y += rng.range(-jitter, jitter) * h;
            }
            positions.push(p);
        }
    }
    let mut triangles = Vec::with_capacity(2 * (nx - 1) * (ny - 1));
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let a = (j * nx + i) as u32;
            let (b, c, d) = (a + 1, a + nx as u32 + 1, a + nx as u32);
            // Alternate the diagonal so the grid has no preferred direction.
            if (i + j) % 2 == 0 {
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
            } else {
                triangles.push([a, b, d]);
                triangles.push([b, c, d]);
            }
        }
    }
    TriMesh { positions, triangles }
}

/// A flat `nx × ny` grid (as [`grid`], no jitter) with the cells `[lo, hi)²` removed:
/// an annulus-like sheet whose geodesics must go around the hole. Vertices inside
/// the hole are kept (unreferenced) so indices stay `j·nx + i`; use
/// [`crate::mesh::weld_by_position`] or ignore them.
pub fn grid_with_hole(nx: usize, ny: usize, size: f64, lo: usize, hi: usize) -> TriMesh {
    let full = grid(nx, ny, size, 0.0, 0);
    let cells_x = nx - 1;
    let triangles: Vec<[u32; 3]> = full
        .triangles
        .iter()
        .enumerate()
        .filter(|(t, _)| {
            let cell = t / 2;
            let (i, j) = (cell % cells_x, cell / cells_x);
            !(lo <= i && i < hi && lo <= j && j < hi)
        })
        .map(|(_, t)| *t)
        .collect();
    // Drop vertices strictly inside the hole so the mesh has no unreferenced vertices.
    let mut keep = vec![false; full.positions.len()];
    for t in &triangles {
        for &i in t as &[u32; 3] {
            keep[i as usize] = true;
        }
    }
    let mut remap = vec![u32::MAX; keep.len()];
    let mut positions = Vec::new();
    for (i, k) in keep.iter().enumerate() {
        if *k {
            remap[i] = positions.len() as u32;
            positions.push(full.positions[i]);
        }
    }
    let triangles = triangles.iter().map(|t: &[u32; 3]| t.map(|i| remap[i as usize])).collect();
    TriMesh { positions, triangles }
}

/// An icosahedron subdivided `level` times and projected onto the sphere of `radius`
/// about the origin: a closed, well-shaped mesh with `10·4^level + 2` vertices.
pub fn icosphere(level: u32, radius: f64) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| DVec3::from_array(*p).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<DVec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                (positions.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    for p in &mut positions {
        *p *= radius;
    }
    TriMesh { positions, triangles }
}

/// An open cylinder of `radius` around the z axis from z = 0 to `height`, with
/// `around` vertices per ring and `rings` rings. Vertex `(k, r)` (angle index k,
/// ring r) has index `r·around + k`.
pub fn cylinder(around: usize, rings: usize, radius: f64, height: f64) -> TriMesh {
    cone_frustum(around, rings, radius, radius, height)
}

/// An open cone frustum around the z axis: radius `r0` at z = 0 to `r1` at z = `height`.
/// Indexing as [`cylinder`]. With `r1 = 0` the last ring collapses to the apex
/// and is replaced by one apex vertex (index `(rings−1)·around`).
pub fn cone_frustum(around: usize, rings: usize, r0: f64, r1: f64, height: f64) -> TriMesh {
    let apex = r1 == 0.0;
    let full_rings = if apex { rings - 1 } else { rings };
    let mut positions = Vec::new();
    for r in 0..full_rings {
        let s = r as f64 / (rings - 1) as f64;
        let radius = r0 + (r1 - r0) * s;
        for k in 0..around {
            let a = std::f64::consts::TAU * k as f64 / around as f64;
            positions.push(DVec3::new(radius * a.cos(), radius * a.sin(), height * s));
        }
    }
    let mut triangles = Vec::new();
    let n = around as u32;
    for r in 0..full_rings.saturating_sub(1) as u32 {
        for k in 0..n {
            let a = r * n + k;
            let b = r * n + (k + 1) % n;
            let (c, d) = (b + n, a + n);
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    if apex {
        let top = positions.len() as u32;
        positions.push(DVec3::new(0.0, 0.0, height));
        let r = (full_rings - 1) as u32;
        for k in 0..n {
            triangles.push([r * n + k, r * n + (k + 1) % n, top]);
        }
    }
    TriMesh { positions, triangles }
}

/// The unit cube of docs/design.md's Green-coordinate test vector: `[0,1]³`, 12 outward triangles.
pub fn unit_cube() -> TriMesh {
    let positions = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ]
    .map(DVec3::from_array)
    .to_vec();
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [2, 3, 7],
        [2, 7, 6],
        [1, 2, 6],
        [1, 6, 5],
        [0, 4, 7],
        [0, 7, 3],
    ];
    TriMesh { positions, triangles }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_are_valid_and_sized() {
        assert_eq!(icosphere(3, 1.0).positions.len(), 642);
        for m in [
            grid(5, 4, 1.0, 0.3, 7),
            icosphere(1, 2.0),
            cylinder(12, 5, 1.0, 2.0),
            cone_frustum(12, 5, 1.0, 0.0, 1.0),
            unit_cube(),
        ] {
            assert!(m.validate().expect("valid").is_empty());
        }
    }
}
