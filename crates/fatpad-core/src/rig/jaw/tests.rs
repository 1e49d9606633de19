use super::*;
use crate::deformer::Deformer;
use crate::rig::pose_of as pose;
use crate::study::{run_study, StudyParams};

/// The dome rig (its lower pads are the jaw) with a jaw turning about a point behind it
/// (a neck band of 1 cm: the dome's margin outside every pad is 1.6 cm wide).
fn rig() -> (Rig, JawSpec) {
    let rig = crate::rig::dome_rig(41);
    let chin = chin_vertex(41);
    let spec = JawSpec { pivot: DVec3::new(0.0, 0.01, -0.06), chin, band: JawSpec::BAND, neck_band: 0.01 };
    (rig.with_jaw(&spec).expect("jaw"), spec)
}

/// The dome's bottom middle (grid column 20, row 8), inside both lower pads' union.
fn chin_vertex(n: usize) -> u32 {
    (8 * (n - 1) / 40 * n + 20 * (n - 1) / 40) as u32
}

fn jaw_pose(value: DVec3) -> Pose {
    pose(&[(JAW_HANDLE, value)])
}

fn bits(p: &[DVec3]) -> Vec<[u64; 3]> {
    p.iter().map(|v| v.to_array().map(f64::to_bits)).collect()
}

#[test]
fn the_rest_pose_is_the_rest_mesh_bit_for_bit_with_a_jaw() {
    let (rig, _) = rig();
    assert_eq!(bits(&rig.deform(&Pose::default()).expect("rest")), bits(&rig.rest));
    assert_eq!(bits(&rig.deform(&jaw_pose(DVec3::ZERO)).expect("rest")), bits(&rig.rest));
    // A handle alone poses as on the rig without a jaw, bit for bit.
    let plain = crate::rig::dome_rig(41);
    let p = pose(&[("l.L.a", DVec3::new(0.001, -0.004, 0.002))]);
    assert_eq!(bits(&rig.deform(&p).expect("pose")), bits(&plain.deform(&p).expect("pose")));
}

#[test]
fn opening_turns_the_rigid_part_about_the_pivot_by_the_expected_arc() {
    let (rig, spec) = rig();
    let jaw = rig.jaw.as_ref().expect("jaw");
    let theta: f64 = 0.3;
    let out = rig.deform(&jaw_pose(DVec3::new(theta, 0.0, 0.0))).expect("pose");
    let chin = spec.chin as usize;
    assert_eq!(jaw.weight(spec.chin), 1.0, "the chin rides the jaw fully");
    // Rotation about the x axis through the pivot, written out: y and z turn, x stays.
    let (p, c) = (rig.rest[chin], spec.pivot);
    let (dy, dz) = (p.y - c.y, p.z - c.z);
    let expect =
        DVec3::new(p.x, c.y + theta.cos() * dy - theta.sin() * dz, c.z + theta.sin() * dy + theta.cos() * dz);
    assert!((out[chin] - expect).length() < 1e-15, "{} vs {expect}", out[chin]);
    // Down and back, along an arc: the chord is 2 r sin(θ/2) at radius r from the axis.
    let r = (dy * dy + dz * dz).sqrt();
    assert!(((out[chin] - p).length() - 2.0 * r * (theta / 2.0).sin()).abs() < 1e-15);
    assert!(out[chin].y < p.y && out[chin].z < p.z);
    // Every vertex of weight 1 moves rigidly: distances among them are kept.
    let rigid: Vec<usize> = (0..rig.rest.len()).filter(|&v| jaw.weight(v as u32) == 1.0).collect();
    assert!(rigid.len() > 100, "{} rigid vertices", rigid.len());
    for (&a, &b) in rigid.iter().zip(rigid.iter().skip(37)) {
        let (before, after) = (rig.rest[a].distance(rig.rest[b]), out[a].distance(out[b]));
        assert!((before - after).abs() < 1e-15, "{a}–{b}: {before} → {after}");
    }
    // Vertices off the jaw are not written.
    for v in (0..rig.rest.len()).filter(|&v| jaw.weight(v as u32) == 0.0) {
        assert_eq!(out[v].to_array().map(f64::to_bits), rig.rest[v].to_array().map(f64::to_bits), "{v}");
    }
    // Yaw turns the chin toward +x (the face's left), forward slides it along +z.
    let left = rig.deform(&jaw_pose(DVec3::new(0.0, 0.1, 0.0))).expect("pose");
    assert!(left[chin].x > p.x + 0.005, "{}", left[chin]);
    let ahead = rig.deform(&jaw_pose(DVec3::new(0.0, 0.0, 0.004))).expect("pose");
    assert!((ahead[chin] - (p + DVec3::new(0.0, 0.0, 0.004))).length() < 1e-15);
}

