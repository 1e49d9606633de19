use super::*;
use crate::rng::SplitMix64;
use crate::shapes;
use glam::DQuat;

fn cube() -> Cage {
    Cage::new(shapes::unit_cube()).expect("the unit cube is a valid cage")
}

/// `Σ φ v + Σ ψ n` at rest: η again if the coordinates are right.
fn reproduce(cage: &Cage, c: &GreenCoordinates) -> DVec3 {
    deform_point(c, cage.vertices(), cage.normals(), &vec![1.0; cage.face_count()])
}

fn deform(cage: &Cage, deformed: &[DVec3], point: DVec3) -> DVec3 {
    let d = DeformedCage::new(cage, deformed.to_vec()).expect("deformed cage");
    d.deform(&cage.coordinates(point).expect("finite point"))
}

fn random_unit(rng: &mut SplitMix64) -> DVec3 {
    loop {
        let v = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        let l = v.length();
        if l > 0.1 && l <= 1.0 {
            return v / l;
        }
    }
}

/// A star-shaped, generally non-convex cage: an icosphere with each vertex at a
/// random radius in [lo, hi].
fn star_cage(seed: u64, level: u32, lo: f64, hi: f64) -> Cage {
    let mut rng = SplitMix64::new(seed);
    let mut mesh = shapes::icosphere(level, 1.0);
    for p in &mut mesh.positions {
        *p *= rng.range(lo, hi);
    }
    Cage::new(mesh).expect("a star-shaped icosphere is a valid cage")
}

/// The boundary of a union of unit voxels, each quad split in two, vertices
/// jittered by up to `jitter` (seeded) so no two faces are coplanar.
fn voxel_cage(cells: &[[i32; 3]], jitter: f64, seed: u64) -> Cage {
    let filled = |c: [i32; 3]| cells.contains(&c);
    let mut index: HashMap<[i32; 3], u32> = HashMap::new();
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut rng = SplitMix64::new(seed);
    for &cell in cells {
        for axis in 0..3 {
            for sign in [1, -1] {
                let mut nb = cell;
                nb[axis] += sign;
                if filled(nb) {
                    continue;
                }
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut quad = [(0, 0), (1, 0), (1, 1), (0, 1)].map(|(db, dc)| {
                    let mut k = cell;
                    k[axis] += i32::from(sign > 0);
                    k[b] += db;
                    k[c] += dc;
                    *index.entry(k).or_insert_with(|| {
                        let j = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                        positions.push(DVec3::new(k[0] as f64, k[1] as f64, k[2] as f64) + j * jitter);
                        (positions.len() - 1) as u32
                    })
                });
                if sign < 0 {
                    quad.reverse();
                }
                triangles.push([quad[0], quad[1], quad[2]]);
                triangles.push([quad[0], quad[2], quad[3]]);
            }
        }
    }
    Cage::new(TriMesh::new(positions, triangles)).expect("a voxel union is a valid cage")
}

/// A U-shaped (not star-shaped) cage with a concave notch.
fn u_cage(seed: u64) -> Cage {
    voxel_cage(&[[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [2, 1, 0], [0, 2, 0], [2, 2, 0]], 0.08, seed)
}

fn test_cages() -> Vec<(&'static str, Cage)> {
    vec![
        ("cube", cube()),
        ("star a", star_cage(1, 1, 0.8, 1.2)),
        ("star b (spiky)", star_cage(2, 2, 0.5, 1.5)),
        ("U a", u_cage(3)),
        ("U b", u_cage(4)),
    ]
}

fn bounds(cage: &Cage) -> (DVec3, DVec3) {
    let v = cage.vertices();
    v.iter().fold((v[0], v[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)))
}

/// Seeded points in the cage's bounding box grown by `grow` on every side,
/// split by the winding number into (inside, outside).
fn sample_points(cage: &Cage, seed: u64, n: usize, grow: f64) -> (Vec<DVec3>, Vec<DVec3>) {
    let (lo, hi) = bounds(cage);
    let (lo, hi) = (lo - DVec3::splat(grow), hi + DVec3::splat(grow));
    let mut rng = SplitMix64::new(seed);
    let (mut inside, mut outside) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let p = DVec3::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y), rng.range(lo.z, hi.z));
        if cage.winding_number(p) > 0.5 {
            inside.push(p);
        } else {
            outside.push(p);
        }
    }
    (inside, outside)
}

