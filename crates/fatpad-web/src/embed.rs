//! wasm-only: `FaceView`, the viewer behind `<fatpad-face>` (`web/fatpad-face.js`) and
//! `embed.html`. A child module of `web`, from the same wasm as the editor: it reuses the
//! editor's GPU start-up (WebGPU, else WebGL2), renderer, camera, picking and gestures, but
//! owns nothing of the page — no ids, no localStorage, no global error line. Errors are
//! returned to the element, which shows them inside itself.
//!
//! Read-only views attach no listener at all (the host page scrolls as usual); interactive
//! ones orbit, zoom and drag handles like the editor and call `on_change` with the pose file
//! after each gesture.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use fatpad_render::{Bounds, MeshRenderer, OrbitCamera};
use glam::Mat4;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::{HtmlCanvasElement, HtmlElement, PointerEvent, WheelEvent};

use super::{open_gpu, physical_size, BackendChoice, Gpu, Held, Listener, Timing};
use crate::face::OpenFace;
use crate::input::{CameraAction, Gestures};
use crate::view::{pick_handle, Viewport, HANDLE_HIT_RADIUS_PX};

fn now_ms() -> f64 {
    web_sys::window().and_then(|w| w.performance()).map_or(0.0, |p| p.now())
}

/// One embedded face.
struct Embed {
    gpu: Gpu,
    config: wgpu::SurfaceConfiguration,
    view_format: wgpu::TextureFormat,
    renderer: MeshRenderer,
    camera: OrbitCamera,
    /// The camera of `camera-orbit` (double tap goes back to it).
    home: OrbitCamera,
    bounds: Option<Bounds>,
    face: OpenFace,
    /// Render positions shown instead of the pose (an `expression` that is a morph target of
    /// the file rather than a saved pose); dropped at the first drag.
    shape: Option<Vec<f32>>,
    gestures: Gestures,
    held: Vec<Held>,
    interactive: bool,
    markers: Vec<HtmlElement>,
    frames: u32,
    first_frame_ms: Option<f64>,
    frame_ms: Timing,
    on_change: Option<js_sys::Function>,
}

impl Embed {
    fn aspect(&self) -> f32 {
        self.config.width as f32 / self.config.height.max(1) as f32
    }

    fn upload(&mut self) {
        // The embed deforms with Fat Pad cages only: the plain-GC fallback error cannot arise.
        let _ = self.face.refresh();
        let positions = self.shape.as_deref().unwrap_or(self.face.positions());
        let _ = self.renderer.update_positions(&self.gpu.queue, positions);
    }

    fn viewport(&self) -> Viewport {
        let uniform = self.camera.uniform(self.aspect());
        Viewport {
            view_proj: Mat4::from_cols_array_2d(&uniform.view_proj),
            eye: self.camera.eye(),
            width: (self.gpu.canvas.client_width() as f32).max(1.0),
            height: (self.gpu.canvas.client_height() as f32).max(1.0),
        }
    }

    fn marker_positions(&self) -> Vec<Option<(f32, f32)>> {
        let viewport = self.viewport();
        (0..self.face.doc.rig().handles.len())
            .map(|h| {
                let visible = self.face.handle_faces(h, viewport.eye) || self.face.doc.is_dragging(h);
                visible.then(|| viewport.project(self.face.handle_point(h))).flatten()
            })
            .collect()
    }

    fn update_markers(&self) {
        if self.markers.is_empty() {
            return;
        }
        let at = self.marker_positions();
        for (h, (marker, at)) in self.markers.iter().zip(at).enumerate() {
            let classes = marker.class_list();
            let _ = classes.toggle_with_force("away", at.is_none());
            let _ = classes.toggle_with_force("held", self.face.doc.is_dragging(h));
            if let Some((x, y)) = at {
                let _ = marker.style().set_property("transform", &format!("translate({x:.1}px, {y:.1}px)"));
            }
        }
    }

    fn canvas_point(&self, e: &PointerEvent) -> (f32, f32) {
        let rect = self.gpu.canvas.get_bounding_client_rect();
        ((f64::from(e.client_x()) - rect.left()) as f32, (f64::from(e.client_y()) - rect.top()) as f32)
    }

