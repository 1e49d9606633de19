//! The `fatpad` command against hostile input (issue 12): files outside the
//! model's folder, devices and FIFOs, small files that ask for gigabytes, extreme
//! coordinates, non-finite results, and the error line as a contract.

use std::process::{Command, Output, Stdio};

mod common;
use common::*;

/// Exit 2, exactly one line on stderr, `fatpad: error: …`, no raw control
/// character; returns the line.
fn refused(o: &Output) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "exactly one stderr line, got: {err:?}");
    assert!(err.ends_with('\n') && err.starts_with("fatpad: error: "), "{err:?}");
    assert!(!err.trim_end().chars().any(char::is_control), "control characters reach the terminal: {err:?}");
    assert!(!err.contains("panicked"), "{err}");
    err.trim_end().to_string()
}

/// A 3×3 grid at `scale`, as OBJ text.
fn grid(scale: f64) -> String {
    let mut t = String::new();
    for j in 0..3 {
        for i in 0..3 {
            t += &format!("v {:e} {:e} 0\n", i as f64 * scale, j as f64 * scale);
        }
    }
    t + "f 1 2 5\nf 1 5 4\nf 2 3 6\nf 2 6 5\nf 4 5 8\nf 4 8 7\nf 5 6 9\nf 5 9 8\n"
}

/// A .gltf whose single triangle's buffer is `uri` (12 floats = 36 bytes).
fn gltf_with_uri(uri: &str) -> String {
    serde_json::json!({
        "asset": {"version": "2.0"},
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "buffers": [{"byteLength": 36, "uri": uri}],
    })
    .to_string()
}

#[test]
fn convert_does_not_read_files_outside_the_model_folder() {
    let root = scratch("outside");
    let dir = root.join("model");
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(root.join("secret.bin"), [0x41u8; 64]).expect("secret");
    let out = dir.join("out.obj");
    let absolute = s(&root.join("secret.bin"));
    for uri in [
        "../secret.bin",
        "%2e%2e/secret.bin",
        "%2E%2E%2Fsecret.bin",
        absolute.as_str(),
        "/dev/zero",
        "/dev/urandom",
    ] {
        std::fs::write(dir.join("evil.gltf"), gltf_with_uri(uri)).expect("gltf");
        let err = refused(&fatpad(&["convert", &s(&dir.join("evil.gltf")), &s(&out)]));
        assert!(err.contains("buffer 0") && err.contains("model's folder"), "{uri}: {err}");
        assert!(!out.exists(), "{uri}: nothing may be written");
    }
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(root.join("secret.bin"), dir.join("link.bin")).expect("symlink");
        std::fs::write(dir.join("evil.gltf"), gltf_with_uri("link.bin")).expect("gltf");
        let err = refused(&fatpad(&["convert", &s(&dir.join("evil.gltf")), &s(&out)]));
        assert!(err.contains("outside the model's folder"), "{err}");
        // A FIFO: refused at once, not read for ever.
        assert!(Command::new("mkfifo").arg(dir.join("pipe.bin")).status().expect("mkfifo").success());
        std::fs::write(dir.join("evil.gltf"), gltf_with_uri("pipe.bin")).expect("gltf");
        let err = refused(&fatpad(&["convert", &s(&dir.join("evil.gltf")), &s(&out)]));
        assert!(err.contains("not a regular file (a FIFO)"), "{err}");
        let err = refused(&fatpad(&["inspect", &s(&dir.join("pipe.bin"))]));
        assert!(err.contains("not a regular file"), "{err}");
    }
    let err = refused(&fatpad(&["inspect", "/dev/zero"]));
    assert!(err.contains("not a regular file"), "{err}");
}

/// A .glb of `primitives` primitives sharing one zero-filled accessor of `count`
/// vertices (no buffer view): a few KB that once took gigabytes.
fn zero_filled_glb(primitives: usize, count: u64) -> Vec<u8> {
    let prims: Vec<_> = (0..primitives).map(|_| serde_json::json!({"attributes": {"POSITION": 0}})).collect();
    let doc = serde_json::json!({
        "asset": {"version": "2.0"},
        "meshes": [{"primitives": prims}],
        "accessors": [{"componentType": 5126, "count": count, "type": "VEC3"}],
    });
    fatpad_gltf::assemble_glb(doc.to_string().as_bytes(), None).expect("glb")
}

#[test]
fn small_files_that_ask_for_gigabytes_are_refused_quickly() {
    let dir = scratch("budget");
    for primitives in [1, 16, 255] {
        let path = dir.join(format!("z{primitives}.glb"));
        std::fs::write(&path, zero_filled_glb(primitives, 1 << 24)).expect("glb");
        assert!(std::fs::metadata(&path).expect("size").len() < 20_000);
        let err = refused(&fatpad(&["inspect", &s(&path)]));
        assert!(err.contains("decode budget"), "{err}");
    }
    // The explicit flag lifts the budget (then the all-zero mesh is refused for what it is).
    let path = dir.join("z1.glb");
    let err = refused(&fatpad(&["--decode-budget", "2048", "inspect", &s(&path)]));
    assert!(!err.contains("decode budget"), "{err}");
}

