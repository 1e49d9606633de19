//! wasm-only: wgpu on a canvas (WebGPU first, WebGL2 fallback), events, handle markers,
//! autosave, the `WebHandle` API.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;

use fatpad_render::{Bounds, MeshRenderer, OrbitCamera};
use glam::{Mat4, Vec3};
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::{HtmlCanvasElement, HtmlElement, PointerEvent, WheelEvent};

use crate::face::OpenFace;
use crate::gpu::{self, backend_name, open_gpu, physical_size, BackendChoice, Drawing, Gpu};
use crate::input::{CameraAction, Gestures};
use crate::view::{pick_handle, Viewport, HANDLE_HIT_RADIUS_PX};
use fatpad_core::deformer::Mode;

// Child modules, so they reach the app's state: the pose library panel and `<fatpad-face>`.
#[path = "embed.rs"]
mod embed;
#[path = "library.rs"]
mod library;

/// The model loaded when the page has no `?model=` parameter, relative to the page (Trunk
/// copies the repository's `public/` to `dist/public/`): the default face's baked rig.
const DEFAULT_MODEL: &str = "public/rig.glb";

use crate::storage::{self, Debounce, AUTOSAVE_PREFIX};
use crate::tablet::{FingerTap, FingerTaps};

/// Displacement that the heat map shows at full scale (red), metres. Fixed rather than the
/// pose's own maximum, so Fat Pad and plain GC of the same pose compare colour for colour.
pub const HEAT_FULL_SCALE_M: f32 = 0.008;

/// Distance to the reference that the distance map shows at full scale (red), metres.
pub const DISTANCE_FULL_SCALE_M: f32 = 0.004;

/// The ghost (the reference) stands this many face widths to the viewer's left of the face.
const GHOST_SPACING: f32 = 1.15;

/// How the skin is coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum View {
    /// Lit skin.
    #[default]
    Skin,
    /// Each fat pad its colour.
    Pads,
    /// Displacement from the rest face: static is dark blue, [`HEAT_FULL_SCALE_M`] red.
    Heat,
    /// Distance of each vertex to the reference's: dark blue where the pose matches,
    /// [`DISTANCE_FULL_SCALE_M`] red. Falls back to the skin without a reference.
    Distance,
}

impl View {
    fn parse(name: &str) -> Option<Self> {
        match name {
            "skin" => Some(Self::Skin),
            "pads" => Some(Self::Pads),
            "heat" => Some(Self::Heat),
            "distance" => Some(Self::Distance),
            _ => None,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Skin => "skin",
            Self::Pads => "pads",
            Self::Heat => "heat",
            Self::Distance => "distance",
        }
    }
}

/// Neutral colour of skin outside every pad in the pad map (linear RGB).
const NO_PAD: [f32; 3] = [0.18, 0.18, 0.19];

thread_local! {
    /// The page element that shows errors; set by `WebHandle::start`, read by the panic hook.
    static ERROR_LINE: RefCell<Option<HtmlElement>> = const { RefCell::new(None) };
}

use crate::panic::has_panicked;

/// Hides the page's error line (a later success supersedes an earlier failure).
fn hide_error() {
    ERROR_LINE.with(|line| {
        if let Ok(line) = line.try_borrow() {
            if let Some(line) = line.as_ref() {
                line.set_hidden(true);
            }
        }
    });
}

fn now_ms() -> f64 {
    web_sys::window().and_then(|w| w.performance()).map_or(0.0, |p| p.now())
}

/// Last value and running mean of a per-event duration, ms.
#[derive(Clone, Copy, Debug, Default)]
struct Timing {
    last: f64,
    sum: f64,
    count: u32,
}

impl Timing {
    fn add(&mut self, ms: f64) {
        self.last = ms;
        self.sum += ms;
        self.count += 1;
    }

    fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum / f64::from(self.count)
        }
    }
}

/// A pointer holding a handle: the handle and the skin point at the press, through which the
/// drag plane (facing the camera) goes.
#[derive(Clone, Copy, Debug)]
struct Held {
    pointer: i32,
    handle: usize,
    anchor: Vec3,
    /// A finger (not a mouse or pen): it may be part of a two- or three-finger tap.
    touch: bool,
}

/// Shows `message` in the page's error line (as text, never as markup) and unhides it.
fn show_error(message: &str) {
    ERROR_LINE.with(|line| {
        if let Ok(line) = line.try_borrow() {
            if let Some(line) = line.as_ref() {
                line.set_text_content(Some(message));
                line.set_hidden(false);
            }
        }
    });
}

fn install_panic_hook() {
    crate::panic::install(|message| {
        show_error(&format!(
            "fatpad stopped because of an internal error. Reload the page to retry. ({message})"
        ))
    });
}

/// Shows the GPU's validation and out-of-memory errors in the page and the console.
fn watch_errors(device: &wgpu::Device) {
    device.on_uncaptured_error(Arc::new(|error| {
        let message = format!("GPU error: {error}");
        web_sys::console::error_1(&JsValue::from_str(&message));
        show_error(&message);
    }));
}

/// Everything that lives once the GPU is up.
struct App {
    gpu: Gpu,
    config: wgpu::SurfaceConfiguration,
    /// The format of the surface views the renderer draws into.
    view_format: wgpu::TextureFormat,
    renderer: MeshRenderer,
    camera: OrbitCamera,
    bounds: Option<Bounds>,
    gestures: Gestures,
    frames: u32,
    first_frame_ms: Option<f64>,
    /// The open face and its document, once a rig is loaded.
    face: Option<OpenFace>,
    /// Where the pose of the open face is autosaved (localStorage key), and when to write it.
    autosave_key: String,
    autosave: Debounce,
    /// Whether the GPU device (or the WebGL context) is lost: nothing touches the GPU until it
    /// is rebuilt; the document, the camera and the view settings carry on.
    gpu_lost: bool,
    /// How many times the GPU was rebuilt after a loss, and the generation of the device in use
    /// (a loss reported for an older device is ignored).
    gpu_restores: u32,
    gpu_generation: u32,
    /// Two-finger tap undo, three-finger tap redo.
    taps: FingerTaps,
    /// What changed since the page was last told (`"pose"`, `"history"`, `"mode"`, `"gpu"`,
    /// `"model"`): sent to the page's listener once the app is no longer borrowed.
    changes: Vec<&'static str>,
    /// Pointers holding handles.
    held: Vec<Held>,
    /// The `#handles` overlay and one marker element per handle of the open face.
    overlay: Option<HtmlElement>,
    markers: Vec<HtmlElement>,
    /// Deformation (pose → GPU buffers) per change, and CPU time per frame.
    deform_ms: Timing,
    frame_ms: Timing,
    /// When the face was opened (the session clock of the study figures), ms.
    opened_ms: f64,
    /// Reading the last rig file opened (bytes → document), ms.
    read_ms: f64,
    /// The bytes of the open rig file (the worker reads its own copy).
    model_bytes: Rc<Vec<u8>>,
    /// Skin colouring.
    view: View,
    /// Whether the cage wireframe is drawn.
    cage_visible: bool,
    /// The reference expression (welded positions), if one is chosen.
    reference: Option<Vec<glam::DVec3>>,
    /// Its surface, for the distance map.
    reference_bvh: Option<fatpad_core::hausdorff::TriangleBvh>,
    /// Whether the reference is drawn over the face.
    ghost_visible: bool,
    /// How many models were opened (the page's worker holds model number `models_opened`).
    models_opened: u32,
}

