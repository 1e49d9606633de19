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
mod mesh_renderer;
mod normals;

pub use camera::{Bounds, CameraUniform, OrbitCamera};
pub use mesh_renderer::{MeshRenderer, RenderError, DEPTH_FORMAT};
pub use normals::{smooth_normals, SmoothNormals};

/// The WGSL source of the lit mesh shader, embedded at compile time.
pub const MESH_WGSL: &str = include_str!("shaders/mesh.wgsl");

/// Every shader of this crate as `(file name, source)`, for validation in tests and tools.
pub const SHADERS: &[(&str, &str)] = &[("mesh.wgsl", MESH_WGSL)];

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
