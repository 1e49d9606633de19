//! The paper's baseline, one plain Green-coordinate cage over the whole face ([`GcBaseline`]):
//! built from the rig's handles, deformed by dense coordinates of every face vertex, no
//! attenuation; what [`crate::deformer::Deformer::Gc`] poses with.

use super::*;

/// The paper's baseline: one plain Green-coordinate cage over the whole face built
/// from the same handles, every vertex deformed by dense coordinates, no attenuation.
#[derive(Clone, Debug)]
pub struct GcBaseline {
    /// The single cage.
    pub cage: RigCage,
    /// Cage vertex of each rig handle (same order as [`Rig::handles`]).
    pub handle_vertex: Vec<u32>,
    /// Dense coordinates of every face vertex.
    pub table: CoordinateTable,
}

/// A [`GcBaseline`] as flat arrays ([`GcBaseline::to_parts`], [`GcBaseline::from_parts`]):
/// what a worker thread sends back after the expensive build.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GcParts {
    /// Rest positions of the cage vertices.
    pub cage_vertices: Vec<DVec3>,
    /// Cage triangles, counter-clockwise seen from outside.
    pub cage_triangles: Vec<[u32; 3]>,
    /// Cage vertex of each rig handle, in rig order.
    pub handle_vertex: Vec<u32>,
    /// φ of every face vertex, point-major (`rig.rest.len() × cage_vertices.len()`).
    pub phi: Vec<f64>,
    /// ψ of every face vertex, point-major (`rig.rest.len() × cage_triangles.len()`).
    pub psi: Vec<f64>,
}

impl GcBaseline {
    /// Builds the single cage from every handle of the rig (upper-face offset) and the
    /// dense coordinates of every face vertex.
    pub fn new(rig: &Rig, params: &BakeParams) -> Result<Self, RigError> {
        Self::new_with_progress(rig, params, &mut |_| {})
    }