impl App {
    fn new(gpu: Gpu) -> Result<Self, String> {
        let Drawing { config, view_format, renderer } = gpu::configure(&gpu)?;
        watch_errors(&gpu.device);
        Ok(Self {
            gpu,
            config,
            view_format,
            renderer,
            camera: OrbitCamera::default(),
            bounds: None,
            gestures: Gestures::default(),
            frames: 0,
            first_frame_ms: None,
            face: None,
            autosave_key: String::new(),
            autosave: Debounce::default(),
            gpu_lost: false,
            gpu_restores: 0,
            gpu_generation: 0,
            taps: FingerTaps::default(),
            changes: Vec::new(),
            held: Vec::new(),
            overlay: web_sys::window()
                .and_then(|w| w.document())
                .and_then(|d| d.get_element_by_id("handles"))
                .and_then(|e| e.dyn_into().ok()),
            markers: Vec::new(),
            deform_ms: Timing::default(),
            frame_ms: Timing::default(),
            opened_ms: 0.0,
            read_ms: 0.0,
            model_bytes: Rc::new(Vec::new()),
            view: View::Skin,
            cage_visible: false,
            reference: None,
            reference_bvh: None,
            ghost_visible: true,
            models_opened: 0,
        })
    }

    fn backend(&self) -> &'static str {
        backend_name(self.gpu.adapter.get_info().backend)
    }

    fn aspect(&self) -> f32 {
        self.config.width as f32 / self.config.height.max(1) as f32
    }

    /// Shows `face` instead of the open one (if any), framed, with its autosaved pose. The
    /// caller has read the file already: a file that cannot be read never gets here, so the
    /// face on screen stays as it was.
    /// Returns the message to show about its autosave, if that could not be used.
    fn open_face(&mut self, mut face: OpenFace, key: &str) -> Result<Option<String>, String> {
        let points = face.points();
        if !self.gpu_lost {
            self.renderer.set_mesh(&self.gpu.device, &points, &face.triangles).map_err(|e| e.to_string())?;
        }
        self.bounds = Bounds::from_positions(&points);
        self.frame_home();
        self.autosave_key = format!("{AUTOSAVE_PREFIX}{key}");
        self.autosave = Debounce::default();
        let notice = self.restore_autosave(&mut face);
        library::restore(&mut face, &self.autosave_key);
        self.held.clear();
        self.gestures = Gestures::default();
        self.create_markers(&face);
        self.face = Some(face);
        self.opened_ms = now_ms();
        self.reference = None;
        self.reference_bvh = None;
        self.models_opened += 1;
        self.changes.extend(["model", "history", "mode"]);
        self.pose_changed();
        self.decorations_changed();
        Ok(notice)
    }

    /// Restores the pose autosaved for the face being opened. An autosave that does not read as
    /// a pose of this face (damaged, another face's, another version of the file) is moved
    /// aside, not dropped, and the message saying so is returned; the face then opens at rest.
    fn restore_autosave(&self, face: &mut OpenFace) -> Option<String> {
        let text = storage::read(&self.autosave_key)?;
        let restored = fatpad_editor::pose_from_json(&text, face.doc.rig())
            .map_err(|e| e.to_string())
            .and_then(|pose| face.doc.restore_pose(pose).map_err(|e| e.to_string()));
        restored.err().map(|why| storage::set_aside(&self.autosave_key, &text, &why))
    }

    /// Takes `gpu` (a new device on the same canvas, after a loss) in place of the lost one and
    /// uploads everything again: the mesh, the pose, the tint and the view's decorations. The
    /// document, the camera and the view settings never left.
    fn replace_gpu(&mut self, gpu: Gpu) -> Result<(), String> {
        let Drawing { config, view_format, renderer } = gpu::configure(&gpu)?;
        watch_errors(&gpu.device);
        let old_gpu = std::mem::replace(&mut self.gpu, gpu);
        let old_renderer = std::mem::replace(&mut self.renderer, renderer);
        (self.config, self.view_format) = (config, view_format);
        if old_gpu.adapter.get_info().backend == wgpu::Backend::Gl {
            // The old objects belong to the lost WebGL context; deleting them on the restored
            // one is a WebGL error. They are a few buffers per loss: leak them.
            std::mem::forget(old_renderer);
            std::mem::forget(old_gpu);
        }
        self.gpu_lost = false;
        self.gpu_restores += 1;
        self.gpu_generation += 1;
        if let Some(face) = &self.face {
            let points = face.points();
            self.renderer.set_mesh(&self.gpu.device, &points, &face.triangles).map_err(|e| e.to_string())?;
        }
        self.pose_changed();
        self.held_changed();
        self.decorations_changed();
        self.changes.push("gpu");
        Ok(())
    }

    /// Re-uploads what depends on the view settings rather than on the pose: pad colours,
    /// the cage's edges, the ghost.
    fn decorations_changed(&mut self) {
        let Some(face) = self.face.as_ref().filter(|_| !self.gpu_lost) else { return };
        let colors = match self.view {
            View::Pads => {
                Some(face.pad_colors(&fatpad_render::pad_palette(face.doc.rig().pads.len()), NO_PAD))
            }
            View::Heat | View::Distance => self.heat_colors(),
            View::Skin => None,
        };
        let colored = colors.is_some();
        if let Some(colors) = colors {
            if let Err(e) = self.renderer.set_colors(&self.gpu.queue, &colors) {
                show_error(&format!("Could not colour the face: {e}"));
            }
        }
        self.renderer.set_color_mode(colored);
        if self.cage_visible {
            let (positions, edges) = (face.cage_positions(), face.cage_edges());
            if let Err(e) = self.renderer.set_lines(&self.gpu.device, &positions, &edges) {
                show_error(&format!("Could not draw the cage: {e}"));
            }
        }
        self.renderer.set_lines_visible(self.cage_visible);
        let ghost = self.ghost_positions();
        if let Err(e) = self.renderer.set_ghost(&self.gpu.device, &self.gpu.queue, ghost.as_deref()) {
            show_error(&format!("Could not draw the reference: {e}"));
        }
    }

    /// The reference as drawn (render vertices, flat), beside the face to the viewer's left,
    /// when there is one and the ghost is on.
    fn ghost_positions(&self) -> Option<Vec<f32>> {
        let face = self.face.as_ref()?;
        let reference = self.reference.as_ref().filter(|_| self.ghost_visible)?;
        let width = self.bounds.map_or(0.2, |b| b.max[0] - b.min[0]);
        let mut positions = face.to_render(reference);
        for x in positions.iter_mut().step_by(3) {
            *x -= GHOST_SPACING * width;
        }
        Some(positions)
    }

    /// Frames the face, and the ghost beside it when one is shown.
    fn frame_with_ghost(&mut self) {
        let (Some(face), Some(ghost)) = (&self.face, self.ghost_positions()) else {
            self.frame_home();
            return;
        };
        let mut points = face.points();
        points.extend(ghost.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        if let Some(both) = Bounds::from_positions(&points) {
            self.camera = OrbitCamera::framing(&both, self.aspect());
        }
    }

    /// Colours of the heat map (displacement from rest) or the distance map (to the
    /// reference; `None` without one).
    fn heat_colors(&self) -> Option<Vec<[f32; 3]>> {
        let face = self.face.as_ref()?;
        let (values, scale) = match self.view {
            View::Distance => (face.distance_to(self.reference_bvh.as_ref()?), DISTANCE_FULL_SCALE_M),
            _ => (face.displacement(), HEAT_FULL_SCALE_M),
        };
        Some(values.iter().map(|&d| fatpad_render::heat_color(d / scale)).collect())
    }

    /// The front view of the open face (on opening it and on a double tap).
    fn frame_home(&mut self) {
        if let Some(bounds) = &self.bounds {
            self.camera = OrbitCamera::framing(bounds, self.aspect());
            // The bounding sphere of a head includes its depth: a little closer, the face fills
            // the view and its handles spread out.
            self.camera.zoom(0.8, 0.0, f32::MAX);
        }
    }

    fn create_markers(&mut self, face: &OpenFace) {
        for marker in self.markers.drain(..) {
            marker.remove();
        }
        let Some(overlay) = &self.overlay else { return };
        let Some(document) = overlay.owner_document() else { return };
        for handle in &face.doc.rig().handles {
            let Ok(marker) = document.create_element("div") else { continue };
            marker.set_class_name("handle");
            // Names come from the file: attributes and text only, never markup.
            let _ = marker.set_attribute("data-name", &handle.name);
            if let (Ok(marker), Ok(())) =
                (marker.clone().dyn_into::<HtmlElement>(), overlay.append_child(&marker).map(drop))
            {
                self.markers.push(marker);
            }
        }
    }

    /// Redeforms the mesh from the document's pose, uploads it and autosaves the pose (at once
    /// outside a gesture, at most every 0.5 s during one: [`Debounce`]).
    fn pose_changed(&mut self) {
        let t0 = now_ms();
        let Some(face) = &mut self.face else { return };
        let fell_back = face.refresh().map_err(|message| show_error(&message)).is_err();
        self.changes.push("pose");
        if self.autosave.changed(t0, !self.held.is_empty()) {
            storage::write(&self.autosave_key, &face.doc.pose_json());
        }
        if !self.gpu_lost {
            let mut uploaded = self.renderer.update_positions(&self.gpu.queue, face.positions());
            if self.cage_visible {
                let positions = face.cage_positions();
                uploaded = uploaded.and(self.renderer.update_line_positions(&self.gpu.queue, &positions));
            }
            if matches!(self.view, View::Heat | View::Distance) {
                if let Some(colors) = self.heat_colors() {
                    uploaded = uploaded.and(self.renderer.set_colors(&self.gpu.queue, &colors));
                }
            }
            if let Err(e) = uploaded {
                show_error(&format!("Could not draw the pose: {e}"));
            }
        }
        self.deform_ms.add(now_ms() - t0);
        if fell_back {
            // Back on Fat Pad cages: the cage wireframe is theirs again.
            self.changes.push("mode");
            self.decorations_changed();
        }
    }

    /// Tints the pads of the held handles.
    fn held_changed(&mut self) {
        if let Some(face) = self.face.as_ref().filter(|_| !self.gpu_lost) {
            let _ = self.renderer.set_tint(&self.gpu.queue, &face.tint());
        }
    }

    /// The camera as the editor sees it, in the canvas' CSS pixels.
    fn viewport(&self) -> Viewport {
        let uniform = self.camera.uniform(self.aspect());
        Viewport {
            view_proj: Mat4::from_cols_array_2d(&uniform.view_proj),
            eye: self.camera.eye(),
            width: (self.gpu.canvas.client_width() as f32).max(1.0),
            height: (self.gpu.canvas.client_height() as f32).max(1.0),
        }
    }

    /// Every handle's marker position on the canvas (CSS px), `None` when it is hidden
    /// (the skin there faces away from the camera).
    fn marker_positions(&self) -> Vec<Option<(f32, f32)>> {
        let Some(face) = &self.face else { return Vec::new() };
        let viewport = self.viewport();
        (0..face.doc.rig().handles.len())
            .map(|h| {
                let visible = face.handle_faces(h, viewport.eye) || face.doc.is_dragging(h);
                visible.then(|| viewport.project(face.handle_point(h))).flatten()
            })
            .collect()
    }

    fn update_markers(&self) {
        let Some(face) = &self.face else { return };
        let at = self.marker_positions();
        let sizes = crate::view::marker_sizes(&at);
        for (h, (marker, (at, size))) in self.markers.iter().zip(at.iter().zip(sizes)).enumerate() {
            let size = if face.doc.is_dragging(h) { 1.0 } else { size };
            let classes = marker.class_list();
            let _ = classes.toggle_with_force("away", at.is_none());
            let _ = classes.toggle_with_force("held", face.doc.is_dragging(h));
            if let Some((x, y)) = at {
                // Rings shrink where handles crowd (a phone, a zoomed-out head), so neighbours
                // stay apart; the touch target (the hit test) does not shrink.
                let _ = marker
                    .style()
                    .set_property("transform", &format!("translate({x:.2}px, {y:.2}px) scale({size:.2})"));
            }
        }
    }

    /// Canvas CSS coordinates of a pointer event.
    fn canvas_point(&self, e: &PointerEvent) -> (f32, f32) {
        let rect = self.gpu.canvas.get_bounding_client_rect();
        ((f64::from(e.client_x()) - rect.left()) as f32, (f64::from(e.client_y()) - rect.top()) as f32)
    }

    /// A primary press on a handle takes hold of it; returns whether it did.
    fn grab(&mut self, e: &PointerEvent) -> bool {
        if e.button() != 0 || e.shift_key() || self.face.is_none() {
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
        let Some(face) = &mut self.face else { return false };
        if face.doc.begin_drag(handle).is_err() {
            return false;
        }
        let anchor = face.handle_point(handle);
        self.held.retain(|h| h.pointer != e.pointer_id());
        self.held.push(Held { pointer: e.pointer_id(), handle, anchor, touch: e.pointer_type() == "touch" });
        self.held_changed();
        true
    }

    /// A mouse or pen hovering over a handle shows a grab cursor.
    fn hover(&self, e: &PointerEvent) {
        if e.pointer_type() == "touch" {
            return;
        }
        let (x, y) = self.canvas_point(e);
        let over = pick_handle(&self.marker_positions(), x, y, HANDLE_HIT_RADIUS_PX).is_some();
        let cursor = if !self.held.is_empty() {
            "grabbing"
        } else if over {
            "grab"
        } else {
            ""
        };
        let _ = self.gpu.canvas.style().set_property("cursor", cursor);
    }

    /// Moves the handle held by this pointer, if any; returns whether one is held.
    fn drag(&mut self, e: &PointerEvent) -> bool {
        let Some(held) = self.held.iter().find(|h| h.pointer == e.pointer_id()).copied() else {
            return false;
        };
        // A finger that may still be part of a two- or three-finger tap holds the handle
        // without moving it, so the tap leaves the pose as it was before it undoes.
        if held.touch && self.taps.still(e.pointer_id(), e.time_stamp()) {
            return true;
        }
        let (x, y) = self.canvas_point(e);
        let Some(target) = self.viewport().drag_target(x, y, held.anchor) else { return true };
        let Some(face) = &mut self.face else { return true };
        if face.doc.drag_to(held.handle, target.as_dvec3()).is_ok() {
            self.pose_changed();
        }
        true
    }

    /// Lets go of the handle held by this pointer, if any; returns whether one was held.
    fn release(&mut self, pointer: i32) -> bool {
        let Some(i) = self.held.iter().position(|h| h.pointer == pointer) else { return false };
        let held = self.held.remove(i);
        if let Some(face) = &mut self.face {
            if face.doc.end_drag(held.handle) {
                self.changes.push("history");
            }
        }
        self.held_changed();
        self.pose_changed();
        true
    }

    /// Runs an edit of the document (undo, redo, reset, import); returns what it returned.
    fn edit<R>(&mut self, f: impl FnOnce(&mut fatpad_editor::Document) -> R) -> Option<R> {
        let face = self.face.as_mut()?;
        let out = f(&mut face.doc);
        self.held.clear();
        self.held_changed();
        self.changes.push("history");
        self.pose_changed();
        Some(out)
    }

    /// A two-finger tap undoes, a three-finger tap redoes.
    fn finger_tap(&mut self, tap: FingerTap) -> bool {
        match tap {
            FingerTap::Undo => self.edit(fatpad_editor::Document::undo),
            FingerTap::Redo => self.edit(fatpad_editor::Document::redo),
        }
        .is_some()
    }

    /// Follows the canvas' size in device pixels; returns whether it changed.
    fn resize(&mut self, width: u32, height: u32) -> bool {
        if self.gpu_lost {
            // The new device is configured at the canvas' size then.
            return false;
        }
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

    fn apply(&mut self, action: CameraAction) {
        let css_height = (self.gpu.canvas.client_height() as f32).max(1.0);
        let radius = self.bounds.map_or(1.0, |b| b.radius().max(1e-3));
        match action {
            // Dragging across the full height turns the model by half a turn, like grabbing it.
            CameraAction::Orbit { dx, dy } => {
                let k = std::f32::consts::PI / css_height;
                self.camera.orbit(-dx * k, dy * k);
            }
            CameraAction::Pan { dx, dy } => self.camera.pan(dx, dy, css_height),
            CameraAction::Zoom { factor } => self.camera.zoom(factor, radius * 0.3, radius * 40.0),
            CameraAction::Frame => self.frame_with_ghost(),
        }
    }

    /// Draws one frame. Returns `true` when the frame must be retried (surface reconfigured).
    fn render(&mut self) -> bool {
        // Between a WebGL context loss and its event, GL calls must not be made either.
        if self.gpu_lost || gpu::webgl_context_lost(&self.gpu.canvas) {
            return false;
        }
        let (frame, suboptimal) = match self.gpu.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(frame) => (frame, false),
            // Still drawable: present it, then reconfigure for the next one.
            wgpu::CurrentSurfaceTexture::Suboptimal(frame) => (frame, true),
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.gpu.surface.configure(&self.gpu.device, &self.config);
                return true;
            }
            // Timeout, occluded, validation (reported by the error handler): skip this frame.
            _ => return false,
        };
        let view = frame.texture.create_view(&wgpu::TextureViewDescriptor {
            format: Some(self.view_format),
            ..Default::default()
        });
        self.renderer.set_camera(&self.gpu.queue, &self.camera.uniform(self.aspect()));
        let mut encoder =
            self.gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        let t0 = now_ms();
        self.renderer.render(&mut encoder, &view);
        self.gpu.queue.submit([encoder.finish()]);
        self.gpu.queue.present(frame);
        self.frame_ms.add(now_ms() - t0);
        self.update_markers();
        if suboptimal {
            self.gpu.surface.configure(&self.gpu.device, &self.config);
        }
        self.frames += 1;
        if self.first_frame_ms.is_none() && self.renderer.triangle_count() > 0 {
            self.first_frame_ms = web_sys::window().and_then(|w| w.performance()).map(|p| p.now());
        }
        false
    }
}

