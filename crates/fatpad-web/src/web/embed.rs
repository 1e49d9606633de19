//! wasm-only: `FaceView`, the viewer behind `<fatpad-face>` (`web/fatpad-face.js`) and
//! `embed.html`, from the same wasm as the editor: it shares the editor's GPU start-up
//! (WebGPU, else WebGL2), `Stage` (renderer, camera), DOM wiring, picking and gestures, but
//! owns nothing of the page — no ids, no localStorage, no global error line. Errors are
//! returned to the element, which shows them inside itself.
//!
//! Read-only views attach no listener at all (the host page scrolls as usual); interactive
//! ones orbit, zoom and drag handles like the editor and call `on_change` with the pose file
//! after each gesture.

use std::cell::RefCell;
use std::rc::Rc;

use fatpad_render::{Bounds, OrbitCamera};
use wasm_bindgen::prelude::*;
use web_sys::{HtmlCanvasElement, HtmlElement, PointerEvent};

use super::dom::{
    attach_pointer, create_markers, js_object, place_markers, FrameLoop, Grip, Listeners, PointerInput,
    SizeObserver,
};
use super::stage::{face_basis, home_camera, Frame, Stage};
use crate::face::OpenFace;
use crate::gpu::{open_gpu, BackendChoice};
use crate::input::Gestures;

/// One embedded face.
struct Embed {
    stage: Stage,
    /// The camera of `camera-orbit` (double tap goes back to it).
    home: OrbitCamera,
    face: OpenFace,
    /// Render positions shown instead of the pose (an `expression` that is a morph target of
    /// the file rather than a saved pose); dropped at the first drag.
    shape: Option<Vec<f32>>,
    gestures: Gestures,
    grip: Grip,
    interactive: bool,
    markers: Vec<HtmlElement>,
    on_change: Option<js_sys::Function>,
}

impl Embed {
    fn upload(&mut self) {
        // The embed deforms with Fat Pad cages only: the plain-GC fallback error cannot arise.
        let _ = self.face.refresh();
        let queue = &self.stage.gpu.queue;
        let _ = match (&self.shape, self.face.moved()) {
            (None, Some(moved)) => {
                self.stage.renderer.update_moved_positions(queue, self.face.positions(), moved)
            }
            (shape, _) => {
                self.stage.renderer.update_positions(queue, shape.as_deref().unwrap_or(self.face.positions()))
            }
        };
    }

    fn grab(&mut self, e: &PointerEvent) -> bool {
        let (at, viewport) = (self.stage.canvas_point(e), self.stage.viewport());
        if self.grip.grab(&mut self.face, &viewport, e, at).is_none() {
            return false;
        }
        if self.shape.take().is_some() {
            self.upload();
        }
        true
    }

    fn drag(&mut self, e: &PointerEvent) -> bool {
        let Some(held) = self.grip.held_by(e.pointer_id()) else { return false };
        let (at, viewport) = (self.stage.canvas_point(e), self.stage.viewport());
        if Grip::drag(&mut self.face, &viewport, held, at) {
            self.upload();
        }
        true
    }

    /// Returns whether this pointer held a handle, and whether the pose changed when the
    /// gesture ended.
    fn release(&mut self, pointer: i32) -> Option<bool> {
        let held = self.grip.release(pointer)?;
        let changed = self.face.doc.end_drag(held.handle);
        // Out of the gesture: the whole deform again, bit for bit (the drag's steps were incremental).
        self.upload();
        Some(changed)
    }

    /// Moves the camera (a double tap: back to `camera-orbit`); returns whether it moved.
    fn camera(&mut self, actions: impl IntoIterator<Item = crate::input::CameraAction>) -> bool {
        let mut any = false;
        for action in actions {
            if !self.stage.apply(action) {
                self.stage.camera = self.home;
            }
            any = true;
        }
        any
    }

    /// Draws one frame; `true` when it must be retried.
    fn render(&mut self) -> bool {
        match self.stage.draw("embed") {
            Frame::Drawn => {
                place_markers(&self.markers, &self.face, &self.stage.viewport());
                false
            }
            Frame::Retry => true,
            Frame::Skipped => false,
        }
    }
}

