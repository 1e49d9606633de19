//! Registration on procedural heads of known answer.

use glam::{DMat3, DQuat, DVec3};

use super::*;
use crate::hausdorff::TriangleBvh;
use crate::shapes;

/// Unit direction → radial factor of the procedural head: an ellipsoid with a nose, a
/// chin and a brow (so no rotation but the identity maps it onto itself).
fn head_radius(d: DVec3) -> f64 {
    let bump = |c: DVec3, w: f64, h: f64| h * (-(d - c.normalize()).length_squared() / w).exp();
    1.0 + bump(DVec3::new(0.0, -0.1, 1.0), 0.02, 0.25)
        + bump(DVec3::new(0.0, -0.7, 0.7), 0.05, 0.1)
        + bump(DVec3::new(0.0, 0.35, 0.9), 0.06, 0.05)
}

/// A smooth bulge on the left cheek, for the deformed copies.
fn cheek_bulge(d: DVec3) -> f64 {
    0.012 * (-(d - DVec3::new(0.6, -0.2, 0.75).normalize()).length_squared() / 0.03).exp()
}

/// The procedural head from an icosphere of `level`, opened at the neck (directions
/// with y < −0.8 removed), in metres (about 0.22 m tall), +Y up, nose towards +Z;
/// `bulge` moves points outward by `bulge(direction)` metres.
fn head(level: u32, bulge: &dyn Fn(DVec3) -> f64) -> TriMesh {
    let sphere = shapes::icosphere(level, 1.0);
    let map = |d: DVec3| {
        let r = head_radius(d);
        let p = DVec3::new(0.075 * d.x, 0.11 * d.y, 0.095 * d.z) * r;
        p + bulge(d) * d
    };
    let keep: Vec<[u32; 3]> = sphere
        .triangles
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&v| sphere.positions[v as usize].y > -0.8))
        .collect();
    let mut index = vec![u32::MAX; sphere.positions.len()];
    let mut positions = Vec::new();
    let triangles = keep
        .iter()
        .map(|t| {
            t.map(|v| {
                if index[v as usize] == u32::MAX {
                    index[v as usize] = positions.len() as u32;
                    positions.push(map(sphere.positions[v as usize]));
                }
                index[v as usize]
            })
        })
        .collect();
    TriMesh::new(positions, triangles)
}

fn no_bulge(_: DVec3) -> f64 {
    0.0
}

/// Landmarks of the procedural head: the vertices nearest to a few named points.
fn landmarks_of(mesh: &TriMesh) -> Vec<(String, u32)> {
    let named = [
        ("noseTip", DVec3::new(0.0, -0.01, 0.12)),
        ("chin", DVec3::new(0.0, -0.08, 0.08)),
        ("browLeft", DVec3::new(0.03, 0.04, 0.09)),
        ("browRight", DVec3::new(-0.03, 0.04, 0.09)),
        ("earLeft", DVec3::new(0.075, 0.0, 0.0)),
        ("earRight", DVec3::new(-0.075, 0.0, 0.0)),
    ];
    named
        .iter()
        .map(|(name, p)| {
            let v = (0..mesh.positions.len())
                .min_by(|&a, &b| {
                    (mesh.positions[a] - *p).length().total_cmp(&(mesh.positions[b] - *p).length())
                })
                .expect("non-empty");
            (name.to_string(), v as u32)
        })
        .collect()
}

/// A file frame: centimetres, Z up, facing −Y, tilted a little, moved away.
fn file_frame() -> Similarity {
    // Template (+Y up, +Z front) → file (+Z up, −Y front): x → x, y → z, z → −y.
    let axes = DMat3::from_cols(DVec3::X, DVec3::Z, -DVec3::Y);
    let tilt = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::XYZ, 0.05, -0.08, 0.03));
    Similarity { scale: 100.0, rotation: tilt * axes, translation: DVec3::new(12.0, -40.0, 150.0) }
}

