//! The paper's user study, replayed by a scripted person (Colas et al., "Fat Pad
//! Cages", section "Evaluation": people reproduced reference expressions by dragging
//! handles, judged by the RMS of the Hausdorff distances to the reference).
//!
//! [`fit`](crate::fit) finds the best pose an optimiser can reach; this finds what a
//! person gets by direct manipulation, one handle at a time:
//!
//! 1. look at the face and the reference: of the handles not just rejected (the jaw
//!    among them when the rig has one: its skin point is the chin), grab the
//!    one whose skin point is farthest from its place on the reference (same topology:
//!    the same vertex of the target; ties go to the jaw, then to the first handle in rig
//!    order);
//! 2. drag it there with the editor's direct manipulation ([`Rig::solve_handle`], or
//!    [`GcBaseline::solve_handle`] for plain GC — what the editor's drag calls, from
//!    the handle's current offset, the other handles held still, symmetry off);
//! 3. measure the face against the reference (symmetric RMS Hausdorff, point to
//!    surface, as `fatpad fit` does); if the drag did not bring it closer, undo it
//!    (one undo) and do not grab that handle again until another drag is kept.
//!
//! Every grab counts as a drag, kept or undone; the person stops after
//! [`StudyParams::drags`] drags, or earlier when every handle not just rejected is
//! within [`StudyParams::settled`] of its place. Deterministic, bounded by the drag
//! count: a drag is one 3×3 solve, one deform and one Hausdorff measure.
//!
//! Kept drags strictly lower the RMS, so the curve never rises.

use std::collections::BTreeSet;

use glam::DVec3;

use crate::deformer::Deformer;
use crate::fit::{check_target, TargetError};
use crate::hausdorff::{one_way_distances, HausdorffReport, OneWayDistance, TriangleBvh};
use crate::mesh::{MeshError, TriMesh};
use crate::rig::{Pose, Rig, RigError};

/// Settings of [`run_study`].
#[derive(Clone, Debug)]
pub struct StudyParams {
    /// Drags at most (kept and undone together). Default 20.
    pub drags: usize,
    /// A skin point closer than this to its place (metres) is not worth a grab. 10 µm.
    pub settled: f64,
}

impl StudyParams {
    /// The most drags one study may ask for: each costs a deform and a Hausdorff
    /// measure of the whole face, so a study stays in the seconds.
    pub const MAX_DRAGS: usize = 10_000;
}

impl Default for StudyParams {
    fn default() -> Self {
        Self { drags: 20, settled: 1e-5 }
    }
}

/// Why a study cannot run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The target is not a face of the rig's vertices.
    #[error(transparent)]
    Target(#[from] TargetError),
    /// More drags asked than [`StudyParams::MAX_DRAGS`].
    #[error("{asked} drags asked, at most {max}", max = StudyParams::MAX_DRAGS)]
    TooManyDrags {
        /// Drags asked.
        asked: usize,
    },
    /// `settled` is negative or not finite.
    #[error("settled distance {0} is not a non-negative number")]
    BadSettled(f64),
    /// Deforming or solving failed.
    #[error(transparent)]
    Rig(#[from] RigError),
    /// The face or the target mesh is unusable for the distance.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// One drag of the scripted person.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyDrag {
    /// The handle grabbed (index into [`Rig::handles`], or [`Rig::handles`]`.len()` for the
    /// jaw: [`Rig::grab_count`]).
    pub handle: usize,
    /// Its skin point's distance to its place on the reference before the drag, metres.
    pub distance: f64,
    /// How far the skin point stayed from its place after the drag solve, metres
    /// (a single cage vertex cannot pull the skin arbitrarily far).
    pub residual: f64,
    /// Symmetric RMS Hausdorff distance of the dragged face, before a possible undo.
    pub tried_rms: f64,
    /// Whether the drag was kept (it brought the face closer), else undone.
    pub kept: bool,
    /// After this drag (and its undo, if any): symmetric RMS Hausdorff distance, metres.
    pub rms: f64,
    /// After this drag: symmetric (max) Hausdorff distance, metres.
    pub max: f64,
    /// Undos so far, this one included.
    pub undos: usize,
    /// The pose after this drag (and its undo).
    pub pose: Pose,
}

/// What the scripted person reached.
#[derive(Clone, Debug)]
pub struct StudyResult {
    /// The rest face against the reference (before any drag).
    pub rest: HausdorffReport,
    /// Every drag, in order.
    pub drags: Vec<StudyDrag>,
    /// The final pose.
    pub pose: Pose,
    /// The final face (welded vertices), from the deformer itself.
    pub positions: Vec<DVec3>,
    /// The final face against the reference.
    pub hausdorff: HausdorffReport,
    /// Undos used.
    pub undos: usize,
    /// The person stopped before the drag budget: every handle was settled or just rejected.
    pub stopped_early: bool,
}

impl StudyResult {
    /// Symmetric RMS Hausdorff distance after `k` drags (0: the rest face); past the
    /// last drag of a study that stopped early, the final figure.
    pub fn rms_after(&self, k: usize) -> f64 {
        match k.min(self.drags.len()) {
            0 => self.rest.rms,
            k => self.drags[k - 1].rms,
        }
    }
}

/// The symmetric Hausdorff report of `positions` (over the rig's triangles) against the
/// target, with the target's hierarchy built once: the same figures as
/// [`hausdorff`](crate::hausdorff::hausdorff)`(posed, target)`.
struct Measure<'a> {
    triangles: &'a [[u32; 3]],
    target: TriMesh,
    target_bvh: TriangleBvh,
}

