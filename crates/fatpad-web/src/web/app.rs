//! wasm-only: the editor's state once the GPU is up — the drawing (`Stage`), the open face
//! and its document, the view settings, the reference and its distance map, the autosave,
//! the figures — and what keeps the GPU's copy of it current. Pointer handling is in
//! `events`, the page's services in `page`.

use std::rc::Rc;

use fatpad_render::{Bounds, OrbitCamera};
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::HtmlElement;

use super::dom::{create_markers, js_object, marker_positions, place_markers, Grip};
use super::library;
use super::page::{show_error, watch_errors, Autosave};
use super::stage::{face_basis, home_camera, now_ms, Frame, Stage, Timing};
use crate::face::OpenFace;
use crate::gpu::{self, Gpu};
use crate::input::Gestures;
use crate::tablet::FingerTaps;

/// Displacement that the heat map shows at full scale (red), metres. Fixed rather than the
/// pose's own maximum, so Fat Pad and plain GC of the same pose compare colour for colour.
pub const HEAT_FULL_SCALE_M: f32 = 0.008;

/// Distance to the reference that the distance map shows at full scale (red), metres.
pub const DISTANCE_FULL_SCALE_M: f32 = 0.004;

/// The ghost (the reference) stands this many face widths to the viewer's left of the face.
const GHOST_SPACING: f32 = 1.15;

/// Neutral colour of skin outside every pad in the pad map (linear RGB).
const NO_PAD: [f32; 3] = [0.18, 0.18, 0.19];

/// How the skin is coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum View {
    /// Lit skin.
    #[default]
    Skin,
    /// Each fat pad its colour.
    Pads,
    /// Displacement from the rest face: static is dark blue, [`HEAT_FULL_SCALE_M`] red.
    Heat,
    /// Distance of each vertex to the reference's: dark blue where the pose matches,
    /// [`DISTANCE_FULL_SCALE_M`] red. The skin until the worker has measured the pose.
    Distance,
}

impl View {
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "skin" => Some(Self::Skin),
            "pads" => Some(Self::Pads),
            "heat" => Some(Self::Heat),
            "distance" => Some(Self::Distance),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Skin => "skin",
            Self::Pads => "pads",
            Self::Heat => "heat",
            Self::Distance => "distance",
        }
    }
}

/// Whether the GPU device (or the WebGL context) is lost, and how often it was rebuilt.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct GpuHealth {
    /// Nothing touches the GPU until it is rebuilt; the document, the camera and the view
    /// settings carry on.
    pub lost: bool,
    pub restores: u32,
    /// The generation of the device in use (a loss reported for an older one is ignored).
    pub generation: u32,
}

/// The reference expression, once one is chosen.
pub(crate) struct Reference {
    /// Its welded positions.
    pub positions: Vec<glam::DVec3>,
    /// The distance map of the pose last measured by the worker, per render vertex, metres.
    pub map: Option<Vec<f32>>,
}

/// Everything that lives once the GPU is up.
pub(crate) struct App {
    pub stage: Stage,
    pub health: GpuHealth,
    pub gestures: Gestures,
    /// Two-finger tap undo, three-finger tap redo.
    pub taps: FingerTaps,
    /// Pointers holding handles.
    pub grip: Grip,
    /// The open face and its document, once a rig is loaded.
    pub face: Option<OpenFace>,
    pub autosave: Autosave,
    /// What changed since the page was last told (`"pose"`, `"history"`, `"figures"`,
    /// `"mode"`, `"gpu"`, `"model"`): sent as one change event once the app is no longer
    /// borrowed.
    pub changes: Vec<&'static str>,
    /// The `#handles` overlay and one marker element per handle of the open face.
    overlay: Option<HtmlElement>,
    markers: Vec<HtmlElement>,
    /// Deformation (pose → GPU buffers) per change.
    pub deform_ms: Timing,
    /// When the face was opened (the session clock of the study figures), ms.
    pub opened_ms: f64,
    /// Reading the last rig file opened (bytes → document), ms.
    pub read_ms: f64,
    /// The bytes of the open rig file, handed to the worker once per model.
    pub model_bytes: Rc<Vec<u8>>,
    /// Skin colouring, the cage wireframe, the ghost.
    pub view: View,
    pub cage_visible: bool,
    pub ghost_visible: bool,
    pub reference: Option<Reference>,
    /// How many distance maps the worker handed in (for `stats()`).
    pub distance_maps: u32,
    /// How many models were opened (the page's worker holds model number `models_opened`).
    pub models_opened: u32,
}