/// A registered DOM listener, kept so `destroy` can remove it.
struct Listener {
    target: web_sys::EventTarget,
    event: &'static str,
    closure: Closure<dyn FnMut(JsValue)>,
}

/// The canvas' `ResizeObserver` and the callback it calls (which must live as long).
struct SizeObserver {
    observer: web_sys::ResizeObserver,
    _callback: Closure<dyn FnMut(js_sys::Array)>,
}

/// State shared by the handle, the event listeners and the animation-frame callback.
#[derive(Default)]
struct Shared {
    app: RefCell<Option<App>>,
    status: RefCell<Option<HtmlElement>>,
    frame_requested: RefCell<bool>,
    raf: RefCell<Option<Closure<dyn FnMut()>>>,
    listeners: RefCell<Vec<Listener>>,
    resize_observer: RefCell<Option<SizeObserver>>,
    /// This viewer's number in [`VIEWERS`] (several may run on one page).
    id: std::cell::Cell<u32>,
    /// The page's change listener (`WebHandle::set_listener`).
    listener: RefCell<Option<js_sys::Function>>,
}

thread_local! {
    /// The running viewers by id, so a device-lost callback (which may only carry numbers) finds
    /// its viewer.
    static VIEWERS: RefCell<Vec<(u32, std::rc::Weak<Shared>)>> = const { RefCell::new(Vec::new()) };
}

