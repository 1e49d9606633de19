//! The fat pad template of a topology: pads, their cage, handles and movable
//! borders as base.obj vertex sets (data written by `fatpad template generate`,
//! format in `docs/template.md`).
//!
//! A template is keyed by base.obj vertex indices, so it applies to every face of
//! its topology; [`Template::to_face`] maps it onto one face's welded vertices.

#![allow(dead_code)] // the bake command (wired by main.rs) is its user; tests cover it meanwhile

use std::collections::{BTreeSet, HashMap, HashSet};
use std::path::Path;

use anyhow::{bail, ensure, Context, Result};
use serde::{Deserialize, Serialize};

/// The committed HM08 fat pad template.
pub const HM08_FATPADS_JSON: &str = include_str!("../../../public/templates/hm08/fatpads.json");

/// Number of vertices of HM08's base.obj (helpers included): every index is below it.
pub const HM08_BASE_VERTICES: u32 = 19158;

/// Which of the two cages a pad's handles belong to (the paper builds one for the
/// upper face and one for the lower face, so the lips can part).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CageSide {
    Upper,
    Lower,
}

/// Which half of the face a pad lies on: `L` is +X (the face's left), `M` a midline pad.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    L,
    R,
    M,
}

/// A handle: a pad vertex that becomes a cage vertex.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandleTemplate {
    /// Unique over the template, e.g. `upperLip.L.corner`.
    pub name: String,
    /// Vertex index (base.obj in a template, welded after [`Template::to_face`]).
    pub vertex: u32,
    /// The mirror handle's name (its own name for a handle on the midline).
    pub twin: String,
}

/// One fat pad.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct PadTemplate {
    /// Unique, e.g. `upperLip.L`, `noseTip`.
    pub name: String,
    pub side: Side,
    pub cage: CageSide,
    /// The pad's vertices, ascending.
    pub vertices: Vec<u32>,
    /// Border vertices that move freely (lip, eyelid and nostril openings), ascending.
    #[serde(default)]
    pub movable_border: Vec<u32>,
    pub handles: Vec<HandleTemplate>,
}

/// A fat pad template.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Template {
    pub schema: u32,
    pub topology: String,
    /// Where it comes from, in words.
    #[serde(default)]
    pub source: String,
    /// What the indices index, in words.
    #[serde(default)]
    pub indices: String,
    pub pads: Vec<PadTemplate>,
}

impl Template {
    /// The committed HM08 template, built into the binary, validated.
    pub fn hm08() -> Result<Self> {
        Self::from_json(HM08_FATPADS_JSON).context("built-in public/templates/hm08/fatpads.json")
    }