#[test]
fn the_weights_are_harmonic_between_the_jaw_and_the_fixed_face() {
    let (rig, spec) = rig();
    let jaw = rig.jaw.as_ref().expect("jaw");
    let n = rig.rest.len();
    let w: Vec<f64> = (0..n as u32).map(|v| jaw.weight(v)).collect();
    assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)));
    let upper: Vec<bool> =
        (0..n).map(|v| rig.pads.iter().any(|p| p.cage == 0 && p.vertices.contains(&(v as u32)))).collect();
    let lower: Vec<bool> =
        (0..n).map(|v| rig.pads.iter().any(|p| p.cage == 1 && p.vertices.contains(&(v as u32)))).collect();
    let nb = neighbours(n, &rig.triangles);
    let border = border_vertices(n, &rig.triangles);
    let d_up = mesh_distance(&rig.rest, &nb, &(0..n).map(|v| upper[v] && !lower[v]).collect::<Vec<_>>());
    let d_low = mesh_distance(&rig.rest, &nb, &(0..n).map(|v| lower[v] && !upper[v]).collect::<Vec<_>>());
    let none: Vec<bool> = (0..n).map(|v| !upper[v] && !lower[v]).collect();
    let d_none = mesh_distance(&rig.rest, &nb, &none);
    let (mut ones, mut zeros, mut free) = (0, 0, 0);
    for v in 0..n {
        if lower[v] && !upper[v] && d_up[v] >= spec.band && d_none[v] >= spec.neck_band {
            assert_eq!(w[v], 1.0, "{v}");
            ones += 1;
        } else if (upper[v] && !lower[v] && d_low[v] >= spec.band)
            || (none[v] && (border[v] || d_low[v] >= spec.neck_band))
        {
            assert_eq!(w[v], 0.0, "{v}");
            zeros += 1;
        } else {
            // The mean of its neighbours (the floor of dropped weights aside).
            let mean = nb[v].iter().map(|&u| w[u as usize]).sum::<f64>() / nb[v].len() as f64;
            assert!((w[v] - mean).abs() < 1e-8, "{v}: {} vs mean {mean}", w[v]);
            free += 1;
        }
    }
    assert!(ones > 100 && zeros > 100 && free > 100, "{ones} / {zeros} / {free}");
    assert!(jaw.vertices.windows(2).all(|p| p[0] < p[1]));
    jaw.check(n).expect("a built jaw passes the reader's check");
}

#[test]
fn the_jaw_adds_to_the_handles_and_its_drag_puts_the_chin_under_the_finger() {
    let (rig, spec) = rig();
    let j = rig.handles.len();
    assert!(rig.is_jaw(j) && rig.grab_count() == j + 1 && rig.grab_name(j) == JAW_HANDLE);
    assert_eq!(rig.grab_point(j), Some(SkinPoint::vertex(spec.chin)));
    let handle = ("l.L.a", DVec3::new(0.001, -0.006, 0.002));
    let value = DVec3::new(0.25, -0.08, 0.003);
    let both = rig.deform(&pose(&[handle, (JAW_HANDLE, value)])).expect("pose");
    let only_h = rig.deform(&pose(&[handle])).expect("pose");
    let only_j = rig.deform(&jaw_pose(value)).expect("pose");
    for v in 0..rig.rest.len() {
        let sum = only_h[v] - rig.rest[v] + (only_j[v] - rig.rest[v]);
        assert!((both[v] - rig.rest[v] - sum).length() < 1e-15, "vertex {v}");
    }
    // The drag recovers the value that made the chin's place, with the handle held.
    let held = pose(&[handle]);
    let goal = both[spec.chin as usize];
    let deformer = Deformer::FatPad;
    let (found, miss) = deformer.solve_handle(&rig, &held, j, goal).expect("solve");
    assert!(miss < 1e-9 && (found - value).length() < 1e-6, "{found} misses by {miss}");
    let chin = deformer.skin_point(&rig, &pose(&[handle, (JAW_HANDLE, found)]), j).expect("chin");
    assert!((chin - goal).length() < 1e-9);
    // A handle's drag sees the jaw as part of the face it starts from.
    let h = rig.handle_index("l.L.a").expect("handle");
    let opened = jaw_pose(value);
    let start = rig.skin_point(&opened, h).expect("point");
    let (offset, miss) = rig.solve_handle(&opened, h, start + DVec3::new(0.0, -0.003, 0.0)).expect("solve");
    assert!(miss < 1e-6, "{miss}");
    let mut moved = opened.clone();
    moved.offsets.insert("l.L.a".into(), offset);
    assert!(
        (rig.skin_point(&moved, h).expect("point") - start - DVec3::new(0.0, -0.003, 0.0)).length() < 1e-6
    );
}

