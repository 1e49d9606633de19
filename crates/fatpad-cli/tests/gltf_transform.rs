//! fatpad's files through the real gltf-transform (npm `@gltf-transform/cli` 4.5.1, installed
//! by `npm ci`), issue 9's "rig survives editors" and "heads published compressed":
//! - `gltf-transform meshopt` of the default face reads as the same surface, rigs with every
//!   handle and no empty pad, and the rig file is plain glTF (no compression left, the Khronos
//!   validator clean) that reads back as a rig; a cut stream is one line, exit 2;
//! - `gltf-transform copy` of the default rig still poses as the original;
//! - `gltf-transform dedup` renumbers the accessors the rig's extras name: `inspect` reports
//!   the mesh and says the rig is stale (what the issue asks where a rig cannot survive).
//!
//! Nothing here is committed: every file is generated.

use std::path::{Path, PathBuf};
use std::process::Command;

use fatpad_gltf::{no_external, read_gltf, MeshSelector};

mod common;
use common::*;

/// `gltf-transform COMMAND IN OUT` (for `meshopt`, the CLI's defaults: quantised attributes,
/// meshopt streams, octahedral normals). `None` when node or the package is missing outside CI.
fn gltf_transform(command: &str, input: &Path, output: &Path) -> Option<()> {
    let cli = repo().join("node_modules/@gltf-transform/cli/bin/cli.js");
    let node = Command::new("node").arg("--version").output().is_ok_and(|o| o.status.success());
    if !(cli.is_file() && node) {
        assert!(std::env::var_os("CI").is_none(), "CI: @gltf-transform/cli (npm ci) and node are required");
        eprintln!(
            "note: @gltf-transform/cli not installed (npm ci): the gltf-transform {command} test did not run"
        );
        return None;
    }
    let o = Command::new("node").arg(&cli).arg(command).arg(input).arg(output).output().expect("node runs");
    assert!(o.status.success(), "gltf-transform {command}: {}", String::from_utf8_lossy(&o.stderr));
    Some(())
}

fn face_glb() -> PathBuf {
    repo().join("public/face.glb")
}

/// The default face through `gltf-transform meshopt` in a scratch folder `name`: the folder,
/// the file's bytes and its JSON; `None` when the client is not installed (outside CI).
fn compressed_face(name: &str) -> Option<(PathBuf, PathBuf, Vec<u8>, serde_json::Value)> {
    let dir = scratch(name);
    let compressed = dir.join("face-meshopt.glb");
    gltf_transform("meshopt", &face_glb(), &compressed)?;
    let bytes = std::fs::read(&compressed).expect("compressed file");
    let doc = glb_chunks(&bytes).0;
    Some((dir, compressed, bytes, doc))
}

#[test]
fn a_meshopt_compressed_face_reads_as_the_same_surface_and_rigs() {
    let Some((dir, compressed, bytes, doc)) = compressed_face("meshopt") else { return };
    assert!(
        doc["extensionsRequired"]
            .as_array()
            .expect("required")
            .iter()
            .any(|e| e == "EXT_meshopt_compression"),
        "the client's output is compressed: {}",
        doc["extensionsRequired"]
    );

    // The same triangles and, through the node's quantisation transform, the same points
    // (within the client's 14-bit quantisation of a 0.92 m box: a step of 0.056 mm, so < 0.1 mm).
    let plain = read_gltf(&std::fs::read(face_glb()).expect("face"), &no_external, MeshSelector::First)
        .expect("face");
    let read = read_gltf(&bytes, &no_external, MeshSelector::First).expect("compressed face reads");
    // The client reorders vertices and triangles for the GPU's cache: compare as sets.
    assert_eq!(read.file_triangles.len(), plain.file_triangles.len());
    assert_eq!(read.file_positions.len(), plain.file_positions.len());
    let node =
        &doc["nodes"].as_array().expect("nodes").iter().find(|n| n["mesh"] == 0).expect("the face's node");
    let scale = node["scale"][0].as_f64().expect("uniform scale");
    let t: Vec<f64> = (0..3).map(|k| node["translation"][k].as_f64().expect("translation")).collect();
    let to_file = |p: &fatpad_core::DVec3| {
        fatpad_core::DVec3::new(p.x * scale + t[0], p.y * scale + t[1], p.z * scale + t[2])
    };
    let decoded: Vec<fatpad_core::DVec3> = read.file_positions.iter().map(to_file).collect();
    // Both ways: every decoded point has an original one within quantisation, and back.
    let farthest = |from: &[fatpad_core::DVec3], to: &[fatpad_core::DVec3]| {
        from.iter()
            .map(|p| to.iter().map(|q| p.distance(*q)).fold(f64::INFINITY, f64::min))
            .fold(0.0, f64::max)
    };
    let worst = farthest(&decoded, &plain.file_positions).max(farthest(&plain.file_positions, &decoded));
    assert!(worst < 1e-4, "decoded positions are the face's within quantisation: worst {worst} m");

    // It rigs: every handle, no empty pad, the fit's residual at quantisation level, and the
    // similarity found is the node's quantisation transform.
    let rig = dir.join("rig.glb");
    let report = rig_report(&compressed, &rig, "meshopt face");
    assert!(report["residual_rms_mm"].as_f64().expect("residual") < 0.05, "{report}");
    let found = report["frame"]["metres_per_unit"].as_f64().expect("scale");
    assert!((found / scale - 1.0).abs() < 1e-3, "scale {found} vs the node's {scale}");

    // The rig file is plain glTF: no compression left, validator clean, reads back as a rig.
    let out = std::fs::read(&rig).expect("rig");
    let out_doc = glb_chunks(&out).0;
    for key in ["extensionsUsed", "extensionsRequired"] {
        let list = out_doc[key].as_array().cloned().unwrap_or_default();
        assert!(!list.iter().any(|e| e.as_str().is_some_and(|n| n.contains("meshopt"))), "{key}: {list:?}");
    }
    assert!(!String::from_utf8_lossy(&out[20..]).contains("meshopt_compression"), "no compressed view left");
    let inspect = inspect_with_valid_cages(&rig, "meshopt face");
    assert_eq!(inspect["rig"]["handles"].as_array().map(Vec::len), Some(61), "{inspect}");
    validate(&rig);
}

