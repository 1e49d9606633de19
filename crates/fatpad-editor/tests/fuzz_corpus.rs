//! Replays the fuzzing regression corpus (`tests/fuzz-corpus/<target>/`) through
//! the fuzz targets' own entry functions (`fuzz/src/entries.rs`, compiled in here),
//! on the stable toolchain, no fuzzer needed. Every crash, hang or over-budget
//! allocation `scripts/fuzz` finds is kept there as a file; the template target's
//! corpus is replayed by the template's own test (crates/fatpad-cli/src/template.rs).

#[allow(dead_code, clippy::unwrap_used)]
#[path = "../../../fuzz/src/entries.rs"]
mod entries;

use std::path::PathBuf;

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fuzz-corpus").join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.file_name().is_some_and(|n| n != "README.md"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).expect("corpus file");
            (p, bytes)
        })
        .collect()
}

fn replay(target: &str, entry: fn(&[u8])) {
    let files = corpus(target);
    assert!(!files.is_empty(), "{target}: the corpus is empty");
    for (path, bytes) in &files {
        let r = std::panic::catch_unwind(|| entry(bytes));
        assert!(r.is_ok(), "{target}: {} panics", path.display());
    }
    eprintln!("{target}: {} corpus files replayed", files.len());
}

#[test]
fn mesh_corpus() {
    replay("mesh", entries::mesh);
}

#[test]
fn rig_corpus() {
    replay("rig", entries::rig);
}

#[test]
fn pose_json_corpus() {
    replay("pose_json", entries::pose_json);
}

#[test]
fn bake_corpus() {
    replay("bake", entries::bake);
}

/// The small rigs that seed the `rig` target (`tests/fuzz-corpus/rig/small-rig*.glb`): the
/// core's dome fixture on a 13×13 grid, baked and written full and quantised, with two
/// morph targets. Mutants of a valid rig this small run at thousands a second (the 1 MB
/// default rig's at ~40), and each still reaches the deform and the drag. The committed
/// files must stay valid rigs that deform, or the fuzzer would fuzz only the reader's
/// errors; `FATPAD_WRITE_FUZZ_SEEDS=1 cargo test -p fatpad-editor --test fuzz_corpus`
/// writes them anew (after a change of the rig format).
#[test]
fn small_rig_seeds_are_rigs() {
    use fatpad_core::rig::{bake, dome_fixture, BakeParams, Pose};
    use fatpad_core::DVec3;
    let (mesh, pads) = dome_fixture(13);
    let rig = bake(&mesh, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("the 13×13 dome bakes");
    let n = mesh.positions.len();
    let wave =
        |k: f64| (0..n).map(|v| DVec3::new(0.0, 0.0, 0.001 * (k * v as f64).sin())).collect::<Vec<_>>();
    let face = fatpad_gltf::RiggedFace {
        positions: mesh.positions.clone(),
        normals: None,
        uvs: None,
        triangles: mesh.triangles.clone(),
        render_to_welded: (0..n as u32).collect(),
        base_vertex: None,
        targets: vec![("wave.a".into(), wave(0.3)), ("wave.b".into(), wave(0.7))],
        name: Some("dome13".into()),
        facing: None,
        to_template: None,
    };
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fuzz-corpus/rig");
    let seeds = [
        ("small-rig.glb", fatpad_gltf::write_rig_glb(&face, &rig).expect("write")),
        ("small-rig-quantised.glb", fatpad_gltf::write_rig_glb_quantised(&face, &rig).expect("write")),
    ];
    for (name, bytes) in &seeds {
        let path = dir.join(name);
        if std::env::var_os("FATPAD_WRITE_FUZZ_SEEDS").is_some() {
            std::fs::write(&path, bytes).expect("write the seed");
        }
        let committed = std::fs::read(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (FATPAD_WRITE_FUZZ_SEEDS=1 writes it)", path.display()));
        assert!(
            committed.len() < 256 * 1024,
            "{name}: {} bytes, over scripts/fuzz's -max_len for rig",
            committed.len()
        );
        let (read_face, read) = fatpad_gltf::read_rig_glb(&committed)
            .unwrap_or_else(|e| panic!("{name} is no longer a rig: {e}"));
        assert_eq!(read.handles.len(), rig.handles.len(), "{name}: handles");
        assert_eq!(read_face.targets.len(), 2, "{name}: morph targets");
        let mut pose = Pose::default();
        pose.offsets.insert(read.handles[0].name.clone(), DVec3::new(0.0, 0.004, 0.0));
        let posed = read.deform(&pose).expect("the seed deforms");
        assert!(
            posed.iter().zip(&read.rest).any(|(a, b)| (*a - *b).length() > 1e-4),
            "{name}: a handle moves the skin"
        );
        entries::rig(&committed);
    }
}
