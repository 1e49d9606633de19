//! wasm-only: `WebHandle`, the editor's JavaScript surface (`web/app.js` holds one). Each
//! method forwards to the app (`app`), the runner (`runner`) or a page service (`page`) and
//! turns its error into the message the page shows (`page::finish`); the pose library's
//! methods are in `library`.

use std::rc::Rc;

use wasm_bindgen::prelude::*;
use web_sys::{HtmlCanvasElement, HtmlElement};

use super::app::{App, View};
use super::page::{fetch_bytes, finish, install_panic_hook, set_error_line, show_error};
use super::runner::{open_bytes, run, Shared};
use crate::panic::has_panicked;
use fatpad_core::deformer::Mode;

/// The page's handle on the running viewer: create one, `start` it on a canvas, query it.
#[wasm_bindgen]
pub struct WebHandle {
    shared: Rc<Shared>,
}

#[wasm_bindgen]
impl WebHandle {
    /// Installs the panic hook (panics show in the page and in the console).
    #[wasm_bindgen(constructor)]
    #[allow(clippy::new_without_default)]
    pub fn new() -> Self {
        install_panic_hook();
        Self { shared: Shared::register() }
    }

    /// Starts the viewer on `canvas`, writing the backend and progress to `status` and failures
    /// to `error` (as text). Reads `?model=URL` (default `public/rig.glb`) and
    /// `?backend=webgpu|webgl2`. The promise resolves with the backend name once the first
    /// frame with the model is drawn, and rejects with a readable message. From then on the
    /// canvas sends `fatpad-change` events (they bubble; `detail` lists what changed:
    /// `"pose"`, `"history"`, `"figures"`, `"mode"`, `"model"`, `"gpu"`).
    pub fn start(
        &self,
        canvas: HtmlCanvasElement,
        status: HtmlElement,
        error: HtmlElement,
    ) -> js_sys::Promise {
        let shared = Rc::clone(&self.shared);
        set_error_line(error);
        *shared.status.borrow_mut() = Some(status);
        wasm_bindgen_futures::future_to_promise(async move {
            match run(&shared, canvas).await {
                Ok(backend) => Ok(JsValue::from_str(&backend)),
                Err(message) => {
                    show_error(&message);
                    Err(js_sys::Error::new(&message).into())
                }
            }
        })
    }

    /// `"WebGPU"` or `"WebGL2"` once the GPU is up, else `undefined`.
    pub fn backend(&self) -> Option<String> {
        self.shared.app.try_borrow().ok()?.as_ref().map(|app| app.stage.backend().to_owned())
    }

