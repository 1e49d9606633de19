//! The rig worker's wasm module (built by `scripts/build-rig-wasm.sh`, a post-build hook of
//! the web build, into `dist/fatpad-rig.js` + `dist/fatpad-rig_bg.wasm`): rigging a plain head
//! in the page's rig worker (`web/rigging-worker.js`) with the `fatpad-rig` pipeline (the one
//! `fatpad rig` runs). Only the worker loads it, on demand: the editor's page ships none of the
//! registration, transfer and bake code. The worker holds one [`Rigger`]: the head's bytes
//! arrive once; it proposes landmarks (the pins of the page's rig panel), then rigs with the
//! landmarks the person moved and returns the rig `.glb`, which the page opens like any rig
//! file (and saves, so the next opening computes nothing).
//!
//! The template (the default face, its fat pads and landmarks) is fetched by the worker from
//! the page's origin (`public/`), not built into the wasm. Native builds compile (for clippy
//! and tests of the crates below); only wasm32 exports anything.
#![cfg(target_arch = "wasm32")]

use fatpad_core::DVec3;
use fatpad_rig::{Flow, RigError, TemplateRig};
use wasm_bindgen::prelude::*;

fn js_error(e: &RigError) -> JsError {
    JsError::new(&e.to_string())
}

fn set(object: &js_sys::Object, key: &str, value: &JsValue) -> Result<(), JsError> {
    js_sys::Reflect::set(object, &JsValue::from_str(key), value)
        .map(|_| ())
        .map_err(|_| JsError::new(&format!("cannot set `{key}` on the result")))
}

/// One head being rigged in the worker.
#[wasm_bindgen]
pub struct Rigger {
    head: fatpad_rig::Head,
    template: Option<TemplateRig>,
    /// The head's frame → the template's, once proposed.
    to_template: Option<fatpad_core::transfer::Similarity>,
}

