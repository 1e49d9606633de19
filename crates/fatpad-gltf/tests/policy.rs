//! The resource policy on real files: external buffers stay inside the model's
//! folder and are regular files; small files cannot allocate gigabytes; extreme
//! coordinates are refused at import.

mod common;

use std::path::Path;

use common::{split_cube, temp_dir, Doc};
use fatpad_core::MeshError;
use fatpad_gltf::{
    no_external, read_gltf, read_obj, write_gltf_external, ImportError, MeshSelector, ResourceError,
};
use serde_json::json;

/// A `.gltf` of the split cube whose buffer is `uri`, written to `dir/cube.gltf`.
fn cube_with_uri(dir: &Path, uri: &str) -> std::path::PathBuf {
    let (json, bin) = write_gltf_external(&split_cube(), "cube.bin").expect("gltf");
    let mut doc: serde_json::Value = serde_json::from_str(&json).expect("json");
    doc["buffers"][0]["uri"] = json!(uri);
    doc["buffers"][0]["byteLength"] = json!(bin.len().min(64));
    let path = dir.join("cube.gltf");
    std::fs::write(&path, doc.to_string()).expect("write");
    path
}

fn resource_error(path: &Path) -> ResourceError {
    match fatpad_gltf::load_mesh(path) {
        Err(ImportError::Resource { buffer: 0, source }) => source,
        other => panic!("expected a refused buffer, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn buffers_outside_the_model_folder_are_not_read() {
    let root = temp_dir("policy-outside");
    let dir = root.join("model");
    std::fs::create_dir_all(&dir).expect("dir");
    // A secret beside the model's folder, and its absolute path.
    let secret = root.join("secret.bin");
    std::fs::write(&secret, vec![7u8; 4096]).expect("secret");
    let absolute = secret.display().to_string();
    for uri in ["../secret.bin", "%2e%2e/secret.bin", "%2E%2E%2Fsecret.bin", "sub/../../secret.bin"] {
        let e = resource_error(&cube_with_uri(&dir, uri));
        assert!(matches!(e, ResourceError::BadPath { .. }), "{uri}: {e}");
        assert!(e.to_string().contains(uri), "names the uri: {e}");
    }
    for uri in [absolute.as_str(), "/etc/passwd", "/dev/zero", "file:///etc/passwd", "http://x/y.bin"] {
        let e = resource_error(&cube_with_uri(&dir, uri));
        assert!(matches!(e, ResourceError::Absolute { .. } | ResourceError::Scheme { .. }), "{uri}: {e}");
    }
    // A symlink inside the folder that leads out of it.
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&secret, dir.join("link.bin")).expect("symlink");
        let e = resource_error(&cube_with_uri(&dir, "link.bin"));
        assert!(matches!(e, ResourceError::OutsideFolder { .. }), "{e}");
        std::os::unix::fs::symlink("/dev/zero", dir.join("zero.bin")).expect("symlink");
        let e = resource_error(&cube_with_uri(&dir, "zero.bin"));
        assert!(matches!(e, ResourceError::OutsideFolder { .. }), "{e}");
    }
    // A file really inside is read (and a symlink to it, also inside).
    let (json, bin) = write_gltf_external(&split_cube(), "sub/cube%20data.bin").expect("gltf");
    std::fs::create_dir_all(dir.join("sub")).expect("sub");
    std::fs::write(dir.join("sub/cube data.bin"), &bin).expect("bin");
    std::fs::write(dir.join("inside.gltf"), &json).expect("gltf");
    assert!(fatpad_gltf::load_mesh(&dir.join("inside.gltf")).is_ok());
}

#[cfg(unix)]
#[test]
fn fifos_and_directories_are_not_buffers() {
    let dir = temp_dir("policy-fifo");
    let fifo = dir.join("pipe.bin");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().expect("mkfifo runs");
    assert!(made.success());
    // Would block for ever if opened as a file.
    let e = resource_error(&cube_with_uri(&dir, "pipe.bin"));
    assert!(matches!(e, ResourceError::NotRegularFile { kind: "a FIFO", .. }), "{e}");
    std::fs::create_dir_all(dir.join("folder.bin")).expect("dir");
    let e = resource_error(&cube_with_uri(&dir, "folder.bin"));
    assert!(matches!(e, ResourceError::NotRegularFile { .. }), "{e}");
    // The model file itself: a FIFO or a device is refused before it is opened.
    let e = fatpad_gltf::load_mesh(&fifo).map(|_| ()).expect_err("a FIFO model");
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let e = fatpad_gltf::load_mesh(Path::new("/dev/zero")).map(|_| ()).expect_err("a device model");
    assert!(e.to_string().contains("not a regular file"), "{e}");
}