    fn grab(&mut self, e: &PointerEvent) -> bool {
        if e.button() != 0 || e.shift_key() {
            return false;
        }
        let (x, y) = self.canvas_point(e);
        let taken: Vec<usize> = self.held.iter().map(|h| h.handle).collect();
        let markers: Vec<_> = self
            .marker_positions()
            .into_iter()
            .enumerate()
            .map(|(h, m)| m.filter(|_| !taken.contains(&h)))
            .collect();
        let Some(handle) = pick_handle(&markers, x, y, HANDLE_HIT_RADIUS_PX) else { return false };
        if self.face.doc.begin_drag(handle).is_err() {
            return false;
        }
        if self.shape.take().is_some() {
            self.upload();
        }
        let anchor = self.face.handle_point(handle);
        self.held.retain(|h| h.pointer != e.pointer_id());
        self.held.push(Held { pointer: e.pointer_id(), handle, anchor, touch: e.pointer_type() == "touch" });
        true
    }

    fn drag(&mut self, e: &PointerEvent) -> bool {
        let Some(held) = self.held.iter().find(|h| h.pointer == e.pointer_id()).copied() else {
            return false;
        };
        let (x, y) = self.canvas_point(e);
        if let Some(target) = self.viewport().drag_target(x, y, held.anchor) {
            if self.face.doc.drag_to(held.handle, target.as_dvec3()).is_ok() {
                self.upload();
            }
        }
        true
    }

    /// Returns whether this pointer held a handle, and whether the pose changed when the
    /// gesture ended.
    fn release(&mut self, pointer: i32) -> Option<bool> {
        let i = self.held.iter().position(|h| h.pointer == pointer)?;
        let held = self.held.remove(i);
        Some(self.face.doc.end_drag(held.handle))
    }

    fn apply(&mut self, action: CameraAction) {
        let css_height = (self.gpu.canvas.client_height() as f32).max(1.0);
        let radius = self.bounds.map_or(1.0, |b| b.radius().max(1e-3));
        match action {
            CameraAction::Orbit { dx, dy } => {
                let k = std::f32::consts::PI / css_height;
                self.camera.orbit(-dx * k, dy * k);
            }
            CameraAction::Pan { dx, dy } => self.camera.pan(dx, dy, css_height),
            CameraAction::Zoom { factor } => self.camera.zoom(factor, radius * 0.3, radius * 40.0),
            CameraAction::Frame => self.camera = self.home,
        }
    }

    fn resize(&mut self, width: u32, height: u32) -> bool {
        let max = self.gpu.device.limits().max_texture_dimension_2d;
        let (width, height) = (width.clamp(1, max), height.clamp(1, max));
        if (width, height) == (self.config.width, self.config.height) {
            return false;
        }
        self.config.width = width;
        self.config.height = height;
        self.gpu.canvas.set_width(width);
        self.gpu.canvas.set_height(height);
        self.gpu.surface.configure(&self.gpu.device, &self.config);
        self.renderer.resize(&self.gpu.device, width, height);
        true
    }

    /// Draws one frame; `true` when it must be retried.
    fn render(&mut self) -> bool {
        let frame = match self.gpu.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(frame) | wgpu::CurrentSurfaceTexture::Suboptimal(frame) => {
                frame
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.gpu.surface.configure(&self.gpu.device, &self.config);
                return true;
            }
            _ => return false,
        };
        let t0 = now_ms();
        let view = frame.texture.create_view(&wgpu::TextureViewDescriptor {
            format: Some(self.view_format),
            ..Default::default()
        });
        self.renderer.set_camera(&self.gpu.queue, &self.camera.uniform(self.aspect()));
        let mut encoder =
            self.gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("embed") });
        self.renderer.render(&mut encoder, &view);
        self.gpu.queue.submit([encoder.finish()]);
        self.gpu.queue.present(frame);
        self.frame_ms.add(now_ms() - t0);
        self.update_markers();
        self.frames += 1;
        if self.first_frame_ms.is_none() {
            self.first_frame_ms = Some(now_ms());
        }
        false
    }
}

/// A resize observer of the element and the closure it calls.
type ResizeWatch = (web_sys::ResizeObserver, Closure<dyn FnMut(js_sys::Array)>);

