//! `fatpad study` on the default face (the committed `public/face.glb`, whose 52
//! expression units make the references).

use std::path::Path;

mod common;
use common::*;

#[test]
fn a_scripted_person_smiles_in_both_modes_and_the_pose_gives_the_face_back() {
    let dir = scratch("smile");
    let rig = s(&bake_default_face(&dir));
    let target = dir.join("smile.obj");
    ok(&fatpad(&["expression", &rig, "--unit", "mouthSmileLeft=1", "-o", &s(&target)]));
    for mode in ["fatpad", "gc"] {
        let face = dir.join(format!("{mode}.glb"));
        let out = ok(&fatpad(&[
            "study",
            &rig,
            "--target",
            &s(&target),
            "--mode",
            mode,
            "--drags",
            "6",
            "--json",
            "-o",
            &s(&face),
        ]));
        let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
        assert_eq!(v["mode"], mode);
        let num = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
        let curve = v["curve"].as_array().expect("curve");
        assert_eq!(curve.len(), 6, "{mode}: six drags");
        assert_eq!(v["drags"], 6);
        let mut rms = num(&v, "rest_rms_hausdorff");
        let mut undos = 0;
        for (k, d) in curve.iter().enumerate() {
            assert_eq!(d["drag"], k + 1);
            assert!(num(d, "rms_hausdorff") <= rms, "{mode}: the curve never rises: {d}");
            undos += u64::from(d["kept"] == false);
            assert_eq!(d["undos"], undos);
            rms = num(d, "rms_hausdorff");
        }
        assert_eq!(v["undos"], undos);
        assert_eq!(num(&v, "rms_hausdorff"), rms);
        assert!(rms < num(&v, "rest_rms_hausdorff"), "{mode}: the smile comes closer: {v}");
        // The first grab is the mouth corner, where the smile moves the skin most.
        assert_eq!(curve[0]["handle"], "upperLip.L.corner", "{mode}");
        let handles = v["pose"]["handles"].as_object().expect("pose.handles");
        assert!(
            !handles.keys().any(|k| k.contains(".R.")),
            "{mode}: a left smile moves no right handle: {v}"
        );
        // The pose is what `fatpad pose` reads, and gives the study's face back.
        pose_gives_back(&dir, &rig, mode, &v["pose"], &face);
    }
    // Text: one line per drag, then the totals and the pose.
    let text = ok(&fatpad(&["study", &rig, "--target", &s(&target), "--drags", "3"]));
    assert_eq!(text.lines().filter(|l| l.starts_with("drag ")).count(), 3, "{text}");
    assert!(text.contains("drags          3 (") && text.contains("pose           {\"handles\""), "{text}");
}

#[test]
fn study_errors_are_one_line() {
    let dir = scratch("errors");
    let rig = s(&bake_default_face(&dir));
    let small = dir.join("small.obj");
    std::fs::write(&small, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").expect("obj");
    let o = fatpad(&["study", &rig, "--target", &s(&small)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("target has 3 vertices") && err.lines().count() == 1, "{err}");
    let o = fatpad(&["study", &rig, "--target", &s(&small), "--drags", "100000"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--drags 100000") && err.lines().count() == 1, "{err}");
    let o = fatpad(&["study", &rig, "--target", &s(&small), "--reach=-0.01"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("reach radius -0.01") && err.lines().count() == 1, "{err}");
    // The bake's cage offset (the study's candidate change) is checked too.
    let face = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../public/face.glb");
    let o = fatpad(&["bake", &s(&face), "--cage-offset", "0", "-o", &s(&dir.join("r.glb"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--cage-offset"), "{o:?}");
}

#[test]
fn the_default_handle_field_gets_a_scripted_person_closer_to_a_smile_than_the_papers() {
    // docs/evaluation.md: the default bake moves a pad by the Green coordinates' vertex
    // term alone (`--field vertex`); the paper's full Green displacement (`--field green`)
    // swells the pad out of the skin on the long cage moves a drag needs, so the person
    // undoes more and ends farther from a one-sided smile after 6 drags. Handles with
    // reach (docs/rig-candidates.md) help the paper's field a little.
    let dir = scratch("field");
    let rig = s(&bake_default_face(&dir));
    let green = dir.join("green.glb");
    let face = repo().join("public/face.glb");
    ok(&fatpad(&["bake", &s(&face), "--field", "green", "-o", &s(&green)]));
    let target = dir.join("smile.obj");
    ok(&fatpad(&["expression", &rig, "--unit", "mouthSmileLeft=1", "-o", &s(&target)]));
    let rms = |rig: &str, reach: &str| {
        let out =
            ok(&fatpad(&["study", rig, "--target", &s(&target), "--drags", "6", "--reach", reach, "--json"]));
        let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
        assert_eq!(v["reach"].as_f64(), reach.parse().ok(), "{v}");
        v["rms_hausdorff"].as_f64().expect("rms")
    };
    let (vertex, paper, broad) = (rms(&rig, "0"), rms(&s(&green), "0"), rms(&s(&green), "0.04"));
    assert!(vertex < 0.9 * paper, "vertex field: {vertex} m, the paper's field {paper} m");
    assert!(broad < 0.98 * paper, "reach 4 cm: {broad} m, the paper's rig {paper} m");
    let bad = fatpad(&["bake", &s(&face), "--field", "normal", "-o", &s(&green)]);
    assert_eq!(bad.status.code(), Some(2));
}