/// The view's state, shared with its listeners and animation-frame callback.
#[derive(Default)]
struct Shared {
    embed: RefCell<Option<Embed>>,
    frames: FrameLoop,
    listeners: Listeners,
    resize: RefCell<Option<SizeObserver>>,
}

impl Shared {
    fn request_redraw(self: &Rc<Self>) {
        self.frames.request(self, |shared| {
            shared.frames.fired();
            let retry =
                shared.embed.try_borrow_mut().map_or(true, |mut e| e.as_mut().is_some_and(Embed::render));
            if retry {
                shared.request_redraw();
            }
        });
    }

    /// Runs `f` on the embed; redraws when it returns true.
    fn with(self: &Rc<Self>, f: impl FnOnce(&mut Embed) -> bool) {
        if crate::panic::has_panicked() {
            return;
        }
        let redraw = self.embed.try_borrow_mut().is_ok_and(|mut e| e.as_mut().is_some_and(f));
        if redraw {
            self.request_redraw();
        }
    }

    /// Tells the element the pose changed (its `pose-change` event).
    fn changed(&self) {
        let (callback, pose) = match self.embed.try_borrow() {
            Ok(embed) => match embed.as_ref() {
                Some(e) => (e.on_change.clone(), e.face.doc.pose_json()),
                None => return,
            },
            Err(_) => return,
        };
        if let Some(callback) = callback {
            let _ = callback.call1(&JsValue::NULL, &JsValue::from_str(&pose));
        }
    }
}

impl PointerInput for Shared {
    fn listeners(&self) -> &Listeners {
        &self.listeners
    }

    fn pointer_down(self: &Rc<Self>, e: &PointerEvent) {
        self.with(|embed| {
            if embed.grab(e) {
                return true;
            }
            let (x, y, t) = (e.client_x() as f32, e.client_y() as f32, e.time_stamp());
            embed.gestures.down(e.pointer_id(), x, y, e.button(), e.shift_key(), t);
            false
        });
    }

    fn pointer_move(self: &Rc<Self>, e: &PointerEvent) {
        self.with(|embed| {
            if embed.drag(e) {
                return true;
            }
            let actions = embed.gestures.moved(e.pointer_id(), e.client_x() as f32, e.client_y() as f32);
            embed.camera(actions)
        });
    }

    fn pointer_up(self: &Rc<Self>, e: &PointerEvent, cancelled: bool) {
        let mut pose_changed = false;
        self.with(|embed| {
            if let Some(changed) = embed.release(e.pointer_id()) {
                pose_changed = changed;
                return true;
            }
            let (x, y, t) = (e.client_x() as f32, e.client_y() as f32, e.time_stamp());
            let action = embed.gestures.up(e.pointer_id(), x, y, t, cancelled);
            embed.camera(action)
        });
        if pose_changed {
            self.changed();
        }
    }

    fn wheel(self: &Rc<Self>, pixels: f32) {
        self.with(|embed| {
            let action = embed.gestures.wheel(pixels);
            embed.camera([action])
        });
    }
}

/// The camera of a `camera-orbit`: `yaw` around the face's up and `pitch` up from the front (radians),
/// `distance` a factor of the framing distance (1 frames the face).
fn orbit_camera(stage: &Stage, yaw: f32, pitch: f32, distance: f32) -> OrbitCamera {
    let home = |b: &Bounds| home_camera(b, stage.aspect(), stage.basis);
    let mut camera = stage.bounds.as_ref().map_or_else(OrbitCamera::default, home);
    if yaw.is_finite() && pitch.is_finite() {
        camera.orbit(yaw, pitch);
    }
    if distance.is_finite() && distance > 0.0 {
        camera.zoom(distance, 0.0, f32::MAX);
    }
    camera
}

/// A face shown by `<fatpad-face>`: the rig's pose (or an expression of the file), read-only or
/// interactive.
#[wasm_bindgen]
pub struct FaceView {
    shared: Rc<Shared>,
}