#[test]
fn missing_external_files_name_the_uri() {
    let dir = temp_dir("policy-missing");
    let e = resource_error(&cube_with_uri(&dir, "nothing%20here.bin"));
    assert!(matches!(e, ResourceError::Io { .. }), "{e}");
    assert!(e.to_string().contains("nothing%20here.bin"), "{e}");
    let doc = std::fs::read(dir.join("cube.gltf")).expect("doc");
    let e = read_gltf(&doc, &no_external, MeshSelector::First).map(|_| ()).expect_err("no resolver");
    assert!(matches!(e, ImportError::Resource { source: ResourceError::NotAvailable { .. }, .. }), "{e}");
}

/// A tiny glb whose `primitives` all share one zero-filled POSITION accessor of
/// `count` vertices (no buffer view): issue 12's 3.8 KB file that took 2.2 GB.
fn shared_zero_filled(primitives: usize, count: u64) -> Vec<u8> {
    let mut doc = Doc::default();
    let _ = doc.indices_u32(&[0, 1, 2]);
    let zero = doc.accessor(json!({"componentType": 5126, "count": count, "type": "VEC3"}));
    let prims: Vec<_> = (0..primitives).map(|_| json!({"attributes": {"POSITION": zero}})).collect();
    doc.glb(json!([{"primitives": prims}]))
}

#[test]
fn small_files_cannot_allocate_gigabytes() {
    for (primitives, count) in [(1, 1u64 << 24), (16, 3 << 19), (255, 3 << 18), (255, 3 << 22)] {
        let glb = shared_zero_filled(primitives, count);
        assert!(glb.len() < 20_000, "{} bytes", glb.len());
        let e = read_gltf(&glb, &no_external, MeshSelector::First).map(|_| ()).expect_err("over budget");
        assert!(matches!(e, ImportError::OverBudget { .. }), "{primitives}×{count}: {e}");
        assert!(e.to_string().contains("decode budget"), "{e}");
    }
    // Within the floor a file still reads: 3 zero vertices of 255 primitives would
    // be a degenerate mesh, so check the budget itself on a sane accessor size.
    let glb = shared_zero_filled(4, 3 * 1000);
    let e = read_gltf(&glb, &no_external, MeshSelector::First).map(|_| ()).expect_err("degenerate");
    assert!(!matches!(e, ImportError::OverBudget { .. }), "{e}");
}

#[test]
fn the_default_face_decodes_well_within_its_budget() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../public/rig.glb");
    let bytes = std::fs::read(&path).expect("public/rig.glb");
    let asset = fatpad_gltf::GltfAsset::parse(&bytes, &no_external).expect("parses");
    let _ = asset.import_mesh(&MeshSelector::First).expect("imports");
    // Everything the file holds, each accessor decoded (what the rig reader reads at most).
    for i in 0..asset.root().accessors.len() {
        asset.read_accessor(i).expect("every accessor reads");
    }
    let rig = fatpad_gltf::read_rig_glb(&bytes);
    assert!(rig.is_ok(), "{:?}", rig.map(|_| ()));
    let ratio = asset.decoded_bytes() as f64 / bytes.len() as f64;
    eprintln!(
        "public/rig.glb: {} bytes, mesh and every accessor decode {} bytes ({ratio:.2}×)",
        bytes.len(),
        asset.decoded_bytes()
    );
    assert!(ratio < fatpad_gltf::policy::DECODE_BUDGET_FACTOR as f64 / 4.0, "{ratio}");
}

#[test]
fn extreme_coordinates_are_refused_at_import() {
    let grid = |scale: f64| {
        let mut s = String::new();
        for j in 0..3 {
            for i in 0..3 {
                s += &format!("v {} {} 0\n", i as f64 * scale, j as f64 * scale);
            }
        }
        s + "f 1 2 5\nf 1 5 4\nf 2 3 6\nf 2 6 5\nf 4 5 8\nf 4 8 7\nf 5 6 9\nf 5 9 8\n"
    };
    assert!(read_obj(&grid(1.0)).is_ok());
    for scale in [1e78, 1e200, 1e80] {
        let e = read_obj(&grid(scale)).map(|_| ()).expect_err("too large");
        assert!(matches!(e, ImportError::Mesh(MeshError::CoordinateOutOfRange { .. })), "{scale}: {e}");
    }
    let e = read_obj(&grid(1e-100)).map(|_| ()).expect_err("a point");
    assert!(matches!(e, ImportError::Mesh(MeshError::DegenerateBounds { .. })), "{e}");
}
