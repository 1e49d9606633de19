use super::*;
use crate::rng::SplitMix64;
use crate::shapes;
use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// Round-off of window propagation on unit-size meshes is ~1e-13; 1e-9 is the
/// project's requirement for flat meshes (docs/design.md) with a wide margin.
const FLAT_TOL: f64 = 1e-9;

fn solve(mesh: &TriMesh, sources: &[u32]) -> Vec<f64> {
    geodesic_distances(mesh, sources, None).expect("solvable")
}

#[test]
fn the_work_bound_stops_a_solve_and_the_default_is_far_above_real_work() {
    let mesh = shapes::grid(21, 21, 1.0, 0.3, 7);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    assert!(solver.work_limit() >= WORK_BASE);
    assert!(solver.solve(&[0], None).is_ok());
    let tight = solver.clone().with_work_limit(50);
    assert!(matches!(tight.solve(&[0], None), Err(GeodesicError::WorkLimit { limit: 50 })));
}

#[test]
fn extreme_scales_are_refused_before_propagating() {
    // The hostile inputs of issue 12: a 9-vertex grid at 1e78 never finished,
    // at 1e200 printed inf, at 1e-100 printed 0.
    for scale in [1e78, 1e200, 1e-100, 1e6] {
        let mut mesh = shapes::grid(3, 3, 1.0, 0.0, 0);
        for p in &mut mesh.positions {
            *p *= scale;
        }
        let e = GeodesicSolver::new(&mesh).map(|_| ()).expect_err("refused");
        assert!(matches!(e, GeodesicError::InvalidMesh(_)), "{scale}: {e}");
    }
}

fn assert_euclidean(mesh: &TriMesh, source: u32) {
    let d = solve(mesh, &[source]);
    let s = mesh.positions[source as usize];
    for (v, p) in mesh.positions.iter().enumerate() {
        let expect = (*p - s).length();
        assert!((d[v] - expect).abs() <= FLAT_TOL, "vertex {v}: {} vs {expect}", d[v]);
    }
}

/// A height field over the unit square with smooth random bumps and jitter:
/// saddles, convex and concave vertices everywhere.
fn bumpy(n: usize, amplitude: f64, seed: u64) -> TriMesh {
    let mut mesh = shapes::grid(n, n, 1.0, 0.25, seed);
    let mut rng = SplitMix64::new(seed ^ 0x5eed);
    let bumps: Vec<(f64, f64, f64, f64)> =
        (0..6).map(|_| (rng.next_f64(), rng.next_f64(), rng.range(0.1, 0.3), rng.range(-1.0, 1.0))).collect();
    for p in &mut mesh.positions {
        p.z = bumps
            .iter()
            .map(|&(x, y, r, a)| a * amplitude * (-((p.x - x).powi(2) + (p.y - y).powi(2)) / (r * r)).exp())
            .sum();
    }
    mesh
}

fn vertex_at(mesh: &TriMesh, p: DVec3) -> u32 {
    mesh.positions.iter().position(|q| (*q - p).length() < 1e-12).expect("vertex exists") as u32
}

#[test]
fn flat_regular_grid_is_euclidean() {
    let mesh = shapes::grid(17, 13, 1.0, 0.0, 0);
    for source in [0, 8 + 6 * 17, 16, 5 * 17 + 3] {
        assert_euclidean(&mesh, source);
    }
}

#[test]
fn flat_jittered_grid_is_euclidean() {
    // Jitter 0.3 of a cell keeps every triangle counter-clockwise for these seeds
    // (checked: a flipped triangle folds the sheet and Euclidean is then wrong).
    for seed in 1..6 {
        let mesh = shapes::grid(21, 21, 1.0, 0.3, seed);
        let flipped = mesh.triangles.iter().filter(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            (b - a).cross(c - a).z <= 0.0
        });
        assert_eq!(flipped.count(), 0, "seed {seed}");
        assert_euclidean(&mesh, 10 * 21 + 10);
        assert_euclidean(&mesh, 21 + 3);
    }
}

