//! wasm-only: the heavy work of the editor, run inside a module Web Worker (`web/worker.js`)
//! so the page stays responsive: the dense Green coordinates of the plain-GC baseline, the
//! fit of a pose to the reference ("auto-pose") and the distance of a posed face to it.
//!
//! Every method reports progress through a JavaScript callback and returns typed errors as
//! `JsError`s with a readable message; no input panics. Should something panic anyway, the
//! message is kept for [`Compute::panic_message`] and the worker is to be replaced.

use fatpad_core::deformer::{Deformer, Mode};
use fatpad_core::fit::{fit_pose_with_progress, FitParams};
use fatpad_core::rig::{BakeParams, GcBaseline, Rig};
use fatpad_core::study::{run_study, StudyParams};
use fatpad_core::DVec3;
use fatpad_gltf::rig::read_rig_glb;
use wasm_bindgen::prelude::*;

use crate::reference::ReferenceDistance;

/// Calls `progress(fraction)`; an exception in the callback is ignored (progress is advisory).
fn report(progress: &js_sys::Function, fraction: f64) {
    let _ignored = progress.call1(&JsValue::NULL, &JsValue::from_f64(fraction));
}

/// Flat `x, y, z` as points, checked against the rig's welded vertex count.
fn points(xyz: &[f64], expected: usize, what: &str) -> Result<Vec<DVec3>, JsError> {
    if xyz.len() != 3 * expected {
        return Err(JsError::new(&format!(
            "{what}: {} numbers for {expected} vertices (x, y, z each: {} expected)",
            xyz.len(),
            3 * expected
        )));
    }
    let out: Vec<DVec3> = xyz.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect();
    if let Some(v) = out.iter().position(|p| !p.is_finite()) {
        return Err(JsError::new(&format!("{what}: vertex {v} is not finite")));
    }
    Ok(out)
}

fn set(object: &js_sys::Object, key: &str, value: &JsValue) -> Result<(), JsError> {
    js_sys::Reflect::set(object, &JsValue::from_str(key), value)
        .map(|_| ())
        .map_err(|_| JsError::new(&format!("cannot set `{key}` on the result")))
}

/// Share of a plain-GC fit's progress bar given to building the baseline when it is not
/// built yet. Natively, on the default face (3260 vertices, a 73-vertex cage), the build
/// takes 0.07–0.25 s and the plain-GC fit 3.5–5 s (40 iterations).
const GC_BUILD_SHARE: f64 = 0.05;

/// The editor's worker-side computations on one rig.
#[wasm_bindgen]
pub struct Compute {
    rig: Rig,
    /// The rig file's face (its expression units) and bytes (the library export keeps them).
    face: fatpad_gltf::rig::RiggedFace,
    rig_glb: Vec<u8>,
    gc: Option<GcBaseline>,
    reference: Option<ReferenceDistance>,
}

#[wasm_bindgen]
impl Compute {
    /// Reads the rig from a rigged `.glb` (`fatpad bake`); the same bytes the page opened.
    #[wasm_bindgen(constructor)]
    /// The bytes are moved into the worker's wasm memory once and kept (no further copy).
    pub fn new(rig_glb: Vec<u8>) -> Result<Compute, JsError> {
        crate::panic::install(|_| {});
        let (face, rig) =
            read_rig_glb(&rig_glb).map_err(|e| JsError::new(&format!("cannot read the rig: {e}")))?;
        Ok(Self { rig, face, rig_glb, gc: None, reference: None })
    }

    /// The first panic message of this wasm instance, if it panicked (the instance must then
    /// be replaced: start a new worker).
    pub fn panic_message() -> Option<String> {
        crate::panic::message()
    }

    /// Panics on purpose, for the tests of a worker that crashes in the middle of a job
    /// (`web/worker.js` calls it from a progress callback when armed). Not part of the API.
    pub fn panic_for_tests() {
        panic!("Compute::panic_for_tests was called");
    }

