//! wasm-only: what draws a face on one canvas, shared by the editor (`App`) and the embed
//! (`<fatpad-face>`): the GPU of the canvas, its surface configuration and renderer, the
//! camera, the frame loop's figures. The editor adds GPU-loss recovery on top; the embed
//! does not need it.

use fatpad_render::{Bounds, MeshRenderer, OrbitCamera};
use glam::{Mat3, Mat4};
use web_sys::PointerEvent;

use crate::gpu::{self, backend_name, Drawing, Gpu};
use crate::input::CameraAction;
use crate::view::Viewport;

/// `performance.now()`, ms (0 without a window).
pub(crate) fn now_ms() -> f64 {
    web_sys::window().and_then(|w| w.performance()).map_or(0.0, |p| p.now())
}

/// Last value and running mean of a per-event duration, ms.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Timing {
    pub last: f64,
    pub sum: f64,
    pub count: u32,
}

impl Timing {
    pub fn add(&mut self, ms: f64) {
        self.last = ms;
        self.sum += ms;
        self.count += 1;
    }

    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum / f64::from(self.count)
        }
    }
}

/// What [`Stage::draw`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Frame {
    /// Drawn and presented.
    Drawn,
    /// The surface was reconfigured: draw again.
    Retry,
    /// Nothing to draw on now (timeout, occluded, validation error): skip this frame.
    Skipped,
}

/// The front view of `bounds`, a little closer than its bounding sphere (a head's sphere
/// includes its depth: closer, the face fills the view and its handles spread out), upright
/// in the model's `basis` ([`OrbitCamera::basis`]).
pub(crate) fn home_camera(bounds: &Bounds, aspect: f32, basis: Mat3) -> OrbitCamera {
    let mut camera = OrbitCamera::framing(bounds, aspect);
    camera.basis = basis;
    camera.zoom(0.8, 0.0, f32::MAX);
    camera
}

/// The camera basis of a face: its file's facing when `fatpad rig` stored one (a Z-up head is
/// then seen from its front), else +Y up, looking along +Z.
pub(crate) fn face_basis(face: &fatpad_gltf::rig::RiggedFace) -> Mat3 {
    face.facing.and_then(|f| OrbitCamera::facing(f.up.as_vec3(), f.front.as_vec3())).unwrap_or(Mat3::IDENTITY)
}

/// One canvas' GPU, renderer and camera.
pub(crate) struct Stage {
    pub gpu: Gpu,
    pub config: wgpu::SurfaceConfiguration,
    /// The format of the surface views the renderer draws into.
    pub view_format: wgpu::TextureFormat,
    pub renderer: MeshRenderer,
    pub camera: OrbitCamera,
    /// The shown face's bounds (zoom limits, framing).
    pub bounds: Option<Bounds>,
    /// The shown face's up and front ([`face_basis`]): every framing keeps it.
    pub basis: Mat3,
    /// Frames drawn, when the first one with a mesh was, and CPU time per frame.
    pub frames: u32,
    pub first_frame_ms: Option<f64>,
    pub frame_ms: Timing,
}

impl Stage {
    /// Configures `gpu`'s surface at the canvas' size and builds a renderer on it.
    pub fn new(gpu: Gpu) -> Result<Self, String> {
        let Drawing { config, view_format, renderer } = gpu::configure(&gpu)?;
        Ok(Self {
            gpu,
            config,
            view_format,
            renderer,
            camera: OrbitCamera::default(),
            bounds: None,
            basis: Mat3::IDENTITY,
            frames: 0,
            first_frame_ms: None,
            frame_ms: Timing::default(),
        })
    }

    /// `"WebGPU"` or `"WebGL2"`.
    pub fn backend(&self) -> &'static str {
        backend_name(self.gpu.adapter.get_info().backend)
    }

    pub fn aspect(&self) -> f32 {
        self.config.width as f32 / self.config.height.max(1) as f32
    }

    /// The camera as the editor sees it, in the canvas' CSS pixels.
    pub fn viewport(&self) -> Viewport {
        let uniform = self.camera.uniform(self.aspect());
        Viewport {
            view_proj: Mat4::from_cols_array_2d(&uniform.view_proj),
            eye: self.camera.eye(),
            width: (self.gpu.canvas.client_width() as f32).max(1.0),
            height: (self.gpu.canvas.client_height() as f32).max(1.0),
        }
    }

    /// Canvas CSS coordinates of a pointer event.
    pub fn canvas_point(&self, e: &PointerEvent) -> (f32, f32) {
        let rect = self.gpu.canvas.get_bounding_client_rect();
        ((f64::from(e.client_x()) - rect.left()) as f32, (f64::from(e.client_y()) - rect.top()) as f32)
    }

    /// Client CSS coordinates of a canvas point (what tests dispatch pointer events at).
    pub fn client_point(&self, (x, y): (f32, f32)) -> (f64, f64) {
        let rect = self.gpu.canvas.get_bounding_client_rect();
        (rect.left() + f64::from(x), rect.top() + f64::from(y))
    }

    /// Follows the canvas' size in device pixels; returns whether it changed.
    pub fn resize(&mut self, width: u32, height: u32) -> bool {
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

    /// Orbits, pans or zooms; returns `false` for [`CameraAction::Frame`], which each viewer
    /// does its own way (the editor frames the ghost too, the embed goes back to its
    /// `camera-orbit`).
    pub fn apply(&mut self, action: CameraAction) -> bool {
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
            CameraAction::Frame => return false,
        }
        true
    }

    /// Draws and presents one frame (command encoder `label`).
    pub fn draw(&mut self, label: &str) -> Frame {
        let (frame, suboptimal) = match self.gpu.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(frame) => (frame, false),
            // Still drawable: present it, then reconfigure for the next one.
            wgpu::CurrentSurfaceTexture::Suboptimal(frame) => (frame, true),
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.gpu.surface.configure(&self.gpu.device, &self.config);
                return Frame::Retry;
            }
            // Timeout, occluded, validation (reported by the error handler): skip this frame.
            _ => return Frame::Skipped,
        };
        let view = frame.texture.create_view(&wgpu::TextureViewDescriptor {
            format: Some(self.view_format),
            ..Default::default()
        });
        self.renderer.set_camera(&self.gpu.queue, &self.camera.uniform(self.aspect()));
        let mut encoder =
            self.gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        let t0 = now_ms();
        self.renderer.render(&mut encoder, &view);
        self.gpu.queue.submit([encoder.finish()]);
        self.gpu.queue.present(frame);
        self.frame_ms.add(now_ms() - t0);
        if suboptimal {
            self.gpu.surface.configure(&self.gpu.device, &self.config);
        }
        self.frames += 1;
        if self.first_frame_ms.is_none() && self.renderer.triangle_count() > 0 {
            self.first_frame_ms = Some(now_ms());
        }
        Frame::Drawn
    }
}