#[test]
fn extreme_coordinates_give_an_error_not_a_hang_or_garbage() {
    let dir = scratch("extreme");
    for scale in [1e78, 1e200, 1e-100, 1e80] {
        let mesh = dir.join("grid.obj");
        std::fs::write(&mesh, grid(scale)).expect("obj");
        let err = refused(&fatpad(&["geodesic", &s(&mesh), "--source", "4"]));
        assert!(err.contains("model units"), "{scale}: {err}");
        refused(&fatpad(&["hausdorff", &s(&mesh), &s(&mesh)]));
    }
    // green: a cage at 1e300, or points at 1e300.
    let cage = dir.join("cage.obj");
    let huge: String = CUBE_OBJ
        .lines()
        .map(|l| {
            if let Some(r) = l.strip_prefix("v ") {
                let v: Vec<String> =
                    r.split(' ').map(|c| format!("{:e}", c.parse::<f64>().expect("n") * 1e300)).collect();
                format!("v {}\n", v.join(" "))
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    std::fs::write(&cage, huge).expect("cage");
    let points = dir.join("points.txt");
    std::fs::write(&points, "0.5 0.5 0.5\n").expect("points");
    refused(&fatpad(&["green", &s(&cage), &s(&points)]));
    std::fs::write(&cage, CUBE_OBJ).expect("cage");
    std::fs::write(&points, "1e300 0.5 0.5\n").expect("points");
    let err = refused(&fatpad(&["green", &s(&cage), &s(&points)]));
    assert!(err.contains("supported range"), "{err}");
    // In range, everything printed is a finite number.
    std::fs::write(&points, "0.5 0.5 0.5\n3 4 5\n").expect("points");
    let o = fatpad(&["green", &s(&cage), &s(&points)]);
    assert!(o.status.success(), "{}", stderr(&o));
    for v in String::from_utf8_lossy(&o.stdout).split_whitespace() {
        assert!(v.parse::<f64>().expect("a number").is_finite(), "{v}");
    }
}

#[test]
fn pose_never_writes_non_finite_numbers_and_messages_are_one_clean_line() {
    let dir = scratch("pose");
    let rig = bake_default_face(&dir);
    let out = dir.join("posed.obj");
    let pose = dir.join("pose.json");
    std::fs::write(&pose, r#"{"handles": {"brow.L.outer": [1e308, 1e308, 1e308]}}"#).expect("pose");
    let err = refused(&fatpad(&["pose", &s(&rig), "--pose", &s(&pose), "-o", &s(&out)]));
    assert!(err.contains("brow.L.outer") && err.contains("supported range"), "{err}");
    assert!(!out.exists(), "nothing written");
    // Control characters from the file are escaped, a 1 MB name is cut.
    let name = format!("\u{1b}[31mred\u{7}{}", "x".repeat(1 << 20));
    std::fs::write(&pose, serde_json::json!({"handles": {name: [0.0, 0.001, 0.0]}}).to_string())
        .expect("pose");
    let err = refused(&fatpad(&["pose", &s(&rig), "--pose", &s(&pose), "-o", &s(&out)]));
    assert!(err.contains("\\u{1b}[31mred\\u{7}"), "{err}");
    assert!(err.len() < 1500 && err.contains('…'), "{} bytes", err.len());
    // A .gltf rig with an external .bin reads like the .glb (issue 12).
    let (face, rig_data) = fatpad_gltf::load_rig(&rig).expect("rig");
    let _ = (face, rig_data);
}

#[test]
fn causes_are_not_repeated_and_usage_errors_name_the_argument() {
    let dir = scratch("messages");
    let bad = dir.join("bad.gltf");
    std::fs::write(&bad, "{1: 2}").expect("gltf");
    let err = refused(&fatpad(&["inspect", &s(&bad)]));
    let cause = "key must be a string at line 1 column 2";
    assert_eq!(err.matches(cause).count(), 1, "{err}");
    let err = refused(&fatpad(&["geodesic", &s(&bad)]));
    assert!(err.contains("--source"), "the missing argument is named: {err}");
    let err = refused(&fatpad(&["pose"]));
    assert!(err.contains("<RIG>") && err.contains("--pose") && err.contains("--output"), "{err}");
    let err = refused(&fatpad(&["frobnicate"]));
    assert!(err.contains("frobnicate"), "{err}");
}

#[cfg(target_os = "linux")]
#[test]
fn help_into_a_full_device_exits_2() {
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
    let o = Command::new(env!("CARGO_BIN_EXE_fatpad"))
        .arg("--help")
        .stdout(Stdio::from(full))
        .stderr(Stdio::piped())
        .output()
        .expect("runs");
    let err = refused(&o);
    assert!(err.contains("help"), "{err}");
    // And ordinary output into a full device too.
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
    let dir = scratch("full");
    std::fs::write(dir.join("cube.obj"), CUBE_OBJ).expect("obj");
    let o = Command::new(env!("CARGO_BIN_EXE_fatpad"))
        .args(["inspect", &s(&dir.join("cube.obj"))])
        .stdout(Stdio::from(full))
        .stderr(Stdio::piped())
        .output()
        .expect("runs");
    refused(&o);
}

#[test]
fn bake_refuses_a_wrong_extension_and_prints_one_line_when_writing_fails() {
    let dir = scratch("bake");
    let face = s(&repo().join("public/face.glb"));
    let err = refused(&fatpad(&["bake", &face, "-o", &s(&dir.join("rig.obj"))]));
    assert!(err.contains(".glb"), "{err}");
    assert!(!dir.join("rig.obj").exists());
    let err = refused(&fatpad(&["bake", &face, "-o", &s(&dir.join("no/such/folder/rig.glb"))]));
    assert!(err.contains("cannot write"), "{err}");
}

#[test]
fn a_gltf_rig_with_an_external_bin_works_in_every_command() {
    let dir = scratch("external-rig");
    let rig = bake_default_face(&dir);
    // Rewrite the .glb as .gltf + .bin beside it (same JSON, buffer 0 external).
    let bytes = std::fs::read(&rig).expect("rig");
    let json_len = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
    let mut doc: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).expect("json");
    let bin_start = 20 + json_len + 8;
    std::fs::write(dir.join("rig data.bin"), &bytes[bin_start..]).expect("bin");
    doc["buffers"][0]["uri"] = serde_json::json!("rig%20data.bin");
    let gltf = dir.join("rig.gltf");
    std::fs::write(&gltf, doc.to_string()).expect("gltf");
    let pose = dir.join("pose.json");
    std::fs::write(&pose, r#"{"handles": {"brow.L.outer": [0, 0.005, 0]}}"#).expect("pose");
    for args in [
        vec!["inspect".to_string(), s(&gltf)],
        vec!["pose".into(), s(&gltf), "--pose".into(), s(&pose), "-o".into(), s(&dir.join("p.obj"))],
        vec![
            "expression".into(),
            s(&gltf),
            "--unit".into(),
            "mouthSmileLeft=1".into(),
            "-o".into(),
            s(&dir.join("e.obj")),
        ],
    ] {
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = fatpad(&argv);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn a_template_with_left_and_right_swapped_is_refused() {
    let dir = scratch("swapped");
    let text = std::fs::read_to_string(repo().join("public/templates/hm08/fatpads.json")).expect("template");
    let mut t: serde_json::Value = serde_json::from_str(&text).expect("json");
    // Swap the vertex sets (and handle vertices) of every L pad with its R mirror:
    // names, sides and twins stay consistent, only the geometry says it is wrong.
    let pads = t["pads"].as_array().expect("pads").clone();
    for (i, pad) in pads.iter().enumerate() {
        let name = pad["name"].as_str().expect("name");
        if pad["side"] == "M" {
            continue;
        }
        let twin =
            pads.iter().find(|p| p["name"] == fatpad_rig::template::mirror_name(name)).expect("mirror pad");
        t["pads"][i]["vertices"] = twin["vertices"].clone();
        t["pads"][i]["movableBorder"] = twin["movableBorder"].clone();
        for (k, h) in pad["handles"].as_array().expect("handles").iter().enumerate() {
            let th = twin["handles"]
                .as_array()
                .expect("handles")
                .iter()
                .find(|x| x["name"] == h["twin"])
                .expect("twin");
            t["pads"][i]["handles"][k]["vertex"] = th["vertex"].clone();
        }
    }
    let swapped = dir.join("swapped.json");
    std::fs::write(&swapped, t.to_string()).expect("template");
    let face = s(&repo().join("public/face.glb"));
    let err = refused(&fatpad(&["bake", &face, "--template", &s(&swapped), "-o", &s(&dir.join("rig.glb"))]));
    assert!(err.contains("wrong half") && err.contains("swapped"), "{err}");
    // A side label that contradicts the name.
    let mut t: serde_json::Value = serde_json::from_str(&text).expect("json");
    let i = t["pads"].as_array().expect("pads").iter().position(|p| p["side"] == "L").expect("an L pad");
    t["pads"][i]["side"] = serde_json::json!("R");
    std::fs::write(&swapped, t.to_string()).expect("template");
    let err = refused(&fatpad(&["bake", &face, "--template", &s(&swapped), "-o", &s(&dir.join("rig.glb"))]));
    assert!(err.contains("its name says side L"), "{err}");
}