/// The view's state, shared with its listeners and animation-frame callback.
#[derive(Default)]
struct Shared {
    embed: RefCell<Option<Embed>>,
    frame_requested: Cell<bool>,
    /// The pending `requestAnimationFrame` id, cancelled by `destroy` (a frame must never call
    /// the closure after the view dropped it).
    raf_id: Cell<Option<i32>>,
    destroyed: Cell<bool>,
    raf: RefCell<Option<Closure<dyn FnMut()>>>,
    listeners: RefCell<Vec<Listener>>,
    resize: RefCell<Option<ResizeWatch>>,
}

impl Shared {
    fn request_redraw(self: &Rc<Self>) {
        if super::has_panicked() || self.frame_requested.get() || self.destroyed.get() {
            return;
        }
        let Some(window) = web_sys::window() else { return };
        if self.raf.borrow().is_none() {
            let weak = Rc::downgrade(self);
            *self.raf.borrow_mut() = Some(Closure::new(move || {
                let Some(shared) = weak.upgrade() else { return };
                shared.frame_requested.set(false);
                shared.raf_id.set(None);
                let retry =
                    shared.embed.try_borrow_mut().map_or(true, |mut e| e.as_mut().is_some_and(Embed::render));
                if retry {
                    shared.request_redraw();
                }
            }));
        }
        if let Some(raf) = self.raf.borrow().as_ref() {
            if let Ok(id) = window.request_animation_frame(raf.as_ref().unchecked_ref()) {
                self.frame_requested.set(true);
                self.raf_id.set(Some(id));
            }
        }
    }

    /// Runs `f` on the embed; redraws when it returns true.
    fn with(self: &Rc<Self>, f: impl FnOnce(&mut Embed) -> bool) {
        if super::has_panicked() {
            return;
        }
        let redraw = self.embed.try_borrow_mut().is_ok_and(|mut e| e.as_mut().is_some_and(f));
        if redraw {
            self.request_redraw();
        }
    }

