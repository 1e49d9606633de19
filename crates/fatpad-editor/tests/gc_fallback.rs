//! Plain GC that cannot deform a pose says so and draws Fat Pad cages, with the mode
//! switched to say what is drawn (issue 12: it used to draw the Fat Pad result
//! silently under the Plain GC button). The page's own test is
//! `fatpad-web face.rs::plain_gc_that_cannot_deform_a_pose_says_so_and_falls_back_to_fat_pad`
//! and `tests/browser/editor.test.mjs`; this one runs with the editor crate alone.

use fatpad_core::deformer::Mode;
use fatpad_core::rig::{bake, dome_fixture, BakeParams, GcBaseline, Pose};
use fatpad_core::DVec3;
use fatpad_editor::{Document, EditError};

#[test]
fn plain_gc_that_overflows_falls_back_to_fat_pad_and_says_so() {
    let (face, pads) = dome_fixture(21);
    let params = BakeParams::default();
    let rig = bake(&face, &pads, &params, &mut |_, _, _| {}).expect("the dome bakes");
    let gc = GcBaseline::new(&rig, &params).expect("baseline");
    // A baseline whose first row of coordinates overflows (a damaged hand-over from
    // the worker): every deformation of vertex 0 is infinite.
    let broken = gc.with_overflowing_vertex(&rig).expect("finite parts");
    let name = rig.handles[0].name.clone();
    let mut doc = Document::new(rig);
    doc.set_baseline(broken);
    doc.set_mode(Mode::Gc).expect("has gc");
    let mut pose = Pose::default();
    pose.offsets.insert(name, DVec3::new(0.0, 0.002, 0.0));
    doc.set_pose(pose).expect("a finite pose");
    let (shown, failed) = doc.deform_shown();
    let failed = failed.expect("plain GC overflows: the failure is reported, not hidden");
    assert!(matches!(failed, EditError::GcFailed(_)), "{failed:?}");
    assert!(failed.to_string().starts_with("Plain GC could not deform this pose"), "{failed}");
    assert_eq!(doc.mode(), Mode::FatPad, "the mode says what is drawn");
    assert_eq!(shown, doc.deform(), "the Fat Pad face is drawn");
    assert!(shown.iter().all(|p| p.is_finite()));
}
