//! Editor state of fatpad: what a person edits, independent of any screen.
//!
//! A [`Document`] owns the [`Rig`](fatpad_core::rig::Rig), the current
//! [`Pose`](fatpad_core::rig::Pose) and its [`History`]. Handles are dragged by their point on
//! the skin (direct manipulation through `Rig::solve_handle`); a gesture — one or several
//! handles held at once, from the first press to the last release — is one undo step. Symmetry
//! mirrors a drag onto the handle's twin in x. Poses are read and written as the JSON of
//! `fatpad pose --pose` ([`pose_file`]).
//!
//! Conventions of `fatpad-core`: +Y up, +Z toward the viewer, metres, model space; the mirror
//! plane is x = 0. No I/O, no clock (elapsed time comes from the caller), no platform.

mod document;
mod error;
mod history;
pub mod library;
pub mod pose_file;

pub use document::{Document, SessionStats};
pub use error::EditError;
pub use history::{History, HISTORY_LIMIT};
pub use library::{Library, LibraryError, SavedPose};
pub use pose_file::{pose_from_json, pose_to_json, PoseFileError};

/// The committed rig of the default face (`public/rig.glb`, `scripts/rig/regenerate.sh`): the
/// unit tests' rig.
#[cfg(test)]
pub(crate) fn default_rig() -> fatpad_core::rig::Rig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/rig.glb");
    let bytes = std::fs::read(path).expect("public/rig.glb (scripts/rig/regenerate.sh)");
    fatpad_gltf::rig::read_rig_glb(&bytes).expect("a valid rig").1
}