fn random_deformation(cage: &Cage, seed: u64, amplitude: f64) -> Vec<DVec3> {
    let mut rng = SplitMix64::new(seed);
    cage.vertices()
        .iter()
        .map(|&v| {
            v + DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * amplitude
        })
        .collect()
}

#[test]
fn cube_test_vector() {
    // docs/design.md's oracle; 1e-12 leaves room for summation order only.
    let c = cube().coordinates(DVec3::new(0.3, 0.2, 0.7)).expect("finite point");
    assert!((c.phi[0] - 0.20686562876883288).abs() < 1e-12, "{}", c.phi[0]);
    assert!((c.phi[4] - 0.2894817554903007).abs() < 1e-12, "{}", c.phi[4]);
    assert!((c.psi[0] - 0.04726614145540621).abs() < 1e-12, "{}", c.psi[0]);
    assert!((c.psi[5] - 0.11750961746572536).abs() < 1e-12, "{}", c.psi[5]);
}

#[test]
fn partition_of_unity_and_reproduction_at_rest() {
    // Each coordinate is a sum of a few hundred O(1) terms, so rounding is ~1e-14;
    // outside, the extension adds the height above a face, hence relative to |η|.
    for (name, cage) in test_cages() {
        let (inside, outside) = sample_points(&cage, 11, 400, 0.5);
        assert!(inside.len() > 20 && outside.len() > 20, "{name}: {} / {}", inside.len(), outside.len());
        for p in inside.iter().chain(&outside) {
            let c = cage.coordinates(*p).expect("finite point");
            let sum: f64 = c.phi.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "{name}: Σφ = {sum} at {p}");
            let err = (reproduce(&cage, &c) - *p).length();
            assert!(err < 1e-12 * p.length().max(1.0), "{name}: error {err:e} at {p}");
        }
    }
}

#[test]
fn without_the_extension_the_exterior_collapses() {
    // The raw integrals give Σφ = winding number: 0 outside, which is why the
    // extension exists.
    let cage = cube();
    let p = DVec3::new(1.4, 0.3, 0.6);
    let mut s = cage.scratch();
    let (mut phi, mut psi) = (vec![0.0; 8], vec![0.0; 12]);
    let w = cage.boundary_integrals(p, &mut s, &mut phi, &mut psi);
    assert!(w.abs() < 1e-14 && phi.iter().sum::<f64>().abs() < 1e-14);
    assert!((cage.winding_number(p)).abs() < 1e-14);
    assert!((cage.winding_number(DVec3::splat(0.5)) - 1.0).abs() < 1e-14);
}

#[test]
fn in_front_of_a_face_the_extension_is_lipmans() {
    // Above triangle [4,5,6] of the top face, far (relative to the height) from
    // its edges: exactly raw + the solution of [v1 v2 v3 n; 1 1 1 0]x = [η; 1].
    let cage = cube();
    let p = DVec3::new(0.7, 0.2, 1.05);
    let c = cage.coordinates(p).expect("finite point");
    let mut s = cage.scratch();
    let (mut phi, mut psi) = (vec![0.0; 8], vec![0.0; 12]);
    cage.boundary_integrals(p, &mut s, &mut phi, &mut psi);
    // Barycentric of (0.7, 0.2) in (0,0), (1,0), (1,1): 0.3, 0.5, 0.2; height 0.05.
    let expected_phi = [(4, 0.3), (5, 0.5), (6, 0.2)];
    for (v, (full, raw)) in c.phi.iter().zip(&phi).enumerate() {
        let extra = expected_phi.iter().find(|(i, _)| *i == v).map_or(0.0, |(_, x)| *x);
        assert!((full - raw - extra).abs() < 1e-14, "vertex {v}");
    }
    for (f, (full, raw)) in c.psi.iter().zip(&psi).enumerate() {
        let extra = if f == 2 { 0.05 } else { 0.0 };
        assert!((full - raw - extra).abs() < 1e-14, "face {f}");
    }
}