    /// Reads and validates a template file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::from_json(&text).with_context(|| format!("parsing {}", path.display()))
    }

    /// Parses and validates a template (see [`Template::validate`]).
    pub fn from_json(text: &str) -> Result<Self> {
        let t: Template = serde_json::from_str(text)?;
        t.validate(HM08_BASE_VERTICES)?;
        Ok(t)
    }

    /// Checks what holds for any template: schema 1; unique pad and handle names;
    /// indices below `vertex_count` and not repeated within a pad; movable borders
    /// and handles inside their pad; every twin exists and is reciprocal, and a
    /// twin pair sits on mirror pads (or both on one midline pad).
    pub fn validate(&self, vertex_count: u32) -> Result<()> {
        ensure!(self.schema == 1, "unsupported template schema {} (expected 1)", self.schema);
        let mut pads = HashSet::new();
        let mut handles: HashMap<&str, (&HandleTemplate, &PadTemplate)> = HashMap::new();
        for pad in &self.pads {
            ensure!(pads.insert(pad.name.as_str()), "duplicate pad name {}", pad.name);
            let named = name_side(&pad.name);
            ensure!(
                named == pad.side,
                "pad {}: its name says side {named:?} but it is marked side {:?}",
                pad.name,
                pad.side
            );
            ensure!(!pad.vertices.is_empty(), "pad {} has no vertices", pad.name);
            let set: HashSet<u32> = pad.vertices.iter().copied().collect();
            ensure!(set.len() == pad.vertices.len(), "pad {} lists a vertex twice", pad.name);
            if let Some(v) = pad.vertices.iter().find(|&&v| v >= vertex_count) {
                bail!("pad {}: vertex {v} out of range (topology has {vertex_count})", pad.name);
            }
            if let Some(v) = pad.movable_border.iter().find(|v| !set.contains(v)) {
                bail!("pad {}: movable border vertex {v} is not in the pad", pad.name);
            }
            ensure!(!pad.handles.is_empty(), "pad {} has no handle", pad.name);
            for h in &pad.handles {
                ensure!(
                    set.contains(&h.vertex),
                    "handle {} (vertex {}) is not in its pad {}",
                    h.name,
                    h.vertex,
                    pad.name
                );
                ensure!(
                    handles.insert(h.name.as_str(), (h, pad)).is_none(),
                    "duplicate handle name {}",
                    h.name
                );
            }
        }
        for (pad, h) in self.pads.iter().flat_map(|p| p.handles.iter().map(move |h| (p, h))) {
            let name = &h.name;
            let Some((twin, twin_pad)) = handles.get(h.twin.as_str()) else {
                bail!("handle {name}: twin {} does not exist", h.twin);
            };
            ensure!(&twin.twin == name, "handle {name}: twin {} names {} as its twin", h.twin, twin.twin);
            let ok = match pad.side {
                Side::M => twin_pad.name == pad.name,
                Side::L | Side::R => twin_pad.name == mirror_name(&pad.name) && twin_pad.side != pad.side,
            };
            ensure!(
                ok,
                "handle {name} in {} has its twin {} in {}, not the mirror pad",
                pad.name,
                h.twin,
                twin_pad.name
            );
        }
        Ok(())
    }

    /// Checks exact mirror symmetry against a topology's mirror map
    /// (`mirror[v]` = the twin of base vertex v): every pad's vertex set and movable
    /// border mirror onto its mirror pad's, and every handle onto its twin.
    pub fn check_mirror(&self, mirror: &[u32]) -> Result<()> {
        let by_name: HashMap<&str, &PadTemplate> = self.pads.iter().map(|p| (p.name.as_str(), p)).collect();
        let handles: HashMap<&str, u32> =
            self.pads.iter().flat_map(|p| p.handles.iter().map(|h| (h.name.as_str(), h.vertex))).collect();
        let mirrored = |vs: &[u32]| -> Result<BTreeSet<u32>> {
            vs.iter()
                .map(|&v| {
                    mirror.get(v as usize).copied().with_context(|| format!("vertex {v} has no mirror entry"))
                })
                .collect()
        };
        for pad in &self.pads {
            let twin_name = mirror_name(&pad.name);
            let twin = by_name
                .get(twin_name.as_str())
                .with_context(|| format!("pad {}: no mirror pad {twin_name}", pad.name))?;
            ensure!(twin.cage == pad.cage, "pad {}: its mirror {} is in the other cage", pad.name, twin.name);
            let own: BTreeSet<u32> = twin.vertices.iter().copied().collect();
            ensure!(
                mirrored(&pad.vertices)? == own,
                "pad {}: vertices are not the mirror of {}",
                pad.name,
                twin.name
            );
            let own: BTreeSet<u32> = twin.movable_border.iter().copied().collect();
            ensure!(
                mirrored(&pad.movable_border)? == own,
                "pad {}: movable border is not the mirror of {}",
                pad.name,
                twin.name
            );
            for h in &pad.handles {
                let tv =
                    *handles.get(h.twin.as_str()).with_context(|| format!("handle {}: no twin", h.name))?;
                ensure!(
                    mirror.get(h.vertex as usize) == Some(&tv),
                    "handle {}: vertex {} does not mirror onto its twin's {tv}",
                    h.name,
                    h.vertex
                );
            }
        }
        Ok(())
    }

    /// Checks the sides against a face (welded indices, after [`Template::to_face`]):
    /// every `L` pad lies on the face's +X half and every `R` pad on its −X half, the
    /// halves split by the face's mirror plane (x = the middle of its bounding box).
    /// A template with left and right swapped fails here, naming the first pad.
    pub fn check_sides(&self, positions: &[fatpad_core::DVec3]) -> Result<()> {
        let (lo, hi) = positions
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.x), hi.max(p.x)));
        let mid = 0.5 * (lo + hi);
        for pad in &self.pads {
            if pad.side == Side::M {
                continue;
            }
            let xs: Vec<f64> =
                pad.vertices.iter().filter_map(|&v| positions.get(v as usize).map(|p| p.x)).collect();
            ensure!(!xs.is_empty(), "pad {} has no vertex on the face", pad.name);
            let mean = xs.iter().sum::<f64>() / xs.len() as f64 - mid;
            let (want, ok) = match pad.side {
                Side::L => ("+X (the face's left)", mean > 0.0),
                _ => ("−X (the face's right)", mean < 0.0),
            };
            ensure!(
                ok,
                "pad {} (side {:?}) lies on the wrong half of the face: its mean x is {mean:+.4} from the mirror \
                 plane, expected {want}; are left and right swapped?",
                pad.name,
                pad.side
            );
        }
        Ok(())
    }

    /// Maps the template onto a face: `base_to_welded` takes a base.obj index to the
    /// face's welded vertex index (e.g. the inverse of `head.json` `base_vertices`).
    /// Fails naming the pad (or handle) whose vertex the face does not have.
    pub fn to_face(&self, base_to_welded: &HashMap<u32, u32>) -> Result<Template> {
        let map = |pad: &str, what: &str, vs: &[u32]| -> Result<Vec<u32>> {
            let mut out = vs
                .iter()
                .map(|v| {
                    base_to_welded
                        .get(v)
                        .copied()
                        .with_context(|| format!("pad {pad}: {what} base vertex {v} is not on this face"))
                })
                .collect::<Result<Vec<u32>>>()?;
            out.sort_unstable();
            Ok(out)
        };
        let pads = self
            .pads
            .iter()
            .map(|p| {
                let handles = p
                    .handles
                    .iter()
                    .map(|h| {
                        let vertex = *base_to_welded.get(&h.vertex).with_context(|| {
                            format!(
                                "pad {}: handle {} base vertex {} is not on this face",
                                p.name, h.name, h.vertex
                            )
                        })?;
                        Ok(HandleTemplate { vertex, ..h.clone() })
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok(PadTemplate {
                    name: p.name.clone(),
                    side: p.side,
                    cage: p.cage,
                    vertices: map(&p.name, "", &p.vertices)?,
                    movable_border: map(&p.name, "movable border", &p.movable_border)?,
                    handles,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Template {
            schema: self.schema,
            topology: self.topology.clone(),
            source: self.source.clone(),
            indices: "welded face vertex indices".into(),
            pads,
        })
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

/// The side a name says: an `L` part (`upperLip.L.corner`) is L, an `R` part R, else M.
pub fn name_side(name: &str) -> Side {
    let parts: Vec<&str> = name.split('.').collect();
    if parts.contains(&"L") {
        Side::L
    } else if parts.contains(&"R") {
        Side::R
    } else {
        Side::M
    }
}

/// `upperLip.L.corner` ↔ `upperLip.R.corner`; names without an `L`/`R` part are their own mirror.
pub fn mirror_name(name: &str) -> String {
    name.split('.')
        .map(|part| match part {
            "L" => "R",
            "R" => "L",
            other => other,
        })
        .collect::<Vec<_>>()
        .join(".")
}

#[cfg(test)]
mod tests {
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
        let path = dir.join("anny/data/mpfb2/mesh_metadata/hm08.mirror");
        let Ok(text) = std::fs::read_to_string(&path) else {
            let msg = format!(
                "SKIPPED: the template's vertex mirror check needs {} (scripts/face/fetch-anny.sh)",
                path.display()
            );
            assert!(std::env::var("CI").as_deref() != Ok("true"), "{msg}; CI=true forbids skipping");
            eprintln!("\n!!!!!!!! {msg} !!!!!!!!\n");
            return;
        };
        let mut mirror: Vec<u32> = (0..HM08_BASE_VERTICES).collect();
        for line in text.lines() {
            let mut it = line.split_whitespace();
            if let (Some(a), Some(b)) = (it.next(), it.next()) {
                mirror[a.parse::<usize>().expect("test data")] = b.parse().expect("test data");
            }
        }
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