impl App {
    pub fn new(gpu: Gpu) -> Result<Self, String> {
        let stage = Stage::new(gpu)?;
        watch_errors(&stage.gpu.device);
        Ok(Self {
            stage,
            health: GpuHealth::default(),
            gestures: Gestures::default(),
            taps: FingerTaps::default(),
            grip: Grip::default(),
            face: None,
            autosave: Autosave::default(),
            changes: Vec::new(),
            overlay: web_sys::window()
                .and_then(|w| w.document())
                .and_then(|d| d.get_element_by_id("handles"))
                .and_then(|e| e.dyn_into().ok()),
            markers: Vec::new(),
            deform_ms: Timing::default(),
            opened_ms: 0.0,
            read_ms: 0.0,
            model_bytes: Rc::new(Vec::new()),
            view: View::Skin,
            cage_visible: false,
            ghost_visible: true,
            reference: None,
            distance_maps: 0,
            models_opened: 0,
        })
    }

    /// Shows `face` instead of the open one (if any), framed, with its autosaved pose. The
    /// caller has read the file already: a file that cannot be read never gets here, so the
    /// face on screen stays as it was.
    /// Returns the message to show about its autosave, if that could not be used.
    pub fn open_face(&mut self, mut face: OpenFace, key: &str) -> Result<Option<String>, String> {
        let points = face.points();
        if !self.health.lost {
            face.upload(&mut self.stage.renderer, &self.stage.gpu.device, &points)
                .map_err(|e| e.to_string())?;
        }
        self.stage.bounds = Bounds::from_positions(&points);
        self.stage.basis = face_basis(&face.source);
        self.frame_home();
        self.autosave = Autosave::for_model(key);
        let notice = self.autosave.restore(&mut face);
        library::restore(&mut face, &self.autosave.key);
        self.grip.clear();
        self.gestures = Gestures::default();
        for marker in self.markers.drain(..) {
            marker.remove();
        }
        if let Some(overlay) = &self.overlay {
            self.markers = create_markers(overlay, &face);
        }
        self.face = Some(face);
        self.opened_ms = now_ms();
        self.reference = None;
        self.models_opened += 1;
        self.changes.extend(["model", "history", "mode"]);
        self.pose_changed();
        self.decorations_changed();
        Ok(notice)
    }

    /// Takes `gpu` (a new device on the same canvas, after a loss) in place of the lost one and
    /// uploads everything again: the mesh, the pose, the tint and the view's decorations. The
    /// document, the camera and the view settings never left.
    pub fn replace_gpu(&mut self, gpu: Gpu) -> Result<(), String> {
        let mut stage = Stage::new(gpu)?;
        watch_errors(&stage.gpu.device);
        (stage.camera, stage.bounds, stage.frames, stage.first_frame_ms, stage.frame_ms) = (
            self.stage.camera,
            self.stage.bounds,
            self.stage.frames,
            self.stage.first_frame_ms,
            self.stage.frame_ms,
        );
        let old = std::mem::replace(&mut self.stage, stage);
        if old.gpu.adapter.get_info().backend == wgpu::Backend::Gl {
            // The old objects belong to the lost WebGL context; deleting them on the restored
            // one is a WebGL error. They are a few buffers per loss: leak them.
            std::mem::forget(old);
        }
        self.health.lost = false;
        self.health.restores += 1;
        self.health.generation += 1;
        if let Some(face) = &self.face {
            let points = face.points();
            face.upload(&mut self.stage.renderer, &self.stage.gpu.device, &points)
                .map_err(|e| e.to_string())?;
        }
        self.pose_changed();
        self.held_changed();
        self.decorations_changed();
        self.changes.push("gpu");
        Ok(())
    }

