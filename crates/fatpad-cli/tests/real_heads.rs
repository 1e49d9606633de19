//! `fatpad rig` on real heads of another topology than HM08, without landmarks: the two
//! heads the pinned anny 0.6.2 wheel ships besides HM08 (Apache-2.0; `scripts/test`
//! fetches it for the template tests already, `scripts/face/fetch-anny.sh`): the SOMA
//! body (`data/soma/base_body.obj`, quads) and its wrap (`data/soma/SOMA_wrap.obj`, a
//! third topology), each cut above the neck. What a user checks on a head whose truth
//! is unknown: all 61 handles placed, no pad empty, the cages valid (`fatpad inspect`),
//! and the handles on the face where they belong: the two heads are mirror-symmetric
//! about x = 0, so a handle and its twin mirror each other (< 3 mm off on the SOMA
//! body; 5.3 mm on the wrap, whose vertices are not all symmetric: see the test).

use std::path::Path;

mod common;
use common::*;

/// The faces of `path` (an OBJ, polygons triangulated as fans) above `top − 26 cm`: the
/// head and a little neck, as an OBJ text with only the vertices kept.
fn head_of_body(path: &Path) -> (String, usize) {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e} (run scripts/face/fetch-anny.sh)", path.display()));
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<Vec<usize>> = Vec::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let p: Vec<f64> = it.take(3).map(|x| x.parse().expect("number")).collect();
                positions.push([p[0], p[1], p[2]]);
            }
            Some("f") => faces.push(
                it.map(|t| t.split('/').next().and_then(|i| i.parse::<usize>().ok()).expect("index") - 1)
                    .collect(),
            ),
            _ => {}
        }
    }
    let top = positions.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
    let kept: Vec<&Vec<usize>> =
        faces.iter().filter(|f| f.iter().all(|&v| positions[v][1] > top - 0.26)).collect();
    let mut new_index = vec![usize::MAX; positions.len()];
    let mut out = String::new();
    let mut count = 0;
    for f in &kept {
        for &v in f.iter() {
            if new_index[v] == usize::MAX {
                new_index[v] = count;
                count += 1;
                let p = positions[v];
                out.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
            }
        }
    }
    for f in &kept {
        for k in 1..f.len() - 1 {
            out.push_str(&format!(
                "f {} {} {}\n",
                new_index[f[0]] + 1,
                new_index[f[k]] + 1,
                new_index[f[k + 1]] + 1
            ));
        }
    }
    (out, count)
}

fn rig_real_head(name: &str, obj: &str, symmetry_limit_mm: f64) {
    let (text, vertices) = head_of_body(&anny_dir().join(obj));
    let dir = std::env::temp_dir().join(format!("fatpad-real-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let input = dir.join(format!("{name}.obj"));
    std::fs::write(&input, text).expect("write head");
    let output = dir.join("rig.glb");
    let report = rig_report(&input, &output, name);
    for p in report["pads"].as_array().expect("pads") {
        assert!(p["vertices"].as_u64().is_some_and(|n| n >= 12), "{name}: a tiny pad: {p}");
    }

    let inspect = inspect_with_valid_cages(&output, name);
    let r = &inspect["rig"];
    let handles = r["handles"].as_array().expect("handles");
    assert_eq!(handles.len(), 61);
    let position = |h: &serde_json::Value| -> [f64; 3] {
        let p: Vec<f64> =
            h["position"].as_array().expect("position").iter().filter_map(|x| x.as_f64()).collect();
        [p[0], p[1], p[2]]
    };
    let mut worst: (f64, String) = (0.0, String::new());
    for h in handles {
        let twin = handles.iter().find(|t| t["name"] == h["twin"]).expect("the twin is a handle");
        let (a, b) = (position(h), position(twin));
        // The mirror image of the handle (x → −x) against its twin, millimetres.
        let d = ((a[0] + b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt() * 1e3;
        if d > worst.0 {
            worst = (d, format!("{} / {}", h["name"], twin["name"]));
        }
    }
    eprintln!(
        "{name}: {vertices} vertices; fit residual {:.2} mm RMS; twin handles mirror within {:.2} mm (worst {})",
        report["residual_rms_mm"].as_f64().unwrap_or(f64::NAN),
        worst.0,
        worst.1
    );
    assert!(
        worst.0 < symmetry_limit_mm,
        "{name}: twin handles {} are {:.2} mm off their mirror images",
        worst.1,
        worst.0
    );
    if let Some(keep) = std::env::var_os("FATPAD_REAL_HEADS_OUT") {
        std::fs::copy(&input, Path::new(&keep).join(format!("{name}.obj"))).expect("keep head");
        std::fs::copy(&output, Path::new(&keep).join(format!("{name}-rig.glb"))).expect("keep rig");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_soma_head_rigs_symmetrically() {
    rig_real_head("soma-body", "anny/data/soma/base_body.obj", 3.0);
}

#[test]
fn the_soma_wrap_head_rigs_symmetrically() {
    // The 3 mm is not reached here: the lower middle-cheek twins measure 5.3 mm
    // apart from mirror images (the wrap's own vertices are up to 8.8 mm off mirror
    // symmetry in places; every handle sits on a vertex). The measured limit.
    rig_real_head("soma-wrap", "anny/data/soma/SOMA_wrap.obj", 6.0);
}
