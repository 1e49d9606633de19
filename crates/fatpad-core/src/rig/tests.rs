use super::*;
use crate::rig::pose_of as pose;

fn rig() -> Rig {
    crate::rig::dome_rig(41)
}

#[test]
fn rest_pose_is_the_rest_mesh_exactly() {
    let rig = rig();
    assert_eq!(rig.deform(&Pose::default()).expect("pose"), rig.rest);
    assert_eq!(rig.deform(&pose(&[("u.L.a", DVec3::ZERO)])).expect("pose"), rig.rest);
    assert_eq!(
        rig.handles[rig.handle_index("u.L.a").expect("handle")].twin,
        rig.handle_index("u.R.a").map(|i| i as u32)
    );
}

#[test]
fn a_handle_moves_only_its_pad_and_vertices_elsewhere_are_untouched_bit_for_bit() {
    let rig = rig();
    let h = rig.handle_index("u.L.a").expect("handle");
    let out = rig.deform(&pose(&[("u.L.a", DVec3::new(0.0, 0.01, 0.0))])).expect("pose");
    let pad: std::collections::HashSet<u32> =
        rig.pads[rig.handles[h].pad as usize].vertices.iter().copied().collect();
    let mut moved = 0;
    for (v, (a, b)) in out.iter().zip(&rig.rest).enumerate() {
        if pad.contains(&(v as u32)) {
            moved += usize::from(a != b);
        } else {
            assert_eq!(a.to_array().map(f64::to_bits), b.to_array().map(f64::to_bits), "vertex {v}");
        }
    }
    assert!(moved > 20, "the pad moved ({moved} vertices)");
    // The handle's skin point moved upward, by a fraction of the cage move.
    let dy = rig.handles[h].point.at(&out).y - rig.handles[h].point.at(&rig.rest).y;
    assert!(dy > 0.0 && dy < 0.01 + 1e-9, "dy = {dy}");
}

#[test]
fn handles_superpose_and_the_lower_lip_ignores_the_upper() {
    let rig = rig();
    let a = ("u.L.a", DVec3::new(0.002, 0.01, 0.003));
    let b = ("l.L.a", DVec3::new(0.0, -0.01, 0.0));
    let both = rig.deform(&pose(&[a, b])).expect("pose");
    let only_a = rig.deform(&pose(&[a])).expect("pose");
    let only_b = rig.deform(&pose(&[b])).expect("pose");
    for v in 0..rig.rest.len() {
        let sum = only_a[v] - rig.rest[v] + (only_b[v] - rig.rest[v]);
        // One rounding per handle term: 1e-15 m on a 10 cm face.
        assert!((both[v] - rig.rest[v] - sum).length() < 1e-15, "vertex {v}");
    }
    // Lower-pad vertices that are in no upper pad do not follow the upper handle.
    let upper: std::collections::HashSet<u32> =
        rig.pads.iter().filter(|p| p.cage == 0).flat_map(|p| p.vertices.iter().copied()).collect();
    let lower_pad = &rig.pads[rig.handles[rig.handle_index("l.L.a").expect("handle")].pad as usize];
    for &v in lower_pad.vertices.iter().filter(|v| !upper.contains(v)) {
        assert_eq!(only_a[v as usize], rig.rest[v as usize]);
    }
}

#[test]
fn one_handle_equals_the_papers_formula() {
    // V' = V + (V_gc − V)·W_h with V_gc the dense GC deformation of the cage with
    // only h's cage vertex moved (the paper's handle field).
    let rig = crate::rig::dome_rig_green(41);
    let h = rig.handle_index("u.R.b").expect("handle");
    let delta = DVec3::new(-0.004, 0.006, 0.002);
    let out = rig.deform(&pose(&[("u.R.b", delta)])).expect("pose");
    let rc = &rig.cages[rig.handles[h].cage as usize];
    let mut verts = rc.cage.vertices().to_vec();
    verts[rig.handles[h].cage_vertex as usize] += delta;
    let deformed = DeformedCage::new(&rc.cage, verts).expect("deformed cage");
    let c = &rig.coordinates[h];
    for (i, &v) in c.vertices.iter().enumerate() {
        let p = rig.rest[v as usize];
        let gc = deformed.deform(&rc.cage.coordinates(p).expect("coordinates"));
        let expect = p + (gc - p) * c.weights[i];
        // GC reproduce p to ~1e-15; the sparse form drops exact zeros only.
        assert!((out[v as usize] - expect).length() < 1e-12, "vertex {v}");
    }
}

