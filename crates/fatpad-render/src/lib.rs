//! wgpu pipelines and WGSL shaders of fatpad.
//!
//! Conventions, shared with `fatpad-core`: +Y up, metres, counter-clockwise front faces,
//! right-handed world, radians. Clip-space depth is wgpu's `0..1`.
//!
//! This crate knows wgpu and nothing else of the platform: no web-sys, no window, no editor
//! state. The caller owns the device, the surface and the camera; the renderer owns GPU buffers,
//! pipelines and the offscreen targets (depth, MSAA) that depend on the surface size. Shaders live
//! in `src/shaders/*.wgsl`, each validated by naga in `tests/shaders.rs`.

mod camera;
mod colors;
mod mesh_renderer;
mod normals;

pub use camera::{Bounds, CameraUniform, OrbitCamera};
pub use colors::{heat_color, pad_palette};
pub use mesh_renderer::{MeshRenderer, PropUpload, RenderError, DEPTH_FORMAT};
pub use normals::{smooth_normals, SmoothNormals};

/// Prepends `shaders/common.wgsl` (camera uniform, output encoding) to a shader file of the
/// crate: WGSL has no include.
macro_rules! shader {
    ($file:literal) => {
        concat!(include_str!("shaders/common.wgsl"), include_str!(concat!("shaders/", $file)))
    };
}

/// The WGSL source of the lit mesh shader, embedded at compile time.
pub const MESH_WGSL: &str = shader!("mesh.wgsl");

/// The WGSL source of the ghost (a reference expression drawn as a solid model beside the
/// face), embedded at compile time.
pub const GHOST_WGSL: &str = shader!("ghost.wgsl");

/// The WGSL source of the unlit cage wireframe, embedded at compile time.
pub const LINES_WGSL: &str = shader!("lines.wgsl");

/// Every shader of this crate as `(file name, full source)`, for validation in tests and tools.
/// `common.wgsl` is a prelude of each, not a shader of its own.
pub const SHADERS: &[(&str, &str)] =
    &[("mesh.wgsl", MESH_WGSL), ("ghost.wgsl", GHOST_WGSL), ("lines.wgsl", LINES_WGSL)];

/// Device limits the renderer needs: the WebGL2 downlevel set, so one build runs on both
/// browser backends. Use it as `required_limits`, clamped to the adapter with
/// [`wgpu::Limits::using_resolution`] when the adapter reports larger texture sizes.
pub fn required_limits(adapter_limits: &wgpu::Limits) -> wgpu::Limits {
    wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter_limits.clone())
}

/// The largest MSAA sample count (4 or 1) that both the colour and the depth format support on
/// this adapter. WebGPU guarantees 4 for renderable formats; WebGL2 usually offers it too.
pub fn pick_sample_count(adapter: &wgpu::Adapter, color_format: wgpu::TextureFormat) -> u32 {
    let color = adapter.get_texture_format_features(color_format).flags;
    let depth = adapter.get_texture_format_features(DEPTH_FORMAT).flags;
    if color.sample_count_supported(4) && depth.sample_count_supported(4) {
        4
    } else {
        1
    }
}