    /// [`GcBaseline::new`], reporting progress: `progress(fraction)` non-decreasing in
    /// [0, 1], 1 last on success. The dense coordinates are nearly all of the work, so
    /// the fraction is that of the face vertices done.
    pub fn new_with_progress(
        rig: &Rig,
        params: &BakeParams,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Self, RigError> {
        let face = TriMesh::new(rig.rest.clone(), rig.triangles.clone());
        let normals = smoothed_normals(&face, params.normal_radius);
        let handles: Vec<CageHandle> = rig
            .handles
            .iter()
            .map(|h| {
                let rule = offset_rule(&rig.pads[h.pad as usize].name);
                let normal = match h.point.as_vertex() {
                    Some(v) => normals[v as usize],
                    None => h.point.at(&normals).normalize_or_zero(),
                };
                CageHandle::new(h.name.clone(), h.point.at(&rig.rest), normal, rule)
            })
            .collect();
        let built = build_cage(&handles, CageRegion::Upper, &params.cage, Some(&face))
            .map_err(|source| RigError::Cage { cage: "gc", source })?;
        let handle_vertex = built.handle_vertex.clone();
        let cage = rig_cage("gc", built)?;
        let table = cage.cage.coordinates_many_with_progress(&rig.rest, progress)?;
        Ok(Self { cage, handle_vertex, table })
    }

    /// [`GcBaseline::new_with_progress`] for a rig in a file's own frame and unit (a head
    /// `fatpad rig` rigged: `to_template` maps the file's frame to the template's, +Y up,
    /// +Z front, metres, as `mesh.extras.fatpadTransfer.frame.to_template` stores it). The
    /// builder's lengths (cage offsets, normal radius) are metres and its front view is
    /// along +Z, so the cage is built on the rest moved into the template's frame and
    /// moved back, as the rig's own cages are (`transfer::map_rig`): φ are unchanged and ψ
    /// scale with the length unit (Green coordinates are similarity-invariant). A pose in
    /// file units then deforms as its image does on the baseline of the same face in the
    /// template's frame. Errors as [`GcBaseline::new`]; [`RigError::Spec`] for a
    /// similarity that is not finite with a positive scale.
    pub fn in_frame(
        rig: &Rig,
        to_template: &crate::register::Similarity,
        params: &BakeParams,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Self, RigError> {
        if !to_template.is_valid() {
            return Err(RigError::Spec("the file's frame is not a similarity".into()));
        }
        let moved = Rig { rest: rig.rest.iter().map(|&p| to_template.apply(p)).collect(), ..rig.clone() };
        let parts = Self::new_with_progress(&moved, params, progress)?.to_parts();
        let back = to_template.inverse();
        GcBaseline::from_parts(
            parts.cage_vertices.iter().map(|&p| back.apply(p)).collect(),
            parts.cage_triangles,
            parts.handle_vertex,
            parts.phi,
            parts.psi.iter().map(|&x| x * back.scale).collect(),
            rig,
        )
    }

    /// The baseline as flat arrays; [`GcBaseline::from_parts`] takes them back.
    pub fn to_parts(&self) -> GcParts {
        GcParts {
            cage_vertices: self.cage.cage.vertices().to_vec(),
            cage_triangles: self.cage.cage.triangles().to_vec(),
            handle_vertex: self.handle_vertex.clone(),
            phi: self.table.phi_flat().to_vec(),
            psi: self.table.psi_flat().to_vec(),
        }
    }

    /// A copy whose coordinates of vertex 0 overflow (every φ of its row is `f64::MAX`), so
    /// every deformation of that vertex is infinite: what a damaged hand-over from the worker
    /// looks like. The tests of the editor's and the page's fall-back to Fat Pad use it.
    pub fn with_overflowing_vertex(&self, rig: &Rig) -> Result<GcBaseline, RigError> {
        let nv = self.cage.cage.vertices().len();
        let mut phi = self.table.phi_flat().to_vec();
        phi[..nv].fill(f64::MAX);
        GcBaseline::from_parts(
            self.cage.cage.vertices().to_vec(),
            self.cage.cage.triangles().to_vec(),
            self.handle_vertex.clone(),
            phi,
            self.table.psi_flat().to_vec(),
            rig,
        )
    }

    /// A baseline from the parts [`GcBaseline::to_parts`] gives, checked against `rig`;
    /// it deforms exactly (bit for bit) as the baseline the parts came from. Only the
    /// cage's normals and areas are recomputed ([`Cage::new`]), no coordinate.
    ///
    /// The cage's `fixed` flags are not among the parts: every vertex but the handles'
    /// is marked fixed, which is what the baseline does with them (the plain-GC helpers
    /// and rim never move).
    ///
    /// Errors: [`RigError::Baseline`] if the handle count is not the rig's, a handle
    /// vertex is out of range or used twice, or the table is not `rig.rest.len()` rows of
    /// the cage's vertex and face counts; [`RigError::Green`] if the cage is not a valid
    /// cage (indices out of range, non-finite vertices, open, inward…) or a coordinate is
    /// not finite.
    pub fn from_parts(
        cage_vertices: Vec<DVec3>,
        cage_triangles: Vec<[u32; 3]>,
        handle_vertex: Vec<u32>,
        phi: Vec<f64>,
        psi: Vec<f64>,
        rig: &Rig,
    ) -> Result<GcBaseline, RigError> {
        if handle_vertex.len() != rig.handles.len() {
            return Err(RigError::Baseline(format!(
                "{} handle vertices for a rig of {} handles",
                handle_vertex.len(),
                rig.handles.len()
            )));
        }
        let (nv, nf, n) = (cage_vertices.len(), cage_triangles.len(), rig.rest.len());
        let mut fixed = vec![true; nv];
        for (h, &v) in handle_vertex.iter().enumerate() {
            match fixed.get_mut(v as usize) {
                Some(f) if *f => *f = false,
                Some(_) => {
                    return Err(RigError::Baseline(format!(
                        "handle {h} (`{}`) shares cage vertex {v} with another handle",
                        rig.handles[h].name
                    )))
                }
                None => {
                    return Err(RigError::Baseline(format!(
                        "handle {h} (`{}`) is cage vertex {v}, the cage has {nv}",
                        rig.handles[h].name
                    )))
                }
            }
        }
        if nv.checked_mul(n) != Some(phi.len()) || nf.checked_mul(n) != Some(psi.len()) {
            return Err(RigError::Baseline(format!(
                "{} φ and {} ψ values do not make {n} face vertices × ({nv} cage vertices, {nf} faces)",
                phi.len(),
                psi.len()
            )));
        }
        let cage = Cage::new(TriMesh::new(cage_vertices, cage_triangles))?;
        let table = CoordinateTable::from_parts(nv, nf, phi, psi)?;
        Ok(GcBaseline { cage: RigCage { name: "gc".into(), cage, fixed }, handle_vertex, table })
    }

    /// The posed face under plain GC: the cage's handle vertices moved by the pose, then
    /// the rig's jaw (the same jaw as under Fat Pad cages: it is no part of the cage).
    pub fn deform(&self, rig: &Rig, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        let deltas = rig.resolve(pose)?;
        let deformed = DeformedCage::new(&self.cage.cage, self.posed_cage(&deltas))?;
        let mut out = deformed.deform_table(&self.table)?;
        rig.add_jaw(pose, &mut out)?;
        Ok(out)
    }

    /// Where grab `h`'s skin point (a handle's, or the jaw's chin) is under `pose` with plain GC.
    pub fn skin_point(&self, rig: &Rig, pose: &Pose, h: usize) -> Result<DVec3, RigError> {
        let deltas = rig.resolve(pose)?;
        let point = rig.grab_point(h).ok_or_else(|| RigError::UnknownHandle(format!("#{h}")))?;
        Ok(self.point_with(&deltas, &point)? + rig.jaw_displacement_at_point(pose, &point)?)
    }

    /// The cage's vertices with each handle's vertex moved by its offset (`deltas` in rig order).
    pub(crate) fn posed_cage(&self, deltas: &[DVec3]) -> Vec<DVec3> {
        let mut verts = self.cage.cage.vertices().to_vec();
        for (h, d) in deltas.iter().enumerate() {
            verts[self.handle_vertex[h] as usize] += *d;
        }
        verts
    }

    /// The surface point `point` under the handle offsets `deltas` (rig order), the jaw at rest.
    fn point_with(&self, deltas: &[DVec3], point: &SkinPoint) -> Result<DVec3, RigError> {
        let deformed = DeformedCage::new(&self.cage.cage, self.posed_cage(deltas))?;
        let at = |v: u32| deformed.deform_slices(self.table.phi(v as usize), self.table.psi(v as usize));
        Ok(match point.as_vertex() {
            Some(v) => at(v),
            None => (0..3).map(|k| at(point.corners[k]) * point.weights[k]).sum(),
        })
    }

    /// Direct manipulation under plain GC, like [`Rig::solve_handle`]: the offset of handle
    /// `h` that puts its skin point (deformed by the single cage) at `target`, the other
    /// offsets of `pose` unchanged. Returns the offset and the residual distance.
    pub fn solve_handle(
        &self,
        rig: &Rig,
        pose: &Pose,
        h: usize,
        target: DVec3,
    ) -> Result<(DVec3, f64), RigError> {
        if rig.is_jaw(h) {
            let deltas = rig.resolve(pose)?;
            let chin = rig.grab_point(h).ok_or_else(|| RigError::UnknownHandle(JAW_HANDLE.into()))?;
            let chin_without_jaw = self.point_with(&deltas, &chin)?;
            return rig.solve_jaw(pose, chin_without_jaw, target);
        }
        let handle = rig.handles.get(h).ok_or_else(|| RigError::UnknownHandle(format!("#{h}")))?;
        if !target.is_finite() {
            return Err(RigError::NonFiniteOffset(handle.name.clone()));
        }
        let deltas = rig.resolve(pose)?;
        let start = deltas[h];
        let k = self.handle_vertex[h] as usize;
        let gain = match handle.point.as_vertex() {
            Some(v) => self.table.phi(v as usize)[k],
            None => (0..3)
                .map(|j| handle.point.weights[j] * self.table.phi(handle.point.corners[j] as usize)[k])
                .sum(),
        };
        let jaw = rig.jaw_displacement_at_point(pose, &handle.point)?;
        let f = |d: DVec3| {
            let mut moved = deltas.clone();
            moved[h] = d;
            // A cage that cannot be deformed (degenerate faces) counts as far off.
            self.point_with(&moved, &handle.point).map_or(DVec3::splat(f64::INFINITY), |p| p + jaw - target)
        };
        solve3(f, start, gain, SOLVE_ITERATIONS)
    }
}
