//! The document: rig, pose, history, drags in progress and the session's figures.

use std::collections::BTreeMap;

use fatpad_core::deformer::{Deformer, Mode};
use fatpad_core::rig::{GcBaseline, Pose, Rig};
use glam::DVec3;

use crate::error::EditError;
use crate::history::History;
use crate::pose_file::{pose_from_json, pose_to_json, PoseFileError};

/// What the paper's user study counted, for one session.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SessionStats {
    /// Seconds since the session started, as passed by the caller.
    pub seconds: f64,
    /// Handle drags that moved something (a two-handle gesture counts two).
    pub manipulations: u32,
    /// Undo steps taken.
    pub undos: u32,
    /// Redo steps taken.
    pub redos: u32,
}

/// One handle held by a pointer.
#[derive(Clone, Copy, Debug, Default)]
struct Drag {
    /// Whether the pose changed since the press.
    moved: bool,
}

/// An open face being posed.
#[derive(Debug)]
pub struct Document {
    rig: Rig,
    pose: Pose,
    history: History,
    symmetry: bool,
    /// Handles held now, by index.
    drags: BTreeMap<usize, Drag>,
    /// The pose when the current gesture began (first handle pressed).
    gesture_start: Option<Pose>,
    manipulations: u32,
    undos: u32,
    redos: u32,
    /// The plain-GC baseline, once computed (it takes seconds) and handed in.
    baseline: Option<GcBaseline>,
    /// The deformation in use; plain GC only with a baseline.
    mode: Mode,
}

impl Document {
    /// A document at the rest pose, symmetry off, empty history.
    pub fn new(rig: Rig) -> Self {
        Self {
            rig,
            pose: Pose::default(),
            history: History::default(),
            symmetry: false,
            drags: BTreeMap::new(),
            gesture_start: None,
            manipulations: 0,
            undos: 0,
            redos: 0,
            baseline: None,
            mode: Mode::FatPad,
        }
    }

