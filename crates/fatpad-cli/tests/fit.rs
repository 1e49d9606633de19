//! `fatpad expression` and `fatpad fit` on the default face (the committed
//! `public/face.glb`, which stores the 52 expression units as morph targets).

mod common;
use common::*;

#[test]
fn a_smile_is_fitted_in_both_modes_and_fat_pad_improves_on_the_rest_face() {
    let dir = scratch("smile");
    let rig = s(&bake_default_face(&dir));
    let target = dir.join("smile.obj");
    ok(&fatpad(&["expression", &rig, "--unit", "mouthSmileLeft=1", "-o", &s(&target)]));
    let obj = std::fs::read_to_string(&target).expect("obj");
    assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 3311, "the rig face's file vertices");
    for mode in ["fatpad", "gc"] {
        let fitted = dir.join(format!("{mode}.glb"));
        let out =
            ok(&fatpad(&["fit", &rig, "--target", &s(&target), "--mode", mode, "--json", "-o", &s(&fitted)]));
        let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
        assert_eq!(v["mode"], mode);
        let num = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
        for k in ["rms_hausdorff", "max_hausdorff", "vertex_rms", "seconds"] {
            assert!(num(k).is_finite() && num(k) >= 0.0, "{k}");
        }
        assert!(num("rms_hausdorff") < num("rest_rms_hausdorff"), "{mode}: {v}");
        assert!(num("vertex_rms") < num("rest_vertex_rms"), "{mode}: {v}");
        let handles = v["pose"]["handles"].as_object().expect("pose.handles");
        assert!(handles.contains_key("upperLip.L.corner"), "{mode}: {v}");
        // The far side of the face stays put: no right-brow handle moves for a left smile.
        assert!(!handles.keys().any(|k| k.starts_with("brow.R")), "{mode}: {v}");
        // The pose is what `fatpad pose` reads and gives the fitted face back.
        pose_gives_back(&dir, &rig, mode, &v["pose"], &fitted);
    }
}

#[test]
fn expression_and_fit_errors_are_one_line() {
    let dir = scratch("errors");
    let rig = s(&bake_default_face(&dir));
    let o = fatpad(&["expression", &rig, "--unit", "mouthSmile=1", "-o", &s(&dir.join("x.obj"))]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("mouthSmile") && err.contains("browDownLeft") && err.lines().count() == 1, "{err}");
    // A target of another size.
    let small = dir.join("small.obj");
    std::fs::write(&small, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").expect("obj");
    let o = fatpad(&["fit", &rig, "--target", &s(&small), "--mode", "fatpad"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("target has 3 vertices, the rig's face has 3311"), "{err}");
}
