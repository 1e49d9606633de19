//! The pose library: named poses saved from the document, applied back as one undo step,
//! renamed, deleted, reordered, and blended in at an intensity.
//!
//! A saved expression is a [`Pose`] (handle offsets). Because a pose deforms the face linearly
//! in its offsets (`V0 + Σ W_h Δ_h`, the paper's eq. 2 per pad), an expression at intensity
//! `w` layered on a base pose is exactly the pose `base + w · saved`: the blend slider is a
//! blendshape weight, 0 leaves the pose as it was, 1 adds the expression, 1.5 exaggerates it.
//!
//! The file format (versioned, with the rig's identity) is the business of the caller; this
//! module is the in-memory model and is pure.

use fatpad_core::rig::Pose;
use glam::DVec3;

use crate::document::Document;
use crate::error::EditError;
pub use crate::error::{LibraryError, MAX_EXPRESSIONS, MAX_NAME_CHARS};

/// Highest blend intensity: 150 %.
pub const MAX_INTENSITY: f64 = 1.5;

/// One saved expression.
#[derive(Clone, Debug, PartialEq)]
pub struct SavedPose {
    /// Its name, unique in the library (trimmed, 1 to [`MAX_NAME_CHARS`] characters).
    pub name: String,
    /// The handle offsets (handles at rest left out).
    pub pose: Pose,
}

/// A blend slider held down: the pose when the gesture began and the expression blended in.
#[derive(Clone, Debug, PartialEq)]
struct Blend {
    /// The expression's name and pose when the slider was pressed (a rename or delete meanwhile
    /// does not change what the gesture blends).
    name: String,
    saved: Pose,
    base: Pose,
    intensity: f64,
}

/// The saved expressions of one face, in the order the strip shows them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Library {
    entries: Vec<SavedPose>,
    blend: Option<Blend>,
}

/// `name` trimmed, or why it cannot name an expression.
pub fn check_name(name: &str) -> Result<String, LibraryError> {
    let name = name.trim();
    if name.is_empty() {
        return Err(LibraryError::EmptyName);
    }
    if name.chars().count() > MAX_NAME_CHARS {
        return Err(LibraryError::NameTooLong(name.chars().take(24).collect()));
    }
    if name.chars().any(char::is_control) {
        return Err(LibraryError::ControlCharacter(name.to_owned()));
    }
    Ok(name.to_owned())
}

impl Library {
    /// A library of `entries` (in this order), checked: names valid and unique, at most
    /// [`MAX_EXPRESSIONS`].
    pub fn from_entries(entries: Vec<SavedPose>) -> Result<Self, LibraryError> {
        let mut library = Self::default();
        for entry in entries {
            library.save(&entry.name, entry.pose)?;
        }
        Ok(library)
    }

    /// The expressions, in strip order.
    pub fn entries(&self) -> &[SavedPose] {
        &self.entries
    }