    fn listen(
        self: &Rc<Self>,
        target: &web_sys::EventTarget,
        event: &'static str,
        passive: bool,
        mut handler: impl FnMut(&Rc<Self>, JsValue) + 'static,
    ) -> Result<(), JsValue> {
        let weak = Rc::downgrade(self);
        let closure = Closure::<dyn FnMut(JsValue)>::new(move |e: JsValue| {
            if let Some(shared) = weak.upgrade() {
                handler(&shared, e);
            }
        });
        let options = web_sys::AddEventListenerOptions::new();
        options.set_passive(passive);
        target.add_event_listener_with_callback_and_add_event_listener_options(
            event,
            closure.as_ref().unchecked_ref(),
            &options,
        )?;
        self.listeners.borrow_mut().push(Listener { target: target.clone(), event, closure });
        Ok(())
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

    fn attach_input(self: &Rc<Self>, canvas: &HtmlCanvasElement) -> Result<(), JsValue> {
        let target: &web_sys::EventTarget = canvas.as_ref();
        let canvas_down = canvas.clone();
        self.listen(target, "pointerdown", false, move |shared, e| {
            let Ok(e) = e.dyn_into::<PointerEvent>() else { return };
            e.prevent_default();
            let _ = canvas_down.set_pointer_capture(e.pointer_id());
            shared.with(|embed| {
                if embed.grab(&e) {
                    return true;
                }
                let (x, y, t) = (e.client_x() as f32, e.client_y() as f32, e.time_stamp());
                embed.gestures.down(e.pointer_id(), x, y, e.button(), e.shift_key(), t);
                false
            });
        })?;
        self.listen(target, "pointermove", true, |shared, e| {
            let Ok(e) = e.dyn_into::<PointerEvent>() else { return };
            shared.with(|embed| {
                if embed.drag(&e) {
                    return true;
                }
                let actions = embed.gestures.moved(e.pointer_id(), e.client_x() as f32, e.client_y() as f32);
                let changed = !actions.is_empty();
                for action in actions {
                    embed.apply(action);
                }
                changed
            });
        })?;
        for (event, cancelled) in [("pointerup", false), ("pointercancel", true)] {
            self.listen(target, event, true, move |shared, e| {
                let Ok(e) = e.dyn_into::<PointerEvent>() else { return };
                let mut pose_changed = false;
                shared.with(|embed| {
                    if let Some(changed) = embed.release(e.pointer_id()) {
                        pose_changed = changed;
                        return true;
                    }
                    let (x, y, t) = (e.client_x() as f32, e.client_y() as f32, e.time_stamp());
                    let action = embed.gestures.up(e.pointer_id(), x, y, t, cancelled);
                    action.map(|a| embed.apply(a)).is_some()
                });
                if pose_changed {
                    shared.changed();
                }
            })?;
        }
        self.listen(target, "wheel", false, |shared, e| {
            let Ok(e) = e.dyn_into::<WheelEvent>() else { return };
            e.prevent_default();
            let pixels = match e.delta_mode() {
                WheelEvent::DOM_DELTA_LINE => e.delta_y() * 16.0,
                WheelEvent::DOM_DELTA_PAGE => e.delta_y() * 400.0,
                _ => e.delta_y(),
            };
            shared.with(|embed| {
                let action = embed.gestures.wheel(pixels as f32);
                embed.apply(action);
                true
            });
        })?;
        self.listen(target, "contextmenu", false, |_, e| {
            if let Ok(e) = e.dyn_into::<web_sys::Event>() {
                e.prevent_default();
            }
        })?;
        Ok(())
    }

    fn observe_size(self: &Rc<Self>, canvas: &HtmlCanvasElement) -> Result<(), JsValue> {
        let weak = Rc::downgrade(self);
        let canvas_for_size = canvas.clone();
        let callback = Closure::<dyn FnMut(js_sys::Array)>::new(move |_entries: js_sys::Array| {
            let Some(shared) = weak.upgrade() else { return };
            let (width, height) = physical_size(&canvas_for_size, u32::MAX);
            shared.with(|embed| embed.resize(width, height));
        });
        let observer = web_sys::ResizeObserver::new(callback.as_ref().unchecked_ref())?;
        observer.observe(canvas);
        *self.resize.borrow_mut() = Some((observer, callback));
        Ok(())
    }
}

/// The camera of a `camera-orbit`: `yaw` around +Y and `pitch` up from the front (radians),
/// `distance` a factor of the framing distance (1 frames the face).
fn orbit_camera(bounds: Option<&Bounds>, aspect: f32, yaw: f32, pitch: f32, distance: f32) -> OrbitCamera {
    let mut camera = OrbitCamera::default();
    if let Some(bounds) = bounds {
        camera.frame(bounds, aspect);
        // As the editor: a little closer than the bounding sphere, the face fills the view.
        camera.zoom(0.8, 0.0, f32::MAX);
    }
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
        let gpu = open_gpu(canvas, choice).await.map_err(fail)?;
        let (width, height) = physical_size(&gpu.canvas, gpu.device.limits().max_texture_dimension_2d);
        let config = gpu
            .surface
            .get_default_config(&gpu.adapter, width, height)
            .ok_or_else(|| fail("the canvas surface is not supported by this adapter".into()))?;
        let view_format = config.format;
        gpu.canvas.set_width(width);
        gpu.canvas.set_height(height);
        gpu.surface.configure(&gpu.device, &config);
        let samples = fatpad_render::pick_sample_count(&gpu.adapter, view_format);
        let mut renderer = MeshRenderer::new(&gpu.device, view_format, samples);
        renderer.resize(&gpu.device, width, height);
        let points = face.points();
        renderer.set_mesh(&gpu.device, &points, &face.triangles).map_err(|e| fail(e.to_string()))?;
        let bounds = Bounds::from_positions(&points);
        let aspect = width as f32 / height.max(1) as f32;
        let home = orbit_camera(bounds.as_ref(), aspect, 0.0, 0.0, 1.0);
        let canvas = gpu.canvas.clone();
        let mut markers = Vec::new();
        if let (true, Some(overlay)) = (interactive, &overlay) {
            let document = overlay.owner_document().ok_or_else(|| fail("no document".into()))?;
            for handle in &face.doc.rig().handles {
                let marker: HtmlElement = document.create_element("div")?.dyn_into()?;
                marker.set_class_name("handle");
                marker.set_attribute("data-name", &handle.name)?;
                overlay.append_child(&marker)?;
                markers.push(marker);
            }
        }
        let embed = Embed {
            gpu,
            config,
            view_format,
            renderer,
            camera: home,
            home,
            bounds,
            face,
            shape: None,
            gestures: Gestures::default(),
            held: Vec::new(),
            interactive,
            markers,
            frames: 0,
            first_frame_ms: None,
            frame_ms: Timing::default(),
            on_change,
        };
        let shared = Rc::new(Shared::default());
        *shared.embed.borrow_mut() = Some(embed);
        shared.observe_size(&canvas)?;
        if interactive {
            shared.attach_input(&canvas)?;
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
        if super::has_panicked() {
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
        self.edit(|e| Ok(super::backend_name(e.gpu.adapter.get_info().backend).to_owned()))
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
            e.home = orbit_camera(e.bounds.as_ref(), e.aspect(), yaw, pitch, distance);
            e.camera = e.home;
            Ok(())
        })
    }