#[test]
fn similarities_are_reproduced_inside_and_outside() {
    // Green coordinates are similarity invariant (Lipman et al. 2008, §4.1):
    // translation, rotation and uniform scale, alone and together. 1e-12 relative
    // to the size of the moved point: rounding of a few hundred terms.
    let mut rng = SplitMix64::new(5);
    for (name, cage) in test_cages() {
        let (inside, outside) = sample_points(&cage, 12, 200, 0.7);
        for case in 0..4 {
            let axis = random_unit(&mut rng);
            let rot = if case == 1 || case == 3 {
                DQuat::from_axis_angle(axis, rng.range(-3.0, 3.0))
            } else {
                DQuat::IDENTITY
            };
            let scale = if case >= 2 { rng.range(0.3, 3.0) } else { 1.0 };
            let shift = if case != 1 && case != 2 { random_unit(&mut rng) * 2.5 } else { DVec3::ZERO };
            let map = |v: DVec3| rot * (v * scale) + shift;
            let moved = DeformedCage::new(&cage, cage.vertices().iter().map(|&v| map(v)).collect())
                .expect("moved cage");
            for s in moved.stretch() {
                assert!((s - scale).abs() < 1e-13, "{name}: stretch {s} for scale {scale}");
            }
            for p in inside.iter().chain(&outside) {
                let c = cage.coordinates(*p).expect("finite point");
                let target = map(*p);
                let err = (moved.deform(&c) - target).length();
                assert!(err < 1e-12 * target.length().max(1.0), "{name}, case {case}: {err:e} at {p}");
            }
        }
    }
}

#[test]
fn deformation_is_continuous_across_every_face() {
    // Points 1e-7 apart on either side of a face, under a random deformation:
    // the deformation is Lipschitz with a constant of a few units, so 1e-6.
    let mut rng = SplitMix64::new(21);
    for (name, cage) in test_cages() {
        let deformed = random_deformation(&cage, 22, 0.15);
        for _ in 0..40 {
            let f = rng.below(cage.face_count() as u64) as usize;
            let (a, b) = (rng.range(0.05, 0.9), rng.next_f64());
            let bary = [1.0 - a, a * (1.0 - b), a * b];
            let [p, q, r] = cage.triangles()[f].map(|i| cage.vertices()[i as usize]);
            let on = p * bary[0] + q * bary[1] + r * bary[2];
            let n = cage.normals()[f];
            let (inner, outer) = (on - n * 5e-8, on + n * 5e-8);
            assert!(cage.winding_number(inner) > 0.5 && cage.winding_number(outer) < 0.5);
            let gap = (deform(&cage, &deformed, inner) - deform(&cage, &deformed, outer)).length();
            assert!(gap < 1e-6, "{name}, face {f}: jump {gap:e}");
        }
    }
}

#[test]
fn exterior_is_continuous_where_the_crossed_face_changes() {
    // A single-face rule jumps on the bisector surfaces of the closest-point map
    // (in front of edges, vertices, concave corners) by x_A − x_B, which is O(1)
    // times the distance under a random deformation. The blend must not: pairs
    // 1e-7 apart straddling those surfaces, and random exterior pairs, agree to 1e-6.
    let mut rng = SplitMix64::new(31);
    let cage = cube();
    let deformed = random_deformation(&cage, 32, 0.2);
    let gap = |a: DVec3, b: DVec3| (deform(&cage, &deformed, a) - deform(&cage, &deformed, b)).length();
    let d = 1e-7 / 2f64.sqrt();
    for r in [0.05, 0.3, 1.0, 3.0] {
        // Bisector in front of the convex edge x = 1, z = 1.
        let on = DVec3::new(1.0 + r, 0.37, 1.0 + r);
        assert!(gap(on + DVec3::new(d, 0.0, -d), on - DVec3::new(d, 0.0, -d)) < 1e-6, "edge, r = {r}");
        // Above the diagonal 4–6 of the top face (two coplanar triangles).
        let on = DVec3::new(0.6, 0.6, 1.0 + r);
        assert!(gap(on + DVec3::new(d, -d, 0.0), on - DVec3::new(d, -d, 0.0)) < 1e-6, "diagonal, r = {r}");
        // Vertex cone of (1, 1, 1).
        let on = DVec3::splat(1.0 + r / 3f64.sqrt());
        assert!(gap(on, on + random_unit(&mut rng) * 1e-7) < 1e-6, "vertex, r = {r}");
    }
    for (name, cage) in test_cages() {
        let deformed = random_deformation(&cage, 33, 0.15);
        let (_, outside) = sample_points(&cage, 34, 300, 1.0);
        for p in outside {
            let q = p + random_unit(&mut rng) * 1e-7;
            let g = (deform(&cage, &deformed, p) - deform(&cage, &deformed, q)).length();
            assert!(g < 1e-6, "{name}: jump {g:e} at {p}");
        }
    }
    // The U's notch: concave edges, where two faces face each other.
    let cage = u_cage(3);
    let deformed = random_deformation(&cage, 35, 0.15);
    for k in 0..200 {
        let t = k as f64 / 200.0;
        let p = DVec3::new(1.0 + t * 0.98, 1.02 + 0.9 * t * t, 0.5);
        let q = p + random_unit(&mut rng) * 1e-7;
        let g = (deform(&cage, &deformed, p) - deform(&cage, &deformed, q)).length();
        assert!(g < 1e-6, "notch: jump {g:e} at {p}");
    }
}

