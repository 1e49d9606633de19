//! The pose library file: named poses of one face, with the face's identity
//! (`docs/library-format.md`).
//!
//! ```json
//! {"fatpadLibrary": 1,
//!  "rig": {"handles": ["brow.L", ...], "weldedVertices": 3311, "triangles": 6498,
//!          "fingerprint": "fnv1a64:0123456789abcdef"},
//!  "poses": [{"name": "smile", "handles": {"mouthCorner.L": [0.002, 0.003, 0.0]}}]}
//! ```
//!
//! Each pose is a pose file's object (`{"handles": {...}}`, read by
//! [`crate::pose::pose_from_value`], the one pose parser). Names are unique and
//! non-empty. [`PoseLibrary::for_rig`] accepts a library for the same face, remaps one
//! whose handle names are exactly the face's (another bake or topology of the face),
//! and refuses the rest with [`LibraryError::OtherFace`].

use std::collections::HashSet;

use fatpad_core::rig::{Pose, Rig};
use serde_json::{json, Value};

use crate::document::{MeshEdit, SourceDocument, TargetEdit};
use crate::identity::RigIdentity;
use crate::no_external;
use crate::pose::{pose_from_value, pose_to_value, PoseFileError};
use crate::posed::DEFAULT_MESH_NAME;
use crate::rig::{read_rig, write_rig_document, RigFileError, RiggedFace};

/// The library format version this crate writes and reads (`fatpadLibrary`).
pub const LIBRARY_VERSION: u32 = 1;

/// One saved expression: a name and a pose.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedPose {
    /// The expression's name (unique in its library; the morph target's and the
    /// animation's name in an exported `.glb`).
    pub name: String,
    /// Handle offsets, metres.
    pub pose: Pose,
}

/// A pose library: the face it was made on and its saved expressions, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseLibrary {
    /// The face the poses were made on.
    pub rig: RigIdentity,
    /// The saved expressions, in the order the user arranged them.
    pub poses: Vec<NamedPose>,
}

/// How a library fits a rig ([`PoseLibrary::for_rig`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RigMatch {
    /// Made on this face: same fingerprint, same handles.
    Same,
    /// Made on another face (or another topology of it) whose handles have exactly
    /// this rig's names: the poses apply by handle name.
    ByHandleName,
}

/// Why a library cannot be read or used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LibraryError {
    /// Not JSON at all.
    #[error("the pose library is not valid JSON: {0}")]
    Json(String),
    /// Not a fatpad pose library, or another version of it.
    #[error("not a fatpad pose library: {0}")]
    NotALibrary(String),
    /// A library of a newer (or unknown) format version.
    #[error("pose library version {found} is not supported (this version reads version {expected})")]
    Version {
        /// `fatpadLibrary` as found.
        found: u64,
        /// [`LIBRARY_VERSION`].
        expected: u32,
    },
    /// A field that is missing or of the wrong kind.
    #[error("pose library field {path}: {reason}")]
    Field {
        /// Where, e.g. `poses[2].name`.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A pose that cannot be read.
    #[error("pose library: pose {index} (\"{name}\"): {source}")]
    Pose {
        /// Its index in `poses`.
        index: usize,
        /// Its name.
        name: String,
        /// Why.
        #[source]
        source: PoseFileError,
    },
    /// Two poses of one name (a glTF export names morph targets and animations by it).
    #[error("pose library: two expressions are named \"{0}\"")]
    DuplicateName(String),
    /// A pose names a handle that the library's own face does not have.
    #[error("pose library: expression \"{pose}\" moves handle \"{handle}\", which the library's face does not have")]
    UnknownHandle {
        /// The pose's name.
        pose: String,
        /// The handle.
        handle: String,
    },
    /// The library was made for another face, whose handles are not this face's.
    #[error(
        "this pose library was made for another face ({theirs_vertices} vertices, {theirs_handles} handles); \
         this face has {ours_vertices} vertices and {ours_handles} handles{detail}: open the face it was made for"
    )]
    OtherFace {
        /// The library face's welded vertex count.
        theirs_vertices: usize,
        /// The library face's handle count.
        theirs_handles: usize,
        /// This face's welded vertex count.
        ours_vertices: usize,
        /// This face's handle count.
        ours_handles: usize,
        /// Which handle names differ (`, and "x", "y" … are not on it`).
        detail: String,
    },
    /// An expression named like one of the face's own morph targets.
    #[error("expression \"{0}\" has the name of one of the face's expression units: rename it")]
    NameTaken(String),
    /// The rig file cannot be read or written.
    #[error(transparent)]
    Rig(#[from] RigFileError),
    /// A pose the rig cannot deform (a handle it does not have).
    #[error("expression \"{name}\": {source}")]
    Deform {
        /// The expression.
        name: String,
        /// Why.
        #[source]
        source: fatpad_core::rig::RigError,
    },
}

