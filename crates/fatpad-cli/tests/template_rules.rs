//! `fatpad template generate | check` and the one list of FACS combinations.
//!
//! The template tests need the pinned anny package (`scripts/face/fetch-anny.sh`,
//! which `scripts/test` runs first); without it they say so and skip, and under
//! `CI=true` a skip fails.

use std::path::PathBuf;

mod common;
use common::*;

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn hm08() -> PathBuf {
    repo().join("public/templates/hm08")
}

fn anny() -> Option<String> {
    let dir = anny_dir();
    if dir.join("anny/data/mpfb2/3dobjs/base.obj").is_file() {
        return Some(dir.display().to_string());
    }
    let msg = format!("SKIPPED: the template tests need {} (scripts/face/fetch-anny.sh)", dir.display());
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{msg}; CI=true forbids skipping");
    eprintln!("\n!!!!!!!! {msg} !!!!!!!!\n");
    None
}

/// A copy of the template folder with `edit` applied to its rules.
fn folder_with_rules(name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fatpad-template-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    for f in ["head.json", "fatpads.json", "landmarks.json"] {
        std::fs::copy(hm08().join(f), dir.join(f)).expect("copy");
    }
    let rules = std::fs::read_to_string(hm08().join("rules.json")).expect("rules.json");
    let edited = edit(&rules);
    std::fs::write(dir.join("rules.json"), edited).expect("write");
    dir
}

#[test]
fn the_committed_template_is_what_its_rules_generate() {
    let Some(anny) = anny() else { return };
    let dir = hm08().display().to_string();
    let o = fatpad(&["template", "check", "--dir", &dir, "--anny-dir", &anny]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.starts_with("ok: "), "{out}");
    assert!(out.contains("30 pads, 61 handles"), "{out}");
    assert!(out.contains("mirror-symmetric, no static seam"), "{out}");
}