#[test]
fn degenerate_positions_are_finite() {
    // The literal GCTriInt fails at the cube centre (it projects onto the
    // diagonal edges) and on edge lines. Every such point must give finite
    // coordinates with Σφ = 1 and reproduce η. Tolerances: 1e-12 off the cage;
    // 1e-9 within 1e-9 of an edge or vertex, where the solid angle of each face
    // is only known to ε/distance ≈ 1e-7 but the sum's error mostly cancels;
    // exactly on an edge or vertex the limit from one side is a choice, so only
    // Σφ = 1 and finiteness are required there.
    let cage = cube();
    let e = 1e-9;
    let points: Vec<(DVec3, f64)> = vec![
        (DVec3::splat(0.5), 1e-12),
        (DVec3::new(0.5, 0.5, 0.0), 1e-12), // on a face, on its diagonal edge
        (DVec3::new(0.3, 0.6, 0.0), 1e-12), // on a face
        (DVec3::new(2.0, 0.5, 0.0), 1e-12), // on a face plane, outside the face
        (DVec3::new(0.5, 0.5, -3.0), 1e-12), // on the line of a diagonal edge? no: below the centre
        (DVec3::new(2.0, 2.0, 0.0), 1e-12), // on the line of the diagonal 0–2
        (DVec3::new(-1.0, 0.0, 0.0), 1e-12), // on the line of edge 0–1
        (DVec3::new(2.0, 0.0, 1.0), 1e-12), // on the line of edge 4–5
        (DVec3::new(0.4, 0.7, e), 1e-12),   // 1e-9 inside a face
        (DVec3::new(0.4, 0.7, -e), 1e-12),  // 1e-9 outside a face
        (DVec3::new(0.5, e, e), 1e-9),      // 1e-9 inside an edge
        (DVec3::new(0.5, -e, -e), 1e-9),    // outside an edge
        (DVec3::new(0.5, -e, e), 1e-9),     // beside an edge
        (DVec3::new(0.5 + e, 0.5, 0.0), 1e-9), // on a face, 1e-9 from its diagonal
        (DVec3::new(0.5, 0.5 + e, -e), 1e-9), // outside, 1e-9 from the diagonal
        (DVec3::splat(e), 1e-9),            // inside a vertex
        (DVec3::splat(-e), 1e-9),           // outside a vertex
        (DVec3::new(1.0 + e, 1.0, 1.0 - e), 1e-9), // beside a vertex
        (DVec3::new(0.5, 0.0, 0.0), f64::INFINITY), // on an edge
        (DVec3::new(0.5, 0.5, 1.0), 1e-12), // on the top diagonal
        (DVec3::ZERO, f64::INFINITY),       // at a vertex
        (DVec3::ONE, f64::INFINITY),        // at a vertex
    ];
    for (p, tol) in points {
        let c = cage.coordinates(p).expect("finite point");
        assert!(c.phi.iter().chain(&c.psi).all(|x| x.is_finite()), "non-finite at {p}: {c:?}");
        let sum: f64 = c.phi.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "Σφ = {sum} at {p}");
        let err = (reproduce(&cage, &c) - p).length();
        assert!(err < tol, "error {err:e} at {p}");
    }
    // A point on a face counts as inside.
    assert!((cage.winding_number(DVec3::new(0.3, 0.6, 0.0)) - 1.0).abs() < 1e-14);
}

#[test]
fn near_degenerate_positions_are_finite_on_random_cages() {
    // Points at and within 1e-9 of vertices, edges (and their lines) and faces of
    // non-convex cages: finite everywhere, Σφ = 1 (the extension enforces it).
    let mut rng = SplitMix64::new(41);
    for (name, cage) in test_cages() {
        for _ in 0..60 {
            let f = rng.below(cage.face_count() as u64) as usize;
            let [p, q, r] = cage.triangles()[f].map(|i| cage.vertices()[i as usize]);
            let t = rng.next_f64();
            let offset = random_unit(&mut rng) * [0.0, 1e-9, 1e-12][rng.below(3) as usize];
            let candidates = [p, p + (q - p) * t, p + (q - p) * (1.0 + t), (p + q + r) / 3.0];
            for x in candidates {
                let x = x + offset;
                let c = cage.coordinates(x).expect("finite point");
                assert!(c.phi.iter().chain(&c.psi).all(|v| v.is_finite()), "{name}: non-finite at {x}");
                let sum: f64 = c.phi.iter().sum();
                assert!((sum - 1.0).abs() < 1e-12, "{name}: Σφ = {sum} at {x}");
            }
        }
    }
}