#[wasm_bindgen]
impl Rigger {
    /// Reads the head from the file's bytes (`.glb`, self-contained `.gltf` or `.obj`). `mesh`:
    /// the index of the glTF mesh to rig (the page's choice), else the one with the most
    /// triangles (`fatpad rig`'s default). `name` is the file's name, for messages.
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: &[u8], name: &str, mesh: Option<u32>) -> Result<Rigger, JsError> {
        let ext = name.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase());
        let label = format!("“{name}”");
        let pick = mesh.map_or(fatpad_rig::HeadMesh::Largest, |i| fatpad_rig::HeadMesh::Index(i as usize));
        let head = fatpad_rig::load_head_mesh(bytes, ext.as_deref(), &fatpad_gltf::no_external, pick, &label)
            .map_err(|e| js_error(&e))?;
        Ok(Self { head, template: None, to_template: None })
    }

    /// The file's meshes that read as triangles, in file order: `[{ index, name, triangles }]`
    /// (one for an OBJ); the page offers a choice when there are several.
    pub fn meshes(&self) -> Result<js_sys::Array, JsError> {
        let list = js_sys::Array::new();
        for m in &self.head.meshes {
            let o = js_sys::Object::new();
            set(&o, "index", &JsValue::from_f64(m.index as f64))?;
            set(&o, "name", &JsValue::from_str(&m.name))?;
            set(&o, "triangles", &JsValue::from_f64(m.triangles as f64))?;
            list.push(&o);
        }
        Ok(list)
    }

    /// The index of the mesh being rigged (0 for an OBJ).
    pub fn mesh_index(&self) -> u32 {
        self.head.document.as_ref().map_or(0, |(_, i)| *i as u32)
    }

    /// Sets the template: the default face's `.glb`, `fatpads.json` and `landmarks.json`
    /// (as served from `public/`).
    pub fn set_template(
        &mut self,
        face_glb: &[u8],
        fatpads_json: &str,
        landmarks_json: &str,
    ) -> Result<(), JsError> {
        let t = fatpad_rig::Template::from_json(fatpads_json)
            .map_err(|e| JsError::new(&format!("the fat pad template: {e}")))?;
        self.template = Some(
            TemplateRig::new(face_glb, "the default face", &t, landmarks_json).map_err(|e| js_error(&e))?,
        );
        Ok(())
    }

    /// Welded vertices of the head.
    pub fn vertex_count(&self) -> usize {
        self.head.mesh.welded.mesh.positions.len()
    }

    /// The welded triangles (3 indices each), for the panel's picture.
    pub fn triangles(&self) -> Vec<u32> {
        self.head.mesh.welded.mesh.triangles.iter().flatten().copied().collect()
    }

    /// Proposes the landmarks: `{ positions: Float64Array, landmarks: [{ name, position }] }`,
    /// both in the template's frame (+Y up, +Z front, metres: what the panel draws); the
    /// head's units and axes detected on the way.
    pub fn propose(&mut self) -> Result<js_sys::Object, JsError> {
        let template = self.template.as_ref().ok_or_else(|| JsError::new("no template set"))?;
        let p =
            fatpad_rig::propose_landmarks(template, &self.head.mesh.welded.mesh).map_err(|e| js_error(&e))?;
        let s = p.to_template;
        self.to_template = Some(s);
        let positions: Vec<f64> =
            self.head.mesh.welded.mesh.positions.iter().flat_map(|&q| s.apply(q).to_array()).collect();
        let list = js_sys::Array::new();
        for (name, at, vertex) in &p.landmarks {
            let o = js_sys::Object::new();
            set(&o, "name", &JsValue::from_str(name))?;
            let q = s.apply(*at);
            set(&o, "position", &js_sys::Float64Array::from(&q.to_array()[..]).into())?;
            set(&o, "vertex", &JsValue::from_f64(f64::from(*vertex)))?;
            list.push(&o);
        }
        let out = js_sys::Object::new();
        set(&out, "positions", &js_sys::Float64Array::from(positions.as_slice()).into())?;
        set(&out, "landmarks", &list)?;
        Ok(out)
    }

    /// Rigs the head. `landmarks`: names and positions `[x, y, z]` in the template's frame
    /// (as [`Rigger::propose`] gave them) of the landmarks the person placed, or empty for
    /// automatic ones. `progress(stage, fraction)` hears every step (stage named, fraction of
    /// the whole run); returning `true` from it cancels. Returns `{ glb: Uint8Array,
    /// report: string }` (the report as `fatpad rig --json` prints it).
    pub fn rig(
        &self,
        names: Vec<String>,
        positions: &[f64],
        progress: &js_sys::Function,
    ) -> Result<js_sys::Object, JsError> {
        let template = self.template.as_ref().ok_or_else(|| JsError::new("no template set"))?;
        if positions.len() != 3 * names.len() {
            return Err(JsError::new("landmarks: one [x, y, z] per name"));
        }
        let landmarks: Option<Vec<(String, DVec3)>> = if names.is_empty() {
            None
        } else {
            let back = self
                .to_template
                .ok_or_else(|| JsError::new("landmarks before a proposal: call propose first"))?
                .inverse();
            Some(
                names
                    .iter()
                    .zip(positions.chunks_exact(3))
                    .map(|(n, c)| (n.clone(), back.apply(DVec3::new(c[0], c[1], c[2]))))
                    .collect(),
            )
        };
        let mut callback = |p: fatpad_rig::Progress| {
            let answer = progress.call2(
                &JsValue::NULL,
                &JsValue::from_str(p.stage.label()),
                &JsValue::from_f64(p.overall()),
            );
            if answer.is_ok_and(|a| a.is_truthy()) {
                Flow::Cancel
            } else {
                Flow::Continue
            }
        };
        let h = &self.head;
        let r = fatpad_rig::rig_head(template, &h.mesh, landmarks.as_deref(), &mut callback)
            .map_err(|e| js_error(&e))?;
        let report = fatpad_rig::report_json(&h.file, &h.name, "", &h.mesh, &r, 0.0);
        let glb = fatpad_rig::rig_glb(h, &r, &report).map_err(|e| js_error(&e))?.glb;
        let out = js_sys::Object::new();
        set(&out, "glb", &js_sys::Uint8Array::from(glb.as_slice()).into())?;
        set(&out, "report", &JsValue::from_str(&report.to_string()))?;
        Ok(out)
    }
}