impl<'a> Measure<'a> {
    fn new(rig: &'a Rig, target: &[DVec3]) -> Result<Self, MeshError> {
        let target = TriMesh::new(target.to_vec(), rig.triangles.clone());
        let target_bvh = TriangleBvh::new(&target)?;
        Ok(Self { triangles: &rig.triangles, target, target_bvh })
    }

    fn report(&self, positions: &[DVec3]) -> Result<HausdorffReport, MeshError> {
        let posed = TriMesh::new(positions.to_vec(), self.triangles.to_vec());
        let posed_bvh = TriangleBvh::new(&posed)?;
        let a_to_b = OneWayDistance::from_distances(&posed, &one_way_distances(&posed, &self.target_bvh));
        let b_to_a =
            OneWayDistance::from_distances(&self.target, &one_way_distances(&self.target, &posed_bvh));
        Ok(HausdorffReport {
            a_to_b,
            b_to_a,
            rms: a_to_b.rms.max(b_to_a.rms),
            max: a_to_b.max.max(b_to_a.max),
        })
    }
}

/// Replays the scripted person of the module documentation on `target` (welded
/// vertices, the rig's order) with `deformer`'s deformation and direct manipulation.
pub fn run_study(
    rig: &Rig,
    target: &[DVec3],
    deformer: Deformer<'_>,
    params: &StudyParams,
) -> Result<StudyResult, StudyError> {
    check_target(rig, target)?;
    if params.drags > StudyParams::MAX_DRAGS {
        return Err(StudyError::TooManyDrags { asked: params.drags });
    }
    if !(params.settled.is_finite() && params.settled >= 0.0) {
        return Err(StudyError::BadSettled(params.settled));
    }
    let deform = |pose: &Pose| deformer.deform(rig, pose);
    let solve = |pose: &Pose, h: usize, goal: DVec3| deformer.solve_handle(rig, pose, h, goal);
    let measure = Measure::new(rig, target)?;
    let mut pose = Pose::default();
    let mut positions = deform(&pose)?;
    let rest = measure.report(&positions)?;
    let mut report = rest;
    let mut rejected: BTreeSet<usize> = BTreeSet::new();
    let mut drags = Vec::with_capacity(params.drags);
    let mut undos = 0;
    let mut stopped_early = false;
    while drags.len() < params.drags {
        // The handle whose skin point is farthest from its place (first in rig order on ties).
        let mut grab: Option<(usize, f64)> = None;
        // The jaw first: where it shares its skin point with a handle (the chin), the
        // person takes the jaw, the bigger move.
        let jaw_first = rig.jaw.is_some().then_some(rig.handles.len());
        for h in jaw_first.into_iter().chain(0..rig.handles.len()) {
            if rejected.contains(&h) {
                continue;
            }
            let Some(point) = rig.grab_point(h) else { continue };
            let d = (point.at(&positions) - point.at(target)).length();
            if d > params.settled && grab.is_none_or(|(_, best)| d > best) {
                grab = Some((h, d));
            }
        }
        let Some((h, distance)) = grab else {
            stopped_early = true;
            break;
        };
        let Some(point) = rig.grab_point(h) else { break };
        let goal = point.at(target);
        let (offset, residual) = solve(&pose, h, goal)?;
        let mut tried = pose.clone();
        tried.offsets.insert(rig.grab_name(h).to_owned(), offset);
        let tried_positions = deform(&tried)?;
        let tried_report = measure.report(&tried_positions)?;
        let kept = tried_report.rms < report.rms;
        if kept {
            pose = tried;
            positions = tried_positions;
            report = tried_report;
            rejected.clear();
        } else {
            undos += 1;
            rejected.insert(h);
        }
        drags.push(StudyDrag {
            handle: h,
            distance,
            residual,
            tried_rms: tried_report.rms,
            kept,
            rms: report.rms,
            max: report.max,
            undos,
            pose: pose.clone(),
        });
    }
    Ok(StudyResult { rest, drags, pose, positions, hausdorff: report, undos, stopped_early })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hausdorff::hausdorff;
    use crate::rig::pose_of as pose;
    use crate::rig::{BakeParams, GcBaseline};

    fn rig() -> Rig {
        crate::rig::dome_rig(41)
    }

    /// The invariants of every study: the curve never rises, undone drags leave the
    /// pose alone, a rejected handle is not grabbed again before a kept drag, kept drags
    /// are the editor's solve from the previous pose, the figures are what
    /// `hausdorff` measures.
    fn check_invariants(rig: &Rig, target: &[DVec3], deformer: Deformer<'_>, study: &StudyResult) {
        let mut previous = Pose::default();
        let mut rms = study.rest.rms;
        let mut rejected = BTreeSet::new();
        let mut undos = 0;
        for (k, d) in study.drags.iter().enumerate() {
            assert!(!rejected.contains(&d.handle), "drag {k} re-grabs rejected handle {}", d.handle);
            assert!(d.rms <= rms, "drag {k}: rms rose {rms} → {}", d.rms);
            if d.kept {
                assert!(d.rms < rms && d.tried_rms == d.rms, "drag {k}");
                let (offset, _) = deformer
                    .solve_handle(
                        rig,
                        &previous,
                        d.handle,
                        rig.grab_point(d.handle).expect("grab").at(target),
                    )
                    .expect("solve");
                let mut expect = previous.clone();
                expect.offsets.insert(rig.grab_name(d.handle).to_owned(), offset);
                assert_eq!(d.pose, expect, "drag {k} is the editor's drag");
                rejected.clear();
            } else {
                undos += 1;
                assert_eq!(d.pose, previous, "drag {k} was undone");
                assert!(d.tried_rms >= rms && d.rms == rms, "drag {k}");
                rejected.insert(d.handle);
            }
            assert_eq!(d.undos, undos);
            previous = d.pose.clone();
            rms = d.rms;
        }
        assert_eq!(study.undos, undos);
        assert_eq!(study.pose, previous);
        let deformed = deformer.deform(rig, &study.pose).expect("pose");
        assert_eq!(study.positions, deformed);
        let check = hausdorff(
            &TriMesh::new(study.positions.clone(), rig.triangles.clone()),
            &TriMesh::new(target.to_vec(), rig.triangles.clone()),
        )
        .expect("distance");
        assert_eq!(check, study.hausdorff, "the figures are `hausdorff`'s");
        assert_eq!(study.hausdorff.rms, study.rms_after(study.drags.len()));
    }

    #[test]
    fn a_pose_made_by_the_rig_is_approached_and_the_curve_never_rises() {
        let rig = rig();
        let truth = pose(&[
            ("u.L.a", DVec3::new(0.002, 0.012, 0.003)),
            ("u.L.b", DVec3::new(0.0, -0.004, 0.002)),
            ("l.R.a", DVec3::new(-0.002, -0.01, 0.002)),
        ]);
        let target = rig.deform(&truth).expect("pose");
        let study = run_study(&rig, &target, Deformer::FatPad, &StudyParams::default()).expect("study");
        check_invariants(&rig, &target, Deformer::FatPad, &study);
        assert!(study.rest.rms > 1e-4, "the target is a real change: {}", study.rest.rms);
        // The first grab is the handle whose skin point moved most in the target.
        let first = study.drags[0].handle;
        let far = (0..rig.handles.len())
            .max_by(|&a, &b| {
                let d = |h: usize| {
                    (rig.handles[h].point.at(&target) - rig.handles[h].point.at(&rig.rest)).length()
                };
                d(a).total_cmp(&d(b))
            })
            .expect("handles");
        assert_eq!(first, far);
        assert!(study.drags[0].kept && study.drags[0].residual < 1e-9, "{:?}", study.drags[0]);
        // Twenty drags close almost all of it (the coupled handles of a pad converge like
        // Gauss–Seidel), moving no handle the truth leaves alone.
        assert!(study.hausdorff.rms < 0.02 * study.rest.rms, "{} of {}", study.hausdorff.rms, study.rest.rms);
        assert!(study.rms_after(5) < study.rms_after(1) && study.rms_after(1) < study.rest.rms);
        for name in study.pose.offsets.keys() {
            assert!(truth.offsets.contains_key(name), "{name} moved: {:?}", study.pose);
        }
        // Deterministic.
        let again = run_study(&rig, &target, Deformer::FatPad, &StudyParams::default()).expect("study");
        assert_eq!(again.drags, study.drags);
    }

    #[test]
    fn plain_gc_approaches_a_pose_made_by_plain_gc() {
        let rig = rig();
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        let truth =
            pose(&[("u.R.a", DVec3::new(0.0, 0.01, 0.002)), ("l.L.b", DVec3::new(0.001, -0.006, 0.0))]);
        let target = gc.deform(&rig, &truth).expect("pose");
        let params = StudyParams { drags: 12, ..StudyParams::default() };
        let study = run_study(&rig, &target, Deformer::Gc(&gc), &params).expect("study");
        check_invariants(&rig, &target, Deformer::Gc(&gc), &study);
        assert!(study.drags.len() <= 12);
        assert!(study.hausdorff.rms < 0.2 * study.rest.rms, "{} of {}", study.hausdorff.rms, study.rest.rms);
    }

    #[test]
    fn a_target_out_of_reach_is_never_made_worse_and_undos_are_counted() {
        let rig = rig();
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        // A bump no single handle makes, across the left pads, plus a twist of the right.
        let target: Vec<DVec3> = rig
            .rest
            .iter()
            .map(|p| {
                let bump = (-((p.x + 0.03).powi(2) + (p.y - 0.01).powi(2)) / 0.0006).exp();
                let twist =
                    if p.x > 0.02 { DVec3::new(0.0, 0.0, 0.004 * (p.y * 30.0).sin()) } else { DVec3::ZERO };
                *p + DVec3::new(0.003, 0.006, 0.004) * bump + twist
            })
            .collect();
        for deformer in [Deformer::FatPad, Deformer::Gc(&gc)] {
            let study = run_study(&rig, &target, deformer, &StudyParams { drags: 30, ..Default::default() })
                .expect("study");
            check_invariants(&rig, &target, deformer, &study);
            assert!(study.hausdorff.rms < study.rest.rms, "some drag helps");
            assert!(study.undos > 0, "some drag is undone on a target the rig cannot make");
            assert!(study.drags.len() == 30 || study.stopped_early);
            // The drag bound binds: a study of 3 drags makes 3 (kept or undone) and stops.
            let short = run_study(&rig, &target, deformer, &StudyParams { drags: 3, ..Default::default() })
                .expect("study");
            assert!(short.drags.len() == 3 && !short.stopped_early, "{} drags", short.drags.len());
            assert_eq!(short.drags[..], study.drags[..3], "the same first drags");
        }
    }

    #[test]
    fn the_rest_face_needs_no_drag_and_bad_input_is_a_typed_error() {
        let rig = rig();
        let study = run_study(&rig, &rig.rest, Deformer::FatPad, &StudyParams::default()).expect("study");
        assert!(study.drags.is_empty() && study.stopped_early && study.pose.offsets.is_empty());
        assert_eq!(study.positions, rig.rest);
        assert_eq!(study.rms_after(10), 0.0);
        let zero =
            run_study(&rig, &rig.rest, Deformer::FatPad, &StudyParams { drags: 0, ..Default::default() })
                .expect("study");
        assert!(zero.drags.is_empty() && !zero.stopped_early);

        let p = StudyParams::default();
        assert!(matches!(
            run_study(&rig, &rig.rest[1..], Deformer::FatPad, &p),
            Err(StudyError::Target(TargetError::VertexCount { .. }))
        ));
        let mut bad = rig.rest.clone();
        bad[7].z = f64::INFINITY;
        assert!(matches!(
            run_study(&rig, &bad, Deformer::FatPad, &p),
            Err(StudyError::Target(TargetError::NonFinite(7)))
        ));
        let many = StudyParams { drags: StudyParams::MAX_DRAGS + 1, ..Default::default() };
        assert!(matches!(
            run_study(&rig, &rig.rest, Deformer::FatPad, &many),
            Err(StudyError::TooManyDrags { .. })
        ));
        let settled = StudyParams { settled: f64::NAN, ..Default::default() };
        assert!(matches!(
            run_study(&rig, &rig.rest, Deformer::FatPad, &settled),
            Err(StudyError::BadSettled(_))
        ));
    }
}