#[test]
fn far_points_are_reproduced() {
    // 1e6 cage sizes away the extension's height dominates; relative 1e-12, as
    // η itself is only known to ε|η| after `v − η`.
    let cage = star_cage(7, 1, 0.8, 1.2);
    let mut rng = SplitMix64::new(8);
    for _ in 0..20 {
        let p = random_unit(&mut rng) * 1e6;
        let c = cage.coordinates(p).expect("finite point");
        assert!((reproduce(&cage, &c) - p).length() < 1e-12 * p.length());
    }
}

#[test]
fn many_points_match_single_points() {
    let cage = u_cage(9);
    let (inside, outside) = sample_points(&cage, 10, 50, 1.0);
    let points: Vec<DVec3> = inside.into_iter().chain(outside).collect();
    let table = cage.coordinates_many(&points).expect("finite points");
    assert_eq!(table.len(), points.len());
    let deformed = DeformedCage::new(&cage, random_deformation(&cage, 11, 0.2)).expect("deformed");
    let positions = deformed.deform_table(&table).expect("same cage");
    for (i, &p) in points.iter().enumerate() {
        let c = cage.coordinates(p).expect("finite point");
        assert_eq!(table.get(i).as_ref(), Some(&c));
        let free = deform_point(&c, deformed.vertices(), deformed.normals(), deformed.stretch());
        assert!((free - positions[i]).length() < 1e-12);
    }
    assert_eq!(table.get(points.len()), None);
}

#[test]
fn stretch_factors_follow_the_paper() {
    let cage = cube();
    let rest = stretch_factors(&cage, cage.vertices()).expect("same count");
    assert!(rest.iter().all(|s| (s - 1.0).abs() < 1e-15));
    // Stretching x by 2: faces in the xy plane get sqrt((2² + 1²)/2).
    let stretched: Vec<DVec3> = cage.vertices().iter().map(|v| DVec3::new(2.0 * v.x, v.y, v.z)).collect();
    let s = stretch_factors(&cage, &stretched).expect("same count");
    assert!((s[0] - 2.5f64.sqrt()).abs() < 1e-15, "{}", s[0]);
    // A collapsed face: zero normal, finite stretch.
    let mut flat = cage.vertices().to_vec();
    flat[1] = flat[0];
    let d = DeformedCage::new(&cage, flat).expect("collapsed faces are allowed");
    assert!(d.stretch()[4].is_finite());
    assert_eq!(d.normals()[4], DVec3::ZERO);
    let n = deformed_normals(cage.vertices(), cage.triangles()).expect("valid indices");
    assert!(n.iter().zip(cage.normals()).all(|(a, b)| (*a - *b).length() < 1e-15));
}

