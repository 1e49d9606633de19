use super::*;

#[test]
fn smoothed_normals_at_some_vertices_are_the_full_ones_bit_for_bit() {
    let mesh = crate::shapes::icosphere(3, 0.1);
    for radius in [0.0, 0.015, 0.05] {
        let all = smoothed_normals(&mesh, radius);
        let at: Vec<u32> = (0..mesh.positions.len() as u32).step_by(7).collect();
        let some = smoothed_normals_at(&mesh, radius, &at);
        for (k, &v) in at.iter().enumerate() {
            assert_eq!(some[k].to_array().map(f64::to_bits), all[v as usize].to_array().map(f64::to_bits));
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
                * (-(p.x * p.x) / (2.0 * 0.02f64.powi(2)) - (p.y + 0.05).powi(2) / (2.0 * 0.005f64.powi(2)))
                    .exp();
            let sulcus = 0.008
                * (-(p.x * p.x) / (2.0 * 0.02f64.powi(2)) - (p.y + 0.07).powi(2) / (2.0 * 0.005f64.powi(2)))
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
        .map(|i| CageHandle::new("l", DVec3::new(0.01 * i as f64, 0.0, 0.0), DVec3::Z, OffsetRule::Normal))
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

#[test]
fn handles_a_fraction_of_a_micrometre_off_mirror_symmetry_give_no_near_duplicate_vertex() {
    // Handles at the closest points of a head that holds the template's own vertices sit
    // up to ~0.1 µm off them: still symmetric to the mirror test's tolerance, but midline
    // handles then fell on one side of the midline, and a helper was put on the midline a
    // fraction of a micrometre from them (a degenerate face once the cage is stored in f32,
    // or, with these ±10 nm moves, no cage at all: `Collinear`).
    let surface = |x: f64, y: f64| DVec3::new(x, y, 0.1 - 3.0 * x * x - y * y);
    let mut rng = crate::rng::SplitMix64::new(12);
    let hs: Vec<CageHandle> = UPPER
        .iter()
        .map(|&(name, x, y, _)| {
            let (x, y) = (x + rng.range(-1e-8, 1e-8), y + rng.range(-1e-8, 1e-8));
            CageHandle::new(name, surface(x, y), DVec3::new(6.0 * x, 2.0 * y, 1.0), OffsetRule::Normal)
        })
        .collect();
    let cage = build_cage(&hs, CageRegion::Upper, &CageParams::default(), None).expect("cage");
    assert_sound(&cage, &hs, None);
    for (i, p) in cage.vertices.iter().enumerate() {
        for q in &cage.vertices[i + 1..] {
            assert!(p.distance(*q) > 1e-4, "two cage vertices {} m apart", p.distance(*q));
        }
    }
}