#[test]
fn one_handle_of_the_vertex_field_moves_its_pad_by_w_phi_delta() {
    // HandleField::Vertex (the default): V' = V + W_h·φ_h·δ, φ_h the Green coordinate of
    // h's cage vertex; no face-normal term, so the same offset scaled moves the pad
    // exactly as much more.
    let rig = rig();
    let h = rig.handle_index("u.R.b").expect("handle");
    assert!(rig.coordinates[h].faces.is_empty() && rig.coordinates[h].psi.is_empty(), "no ψ is stored");
    let delta = DVec3::new(-0.004, 0.006, 0.002);
    let out = rig.deform(&pose(&[("u.R.b", delta)])).expect("pose");
    let twice = rig.deform(&pose(&[("u.R.b", delta * 2.0)])).expect("pose");
    let rc = &rig.cages[rig.handles[h].cage as usize];
    let k = rig.handles[h].cage_vertex as usize;
    let c = &rig.coordinates[h];
    for (i, &v) in c.vertices.iter().enumerate() {
        let p = rig.rest[v as usize];
        let phi = rc.cage.coordinates(p).expect("coordinates").phi[k];
        let expect = p + delta * (c.weights[i] * phi);
        assert!((out[v as usize] - expect).length() < 1e-12, "vertex {v}");
        assert!(((twice[v as usize] - p) - (out[v as usize] - p) * 2.0).length() < 1e-12, "linear at {v}");
    }
    assert!(c.vertices.iter().any(|&v| out[v as usize] != rig.rest[v as usize]), "the pad moves");
}

#[test]
fn direct_manipulation_puts_the_skin_point_on_the_target() {
    let rig = rig();
    let h = rig.handle_index("l.R.a").expect("handle");
    let others = pose(&[("u.R.a", DVec3::new(0.0, 0.004, 0.0)), ("l.R.b", DVec3::new(0.001, 0.0, 0.0))]);
    let start = rig.skin_point(&others, h).expect("point");
    let target = start + DVec3::new(0.002, -0.004, 0.001);
    let (offset, residual) = rig.solve_handle(&others, h, target).expect("solve");
    assert!(residual < 1e-9, "residual {residual}");
    let mut posed = others.clone();
    posed.offsets.insert("l.R.a".into(), offset);
    let out = rig.deform(&posed).expect("pose");
    assert!((rig.handles[h].point.at(&out) - target).length() < 1e-9);
    assert!(offset.length() > 0.0046, "the cage moves more than the skin (φ_h < 1): {offset}");
    // Out of reach (a single cage vertex cannot drag the skin 5 cm): the closest
    // reachable point, never worse than not moving.
    let far = start + DVec3::new(0.0, -0.05, 0.0);
    let (_, residual) = rig.solve_handle(&others, h, far).expect("solve");
    assert!(residual.is_finite() && residual < 0.05, "residual {residual}");
}

#[test]
fn the_drag_solve_stops_at_its_iteration_bound() {
    // A map whose residual e^(−x) never reaches zero and whose Jacobian fades with
    // it (the damping, scaled by the largest diagonal, soon dominates): every
    // iteration improves a little, none converges, so the solve runs to its bound.
    let calls = std::cell::Cell::new(0usize);
    let f = |x: DVec3| {
        calls.set(calls.get() + 1);
        DVec3::new((-x.x).exp(), x.y, x.z)
    };
    let mut previous = f64::INFINITY;
    for bound in [0, 1, 3, SOLVE_ITERATIONS] {
        calls.set(0);
        let (x, residual) = solve3(f, DVec3::ZERO, 1.0, bound).expect("solve");
        // Each iteration: a Jacobian (6 calls) and at most SOLVE_DAMPING_STEPS trials.
        assert!(calls.get() <= 1 + bound * (6 + SOLVE_DAMPING_STEPS), "{bound}: {} calls", calls.get());
        // Every iteration ran (one Jacobian and at least one trial each): the bound stopped it.
        assert!(calls.get() > bound * 7, "{bound}: {} calls", calls.get());
        // The documented bounded result: the best point so far and its residual.
        assert!(x.is_finite() && (residual - (-x.x).exp()).abs() < 1e-15, "{bound}: {x} {residual}");
        assert!(residual > 1e-12 && residual <= previous, "{bound}: {residual} after {previous}");
        previous = residual;
    }
    assert!(previous < 1e-5, "60 iterations get close: {previous}");
    // A map that is NaN everywhere: no step improves, the start comes back at once.
    calls.set(0);
    let (x, residual) = solve3(|_| DVec3::NAN, DVec3::ONE, 1.0, SOLVE_ITERATIONS).expect("solve");
    assert!(x == DVec3::ONE && residual.is_nan());
}