    /// Number of welded vertices of the rig (positions are `3 ×` this many numbers).
    pub fn vertex_count(&self) -> usize {
        self.rig.rest.len()
    }

    /// The paper's plain-GC baseline with the default bake settings (as `fatpad pose --mode gc`
    /// and `fatpad fit --mode gc`), built once and cached; `progress(fraction)` in [0, 1].
    ///
    /// Returns `{ cageVertices: Float64Array (x, y, z), cageTriangles: Uint32Array (3 per
    /// face), handleVertex: Uint32Array (per rig handle), phi: Float64Array (vertices ×
    /// cage vertices), psi: Float64Array (vertices × cage faces) }`: the arguments of
    /// `GcBaseline::from_parts`, fresh buffers the worker can transfer.
    pub fn gc_baseline(&mut self, progress: &js_sys::Function) -> Result<js_sys::Object, JsError> {
        let gc = self.baseline(&mut |f| report(progress, f))?;
        let cage = &gc.cage.cage;
        let vertices: Vec<f64> = cage.vertices().iter().flat_map(|v| v.to_array()).collect();
        let triangles: Vec<u32> = cage.triangles().iter().flatten().copied().collect();
        let out = js_sys::Object::new();
        set(&out, "cageVertices", &js_sys::Float64Array::from(&vertices[..]).into())?;
        set(&out, "cageTriangles", &js_sys::Uint32Array::from(&triangles[..]).into())?;
        set(&out, "handleVertex", &js_sys::Uint32Array::from(&gc.handle_vertex[..]).into())?;
        set(&out, "phi", &js_sys::Float64Array::from(gc.table.phi_flat()).into())?;
        set(&out, "psi", &js_sys::Float64Array::from(gc.table.psi_flat()).into())?;
        Ok(out)
    }

    /// Sets the reference expression: welded positions, flat `x, y, z`, the rig's order.
    pub fn set_reference(&mut self, welded_xyz: &[f64]) -> Result<(), JsError> {
        let reference = points(welded_xyz, self.rig.rest.len(), "the reference")?;
        let distance = ReferenceDistance::new(&self.rig.triangles, reference)
            .map_err(|e| JsError::new(&e.to_string()))?;
        self.reference = Some(distance);
        Ok(())
    }

    /// Whether a reference is set.
    pub fn has_reference(&self) -> bool {
        self.reference.is_some()
    }

    /// `[rms, max, map]`: the symmetric RMS and maximum Hausdorff distances, metres, between
    /// the posed face (welded positions, flat `x, y, z`) and the reference, as `fatpad fit`
    /// reports them, and the distance map the page colours the skin with: a `Float32Array`,
    /// per welded vertex its distance to the reference's surface, metres.
    pub fn measure(&self, posed_welded_xyz: &[f64]) -> Result<js_sys::Array, JsError> {
        let distance = self.reference.as_ref().ok_or_else(|| JsError::new("no reference is set"))?;
        let posed = points(posed_welded_xyz, self.rig.rest.len(), "the posed face")?;
        let (rms, max, map) = distance.measure_with_map(&posed).map_err(|e| JsError::new(&e.to_string()))?;
        Ok(js_sys::Array::of3(
            &JsValue::from_f64(rms),
            &JsValue::from_f64(max),
            &js_sys::Float32Array::from(map.as_slice()),
        ))
    }

    /// Fits a pose to the reference (`fatpad fit` with its default settings): `mode` is
    /// `"fatpad"` (Fat Pad cages) or `"gc"` (the plain-GC baseline, built first if needed,
    /// which counts as the first part of the progress). Returns the pose file,
    /// `{"handles": {NAME: [dx, dy, dz]}}` (`fatpad_editor::pose_to_json`).
    pub fn fit(&mut self, mode: &str, progress: &js_sys::Function) -> Result<String, JsError> {
        let (start, share) = self.prepare(mode, "fit", progress)?;
        let (target, deformer) = self.deformer(mode)?;
        let fit = fit_pose_with_progress(&self.rig, target, deformer, &FitParams::default(), &mut |f| {
            report(progress, start + share * f)
        })
        .map_err(|e| JsError::new(&format!("fit: {e}")))?;
        Ok(fatpad_editor::pose_to_json(&fit.pose))
    }