    /// Re-uploads what depends on the view settings rather than on the pose: pad colours,
    /// the cage's edges, the ghost.
    pub fn decorations_changed(&mut self) {
        let Some(face) = self.face.as_ref().filter(|_| !self.health.lost) else { return };
        let colors = match self.view {
            View::Pads => {
                Some(face.pad_colors(&fatpad_render::pad_palette(face.doc.rig().pads.len()), NO_PAD))
            }
            View::Heat | View::Distance => self.heat_colors(),
            View::Skin => None,
        };
        let renderer = &mut self.stage.renderer;
        let colored = colors.is_some();
        if let Some(colors) = colors {
            if let Err(e) = renderer.set_colors(&self.stage.gpu.queue, &colors) {
                show_error(&format!("Could not colour the face: {e}"));
            }
        }
        renderer.set_color_mode(colored);
        if self.cage_visible {
            let (positions, edges) = (face.cage_positions(), face.cage_edges());
            if let Err(e) = renderer.set_lines(&self.stage.gpu.device, &positions, &edges) {
                show_error(&format!("Could not draw the cage: {e}"));
            }
        }
        renderer.set_lines_visible(self.cage_visible);
        let ghost = self.ghost_positions();
        let gpu = &self.stage.gpu;
        if let Err(e) = self.stage.renderer.set_ghost(&gpu.device, &gpu.queue, ghost.as_deref()) {
            show_error(&format!("Could not draw the reference: {e}"));
        }
    }

    /// The reference as drawn (render vertices, flat), beside the face to the viewer's left,
    /// when there is one and the ghost is on.
    fn ghost_positions(&self) -> Option<Vec<f32>> {
        let face = self.face.as_ref()?;
        let reference = self.reference.as_ref().filter(|_| self.ghost_visible)?;
        let width = self.stage.bounds.map_or(0.2, |b| b.max[0] - b.min[0]);
        let mut positions = face.to_render(&reference.positions);
        for x in positions.iter_mut().step_by(3) {
            *x -= GHOST_SPACING * width;
        }
        Some(positions)
    }

