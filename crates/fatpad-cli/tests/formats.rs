//! What fatpad writes from the default face keeps the face (material, names,
//! attribution, expression units), poses leave as baked meshes or morph targets, a
//! pose library exports as morph targets + animations, ARKit weights of a pose are
//! recovered, and a rig that an editor renumbered is reported stale.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::{json, Value};

mod common;
use common::*;

fn json_of(path: &Path) -> Value {
    glb_chunks(&std::fs::read(path).expect("read")).0
}

fn rig() -> PathBuf {
    repo().join("public/rig.glb")
}

/// A pose made as a known mix: its name, the units and weights, the pose file.
type KnownPose = (String, Vec<(String, f64)>, PathBuf);

/// Poses made as known mixes of units: `fatpad expression`, then `fatpad fit`.
fn fitted_poses() -> &'static (PathBuf, Vec<KnownPose>) {
    static POSES: OnceLock<(PathBuf, Vec<KnownPose>)> = OnceLock::new();
    POSES.get_or_init(|| {
        let dir = scratch("poses");
        let mixes = [
            ("smile", vec![("mouthSmileLeft", 0.8), ("mouthSmileRight", 0.8)]),
            ("jaw", vec![("jawOpen", 0.6)]),
            ("brows", vec![("browInnerUp", 0.7), ("mouthSmileLeft", 0.3)]),
        ];
        let mut out = Vec::new();
        for (name, units) in mixes {
            let target = dir.join(format!("{name}.obj"));
            let mut args = vec!["expression".to_string(), s(&rig())];
            for (u, w) in &units {
                args.push("--unit".into());
                args.push(format!("{u}={w}"));
            }
            args.extend(["-o".to_string(), s(&target)]);
            ok(&fatpad(&args.iter().map(String::as_str).collect::<Vec<_>>()));
            let fit: Value = serde_json::from_str(
                ok(&fatpad(&["fit", &s(&rig()), "--target", &s(&target), "--json"])).trim(),
            )
            .expect("json");
            let pose = dir.join(format!("{name}.json"));
            std::fs::write(&pose, fit["pose"].to_string()).expect("write pose");
            out.push((name.to_string(), units.iter().map(|(u, w)| (u.to_string(), *w)).collect(), pose));
        }
        (dir, out)
    })
}

#[test]
fn the_rig_keeps_the_face_material_names_attribution_and_units() {
    let doc = json_of(&rig());
    let face = json_of(&repo().join("public/face.glb"));
    assert_eq!(doc["asset"]["copyright"], face["asset"]["copyright"]);
    assert!(doc["asset"]["copyright"].as_str().is_some_and(|c| c.contains("CC0")));
    assert_eq!(doc["materials"], face["materials"], "the skin material");
    let mesh = &doc["meshes"][0];
    assert_eq!(mesh["name"], "face");
    assert_eq!(doc["nodes"][0]["name"], "face");
    assert_eq!(mesh["primitives"][0]["material"], 0);
    assert_eq!(mesh["extras"]["targetNames"], face["meshes"][0]["extras"]["targetNames"]);
    assert_eq!(mesh["extras"]["targetNames"].as_array().map(Vec::len), Some(52));
    assert_eq!(
        mesh["extras"]["fatpad"]["schema"],
        fatpad_gltf::RIG_SCHEMA_VERTEX_HANDLES,
        "vertex handles: schema 3"
    );
    assert_eq!(mesh["extras"]["fatpad"]["source"], face["meshes"][0]["extras"]["fatpad"]["source"]);
    let attributes = mesh["primitives"][0]["attributes"].as_object().expect("attributes");
    for a in ["POSITION", "NORMAL", "TEXCOORD_0", "_FATPAD_WELDED", "_FATPAD_BASE_VERTEX"] {
        assert!(attributes.contains_key(a), "{a}");
    }
    assert_eq!(doc["buffers"].as_array().map(Vec::len), Some(1));
}