/// WebGPU's `device.lost` for device `generation` of viewer `id`.
fn device_lost(id: u32, generation: u32, why: String) {
    let shared = VIEWERS.with(|v| v.borrow().iter().find(|(i, _)| *i == id).and_then(|(_, w)| w.upgrade()));
    if let Some(shared) = shared {
        wasm_bindgen_futures::spawn_local(async move { shared.gpu_lost(Some(generation), why).await });
    }
}

impl Shared {
    /// Schedules one redraw on the next animation frame (coalescing repeated requests).
    fn request_redraw(self: &Rc<Self>) {
        if has_panicked() {
            return;
        }
        let Ok(mut requested) = self.frame_requested.try_borrow_mut() else {
            return;
        };
        if *requested {
            return;
        }
        let Some(window) = web_sys::window() else {
            return;
        };
        if self.raf.borrow().is_none() {
            let weak = Rc::downgrade(self);
            *self.raf.borrow_mut() = Some(Closure::new(move || {
                if let Some(shared) = weak.upgrade() {
                    *shared.frame_requested.borrow_mut() = false;
                    shared.draw();
                }
            }));
        }
        if let Some(raf) = self.raf.borrow().as_ref() {
            if window.request_animation_frame(raf.as_ref().unchecked_ref()).is_ok() {
                *requested = true;
            }
        }
    }