    /// The scripted person of `fatpad study` on the reference (`fatpad_core::study`): `drags`
    /// grabs of the handle farthest from its place, each dragged there with the editor's
    /// direct manipulation of `mode` and undone if the face got no closer. Returns `{ rest,
    /// drags: [{ handle, kept, rms, pose }], pose, rms, max }`: distances in
    /// metres, poses as pose files (`fatpad_editor::pose_to_json`). What the page's Replay
    /// button animates.
    pub fn study(
        &mut self,
        mode: &str,
        drags: usize,
        progress: &js_sys::Function,
    ) -> Result<js_sys::Object, JsError> {
        self.prepare(mode, "study", progress)?;
        let (target, deformer) = self.deformer(mode)?;
        let params = StudyParams { drags, ..StudyParams::default() };
        let study = run_study(&self.rig, target, deformer, &params)
            .map_err(|e| JsError::new(&format!("replay: {e}")))?;
        let list = js_sys::Array::new();
        for d in &study.drags {
            let drag = js_sys::Object::new();
            set(&drag, "handle", &JsValue::from_str(self.rig.grab_name(d.handle)))?;
            set(&drag, "kept", &JsValue::from_bool(d.kept))?;
            set(&drag, "rms", &JsValue::from_f64(d.rms))?;
            set(&drag, "pose", &JsValue::from_str(&fatpad_editor::pose_to_json(&d.pose)))?;
            list.push(&drag);
        }
        report(progress, 1.0);
        let out = js_sys::Object::new();
        set(&out, "rest", &JsValue::from_f64(study.rest.rms))?;
        set(&out, "drags", &list)?;
        set(&out, "pose", &JsValue::from_str(&fatpad_editor::pose_to_json(&study.pose)))?;
        set(&out, "rms", &JsValue::from_f64(study.hausdorff.rms))?;
        set(&out, "max", &JsValue::from_f64(study.hausdorff.max))?;
        Ok(out)
    }
}

#[wasm_bindgen]
impl Compute {
    /// The rig file with every expression of a pose library file (JSON text,
    /// `docs/library-format.md`) as a named morph target and animation, and the library in the
    /// mesh's extras (`fatpad_gltf::write_library_glb`, what `fatpad library` writes).
    pub fn library_glb(&self, library_json: &str) -> Result<Vec<u8>, JsError> {
        let library =
            fatpad_gltf::PoseLibrary::from_json(library_json).map_err(|e| JsError::new(&e.to_string()))?;
        if library.poses.is_empty() {
            return Err(JsError::new("the library is empty: save an expression first"));
        }
        let written = fatpad_gltf::write_library_glb(&self.rig_glb, &library)
            .map_err(|e| JsError::new(&format!("cannot export the library: {e}")))?;
        Ok(written.glb)
    }

