//! The fat pad template of a topology: pads, their cage, handles and movable
//! borders as base.obj vertex sets (data written by `fatpad template generate` from
//! `public/templates/hm08/rules.json`, format in `docs/template.md`).
//!
//! A template is keyed by base.obj vertex indices, so it applies to every face of
//! its topology; [`Template::to_face`] maps it onto one face's welded vertices.
//! Templates are read from JSON text ([`Template::from_json`]); reading files is the
//! caller's (the CLI's `template.rs`).

use std::collections::{BTreeSet, HashMap, HashSet};

use serde::{Deserialize, Serialize};

/// Why a template is unusable: its JSON, or the first rule it breaks (named).
#[derive(Debug, thiserror::Error)]
pub enum TemplateError {
    /// Not a template document.
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    /// A rule of [`Template::validate`], [`Template::check_mirror`],
    /// [`Template::check_sides`] or [`Template::to_face`], in words.
    #[error("{0}")]
    Invalid(String),
    /// Where the error happened (a file, the built-in template).
    #[error("{context}: {source}")]
    In {
        /// What was being read.
        context: String,
        /// The error.
        #[source]
        source: Box<TemplateError>,
    },
}

impl TemplateError {
    /// This error, said to have happened in `context`.
    pub fn in_context(self, context: impl Into<String>) -> Self {
        Self::In { context: context.into(), source: Box::new(self) }
    }
}

type Result<T, E = TemplateError> = std::result::Result<T, E>;

macro_rules! bail {
    ($($t:tt)*) => { return Err(TemplateError::Invalid(format!($($t)*))) };
}
macro_rules! ensure {
    ($cond:expr, $($t:tt)*) => { if !$cond { bail!($($t)*); } };
}

/// Turns an `Option` into the template's error, lazily worded.
trait OrInvalid<T> {
    fn or_invalid(self, f: impl FnOnce() -> String) -> Result<T>;
}

impl<T> OrInvalid<T> for Option<T> {
    fn or_invalid(self, f: impl FnOnce() -> String) -> Result<T> {
        self.ok_or_else(|| TemplateError::Invalid(f()))
    }
}

/// The committed HM08 fat pad template.
pub const HM08_FATPADS_JSON: &str = include_str!("../../../public/templates/hm08/fatpads.json");

/// Number of vertices of HM08's base.obj (helpers included): every index is below it.
pub const HM08_BASE_VERTICES: u32 = 19158;

/// Which of the two cages a pad's handles belong to (the paper builds one for the
/// upper face and one for the lower face, so the lips can part).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CageSide {
    /// The upper face's cage.
    Upper,
    /// The lower face's cage (lower lip, chin, jowls).
    Lower,
}

/// Which half of the face a pad lies on: `L` is +X (the face's left), `M` a midline pad.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    /// The face's left (+X).
    L,
    /// The face's right (−X).
    R,
    /// On the midline.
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
    /// Which half of the face.
    pub side: Side,
    /// Which cage its handles are in.
    pub cage: CageSide,
    /// The pad's vertices, ascending.
    pub vertices: Vec<u32>,
    /// Border vertices that move freely (lip, eyelid and nostril openings), ascending.
    #[serde(default)]
    pub movable_border: Vec<u32>,
    /// Its handles.
    pub handles: Vec<HandleTemplate>,
}

/// A fat pad template.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Template {
    /// Format version (1).
    pub schema: u32,
    /// The topology its indices index (`hm08`).
    pub topology: String,
    /// Where it comes from, in words.
    #[serde(default)]
    pub source: String,
    /// What the indices index, in words.
    #[serde(default)]
    pub indices: String,
    /// The pads.
    pub pads: Vec<PadTemplate>,
}

impl Template {
    /// The committed HM08 template, built in, validated.
    pub fn hm08() -> Result<Self> {
        Self::from_json(HM08_FATPADS_JSON)
            .map_err(|e| e.in_context("built-in public/templates/hm08/fatpads.json"))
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
                    mirror.get(v as usize).copied().or_invalid(|| format!("vertex {v} has no mirror entry"))
                })
                .collect()
        };
        for pad in &self.pads {
            let twin_name = mirror_name(&pad.name);
            let twin = by_name
                .get(twin_name.as_str())
                .or_invalid(|| format!("pad {}: no mirror pad {twin_name}", pad.name))?;
            ensure!(twin.cage == pad.cage, "pad {}: its mirror {} is in the other cage", pad.name, twin.name);
            for (what, mine, its) in [
                ("vertices are", &pad.vertices, &twin.vertices),
                ("movable border is", &pad.movable_border, &twin.movable_border),
            ] {
                let own: BTreeSet<u32> = its.iter().copied().collect();
                ensure!(mirrored(mine)? == own, "pad {}: {what} not the mirror of {}", pad.name, twin.name);
            }
            for h in &pad.handles {
                let tv =
                    *handles.get(h.twin.as_str()).or_invalid(|| format!("handle {}: no twin", h.name))?;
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
                        .or_invalid(|| format!("pad {pad}: {what} base vertex {v} is not on this face"))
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
                        let vertex = *base_to_welded.get(&h.vertex).or_invalid(|| {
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