    fn draw(self: &Rc<Self>) {
        if has_panicked() {
            return;
        }
        let retry = match self.app.try_borrow_mut() {
            Ok(mut app) => app.as_mut().is_some_and(App::render),
            Err(_) => true,
        };
        if retry {
            self.request_redraw();
        }
    }

    fn with_app(self: &Rc<Self>, f: impl FnOnce(&mut App) -> bool) {
        if has_panicked() {
            return;
        }
        let redraw = match self.app.try_borrow_mut() {
            Ok(mut app) => app.as_mut().is_some_and(f),
            Err(_) => false,
        };
        if redraw {
            self.request_redraw();
        }
        self.flush_changes();
    }

    /// Tells the page's listener what changed (`["pose", "history", …]`), once the app is no
    /// longer borrowed (the listener may call back into the handle).
    fn flush_changes(&self) {
        let changes = match self.app.try_borrow_mut() {
            Ok(mut app) => app.as_mut().map(|a| std::mem::take(&mut a.changes)).unwrap_or_default(),
            Err(_) => return,
        };
        if changes.is_empty() {
            return;
        }
        let Some(listener) = self.listener.borrow().clone() else { return };
        let kinds = js_sys::Array::new();
        for (i, kind) in changes.iter().enumerate() {
            if !changes[..i].contains(kind) {
                kinds.push(&JsValue::from_str(kind));
            }
        }
        if let Err(e) = listener.call1(&JsValue::NULL, &kinds) {
            web_sys::console::error_2(&JsValue::from_str("fatpad change listener:"), &e);
        }
    }

    /// Watches the device in use for loss (WebGPU `device.lost`).
    fn watch_device(&self) {
        if let Ok(app) = self.app.try_borrow() {
            if let Some(app) = app.as_ref() {
                gpu::on_device_lost(&app.gpu.device, self.id.get(), app.gpu_generation, device_lost);
            }
        }
    }

    /// The GPU was lost (`generation`: the WebGPU device it was reported for; `None` for the
    /// WebGL context of the canvas). Stops every GPU call, says so in the status line, and
    /// rebuilds: at once on WebGPU, on `webglcontextrestored` on WebGL.
    async fn gpu_lost(self: Rc<Self>, generation: Option<u32>, why: String) {
        let backend = {
            let Ok(mut app) = self.app.try_borrow_mut() else { return };
            let Some(app) = app.as_mut() else { return };
            if app.gpu_lost || generation.is_some_and(|g| g != app.gpu_generation) {
                return;
            }
            app.gpu_lost = true;
            app.changes.push("gpu");
            app.gpu.adapter.get_info().backend
        };
        self.flush_changes();
        let name = backend_name(backend);
        self.set_status(&format!("{name}: the GPU was {why}; restoring the view…"));
        if backend != wgpu::Backend::Gl {
            self.restore_gpu().await;
        }
    }