    /// Number of expressions.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Position of the expression named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.entries.iter().position(|e| e.name == name)
    }

    /// The expression at `index`.
    pub fn get(&self, index: usize) -> Result<&SavedPose, LibraryError> {
        self.entries.get(index).ok_or(LibraryError::NoExpression(index))
    }

    /// "Expression N" for the first N ≥ `len + 1` that no expression has (what the save
    /// button proposes).
    pub fn default_name(&self) -> String {
        (self.entries.len() + 1..)
            .map(|n| format!("Expression {n}"))
            .find(|name| self.index_of(name).is_none())
            .unwrap_or_default()
    }

    /// Saves `pose` under `name` at the end of the strip; returns its position.
    pub fn save(&mut self, name: &str, mut pose: Pose) -> Result<usize, LibraryError> {
        let name = check_name(name)?;
        if self.index_of(&name).is_some() {
            return Err(LibraryError::DuplicateName(name));
        }
        if self.entries.len() >= MAX_EXPRESSIONS {
            return Err(LibraryError::Full);
        }
        pose.offsets.retain(|_, d| *d != DVec3::ZERO);
        self.entries.push(SavedPose { name, pose });
        Ok(self.entries.len() - 1)
    }

    /// Renames the expression at `index` (to its own name: nothing happens).
    pub fn rename(&mut self, index: usize, name: &str) -> Result<(), LibraryError> {
        let name = check_name(name)?;
        self.get(index)?;
        if self.index_of(&name).is_some_and(|other| other != index) {
            return Err(LibraryError::DuplicateName(name));
        }
        self.entries[index].name = name;
        Ok(())
    }

    /// Deletes the expression at `index` and returns it. A blend in progress goes on with the
    /// pose it started with.
    pub fn delete(&mut self, index: usize) -> Result<SavedPose, LibraryError> {
        self.get(index)?;
        Ok(self.entries.remove(index))
    }

    /// Moves the expression at `from` to position `to` (the others shift), as a drag in the
    /// strip or its arrow buttons do. `to` past the end means the end.
    pub fn move_to(&mut self, from: usize, to: usize) -> Result<(), LibraryError> {
        self.get(from)?;
        let to = to.min(self.entries.len() - 1);
        let entry = self.entries.remove(from);
        self.entries.insert(to, entry);
        Ok(())
    }

    /// Applies the expression at `index` to `doc` as one undoable step (none when the pose is
    /// that already). Returns whether the pose changed. A pose saved from another version of
    /// the face that names a handle this rig lacks is refused and `doc` is unchanged.
    pub fn apply(&self, index: usize, doc: &mut Document) -> Result<bool, EditError> {
        let pose = self.get(index).map_err(EditError::Library)?.pose.clone();
        doc.set_pose(pose)
    }

    /// Starts a blend gesture (the slider pressed) of the expression at `index` over the pose
    /// `doc` has now. Another blend in progress ends first (as its own step).
    pub fn begin_blend(&mut self, index: usize, doc: &mut Document) -> Result<(), EditError> {
        let entry = self.get(index).map_err(EditError::Library)?.clone();
        if self.blend.is_some() {
            self.end_blend(doc);
        }
        doc.end_all_drags();
        self.blend =
            Some(Blend { name: entry.name, saved: entry.pose, base: doc.pose().clone(), intensity: 0.0 });
        Ok(())
    }

    /// Moves the blend slider: the pose becomes `base + intensity · saved`, `intensity`
    /// clamped to [0, [`MAX_INTENSITY`]]. Not an undo step by itself (see `end_blend`).
    /// Returns the intensity used.
    pub fn blend_to(&mut self, intensity: f64, doc: &mut Document) -> Result<f64, EditError> {
        if !intensity.is_finite() {
            return Err(EditError::Library(LibraryError::NotFinite));
        }
        let blend = self.blend.as_mut().ok_or(EditError::Library(LibraryError::NoBlend))?;
        let w = intensity.clamp(0.0, MAX_INTENSITY);
        let mut pose = blend.base.clone();
        for (name, d) in &blend.saved.offsets {
            *pose.offsets.entry(name.clone()).or_insert(DVec3::ZERO) += w * *d;
        }
        doc.restore_pose(pose)?;
        blend.intensity = w;
        Ok(w)
    }

    /// The name of the expression being blended and the intensity reached, while the slider
    /// is held.
    pub fn blending(&self) -> Option<(&str, f64)> {
        self.blend.as_ref().map(|b| (b.name.as_str(), b.intensity))
    }

    /// Lets go of the blend slider: the gesture becomes one undo step (none when the pose did
    /// not change). Returns whether it changed.
    pub fn end_blend(&mut self, doc: &mut Document) -> bool {
        match self.blend.take() {
            Some(blend) => doc.commit_gesture(blend.base),
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fatpad_core::rig::Rig;

    fn rig() -> Rig {
        crate::default_rig()
    }

    fn pose(entries: &[(&str, [f64; 3])]) -> Pose {
        let mut pose = Pose::default();
        for (name, d) in entries {
            pose.offsets.insert((*name).to_owned(), DVec3::from_array(*d));
        }
        pose
    }

    fn names(library: &Library) -> Vec<&str> {
        library.entries().iter().map(|e| e.name.as_str()).collect()
    }

    #[test]
    fn save_rename_delete_and_reorder_keep_names_unique_and_in_strip_order() {
        let mut library = Library::default();
        assert_eq!(library.default_name(), "Expression 1");
        assert_eq!(library.save("  smile ", pose(&[("brow.L.outer", [0.0, 0.003, 0.0])])), Ok(0));
        assert_eq!(library.save("frown", Pose::default()), Ok(1));
        assert_eq!(library.save("smile", Pose::default()), Err(LibraryError::DuplicateName("smile".into())));
        assert_eq!(library.save("   ", Pose::default()), Err(LibraryError::EmptyName));
        assert!(matches!(library.save("a\nb", Pose::default()), Err(LibraryError::ControlCharacter(_))));
        assert!(matches!(library.save(&"x".repeat(65), Pose::default()), Err(LibraryError::NameTooLong(_))));
        library.save(&"é".repeat(64), Pose::default()).expect("64 characters (128 bytes) fit");
        assert_eq!(library.default_name(), "Expression 4");
        library.save("Expression 4", Pose::default()).expect("unique");
        assert_eq!(library.default_name(), "Expression 5");
        assert_eq!(library.len(), 4);

        library.rename(1, "sad").expect("rename");
        library.rename(1, "sad").expect("its own name");
        assert_eq!(library.rename(1, "smile"), Err(LibraryError::DuplicateName("smile".into())));
        assert_eq!(library.rename(9, "x"), Err(LibraryError::NoExpression(9)));
        library.delete(2).expect("delete");
        assert_eq!(names(&library), ["smile", "sad", "Expression 4"]);

        library.move_to(0, 2).expect("to the end");
        assert_eq!(names(&library), ["sad", "Expression 4", "smile"]);
        library.move_to(2, 0).expect("to the front");
        assert_eq!(names(&library), ["smile", "sad", "Expression 4"]);
        library.move_to(0, 99).expect("past the end means the end");
        assert_eq!(names(&library), ["sad", "Expression 4", "smile"]);
        assert_eq!(library.move_to(3, 0), Err(LibraryError::NoExpression(3)));
        assert_eq!(library.index_of("smile"), Some(2));
        // A saved pose drops handles at rest.
        let mut with_zero = pose(&[("brow.L.outer", [0.0, 0.001, 0.0])]);
        with_zero.offsets.insert("brow.R.outer".into(), DVec3::ZERO);
        library.save("z", with_zero).expect("save");
        assert_eq!(library.get(3).expect("z").pose.offsets.len(), 1);
        let copy = Library::from_entries(library.entries().to_vec()).expect("valid entries");
        assert_eq!(copy.entries(), library.entries());
        let twice = [library.entries()[0].clone(), library.entries()[0].clone()].to_vec();
        assert!(matches!(Library::from_entries(twice), Err(LibraryError::DuplicateName(_))));
    }

    #[test]
    fn applying_a_saved_expression_is_one_undo_step() {
        let mut doc = Document::new(rig());
        let mut library = Library::default();
        let smile = pose(&[("brow.L.outer", [0.0, 0.004, 0.0]), ("brow.R.outer", [0.0, 0.004, 0.0])]);
        library.save("smile", smile.clone()).expect("save");
        assert!(library.apply(0, &mut doc).expect("apply"));
        assert_eq!(doc.pose(), &smile);
        assert_eq!(doc.history().undo_len(), 1);
        assert!(!library.apply(0, &mut doc).expect("again"), "already that pose: no step");
        assert_eq!(doc.history().undo_len(), 1);
        assert!(doc.undo());
        assert_eq!(doc.pose(), &Pose::default());
        assert!(matches!(library.apply(5, &mut doc), Err(EditError::Library(LibraryError::NoExpression(5)))));
        // An expression from another version of the face naming an unknown handle.
        library.save("stale", pose(&[("no.such.handle", [0.0, 0.001, 0.0])])).expect("save");
        assert!(library.apply(1, &mut doc).is_err());
        assert_eq!(doc.pose(), &Pose::default());
    }

    #[test]
    fn a_blend_gesture_layers_the_expression_at_its_intensity_and_is_one_undo_step() {
        let mut doc = Document::new(rig());
        let base = pose(&[("brow.L.outer", [0.0, 0.002, 0.0])]);
        doc.set_pose(base.clone()).expect("base");
        let steps = doc.history().undo_len();
        let mut library = Library::default();
        let smile = pose(&[("brow.L.outer", [0.0, 0.004, 0.0]), ("brow.R.outer", [0.001, 0.0, 0.0])]);
        library.save("smile", smile).expect("save");
        library.begin_blend(0, &mut doc).expect("begin");
        for (w, expected_y, expected_x) in [(0.5, 0.004, 0.0005), (1.0, 0.006, 0.001), (9.0, 0.008, 0.0015)] {
            let used = library.blend_to(w, &mut doc).expect("blend");
            assert_eq!(used, w.min(MAX_INTENSITY));
            assert!((doc.pose().offsets["brow.L.outer"].y - expected_y).abs() < 1e-15);
            assert!((doc.pose().offsets["brow.R.outer"].x - expected_x).abs() < 1e-15);
        }
        assert_eq!(library.blending(), Some(("smile", MAX_INTENSITY)));
        assert!(matches!(
            library.blend_to(f64::NAN, &mut doc),
            Err(EditError::Library(LibraryError::NotFinite))
        ));
        assert_eq!(doc.history().undo_len(), steps, "moving the slider is no step by itself");
        // The blend is linear in the offsets, so the face is rest + 1.5 · saved + base exactly
        // as the rig deforms it.
        let posed = doc.deform();
        assert!(library.end_blend(&mut doc));
        assert_eq!(doc.history().undo_len(), steps + 1, "one step per slider gesture");
        assert_eq!(doc.deform(), posed);
        assert!(doc.undo());
        assert_eq!(doc.pose(), &base);

        // Back to 0 within the gesture: no step.
        library.begin_blend(0, &mut doc).expect("begin");
        library.blend_to(0.7, &mut doc).expect("blend");
        library.blend_to(-3.0, &mut doc).expect("clamped to 0");
        assert_eq!(doc.pose(), &base);
        assert!(!library.end_blend(&mut doc));
        assert_eq!(doc.history().undo_len(), steps);
        assert!(matches!(library.blend_to(1.0, &mut doc), Err(EditError::Library(LibraryError::NoBlend))));

        // Deleting the expression being blended: the gesture goes on with what it started with.
        library.begin_blend(0, &mut doc).expect("begin");
        library.blend_to(1.0, &mut doc).expect("blend");
        library.delete(0).expect("delete");
        library.blend_to(0.5, &mut doc).expect("blend on");
        assert!((doc.pose().offsets["brow.L.outer"].y - 0.004).abs() < 1e-15);
        assert!(library.end_blend(&mut doc));
        assert_eq!(doc.history().undo_len(), steps + 1);
    }
}
