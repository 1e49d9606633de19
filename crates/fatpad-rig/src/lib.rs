//! Rigging a head of any topology (docs/transfer.md), from bytes to bytes: the fat pad
//! template on the default face, the head the user brings, the registration, the
//! transfer of pads, handles, borders and expression units onto the head's own
//! vertices, the bake there, and the rig mapped back into the file's frame.
//!
//! Shared by `fatpad rig` (which reads files and draws a progress bar) and the page's
//! worker (which receives bytes and posts progress). No file I/O, no clock, no
//! threads: builds for wasm32. Errors are typed ([`RigError`]), one readable line each.
//! Progress goes through a callback that names the stage ([`RigStage`]) and may answer
//! [`Flow::Cancel`]. The core reports inside its long steps (every ICP step of the frame
//! fit and of the non-rigid fit, each pad of the transfer, each round of a cage's
//! construction, each handle's weights, each hundredth of a cage's coordinates), so
//! reports come at least every ~50 ms of native CPU time on any head (the longest
//! stretch is one sparse factorisation of the non-rigid fit, whose size is the
//! template's; `tests/progress.rs` holds it under 100 ms); a cancel stops the core at
//! the step it was answered from, with [`RigError::Cancelled`], and no report follows.

pub mod face;
pub mod frame;
pub mod pipeline;
pub mod template;

pub use face::{
    face_from, load_face_bytes, load_head, load_head_mesh, pad_specs, FaceInput, Head, HeadMesh, MeshChoice,
};
pub use frame::FileFrame;
pub use pipeline::{
    parse_landmarks, propose_landmarks, report_json, rig_glb, rig_head, stored_frame, stored_landmarks,
    template_landmarks, Fit, LandmarksProblem, Proposal, RigResult, TemplateRig, TINY_PAD,
};
pub use template::{Template, TemplateError};

use fatpad_core::register::{RegisterError, RegisterStage};
use fatpad_core::rig::BakeStage;

/// Why a head could not be rigged (or a face read). One line each, naming the file
/// (its label) or the step.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// The fat pad template is unusable.
    #[error("{0}")]
    Template(#[from] TemplateError),
    /// A file could not be read as a model.
    #[error("cannot read {label}: {source}")]
    Import {
        /// The file.
        label: String,
        /// Why.
        #[source]
        source: fatpad_gltf::ImportError,
    },
    /// The glTF mesh named could not be read.
    #[error("{label}: {source}")]
    Mesh {
        /// The file.
        label: String,
        /// Why.
        #[source]
        source: fatpad_gltf::ImportError,
    },
    /// Part of a face or rig file is broken.
    #[error("{label}: {what}: {source}")]
    RigFile {
        /// The file.
        label: String,
        /// Which part.
        what: &'static str,
        /// Why.
        #[source]
        source: fatpad_gltf::RigFileError,
    },
    /// A face for `fatpad bake` without its HM08 vertex map.
    #[error("{label} has no base.obj vertex map (attribute _FATPAD_BASE_VERTEX or mesh.extras.fatpad.baseVertexAccessor): make faces with `fatpad face`")]
    NoBaseVertexMap {
        /// The file.
        label: String,
    },
    /// The glTF document could not be kept.
    #[error("cannot read {label}: {source}")]
    Document {
        /// The file.
        label: String,
        /// Why.
        #[source]
        source: fatpad_gltf::DocumentError,
    },
    /// Neither glTF nor OBJ.
    #[error("{label}: neither glTF nor OBJ")]
    NotAModel {
        /// The file.
        label: String,
    },
    /// A mesh name was given for an OBJ.
    #[error("--mesh picks a glTF mesh; {label} is an OBJ")]
    MeshNameOnObj {
        /// The file.
        label: String,
    },
    /// A glTF file without a mesh.
    #[error("{label} has no mesh")]
    NoMesh {
        /// The file.
        label: String,
    },
    /// Landmarks that cannot be used.
    #[error("{0}")]
    Landmarks(String),
    /// The template could not be fitted onto the head (not a head, no front, broken).
    #[error(transparent)]
    Register(#[from] RegisterError),
    /// The template's rig could not be carried over.
    #[error(transparent)]
    Transfer(#[from] fatpad_core::transfer::TransferError),
    /// The bake on the head failed.
    #[error(transparent)]
    Bake(#[from] fatpad_core::rig::RigError),
    /// The rig file could not be written.
    #[error("{0}")]
    Write(#[from] fatpad_gltf::RigFileError),
    /// An image the head's glTF names by URI could not be read, so the rig file
    /// (one self-contained `.glb`) cannot carry it.
    #[error("{label}: image {image} (\"{uri}\") cannot be read ({why}): the rig file would not be self-contained; put it beside the .gltf or use a .glb")]
    Image {
        /// The file.
        label: String,
        /// The image's index.
        image: usize,
        /// Its URI as written.
        uri: String,
        /// Why it was not read.
        why: String,
    },
    /// The progress callback answered [`Flow::Cancel`].
    #[error("cancelled")]
    Cancelled,
}

/// A step of [`rig_head`], as a progress bar names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RigStage {
    /// The registration (frame, non-rigid ICP, landmarks).
    Register(RegisterStage),
    /// Carrying pads, handles, borders and units onto the head's vertices.
    Transfer,
    /// The bake on the head (cages, weights, coordinates).
    Bake(BakeStage),
    /// Mapping the rig back into the file's frame.
    MapBack,
}

impl RigStage {
    /// A short name for a progress bar or the page.
    pub fn label(self) -> &'static str {
        match self {
            Self::Register(s) => s.label(),
            Self::Transfer => "transfer",
            Self::Bake(BakeStage::Cages) => "cages",
            Self::Bake(BakeStage::Weights) => "weights",
            Self::Bake(BakeStage::Coordinates) => "coordinates",
            Self::MapBack => "map back",
        }
    }

    /// Where the stage starts in the whole run, as a fraction of it (a rough share of the
    /// time each takes natively on a 20k-vertex head; for an overall progress bar).
    pub fn span(self) -> (f64, f64) {
        match self {
            Self::Register(RegisterStage::Frame) => (0.0, 0.1),
            Self::Register(RegisterStage::NonRigid) => (0.1, 0.55),
            Self::Register(RegisterStage::Finish) => (0.55, 0.6),
            Self::Transfer => (0.6, 0.65),
            Self::Bake(BakeStage::Cages) => (0.65, 0.7),
            Self::Bake(BakeStage::Weights) => (0.7, 0.85),
            Self::Bake(BakeStage::Coordinates) => (0.85, 0.98),
            Self::MapBack => (0.98, 1.0),
        }
    }
}

/// One progress report: the stage and how far into it (`done` of `total` steps).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// The stage.
    pub stage: RigStage,
    /// Steps done in the stage.
    pub done: usize,
    /// Steps in the stage (at least 1).
    pub total: usize,
}

impl Progress {
    /// The fraction of the whole run done, in [0, 1].
    pub fn overall(&self) -> f64 {
        let (a, b) = self.stage.span();
        let f = if self.total == 0 { 0.0 } else { (self.done as f64 / self.total as f64).clamp(0.0, 1.0) };
        a + (b - a) * f
    }
}

/// What a progress callback answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// Stop at the next check with [`RigError::Cancelled`].
    Cancel,
}
