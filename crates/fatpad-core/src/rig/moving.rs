//! The pose during a drag: [`MovingDeform`] keeps the sum of the terms of the grabs that
//! do not move (`V0 + Σ_{h ∉ M} W_h·Δ_h`, and the jaw's displacement when the jaw is not
//! one of them) and adds only the moving grabs' terms at each step, over their support.
//!
//! [`Rig::deform`] sums every handle in rig order; this sums the still ones in rig order,
//! then the moving ones, so the two agree to rounding (a few ulps of a coordinate: far
//! under 10⁻¹² m) but not bit for bit. The editor uses it inside a gesture only and goes
//! back to [`Rig::deform`] when the gesture ends.

use glam::DVec3;

use super::{Pose, Rig, RigError};

/// A pose under way whose changes are confined to a set of moving grabs.
#[derive(Clone, Debug)]
pub struct MovingDeform {
    /// The moving grabs ([`Rig::grab_count`] indices), ascending, without repeats.
    moving: Vec<usize>,
    /// The offsets of the still handles the base holds (zero for the moving ones).
    still: Vec<DVec3>,
    /// The jaw's value the base holds (zero when the jaw moves or is absent).
    still_jaw: DVec3,
    /// `V0 + Σ` of the still grabs' terms.
    base: Vec<DVec3>,
    /// The face vertices the moving grabs can move, ascending.
    support: Vec<u32>,
    /// The posed face: `base` off the support, base plus the moving terms on it.
    posed: Vec<DVec3>,
}

impl MovingDeform {
    /// The still part of `pose` summed once, with `moving` (grab indices) left out, and
    /// the posed face of `pose`.
    pub fn new(rig: &Rig, pose: &Pose, moving: &[usize]) -> Result<Self, RigError> {
        let mut moving: Vec<usize> = moving.to_vec();
        moving.sort_unstable();
        moving.dedup();
        if let Some(&g) = moving.iter().find(|&&g| g >= rig.grab_count()) {
            return Err(RigError::UnknownHandle(format!("#{g}")));
        }
        let deltas = rig.resolve(pose)?;
        let mut still = deltas.clone();
        for &g in &moving {
            if let Some(d) = still.get_mut(g) {
                *d = DVec3::ZERO;
            }
        }
        let jaw_moves = moving.iter().any(|&g| rig.is_jaw(g));
        let still_jaw = if jaw_moves { DVec3::ZERO } else { rig.jaw_value(pose)? };
        let mut base = rig.rest.clone();
        for (h, &d) in still.iter().enumerate() {
            if d != DVec3::ZERO {
                rig.add_handle(h, d, &mut base);
            }
        }
        if let (Some(jaw), false) = (&rig.jaw, still_jaw == DVec3::ZERO) {
            jaw.add(&rig.rest, still_jaw, &mut base);
        }
        let mut support: Vec<u32> = moving
            .iter()
            .flat_map(|&g| match (&rig.jaw, rig.is_jaw(g)) {
                (Some(jaw), true) => jaw.vertices.as_slice(),
                _ => rig.coordinates[g].vertices.as_slice(),
            })
            .copied()
            .collect();
        support.sort_unstable();
        support.dedup();
        let posed = base.clone();
        let mut out = Self { moving, still, still_jaw, base, support, posed };
        out.add_moving(rig, pose, &deltas)?;
        Ok(out)
    }

    /// The moving grabs, ascending.
    pub fn moving(&self) -> &[usize] {
        &self.moving
    }

    /// The face vertices a step can change, ascending.
    pub fn support(&self) -> &[u32] {
        &self.support
    }

    /// The posed face of the last pose given.
    pub fn posed(&self) -> &[DVec3] {
        &self.posed
    }

    /// Poses `pose`, which must differ from the one of [`MovingDeform::new`] in the moving
    /// grabs only: returns `Ok(false)` and changes nothing when a still grab moved (build a
    /// new one then). Work in the moving grabs' support only.
    pub fn update(&mut self, rig: &Rig, pose: &Pose) -> Result<bool, RigError> {
        let deltas = rig.resolve(pose)?;
        if deltas.len() != self.still.len() {
            return Ok(false);
        }
        // `still` holds zero at the moving grabs; every other offset must be unchanged.
        let still_changed = deltas
            .iter()
            .zip(&self.still)
            .enumerate()
            .any(|(g, (d, s))| d != s && self.moving.binary_search(&g).is_err());
        let jaw_moves = self.moving.iter().any(|&g| rig.is_jaw(g));
        let jaw = if jaw_moves { DVec3::ZERO } else { rig.jaw_value(pose)? };
        if still_changed || jaw != self.still_jaw {
            return Ok(false);
        }
        self.add_moving(rig, pose, &deltas)?;
        Ok(true)
    }