#[wasm_bindgen]
impl FaceView {
    /// Opens a view of the rigged `.glb` `bytes` on `canvas`. `overlay` (an element over the
    /// canvas) receives the handle markers of an interactive view; `on_change(poseJson)` is
    /// called after each gesture that changed the pose. `backend` is `"auto"`, `"webgpu"` or
    /// `"webgl2"`. Rejects with a readable message (a file that is not a rig, no GPU).
    pub async fn open(
        canvas: HtmlCanvasElement,
        bytes: Vec<u8>,
        interactive: bool,
        overlay: Option<HtmlElement>,
        on_change: Option<js_sys::Function>,
        backend: String,
    ) -> Result<FaceView, JsValue> {
        crate::panic::install(|_| {});
        let fail = |m: String| JsValue::from(js_sys::Error::new(&m));
        let mut face = OpenFace::from_glb(&bytes).map_err(|e| fail(format!("not a fatpad face: {e}")))?;
        // The saved expressions of a library .glb (`expression="smile"`).
        if let Some(file) = face.file_library() {
            let file = file.map_err(|e| fail(format!("the file's pose library cannot be read: {e}")))?;
            face.library = super::library::for_face(file, &face).map_err(fail)?.0;
        }
        let choice = match backend.as_str() {
            "webgpu" => BackendChoice::WebGpu,
            "webgl2" => BackendChoice::WebGl2,
            _ => BackendChoice::Auto,
        };
        let mut stage = Stage::new(open_gpu(canvas, choice).await.map_err(fail)?).map_err(fail)?;
        let points = face.points();
        face.upload(&mut stage.renderer, &stage.gpu.device, &points).map_err(|e| fail(e.to_string()))?;
        stage.bounds = Bounds::from_positions(&points);
        stage.basis = face_basis(&face.source);
        let home = orbit_camera(&stage, 0.0, 0.0, 1.0);
        stage.camera = home;
        let canvas = stage.gpu.canvas.clone();
        let markers = match (interactive, &overlay) {
            (true, Some(overlay)) => create_markers(overlay, &face),
            _ => Vec::new(),
        };
        let embed = Embed {
            stage,
            home,
            face,
            shape: None,
            gestures: Gestures::default(),
            grip: Grip::default(),
            interactive,
            markers,
            on_change,
        };
        let shared = Rc::new(Shared::default());
        *shared.embed.borrow_mut() = Some(embed);
        let observer = SizeObserver::watch(&shared, &canvas, |shared, (width, height)| {
            shared.with(|embed| embed.stage.resize(width, height));
        })?;
        *shared.resize.borrow_mut() = Some(observer);
        if interactive {
            attach_pointer(&shared, &canvas)?;
        }
        shared.with(|embed| {
            embed.upload();
            // Drawn now, so the promise means "on screen".
            for _ in 0..3 {
                if !embed.render() {
                    break;
                }
            }
            false
        });
        Ok(FaceView { shared })
    }

    fn edit<R>(&self, f: impl FnOnce(&mut Embed) -> Result<R, String>) -> Result<R, JsValue> {
        if crate::panic::has_panicked() {
            return Err(js_sys::Error::new("fatpad has stopped after an internal error").into());
        }
        let out = {
            let mut embed = self.shared.embed.try_borrow_mut().map_err(|_| js_sys::Error::new("busy"))?;
            let embed = embed.as_mut().ok_or_else(|| js_sys::Error::new("the view was destroyed"))?;
            f(embed)
        };
        self.shared.request_redraw();
        out.map_err(|m| js_sys::Error::new(&m).into())
    }

    /// `"WebGPU"` or `"WebGL2"`.
    pub fn backend(&self) -> Result<String, JsValue> {
        self.edit(|e| Ok(e.stage.backend().to_owned()))
    }

    /// The pose, as a pose file `{"handles": {NAME: [dx, dy, dz]}}`.
    pub fn pose_json(&self) -> Result<String, JsValue> {
        self.edit(|e| Ok(e.face.doc.pose_json()))
    }

    /// Shows the pose of a pose file (a bad one is refused and the pose stays).
    pub fn set_pose_json(&self, text: &str) -> Result<(), JsValue> {
        self.edit(|e| {
            e.face.doc.load_pose_json(text).map_err(|err| format!("cannot use the pose: {err}"))?;
            e.shape = None;
            e.upload();
            Ok(())
        })
    }