#[test]
fn a_pose_leaves_baked_or_as_a_morph_target_and_fit_reads_its_weights() {
    let (_, poses) = fitted_poses();
    let dir = scratch("pose");
    let (_, _, smile) = &poses[0];
    let baked = dir.join("baked.glb");
    ok(&fatpad(&["pose", &s(&rig()), "--pose", &s(smile), "-o", &s(&baked)]));
    let doc = json_of(&baked);
    let mesh = &doc["meshes"][0];
    assert_eq!(doc["materials"][0]["name"], "skin");
    assert_eq!(mesh["extras"]["targetNames"].as_array().map(Vec::len), Some(52), "units still on top");
    assert!(mesh["extras"].get("fatpad").is_none_or(|f| f.get("schema").is_none()), "not a rig");
    assert!(mesh["primitives"][0]["attributes"].get("_FATPAD_BASE_VERTEX").is_some());
    // It is a face that bakes again (its base-vertex map is the attribute).
    let rebaked = dir.join("rebaked.glb");
    ok(&fatpad(&["bake", &s(&baked), "-o", &s(&rebaked)]));

    let target = dir.join("target.glb");
    ok(&fatpad(&["pose", &s(&rig()), "--pose", &s(smile), "--as-target", "smile", "-o", &s(&target)]));
    let doc = json_of(&target);
    let mesh = &doc["meshes"][0];
    assert_eq!(mesh["extras"]["targetNames"][52], "smile");
    assert_eq!(mesh["weights"][52], 1.0);
    assert_eq!(mesh["weights"][0], 0.0);
    assert_eq!(mesh["extras"]["fatpad"]["schema"], fatpad_gltf::RIG_SCHEMA_VERTEX_HANDLES, "still a rig");
    let inspect: Value =
        serde_json::from_str(ok(&fatpad(&["inspect", &s(&target), "--json"])).trim()).expect("json");
    assert_eq!(inspect["rig"]["handles"].as_array().map(Vec::len), Some(61));

    // Read as a fit target, the file is the face its weights show: the same as the baked one.
    let fit = |t: &Path| -> Value {
        serde_json::from_str(ok(&fatpad(&["fit", &s(&rig()), "--target", &s(t), "--json"])).trim())
            .expect("json")
    };
    let (a, b) = (fit(&baked), fit(&target));
    assert!(a["rest_rms_hausdorff"].as_f64().expect("rms") > 1e-4, "the smile moves the face");
    let same =
        (a["rest_rms_hausdorff"].as_f64().expect("a") - b["rest_rms_hausdorff"].as_f64().expect("b")).abs();
    assert!(same < 1e-7, "mesh.weights applied: {a} vs {b}");
    let h: Value =
        serde_json::from_str(ok(&fatpad(&["hausdorff", &s(&baked), &s(&target), "--json"])).trim())
            .expect("json");
    assert!(h["max"].as_f64().expect("max") < 1e-6, "{h}");

    let bad = fatpad(&["pose", &s(&rig()), "--pose", &s(smile), "--as-target", "jawOpen", "-o", &s(&target)]);
    assert_eq!(bad.status.code(), Some(2), "a target name that is taken");
}

#[test]
fn expression_and_fit_outputs_keep_the_face() {
    let (dir, poses) = fitted_poses();
    let out = dir.join("expression.glb");
    ok(&fatpad(&["expression", &s(&rig()), "--unit", "jawOpen=0.5", "-o", &s(&out)]));
    let fitted = dir.join("fitted.glb");
    ok(&fatpad(&["fit", &s(&rig()), "--target", &s(&dir.join("jaw.obj")), "-o", &s(&fitted)]));
    for file in [&out, &fitted] {
        let doc = json_of(file);
        assert_eq!(doc["materials"][0]["name"], "skin", "{}", file.display());
        assert_eq!(doc["meshes"][0]["name"], "face");
        assert!(doc["asset"]["copyright"].as_str().is_some_and(|c| c.contains("CC0")));
        assert_eq!(doc["meshes"][0]["extras"]["targetNames"].as_array().map(Vec::len), Some(52));
    }
    assert_eq!(poses.len(), 3);
}

#[test]
fn a_pose_library_exports_as_targets_and_animations() {
    let (_, poses) = fitted_poses();
    let dir = scratch("library");
    let lib = dir.join("library.json");
    let glb = dir.join("library.glb");
    let mut args = vec!["library".to_string(), s(&rig())];
    for (name, _, pose) in poses {
        args.push("--pose".into());
        args.push(format!("{name}={}", s(pose)));
    }
    args.extend(["--save-library".into(), s(&lib), "-o".into(), s(&glb)]);
    ok(&fatpad(&args.iter().map(String::as_str).collect::<Vec<_>>()));
    let doc = json_of(&glb);
    let mesh = &doc["meshes"][0];
    let names = mesh["extras"]["targetNames"].as_array().expect("names");
    assert_eq!(names.len(), 55);
    assert_eq!(names[52..], [json!("smile"), json!("jaw"), json!("brows")]);
    let anims = doc["animations"].as_array().expect("animations");
    assert_eq!(
        anims.iter().map(|a| a["name"].clone()).collect::<Vec<_>>(),
        [json!("smile"), json!("jaw"), json!("brows")]
    );
    assert_eq!(anims[1]["channels"][0]["target"]["path"], "weights");
    assert_eq!(doc["materials"][0]["name"], "skin");
    // Expressions are sparse: the library is far smaller than 3 dense targets more.
    let rig_len = std::fs::read(rig()).expect("rig").len();
    let lib_len = std::fs::read(&glb).expect("glb").len();
    assert!(lib_len < rig_len + 3 * 3311 * 12, "{lib_len} vs {rig_len}");
    // The library rides along, and the file is still a rig.
    let saved = std::fs::read_to_string(&lib).expect("library");
    assert_eq!(mesh["extras"]["fatpadLibrary"], serde_json::from_str::<Value>(&saved).expect("json"));
    let inspect: Value =
        serde_json::from_str(ok(&fatpad(&["inspect", &s(&glb), "--json"])).trim()).expect("json");
    assert_eq!(inspect["rig"]["handles"].as_array().map(Vec::len), Some(61));
    // The saved library exports the same file.
    let again = dir.join("again.glb");
    ok(&fatpad(&["library", &s(&rig()), "--library", &s(&lib), "-o", &s(&again)]));
    assert_eq!(std::fs::read(&again).expect("again"), std::fs::read(&glb).expect("glb"));
    // A corrupted library: one line, exit 2.
    std::fs::write(&lib, &saved[..saved.len() / 2]).expect("write");
    let bad = fatpad(&["library", &s(&rig()), "--library", &s(&lib), "-o", &s(&again)]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("not valid JSON"));
}

