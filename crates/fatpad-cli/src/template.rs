//! The fat pad template of a topology: pads, their cage, handles and movable
//! borders as base.obj vertex sets (data written by `fatpad template generate`,
//! format in `docs/template.md`).
//!
//! A template is keyed by base.obj vertex indices, so it applies to every face of
//! its topology; [`Template::to_face`] maps it onto one face's welded vertices.

//! The types, the validation and the mapping are the `fatpad-rig` crate's (no file
//! I/O there); this module adds reading a template file.

// The re-exports are this module's API (the fuzz crate includes this file; tests use them).
#![allow(dead_code, unused_imports)]

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result};

pub use fatpad_rig::template::{
    mirror_name, name_side, CageSide, HandleTemplate, PadTemplate, Side, Template, TemplateError,
    HM08_BASE_VERTICES, HM08_FATPADS_JSON,
};

/// Reading a template file (`Template::load`, with this trait in scope).
pub trait LoadTemplate: Sized {
    /// Reads and validates a template file.
    fn load(path: &Path) -> Result<Self>;
}

impl LoadTemplate for Template {
    fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Ok(Self::from_json(&text).map_err(|e| e.in_context(format!("parsing {}", path.display())))?)
    }
}

/// Fuzzing entry (`fuzz/`, target `template_json`, and the stable replay of
/// `tests/fuzz-corpus/template_json/` below): parse and validate, then map onto an
/// identity face and check sides and mirror symmetry. Never panics.
pub fn fuzz_entry(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(t) = Template::from_json(text) else { return };
    let identity: HashMap<u32, u32> = (0..HM08_BASE_VERTICES).map(|v| (v, v)).collect();
    if let Ok(face) = t.to_face(&identity) {
        // A synthetic face: vertex v at x = v − half (left half is +X).
        let half = f64::from(HM08_BASE_VERTICES / 2);
        let positions: Vec<fatpad_core::DVec3> =
            (0..HM08_BASE_VERTICES).map(|v| fatpad_core::DVec3::new(f64::from(v) - half, 0.0, 0.0)).collect();
        let _ = face.check_sides(&positions);
    }
    let mirror: Vec<u32> = (0..HM08_BASE_VERTICES).collect();
    let _ = t.check_mirror(&mirror);
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use super::*;
    use crate::face::HeadTemplate;

    fn base_to_welded(head: &HeadTemplate) -> HashMap<u32, u32> {
        head.base_vertices.iter().enumerate().map(|(i, &b)| (b, i as u32)).collect()
    }

    #[test]
    fn committed_template_parses_and_validates() {
        let t = Template::hm08().expect("fatpads.json is valid");
        assert_eq!(t.topology, "hm08");
        let names: HashSet<&str> =
            t.pads.iter().map(|p| p.name.split('.').next().expect("test data")).collect();
        for want in [
            "foreheadCentral",
            "foreheadMiddle",
            "brow",
            "upperEyelid",
            "lowerEyelid",
            "lateralOrbital",
            "nasalDorsum",
            "noseTip",
            "nostril",
            "medialCheek",
            "middleCheek",
            "nasolabial",
            "upperLip",
            "lowerLip",
            "chin",
            "jowl",
            "lateralTemporalCheek",
        ] {
            assert!(names.contains(want), "missing pad {want}");
        }
        for p in &t.pads {
            if p.name.contains("Lip") {
                assert!(p.handles.len() >= 2, "{} needs two handles", p.name);
            }
            if ["upperLip", "lowerLip", "upperEyelid", "lowerEyelid", "nostril"]
                .iter()
                .any(|n| p.name.starts_with(n))
            {
                assert!(!p.movable_border.is_empty(), "{} needs a movable border", p.name);
            }
            let lower = ["lowerLip", "chin", "jowl"].iter().any(|n| p.name.starts_with(n));
            assert_eq!(p.cage, if lower { CageSide::Lower } else { CageSide::Upper }, "{}", p.name);
        }
    }

    #[test]
    fn committed_template_maps_onto_the_default_face() {
        let head = HeadTemplate::hm08().expect("test data");
        let map = base_to_welded(&head);
        let t = Template::hm08().expect("test data");
        let face = t.to_face(&map).expect("every pad vertex is on the head");
        assert_eq!(face.pads.len(), t.pads.len());
        let n = head.base_vertices.len() as u32;
        face.validate(n).expect("welded template is consistent");
        for (a, b) in t.pads.iter().zip(&face.pads) {
            assert_eq!(a.vertices.len(), b.vertices.len());
            for (ha, hb) in a.handles.iter().zip(&b.handles) {
                assert_eq!(head.base_vertices[hb.vertex as usize], ha.vertex);
            }
        }
        // movable borders lie on the holes: lips on the mouth, eyelids on the eyes
        let on_loop = |name: &str| -> HashSet<u32> { head.boundary_loops[name].iter().copied().collect() };
        for p in &t.pads {
            let want = if p.name.contains("Lip") {
                Some(on_loop("mouth"))
            } else if p.name.contains("Eyelid") {
                Some(on_loop(if p.side == Side::L { "eye.L" } else { "eye.R" }))
            } else {
                None
            };
            if let Some(lp) = want {
                assert!(
                    p.movable_border.iter().all(|v| lp.contains(v)),
                    "{}: movable border off its hole",
                    p.name
                );
            }
        }
    }

    #[test]
    fn to_face_names_the_pad_of_a_missing_vertex() {
        let t = Template::hm08().expect("test data");
        let mut map = base_to_welded(&HeadTemplate::hm08().expect("test data"));
        let victim = t.pads[3].vertices[0];
        map.remove(&victim);
        let err = format!("{:#}", t.to_face(&map).expect_err("must fail"));
        assert!(
            err.contains(&t.pads.iter().find(|p| p.vertices.contains(&victim)).expect("test data").name),
            "{err}"
        );
        assert!(err.contains(&victim.to_string()), "{err}");
    }

    #[test]
    fn committed_template_is_mirror_symmetric() {
        let t = Template::hm08().expect("test data");
        // structure: every pad has its mirror pad with the same size and handle count
        for p in &t.pads {
            let m = t.pads.iter().find(|q| q.name == mirror_name(&p.name)).expect("mirror pad");
            assert_eq!(m.vertices.len(), p.vertices.len(), "{}", p.name);
            assert_eq!(m.handles.len(), p.handles.len(), "{}", p.name);
            assert_eq!(m.cage, p.cage);
        }
        // vertices: against hm08.mirror when the anny package is unpacked (scripts/face/fetch-anny.sh)
        let dir = crate::face::default_anny_dir(None);
        let path = dir.join(crate::template_cmd::MIRROR_FILE);
        if !path.is_file() {
            let msg = format!(
                "SKIPPED: the template's vertex mirror check needs {} (scripts/face/fetch-anny.sh)",
                path.display()
            );
            assert!(std::env::var("CI").as_deref() != Ok("true"), "{msg}; CI=true forbids skipping");
            eprintln!("\n!!!!!!!! {msg} !!!!!!!!\n");
            return;
        }
        let mirror =
            crate::template_cmd::read_mirror(&dir, HM08_BASE_VERTICES as usize).expect("hm08.mirror");
        t.check_mirror(&mirror).expect("mirror-symmetric");
    }

    #[test]
    fn fuzz_corpus_replays() {
        let dir =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fuzz-corpus/template_json");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).expect("tests/fuzz-corpus/template_json") {
            let path = entry.expect("entry").path();
            if path.file_name().is_some_and(|f| f == "README.md") {
                continue;
            }
            let bytes = std::fs::read(&path).expect("corpus file");
            assert!(std::panic::catch_unwind(|| fuzz_entry(&bytes)).is_ok(), "{} panics", path.display());
            n += 1;
        }
        assert!(n > 0, "the template corpus is empty");
    }

    #[test]
    fn validation_rejects_broken_templates() {
        let good = Template::hm08().expect("test data");
        let broken = |f: &dyn Fn(&mut Template)| {
            let mut t = good.clone();
            f(&mut t);
            t.validate(HM08_BASE_VERTICES).expect_err("must fail").to_string()
        };
        assert!(broken(&|t| t.pads[1].name = t.pads[0].name.clone()).contains("duplicate pad"));
        assert!(broken(&|t| t.pads[0].vertices.push(HM08_BASE_VERTICES)).contains("out of range"));
        assert!(broken(&|t| t.pads[0].handles[0].twin = "nobody".into()).contains("does not exist"));
        assert!(broken(&|t| {
            let v = t.pads[0].vertices[0];
            t.pads[0].vertices.retain(|&x| x != v);
            t.pads[0].handles[0].vertex = v;
        })
        .contains("not in its pad"));
        let mut json: serde_json::Value = serde_json::from_str(HM08_FATPADS_JSON).expect("test data");
        json["pads"][0]["cage"] = "middle".into();
        assert!(Template::from_json(&json.to_string()).is_err());
        assert_eq!(mirror_name("upperLip.L.corner"), "upperLip.R.corner");
        assert_eq!(mirror_name("noseTip.center"), "noseTip.center");
    }
}