#[test]
fn plain_gc_moves_the_whole_face() {
    let rig = rig();
    let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
    assert_eq!(gc.deform(&rig, &Pose::default()).expect("rest").len(), rig.rest.len());
    let rest = gc.deform(&rig, &Pose::default()).expect("rest");
    for (a, b) in rest.iter().zip(&rig.rest) {
        assert!((*a - *b).length() < 1e-12, "GC reproduces the rest face");
    }
    let moved = gc.deform(&rig, &pose(&[("u.L.a", DVec3::new(0.0, 0.01, 0.0))])).expect("pose");
    let pad: std::collections::HashSet<u32> = rig.pads[0].vertices.iter().copied().collect();
    let outside = (0..rig.rest.len())
        .filter(|&v| !pad.contains(&(v as u32)) && (moved[v] - rig.rest[v]).length() > 1e-5)
        .count();
    assert!(outside > 100, "plain GC is global: {outside} vertices outside the pad moved");
}

#[test]
fn a_plain_gc_drag_puts_the_skin_point_on_the_target() {
    let rig = rig();
    let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
    let h = rig.handle_index("u.L.a").expect("handle");
    let others = pose(&[("l.R.a", DVec3::new(0.0, -0.003, 0.001))]);
    let start = gc.skin_point(&rig, &others, h).expect("point");
    let target = start + DVec3::new(0.002, 0.004, 0.001);
    let (offset, residual) = gc.solve_handle(&rig, &others, h, target).expect("solve");
    assert!(residual < 1e-9, "residual {residual}");
    let mut posed = others.clone();
    posed.offsets.insert("u.L.a".into(), offset);
    let deformed = gc.deform(&rig, &posed).expect("pose");
    assert!(
        (rig.handles[h].point.at(&deformed) - target).length() < 1e-9,
        "the deformed face agrees with the solve"
    );
    assert!(gc.solve_handle(&rig, &others, h, DVec3::splat(f64::NAN)).is_err());
}

#[test]
fn a_baseline_rebuilt_from_its_parts_deforms_bit_for_bit_the_same() {
    let rig = rig();
    let mut seen = Vec::new();
    let gc =
        GcBaseline::new_with_progress(&rig, &BakeParams::default(), &mut |f| seen.push(f)).expect("baseline");
    assert!(seen.windows(2).all(|w| w[0] <= w[1]) && seen.last() == Some(&1.0), "{seen:?}");
    let parts = gc.to_parts();
    let GcParts { cage_vertices, cage_triangles, handle_vertex, phi, psi } = parts.clone();
    let back = GcBaseline::from_parts(cage_vertices, cage_triangles, handle_vertex, phi, psi, &rig)
        .expect("its own parts");
    assert_eq!(back.to_parts(), parts);
    assert_eq!(back.table, gc.table);
    for (v, f) in back.cage.fixed.iter().enumerate() {
        assert_eq!(*f, !gc.handle_vertex.contains(&(v as u32)), "cage vertex {v}");
    }
    let p = pose(&[("u.L.a", DVec3::new(0.002, 0.01, 0.0)), ("l.R.b", DVec3::new(0.0, -0.006, 0.003))]);
    let bits = |v: Vec<DVec3>| v.iter().flat_map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
    assert_eq!(bits(back.deform(&rig, &p).expect("pose")), bits(gc.deform(&rig, &p).expect("pose")));

    let rebuild = |f: &dyn Fn(&mut GcParts)| {
        let mut q = parts.clone();
        f(&mut q);
        GcBaseline::from_parts(q.cage_vertices, q.cage_triangles, q.handle_vertex, q.phi, q.psi, &rig)
    };
    let baseline = |r: Result<GcBaseline, RigError>| matches!(r, Err(RigError::Baseline(_)));
    assert!(baseline(rebuild(&|q| {
        q.handle_vertex.pop();
    })));
    assert!(baseline(rebuild(&|q| q.handle_vertex[0] = 10_000)));
    assert!(baseline(rebuild(&|q| q.handle_vertex[1] = q.handle_vertex[0])));
    assert!(baseline(rebuild(&|q| {
        q.phi.pop();
    })));
    assert!(baseline(rebuild(&|q| q.psi.truncate(q.psi.len() - q.cage_triangles.len()))));
    assert!(matches!(
        rebuild(&|q| q.phi[q.cage_vertices.len() + 1] = f64::INFINITY),
        Err(RigError::Green(GreenError::NonFiniteCoordinate { point: 1 }))
    ));
    assert!(matches!(
        rebuild(&|q| q.cage_vertices[2].y = f64::NAN),
        Err(RigError::Green(GreenError::InvalidCage(_)))
    ));
    assert!(matches!(
        rebuild(&|q| q.cage_triangles[0][1] = 9_999),
        Err(RigError::Green(GreenError::InvalidCage(_)))
    ));
    assert!(matches!(
        rebuild(&|q| q.cage_triangles[0].swap(1, 2)),
        Err(RigError::Green(GreenError::InconsistentOrientation { .. }))
    ));
}