#[test]
fn open_cylinder_matches_its_unrolled_strip() {
    // The polyhedral cylinder is developable: a flat strip of width around·chord,
    // closed on itself; distance = straight line the shorter way round.
    let (around, rings, radius, height) = (24usize, 9usize, 1.0, 2.0);
    let mesh = shapes::cylinder(around, rings, radius, height);
    let chord = 2.0 * radius * (PI / around as f64).sin();
    for source in [0u32, (4 * around + 5) as u32] {
        let d = solve(&mesh, &[source]);
        let (sk, sr) = (source as usize % around, source as usize / around);
        for (v, &dv) in d.iter().enumerate() {
            let (k, r) = (v % around, v / around);
            let dk = (k as i64 - sk as i64).unsigned_abs() as usize;
            let dk = dk.min(around - dk) as f64 * chord;
            let dz = (r as f64 - sr as f64) * height / (rings - 1) as f64;
            let expect = (dk * dk + dz * dz).sqrt();
            assert!((dv - expect).abs() <= FLAT_TOL, "vertex {v}: {dv} vs {expect}");
        }
    }
}

#[test]
fn cone_frustum_matches_its_developed_sector() {
    // The frustum of a regular pyramid is developable: each lateral face develops
    // to a triangle with apex angle β at the pyramid's apex, so vertex (k, ring) lies
    // at polar coordinates (slant, k·β). Straight lines that stay outside the circle
    // of the top ring's slant and within a convex sector are the geodesics.
    let (around, rings, r0, r1, h) = (16usize, 7usize, 1.0, 0.4, 1.2);
    let mesh = shapes::cone_frustum(around, rings, r0, r1, h);
    let apex_z = h * r0 / (r0 - r1);
    let slant = |p: DVec3| (p.x * p.x + p.y * p.y + (apex_z - p.z).powi(2)).sqrt();
    let chord = 2.0 * r0 * (PI / around as f64).sin();
    let s0 = slant(mesh.positions[0]);
    let beta = 2.0 * (0.5 * chord / s0).asin();
    let top = slant(mesh.positions[(rings - 1) * around]);
    let develop = |v: usize| {
        let p = mesh.positions[v];
        let k = (v % around) as f64;
        let s = slant(p);
        (s * (k * beta).cos(), s * (k * beta).sin())
    };
    let source = 0u32;
    let d = solve(&mesh, &[source]);
    let a = develop(0);
    let mut checked = 0;
    for (v, &dv) in d.iter().enumerate() {
        let k = v % around;
        if k as f64 * beta > 0.5 * PI {
            continue;
        }
        let b = develop(v);
        // Distance from the apex (origin) to the segment a-b.
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 { (-(a.0 * dx + a.1 * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
        let closest = ((a.0 + t * dx).powi(2) + (a.1 + t * dy).powi(2)).sqrt();
        if closest <= top * 1.0001 {
            continue;
        }
        let expect = l2.sqrt();
        assert!((dv - expect).abs() <= FLAT_TOL, "vertex {v}: {dv} vs {expect}");
        checked += 1;
    }
    assert!(checked > 20, "only {checked} vertices checked");
}

#[test]
fn icosphere_converges_to_great_circle_distance() {
    // The polyhedron's geodesics are shorter than great circles (chords); the
    // error shrinks about 4x per subdivision. Sources at an original vertex.
    let mut errors = Vec::new();
    for level in [2, 4] {
        let mesh = shapes::icosphere(level, 1.0);
        let d = solve(&mesh, &[0]);
        let s = mesh.positions[0];
        let worst = mesh
            .positions
            .iter()
            .zip(&d)
            .map(|(p, &d)| {
                let exact = s.dot(*p).clamp(-1.0, 1.0).acos();
                (d - exact).abs() / exact.max(0.1)
            })
            .fold(0.0f64, f64::max);
        errors.push(worst);
    }
    assert!(errors[1] < 0.5 * errors[0], "errors {errors:?}");
    assert!(errors[1] < 0.01, "errors {errors:?}");
}

#[test]
fn symmetric_and_triangle_inequality_on_bumpy_surface() {
    // Exact distances are a metric; each solve has round-off ~1e-13, so 1e-10
    // absolute on a unit-size surface separates round-off from real asymmetry.
    let mesh = bumpy(15, 0.3, 11);
    let mut rng = SplitMix64::new(3);
    let n = mesh.positions.len() as u64;
    let picks: Vec<u32> = (0..6).map(|_| rng.below(n) as u32).collect();
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    let fields: Vec<Vec<f64>> =
        picks.iter().map(|&s| solver.solve(&[s], None).expect("ok").distances().to_vec()).collect();
    for (i, &a) in picks.iter().enumerate() {
        for (j, &b) in picks.iter().enumerate() {
            let (ab, ba) = (fields[i][b as usize], fields[j][a as usize]);
            assert!((ab - ba).abs() <= 1e-10, "d({a},{b}) = {ab} but d({b},{a}) = {ba}");
        }
    }
    for (i, fi) in fields.iter().enumerate() {
        for (j, fj) in fields.iter().enumerate() {
            let ij = fi[picks[j] as usize];
            for v in 0..n as usize {
                assert!(fi[v] <= ij + fj[v] + 1e-10, "triangle inequality fails at {v} ({i},{j})");
            }
        }
    }
}

#[test]
fn path_goes_around_the_hole() {
    // 9x9 grid, cell h = 1/8, hole [3h, 5h]². From (2h, 4h) to (6h, 4h) the
    // straight line crosses the hole; the shortest path touches two corners:
    // (2h,4h) → (3h,3h) → (5h,3h) → (6h,4h), length (2 + 2√2)h.
    let mesh = shapes::grid_with_hole(9, 9, 1.0, 3, 5);
    let h = 1.0 / 8.0;
    let a = vertex_at(&mesh, DVec3::new(2.0 * h, 4.0 * h, 0.0));
    let b = vertex_at(&mesh, DVec3::new(6.0 * h, 4.0 * h, 0.0));
    let d = solve(&mesh, &[a]);
    let expect = (2.0 + 2.0 * 2f64.sqrt()) * h;
    assert!((d[b as usize] - expect).abs() <= FLAT_TOL, "{} vs {expect}", d[b as usize]);
    // Every vertex: the shortest path around the convex hole is straight if
    // visible, else wraps over the corners; compare against a visibility graph.
    let corners =
        [(3.0, 3.0), (5.0, 3.0), (5.0, 5.0), (3.0, 5.0)].map(|(x, y)| DVec3::new(x * h, y * h, 0.0));
    let blocked = |p: DVec3, q: DVec3| {
        // Does the open segment p-q pass through the open square (3h,5h)²?
        let (lo, hi) = (3.0 * h + 1e-12, 5.0 * h - 1e-12);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for axis in 0..2 {
            let (a, d) = (p[axis], q[axis] - p[axis]);
            if d.abs() < 1e-15 {
                if a <= lo || a >= hi {
                    return false;
                }
            } else {
                let (u, w) = ((lo - a) / d, (hi - a) / d);
                t0 = t0.max(u.min(w));
                t1 = t1.min(u.max(w));
            }
        }
        t0 < t1
    };
    let s = mesh.positions[a as usize];
    let mut corner_d = corners.map(|c| if blocked(s, c) { f64::INFINITY } else { (c - s).length() });
    for _ in 0..4 {
        for i in 0..4 {
            for j in 0..4 {
                if !blocked(corners[i], corners[j]) {
                    corner_d[j] = corner_d[j].min(corner_d[i] + (corners[j] - corners[i]).length());
                }
            }
        }
    }
    for (v, p) in mesh.positions.iter().enumerate() {
        let mut expect = if blocked(s, *p) { f64::INFINITY } else { (*p - s).length() };
        for (c, dc) in corners.iter().zip(corner_d) {
            if !blocked(*c, *p) {
                expect = expect.min(dc + (*p - *c).length());
            }
        }
        assert!((d[v] - expect).abs() <= FLAT_TOL, "vertex {v} at {p}: {} vs {expect}", d[v]);
    }
}

#[test]
fn bounded_solve_is_exact_within_the_bound() {
    let mesh = bumpy(21, 0.2, 5);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    let full = solver.solve(&[200], None).expect("ok");
    let bound = 0.35;
    let part = solver.solve(&[200], Some(bound)).expect("ok");
    let mut inside = 0;
    for (v, (&f, &p)) in full.distances().iter().zip(part.distances()).enumerate() {
        if f <= bound - 1e-9 {
            // Same windows below the bound: identical up to round-off.
            assert!((f - p).abs() <= 1e-12, "vertex {v}: {f} vs {p}");
            inside += 1;
        } else if f > bound + 1e-9 {
            assert_eq!(p, f64::INFINITY, "vertex {v} at {f} should be beyond the bound");
        }
    }
    assert!(inside > 20 && inside < mesh.positions.len() - 20, "{inside}");
    assert!(part.window_count() < full.window_count());
}

#[test]
fn several_sources_give_the_minimum() {
    let mesh = bumpy(17, 0.3, 9);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    let sources = [3u32, 140, 250];
    let joint = solver.solve(&sources, None).expect("ok");
    let singles: Vec<_> = sources.iter().map(|&s| solver.solve(&[s], None).expect("ok")).collect();
    for v in 0..mesh.positions.len() {
        let m = singles.iter().map(|f| f.distances()[v]).fold(f64::INFINITY, f64::min);
        // The same windows win either way; only tie-breaking round-off differs.
        assert!((joint.distances()[v] - m).abs() <= 1e-10, "vertex {v}");
    }
}

#[test]
fn on_edge_interpolates_exactly() {
    let mesh = shapes::grid(11, 11, 1.0, 0.3, 4);
    let source = 5 * 11 + 5;
    let field = GeodesicSolver::new(&mesh).expect("valid").solve(&[source], None).expect("ok");
    let s = mesh.positions[source as usize];
    let topo = crate::mesh::Topology::new(&mesh);
    let mut edges: Vec<_> = topo.edge_triangles.keys().copied().collect();
    edges.sort_unstable();
    for &(a, b) in &edges {
        assert_eq!(field.on_edge(a, b, 0.0).expect("edge"), field.at_vertex(a));
        assert_eq!(field.on_edge(b, a, 0.0).expect("edge"), field.at_vertex(b));
        assert_eq!(field.on_edge(a, b, 1.0).expect("edge"), field.at_vertex(b));
        for t in [0.1, 0.37, 0.5, 0.93] {
            let p = mesh.positions[a as usize].lerp(mesh.positions[b as usize], t);
            let got = field.on_edge(a, b, t).expect("edge");
            assert!((got - (p - s).length()).abs() <= FLAT_TOL, "edge {a}-{b} t {t}: {got}");
            let back = field.on_edge(b, a, 1.0 - t).expect("edge");
            assert!((got - back).abs() <= 1e-12);
        }
    }
}

#[test]
fn bad_input_gives_typed_errors() {
    let mesh = shapes::grid(4, 4, 1.0, 0.0, 0);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    assert_eq!(
        solver.solve(&[16], None).err(),
        Some(GeodesicError::NoSuchVertex { vertex: 16, vertex_count: 16 })
    );
    assert_eq!(solver.solve(&[], None).err(), Some(GeodesicError::NoSources));
    assert!(matches!(solver.solve(&[0], Some(-1.0)), Err(GeodesicError::BadParameter { .. })));
    assert!(matches!(solver.solve(&[0], Some(f64::NAN)), Err(GeodesicError::BadParameter { .. })));
    let field = solver.solve(&[0], None).expect("ok");
    assert_eq!(field.on_edge(0, 15, 0.5).err(), Some(GeodesicError::NotAnEdge { a: 0, b: 15 }));
    assert!(matches!(field.on_edge(0, 1, 1.5), Err(GeodesicError::BadParameter { .. })));
    assert!(matches!(field.on_edge(0, 1, f64::NAN), Err(GeodesicError::BadParameter { .. })));
    assert!(matches!(field.on_edge(0, 99, 0.5), Err(GeodesicError::NoSuchVertex { vertex: 99, .. })));
    let mut broken = mesh.clone();
    broken.triangles[0][0] = 40;
    assert!(matches!(GeodesicSolver::new(&broken), Err(GeodesicError::InvalidMesh(_))));
    assert!(matches!(
        geodesic_distances(&TriMesh::default(), &[0], None),
        Err(GeodesicError::InvalidMesh(_))
    ));
}

#[test]
fn degenerate_and_non_manifold_input_stays_finite() {
    // A vertex on the line of an edge (zero-area triangle), a third triangle on
    // that edge, and a triangle with two coincident corners.
    let mut mesh = shapes::grid(5, 5, 1.0, 0.2, 2);
    let n = mesh.positions.len() as u32;
    mesh.positions.push(DVec3::new(0.125, 0.0, 0.0));
    mesh.triangles.push([0, 1, n]);
    mesh.triangles.push([0, 1, 6]);
    mesh.positions.push(mesh.positions[24]);
    mesh.triangles.push([23, 24, n + 1]);
    for source in [0, 12, n, n + 1] {
        let d = solve(&mesh, &[source]);
        assert!(d.iter().all(|x| x.is_finite() && *x >= 0.0), "source {source}: {d:?}");
        let s = mesh.positions[source as usize];
        for (v, p) in mesh.positions.iter().enumerate() {
            // Flat input: never shorter than the straight line.
            assert!(d[v] >= (*p - s).length() - FLAT_TOL, "vertex {v}");
        }
    }
    assert!(solve(&mesh, &[0])[(n + 1) as usize] > 0.0);
}

#[test]
fn unreferenced_vertex_is_unreachable() {
    let mut mesh = shapes::grid(3, 3, 1.0, 0.0, 0);
    mesh.positions.push(DVec3::new(5.0, 5.0, 0.0));
    let d = solve(&mesh, &[0]);
    assert_eq!(d[9], f64::INFINITY);
    assert_eq!(solve(&mesh, &[9])[9], 0.0);
    let _ = TAU;
}

/// The point of triangle `f` of `mesh` with barycentric weights `b`.
fn point_of(mesh: &TriMesh, f: usize, b: [f64; 3]) -> DVec3 {
    let t = mesh.triangles[f];
    (0..3).map(|k| mesh.positions[t[k] as usize] * b[k]).sum()
}

/// Random barycentric weights, each at least `floor`.
fn random_bary(rng: &mut SplitMix64, floor: f64) -> [f64; 3] {
    let w = [rng.range(floor, 1.0), rng.range(floor, 1.0), rng.range(floor, 1.0)];
    let s = w[0] + w[1] + w[2];
    w.map(|x| x / s)
}

#[test]
fn a_point_source_inside_a_face_is_euclidean_on_flat_grids() {
    // A flat convex sheet: the geodesic from any point is the straight line.
    let mut rng = SplitMix64::new(91);
    for (seed, jitter) in [(0u64, 0.0), (3, 0.3), (4, 0.3)] {
        let mesh = shapes::grid(15, 11, 1.0, jitter, seed);
        let solver = GeodesicSolver::new(&mesh).expect("valid");
        for _ in 0..6 {
            let f = (rng.next_f64() * mesh.triangles.len() as f64) as usize;
            let b = random_bary(&mut rng, 0.02);
            let p = point_of(&mesh, f, b);
            let field = solver.solve_from_point(f as u32, b, None).expect("solved");
            for (v, q) in mesh.positions.iter().enumerate() {
                let expect = (*q - p).length();
                let got = field.at_vertex(v as u32);
                assert!(
                    (got - expect).abs() <= FLAT_TOL,
                    "grid {seed}, face {f}, vertex {v}: {got} vs {expect}"
                );
            }
            // Inside edges too (what the attenuation reads at the pad border).
            let t = mesh.triangles[(f + 7) % mesh.triangles.len()];
            let q = mesh.positions[t[0] as usize] * 0.7 + mesh.positions[t[1] as usize] * 0.3;
            let got = field.on_edge(t[0], t[1], 0.3).expect("an edge");
            assert!((got - (q - p).length()).abs() <= FLAT_TOL, "on edge: {got} vs {}", (q - p).length());
        }
    }
}

#[test]
fn a_point_source_on_an_edge_sees_both_faces() {
    let mesh = shapes::grid(13, 13, 1.0, 0.2, 5);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    for f in [40usize, 77, 131] {
        for k in 0..3 {
            let mut b = [0.0; 3];
            b[k] = 0.35;
            b[(k + 1) % 3] = 0.65;
            let p = point_of(&mesh, f, b);
            let field = solver.solve_from_point(f as u32, b, None).expect("solved");
            for (v, q) in mesh.positions.iter().enumerate() {
                let expect = (*q - p).length();
                let got = field.at_vertex(v as u32);
                assert!((got - expect).abs() <= FLAT_TOL, "face {f} edge {k} vertex {v}: {got} vs {expect}");
            }
        }
    }
}

#[test]
fn a_point_source_on_a_cylinder_matches_its_unrolled_strip() {
    // Developable: unrolled, the point is the barycentric mix of its corners' strip
    // coordinates, and a vertex's distance is the straight line the shorter way round.
    let (around, rings, radius, height) = (24usize, 9usize, 1.0, 2.0);
    let mesh = shapes::cylinder(around, rings, radius, height);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    let chord = 2.0 * radius * (PI / around as f64).sin();
    let width = around as f64 * chord;
    let strip = |v: u32| {
        let (k, r) = (v as usize % around, v as usize / around);
        (k as f64 * chord, r as f64 * height / (rings - 1) as f64)
    };
    let mut rng = SplitMix64::new(17);
    let mut tested = 0;
    for f in (0..mesh.triangles.len()).step_by(37) {
        let t = mesh.triangles[f];
        let ks = t.map(|v| v as usize % around);
        if ks.iter().any(|&k| k == 0 || k == around - 1) {
            continue; // a face across the seam: its strip coordinates wrap
        }
        let b = random_bary(&mut rng, 0.05);
        let (px, pz) = (0..3).fold((0.0, 0.0), |(x, z), i| {
            let (sx, sz) = strip(t[i]);
            (x + b[i] * sx, z + b[i] * sz)
        });
        let field = solver.solve_from_point(f as u32, b, None).expect("solved");
        for v in 0..mesh.positions.len() as u32 {
            let (x, z) = strip(v);
            let dx = (x - px).rem_euclid(width);
            let dx = dx.min(width - dx);
            let expect = (dx * dx + (z - pz) * (z - pz)).sqrt();
            let got = field.at_vertex(v);
            assert!((got - expect).abs() <= FLAT_TOL, "face {f}, vertex {v}: {got} vs {expect}");
        }
        tested += 1;
    }
    assert!(tested >= 5, "{tested} faces tested");
}

#[test]
fn a_point_source_on_a_vertex_is_the_vertex_source_and_a_near_one_converges_to_it() {
    let mesh = bumpy(17, 0.15, 3);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    let f = 101usize;
    let t = mesh.triangles[f];
    for k in 0..3 {
        let mut b = [0.0; 3];
        b[k] = 1.0;
        let at = solver.solve_from_point(f as u32, b, None).expect("solved");
        let vertex = solver.solve(&[t[k]], None).expect("solved");
        assert_eq!(at.distances(), vertex.distances(), "bit for bit");
        // 1e-7 of the face away from the vertex: within about that of the vertex's field
        // (the triangle inequality bounds the difference by the distance moved).
        let eps = 1e-7;
        let mut near = [eps / 2.0; 3];
        near[k] = 1.0 - eps;
        let p = point_of(&mesh, f, near);
        let moved = (p - mesh.positions[t[k] as usize]).length();
        let field = solver.solve_from_point(f as u32, near, None).expect("solved");
        for (v, (&a, &b)) in field.distances().iter().zip(vertex.distances()).enumerate() {
            assert!((a - b).abs() <= moved + 1e-12, "vertex {v}: {a} vs {b} (moved {moved})");
        }
    }
}

#[test]
fn a_point_source_on_a_curved_surface_obeys_the_triangle_inequality() {
    // Between the corners' fields: d(P, v) ≤ d(c, v) + |P − c| for every corner c, and
    // d(P, v) ≥ d(c, v) − |P − c| (the straight segment inside the face is a path).
    let mesh = bumpy(21, 0.2, 8);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    let mut rng = SplitMix64::new(4);
    for f in [33usize, 250, 601] {
        let t = mesh.triangles[f];
        let b = random_bary(&mut rng, 0.1);
        let p = point_of(&mesh, f, b);
        let field = solver.solve_from_point(f as u32, b, None).expect("solved");
        for &c in &t {
            let dc = solver.solve(&[c], None).expect("solved");
            let gap = (p - mesh.positions[c as usize]).length();
            for (v, (&a, &d)) in field.distances().iter().zip(dc.distances()).enumerate() {
                assert!(a <= d + gap + 1e-12 && a >= d - gap - 1e-12, "face {f} corner {c} vertex {v}");
            }
        }
    }
}

#[test]
fn a_bad_point_source_is_a_typed_error() {
    let mesh = shapes::grid(5, 5, 1.0, 0.0, 0);
    let solver = GeodesicSolver::new(&mesh).expect("valid");
    let nf = mesh.triangles.len() as u32;
    assert!(matches!(
        solver.solve_from_point(nf, [0.3, 0.3, 0.4], None),
        Err(GeodesicError::NoSuchFace { face, .. }) if face == nf
    ));
    for bad in [[f64::NAN, 0.5, 0.5], [-0.1, 0.6, 0.5], [0.2, 0.2, 0.2], [f64::INFINITY, 0.0, 0.0]] {
        assert!(
            matches!(solver.solve_from_point(0, bad, None), Err(GeodesicError::BadParameter { .. })),
            "{bad:?}"
        );
    }
    assert!(matches!(
        solver.solve_from_point(0, [0.3, 0.3, 0.4], Some(-1.0)),
        Err(GeodesicError::BadParameter { name: "max_distance", .. })
    ));
}
