//! Helpers every integration test of the `fatpad` command shares: run it, read what it
//! printed, the repository root, a fresh scratch folder, the default face baked.
//!
//! Each test file compiles this module on its own and uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `fatpad` binary built for these tests.
pub fn fatpad(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fatpad")).args(args).output().expect("fatpad runs")
}

/// Its stdout, after asserting that it succeeded (its stderr in the failure message).
pub fn ok(o: &Output) -> String {
    assert!(o.status.success(), "fatpad failed: {}", String::from_utf8_lossy(&o.stderr));
    stdout(o)
}

/// What it printed on stdout.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// What it printed on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The repository's root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A path as an argument.
pub fn s(p: &Path) -> String {
    p.display().to_string()
}

/// An empty folder of its own for one test (named by the test file, the process and `name`).
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "fatpad-{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The committed default face (`public/face.glb`) baked with the bundled template into
/// `dir/rig.glb`.
pub fn bake_default_face(dir: &Path) -> PathBuf {
    let rig = dir.join("rig.glb");
    ok(&fatpad(&["bake", &s(&repo().join("public/face.glb")), "-o", &s(&rig)]));
    rig
}

/// A unit cube as OBJ text, twelve outward-facing triangles.
pub const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 3 4 8\nf 3 8 7\nf 2 3 7\nf 2 7 6\nf 1 5 8\nf 1 8 4\n";

/// The unpacked anny wheel (`$FATPAD_ANNY_DIR`, else `target/anny-0.6.2`;
/// `scripts/face/fetch-anny.sh`).
pub fn anny_dir() -> PathBuf {
    std::env::var_os("FATPAD_ANNY_DIR").map(PathBuf::from).unwrap_or_else(|| repo().join("target/anny-0.6.2"))
}

/// `fatpad inspect RIG --json` of a rig file, after checking what a user checks of its
/// cages: closed, manifold, outward, every handle present, no skin crossing them.
pub fn inspect_with_valid_cages(rig: &Path, name: &str) -> serde_json::Value {
    let inspect: serde_json::Value =
        serde_json::from_str(ok(&fatpad(&["inspect", &s(rig), "--json"])).trim()).expect("JSON");
    for c in inspect["rig"]["cages"].as_array().expect("cages") {
        for key in ["closed", "manifold", "outward", "handles_present"] {
            assert_eq!(c[key], true, "{name}: {key}: {c}");
        }
        assert_eq!(c["skin_crossings"], 0, "{name}: {c}");
    }
    inspect
}

/// `fatpad pose RIG --pose POSE --mode MODE` of a pose a command printed (`pose` of its
/// JSON) gives `expected` back: both written as f32 glTF, so equal to f32 rounding of
/// ~1 m coordinates.
pub fn pose_gives_back(dir: &Path, rig: &str, mode: &str, pose: &serde_json::Value, expected: &Path) {
    let file = dir.join(format!("{mode}.json"));
    std::fs::write(&file, pose.to_string()).expect("pose");
    let posed = dir.join(format!("{mode}-posed.glb"));
    ok(&fatpad(&["pose", rig, "--pose", &s(&file), "--mode", mode, "-o", &s(&posed)]));
    let h: serde_json::Value =
        serde_json::from_str(ok(&fatpad(&["hausdorff", &s(&posed), &s(expected), "--json"])).trim())
            .expect("JSON");
    assert!(h["max"].as_f64().expect("max") < 1e-6, "{mode}: {h}");
}

/// `fatpad rig INPUT -o OUTPUT --json`'s report, after checking what every rigged head
/// must have: all 61 handles, no empty pad.
pub fn rig_report(input: &Path, output: &Path, name: &str) -> serde_json::Value {
    let report: serde_json::Value =
        serde_json::from_str(ok(&fatpad(&["rig", &s(input), "-o", &s(output), "--json"])).trim())
            .expect("JSON report");
    assert_eq!(report["handles"].as_array().map(Vec::len), Some(61), "{name}: {report}");
    assert_eq!(report["empty_pads"].as_array().map(Vec::len), Some(0), "{name}: {report}");
    report
}

/// The JSON chunk and the BIN chunk's data (empty when there is none) of a `.glb`.
pub fn glb_chunks(glb: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let u32_at = |o: usize| u32::from_le_bytes(glb[o..o + 4].try_into().expect("4 bytes")) as usize;
    let json_len = u32_at(12);
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).expect("JSON chunk");
    let at = 20 + json_len;
    let bin = if glb.len() > at + 8 { glb[at + 8..at + 8 + u32_at(at)].to_vec() } else { Vec::new() };
    (doc, bin)
}

/// The Khronos validator (`scripts/face/validate-gltf.mjs`, npm `gltf-validator`) on a
/// file: no error, no warning. Without node or the package (`npm ci` not run) the check
/// is skipped with a note, except under `CI` (scripts/test installs them first).
pub fn validate(file: &Path) {
    let script = repo().join("scripts/face/validate-gltf.mjs");
    let installed = repo().join("node_modules/gltf-validator").is_dir();
    let node = Command::new("node").arg("--version").output().is_ok_and(|o| o.status.success());
    if !(installed && node) {
        assert!(std::env::var_os("CI").is_none(), "CI: the Khronos validator (npm ci) and node are required");
        eprintln!("note: gltf-validator not installed (npm ci): {} not validated", file.display());
        return;
    }
    let o = Command::new("node").arg(&script).arg(file).current_dir(repo()).output().expect("node runs");
    let printed = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    eprintln!("{printed}");
    assert!(o.status.success(), "the validator reports errors or warnings: {printed}");
}