#[test]
fn bad_poses_are_typed_errors() {
    let rig = rig();
    assert!(matches!(rig.deform(&pose(&[("nope", DVec3::X)])), Err(RigError::UnknownHandle(_))));
    assert!(matches!(
        rig.deform(&pose(&[("u.L.a", DVec3::new(f64::NAN, 0.0, 0.0))])),
        Err(RigError::NonFiniteOffset(_))
    ));
    let (face, mut pads) = dome_fixture(41);
    pads[1].handles[0].name = "u.L.a".into();
    assert!(matches!(bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}), Err(RigError::Spec(_))));
}

/// The dome's pads with handle `name` moved from its vertex to the point of a
/// triangle at that vertex with weights `(1 − 2e, e, e)`.
fn dome_with_point_handle(name: &str, e: f64) -> (TriMesh, Vec<PadSpec>, SkinPoint) {
    let (face, mut pads) = dome_fixture(41);
    let spec = pads.iter_mut().flat_map(|p| p.handles.iter_mut()).find(|h| h.name == name).expect("handle");
    let v = spec.point.as_vertex().expect("a vertex handle");
    let t = *face.triangles.iter().find(|t| t[0] == v).expect("a triangle at the vertex");
    spec.point = SkinPoint { corners: t, weights: [1.0 - 2.0 * e, e, e] };
    let point = spec.point;
    (face, pads, point)
}