    /// Figures for tests and the curious: `{ backend, frames, firstFrameMs, vertices,
    /// triangles, samples, width, height, readMs, deformMs, deformMsMean, deforms, frameMs,
    /// frameMsMean, model, gpuLost, gpuRestores, autosaves, devicePixelRatio }` and, with a face
    /// open, `{ seconds, manipulations, undos, redos, handles, props, mode, view }` (`props`:
    /// the file's other meshes drawn with the face).
    pub fn stats(&self) -> JsValue {
        let figures = match self.shared.app.try_borrow() {
            Ok(app) => app.as_ref().map_or_else(js_sys::Object::new, App::figures),
            Err(_) => js_sys::Object::new(),
        };
        let dpr = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio());
        let _ = js_sys::Reflect::set(&figures, &"devicePixelRatio".into(), &dpr.into());
        figures.into()
    }

    /// Whether the Rust side has panicked (the page then shows the message).
    pub fn has_panicked(&self) -> bool {
        has_panicked()
    }

    /// The first panic message, if any.
    pub fn panic_message(&self) -> Option<String> {
        crate::panic::message()
    }

    /// Opens the rigged `.glb` at `url` instead of the open face. Resolves once it is drawn;
    /// rejects with the message the page shows (the open face then stays as it was).
    pub fn load_model(&self, url: String) -> js_sys::Promise {
        let shared = Rc::clone(&self.shared);
        wasm_bindgen_futures::future_to_promise(async move {
            let result = match crate::policy::check_model_url(&url) {
                Err(e) => Err(e),
                Ok(()) => fetch_bytes(&url).await,
            };
            let result = match result {
                Ok(bytes) => open_bytes(&shared, bytes, &url, &url),
                Err(e) => Err(e),
            };
            let result = finish(result).map(|()| JsValue::UNDEFINED);
            shared.flush_changes();
            result
        })
    }

    /// Opens a rigged `.glb` from bytes (a file picked or dropped by the user, named `name`).
    pub fn open_file(&self, bytes: Vec<u8>, name: &str) -> Result<(), JsValue> {
        let result = finish(open_bytes(&self.shared, bytes, name, &format!("file:{name}")));
        self.shared.flush_changes();
        result
    }

    /// The current pose as a pose file, `{"handles": {NAME: [dx, dy, dz]}}`.
    pub fn pose_json(&self) -> Result<String, JsValue> {
        self.with_face(|app| app.face.as_ref().map(|f| f.doc.pose_json()))
    }

    /// Replaces the pose by a pose file, as one undoable step. A bad file is refused with
    /// a message (shown in the page) and the pose is unchanged.
    pub fn set_pose_json(&self, text: &str) -> Result<(), JsValue> {
        let result = self.with_face(|app| app.edit(|doc| doc.load_pose_json(text).map(drop)))?;
        finish(result.map_err(|e| format!("Could not use the pose: {e}")))
    }

    /// Starts a replay (the reference panel's Replay button): the poses shown by
    /// [`Self::replay_show`] until [`Self::replay_end`] make one undo step, back to the pose now.
    pub fn replay_begin(&self) -> Result<(), JsValue> {
        self.with_face(|app| {
            let face = app.face.as_mut()?;
            face.doc.end_all_drags();
            face.replay_before = Some(face.doc.pose().clone());
            Some(())
        })
    }

    /// Shows a pose of the replay (a pose file) without an undo step of its own.
    pub fn replay_show(&self, text: &str) -> Result<(), JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_mut()?;
            if face.replay_before.is_none() {
                return Some(Err("no replay is running".to_owned()));
            }
            let shown = fatpad_editor::pose_from_json(text, face.doc.rig())
                .map_err(|e| e.to_string())
                .and_then(|pose| face.doc.restore_pose(pose).map_err(|e| e.to_string()));
            app.pose_changed();
            Some(shown.map_err(|e| format!("Could not replay the pose: {e}")))
        })?;
        finish(result)
    }

    /// Ends the replay: the pose shown last stays, one undo step goes back to the pose before
    /// it. Returns whether the pose changed.
    pub fn replay_end(&self) -> Result<bool, JsValue> {
        self.with_face(|app| {
            let face = app.face.as_mut()?;
            let changed = face.replay_before.take().is_some_and(|before| face.doc.commit_gesture(before));
            app.changes.push("history");
            Some(changed)
        })
    }

    /// Steps back one edit; returns whether there was one.
    pub fn undo(&self) -> Result<bool, JsValue> {
        self.with_face(|app| app.edit(|doc| doc.undo()))
    }

    /// Steps forward one undone edit; returns whether there was one.
    pub fn redo(&self) -> Result<bool, JsValue> {
        self.with_face(|app| app.edit(|doc| doc.redo()))
    }

    /// Back to the rest pose (undoable); returns whether anything changed.
    pub fn reset(&self) -> Result<bool, JsValue> {
        self.with_face(|app| app.edit(|doc| doc.reset()))
    }

    /// Whether there is an edit to undo and one to redo: `[canUndo, canRedo]`.
    pub fn can_undo_redo(&self) -> Result<js_sys::Array, JsValue> {
        self.with_face(|app| {
            let history = app.face.as_ref()?.doc.history();
            Some(js_sys::Array::of2(&(history.undo_len() > 0).into(), &(history.redo_len() > 0).into()))
        })
    }

    /// Turns symmetry (a drag moves the twin handle mirrored in x) on or off.
    pub fn set_symmetry(&self, on: bool) -> Result<(), JsValue> {
        self.with_face(|app| app.face.as_mut().map(|f| f.doc.set_symmetry(on)))
    }

    /// Whether symmetry is on.
    pub fn symmetry(&self) -> Result<bool, JsValue> {
        self.with_face(|app| app.face.as_ref().map(|f| f.doc.symmetry()))
    }

    /// Every handle: `{ name, twin, x, y, visible, held }`, `x, y` its skin point in CSS px
    /// of the page (client coordinates), `twin` the twin's name or `null`.
    pub fn handles(&self) -> Result<js_sys::Array, JsValue> {
        self.with_face(App::handle_list)
    }

    /// The posed render-vertex positions, flat `x, y, z` (for tests).
    pub fn positions(&self) -> Result<js_sys::Float32Array, JsValue> {
        self.with_face(|app| app.face.as_ref().map(|f| js_sys::Float32Array::from(f.positions())))
    }

    /// The rest render-vertex positions, flat `x, y, z`.
    pub fn rest_positions(&self) -> Result<js_sys::Float32Array, JsValue> {
        self.with_face(|app| app.face.as_ref().map(|f| js_sys::Float32Array::from(f.rest_positions())))
    }

    /// The box of each of the file's other meshes as drawn, in the face's frame (that of
    /// `rest_positions`): flat `min x, y, z, max x, y, z` per mesh, in `stats().props` order.
    pub fn prop_bounds(&self) -> Result<js_sys::Float32Array, JsValue> {
        self.with_face(|app| {
            let flat: Vec<f32> = app.face.as_ref()?.props.iter().flat_map(|p| bounds(&p.positions)).collect();
            Some(js_sys::Float32Array::from(flat.as_slice()))
        })
    }

    /// Render vertices of the pad of the handle named `name`.
    pub fn pad_vertices(&self, name: &str) -> Result<js_sys::Uint32Array, JsValue> {
        let vertices = self.with_face(|app| {
            let face = app.face.as_ref()?;
            let h = face.doc.rig().handle_index(name)?;
            Some(js_sys::Uint32Array::from(face.pad_vertices(h)))
        });
        vertices.map_err(|_| JsValue::from(js_sys::Error::new(&format!("no handle named “{name}”"))))
    }

    /// Colours the skin: `"skin"` (lit skin), `"pads"` (each fat pad its colour), `"heat"`
    /// (displacement from the rest face, static dark blue, red at 8 mm) or `"distance"` (to the
    /// reference, dark blue where it matches, red at 4 mm; the skin without a reference).
    pub fn set_view(&self, name: &str) -> Result<(), JsValue> {
        let view = View::parse(name).ok_or_else(|| js_sys::Error::new(&format!("no view “{name}”")))?;
        self.with_face(|app| {
            app.view = view;
            app.decorations_changed();
            Some(())
        })
    }

    /// The skin colouring: `"skin"`, `"pads"` or `"heat"`.
    pub fn view(&self) -> Result<String, JsValue> {
        self.with_face(|app| Some(app.view.name().to_owned()))
    }

    /// Shows or hides the cage wireframe (the two Fat Pad cages, or the plain-GC cage).
    pub fn set_cage_visible(&self, on: bool) -> Result<(), JsValue> {
        self.with_face(|app| {
            app.cage_visible = on;
            app.decorations_changed();
            Some(())
        })
    }

    /// The bytes of the open rig file, for the worker (plain-GC coordinates, fits, distance
    /// map): one copy out of the wasm memory, which the page transfers to the worker.
    pub fn model_bytes(&self) -> Result<js_sys::Uint8Array, JsValue> {
        self.with_face(|app| Some(js_sys::Uint8Array::from(app.model_bytes.as_slice())))
    }

    /// Hands in the plain-GC baseline the worker computed (`Compute.gc_baseline`).
    pub fn set_gc_baseline(
        &self,
        cage_vertices: &[f64],
        cage_triangles: &[u32],
        handle_vertex: &[u32],
        phi: Vec<f64>,
        psi: Vec<f64>,
    ) -> Result<(), JsValue> {
        let result = self.with_face(|app| {
            Some(app.set_gc_baseline(cage_vertices, cage_triangles, handle_vertex, phi, psi))
        })?;
        finish(result)
    }

    /// Switches the deformation: `"fatpad"` or `"gc"` (after `set_gc_baseline`). The pose
    /// stays: the same handle offsets, another deformation.
    pub fn set_mode(&self, name: &str) -> Result<(), JsValue> {
        let Some(mode) = Mode::from_name(name) else {
            return Err(js_sys::Error::new(&format!("no mode “{name}”")).into());
        };
        let result = self.with_face(|app| {
            let changed = app.face.as_mut()?.doc.set_mode(mode);
            app.changes.push("mode");
            app.pose_changed();
            app.decorations_changed();
            Some(changed.map_err(|e| e.to_string()))
        })?;
        finish(result)
    }

    /// The deformation in use: `"fatpad"` or `"gc"`.
    pub fn mode(&self) -> Result<String, JsValue> {
        self.with_face(|app| Some(app.face.as_ref()?.doc.mode().name().to_owned()))
    }

    /// Whether the plain-GC coordinates are there (`set_gc_baseline` was called for this face).
    pub fn has_gc(&self) -> Result<bool, JsValue> {
        self.with_face(|app| Some(app.face.as_ref()?.doc.has_baseline()))
    }

    /// The posed face as a file: `"glb"` (binary glTF) or `"obj"`, render vertices in the
    /// file's order, with the deformation in use.
    pub fn export_mesh(&self, format: &str) -> Result<js_sys::Uint8Array, JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_ref()?;
            Some(match format {
                "glb" => face.export_glb().map_err(|e| format!("Could not write the .glb: {e}")),
                "obj" => Ok(face.export_obj().into_bytes()),
                _ => Err(format!("no mesh format “{format}”")),
            })
        })?;
        finish(result.map(|bytes| js_sys::Uint8Array::from(bytes.as_slice())))
    }

    /// The face as `.glb` "as a morph target": the rest face stays the base (and the rig stays
    /// in the file), the pose is added as a morph target named `name` with weight 1 in
    /// `mesh.weights`. A name that is empty or taken by one of the face's targets is refused.
    pub fn export_glb_as_target(&self, name: &str) -> Result<js_sys::Uint8Array, JsValue> {
        let name = name.trim();
        let result = self.with_face(|app| {
            let face = app.face.as_ref()?;
            Some(if name.is_empty() {
                Err("The morph target needs a name.".to_owned())
            } else {
                face.export_glb_as(&fatpad_gltf::PosedAs::Target(name.to_owned()))
                    .map_err(|e| format!("Could not write the .glb: {e}"))
            })
        })?;
        finish(result.map(|bytes| js_sys::Uint8Array::from(bytes.as_slice())))
    }

    /// The reference expressions on offer: `[{ id, label, group }]`, the paper's
    /// combinations (`group: "combination"`) then every expression unit of the file
    /// (`group: "unit"`, id = label = the morph target's name).
    pub fn references(&self) -> Result<js_sys::Array, JsValue> {
        self.with_face(App::reference_list)
    }

    /// Chooses reference `id` (from `references`): shows it as a ghost (if on) and returns its
    /// welded positions, flat `x, y, z` (what the worker measures against and fits to). The
    /// distance map comes from the worker: `set_distance_map`.
    pub fn set_reference(&self, id: &str) -> Result<js_sys::Float64Array, JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_ref()?;
            let mix: Vec<(String, f64)> = match crate::reference::COMBINATIONS.iter().find(|p| p.id == id) {
                Some(preset) => preset.mix.iter().map(|(n, w)| ((*n).to_owned(), *w)).collect(),
                None => vec![(id.to_owned(), 1.0)],
            };
            Some(
                crate::reference::mix_positions(&face.source, face.doc.rig(), &mix)
                    .map_err(|e| format!("Could not build the reference: {e}")),
            )
        })?;
        finish(result.map(|positions| self.use_reference(positions)))
    }

    /// Uses a mesh of the face's topology (an .obj or .glb the user picked, named `name`) as
    /// the reference; returns its welded positions like `set_reference`. A file of another
    /// topology is refused with both vertex counts and the reference stays as it was.
    pub fn set_reference_file(&self, bytes: &[u8], name: &str) -> Result<js_sys::Float64Array, JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_ref()?;
            Some(
                crate::reference::reference_from_file(bytes, name, &face.source, face.doc.rig())
                    .map_err(|e| format!("Could not use “{name}” as the reference: {e}")),
            )
        })?;
        finish(result.map(|positions| self.use_reference(positions)))
    }

    /// No reference (the ghost goes).
    pub fn clear_reference(&self) -> Result<(), JsValue> {
        self.with_face(|app| {
            app.reference = None;
            app.decorations_changed();
            app.frame_home();
            Some(())
        })
    }

    /// Shows or hides the reference over the face.
    pub fn set_ghost_visible(&self, on: bool) -> Result<(), JsValue> {
        self.with_face(|app| {
            app.ghost_visible = on;
            app.decorations_changed();
            app.frame_with_ghost();
            Some(())
        })
    }

    /// The posed welded positions (the rig's vertices), flat `x, y, z`: what the worker
    /// measures against the reference.
    pub fn welded_positions(&self) -> Result<js_sys::Float64Array, JsValue> {
        self.with_face(|app| {
            let flat: Vec<f64> = app.face.as_ref()?.welded().iter().flat_map(|p| p.to_array()).collect();
            Some(js_sys::Float64Array::from(flat.as_slice()))
        })
    }

    /// Hands in the distance map the worker measured (`Compute.measure`'s third value: per
    /// welded vertex, metres, pose → reference); the distance view shows it. Refused when no
    /// reference is chosen or the count is not the face's.
    pub fn set_distance_map(&self, welded: &[f32]) -> Result<(), JsValue> {
        let result = self.with_face(|app| Some(app.set_distance_map(welded)))?;
        finish(result.map_err(|e| format!("Could not show the distance map: {e}")))
    }

    fn use_reference(&self, positions: Vec<glam::DVec3>) -> js_sys::Float64Array {
        let flat: Vec<f64> = positions.iter().flat_map(|p| p.to_array()).collect();
        let _ = self.with_face(|app| app.face.is_some().then(|| app.use_reference(positions)));
        js_sys::Float64Array::from(flat.as_slice())
    }

    /// Panics on purpose, for the tests of what a panic leaves behind (a message in the page,
    /// the autosaved pose). Not part of the page's API.
    pub fn panic_for_tests(&self) {
        panic!("panic_for_tests was called");
    }

    /// The fragment (without `#`) of a link that opens this pose: `p1=` + base64url of exact
    /// offsets (see `docs/share-link.md`).
    pub fn share_fragment(&self) -> Result<String, JsValue> {
        self.with_face(|app| app.face.as_ref().map(|f| crate::share::encode(f.doc.pose(), f.doc.rig())))
    }

    /// Applies the pose of a share-link fragment as one undoable step. A damaged link, or one
    /// made on another face, is refused with a message and the pose stays as it was.
    pub fn apply_share_fragment(&self, fragment: &str) -> Result<(), JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_ref()?;
            Some(match crate::share::decode(fragment, face.doc.rig()) {
                Ok(pose) => {
                    app.edit(|doc| doc.set_pose(pose).map(drop).map_err(|e| e.to_string())).unwrap_or(Ok(()))
                }
                Err(e) => Err(e.to_string()),
            })
        })?;
        finish(result.map_err(|e| {
            format!("Could not open the pose in the link: {e}. The pose on screen is unchanged.")
        }))
    }

    /// The largest model file the page opens, bytes (`File.size` is checked against it before
    /// a file is read).
    pub fn max_model_bytes(&self) -> f64 {
        crate::policy::MAX_MODEL_BYTES as f64
    }

    /// Destroys the WebGPU device, as a driver reset would (for the tests of recovery). On
    /// WebGL2 use the `WEBGL_lose_context` extension instead. Not part of the page's API.
    pub fn lose_device_for_tests(&self) -> Result<(), JsValue> {
        self.with_face(|app| {
            if app.stage.gpu.adapter.get_info().backend == wgpu::Backend::Gl {
                return None;
            }
            app.stage.gpu.device.destroy();
            Some(())
        })
    }

    /// Runs `f` on the app; `None` from it (no face open) and a busy app are errors.
    pub(super) fn with_face<R>(&self, f: impl FnOnce(&mut App) -> Option<R>) -> Result<R, JsValue> {
        if has_panicked() {
            return Err(js_sys::Error::new("fatpad has stopped after an internal error").into());
        }
        let out = {
            let mut app = self.shared.app.try_borrow_mut().map_err(|_| js_sys::Error::new("busy"))?;
            app.as_mut().and_then(f)
        };
        self.shared.request_redraw();
        self.shared.flush_changes();
        out.ok_or_else(|| js_sys::Error::new("no face is open").into())
    }

    /// Removes every listener and releases the GPU.
    pub fn destroy(&self) {
        self.shared.destroy();
    }
}

/// `[min x, y, z, max x, y, z]` of points.
fn bounds(points: &[[f32; 3]]) -> [f32; 6] {
    let mut b = [
        f32::INFINITY,
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    ];
    for p in points {
        for (k, &c) in p.iter().enumerate() {
            b[k] = b[k].min(c);
            b[k + 3] = b[k + 3].max(c);
        }
    }
    b
}