    /// Opens a new device of the lost backend on the same canvas and hands it to the app.
    async fn restore_gpu(self: &Rc<Self>) {
        let (backend, canvas) = {
            let Ok(app) = self.app.try_borrow() else { return };
            let Some(app) = app.as_ref().filter(|a| a.gpu_lost) else { return };
            (app.gpu.adapter.get_info().backend, app.gpu.canvas.clone())
        };
        let name = backend_name(backend);
        let replaced = match gpu::open_backend(&canvas, gpu::backends_of(backend)).await {
            Ok(gpu) => match self.app.try_borrow_mut() {
                Ok(mut app) => match app.as_mut() {
                    Some(app) => {
                        app.replace_gpu(gpu).map(|()| (app.gpu_restores, app.renderer.triangle_count()))
                    }
                    None => return,
                },
                Err(_) => Err("busy".to_owned()),
            },
            Err(e) => Err(e),
        };
        match replaced {
            Ok((restores, triangles)) => {
                self.watch_device();
                let times = if restores == 1 { "once".to_owned() } else { format!("{restores} times") };
                self.set_status(&format!(
                    "{name} · restored after a GPU loss ({times}) · {} triangles",
                    thousands(triangles)
                ));
                self.request_redraw();
            }
            Err(e) => {
                self.set_status(&format!("{name}: the GPU is lost"));
                show_error(&format!(
                    "The GPU could not be restored ({e}). Reload the page: the pose is saved."
                ));
            }
        }
        self.flush_changes();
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

    fn attach_input(self: &Rc<Self>, canvas: &HtmlCanvasElement) -> Result<(), JsValue> {
        let target: &web_sys::EventTarget = canvas.as_ref();
        let canvas_down = canvas.clone();
        self.listen(target, "pointerdown", false, move |shared, e| {
            let Ok(e) = e.dyn_into::<PointerEvent>() else { return };
            e.prevent_default();
            // Capture so a drag that leaves the canvas keeps orbiting and its `pointerup` arrives.
            let _ = canvas_down.set_pointer_capture(e.pointer_id());
            shared.with_app(|app| {
                if e.pointer_type() == "touch" {
                    app.taps.down(e.pointer_id(), e.client_x() as f32, e.client_y() as f32, e.time_stamp());
                }
                if app.grab(&e) {
                    return true;
                }
                app.gestures.down(
                    e.pointer_id(),
                    e.client_x() as f32,
                    e.client_y() as f32,
                    e.button(),
                    e.shift_key(),
                    e.time_stamp(),
                );
                false
            });
        })?;
        self.listen(target, "pointermove", true, |shared, e| {
            let Ok(e) = e.dyn_into::<PointerEvent>() else { return };
            shared.with_app(|app| {
                if e.pointer_type() == "touch" {
                    app.taps.moved(e.pointer_id(), e.client_x() as f32, e.client_y() as f32);
                }
                if app.drag(&e) {
                    return true;
                }
                if app.gestures.active() == 0 {
                    app.hover(&e);
                }
                let actions = app.gestures.moved(e.pointer_id(), e.client_x() as f32, e.client_y() as f32);
                let changed = !actions.is_empty();
                for action in actions {
                    app.apply(action);
                }
                changed
            });
        })?;
        for (event, cancelled) in [("pointerup", false), ("pointercancel", true)] {
            self.listen(target, event, true, move |shared, e| {
                let Ok(e) = e.dyn_into::<PointerEvent>() else { return };
                shared.with_app(|app| {
                    let tap = (e.pointer_type() == "touch")
                        .then(|| app.taps.up(e.pointer_id(), e.time_stamp(), cancelled))
                        .flatten();
                    if app.release(e.pointer_id()) {
                        return tap.is_none_or(|tap| app.finger_tap(tap));
                    }
                    if let Some(tap) = tap {
                        app.gestures.up(
                            e.pointer_id(),
                            e.client_x() as f32,
                            e.client_y() as f32,
                            e.time_stamp(),
                            true,
                        );
                        return app.finger_tap(tap);
                    }
                    let action = app.gestures.up(
                        e.pointer_id(),
                        e.client_x() as f32,
                        e.client_y() as f32,
                        e.time_stamp(),
                        cancelled,
                    );
                    action.map(|a| app.apply(a)).is_some()
                });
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
            shared.with_app(|app| {
                let action = app.gestures.wheel(pixels as f32);
                app.apply(action);
                true
            });
        })?;
        // A lost WebGL context: stop drawing, and say we want it back (without preventDefault
        // the browser never restores it); rebuild on its return.
        self.listen(target, "webglcontextlost", false, |shared, e| {
            if let Ok(e) = e.dyn_into::<web_sys::Event>() {
                e.prevent_default();
            }
            let shared = Rc::clone(shared);
            wasm_bindgen_futures::spawn_local(async move {
                shared.gpu_lost(None, "lost (webglcontextlost)".to_owned()).await;
            });
        })?;
        self.listen(target, "webglcontextrestored", false, |shared, _| {
            let shared = Rc::clone(shared);
            wasm_bindgen_futures::spawn_local(async move { shared.restore_gpu().await });
        })?;
        // Right-drag pans; the context menu would interrupt it.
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
        let callback = Closure::<dyn FnMut(js_sys::Array)>::new(move |entries: js_sys::Array| {
            let Some(shared) = weak.upgrade() else { return };
            let entry: Option<web_sys::ResizeObserverEntry> = entries.get(0).dyn_into().ok();
            let dpr = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio());
            let size = entry.map(|entry| {
                let rect = entry.content_rect();
                let estimate = ((rect.width() * dpr).round() as u32, (rect.height() * dpr).round() as u32);
                // Exact device pixels where the browser reports them, so the image stays sharp
                // at fractional zoom. Emulated device scale factors (DevTools, Playwright)
                // report CSS pixels there, so trust it only when it agrees with CSS × dpr.
                let has_device_box =
                    js_sys::Reflect::has(&entry, &JsValue::from_str("devicePixelContentBoxSize"))
                        .unwrap_or(false);
                let device_box: Option<web_sys::ResizeObserverSize> = has_device_box
                    .then(|| entry.device_pixel_content_box_size().get(0).dyn_into().ok())
                    .flatten();
                match device_box.map(|b| (b.inline_size().round() as u32, b.block_size().round() as u32)) {
                    Some(exact) if exact.0.abs_diff(estimate.0) <= 2 && exact.1.abs_diff(estimate.1) <= 2 => {
                        exact
                    }
                    _ => estimate,
                }
            });
            let (width, height) = size.unwrap_or_else(|| physical_size(&canvas_for_size, u32::MAX));
            shared.with_app(|app| app.resize(width, height));
        });
        let observer = web_sys::ResizeObserver::new(callback.as_ref().unchecked_ref())?;
        // `{ box: "device-pixel-content-box" }` throws where unsupported (Safari): call it
        // through `Function::call2`, which catches, and fall back to the content box.
        let options = js_sys::Object::new();
        js_sys::Reflect::set(&options, &"box".into(), &"device-pixel-content-box".into())?;
        let observe: js_sys::Function = js_sys::Reflect::get(&observer, &"observe".into())?.dyn_into()?;
        if observe.call2(&observer, canvas, &options).is_err() {
            observer.observe(canvas);
        }
        *self.resize_observer.borrow_mut() = Some(SizeObserver { observer, _callback: callback });
        Ok(())
    }

    fn set_status(&self, text: &str) {
        if let Some(status) = self.status.borrow().as_ref() {
            status.set_text_content(Some(text));
        }
    }
}

/// Shows an error in the page and turns it into the `JsValue` JavaScript gets (the one place
/// where errors cross to JS).
fn finish<T>(result: Result<T, String>) -> Result<T, JsValue> {
    result.map_err(|message| {
        show_error(&message);
        js_sys::Error::new(&message).into()
    })
}

/// Fetches `url` and returns its bytes, with an error message naming the URL.
async fn fetch_bytes(url: &str) -> Result<Vec<u8>, String> {
    let window = web_sys::window().ok_or("no window")?;
    let fail = |why: String| format!("Could not load the model “{url}”: {why}");
    let response: web_sys::Response = JsFuture::from(window.fetch_with_str(url))
        .await
        .map_err(|e| fail(js_error_text(&e)))?
        .dyn_into()
        .map_err(|_| fail("not an HTTP response".into()))?;
    if !response.ok() {
        return Err(fail(format!("HTTP {} {}", response.status(), response.status_text())));
    }
    // Refused before the body is read when the server says how big it is.
    if let Some(length) =
        response.headers().get("content-length").ok().flatten().and_then(|l| l.parse::<f64>().ok())
    {
        crate::policy::check_model_size(length, url)?;
    }
    let buffer = JsFuture::from(response.array_buffer().map_err(|e| fail(js_error_text(&e)))?)
        .await
        .map_err(|e| fail(js_error_text(&e)))?;
    Ok(js_sys::Uint8Array::new(&buffer).to_vec())
}

fn js_error_text(e: &JsValue) -> String {
    e.dyn_ref::<js_sys::Error>().map(|e| String::from(e.message())).unwrap_or_else(|| format!("{e:?}"))
}

/// Reads `?name=` from the page URL.
fn query_param(name: &str) -> Option<String> {
    let search = web_sys::window()?.location().search().ok()?;
    web_sys::UrlSearchParams::new_with_str(&search).ok()?.get(name)
}

fn thousands(n: u32) -> String {
    let digits = n.to_string();
    // A comma goes before digit i when a multiple of three digits follows it.
    let phase = digits.len() % 3;
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && i % 3 == phase {
            out.push(',');
        }
        out.push(c);
    }
    out
}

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
        let shared = Rc::new(Shared::default());
        VIEWERS.with(|v| {
            let mut v = v.borrow_mut();
            v.retain(|(_, w)| w.strong_count() > 0);
            let id = v.iter().map(|(i, _)| i + 1).max().unwrap_or(1);
            shared.id.set(id);
            v.push((id, Rc::downgrade(&shared)));
        });
        Self { shared }
    }

    /// Starts the viewer on `canvas`, writing the backend and progress to `status` and failures
    /// to `error` (as text). Reads `?model=URL` (default `public/face.glb`) and
    /// `?backend=webgpu|webgl2`. The promise resolves with the backend name once the first
    /// frame with the model is drawn, and rejects with a readable message.
    pub fn start(
        &self,
        canvas: HtmlCanvasElement,
        status: HtmlElement,
        error: HtmlElement,
    ) -> js_sys::Promise {
        let shared = Rc::clone(&self.shared);
        ERROR_LINE.with(|line| *line.borrow_mut() = Some(error));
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
        self.shared.app.try_borrow().ok()?.as_ref().map(|app| app.backend().to_owned())
    }

    /// Figures for tests and the curious: `{ backend, frames, firstFrameMs, vertices,
    /// triangles, samples, width, height, devicePixelRatio }`.
    pub fn stats(&self) -> JsValue {
        let object = js_sys::Object::new();
        let set = |key: &str, value: JsValue| {
            let _ = js_sys::Reflect::set(&object, &JsValue::from_str(key), &value);
        };
        if let Ok(app) = self.shared.app.try_borrow() {
            if let Some(app) = app.as_ref() {
                set("backend", app.backend().into());
                set("frames", app.frames.into());
                set("firstFrameMs", app.first_frame_ms.map_or(JsValue::NULL, JsValue::from));
                set("vertices", (app.renderer.vertex_count() as u32).into());
                set("triangles", app.renderer.triangle_count().into());
                set("samples", app.renderer.sample_count().into());
                set("width", app.config.width.into());
                set("height", app.config.height.into());
                set("readMs", app.read_ms.into());
                set("deformMs", app.deform_ms.last.into());
                set("deformMsMean", app.deform_ms.mean().into());
                set("deforms", app.deform_ms.count.into());
                set("frameMs", app.frame_ms.last.into());
                set("frameMsMean", app.frame_ms.mean().into());
                set("model", app.models_opened.into());
                set("gpuLost", app.gpu_lost.into());
                set("gpuRestores", app.gpu_restores.into());
                if let Some(face) = &app.face {
                    let session = face.doc.stats((now_ms() - app.opened_ms) / 1000.0);
                    set("seconds", session.seconds.into());
                    set("manipulations", session.manipulations.into());
                    set("undos", session.undos.into());
                    set("redos", session.redos.into());
                    set("handles", (face.doc.rig().handles.len() as u32).into());
                    set("mode", face.doc.mode().name().into());
                    set("view", app.view.name().into());
                }
            }
        }
        set("devicePixelRatio", web_sys::window().map_or(1.0, |w| w.device_pixel_ratio()).into());
        object.into()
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
                Ok(bytes) => open_bytes(&shared, &bytes, &url, &url),
                Err(e) => Err(e),
            };
            let result = finish(result).map(|()| JsValue::UNDEFINED);
            shared.flush_changes();
            result
        })
    }

    /// Opens a rigged `.glb` from bytes (a file picked or dropped by the user, named `name`).
    pub fn open_file(&self, bytes: &[u8], name: &str) -> Result<(), JsValue> {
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
        self.with_face(|app| {
            let face = app.face.as_ref()?;
            let rect = app.gpu.canvas.get_bounding_client_rect();
            let viewport = app.viewport();
            let shown = app.marker_positions();
            let rig = face.doc.rig();
            let out = js_sys::Array::new();
            for (h, handle) in rig.handles.iter().enumerate() {
                let object = js_sys::Object::new();
                let set = |key: &str, value: JsValue| {
                    let _ = js_sys::Reflect::set(&object, &JsValue::from_str(key), &value);
                };
                let (x, y) = viewport.project(face.handle_point(h)).unwrap_or((f32::NAN, f32::NAN));
                set("name", handle.name.as_str().into());
                let twin = handle.twin.and_then(|t| rig.handles.get(t as usize));
                set("twin", twin.map_or(JsValue::NULL, |t| t.name.as_str().into()));
                set("x", (rect.left() + f64::from(x)).into());
                set("y", (rect.top() + f64::from(y)).into());
                set("visible", shown.get(h).is_some_and(Option::is_some).into());
                set("held", face.doc.is_dragging(h).into());
                out.push(&object);
            }
            Some(out)
        })
    }

    /// The posed render-vertex positions, flat `x, y, z` (for tests).
    pub fn positions(&self) -> Result<js_sys::Float32Array, JsValue> {
        self.with_face(|app| app.face.as_ref().map(|f| js_sys::Float32Array::from(f.positions())))
    }

    /// The rest render-vertex positions, flat `x, y, z`.
    pub fn rest_positions(&self) -> Result<js_sys::Float32Array, JsValue> {
        self.with_face(|app| app.face.as_ref().map(|f| js_sys::Float32Array::from(f.rest_positions())))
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

    /// The bytes of the open rig file (for the worker that computes the plain-GC coordinates
    /// and fits poses).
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
            let face = app.face.as_mut()?;
            let vertices =
                cage_vertices.chunks_exact(3).map(|c| glam::DVec3::new(c[0], c[1], c[2])).collect();
            let triangles = cage_triangles.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            Some(
                fatpad_core::rig::GcBaseline::from_parts(
                    vertices,
                    triangles,
                    handle_vertex.to_vec(),
                    phi,
                    psi,
                    face.doc.rig(),
                )
                .map(|gc| face.doc.set_baseline(gc))
                .map_err(|e| format!("Could not use the plain-GC coordinates: {e}")),
            )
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
        self.with_face(|app| {
            let face = app.face.as_ref()?;
            let out = js_sys::Array::new();
            let push = |id: &str, label: &str, group: &str| {
                let object = js_sys::Object::new();
                for (k, v) in [("id", id), ("label", label), ("group", group)] {
                    let _ = js_sys::Reflect::set(&object, &JsValue::from_str(k), &JsValue::from_str(v));
                }
                out.push(&object);
            };
            let units = crate::reference::unit_names(&face.source);
            for preset in crate::reference::COMBINATIONS {
                if preset.mix.iter().all(|(name, _)| units.iter().any(|u| u == name)) {
                    push(preset.id, preset.label, "combination");
                }
            }
            for unit in &units {
                push(unit, unit, "unit");
            }
            Some(out)
        })
    }

    /// Chooses reference `id` (from `references`): shows it as a ghost (if on) and returns its
    /// welded positions, flat `x, y, z` (what the worker measures against and fits to).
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
            app.reference_bvh = None;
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

    fn use_reference(&self, positions: Vec<glam::DVec3>) -> js_sys::Float64Array {
        let flat: Vec<f64> = positions.iter().flat_map(|p| p.to_array()).collect();
        let _ = self.with_face(|app| {
            let first = app.reference.is_none();
            let rig = app.face.as_ref()?.doc.rig();
            let surface = fatpad_core::TriMesh::new(positions.clone(), rig.triangles.clone());
            // The reference is validated already (finite, the face's topology).
            app.reference_bvh = fatpad_core::hausdorff::TriangleBvh::new(&surface).ok();
            app.reference = Some(positions);
            app.decorations_changed();
            if first {
                app.frame_with_ghost();
            }
            Some(())
        });
        js_sys::Float64Array::from(flat.as_slice())
    }

    /// Panics on purpose, for the tests of what a panic leaves behind (a message in the page,
    /// the autosaved pose). Not part of the page's API.
    pub fn panic_for_tests(&self) {
        panic!("panic_for_tests was called");
    }

    /// Calls `listener(kinds)` whenever something the page shows changes: `kinds` lists
    /// `"pose"` (the posed face), `"history"` (undo / redo availability), `"mode"` (Fat Pad or
    /// plain GC), `"model"` (another face opened), `"gpu"` (the GPU was lost or restored).
    /// Replaces polling `stats()`.
    pub fn set_listener(&self, listener: Option<js_sys::Function>) {
        *self.shared.listener.borrow_mut() = listener;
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
            if app.gpu.adapter.get_info().backend == wgpu::Backend::Gl {
                return None;
            }
            app.gpu.device.destroy();
            Some(())
        })
    }

    /// Runs `f` on the app; `None` from it (no face open) and a busy app are errors.
    fn with_face<R>(&self, f: impl FnOnce(&mut App) -> Option<R>) -> Result<R, JsValue> {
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
        for l in self.shared.listeners.borrow_mut().drain(..) {
            let _ = l.target.remove_event_listener_with_callback(l.event, l.closure.as_ref().unchecked_ref());
        }
        if let Some(size) = self.shared.resize_observer.borrow_mut().take() {
            size.observer.disconnect();
        }
        self.shared.raf.borrow_mut().take();
        self.shared.app.borrow_mut().take();
    }
}