#[test]
fn plain_gc_poses_the_same_jaw() {
    let (rig, spec) = rig();
    let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
    let handle = ("u.L.a", DVec3::new(0.0, 0.004, 0.001));
    let value = DVec3::new(0.2, 0.05, 0.0);
    let with = gc.deform(&rig, &pose(&[handle, (JAW_HANDLE, value)])).expect("pose");
    let without = gc.deform(&rig, &pose(&[handle])).expect("pose");
    let jaw_only = rig.deform(&jaw_pose(value)).expect("pose");
    for v in 0..rig.rest.len() {
        let expect = without[v] + (jaw_only[v] - rig.rest[v]);
        assert!((with[v] - expect).length() < 1e-15, "{v}");
    }
    let j = rig.handles.len();
    let goal = with[spec.chin as usize];
    let (found, miss) = gc.solve_handle(&rig, &pose(&[handle]), j, goal).expect("solve");
    assert!(miss < 1e-9 && (found - value).length() < 1e-6, "{found}, {miss}");
    assert!(
        (gc.skin_point(&rig, &pose(&[handle, (JAW_HANDLE, found)]), j).expect("chin") - goal).length() < 1e-9
    );
}

#[test]
fn the_scripted_person_opens_the_jaw_first_on_a_jaw_target() {
    let (rig, _) = rig();
    let truth = pose(&[(JAW_HANDLE, DVec3::new(0.3, 0.0, 0.0)), ("l.R.b", DVec3::new(0.0, -0.004, 0.002))]);
    let target = rig.deform(&truth).expect("pose");
    let study = run_study(&rig, &target, Deformer::FatPad, &StudyParams::default()).expect("study");
    assert!(rig.is_jaw(study.drags[0].handle), "first grab: {}", rig.grab_name(study.drags[0].handle));
    assert!(study.drags[0].kept && study.drags[0].residual < 1e-9);
    assert!(study.rms_after(1) < 0.3 * study.rest.rms, "{} of {}", study.rms_after(1), study.rest.rms);
    assert!(study.hausdorff.rms < 0.05 * study.rest.rms, "{} of {}", study.hausdorff.rms, study.rest.rms);
    // Without the jaw the same person gets nowhere near.
    let plain = crate::rig::dome_rig(41);
    let no_jaw = run_study(&plain, &target, Deformer::FatPad, &StudyParams::default()).expect("study");
    assert!(
        no_jaw.hausdorff.rms > 3.0 * study.hausdorff.rms,
        "{} vs {}",
        no_jaw.hausdorff.rms,
        study.hausdorff.rms
    );
}

#[test]
fn bad_jaws_and_bad_jaw_values_are_typed_errors() {
    let (rig, spec) = rig();
    let plain = crate::rig::dome_rig(41);
    for bad in [
        JawSpec { pivot: DVec3::new(f64::NAN, 0.0, 0.0), ..spec.clone() },
        JawSpec { band: -1.0, ..spec.clone() },
        JawSpec { band: f64::INFINITY, ..spec.clone() },
    ] {
        assert!(matches!(plain.with_jaw(&bad), Err(RigError::Jaw(JawError::BadSpec { .. }))));
    }
    let far = JawSpec { chin: rig.rest.len() as u32, ..spec.clone() };
    assert!(matches!(plain.with_jaw(&far), Err(RigError::Jaw(JawError::NoSuchChin { .. }))));
    // A chin on the upper face does not ride the jaw.
    let upper_chin = plain.handles[plain.handle_index("u.L.a").expect("handle")].point.nearest_vertex();
    assert!(matches!(
        plain.with_jaw(&JawSpec { chin: upper_chin, ..spec.clone() }),
        Err(RigError::Jaw(JawError::ChinOffJaw { .. }))
    ));
    // A band wider than the face leaves no vertex to ride the jaw fully.
    assert!(matches!(
        plain.with_jaw(&JawSpec { band: 1.0, ..spec.clone() }),
        Err(RigError::Jaw(JawError::NoJawRegion { .. }))
    ));
    // A pose's jaw: not finite, or on a rig without a jaw.
    let nan = jaw_pose(DVec3::new(f64::NAN, 0.0, 0.0));
    assert!(matches!(rig.deform(&nan), Err(RigError::NonFiniteOffset(_))));
    assert!(matches!(plain.deform(&jaw_pose(DVec3::X)), Err(RigError::UnknownHandle(_))));
    let j = rig.handles.len();
    assert!(matches!(rig.solve_handle(&Pose::default(), j, DVec3::NAN), Err(RigError::NonFiniteOffset(_))));
    assert!(matches!(plain.solve_handle(&Pose::default(), j, DVec3::ZERO), Err(RigError::UnknownHandle(_))));
    // The reader's check refuses what does not fit.
    let jaw = rig.jaw.clone().expect("jaw");
    let n = rig.rest.len();
    for broken in [
        Jaw { pivot: DVec3::INFINITY, ..jaw.clone() },
        Jaw { axes: [DVec3::X, DVec3::X, DVec3::Z], ..jaw.clone() },
        Jaw { chin: n as u32, ..jaw.clone() },
        Jaw { weights: jaw.weights[1..].to_vec(), ..jaw.clone() },
        Jaw { vertices: jaw.vertices.iter().rev().copied().collect(), ..jaw.clone() },
        Jaw { weights: jaw.weights.iter().map(|w| w * 2.0).collect(), ..jaw.clone() },
    ] {
        assert!(matches!(broken.check(n), Err(JawError::Parts(_))), "{broken:?}");
    }
}
