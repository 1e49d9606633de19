//! Bounded undo/redo of whole poses.

use std::collections::VecDeque;

use fatpad_core::rig::Pose;

/// Undo steps kept; older ones are dropped first. A pose is a few dozen offsets, so 256 full
/// snapshots cost well under a megabyte and make undo exact by construction.
pub const HISTORY_LIMIT: usize = 256;

/// Snapshots of the poses before each edit (undo) and after each undone edit (redo).
#[derive(Clone, Debug, Default)]
pub struct History {
    undo: VecDeque<Pose>,
    redo: Vec<Pose>,
}

impl History {
    /// Records `before`, the pose an edit replaced. A new edit forgets what was undone.
    pub fn record(&mut self, before: Pose) {
        if self.undo.len() == HISTORY_LIMIT {
            self.undo.pop_front();
        }
        self.undo.push_back(before);
        self.redo.clear();
    }

    /// Steps back from `current`: the pose to show, or `None` when there is nothing to undo.
    pub fn undo(&mut self, current: &Pose) -> Option<Pose> {
        let before = self.undo.pop_back()?;
        self.redo.push(current.clone());
        Some(before)
    }

    /// Steps forward again from `current`, or `None` when nothing was undone.
    pub fn redo(&mut self, current: &Pose) -> Option<Pose> {
        let after = self.redo.pop()?;
        if self.undo.len() == HISTORY_LIMIT {
            self.undo.pop_front();
        }
        self.undo.push_back(current.clone());
        Some(after)
    }

    /// Number of steps that can be undone.
    pub fn undo_len(&self) -> usize {
        self.undo.len()
    }

    /// Number of steps that can be redone.
    pub fn redo_len(&self) -> usize {
        self.redo.len()
    }

    /// Forgets everything (a new model was opened).
    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
    }
}
