//! Which deformation poses the face: the paper's Fat Pad cages, or its baseline, one
//! plain Green-coordinate cage over the whole face driven by the same handle offsets.
//!
//! [`Mode`] names the choice (the CLI's `--mode`, the editor's switch, the page's
//! `"fatpad"` / `"gc"`); [`Deformer`] is the choice with what it needs (the baseline's
//! cage and dense coordinates for plain GC) and does everything a pose needs: the posed
//! face, a handle's skin point, the direct-manipulation solve of a drag, and the posed
//! cages to draw. The editor's document, the fit, the scripted study and the CLI all go
//! through it, so no caller branches on the mode.

use glam::DVec3;

use crate::green::Cage;
use crate::rig::{GcBaseline, Pose, Rig, RigError};

/// The name of a deformation, without its data.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Fat Pad cages ([`Rig::deform`]): each handle moves its own pad, attenuated.
    #[default]
    FatPad,
    /// One plain Green-coordinate cage ([`GcBaseline::deform`]): dense coordinates,
    /// every vertex moves with every handle.
    Gc,
}

impl Mode {
    /// Every mode, in the order of [`Mode::NAMES`].
    pub const ALL: [Mode; 2] = [Mode::FatPad, Mode::Gc];
    /// The names of [`Mode::ALL`]: what the CLI's `--mode`, reports and the page use.
    pub const NAMES: [&'static str; 2] = ["fatpad", "gc"];

    /// `"fatpad"` or `"gc"`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::FatPad => Self::NAMES[0],
            Mode::Gc => Self::NAMES[1],
        }
    }

    /// The mode of a [`Mode::name`], `None` for any other text.
    pub fn from_name(name: &str) -> Option<Mode> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// A deformation with its data: the rig's own cages, or the plain-GC baseline.
#[derive(Clone, Copy, Debug)]
pub enum Deformer<'a> {
    /// Fat Pad cages: [`Rig::deform`].
    FatPad,
    /// The paper's baseline: one plain Green-coordinate cage ([`GcBaseline::deform`]).
    Gc(&'a GcBaseline),
}

impl<'a> Deformer<'a> {
    /// The deformer of `mode`, plain GC with `baseline`; Fat Pad cages when `mode` is plain
    /// GC but no baseline is given.
    pub fn new(mode: Mode, baseline: Option<&'a GcBaseline>) -> Self {
        match (mode, baseline) {
            (Mode::Gc, Some(gc)) => Deformer::Gc(gc),
            _ => Deformer::FatPad,
        }
    }

    /// Which deformation this is.
    pub fn mode(self) -> Mode {
        match self {
            Deformer::FatPad => Mode::FatPad,
            Deformer::Gc(_) => Mode::Gc,
        }
    }

    /// The posed face (welded vertices).
    pub fn deform(self, rig: &Rig, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        match self {
            Deformer::FatPad => rig.deform(pose),
            Deformer::Gc(gc) => gc.deform(rig, pose),
        }
    }

    /// Where handle `h`'s skin point is under `pose`.
    pub fn skin_point(self, rig: &Rig, pose: &Pose, h: usize) -> Result<DVec3, RigError> {
        match self {
            Deformer::FatPad => rig.skin_point(pose, h),
            Deformer::Gc(gc) => gc.skin_point(rig, pose, h),
        }
    }

    /// Direct manipulation: the offset of handle `h` that puts its skin point, under this
    /// deformation, at `target`, the other offsets of `pose` unchanged. Returns the offset
    /// and the residual distance ([`Rig::solve_handle`], [`GcBaseline::solve_handle`]).
    pub fn solve_handle(
        self,
        rig: &Rig,
        pose: &Pose,
        h: usize,
        target: DVec3,
    ) -> Result<(DVec3, f64), RigError> {
        match self {
            Deformer::FatPad => rig.solve_handle(pose, h, target),
            Deformer::Gc(gc) => gc.solve_handle(rig, pose, h, target),
        }
    }