/// A template folder whose rules have `old` replaced by `new`: `check` fails there with one
/// line that says each of `says`, then `generate` succeeds. Returns the folder.
fn stale_then_generated(name: &str, anny: &str, old: &str, new: &str, says: &[&str]) -> PathBuf {
    let dir = folder_with_rules(name, |r| {
        assert!(r.contains(old), "{name}: rules.json changed; update this test");
        r.replacen(old, new, 1)
    });
    let d = dir.display().to_string();
    let o = fatpad(&["template", "check", "--dir", &d, "--anny-dir", anny]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stdout));
    let err = text(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(says.iter().all(|s| err.contains(s)), "{name}: {err}");
    let o = fatpad(&["template", "generate", "-o", &d, "--anny-dir", anny]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    dir
}

#[test]
fn a_moved_rule_is_a_stale_template_and_generate_makes_it_current() {
    let Some(anny) = anny() else { return };
    // lateralOrbital's polygon reaches 1.5 cm farther towards the ear.
    let dir = stale_then_generated(
        "moved",
        &anny,
        "[[4.2, 0.9], [5.2, 1.35], [6.3, 1.2], [6.9, -0.2]",
        "[[4.2, 0.9], [5.2, 1.35], [6.3, 1.2], [8.4, -0.2]",
        &["fatpads.json is not what", "lateralOrbital.L vertices"],
    );
    let d = dir.display().to_string();
    let o = fatpad(&["template", "check", "--dir", &d, "--anny-dir", &anny]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let made: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fatpads.json")).expect("written"))
            .expect("JSON");
    let committed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(hm08().join("fatpads.json")).expect("committed"))
            .expect("JSON");
    let count = |t: &serde_json::Value, name: &str| {
        t["pads"].as_array().expect("pads").iter().find(|p| p["name"] == name).expect("pad")["vertices"]
            .as_array()
            .expect("vertices")
            .len()
    };
    assert!(count(&made, "lateralOrbital.L") > count(&committed, "lateralOrbital.L"));
    assert_eq!(count(&made, "lateralOrbital.L"), count(&made, "lateralOrbital.R"), "still mirrored");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_rules_are_one_line_errors() {
    let Some(anny) = anny() else { return };
    for (name, edit, says) in [
        ("unknown-field", ("\"overlapRings\": 2", "\"overlapRing\": 2"), "overlapRing"),
        (
            "both-at-and-peak",
            (
                "{\"name\": \"inner\", \"at\": [2.0, 0.6]}",
                "{\"name\": \"inner\", \"at\": [2.0, 0.6], \"peak\": \"eyeBlinkLeft\"}",
            ),
            "exactly one of",
        ),
        (
            "no-such-unit",
            ("\"peak\": \"eyeBlinkLeft\"", "\"peak\": \"eyeBlinkSideways\""),
            "eyeBlinkSideways",
        ),
        ("pad-too-small", ("\"padSize\": [12, 900]", "\"padSize\": [12, 300]"), "outside 12..=300"),
    ] {
        let dir = folder_with_rules(name, |r| {
            assert!(r.contains(edit.0), "{name}: rules.json changed; update this test");
            r.replacen(edit.0, edit.1, 1)
        });
        let o = fatpad(&["template", "check", "--dir", &dir.display().to_string(), "--anny-dir", &anny]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let err = text(&o.stderr);
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        assert!(err.starts_with("fatpad: error: ") && err.contains(says), "{name}: {err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn one_list_of_combinations_drives_expression() {
    let o = fatpad(&["combinations", "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let list: serde_json::Value = serde_json::from_str(text(&o.stdout).trim()).expect("JSON");
    let ids: Vec<&str> =
        list.as_array().expect("array").iter().map(|c| c["id"].as_str().expect("id")).collect();
    assert_eq!(ids, ["au2", "au12", "sadness", "disgust"]);
    assert_eq!(list[1]["mix"], serde_json::json!([["mouthSmileLeft", 1.0], ["mouthSmileRight", 1.0]]));

    let rig = repo().join("public/rig.glb").display().to_string();
    let dir = std::env::temp_dir().join(format!("fatpad-combinations-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (a, b) = (dir.join("a.obj").display().to_string(), dir.join("b.obj").display().to_string());
    let o = fatpad(&["expression", &rig, "--combination", "au12", "-o", &a]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o =
        fatpad(&["expression", &rig, "--unit", "mouthSmileLeft=1", "--unit", "mouthSmileRight=1", "-o", &b]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"), "the same mix, the same face");
    let o = fatpad(&["expression", &rig, "--combination", "au99", "-o", &a]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("au2, au12, sadness, disgust"), "{}", text(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn head_json_and_landmarks_json_are_checked_and_generated_from_their_rules() {
    let Some(anny) = anny() else { return };
    // The chin rule looks 1 cm lower: another vertex, so landmarks.json is stale.
    let dir = stale_then_generated(
        "chin",
        &anny,
        "\"within\": {\"y\": [null, -0.025]}",
        "\"within\": {\"y\": [null, -0.035]}",
        &["landmarks.json is not what", "chin"],
    );
    let read = |p: PathBuf| std::fs::read_to_string(p).expect("file");
    let (made, committed) = (read(dir.join("landmarks.json")), read(hm08().join("landmarks.json")));
    let changed: Vec<(&str, &str)> = made.lines().zip(committed.lines()).filter(|(a, b)| a != b).collect();
    assert_eq!(changed.len(), 1, "only the chin moves: {changed:?}");
    assert!(changed[0].0.contains("\"chin\""), "{changed:?}");
    for f in ["head.json", "fatpads.json"] {
        assert_eq!(read(dir.join(f)), read(hm08().join(f)), "{f} does not depend on the landmarks");
    }
    let _ = std::fs::remove_dir_all(&dir);

    // A head rule that keeps nothing is a one-line error naming it.
    let dir = folder_with_rules("head", |r| r.replacen("\"keep\": \"head\"", "\"keep\": \"tongue\"", 1));
    let o = fatpad(&["template", "check", "--dir", &dir.display().to_string(), "--anny-dir", &anny]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("head rule") && err.contains("\"tongue\""), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