async fn run(shared: &Rc<Shared>, canvas: HtmlCanvasElement) -> Result<String, String> {
    let choice = match query_param("backend").as_deref() {
        Some("webgpu") => BackendChoice::WebGpu,
        Some("webgl2") | Some("webgl") | Some("gl") => BackendChoice::WebGl2,
        _ => BackendChoice::Auto,
    };
    let model_url = query_param("model").unwrap_or_else(|| DEFAULT_MODEL.to_owned());
    // Refused before anything is fetched (the CSP's connect-src would block it too, with a
    // console error but no message in the page).
    crate::policy::check_model_url(&model_url)?;
    // Start the download now; it runs while the GPU comes up.
    let model = fetch_bytes_promise(&model_url);
    shared.set_status("Starting the GPU…");
    let gpu = open_gpu(canvas, choice).await?;
    let canvas = gpu.canvas.clone();
    let app = App::new(gpu)?;
    let backend = app.backend().to_owned();
    let samples = app.renderer.sample_count();
    *shared.app.borrow_mut() = Some(app);
    shared.watch_device();
    shared.set_status(&format!("{backend} · loading the model…"));
    shared.observe_size(&canvas).map_err(|e| js_error_text(&e))?;
    shared.attach_input(&canvas).map_err(|e| js_error_text(&e))?;
    shared.request_redraw();

    let result: Result<(), String> = async {
        let bytes = model.await?;
        open_bytes(shared, &bytes, &model_url, &model_url)
    }
    .await;
    // A share link's pose (`#p1=…`) goes on top of the autosaved one, as one undo step.
    let result = result.and_then(|()| open_share_link(shared));
    shared.flush_changes();
    match result {
        Ok(()) => {
            let triangles = shared.app.borrow().as_ref().map_or(0, |a| a.renderer.triangle_count());
            let msaa = if samples > 1 { format!(" · {samples}× MSAA") } else { String::new() };
            shared.set_status(&format!("{backend}{msaa} · {} triangles", thousands(triangles)));
            Ok(backend)
        }
        Err(message) => {
            shared.set_status(&backend);
            Err(message)
        }
    }
}