fn transformed(mesh: &TriMesh, s: &Similarity) -> TriMesh {
    TriMesh::new(mesh.positions.iter().map(|&p| s.apply(p)).collect(), mesh.triangles.clone())
}

fn max_rotation_error(a: &DMat3, b: &DMat3) -> f64 {
    (*a - *b).to_cols_array().iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn quiet() -> impl FnMut(RegisterStage, f64) {
    |_, _| {}
}

#[test]
fn landmarks_recover_a_known_similarity_to_1e9() {
    let template = head(3, &no_bulge);
    let names = landmarks_of(&template);
    let truth = file_frame();
    let target = transformed(&template, &truth);
    let given: Vec<Landmark> = names
        .iter()
        .map(|(n, v)| Landmark { name: n.clone(), position: truth.apply(template.positions[*v as usize]) })
        .collect();
    let free = vec![false; template.positions.len()];
    let r =
        register(&template, &names, &free, &target, Some(&given), &RegisterParams::default(), &mut quiet())
            .expect("registers");
    let expect = truth.inverse();
    assert!(
        (r.frame.to_template.scale / expect.scale - 1.0).abs() < 1e-9,
        "scale {}",
        r.frame.to_template.scale
    );
    assert!(max_rotation_error(&r.frame.to_template.rotation, &expect.rotation) < 1e-9);
    assert!((r.frame.to_template.translation - expect.translation).length() < 1e-9);
    assert_eq!(r.frame.unit, LengthUnit::Centimetres);
    assert!(r.frame.up.dot(DVec3::Z) > 0.99 && r.frame.front.dot(-DVec3::Y) > 0.99, "{:?}", r.frame);
    // The same surface: the fit leaves every vertex where it was (file units: cm).
    let worst = r.deformed.iter().zip(&target.positions).fold(0.0f64, |m, (a, b)| m.max((*a - *b).length()));
    assert!(worst < 1e-6, "worst vertex {worst} cm");
    assert!(r.landmarks_given.iter().all(|&g| g));
    for (l, g) in r.landmarks.iter().zip(&given) {
        assert!((l.position - g.position).length() < 1e-9);
    }
}

#[test]
fn automatic_frame_detection_recovers_units_axes_and_placement() {
    let template = head(3, &no_bulge);
    for truth in [
        file_frame(),
        Similarity { scale: 1000.0, ..file_frame() },
        Similarity {
            scale: 1.0,
            rotation: DMat3::from_quat(DQuat::from_rotation_y(std::f64::consts::PI)),
            translation: DVec3::new(0.3, 1.2, -0.4),
        },
    ] {
        let target = transformed(&template, &truth);
        let frame = detect_head_frame(&target, &template, &RegisterParams::default()).expect("a frame");
        let expect = truth.inverse();
        assert!(
            (frame.to_template.scale / expect.scale - 1.0).abs() < 1e-6,
            "{} vs {}",
            frame.to_template.scale,
            expect.scale
        );
        assert!(max_rotation_error(&frame.to_template.rotation, &expect.rotation) < 1e-6, "{frame:?}");
        // Placement in template metres.
        let err = frame.to_template.apply(target.positions[0]).distance(template.positions[0]);
        assert!(err < 1e-6, "placement error {err} m");
        assert!(frame.residual_m < 1e-6, "residual {}", frame.residual_m);
    }
}

#[test]
fn nicp_fits_a_bulged_copy_of_other_topology() {
    let template = head(3, &no_bulge);
    let truth = file_frame();
    for level in [3, 4] {
        let target_template_frame = head(level, &cheek_bulge);
        let target = transformed(&target_template_frame, &truth);
        let free = vertices_near_boundary(&template, 1);
        let r = register(&template, &[], &free, &target, None, &RegisterParams::default(), &mut quiet())
            .expect("registers");
        // Residual in template metres: well under a millimetre on a 1.2 cm bulge.
        assert!(r.residual_rms_m < 2e-4, "level {level}: rms {} m", r.residual_rms_m);
        assert!(r.residual_max_m < 1e-3, "level {level}: max {} m", r.residual_max_m);
        assert!(r.matched as f64 > 0.95 * r.non_free as f64, "{} of {}", r.matched, r.non_free);
        // The bulge is followed: vertices land near their own bulged place (the surface
        // is matched along its normal; tangential drift stays small).
        let back = truth.inverse();
        let mut errors: Vec<f64> = template
            .positions
            .iter()
            .zip(&r.deformed)
            .map(|(&p, &q)| {
                let d = p.normalize();
                let want = p + cheek_bulge(DVec3::new(d.x / 0.075, d.y / 0.11, d.z / 0.095).normalize()) * d;
                (back.apply(q) - want).length()
            })
            .collect();
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        assert!(median < 1e-3, "level {level}: median vertex error {median} m");
    }
}

#[test]
fn without_the_fit_the_bulge_would_show() {
    // The tolerance above is meaningful: the rigidly aligned template is far off.
    let template = head(3, &no_bulge);
    let target = head(4, &cheek_bulge);
    let bvh = TriangleBvh::new(&target).expect("bvh");
    let worst = template.positions.iter().fold(0.0f64, |m, &p| m.max(bvh.closest_point(p).distance));
    assert!(worst > 0.008, "{worst}");
}

#[test]
fn the_landmark_term_pulls_a_vertex_to_its_landmark() {
    let template = head(3, &no_bulge);
    let names = landmarks_of(&template);
    let target = head(4, &no_bulge);
    // Move the nose tip's landmark 6 mm down along the surface: the fit must follow it.
    let bvh = TriangleBvh::new(&target).expect("bvh");
    let tip = names.iter().find(|(n, _)| n == "noseTip").expect("tip").1;
    let moved = bvh.closest_point(template.positions[tip as usize] - DVec3::new(0.0, 0.006, 0.0)).point;
    let given: Vec<Landmark> = names
        .iter()
        .map(|(n, v)| Landmark {
            name: n.clone(),
            position: if *v == tip { moved } else { template.positions[*v as usize] },
        })
        .collect();
    let free = vec![false; template.positions.len()];
    let params =
        RegisterParams { landmark_weight: 30.0, landmark_weight_final: 10.0, ..RegisterParams::default() };
    let r =
        register(&template, &names, &free, &target, Some(&given), &params, &mut quiet()).expect("registers");
    let at = r.deformed[tip as usize];
    assert!(
        (at - moved).length() < 1.5e-3,
        "nose tip vertex {} mm from its landmark",
        1e3 * (at - moved).length()
    );
    // And without the landmark term it stays where it was.
    let r0 = register(&template, &names, &free, &target, None, &RegisterParams::default(), &mut quiet())
        .expect("ok");
    assert!((r0.deformed[tip as usize] - moved).length() > 4e-3);
}

#[test]
fn iteration_caps_bound_the_solves_and_progress_is_reported() {
    let template = head(3, &no_bulge);
    let target = head(3, &cheek_bulge);
    let free = vec![false; template.positions.len()];
    let params =
        RegisterParams { stiffness: vec![10.0, 1.0], iterations_per_level: 1, ..RegisterParams::default() };
    let mut stages = Vec::new();
    let r =
        register(&template, &[], &free, &target, None, &params, &mut |s, f| stages.push((s, f))).expect("ok");
    assert_eq!(r.solves, 2);
    assert!(stages.contains(&(RegisterStage::NonRigid, 1.0)));
    assert_eq!(stages.last(), Some(&(RegisterStage::Finish, 1.0)));
    assert!(stages.windows(2).all(|w| w[0].0 != w[1].0 || w[0].1 <= w[1].1), "{stages:?}");
    // One more iteration per level gets closer.
    let more = RegisterParams { iterations_per_level: 4, ..params };
    let r4 = register(&template, &[], &free, &target, None, &more, &mut quiet()).expect("ok");
    assert!(r4.solves > 2 && r4.solves <= 8);
    assert!(r4.residual_rms_m < r.residual_rms_m);
}

#[test]
fn not_a_head_gets_a_typed_error() {
    let template = head(3, &no_bulge);
    let free = vec![false; template.positions.len()];
    let params = RegisterParams::default();
    let run = |target: &TriMesh| register(&template, &[], &free, target, None, &params, &mut |_, _| {});
    // Empty.
    assert!(matches!(run(&TriMesh::default()), Err(RegisterError::Mesh(MeshError::Empty { .. }))));
    // Tiny.
    let cube = shapes::unit_cube();
    assert!(matches!(run(&cube), Err(RegisterError::TooSmall { .. })));
    // Flat.
    let plane = shapes::grid(20, 20, 0.3, 0.0, 1);
    let e = run(&plane).expect_err("a plane is no head");
    assert!(matches!(e, RegisterError::Flat { .. }), "{e}");
    assert!(e.to_string().starts_with("not a head"), "{e}");
    // A long rod.
    let rod = shapes::cylinder(24, 40, 0.02, 1.0);
    let e = run(&rod).expect_err("a rod is no head");
    assert!(matches!(e, RegisterError::NoFace { .. }), "{e}");
    // Non-finite.
    let mut bad = template.clone();
    bad.positions[3].x = f64::NAN;
    assert!(matches!(run(&bad), Err(RegisterError::Mesh(_))));
}

#[test]
fn bad_landmarks_and_template_inputs_get_typed_errors() {
    let template = head(3, &no_bulge);
    let names = landmarks_of(&template);
    let free = vec![false; template.positions.len()];
    let params = RegisterParams::default();
    let run = |given: &[Landmark]| {
        register(&template, &names, &free, &template, Some(given), &params, &mut |_, _| {})
    };
    let l = |n: &str, p: DVec3| Landmark { name: n.into(), position: p };
    assert!(matches!(run(&[l("nose", DVec3::ZERO)]), Err(RegisterError::UnknownLandmark { .. })));
    assert!(matches!(
        run(&[l("noseTip", DVec3::ZERO), l("noseTip", DVec3::X)]),
        Err(RegisterError::DuplicateLandmark(_))
    ));
    assert!(matches!(run(&[l("chin", DVec3::NAN)]), Err(RegisterError::NonFiniteLandmark(_))));
    let line = [l("noseTip", DVec3::ZERO), l("chin", DVec3::X * 0.01), l("earLeft", DVec3::X * 0.02)];
    assert!(matches!(run(&line), Err(RegisterError::DegenerateLandmarks { count: 3 })));
    let short = vec![false; 3];
    assert!(matches!(
        register(&template, &names, &short, &template, None, &params, &mut |_, _| {}),
        Err(RegisterError::Template(_))
    ));
}

#[test]
fn rims_are_marked_free() {
    let template = head(3, &no_bulge);
    let rim0 = vertices_near_boundary(&template, 0);
    let rim1 = vertices_near_boundary(&template, 1);
    let loops = Topology::new(&template).boundary_loops(&template);
    assert_eq!(loops.len(), 1);
    assert_eq!(rim0.iter().filter(|&&f| f).count(), loops[0].len());
    assert!(rim1.iter().filter(|&&f| f).count() > 2 * loops[0].len());
}

#[test]
fn length_units_from_scale() {
    assert_eq!(LengthUnit::from_scale(1.1), LengthUnit::Metres);
    assert_eq!(LengthUnit::from_scale(0.0095), LengthUnit::Centimetres);
    assert_eq!(LengthUnit::from_scale(0.001), LengthUnit::Millimetres);
    assert_eq!(LengthUnit::from_scale(0.1), LengthUnit::Other);
}
