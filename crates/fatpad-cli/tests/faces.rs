//! The rig on real faces: the default face and faces of the same topology made
//! with MakeHuman identity targets, baked with the bundled template, posed.
//!
//! The default-face tests use the committed `public/face.glb`. The identity-target
//! tests need the pinned anny package (`scripts/face/fetch-anny.sh`, which
//! `scripts/test` runs); they are `#[ignore]`d in a plain `cargo test` and run by
//! `scripts/test` with `--ignored`.

use std::path::Path;

mod common;
use common::*;

/// Bakes a face and checks what `inspect` says of its rig: every cage closed,
/// 2-manifold, outward, with every handle, and not crossing the skin.
fn bake_and_check(face: &Path, dir: &Path) -> serde_json::Value {
    let rig = dir.join("rig.glb");
    ok(&fatpad(&["bake", &face.display().to_string(), "-o", &rig.display().to_string()]));
    let report: serde_json::Value =
        serde_json::from_str(ok(&fatpad(&["inspect", &rig.display().to_string(), "--json"])).trim())
            .expect("JSON");
    let r = &report["rig"];
    assert_eq!(r["pads"], 30, "{r}");
    assert_eq!(r["handles"].as_array().map(Vec::len), Some(61), "{r}");
    let cages = r["cages"].as_array().expect("cages");
    assert_eq!(cages.len(), 2);
    for c in cages {
        for key in ["closed", "manifold", "outward", "handles_present"] {
            assert_eq!(c[key], true, "{key}: {c}");
        }
        assert_eq!(c["skin_crossings"], 0, "{c}");
    }
    report
}

#[test]
fn the_default_face_bakes_and_poses() {
    let dir = scratch("default");
    let face = repo().join("public/face.glb");
    bake_and_check(&face, &dir);
    let rig = dir.join("rig.glb").display().to_string();
    let pose = dir.join("pose.json");
    std::fs::write(&pose, r#"{"handles": {"upperLip.L.corner": [0.004, 0.006, 0.0]}}"#).expect("pose");
    let rest = dir.join("rest.json");
    std::fs::write(&rest, r#"{"handles": {}}"#).expect("pose");
    for mode in ["fatpad", "gc"] {
        let out = dir.join(format!("{mode}.obj")).display().to_string();
        ok(&fatpad(&["pose", &rig, "--pose", &pose.display().to_string(), "-o", &out, "--mode", mode]));
        let rest_out = dir.join(format!("{mode}-rest.obj")).display().to_string();
        ok(&fatpad(&["pose", &rig, "--pose", &rest.display().to_string(), "-o", &rest_out, "--mode", mode]));
        let h: serde_json::Value =
            serde_json::from_str(ok(&fatpad(&["hausdorff", &out, &rest_out, "--json"])).trim())
                .expect("JSON");
        let max = h["max"].as_f64().expect("max");
        assert!(max > 1e-4 && max < 0.02, "{mode}: the pose moves the face by {max} m");
    }
    // The file vertex order is the rig file's: one `v` line per render vertex.
    let obj = std::fs::read_to_string(dir.join("fatpad.obj")).expect("obj");
    assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 3311);
}

#[test]
fn pose_errors_are_one_line() {
    let dir = scratch("errors");
    let face = repo().join("public/face.glb");
    let rig = dir.join("rig.glb");
    ok(&fatpad(&["bake", &face.display().to_string(), "-o", &rig.display().to_string()]));
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"handles": {"noSuchHandle": [0, 0, 0]}}"#).expect("pose");
    // The rig with an unknown handle, and a plain glTF without a rig.
    for (input, says) in [(&rig, "noSuchHandle"), (&face, "rig")] {
        let o = fatpad(&[
            "pose",
            &input.display().to_string(),
            "--pose",
            &bad.display().to_string(),
            "-o",
            "/tmp/x.obj",
        ]);
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{err}");
    }
}

#[test]
#[ignore = "needs the anny package: scripts/face/fetch-anny.sh (scripts/test runs it)"]
fn faces_made_with_identity_targets_bake_with_the_same_template() {
    for (name, targets) in [
        (
            "african-old-wide-nose",
            ["macrodetails/african-male-old.target.gz=1", "nose/nose-flaring-incr.target.gz=1"],
        ),
        (
            "asian-young-chin",
            ["macrodetails/asian-female-young.target.gz=1", "chin/chin-prognathism-incr.target.gz=1"],
        ),
        (
            "caucasian-child-round",
            ["macrodetails/caucasian-male-child.target.gz=1", "head/head-fat-incr.target.gz=1"],
        ),
    ] {
        let dir = scratch(name);
        let face = dir.join("face.glb");
        let mut args = vec!["face".to_string()];
        for t in targets {
            args.push("--target".into());
            args.push(t.into());
        }
        args.push("-o".into());
        args.push(face.display().to_string());
        ok(&fatpad(&args.iter().map(String::as_str).collect::<Vec<_>>()));
        bake_and_check(&face, &dir);
    }
}

#[test]
fn the_committed_default_rig_is_the_bake_of_the_committed_face() {
    // public/rig.glb is what the editor opens; it must not drift from the code that
    // bakes it (regenerate with scripts/rig/regenerate.sh).
    let dir = scratch("committed");
    let rig = dir.join("rig.glb");
    let face = repo().join("public/face.glb");
    ok(&fatpad(&["bake", &face.display().to_string(), "-o", &rig.display().to_string()]));
    let fresh = std::fs::read(&rig).expect("baked rig");
    let committed = std::fs::read(repo().join("public/rig.glb")).expect("public/rig.glb");
    assert!(fresh == committed, "public/rig.glb is stale: run scripts/rig/regenerate.sh");
}

#[test]
fn the_papers_falloff_bakes_other_weights_on_the_same_pads() {
    let dir = scratch("falloff");
    let face = repo().join("public/face.glb");
    let quadratic = dir.join("quadratic.glb");
    ok(&fatpad(&[
        "bake",
        &face.display().to_string(),
        "--falloff",
        "quadratic",
        "-o",
        &quadratic.display().to_string(),
    ]));
    let report: serde_json::Value =
        serde_json::from_str(&ok(&fatpad(&["inspect", &quadratic.display().to_string(), "--json"])))
            .expect("json");
    let committed = repo().join("public/rig.glb");
    let default: serde_json::Value =
        serde_json::from_str(&ok(&fatpad(&["inspect", &committed.display().to_string(), "--json"])))
            .expect("json");
    assert_eq!(report["rig"]["pads"], 30);
    assert_eq!(report["rig"]["pads"], default["rig"]["pads"], "same pads");
    assert_eq!(report["rig"]["cages"], default["rig"]["cages"], "the same cages");
    assert_ne!(
        std::fs::read(&quadratic).expect("rig"),
        std::fs::read(&committed).expect("rig"),
        "other weights"
    );
    let bad = fatpad(&[
        "bake",
        &face.display().to_string(),
        "--falloff",
        "cubic",
        "-o",
        &quadratic.display().to_string(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
}