fn field(path: impl Into<String>, reason: impl Into<String>) -> LibraryError {
    LibraryError::Field { path: path.into(), reason: reason.into() }
}

impl PoseLibrary {
    /// An empty library for `rig`.
    pub fn new(rig: &Rig) -> Self {
        Self { rig: RigIdentity::of(rig), poses: Vec::new() }
    }

    /// Reads a library file's text: version, the rig's identity, every pose (one
    /// parser with pose files; exact `f64`s), names unique and non-empty, every
    /// moved handle one of the library face's handles. Unknown keys are ignored.
    pub fn from_json(text: &str) -> Result<Self, LibraryError> {
        let value: Value = serde_json::from_str(text).map_err(|e| LibraryError::Json(e.to_string()))?;
        Self::from_value(&value)
    }

    /// [`PoseLibrary::from_json`] of parsed JSON.
    pub fn from_value(value: &Value) -> Result<Self, LibraryError> {
        let root = value.as_object().ok_or_else(|| LibraryError::NotALibrary("not a JSON object".into()))?;
        let version = root.get("fatpadLibrary").ok_or_else(|| {
            LibraryError::NotALibrary(if root.contains_key("handles") {
                "this is a single pose file (no \"fatpadLibrary\" key): open it as a pose".into()
            } else {
                "no \"fatpadLibrary\" version key".into()
            })
        })?;
        let found = version
            .as_u64()
            .ok_or_else(|| field("fatpadLibrary", format!("{version} is not a version number")))?;
        if found != u64::from(LIBRARY_VERSION) {
            return Err(LibraryError::Version { found, expected: LIBRARY_VERSION });
        }
        let rig = root.get("rig").ok_or_else(|| field("rig", "missing"))?;
        let rig = identity_from_value(rig)?;
        let known: HashSet<&str> = rig.handles.iter().map(String::as_str).collect();
        let poses_value = root.get("poses").ok_or_else(|| field("poses", "missing"))?;
        let list = poses_value.as_array().ok_or_else(|| field("poses", "not an array"))?;
        let mut poses = Vec::with_capacity(list.len());
        let mut names = HashSet::with_capacity(list.len());
        for (index, p) in list.iter().enumerate() {
            let name = p
                .get("name")
                .and_then(Value::as_str)
                .ok_or_else(|| field(format!("poses[{index}].name"), "missing or not a string"))?;
            if name.trim().is_empty() {
                return Err(field(format!("poses[{index}].name"), "empty"));
            }
            if !names.insert(name) {
                return Err(LibraryError::DuplicateName(name.to_string()));
            }
            let pose = pose_from_value(p, None).map_err(|source| LibraryError::Pose {
                index,
                name: name.to_string(),
                source,
            })?;
            if let Some(handle) = pose.offsets.keys().find(|h| !known.contains(h.as_str())) {
                return Err(LibraryError::UnknownHandle { pose: name.to_string(), handle: handle.clone() });
            }
            poses.push(NamedPose { name: name.to_string(), pose });
        }
        Ok(Self { rig, poses })
    }

    /// The library as JSON (`docs/library-format.md`), numbers in full `f64` precision.
    pub fn to_value(&self) -> Value {
        let poses: Vec<Value> = self
            .poses
            .iter()
            .map(|p| {
                let mut v = pose_to_value(&p.pose);
                v["name"] = json!(p.name);
                v
            })
            .collect();
        json!({"fatpadLibrary": LIBRARY_VERSION, "rig": self.rig.to_value(), "poses": poses})
    }

    /// [`PoseLibrary::to_value`] as text.
    pub fn to_json(&self) -> String {
        self.to_value().to_string()
    }

    /// The pose named `name`.
    pub fn get(&self, name: &str) -> Option<&Pose> {
        self.poses.iter().find(|p| p.name == name).map(|p| &p.pose)
    }

    /// This library for `rig`: unchanged when made on the same face; when its handle
    /// names are exactly the rig's (another topology or bake of the face), the same
    /// poses with the rig's identity ([`RigMatch::ByHandleName`]); else
    /// [`LibraryError::OtherFace`] saying which handles differ.
    pub fn for_rig(&self, rig: &Rig) -> Result<(PoseLibrary, RigMatch), LibraryError> {
        let ours = RigIdentity::of(rig);
        if !self.rig.same_handles(&ours) {
            let have: HashSet<&str> = ours.handles.iter().map(String::as_str).collect();
            let missing: Vec<String> = self
                .rig
                .handles
                .iter()
                .filter(|h| !have.contains(h.as_str()))
                .map(|h| format!("\"{h}\""))
                .collect();
            let detail = if missing.is_empty() {
                ", and handles the library's face lacks".to_string()
            } else {
                let shown: Vec<&str> = missing.iter().take(4).map(String::as_str).collect();
                let more = if missing.len() > 4 {
                    format!(" and {} more", missing.len() - 4)
                } else {
                    String::new()
                };
                format!(", and the library's handles {}{more} are not on it", shown.join(", "))
            };
            return Err(LibraryError::OtherFace {
                theirs_vertices: self.rig.welded_vertices,
                theirs_handles: self.rig.handles.len(),
                ours_vertices: ours.welded_vertices,
                ours_handles: ours.handles.len(),
                detail,
            });
        }
        let how = if self.rig == ours { RigMatch::Same } else { RigMatch::ByHandleName };
        Ok((PoseLibrary { rig: ours, poses: self.poses.clone() }, how))
    }
}