    /// Shows the expression `name` of the file: a saved expression of its pose library, else
    /// an expression unit (a morph target) of the face. Returns `"pose"` or `"shape"`.
    pub fn set_expression(&self, name: &str) -> Result<String, JsValue> {
        self.edit(|e| {
            if let Some(pose) = e.face.library.index_of(name).and_then(|i| e.face.library.get(i).ok()) {
                let pose = pose.pose.clone();
                e.face.doc.set_pose(pose).map_err(|err| format!("cannot show “{name}”: {err}"))?;
                e.shape = None;
                e.upload();
                return Ok("pose".to_owned());
            }
            let welded =
                crate::reference::mix_positions(&e.face.source, e.face.doc.rig(), &[(name.to_owned(), 1.0)])
                    .map_err(|err| {
                        let saved: Vec<&str> =
                            e.face.library.entries().iter().map(|s| s.name.as_str()).collect();
                        if saved.is_empty() {
                            format!("no expression “{name}” in this file: {err}")
                        } else {
                            format!("no expression “{name}” in this file (it has {})", saved.join(", "))
                        }
                    })?;
            e.shape = Some(e.face.to_render(&welded));
            e.upload();
            Ok("shape".to_owned())
        })
    }

    /// The saved expressions of the file's pose library, in order.
    pub fn expressions(&self) -> Result<Vec<String>, JsValue> {
        self.edit(|e| Ok(e.face.library.entries().iter().map(|s| s.name.clone()).collect()))
    }

    /// Points the camera: `yaw` around the vertical and `pitch` up from the front view, radians;
    /// `distance` a factor of the distance that frames the face (1).
    pub fn set_camera_orbit(&self, yaw: f32, pitch: f32, distance: f32) -> Result<(), JsValue> {
        self.edit(|e| {
            e.home = orbit_camera(&e.stage, yaw, pitch, distance);
            e.stage.camera = e.home;
            Ok(())
        })
    }

    /// Figures: `{ backend, frames, firstFrameMs, frameMs, frameMsMean, interactive, width, height }`.
    pub fn stats(&self) -> Result<JsValue, JsValue> {
        self.edit(|e| {
            let stage = &e.stage;
            Ok(js_object(&[
                ("backend", stage.backend().into()),
                ("frames", stage.frames.into()),
                ("firstFrameMs", stage.first_frame_ms.map_or(JsValue::NULL, JsValue::from)),
                ("frameMs", stage.frame_ms.last.into()),
                ("frameMsMean", stage.frame_ms.mean().into()),
                ("interactive", e.interactive.into()),
                ("width", stage.config.width.into()),
                ("height", stage.config.height.into()),
            ])
            .into())
        })
    }

    /// The shown render-vertex positions, flat `x, y, z` (for tests).
    pub fn positions(&self) -> Result<js_sys::Float32Array, JsValue> {
        self.edit(|e| Ok(js_sys::Float32Array::from(e.shape.as_deref().unwrap_or(e.face.positions()))))
    }

    /// Every handle `{ name, x, y }`, `x, y` its skin point in client CSS px (for tests).
    pub fn handles(&self) -> Result<js_sys::Array, JsValue> {
        self.edit(|e| {
            let viewport = e.stage.viewport();
            let out = js_sys::Array::new();
            let rig = e.face.doc.rig();
            for h in 0..rig.grab_count() {
                let at = viewport.project(e.face.handle_point(h)).unwrap_or((f32::NAN, f32::NAN));
                let (x, y) = e.stage.client_point(at);
                out.push(&js_object(&[("name", rig.grab_name(h).into()), ("x", x.into()), ("y", y.into())]));
            }
            Ok(out)
        })
    }

    /// Removes the listeners and releases the GPU (the element left the page).
    pub fn destroy(&self) {
        self.shared.listeners.remove_all();
        if let Some(observer) = self.shared.resize.borrow_mut().take() {
            observer.disconnect();
        }
        self.shared.frames.stop();
        if let Ok(mut embed) = self.shared.embed.try_borrow_mut() {
            if let Some(embed) = embed.take() {
                for marker in &embed.markers {
                    marker.remove();
                }
                embed.stage.gpu.device.destroy();
            }
        }
    }

    /// The first panic message of this wasm instance, if it panicked.
    pub fn panic_message() -> Option<String> {
        crate::panic::message()
    }
}