    /// Figures: `{ backend, frames, firstFrameMs, frameMs, frameMsMean, interactive, width, height }`.
    pub fn stats(&self) -> Result<JsValue, JsValue> {
        self.edit(|e| {
            let object = js_sys::Object::new();
            let set = |k: &str, v: JsValue| {
                let _ = js_sys::Reflect::set(&object, &JsValue::from_str(k), &v);
            };
            set("backend", super::backend_name(e.gpu.adapter.get_info().backend).into());
            set("frames", e.frames.into());
            set("firstFrameMs", e.first_frame_ms.map_or(JsValue::NULL, JsValue::from));
            set("frameMs", e.frame_ms.last.into());
            set("frameMsMean", e.frame_ms.mean().into());
            set("interactive", e.interactive.into());
            set("width", e.config.width.into());
            set("height", e.config.height.into());
            Ok(object.into())
        })
    }

    /// The shown render-vertex positions, flat `x, y, z` (for tests).
    pub fn positions(&self) -> Result<js_sys::Float32Array, JsValue> {
        self.edit(|e| Ok(js_sys::Float32Array::from(e.shape.as_deref().unwrap_or(e.face.positions()))))
    }

    /// Every handle `{ name, x, y }`, `x, y` its skin point in client CSS px (for tests).
    pub fn handles(&self) -> Result<js_sys::Array, JsValue> {
        self.edit(|e| {
            let rect = e.gpu.canvas.get_bounding_client_rect();
            let viewport = e.viewport();
            let out = js_sys::Array::new();
            for (h, handle) in e.face.doc.rig().handles.iter().enumerate() {
                let object = js_sys::Object::new();
                let (x, y) = viewport.project(e.face.handle_point(h)).unwrap_or((f32::NAN, f32::NAN));
                let _ = js_sys::Reflect::set(&object, &"name".into(), &handle.name.as_str().into());
                let _ = js_sys::Reflect::set(&object, &"x".into(), &(rect.left() + f64::from(x)).into());
                let _ = js_sys::Reflect::set(&object, &"y".into(), &(rect.top() + f64::from(y)).into());
                out.push(&object);
            }
            Ok(out)
        })
    }

    /// Removes the listeners and releases the GPU (the element left the page).
    pub fn destroy(&self) {
        for l in self.shared.listeners.borrow_mut().drain(..) {
            let _ = l.target.remove_event_listener_with_callback(l.event, l.closure.as_ref().unchecked_ref());
        }
        if let Some((observer, _)) = self.shared.resize.borrow_mut().take() {
            observer.disconnect();
        }
        self.shared.destroyed.set(true);
        if let (Some(id), Some(window)) = (self.shared.raf_id.take(), web_sys::window()) {
            let _ = window.cancel_animation_frame(id);
        }
        self.shared.frame_requested.set(false);
        self.shared.raf.borrow_mut().take();
        if let Ok(mut embed) = self.shared.embed.try_borrow_mut() {
            if let Some(embed) = embed.take() {
                for marker in &embed.markers {
                    marker.remove();
                }
                embed.gpu.device.destroy();
            }
        }
    }

    /// The first panic message of this wasm instance, if it panicked.
    pub fn panic_message() -> Option<String> {
        crate::panic::message()
    }
}