    /// The cage(s) at rest: the rig's (upper and lower face) for Fat Pad, the one baseline
    /// cage for plain GC.
    pub fn cages(self, rig: &'a Rig) -> Vec<&'a Cage> {
        match self {
            Deformer::FatPad => rig.cages.iter().map(|c| &c.cage).collect(),
            Deformer::Gc(gc) => vec![&gc.cage.cage],
        }
    }

    /// The vertices of [`Deformer::cages`] under `pose`, cage by cage: each handle's cage
    /// vertex moved by its offset, every other vertex at rest.
    pub fn posed_cages(self, rig: &Rig, pose: &Pose) -> Result<Vec<Vec<DVec3>>, RigError> {
        let deltas = rig.resolve(pose)?;
        Ok(match self {
            Deformer::FatPad => {
                let mut cages: Vec<Vec<DVec3>> =
                    rig.cages.iter().map(|c| c.cage.vertices().to_vec()).collect();
                for (h, d) in rig.handles.iter().zip(&deltas) {
                    if let Some(p) =
                        cages.get_mut(h.cage as usize).and_then(|c| c.get_mut(h.cage_vertex as usize))
                    {
                        *p += *d;
                    }
                }
                cages
            }
            Deformer::Gc(gc) => vec![gc.posed_cage(&deltas)],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::BakeParams;

    fn rig() -> Rig {
        crate::rig::dome_rig(21)
    }

    #[test]
    fn names_round_trip_and_nothing_else_parses() {
        for m in Mode::ALL {
            assert_eq!(Mode::from_name(m.name()), Some(m));
        }
        assert_eq!(Mode::from_name("GC"), None);
        assert_eq!(Mode::from_name(""), None);
        assert_eq!(Deformer::new(Mode::Gc, None).mode(), Mode::FatPad, "no baseline: Fat Pad");
    }

    #[test]
    fn both_deformers_drag_the_skin_point_and_pose_their_own_cages() {
        let rig = rig();
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        let h = rig.handle_index("u.L.a").expect("handle");
        for deformer in [Deformer::FatPad, Deformer::new(Mode::Gc, Some(&gc))] {
            let start = deformer.skin_point(&rig, &Pose::default(), h).expect("rest");
            let rest_point = rig.handles[h].point.at(&rig.rest);
            match deformer {
                // Fat Pad cages: the rest pose is the rest mesh, bit for bit.
                Deformer::FatPad => assert_eq!(start, rest_point),
                // Plain GC reproduces the rest through the coordinates, to rounding.
                Deformer::Gc(_) => assert!((start - rest_point).length() < 1e-12, "{start} vs {rest_point}"),
            }
            let goal = start + DVec3::new(0.0, 0.004, 0.001);
            let (offset, miss) = deformer.solve_handle(&rig, &Pose::default(), h, goal).expect("solve");
            assert!(miss < 1e-6, "{:?}: misses by {miss}", deformer.mode());
            let pose = Pose { offsets: [(rig.handles[h].name.clone(), offset)].into() };
            let face = deformer.deform(&rig, &pose).expect("pose");
            assert!((rig.handles[h].point.at(&face) - goal).length() < 1e-6);
            let rest = deformer.posed_cages(&rig, &Pose::default()).expect("rest cages");
            let posed = deformer.posed_cages(&rig, &pose).expect("cages");
            let cages = deformer.cages(&rig);
            assert_eq!(cages.len(), posed.len());
            let mut moved = Vec::new();
            for (c, (r, p)) in cages.iter().zip(rest.iter().zip(&posed)) {
                assert_eq!(c.vertices(), r.as_slice(), "the rest pose poses the cages at rest");
                moved.extend(r.iter().zip(p).filter(|(a, b)| a != b).map(|(a, b)| (*a, *b)));
            }
            assert_eq!(moved.len(), 1, "{:?}: exactly the handle's cage vertex moves", deformer.mode());
            assert_eq!(moved[0].1, moved[0].0 + offset, "by the handle's offset");
        }
    }

    #[test]
    fn an_unknown_handle_is_a_typed_error() {
        let rig = rig();
        let pose = Pose { offsets: [("nobody".to_owned(), DVec3::X)].into() };
        assert!(matches!(Deformer::FatPad.posed_cages(&rig, &pose), Err(RigError::UnknownHandle(_))));
        assert!(matches!(Deformer::FatPad.deform(&rig, &pose), Err(RigError::UnknownHandle(_))));
    }
}
