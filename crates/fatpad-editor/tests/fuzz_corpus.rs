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