#[test]
fn a_truncated_meshopt_stream_is_an_error_naming_the_view() {
    let Some((dir, _, bytes, mut doc)) = compressed_face("meshopt-cut") else { return };
    // Every compressed view claims half its bytes: each stream ends early.
    for v in doc["bufferViews"].as_array_mut().expect("views") {
        if let Some(e) = v.pointer_mut("/extensions/EXT_meshopt_compression") {
            let n = e["byteLength"].as_u64().expect("length");
            e["byteLength"] = (n / 2).into();
        }
    }
    let bin = glb_chunks(&bytes).1;
    let glb = fatpad_gltf::assemble_glb(doc.to_string().as_bytes(), Some(&bin)).expect("glb");
    let cut = dir.join("cut.glb");
    std::fs::write(&cut, &glb).expect("write");
    let o = fatpad(&["rig", &s(&cut), "-o", &s(&dir.join("out.glb"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains("EXT_meshopt_compression: the stream does not decode"), "{err}");
    assert!(!dir.join("out.glb").exists(), "nothing written");
}

#[test]
fn a_rig_through_gltf_transform_copy_poses_as_before_and_dedup_makes_it_stale() {
    let dir = scratch("copy-dedup");
    let rig = repo().join("public/rig.glb");
    let copied = dir.join("copy.glb");
    if gltf_transform("copy", &rig, &copied).is_none() {
        return;
    }
    let inspect = inspect_with_valid_cages(&copied, "gltf-transform copy");
    assert_eq!(inspect["rig"]["handles"].as_array().map(Vec::len), Some(61), "{inspect}");
    // The same pose on both files gives the same face.
    let pose = serde_json::json!({"handles": {"upperLip.L.corner": [0.004, 0.006, 0.0], "brow.R.outer": [0.0, 0.005, 0.001]}});
    let file = dir.join("pose.json");
    std::fs::write(&file, pose.to_string()).expect("pose");
    let (a, b) = (dir.join("a.obj"), dir.join("b.obj"));
    ok(&fatpad(&["pose", &s(&rig), "--pose", &s(&file), "-o", &s(&a)]));
    ok(&fatpad(&["pose", &s(&copied), "--pose", &s(&file), "-o", &s(&b)]));
    assert_eq!(
        std::fs::read(&a).expect("a"),
        std::fs::read(&b).expect("b"),
        "the copy poses byte for byte as the original"
    );

    let deduped = dir.join("dedup.glb");
    gltf_transform("dedup", &rig, &deduped).expect("installed above");
    let o = fatpad(&["inspect", &s(&deduped)]);
    let text = ok(&o);
    assert!(text.contains("triangles"), "the mesh is still reported: {text}");
    assert!(text.contains("the rig is stale: re-rig with `fatpad rig`"), "{text}");
    let o = fatpad(&["pose", &s(&deduped), "--pose", &s(&file), "-o", &s(&dir.join("c.obj"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("stale"), "{}", stderr(&o));
}