    /// The deformation in use, with its data: everything that poses, drags or draws cages
    /// goes through it.
    pub fn deformer(&self) -> Deformer<'_> {
        Deformer::new(self.mode, self.baseline.as_ref())
    }

    /// The deformation in use.
    pub fn mode(&self) -> Mode {
        self.deformer().mode()
    }

    /// Whether the plain-GC baseline is there to switch to.
    pub fn has_baseline(&self) -> bool {
        self.baseline.is_some()
    }

    /// Hands in the plain-GC baseline of this rig (computed elsewhere: it takes seconds).
    pub fn set_baseline(&mut self, baseline: GcBaseline) {
        self.baseline = Some(baseline);
    }

    /// Switches the deformation (a view setting, not an edit: the pose stays, no undo step).
    /// Plain GC needs its baseline first ([`EditError::NoBaseline`], nothing changed).
    pub fn set_mode(&mut self, mode: Mode) -> Result<(), EditError> {
        if mode == Mode::Gc && self.baseline.is_none() {
            return Err(EditError::NoBaseline);
        }
        self.mode = mode;
        Ok(())
    }

    /// The rig being posed.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The current pose.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// The undo/redo history.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The posed face (welded vertices) with Fat Pad cages, `Rig::deform` of the current pose,
    /// whatever the mode (what the library's saved poses and exports bake).
    pub fn deform(&self) -> Vec<DVec3> {
        // The pose only ever holds known handles and finite offsets (checked on every way in).
        self.rig.deform(&self.pose).unwrap_or_else(|_| self.rig.rest.clone())
    }

    /// The posed face under the deformation in use. When plain GC cannot deform the pose (a
    /// coordinate or an offset overflowing to a non-finite position), the document goes back
    /// to Fat Pad cages and gives their face with [`EditError::GcFailed`]: it never shows one
    /// deformation while claiming the other.
    pub fn deform_shown(&mut self) -> (Vec<DVec3>, Option<EditError>) {
        if self.mode() == Mode::FatPad {
            return (self.deform(), None);
        }
        match self.deformer().deform(&self.rig, &self.pose) {
            Ok(welded) if welded.iter().all(|p| p.is_finite()) => (welded, None),
            failed => {
                let why =
                    failed.err().map_or_else(|| "a vertex went to infinity".to_owned(), |e| e.to_string());
                self.mode = Mode::FatPad;
                (self.deform(), Some(EditError::GcFailed(why)))
            }
        }
    }

    /// Where handle `h`'s point on the skin is now, under the deformation in use.
    pub fn skin_point(&self, h: usize) -> Option<DVec3> {
        (h < self.rig.grab_count())
            .then(|| self.deformer().skin_point(&self.rig, &self.pose, h).ok())
            .flatten()
    }

    /// The cage(s) of the deformation in use at rest, and their vertices under the current
    /// pose, cage by cage ([`Deformer::posed_cages`]).
    pub fn posed_cages(&self) -> Vec<(&fatpad_core::green::Cage, Vec<DVec3>)> {
        let deformer = self.deformer();
        let cages = deformer.cages(&self.rig);
        // The pose holds only known handles (checked on every way in); at rest if not.
        let posed = deformer
            .posed_cages(&self.rig, &self.pose)
            .unwrap_or_else(|_| cages.iter().map(|c| c.vertices().to_vec()).collect());
        cages.into_iter().zip(posed).collect()
    }

    /// Whether moving a handle also moves its twin, mirrored in x.
    pub fn symmetry(&self) -> bool {
        self.symmetry
    }

    /// Turns symmetry on or off (a setting, not an edit: not in the history).
    pub fn set_symmetry(&mut self, on: bool) {
        self.symmetry = on;
    }

    /// Handles held now, by index.
    pub fn dragged(&self) -> impl Iterator<Item = usize> + '_ {
        self.drags.keys().copied()
    }

    /// Whether handle `h` is held.
    pub fn is_dragging(&self, h: usize) -> bool {
        self.drags.contains_key(&h)
    }

    /// A pointer took hold of handle `h`. Several handles may be held at once; the gesture
    /// lasts until the last one is released.
    pub fn begin_drag(&mut self, h: usize) -> Result<(), EditError> {
        if h >= self.rig.grab_count() {
            return Err(EditError::NoHandle(h));
        }
        if self.gesture_start.is_none() {
            self.gesture_start = Some(self.pose.clone());
        }
        self.drags.entry(h).or_default();
        Ok(())
    }

    /// Moves the held handle `h` so that its skin point, under the deformation in use, goes to
    /// `target` (model space), solving from its current offset; with symmetry on, the twin
    /// follows the mirrored move (unless another pointer holds it). Returns the distance by
    /// which the skin point misses the target (a single cage vertex cannot pull the skin
    /// arbitrarily far).
    pub fn drag_to(&mut self, h: usize, target: DVec3) -> Result<f64, EditError> {
        let deformer = self.deformer();
        if h >= self.rig.grab_count() {
            return Err(EditError::NoHandle(h));
        }
        let name = self.rig.grab_name(h).to_owned();
        if !self.drags.contains_key(&h) {
            return Err(EditError::NotDragging(name));
        }
        if !target.is_finite() {
            return Err(EditError::NotFinite(name));
        }
        let twin = self.rig.handles.get(h).and_then(|g| g.twin).map(|t| t as usize);
        let midline = twin == Some(h);
        let (mut offset, residual) = deformer.solve_handle(&self.rig, &self.pose, h, target)?;
        if self.symmetry && midline {
            offset.x = 0.0;
        }
        if self.symmetry && self.rig.is_jaw(h) {
            // A symmetric jaw opens and slides, never turns sideways (its value is (open, yaw, forward)).
            offset.y = 0.0;
        }
        let mut next = self.pose.clone();
        next.offsets.insert(name, offset);
        if let Some(t) = twin.filter(|&t| self.symmetry && t != h && !self.drags.contains_key(&t)) {
            // The twin's target mirrors this handle's move from rest: on a symmetric face that
            // is the mirror of the target itself, and an asymmetric face keeps its asymmetry.
            let mirror = |v: DVec3| DVec3::new(-v.x, v.y, v.z);
            let rest = |g: usize| self.rig.handles[g].point.at(&self.rig.rest);
            let twin_target = rest(t) + mirror(target - rest(h));
            let (twin_offset, _) = deformer.solve_handle(&self.rig, &next, t, twin_target)?;
            next.offsets.insert(self.rig.handles[t].name.clone(), twin_offset);
        }
        if next != self.pose {
            self.pose = next;
            if let Some(drag) = self.drags.get_mut(&h) {
                drag.moved = true;
            }
        }
        Ok(residual)
    }

    /// The pointer let go of handle `h`. When it was the last one held, the gesture becomes
    /// one undo step (none when nothing moved). Returns whether the pose changed in the gesture.
    pub fn end_drag(&mut self, h: usize) -> bool {
        if let Some(drag) = self.drags.remove(&h) {
            self.manipulations += u32::from(drag.moved);
        }
        if !self.drags.is_empty() {
            return false;
        }
        match self.gesture_start.take() {
            Some(before) if before != self.pose => {
                self.history.record(before);
                true
            }
            _ => false,
        }
    }

    /// Releases every held handle (a cancelled gesture keeps what it did, as one step).
    pub fn end_all_drags(&mut self) -> bool {
        let held: Vec<usize> = self.drags.keys().copied().collect();
        held.into_iter().fold(false, |changed, h| self.end_drag(h) | changed)
    }

    /// Steps back one edit; returns whether there was one. A gesture in progress ends first.
    pub fn undo(&mut self) -> bool {
        self.step_history(false)
    }

    /// Steps forward one undone edit; returns whether there was one.
    pub fn redo(&mut self) -> bool {
        self.step_history(true)
    }

    /// Undo (`forward` false) or redo, counted in the session's figures.
    fn step_history(&mut self, forward: bool) -> bool {
        self.end_all_drags();
        let step = if forward { self.history.redo(&self.pose) } else { self.history.undo(&self.pose) };
        let Some(pose) = step else { return false };
        self.pose = pose;
        *(if forward { &mut self.redos } else { &mut self.undos }) += 1;
        true
    }

    /// Back to the rest pose, as one undoable edit. Returns whether anything changed.
    pub fn reset(&mut self) -> bool {
        self.set_pose(Pose::default()).unwrap_or(false)
    }

    /// Replaces the pose, as one undoable edit, after checking it against the rig. Returns
    /// whether anything changed; on error the document is unchanged.
    pub fn set_pose(&mut self, pose: Pose) -> Result<bool, EditError> {
        let pose = self.checked(pose)?;
        self.end_all_drags();
        if pose == self.pose {
            return Ok(false);
        }
        let before = std::mem::replace(&mut self.pose, pose);
        self.history.record(before);
        Ok(true)
    }

    /// Replaces the pose without an undo step (a restored autosave is where the session
    /// starts, not an edit).
    pub fn restore_pose(&mut self, pose: Pose) -> Result<(), EditError> {
        let pose = self.checked(pose)?;
        self.end_all_drags();
        self.pose = pose;
        Ok(())
    }

    /// Ends a gesture that changed the pose through `restore_pose` (a blend slider) since
    /// `before`: one undo step back to `before`, none when the pose is `before` again. Returns
    /// whether the pose changed.
    pub fn commit_gesture(&mut self, before: Pose) -> bool {
        if before == self.pose {
            return false;
        }
        self.history.record(before);
        true
    }

    /// Reads a pose file (see [`crate::pose_file`]) and applies it as one undoable edit.
    pub fn load_pose_json(&mut self, text: &str) -> Result<bool, EditError> {
        let pose = pose_from_json(text, &self.rig)?;
        self.set_pose(pose)
    }

    /// The current pose as a pose file.
    pub fn pose_json(&self) -> String {
        pose_to_json(&self.pose)
    }

    /// The session's figures; `seconds` is the elapsed time as the caller measures it.
    pub fn stats(&self, seconds: f64) -> SessionStats {
        SessionStats { seconds, manipulations: self.manipulations, undos: self.undos, redos: self.redos }
    }

    /// `pose` with handles at rest dropped, or why the rig refuses it.
    fn checked(&self, mut pose: Pose) -> Result<Pose, EditError> {
        for (name, d) in &pose.offsets {
            if self.rig.grab_index(name).is_none() {
                return Err(PoseFileError::UnknownHandle(name.clone()).into());
            }
            if !d.is_finite() {
                return Err(PoseFileError::NotFinite(name.clone()).into());
            }
        }
        pose.offsets.retain(|_, d| *d != DVec3::ZERO);
        Ok(pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::history::HISTORY_LIMIT;

    /// The committed rig of the default face (`scripts/rig/regenerate.sh`).
    fn rig() -> Rig {
        crate::default_rig()
    }

    fn handle(doc: &Document, name: &str) -> usize {
        doc.rig().handle_index(name).expect("handle of the default template")
    }

    /// Drags `h` by `by` (model space, metres) in `steps` moves; returns the residual.
    fn drag(doc: &mut Document, h: usize, by: DVec3, steps: u32) -> f64 {
        let start = doc.skin_point(h).expect("handle");
        doc.begin_drag(h).expect("handle");
        let mut residual = 0.0;
        for i in 1..=steps {
            residual = doc.drag_to(h, start + by * (f64::from(i) / f64::from(steps))).expect("finite");
        }
        doc.end_drag(h);
        residual
    }

    #[test]
    fn plain_gc_needs_its_baseline_then_drags_with_its_own_solve() {
        let (face, pads) = fatpad_core::rig::dome_fixture(21);
        let params = fatpad_core::rig::BakeParams::default();
        let rig = fatpad_core::rig::bake(&face, &pads, &params, &mut |_, _, _| {}).expect("the dome bakes");
        let gc = GcBaseline::new(&rig, &params).expect("baseline");
        let mut doc = Document::new(rig);
        assert!(matches!(doc.set_mode(Mode::Gc), Err(EditError::NoBaseline)));
        assert_eq!(doc.mode(), Mode::FatPad);
        doc.set_baseline(gc);
        doc.set_mode(Mode::Gc).expect("the baseline is there");
        assert_eq!(doc.mode(), Mode::Gc);
        let h = handle(&doc, "u.L.a");
        let goal = doc.skin_point(h).expect("handle") + DVec3::new(0.0, 0.004, 0.001);
        doc.begin_drag(h).expect("press");
        assert!(doc.drag_to(h, goal).expect("drag") < 1e-6);
        assert!(doc.end_drag(h), "one step");
        let (shown, failed) = doc.deform_shown();
        assert!(failed.is_none());
        assert!(
            (doc.rig().handles[h].point.at(&shown) - goal).length() < 1e-6,
            "the plain-GC face follows the finger"
        );
        let cages = doc.posed_cages();
        assert_eq!(cages.len(), 1, "plain GC draws its one cage");
        doc.set_mode(Mode::FatPad).expect("always");
        assert_eq!(doc.deform_shown().0, doc.deform(), "the same pose, the other deformation");
        assert_eq!(doc.posed_cages().len(), doc.rig().cages.len());
        assert!(doc.undo());
        assert_eq!(doc.deform_shown().0, doc.rig().rest, "undo is the rest mesh exactly");
    }

    #[test]
    fn a_drag_moves_the_skin_point_and_undo_gives_back_the_rest_mesh_exactly() {
        let mut doc = Document::new(rig());
        let rest = doc.deform();
        assert_eq!(rest, doc.rig().rest, "the rest pose is the rest mesh bit for bit");
        let h = handle(&doc, "brow.L.outer");
        let start = doc.skin_point(h).expect("handle");
        let by = DVec3::new(0.0, 0.005, 0.0);
        let residual = drag(&mut doc, h, by, 5);
        // 5 mm within the pad's reach: the solve converges far below a micrometre.
        assert!(residual < 1e-6, "residual {residual}");
        assert!((doc.skin_point(h).expect("handle") - (start + by)).length() < 1e-6);
        assert_eq!(doc.history().undo_len(), 1, "one drag, one undo step");
        assert_ne!(doc.deform(), rest);
        assert!(doc.undo());
        assert_eq!(doc.pose(), &Pose::default());
        assert_eq!(doc.deform(), rest);
        assert!(!doc.undo(), "nothing more to undo");
        assert!(doc.redo());
        assert!((doc.skin_point(h).expect("handle") - (start + by)).length() < 1e-6);
        assert!(!doc.redo());
        let stats = doc.stats(12.5);
        assert_eq!((stats.seconds, stats.manipulations, stats.undos, stats.redos), (12.5, 1, 1, 1));
    }

    #[test]
    fn a_press_without_a_move_is_no_step_and_no_manipulation() {
        let mut doc = Document::new(rig());
        let h = handle(&doc, "brow.L.outer");
        doc.begin_drag(h).expect("handle");
        assert!(!doc.end_drag(h));
        assert_eq!(doc.history().undo_len(), 0);
        assert_eq!(doc.stats(0.0).manipulations, 0);
        assert!(matches!(doc.drag_to(h, DVec3::ZERO), Err(EditError::NotDragging(_))));
    }

    #[test]
    fn two_handles_dragged_at_once_each_follow_and_make_one_step() {
        let mut doc = Document::new(rig());
        let (a, b) = (handle(&doc, "brow.L.outer"), handle(&doc, "brow.R.outer"));
        let (pa, pb) = (doc.skin_point(a).expect("a"), doc.skin_point(b).expect("b"));
        doc.begin_drag(a).expect("a");
        doc.begin_drag(b).expect("b");
        for i in 1..=4 {
            let t = f64::from(i) / 4.0;
            doc.drag_to(a, pa + DVec3::new(0.0, 0.004, 0.0) * t).expect("a");
            doc.drag_to(b, pb + DVec3::new(0.0, 0.003, 0.001) * t).expect("b");
        }
        assert!(!doc.end_drag(a), "the gesture goes on while b is held");
        assert!(doc.end_drag(b));
        // Pads of the two brows barely overlap: each solve accounts for the other's offset.
        assert!((doc.skin_point(a).expect("a") - (pa + DVec3::new(0.0, 0.004, 0.0))).length() < 1e-6);
        assert!((doc.skin_point(b).expect("b") - (pb + DVec3::new(0.0, 0.003, 0.001))).length() < 1e-6);
        assert_eq!(doc.history().undo_len(), 1);
        assert_eq!(doc.stats(0.0).manipulations, 2);
        assert!(doc.undo());
        assert_eq!(doc.deform(), doc.rig().rest);
    }

    #[test]
    fn history_keeps_exactly_the_last_256_drags_of_300() {
        let drags: u32 = HISTORY_LIMIT as u32 + 44;
        let mut doc = Document::new(rig());
        let h = handle(&doc, "brow.L.outer");
        let start = doc.skin_point(h).expect("handle");
        for i in 0..drags {
            doc.begin_drag(h).expect("handle");
            let y = 1e-5 * f64::from(i + 1);
            doc.drag_to(h, start + DVec3::new(0.0, y, 0.0)).expect("finite");
            doc.end_drag(h);
            // The cap is reached and then held.
            assert_eq!(doc.history().undo_len(), (i as usize + 1).min(HISTORY_LIMIT));
        }
        assert_eq!(doc.history().undo_len(), HISTORY_LIMIT);
        let mut undone = 0;
        while doc.undo() {
            undone += 1;
        }
        assert_eq!(undone, HISTORY_LIMIT, "exactly the cap can be undone");
        // The oldest steps were dropped: the pose is the one after drag `drags − 256`.
        let expected = start.y + 1e-5 * f64::from(drags - HISTORY_LIMIT as u32);
        assert!((doc.skin_point(h).expect("handle").y - expected).abs() < 1e-9);
        assert_ne!(doc.deform(), doc.rig().rest, "the first 44 drags are not undoable");
    }

    #[test]
    fn reset_is_undoable() {
        let mut doc = Document::new(rig());
        let h = handle(&doc, "brow.L.outer");
        drag(&mut doc, h, DVec3::new(0.0, 0.003, 0.0), 2);
        let posed = doc.pose().clone();
        assert!(doc.reset());
        assert_eq!(doc.deform(), doc.rig().rest);
        assert!(!doc.reset(), "already at rest");
        assert!(doc.undo());
        assert_eq!(doc.pose(), &posed);
    }

    #[test]
    fn symmetry_moves_the_twin_mirrored_and_keeps_midline_handles_on_the_midline() {
        let mut doc = Document::new(rig());
        doc.set_symmetry(true);
        let h = handle(&doc, "brow.L.outer");
        let t = doc.rig().handles[h].twin.expect("paired handle") as usize;
        assert_ne!(t, h);
        let (ph, pt) = (doc.skin_point(h).expect("h"), doc.skin_point(t).expect("t"));
        let by = DVec3::new(0.002, 0.004, 0.001);
        drag(&mut doc, h, by, 3);
        let moved_t = doc.skin_point(t).expect("t") - pt;
        assert!((doc.skin_point(h).expect("h") - (ph + by)).length() < 1e-6);
        assert!((moved_t - DVec3::new(-by.x, by.y, by.z)).length() < 1e-6, "twin moved by {moved_t}");
        // The default face is symmetric, so the offsets are mirrors too (to solver precision).
        let oh = doc.pose().offsets[&doc.rig().handles[h].name];
        let ot = doc.pose().offsets[&doc.rig().handles[t].name];
        assert!((ot - DVec3::new(-oh.x, oh.y, oh.z)).length() < 1e-6 * oh.length().max(1e-3), "{oh} {ot}");
        assert_eq!(doc.history().undo_len(), 1, "handle and twin are one step");

        let mid = (0..doc.rig().handles.len())
            .find(|&g| doc.rig().handles[g].twin == Some(g as u32))
            .expect("a midline handle");
        drag(&mut doc, mid, DVec3::new(0.003, 0.002, 0.0), 2);
        assert_eq!(doc.pose().offsets[&doc.rig().handles[mid].name].x, 0.0);

        // Symmetry off: the twin stays.
        doc.set_symmetry(false);
        let before_t = doc.skin_point(t).expect("t");
        drag(&mut doc, h, DVec3::new(0.0, -0.002, 0.0), 2);
        assert_eq!(doc.skin_point(t).expect("t"), before_t);
    }

    #[test]
    fn pose_json_round_trips_exactly() {
        let mut doc = Document::new(rig());
        for (name, by) in [
            ("brow.L.outer", DVec3::new(0.001, 0.003, 0.0)),
            ("brow.R.outer", DVec3::new(0.0, -0.002, 0.001)),
        ] {
            let h = handle(&doc, name);
            drag(&mut doc, h, by, 2);
        }
        let text = doc.pose_json();
        assert!(text.starts_with("{\"handles\":{\"brow.L.outer\":["), "{text}");
        let mut other = Document::new(rig());
        assert!(other.load_pose_json(&text).expect("own output"));
        assert_eq!(other.pose(), doc.pose());
        assert_eq!(other.deform(), doc.deform());
        assert_eq!(other.history().undo_len(), 1, "an import is one undoable step");
        // The CLI's example file.
        other.load_pose_json(r#"{"handles": {"brow.L.outer": [0, 0.01, 0]}}"#).expect("CLI example");
        assert_eq!(other.pose().offsets["brow.L.outer"], DVec3::new(0.0, 0.01, 0.0));
    }

    #[test]
    fn bad_pose_json_is_an_error_and_leaves_the_document_unchanged() {
        let mut doc = Document::new(rig());
        let h = handle(&doc, "brow.L.outer");
        drag(&mut doc, h, DVec3::new(0.0, 0.003, 0.0), 2);
        let (pose, steps) = (doc.pose().clone(), doc.history().undo_len());
        let cases = [
            ("{not json", "Json"),
            (r#"{"poses": {}}"#, "Shape"),
            (r#"{"handles": {"brow.L.outer": [0, 1]}}"#, "Shape"),
            (r#"{"handles": {"brow.L.outer": [0, "1", 0]}}"#, "Shape"),
            (r#"{"handles": {"no.such.handle": [0, 0, 0]}}"#, "UnknownHandle"),
            (r#"{"handles": {"brow.L.outer": [0, null, 0]}}"#, "NotFinite"),
            (r#"{"handles": {"brow.L.outer": [0, 1e999, 0]}}"#, "Json|NotFinite"),
        ];
        for (text, kind) in cases {
            let e = doc.load_pose_json(text).expect_err(text);
            let EditError::PoseFile(e) = e else { panic!("{text}: {e}") };
            assert!(kind.contains(format!("{e:?}").split('(').next().unwrap_or("")), "{text}: {e:?}");
            assert_eq!(doc.pose(), &pose, "{text}");
            assert_eq!(doc.history().undo_len(), steps, "{text}");
        }
        let mut nan = Pose::default();
        nan.offsets.insert("brow.L.outer".into(), DVec3::new(f64::NAN, 0.0, 0.0));
        assert!(matches!(doc.set_pose(nan), Err(EditError::PoseFile(PoseFileError::NotFinite(_)))));
        assert!(matches!(doc.drag_to(h, DVec3::NAN), Err(EditError::NotDragging(_))));
        doc.begin_drag(h).expect("handle");
        assert!(matches!(doc.drag_to(h, DVec3::NAN), Err(EditError::NotFinite(_))));
        doc.end_drag(h);
        assert_eq!(doc.pose(), &pose);
    }
}
