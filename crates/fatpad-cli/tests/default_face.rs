//! What a user sees of the default face's bake, checked on a fresh bake of the
//! committed `public/face.glb` (not against `public/rig.glb`, which a regression
//! followed by `scripts/rig/regenerate.sh` would update too):
//!
//! - the handles `fatpad inspect` flags as weak are the ones docs/evaluation.md
//!   names, no more;
//! - a pose moves only the vertices of the moved handles' pads (locality), bit for
//!   bit through `fatpad pose`;
//! - the headline figures of docs/evaluation.md (its table, read by this test) are
//!   what `fatpad fit` gives on the fresh bake, within 3 %.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

mod common;
use common::*;

fn baked(name: &str) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let rig = bake_default_face(&dir);
    (dir, rig)
}

#[test]
fn weak_handles_are_the_documented_ones() {
    let (_, rig) = baked("weak");
    let report: serde_json::Value =
        serde_json::from_str(ok(&fatpad(&["inspect", &s(&rig), "--json"])).trim()).expect("JSON");
    let weak: Vec<&str> = report["rig"]["weak_handles"]
        .as_array()
        .expect("weak_handles")
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    // docs/evaluation.md, "Weak handles": `fatpad inspect` still flags lowerLip.L/R.inner.
    assert_eq!(
        weak,
        ["lowerLip.L.inner", "lowerLip.R.inner"],
        "weak handles changed: update the docs or fix the bake"
    );
    let doc = std::fs::read_to_string(repo().join("docs/evaluation.md")).expect("docs/evaluation.md");
    assert!(doc.contains("flags `lowerLip.L/R.inner`"), "the evaluation names the weak handles");
}

#[test]
fn a_pose_moves_only_the_moved_handles_pads() {
    let (dir, rig_path) = baked("locality");
    let (face, rig) = fatpad_gltf::load_rig(&rig_path).expect("the bake reads back");
    for handle in ["brow.L.outer", "upperLip.L.corner"] {
        let h = rig.handles.iter().find(|x| x.name == handle).expect("handle");
        let pad: HashSet<u32> = rig.pads[h.pad as usize].vertices.iter().copied().collect();
        let pose = dir.join(format!("{handle}.json"));
        std::fs::write(&pose, format!(r#"{{"handles": {{"{handle}": [0.004, 0.006, 0.002]}}}}"#))
            .expect("pose");
        let out = dir.join(format!("{handle}.obj"));
        ok(&fatpad(&["pose", &s(&rig_path), "--pose", &s(&pose), "-o", &s(&out)]));
        let posed = fatpad_gltf::read_obj(&std::fs::read_to_string(&out).expect("obj")).expect("reads back");
        assert_eq!(posed.file_positions.len(), face.positions.len());
        let (mut moved, mut inside) = (0, 0);
        for (r, (p, rest)) in posed.file_positions.iter().zip(&face.positions).enumerate() {
            let w = face.render_to_welded[r];
            if pad.contains(&w) {
                inside += 1;
                moved += usize::from(p != rest);
            } else {
                assert_eq!(p, rest, "{handle}: render vertex {r} (welded {w}) is outside its pad and moved");
            }
        }
        assert!(moved * 2 > inside, "{handle}: only {moved} of {inside} pad vertices moved");
    }
}

/// docs/evaluation.md's headline row `label`: (Fat Pad RMS, GC RMS) in mm.
fn documented(label: &str) -> (f64, f64) {
    let doc = std::fs::read_to_string(repo().join("docs/evaluation.md")).expect("docs/evaluation.md");
    // The best-fit table (the study's table above it has the same row names).
    let fits = doc.split("## The four headline expressions").nth(1).expect("the headline section");
    let row = fits.lines().find(|l| l.starts_with(&format!("| {label} |"))).expect("headline row");
    let cells: Vec<f64> = row.split('|').skip(2).take(3).map(|c| c.trim().parse().expect("number")).collect();
    (cells[1], cells[2])
}

/// Best fit of `mode` to one of the evaluation's FACS combinations (`fatpad combinations`).
fn fit(rig: &Path, dir: &Path, combination: &str, mode: &str) -> f64 {
    let target = dir.join(format!("{combination}.obj"));
    ok(&fatpad(&["expression", &s(rig), "--combination", combination, "-o", &s(&target)]));
    let out = ok(&fatpad(&["fit", &s(rig), "--target", &s(&target), "--mode", mode, "--json"]));
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
    v["rms_hausdorff"].as_f64().expect("rms") * 1000.0
}

#[test]
fn the_headline_evaluation_figures_hold_on_a_fresh_bake() {
    let (dir, rig) = baked("headline");
    let within = |got: f64, want: f64, what: &str| {
        assert!(
            (got - want).abs() <= 0.03 * want + 0.0005,
            "{what}: {got:.4} mm, docs/evaluation.md says {want}"
        );
    };
    let (fp, gc) = documented("AU-12 lip corner puller");
    within(fit(&rig, &dir, "au12", "fatpad"), fp, "AU-12 Fat Pad");
    within(fit(&rig, &dir, "au12", "gc"), gc, "AU-12 GC");
    let (fp, _) = documented("sadness (AU 1+4+15)");
    within(fit(&rig, &dir, "sadness", "fatpad"), fp, "sadness Fat Pad");
}