#[test]
fn a_handle_inside_a_triangle_is_dragged_to_its_target_and_its_skin_point_is_the_interpolated_one() {
    let (face, pads, point) = dome_with_point_handle("u.L.a", 0.3);
    let rig = bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("bakes");
    let h = rig.handle_index("u.L.a").expect("handle");
    assert_eq!(rig.handles[h].point, point);
    // At rest the skin point is the barycentric point of the rest triangle, and the
    // rest pose is still the rest mesh exactly.
    let rest_point = point.at(&rig.rest);
    assert_eq!(rig.skin_point(&Pose::default(), h).expect("rest"), rest_point);
    assert_eq!(rig.deform(&Pose::default()).expect("rest"), rig.rest);
    // The cage vertex is placed from the skin point: it moves with the point, by about
    // as much, from where the vertex handle's is.
    let cage_vertex =
        |r: &Rig| r.cages[r.handles[h].cage as usize].cage.vertices()[r.handles[h].cage_vertex as usize];
    let gap = (rest_point - rig.rest[point.corners[0] as usize]).length();
    let moved = (cage_vertex(&rig) - cage_vertex(&self::rig())).length();
    assert!(
        moved > 0.3 * gap && moved < 3.0 * gap,
        "cage vertex moved {moved} for a point {gap} off the vertex"
    );
    // What the skin follows: Σ b·W·φ of the corners, positive, at most 1.
    let sf = rig.handles[h].skin_factor;
    assert!(sf > 0.0 && sf < 1.0, "skin factor {sf}");
    // A drag: the solved offset puts the interpolated posed point on the target.
    let others = pose(&[("u.R.a", DVec3::new(0.0, 0.002, 0.0))]);
    let target = rig.skin_point(&others, h).expect("point") + DVec3::new(0.001, 0.004, 0.001);
    let (offset, miss) = rig.solve_handle(&others, h, target).expect("solve");
    assert!(miss < 1e-9, "misses by {miss}");
    let mut posed = others.clone();
    posed.offsets.insert("u.L.a".into(), offset);
    let face_posed = rig.deform(&posed).expect("pose");
    assert!((point.at(&face_posed) - target).length() < 1e-9, "the deformed face agrees with the solve");
    assert!((rig.skin_point(&posed, h).expect("point") - target).length() < 1e-9);
    // The plain-GC baseline drags the same point.
    let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
    let (offset, miss) = gc.solve_handle(&rig, &others, h, target).expect("solve");
    assert!(miss < 1e-9, "plain GC misses by {miss}");
    posed.offsets.insert("u.L.a".into(), offset);
    assert!((point.at(&gc.deform(&rig, &posed).expect("pose")) - target).length() < 1e-9);
}

#[test]
fn a_handle_point_on_its_vertex_bakes_the_vertex_rig_and_a_near_one_converges_to_it() {
    let base = rig();
    // The vertex as a point of a triangle (weight 1 on it): the same rig, bit for bit.
    let (face, pads, _) = dome_with_point_handle("l.L.b", 0.0);
    let same = bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("bakes");
    assert_eq!(same.coordinates, base.coordinates);
    assert_eq!(
        same.handles.iter().map(|h| h.skin_factor).collect::<Vec<_>>(),
        base.handles.iter().map(|h| h.skin_factor).collect::<Vec<_>>()
    );
    for (a, b) in same.cages.iter().zip(&base.cages) {
        assert_eq!(a.cage.vertices(), b.cage.vertices());
    }
    // A point 10⁻⁵ of the triangle off it: its weights and its cage vertex differ by
    // about that. (Not the poses: the dome's handles are co-circular in the front view, so
    // the cages' Delaunay triangulation may flip under any tiny move of a handle.)
    for name in ["u.L.a", "l.L.b"] {
        let (face, pads, _) = dome_with_point_handle(name, 1e-5);
        let near = bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("bakes");
        let h = base.handle_index(name).expect("handle");
        let (a, b) = (&near.coordinates[h], &base.coordinates[h]);
        assert_eq!(a.vertices, b.vertices);
        let dw = a.weights.iter().zip(&b.weights).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(dw < 1e-4, "{name}: weights differ by {dw}");
        let cage_vertex =
            |r: &Rig| r.cages[r.handles[h].cage as usize].cage.vertices()[r.handles[h].cage_vertex as usize];
        let dk = (cage_vertex(&near) - cage_vertex(&base)).length();
        assert!(dk < 1e-6, "{name}: cage vertex {dk} m apart");
    }
}

#[test]
fn a_bad_handle_point_is_a_typed_error() {
    for bad in [[0.5, 0.6, 0.1], [f64::NAN, 0.5, 0.5], [-0.2, 0.6, 0.6]] {
        let (face, mut pads, _) = dome_with_point_handle("u.L.b", 0.2);
        let spec =
            pads.iter_mut().flat_map(|p| p.handles.iter_mut()).find(|h| h.name == "u.L.b").expect("handle");
        spec.point.weights = bad;
        let e = bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect_err("refused");
        assert!(matches!(e, RigError::Spec(_)), "{bad:?}: {e}");
    }
    // A triangle outside its pad.
    let (face, mut pads, _) = dome_with_point_handle("u.L.b", 0.2);
    let spec =
        pads.iter_mut().flat_map(|p| p.handles.iter_mut()).find(|h| h.name == "u.L.b").expect("handle");
    spec.point.corners = face.triangles[0];
    let e = bake(&face, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect_err("refused");
    assert!(matches!(e, RigError::Attenuation { .. } | RigError::Cage { .. }), "{e}");
}
