//! Why an edit was refused ([`EditError`], [`LibraryError`]), and the library's limits those
//! errors name. Apart from the document and the library, so that neither imports the other
//! for its errors.

use fatpad_core::rig::RigError;

use crate::pose_file::PoseFileError;

/// Longest name accepted, in characters (a name becomes a glTF morph target and an
/// animation name; a strip of thumbnails shows a few words).
pub const MAX_NAME_CHARS: usize = 64;

/// Most expressions one library holds (the strip, the export and localStorage stay small).
pub const MAX_EXPRESSIONS: usize = 256;

/// Why an edit was refused. The document is left as it was.
#[derive(Debug, thiserror::Error)]
pub enum EditError {
    /// A handle index past the rig's handles.
    #[error("no handle number {0}")]
    NoHandle(usize),
    /// `drag_to` for a handle that is not held.
    #[error("handle `{0}` is not being dragged")]
    NotDragging(String),
    /// A drag target that is NaN or infinite.
    #[error("the drag target of `{0}` is not finite")]
    NotFinite(String),
    /// The rig refused the pose (an unknown handle or a non-finite offset).
    #[error(transparent)]
    Rig(#[from] RigError),
    /// A pose file that cannot be used.
    #[error(transparent)]
    PoseFile(#[from] PoseFileError),
    /// A pose library edit that cannot be made.
    #[error(transparent)]
    Library(#[from] LibraryError),
    /// Plain GC asked for before its baseline was handed in ([`Document::set_baseline`]).
    #[error("the plain-GC coordinates are not computed yet")]
    NoBaseline,
    /// Plain GC could not deform the pose; the document went back to Fat Pad cages.
    #[error("Plain GC could not deform this pose ({0}); back to Fat Pad cages.")]
    GcFailed(String),
}

/// Why a library edit was refused. The library and the document are left as they were.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LibraryError {
    /// An empty (or blank) name.
    #[error("an expression needs a name")]
    EmptyName,
    /// A name longer than [`MAX_NAME_CHARS`].
    #[error("the name “{0}…” is longer than {MAX_NAME_CHARS} characters")]
    NameTooLong(String),
    /// A name with a control character (a newline, a tab).
    #[error("the name {0:?} has a control character")]
    ControlCharacter(String),
    /// Another expression already has this name (names identify morph targets and animations).
    #[error("there is already an expression named “{0}”")]
    DuplicateName(String),
    /// No expression at this position.
    #[error("no expression number {0}")]
    NoExpression(usize),
    /// The library is full.
    #[error("the library holds at most {MAX_EXPRESSIONS} expressions")]
    Full,
    /// An intensity that is not a finite number.
    #[error("the intensity is not a finite number")]
    NotFinite,
    /// `blend_to` or `end_blend` without `begin_blend`.
    #[error("no blend is in progress")]
    NoBlend,
}