    /// `posed` = base on the support, plus the moving grabs' terms under `pose`.
    fn add_moving(&mut self, rig: &Rig, pose: &Pose, deltas: &[DVec3]) -> Result<(), RigError> {
        for &v in &self.support {
            self.posed[v as usize] = self.base[v as usize];
        }
        for &g in &self.moving {
            if rig.is_jaw(g) {
                rig.add_jaw(pose, &mut self.posed)?;
            } else if deltas[g] != DVec3::ZERO {
                rig.add_handle(g, deltas[g], &mut self.posed);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::{dome_rig, JawSpec};
    use crate::rng::SplitMix64 as Rng;

    fn random_offset(rng: &mut Rng, scale: f64) -> DVec3 {
        DVec3::new(rng.range(-scale, scale), rng.range(-scale, scale), rng.range(-scale, scale))
    }

    fn max_difference(a: &[DVec3], b: &[DVec3]) -> f64 {
        a.iter().zip(b).map(|(p, q)| (*p - *q).abs().max_element()).fold(0.0, f64::max)
    }

    /// Property: over random poses and random drags of one or two grabs (the jaw among
    /// them), every step equals the full deform within 10⁻¹² m, vertices off the support
    /// bit for bit; a pose with a still grab changed is refused and changes nothing.
    #[test]
    fn every_step_of_random_drags_equals_the_full_deform() {
        // The dome's lower pads are the jaw; its chin the grid's column 10, row 4.
        let jaw = JawSpec {
            pivot: DVec3::new(0.0, 0.01, -0.06),
            chin: 4 * 21 + 10,
            band: JawSpec::BAND,
            neck_band: 0.01,
        };
        let rig = dome_rig(21).with_jaw(&jaw).expect("the dome takes a jaw");
        let grabs = rig.grab_count();
        let mut rng = Rng::new(7);
        for trial in 0..40 {
            let mut pose = Pose::default();
            for g in 0..grabs {
                if rng.range(0.0, 1.0) < 0.6 {
                    let scale = if rig.is_jaw(g) { 0.2 } else { 0.01 };
                    pose.offsets.insert(rig.grab_name(g).to_owned(), random_offset(&mut rng, scale));
                }
            }
            let count = 1 + trial % 2;
            let moving: Vec<usize> = (0..count).map(|_| rng.below(grabs as u64) as usize).collect();
            let mut step = MovingDeform::new(&rig, &pose, &moving).expect("poses");
            let full = rig.deform(&pose).expect("poses");
            assert!(max_difference(step.posed(), &full) <= 1e-12, "trial {trial}: the first step");
            for _ in 0..5 {
                for &g in &moving {
                    let scale = if rig.is_jaw(g) { 0.2 } else { 0.01 };
                    pose.offsets.insert(rig.grab_name(g).to_owned(), random_offset(&mut rng, scale));
                }
                assert!(step.update(&rig, &pose).expect("poses"), "trial {trial}: only moving grabs changed");
                let full = rig.deform(&pose).expect("poses");
                let diff = max_difference(step.posed(), &full);
                assert!(diff <= 1e-12, "trial {trial}: {diff} m from the full deform");
                for v in (0..full.len() as u32).filter(|v| step.support().binary_search(v).is_err()) {
                    let v = v as usize;
                    assert_eq!(step.posed()[v].to_array(), full[v].to_array(), "off the support, vertex {v}");
                }
            }
            let before = step.posed().to_vec();
            let still = (0..grabs).find(|g| !moving.contains(g)).expect("a still grab");
            pose.offsets.insert(rig.grab_name(still).to_owned(), random_offset(&mut rng, 0.01));
            assert!(!step.update(&rig, &pose).expect("poses"), "trial {trial}: a still grab moved");
            assert_eq!(step.posed(), before.as_slice(), "a refused update changes nothing");
        }
    }

    #[test]
    fn an_unknown_grab_or_offset_is_an_error() {
        let rig = dome_rig(21);
        assert!(MovingDeform::new(&rig, &Pose::default(), &[rig.grab_count()]).is_err());
        let mut pose = Pose::default();
        pose.offsets.insert("nobody".into(), DVec3::X);
        assert!(MovingDeform::new(&rig, &pose, &[0]).is_err());
        let mut step = MovingDeform::new(&rig, &Pose::default(), &[0]).expect("rest");
        assert_eq!(step.posed(), rig.rest.as_slice(), "the rest pose exactly");
        assert!(step.update(&rig, &pose).is_err());
    }
}