/// Reads a rigged `.glb` and shows it, replacing the open face; on failure the open face stays
/// as it was and the message (naming `label`) is returned. `key` names the autosave slot.
fn open_bytes(shared: &Rc<Shared>, bytes: &[u8], label: &str, key: &str) -> Result<(), String> {
    crate::policy::check_model_size(bytes.len() as f64, label)?;
    let t0 = now_ms();
    let face = OpenFace::from_glb(bytes).map_err(|e| {
        let hint = match e {
            fatpad_gltf::rig::RigFileError::NoRig => " — bake it first: fatpad bake FACE.glb -o RIG.glb",
            _ => "",
        };
        format!("Could not read the model “{label}”: {e}{hint}")
    })?;
    let mut app = shared.app.try_borrow_mut().map_err(|_| "busy")?;
    let app = app.as_mut().ok_or("the viewer was destroyed")?;
    let read_ms = now_ms() - t0;
    let notice = app.open_face(face, key).map_err(|e| format!("Could not show the model “{label}”: {e}"))?;
    app.read_ms = read_ms;
    app.model_bytes = Rc::new(bytes.to_vec());
    hide_error();
    if let Some(notice) = notice {
        show_error(&notice);
    }
    // Draw now rather than on the next animation frame, so `ready` means "on screen";
    // a reconfigured surface gets a couple of retries.
    for _ in 0..3 {
        if !app.render() {
            break;
        }
    }
    Ok(())
}

/// Applies the page URL's share-link fragment (`#p1=…`), if any, and drops it from the address
/// bar so a reload shows the autosave (which holds the pose from then on). A bad fragment is
/// refused with a message; the face and its autosaved pose stay.
fn open_share_link(shared: &Rc<Shared>) -> Result<(), String> {
    let Some(window) = web_sys::window() else { return Ok(()) };
    let hash = window.location().hash().unwrap_or_default();
    let Some(fragment) = hash.strip_prefix('#').filter(|f| f.starts_with(crate::share::PREFIX)) else {
        return Ok(());
    };
    let applied = {
        let mut app = shared.app.try_borrow_mut().map_err(|_| "busy")?;
        let Some(app) = app.as_mut() else { return Ok(()) };
        let Some(face) = app.face.as_ref() else { return Ok(()) };
        crate::share::decode(fragment, face.doc.rig()).map_err(|e| e.to_string()).and_then(|pose| {
            app.edit(|doc| doc.set_pose(pose).map(drop).map_err(|e| e.to_string())).unwrap_or(Ok(()))
        })
    };
    match applied {
        Ok(()) => {
            let location = window.location();
            let url = format!(
                "{}{}",
                location.pathname().unwrap_or_default(),
                location.search().unwrap_or_default()
            );
            if let Ok(history) = window.history() {
                let _ = history.replace_state_with_url(&JsValue::NULL, "", Some(&url));
            }
        }
        // The face is open and fine: the message does not fail the start.
        Err(e) => show_error(&format!("Could not open the pose in the link: {e}. The saved pose is kept.")),
    }
    Ok(())
}

/// Starts `fetch_bytes` immediately and returns a future of its result.
fn fetch_bytes_promise(url: &str) -> impl std::future::Future<Output = Result<Vec<u8>, String>> {
    let url = url.to_owned();
    let promise = wasm_bindgen_futures::future_to_promise(async move {
        fetch_bytes(&url)
            .await
            .map(|b| js_sys::Uint8Array::from(b.as_slice()).into())
            .map_err(|e| JsValue::from_str(&e))
    });
    async move {
        match JsFuture::from(promise).await {
            Ok(bytes) => Ok(js_sys::Uint8Array::new(&bytes).to_vec()),
            Err(e) => Err(e.as_string().unwrap_or_else(|| js_error_text(&e))),
        }
    }
}