    /// Frames the face, and the ghost beside it when one is shown.
    pub fn frame_with_ghost(&mut self) {
        let (Some(face), Some(ghost)) = (&self.face, self.ghost_positions()) else {
            self.frame_home();
            return;
        };
        let mut points = face.points();
        points.extend(ghost.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        if let Some(both) = Bounds::from_positions(&points) {
            self.stage.camera = OrbitCamera::framing(&both, self.stage.aspect());
            self.stage.camera.basis = self.stage.basis;
        }
    }

    /// Colours of the heat map (displacement from rest) or the distance map (the worker's
    /// last measure; `None` before it or without a reference).
    fn heat_colors(&self) -> Option<Vec<[f32; 3]>> {
        let face = self.face.as_ref()?;
        let map;
        let (values, scale) = match self.view {
            View::Distance => (self.reference.as_ref()?.map.as_deref()?, DISTANCE_FULL_SCALE_M),
            _ => {
                map = face.displacement();
                (map.as_slice(), HEAT_FULL_SCALE_M)
            }
        };
        Some(values.iter().map(|&d| fatpad_render::heat_color(d / scale)).collect())
    }

    /// Uses the reference's welded `positions` (validated: finite, the face's topology). The
    /// distance map comes later, from the worker.
    pub fn use_reference(&mut self, positions: Vec<glam::DVec3>) {
        let first = self.reference.is_none();
        self.reference = Some(Reference { positions, map: None });
        self.decorations_changed();
        if first {
            self.frame_with_ghost();
        }
    }

    /// Takes the worker's distance map (per welded vertex, metres) of the current reference.
    pub fn set_distance_map(&mut self, welded: &[f32]) -> Result<(), String> {
        let face = self.face.as_ref().ok_or("no face is open")?;
        let reference = self.reference.as_mut().ok_or("no reference is chosen")?;
        let map = face.per_render_vertex(welded).ok_or_else(|| {
            format!("a distance map of {} values for {} vertices", welded.len(), face.welded().len())
        })?;
        reference.map = Some(map);
        self.distance_maps += 1;
        if self.view == View::Distance {
            self.decorations_changed();
        }
        Ok(())
    }

    /// The front view of the open face (on opening it and on a double tap).
    pub fn frame_home(&mut self) {
        if let Some(bounds) = &self.stage.bounds {
            self.stage.camera = home_camera(bounds, self.stage.aspect(), self.stage.basis);
        }
    }

    /// Redeforms the mesh from the document's pose, uploads it and autosaves the pose (at once
    /// outside a gesture, at most every 0.5 s during one).
    pub fn pose_changed(&mut self) {
        let t0 = now_ms();
        let Some(face) = &mut self.face else { return };
        let fell_back = face.refresh().map_err(|message| show_error(&message)).is_err();
        self.changes.extend(["pose", "figures"]);
        // Timed after the deform, when the write happens: the writes themselves stay half a
        // second apart even when one step's deform takes longer than the next one's.
        self.autosave.changed(face, now_ms(), !self.grip.is_empty());
        if !self.health.lost {
            let queue = &self.stage.gpu.queue;
            // A step of a drag moved the held pads only: those vertices and the normals around them.
            let mut uploaded = match face.moved() {
                Some(moved) => self.stage.renderer.update_moved_positions(queue, face.positions(), moved),
                None => self.stage.renderer.update_positions(queue, face.positions()),
            };
            if self.cage_visible {
                let positions = face.cage_positions();
                uploaded = uploaded.and(self.stage.renderer.update_line_positions(queue, &positions));
            }
            // The distance map follows when the worker has measured the new pose.
            if self.view == View::Heat {
                if let Some(colors) = self.heat_colors() {
                    uploaded = uploaded.and(self.stage.renderer.set_colors(&self.stage.gpu.queue, &colors));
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
    pub fn held_changed(&mut self) {
        if let Some(face) = self.face.as_ref().filter(|_| !self.health.lost) {
            let _ = self.stage.renderer.set_tint(&self.stage.gpu.queue, &face.tint());
        }
    }

    /// Runs an edit of the document (undo, redo, reset, import); returns what it returned.
    pub fn edit<R>(&mut self, f: impl FnOnce(&mut fatpad_editor::Document) -> R) -> Option<R> {
        let face = self.face.as_mut()?;
        let out = f(&mut face.doc);
        self.grip.clear();
        self.held_changed();
        self.changes.push("history");
        self.pose_changed();
        Some(out)
    }

    /// Follows the canvas' size in device pixels; returns whether it changed.
    pub fn resize(&mut self, width: u32, height: u32) -> bool {
        // A lost GPU's successor is configured at the canvas' size then.
        !self.health.lost && self.stage.resize(width, height)
    }

    /// Draws one frame. Returns `true` when the frame must be retried (surface reconfigured).
    pub fn render(&mut self) -> bool {
        // Between a WebGL context loss and its event, GL calls must not be made either.
        if self.health.lost || gpu::webgl_context_lost(&self.stage.gpu.canvas) {
            return false;
        }
        match self.stage.draw("frame") {
            Frame::Drawn => {
                if let Some(face) = &self.face {
                    place_markers(&self.markers, face, &self.stage.viewport());
                }
                false
            }
            Frame::Retry => true,
            Frame::Skipped => false,
        }
    }
}

/// What the handle's queries return, as JavaScript values.
impl App {
    /// The figures of `stats()` (see `WebHandle::stats`).
    pub fn figures(&self) -> js_sys::Object {
        let stage = &self.stage;
        let figures = js_object(&[
            ("backend", stage.backend().into()),
            ("frames", stage.frames.into()),
            ("firstFrameMs", stage.first_frame_ms.map_or(JsValue::NULL, JsValue::from)),
            ("vertices", (stage.renderer.vertex_count() as u32).into()),
            ("triangles", stage.renderer.triangle_count().into()),
            ("samples", stage.renderer.sample_count().into()),
            ("width", stage.config.width.into()),
            ("height", stage.config.height.into()),
            ("readMs", self.read_ms.into()),
            ("deformMs", self.deform_ms.last.into()),
            ("deformMsMean", self.deform_ms.mean().into()),
            ("deforms", self.deform_ms.count.into()),
            ("frameMs", stage.frame_ms.last.into()),
            ("frameMsMean", stage.frame_ms.mean().into()),
            ("model", self.models_opened.into()),
            ("gpuLost", self.health.lost.into()),
            ("gpuRestores", self.health.restores.into()),
            ("autosaves", self.autosave.writes.into()),
            ("distanceMaps", self.distance_maps.into()),
        ]);
        if let Some(face) = &self.face {
            let session = face.doc.stats((now_ms() - self.opened_ms) / 1000.0);
            let more = js_object(&[
                ("seconds", session.seconds.into()),
                ("manipulations", session.manipulations.into()),
                ("undos", session.undos.into()),
                ("redos", session.redos.into()),
                ("handles", (face.doc.rig().handles.len() as u32).into()),
                ("props", (face.props.len() as u32).into()),
                ("mode", face.doc.mode().name().into()),
                ("view", self.view.name().into()),
            ]);
            let _ = js_sys::Object::assign(&figures, &more);
        }
        figures
    }

    /// Every handle: `{ name, twin, x, y, visible, held }` (see `WebHandle::handles`).
    pub fn handle_list(&mut self) -> Option<js_sys::Array> {
        let face = self.face.as_ref()?;
        let viewport = self.stage.viewport();
        let shown = marker_positions(face, &viewport);
        let rig = face.doc.rig();
        let out = js_sys::Array::new();
        for h in 0..rig.grab_count() {
            let at = viewport.project(face.handle_point(h)).unwrap_or((f32::NAN, f32::NAN));
            let (x, y) = self.stage.client_point(at);
            let twin = rig.handles.get(h).and_then(|g| g.twin).and_then(|t| rig.handles.get(t as usize));
            out.push(&js_object(&[
                ("name", rig.grab_name(h).into()),
                ("twin", twin.map_or(JsValue::NULL, |t| t.name.as_str().into())),
                ("x", x.into()),
                ("y", y.into()),
                ("visible", shown.get(h).is_some_and(Option::is_some).into()),
                ("held", face.doc.is_dragging(h).into()),
            ]));
        }
        Some(out)
    }

    /// The reference expressions on offer: `[{ id, label, group }]` (see
    /// `WebHandle::references`).
    pub fn reference_list(&mut self) -> Option<js_sys::Array> {
        let face = self.face.as_ref()?;
        let out = js_sys::Array::new();
        let push = |id: &str, label: &str, group: &str| {
            out.push(&js_object(&[("id", id.into()), ("label", label.into()), ("group", group.into())]));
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
    }

    /// Takes the plain-GC baseline the worker computed (`Compute.gc_baseline`'s parts).
    pub fn set_gc_baseline(
        &mut self,
        cage_vertices: &[f64],
        cage_triangles: &[u32],
        handle_vertex: &[u32],
        phi: Vec<f64>,
        psi: Vec<f64>,
    ) -> Result<(), String> {
        let face = self.face.as_mut().ok_or("no face is open")?;
        let vertices = cage_vertices.chunks_exact(3).map(|c| glam::DVec3::new(c[0], c[1], c[2])).collect();
        let triangles = cage_triangles.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let gc = fatpad_core::rig::GcBaseline::from_parts(
            vertices,
            triangles,
            handle_vertex.to_vec(),
            phi,
            psi,
            face.doc.rig(),
        )
        .map_err(|e| format!("Could not use the plain-GC coordinates: {e}"))?;
        face.doc.set_baseline(gc);
        Ok(())
    }
}