#[test]
fn arkit_weights_of_known_mixes_are_recovered() {
    let (_, poses) = fitted_poses();
    for (name, truth, pose) in poses {
        let v: Value =
            serde_json::from_str(ok(&fatpad(&["arkit", &s(&rig()), "--pose", &s(pose), "--json"])).trim())
                .expect("json");
        let weights = v["weights"].as_object().expect("weights");
        assert_eq!(weights.len(), 52);
        for (unit, w) in weights {
            let expected = truth.iter().find(|(u, _)| u == unit).map_or(0.0, |t| t.1);
            let got = w.as_f64().expect("weight");
            assert!((got - expected).abs() <= 0.1, "{name}: {unit} = {got}, truth {expected} ({v})");
        }
        assert!(v["residual_rms_mm"].as_f64().expect("mm") < v["pose_rms_mm"].as_f64().expect("mm"));
    }
    let text = ok(&fatpad(&["arkit", &s(&rig()), "--pose", &s(&poses[1].2)]));
    assert!(text.lines().any(|l| l.starts_with("jawOpen 0.")), "{text}");
    assert!(text.lines().last().is_some_and(|l| l.starts_with("residual rms ")), "{text}");
}

#[test]
fn a_rig_renumbered_by_an_editor_is_reported_stale_and_its_face_still_bakes() {
    let dir = scratch("stale");
    let (mut doc, bin) = glb_chunks(&std::fs::read(rig()).expect("rig"));
    // What an editor does: the accessors in another order, references in the glTF
    // itself followed, indices in extras not.
    let n = doc["accessors"].as_array().expect("accessors").len();
    let map = |i: u64| n as u64 - 1 - i;
    doc["accessors"].as_array_mut().expect("accessors").reverse();
    for prim in doc["meshes"][0]["primitives"].as_array_mut().expect("prims") {
        for (_, v) in prim["attributes"].as_object_mut().expect("attributes") {
            *v = json!(map(v.as_u64().expect("index")));
        }
        prim["indices"] = json!(map(prim["indices"].as_u64().expect("index")));
        for t in prim["targets"].as_array_mut().expect("targets") {
            t["POSITION"] = json!(map(t["POSITION"].as_u64().expect("index")));
        }
    }
    let declared = doc["buffers"][0]["byteLength"].as_u64().expect("len") as usize;
    let renumbered = dir.join("renumbered.glb");
    std::fs::write(
        &renumbered,
        fatpad_gltf::assemble_glb(doc.to_string().as_bytes(), Some(&bin[..declared])).expect("glb"),
    )
    .expect("write");
    let o = fatpad(&["inspect", &s(&renumbered)]);
    let text = ok(&o);
    assert!(text.contains("the rig is stale: re-rig with `fatpad rig`"), "{text}");
    assert!(text.contains("vertices    "), "the mesh is still reported: {text}");
    let posed = fatpad(&[
        "pose",
        &s(&renumbered),
        "--pose",
        &s(&fitted_poses().1[0].2),
        "-o",
        &s(&dir.join("p.glb")),
    ]);
    assert_eq!(posed.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&posed.stderr).contains("stale"));

    // Extras dropped (Blender's default export): the base-vertex attribute still bakes,
    // to the very rig of the committed face.
    let mut plain = doc.clone();
    plain["meshes"][0].as_object_mut().expect("mesh").remove("extras");
    let blender = dir.join("no-extras.glb");
    std::fs::write(
        &blender,
        fatpad_gltf::assemble_glb(plain.to_string().as_bytes(), Some(&bin[..declared])).expect("glb"),
    )
    .expect("write");
    let text = ok(&fatpad(&["inspect", &s(&blender)]));
    assert!(text.contains("the rig is stale") && text.contains("dropped the extras"), "{text}");
    let rebaked = dir.join("rebaked.glb");
    ok(&fatpad(&["bake", &s(&blender), "-o", &s(&rebaked)]));
    let a = json_of(&rebaked)["meshes"][0]["extras"]["fatpad"].clone();
    let b = json_of(&rig())["meshes"][0]["extras"]["fatpad"].clone();
    assert_eq!(a["fingerprint"], b["fingerprint"], "the same rig, bit for bit");
}