#[test]
fn bad_cages_and_points_give_typed_errors() {
    let mut open = shapes::unit_cube();
    open.triangles.pop();
    assert!(matches!(Cage::new(open), Err(GreenError::OpenCage { .. })));

    let mut degenerate = shapes::unit_cube();
    degenerate.positions[1] = degenerate.positions[0] * 0.5 + degenerate.positions[2] * 0.5;
    assert!(matches!(Cage::new(degenerate), Err(GreenError::DegenerateFace { face: 0, .. })));

    let mut out_of_range = shapes::unit_cube();
    out_of_range.triangles[3][2] = 99;
    assert!(matches!(
        Cage::new(out_of_range),
        Err(GreenError::InvalidCage(MeshError::IndexOutOfRange { triangle: 3, index: 99, .. }))
    ));

    let mut inward = shapes::unit_cube();
    for t in &mut inward.triangles {
        t.swap(1, 2);
    }
    assert!(matches!(Cage::new(inward), Err(GreenError::NotOutward { .. })));

    let mut flipped = shapes::unit_cube();
    flipped.triangles[0].swap(1, 2);
    assert!(matches!(Cage::new(flipped), Err(GreenError::InconsistentOrientation { .. })));

    let mut unused = shapes::unit_cube();
    unused.positions.push(DVec3::splat(5.0));
    assert_eq!(Cage::new(unused).err(), Some(GreenError::UnusedVertex { vertex: 8 }));

    let mut nonmanifold = shapes::unit_cube();
    nonmanifold.positions.push(DVec3::new(0.5, -1.0, 0.5));
    nonmanifold.triangles.extend([[0, 1, 8], [1, 0, 8]]);
    assert!(matches!(Cage::new(nonmanifold), Err(GreenError::NonManifoldEdge { a: 0, b: 1, .. })));

    let mut nan = shapes::unit_cube();
    nan.positions[2].x = f64::NAN;
    assert!(matches!(Cage::new(nan), Err(GreenError::InvalidCage(MeshError::NonFinitePosition { .. }))));

    let cage = cube();
    assert!(matches!(
        cage.coordinates(DVec3::new(0.1, f64::NAN, 0.2)),
        Err(GreenError::NonFinitePoint { index: 0, .. })
    ));
    let points = [DVec3::splat(0.5), DVec3::splat(2.0), DVec3::new(f64::INFINITY, 0.0, 0.0)];
    assert!(matches!(cage.coordinates_many(&points), Err(GreenError::NonFinitePoint { index: 2, .. })));
    assert!(cage.winding_number(DVec3::splat(f64::NAN)).is_nan());

    assert_eq!(
        DeformedCage::new(&cage, vec![DVec3::ZERO; 7]).err(),
        Some(GreenError::VertexCountMismatch { expected: 8, actual: 7 })
    );
    let mut bad = cage.vertices().to_vec();
    bad[5].z = f64::INFINITY;
    assert_eq!(stretch_factors(&cage, &bad).err(), Some(GreenError::NonFiniteVertex { vertex: 5 }));
    assert!(deformed_normals(&cage.vertices()[..4], cage.triangles()).is_err());

    let other = Cage::new(shapes::icosphere(1, 1.0)).expect("valid");
    let table = other.coordinates_many(&[DVec3::ZERO]).expect("finite");
    let d = DeformedCage::new(&cage, cage.vertices().to_vec()).expect("rest pose");
    assert!(matches!(d.deform_table(&table), Err(GreenError::CoordinateMismatch { .. })));
}

#[test]
fn tables_round_trip_through_their_parts_and_progress_is_monotone() {
    let cage = u_cage(9);
    let (inside, outside) = sample_points(&cage, 12, 150, 1.0);
    let points: Vec<DVec3> = inside.into_iter().chain(outside).collect();
    let mut seen = Vec::new();
    let table = cage.coordinates_many_with_progress(&points, &mut |f| seen.push(f)).expect("finite points");
    assert_eq!(table, cage.coordinates_many(&points).expect("finite points"));
    assert!(seen.len() > 10 && seen.len() <= 102, "{} progress calls", seen.len());
    assert!(seen.windows(2).all(|w| w[0] <= w[1]) && seen[0] == 0.0 && seen.last() == Some(&1.0));
    let mut empty = Vec::new();
    cage.coordinates_many_with_progress(&[], &mut |f| empty.push(f)).expect("no points");
    assert_eq!(empty.last(), Some(&1.0));

    let (nv, nf) = (table.vertex_count(), table.face_count());
    let back = CoordinateTable::from_parts(nv, nf, table.phi_flat().to_vec(), table.psi_flat().to_vec())
        .expect("parts");
    assert_eq!(back, table);
    assert!(CoordinateTable::from_parts(nv, nf, vec![], vec![]).expect("no points").is_empty());
    let shape = |r: Result<CoordinateTable, GreenError>| matches!(r, Err(GreenError::TableShape { .. }));
    assert!(shape(CoordinateTable::from_parts(
        nv,
        nf,
        table.phi_flat()[1..].to_vec(),
        table.psi_flat().to_vec()
    )));
    assert!(shape(CoordinateTable::from_parts(
        nv,
        nf,
        table.phi_flat().to_vec(),
        table.psi_flat()[nf..].to_vec()
    )));
    assert!(shape(CoordinateTable::from_parts(0, nf, vec![], vec![])));
    let mut psi = table.psi_flat().to_vec();
    psi[3 * nf + 1] = f64::NAN;
    assert_eq!(
        CoordinateTable::from_parts(nv, nf, table.phi_flat().to_vec(), psi).err(),
        Some(GreenError::NonFiniteCoordinate { point: 3 })
    );
}