fn identity_from_value(v: &Value) -> Result<RigIdentity, LibraryError> {
    let count = |key: &str| {
        v.get(key)
            .and_then(Value::as_u64)
            .and_then(|n| usize::try_from(n).ok())
            .ok_or_else(|| field(format!("rig.{key}"), "missing or not a non-negative integer"))
    };
    let handles = v
        .get("handles")
        .and_then(Value::as_array)
        .ok_or_else(|| field("rig.handles", "missing or not an array"))?
        .iter()
        .enumerate()
        .map(|(i, h)| {
            h.as_str().map(str::to_string).ok_or_else(|| field(format!("rig.handles[{i}]"), "not a string"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let fingerprint = v
        .get("fingerprint")
        .and_then(Value::as_str)
        .ok_or_else(|| field("rig.fingerprint", "missing or not a string"))?
        .to_string();
    Ok(RigIdentity {
        handles,
        welded_vertices: count("weldedVertices")?,
        triangles: count("triangles")?,
        fingerprint,
    })
}

/// A library exported as glTF ([`write_library_glb`]).
#[derive(Clone, Debug, PartialEq)]
pub struct LibraryGlb {
    /// The `.glb` bytes.
    pub glb: Vec<u8>,
    /// How the library fitted the rig.
    pub matched: RigMatch,
    /// Extensions of the rig file that were dropped (see [`crate::document`]).
    pub dropped_extensions: Vec<String>,
}

/// The rig file `rig_glb` (bytes of a `.glb` or self-contained `.gltf`) with every
/// expression of `library` as a morph target named after it (sparse where smaller;
/// weight 0) after the face's own targets, and one animation per expression, named
/// after it, whose weights go 0 → 1 (0 s → 0.5 s) and hold to 1.5 s — what
/// `<model-viewer animation-name>` and three.js `AnimationMixer` play. Everything
/// else of the rig file is kept (the rig too, so fatpad opens the file), and the
/// library itself is stored in the mesh's `extras.fatpadLibrary`. The poses deform
/// with Fat Pad cages. Bytes in, bytes out: the page calls it too.
pub fn write_library_glb(rig_glb: &[u8], library: &PoseLibrary) -> Result<LibraryGlb, LibraryError> {
    let source = SourceDocument::parse(rig_glb, &no_external).map_err(RigFileError::from)?;
    let (face, rig) = read_rig(rig_glb, &no_external)?;
    write_library_document(&source, &face, &rig, library)
}

/// [`write_library_glb`] of a rig file already read: its document, face and rig.
pub fn write_library_document(
    source: &SourceDocument,
    face: &RiggedFace,
    rig: &Rig,
    library: &PoseLibrary,
) -> Result<LibraryGlb, LibraryError> {
    let (library, matched) = library.for_rig(rig)?;
    let taken = face.targets.len();
    let mut targets = Vec::with_capacity(library.poses.len());
    let mut clips = Vec::with_capacity(library.poses.len());
    for (i, p) in library.poses.iter().enumerate() {
        if face.targets.iter().any(|(n, _)| *n == p.name) {
            return Err(LibraryError::NameTaken(p.name.clone()));
        }
        let welded =
            rig.deform(&p.pose).map_err(|source| LibraryError::Deform { name: p.name.clone(), source })?;
        let deltas = face
            .render_to_welded
            .iter()
            .zip(&face.positions)
            .map(|(&w, &r)| welded.get(w as usize).map_or(fatpad_core::DVec3::ZERO, |&q| q - r))
            .collect();
        targets.push((p.name.clone(), deltas, 0.0));
        clips.push((p.name.clone(), taken + i));
    }
    let edit = MeshEdit {
        mesh: source.rig_mesh(),
        targets: TargetEdit::Append(targets),
        default_name: Some(DEFAULT_MESH_NAME.into()),
        weight_clips: clips,
        mesh_extras: vec![("fatpadLibrary".into(), library.to_value())],
        ..MeshEdit::default()
    };
    let written = write_rig_document(source, &edit, face, rig)?;
    Ok(LibraryGlb { glb: written.glb, matched, dropped_extensions: written.dropped_extensions })
}
