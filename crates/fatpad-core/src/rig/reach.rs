//! Handles that carry a broad region of their cage ([`Rig::with_reach`]): a candidate
//! rig for issue 11's "a rig that reaches" (docs/rig-candidates.md).
//!
//! In the paper a handle is one cage vertex, so its skin point follows only φ_h of a
//! cage move (φ_h ≈ 0.18 at the mouth corner of the default face): a drag needs 8–13 cm
//! of cage move for 1–2 cm of skin, and the skin between handles lags. Here a handle
//! moves every cage vertex `c` within [`ReachParams::radius`] of its own cage vertex
//! by a share `s(c) = (1 − (d/r)²)²` of its offset (1 at its own vertex, a smooth
//! fall-off to 0 at the radius). Its Green-coordinate displacement is then
//!
//! ```text
//! Δ_h(v) = (Σ_c s(c)·φ_c(v))·δ_h + Σ_{j ∋ some c} ψ_j(v)·(s'_j n'_j − n_j)
//! ```
//!
//! still attenuated by the pad weight W_h and summed over handles as in
//! [`Rig::deform`]; as the radius grows it tends to the translation W_h(v)·δ_h
//! (Green coordinates reproduce translations). The pose stays a pure function of the
//! handle offsets, the rest pose is the rest mesh bit for bit, and a radius of 0 is the
//! paper's rule. Only the coordinates change: pads, weights, cages and handles are the
//! rig's.

use super::*;

/// Settings of [`Rig::with_reach`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReachParams {
    /// Radius of the neighbourhood of cage vertices a handle moves, metres (model space).
    /// 0: the handle's own cage vertex alone (the paper).
    pub radius: f64,
}

/// Why [`Rig::with_reach`] cannot build the coordinates.
#[derive(Debug, thiserror::Error)]
pub enum ReachError {
    /// The radius is negative or not finite.
    #[error("reach radius {0} is not a non-negative number of metres")]
    BadRadius(f64),
    /// The Green coordinates of the pad vertices failed.
    #[error(transparent)]
    Green(#[from] GreenError),
}

impl ReachParams {
    /// The share of a handle's offset a cage vertex at distance `d` from its own takes.
    pub fn share(&self, d: f64) -> f64 {
        if d >= self.radius {
            0.0
        } else {
            let t = d / self.radius;
            (1.0 - t * t).powi(2)
        }
    }
}

impl Rig {
    /// This rig with handles that move the cage vertices within `params.radius` of their
    /// own (see the module documentation); the same rig when the radius is 0.
    pub fn with_reach(&self, params: &ReachParams) -> Result<Rig, ReachError> {
        if !(params.radius.is_finite() && params.radius >= 0.0) {
            return Err(ReachError::BadRadius(params.radius));
        }
        let mut rig = self.clone();
        if params.radius == 0.0 {
            return Ok(rig);
        }
        for (ci, rc) in self.cages.iter().enumerate() {
            let members: Vec<usize> =
                (0..self.handles.len()).filter(|&h| self.handles[h].cage == ci as u32).collect();
            let mut points: Vec<u32> =
                members.iter().flat_map(|&h| self.coordinates[h].vertices.iter().copied()).collect();
            points.sort_unstable();
            points.dedup();
            let row: HashMap<u32, usize> = points.iter().enumerate().map(|(r, &v)| (v, r)).collect();
            let table = rc
                .cage
                .coordinates_many(&points.iter().map(|&v| self.rest[v as usize]).collect::<Vec<_>>())?;
            let verts = rc.cage.vertices();
            let around = faces_around(rc.cage.triangles(), rc.cage.vertex_count());
            for &h in &members {
                let k = self.handles[h].cage_vertex as usize;
                let moved: Vec<(u32, f64)> = verts
                    .iter()
                    .enumerate()
                    .map(|(c, p)| (c as u32, params.share(p.distance(verts[k]))))
                    .filter(|&(_, s)| s > 0.0)
                    .collect();
                let old = &self.coordinates[h];
                // A rig without the face-normal term (`HandleField::Vertex`) stays without it.
                let mut faces: Vec<u32> = if old.faces.is_empty() {
                    Vec::new()
                } else {
                    moved.iter().flat_map(|&(c, _)| around[c as usize].iter().copied()).collect()
                };
                faces.sort_unstable();
                faces.dedup();
                let mut c = HandleCoordinates {
                    vertices: old.vertices.clone(),
                    weights: old.weights.clone(),
                    phi: Vec::with_capacity(old.vertices.len()),
                    faces: faces.clone(),
                    psi: Vec::with_capacity(old.vertices.len() * faces.len()),
                    moved: moved.clone(),
                };
                for v in &old.vertices {
                    let r = row[v];
                    let phi = table.phi(r);
                    c.phi.push(moved.iter().map(|&(m, s)| s * phi[m as usize]).sum());
                    c.psi.extend(faces.iter().map(|&f| table.psi(r)[f as usize]));
                }
                rig.handles[h].skin_factor = c.skin_factor(&self.handles[h].point);
                rig.coordinates[h] = c;
            }
        }
        Ok(rig)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::{dome_rig_green, pose_of};

    #[test]
    fn a_broad_handle_is_the_green_deformation_of_its_moved_neighbourhood() {
        let rig = dome_rig_green(21);
        let broad = rig.with_reach(&ReachParams { radius: 0.06 }).expect("reach");
        let h = broad.handle_index("u.L.a").expect("handle");
        let delta = DVec3::new(0.002, 0.006, 0.001);
        let c = &broad.coordinates[h];
        assert!(c.moved.len() > 1, "a neighbourhood moves: {:?}", c.moved);
        // Reference: move those cage vertices by their shares and deform the pad points
        // with the full Green coordinates of the cage, attenuated by W_h.
        let rc = &broad.cages[broad.handles[h].cage as usize];
        let mut verts = rc.cage.vertices().to_vec();
        for &(v, s) in &c.moved {
            verts[v as usize] += delta * s;
        }
        let deformed = DeformedCage::new(&rc.cage, verts).expect("deformed cage");
        let face = broad.deform(&pose_of(&[("u.L.a", delta)])).expect("pose");
        for (i, &v) in c.vertices.iter().enumerate() {
            let p = broad.rest[v as usize];
            let gc = rc.cage.coordinates(p).expect("coordinates");
            let full = deformed.deform(&gc);
            let expect = p + (full - p) * c.weights[i];
            assert!(
                (face[v as usize] - expect).length() < 1e-9,
                "vertex {v}: {} vs {expect}",
                face[v as usize]
            );
        }
        // The skin point follows more of the drag than the paper's single vertex.
        assert!(broad.handles[h].skin_factor > rig.handles[h].skin_factor + 0.1);
        // The rest pose is the rest mesh bit for bit, and a drag still reaches its goal.
        assert_eq!(broad.deform(&Pose::default()).expect("rest"), broad.rest);
        let goal = broad.handles[h].point.at(&broad.rest) + DVec3::new(0.0, 0.005, 0.0);
        let (_, miss) = broad.solve_handle(&Pose::default(), h, goal).expect("solve");
        assert!(miss < 1e-6, "{miss}");
        // Radius 0 is the paper's rig, and bad radii are typed errors.
        let same = rig.with_reach(&ReachParams { radius: 0.0 }).expect("reach");
        assert_eq!(same.coordinates, rig.coordinates);
        for bad in [-0.01, f64::NAN, f64::INFINITY] {
            assert!(matches!(rig.with_reach(&ReachParams { radius: bad }), Err(ReachError::BadRadius(_))));
        }
    }
}