    /// The closest mix of the face's expression units (its morph targets, ARKit's 52 on the
    /// default face) to a pose file's pose, weights in [0, 1] (`fatpad arkit --json`):
    /// `{ weights: { NAME: w }, residual_rms_mm, residual_max_mm, pose_rms_mm }`.
    pub fn arkit_weights(&self, pose_json: &str) -> Result<js_sys::Object, JsError> {
        if self.face.targets.is_empty() {
            return Err(JsError::new("this face has no expression units (morph targets) to mix"));
        }
        let pose =
            fatpad_editor::pose_from_json(pose_json, &self.rig).map_err(|e| JsError::new(&e.to_string()))?;
        let posed = self.rig.deform(&pose).map_err(|e| JsError::new(&e.to_string()))?;
        // Welded vertices, each once (seams do not count twice): its first render vertex.
        let mut first = vec![usize::MAX; self.rig.rest.len()];
        for (r, &w) in self.face.render_to_welded.iter().enumerate().rev() {
            if let Some(f) = first.get_mut(w as usize) {
                *f = r;
            }
        }
        if first.contains(&usize::MAX) {
            return Err(JsError::new("a welded vertex has no render vertex"));
        }
        let units: Vec<Vec<DVec3>> =
            self.face.targets.iter().map(|(_, d)| first.iter().map(|&r| d[r]).collect()).collect();
        let target: Vec<DVec3> = posed.iter().zip(&self.rig.rest).map(|(p, q)| *p - *q).collect();
        let fit =
            fatpad_core::arkit::fit_units(&units, &target, &fatpad_core::arkit::UnitFitParams::default())
                .map_err(|e| JsError::new(&format!("ARKit fit: {e}")))?;
        let weights = js_sys::Object::new();
        for ((name, _), w) in self.face.targets.iter().zip(&fit.weights) {
            set(&weights, name, &JsValue::from_f64(*w))?;
        }
        let out = js_sys::Object::new();
        set(&out, "weights", &weights)?;
        set(&out, "residual_rms_mm", &JsValue::from_f64(fit.residual_rms * 1000.0))?;
        set(&out, "residual_max_mm", &JsValue::from_f64(fit.residual_max * 1000.0))?;
        set(&out, "pose_rms_mm", &JsValue::from_f64(fit.target_rms * 1000.0))?;
        Ok(out)
    }
}

impl Compute {
    /// Checks that a reference is set and `mode` names a deformation (`job` names the request
    /// in the message), and builds the plain-GC baseline first when `mode` is `"gc"` and it is
    /// missing, as the first part of the progress. Returns where the job's own progress starts
    /// and its share of the bar.
    fn prepare(&mut self, mode: &str, job: &str, progress: &js_sys::Function) -> Result<(f64, f64), JsError> {
        if self.reference.is_none() {
            return Err(JsError::new("no reference is set"));
        }
        match Mode::from_name(mode) {
            None => Err(JsError::new(&format!("{job} mode must be \"fatpad\" or \"gc\", not {mode:?}"))),
            Some(Mode::Gc) if self.gc.is_none() => {
                self.baseline(&mut |f| report(progress, f * GC_BUILD_SHARE))?;
                Ok((GC_BUILD_SHARE, 1.0 - GC_BUILD_SHARE))
            }
            Some(_) => Ok((0.0, 1.0)),
        }
    }

    /// The reference and the deformation of `mode` (after [`Self::prepare`]).
    fn deformer(&self, mode: &str) -> Result<(&[DVec3], Deformer<'_>), JsError> {
        let mode = Mode::from_name(mode).ok_or_else(|| JsError::new(&format!("unknown mode {mode:?}")))?;
        let target = self.reference.as_ref().ok_or_else(|| JsError::new("no reference is set"))?.reference();
        let deformer = Deformer::new(mode, self.gc.as_ref());
        if deformer.mode() != mode {
            return Err(JsError::new("the plain GC baseline is missing"));
        }
        Ok((target, deformer))
    }

    /// The cached baseline, built on first use.
    fn baseline(&mut self, progress: &mut dyn FnMut(f64)) -> Result<&GcBaseline, JsError> {
        if self.gc.is_none() {
            let params = BakeParams::default();
            // A head rigged in its own unit and axes: built in the template's frame.
            let gc = match &self.face.to_template {
                Some(frame) => GcBaseline::in_frame(&self.rig, frame, &params, progress),
                None => GcBaseline::new_with_progress(&self.rig, &params, progress),
            }
            .map_err(|e| JsError::new(&format!("plain GC baseline: {e}")))?;
            self.gc = Some(gc);
        } else {
            progress(1.0);
        }
        self.gc.as_ref().ok_or_else(|| JsError::new("the plain GC baseline is missing"))
    }
}
