//! wasm-only: GPU setup and loss. WebGPU first, WebGL2 on a fresh canvas as the fallback;
//! the surface configuration and renderer of a device; what a lost device (WebGPU
//! `device.lost`, WebGL `webglcontextlost`) needs to be rebuilt on the same canvas.

use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::HtmlCanvasElement;

use fatpad_render::MeshRenderer;

/// Which backends the page may use, from `?backend=`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BackendChoice {
    /// WebGPU when an adapter comes back, else WebGL2.
    Auto,
    /// WebGPU only (an error if unavailable).
    WebGpu,
    /// WebGL2 only.
    WebGl2,
}

/// The name the page shows and `fatpad.backend()` returns.
pub(crate) fn backend_name(backend: wgpu::Backend) -> &'static str {
    match backend {
        wgpu::Backend::BrowserWebGpu => "WebGPU",
        wgpu::Backend::Gl => "WebGL2",
        _ => "unknown",
    }
}

/// The GPU objects of one backend. The instance and surface must outlive the device.
pub(crate) struct Gpu {
    pub _instance: wgpu::Instance,
    pub surface: wgpu::Surface<'static>,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub canvas: HtmlCanvasElement,
}

/// Creates instance, surface (from the canvas, before the adapter: the GL backend needs it),
/// adapter and device for `backends`.
pub(crate) async fn open_backend(
    canvas: &HtmlCanvasElement,
    backends: wgpu::Backends,
) -> Result<Gpu, String> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends,
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    });
    let surface = instance
        .create_surface(wgpu::SurfaceTarget::Canvas(canvas.clone()))
        .map_err(|e| format!("no drawing surface: {e}"))?;
    let adapter = instance
        .request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            compatible_surface: Some(&surface),
            ..Default::default()
        })
        .await
        .map_err(|e| format!("no adapter: {e}"))?;
    let (device, queue) = adapter
        .request_device(&wgpu::DeviceDescriptor {
            label: Some("fatpad"),
            required_limits: fatpad_render::required_limits(&adapter.limits()),
            ..Default::default()
        })
        .await
        .map_err(|e| format!("no device: {e}"))?;
    Ok(Gpu { _instance: instance, surface, adapter, device, queue, canvas: canvas.clone() })
}

fn navigator_has_gpu() -> bool {
    web_sys::window()
        .and_then(|w| js_sys::Reflect::get(&w.navigator(), &JsValue::from_str("gpu")).ok())
        .is_some_and(|gpu| !gpu.is_undefined() && !gpu.is_null())
}

/// Replaces `canvas` in the document by a fresh copy (same attributes): a canvas that once gave
/// out a `webgpu` context can never give a `webgl2` one.
fn fresh_canvas(canvas: &HtmlCanvasElement) -> Result<HtmlCanvasElement, String> {
    let document = canvas.owner_document().ok_or("the canvas is not in a document")?;
    let fresh: HtmlCanvasElement = document
        .create_element("canvas")
        .map_err(|_| "cannot create a canvas")?
        .dyn_into()
        .map_err(|_| "cannot create a canvas")?;
    for name in canvas.get_attribute_names().iter().filter_map(|n| n.as_string()) {
        if let Some(value) = canvas.get_attribute(&name) {
            fresh.set_attribute(&name, &value).map_err(|_| "cannot copy canvas attributes")?;
        }
    }
    canvas.replace_with_with_node_1(&fresh).map_err(|_| "cannot replace the canvas")?;
    Ok(fresh)
}

/// WebGPU first (unless the page asks otherwise), WebGL2 on a fresh canvas when no WebGPU
/// adapter or device comes back. wgpu picks WebGPU alone whenever `navigator.gpu` exists, so
/// the fallback needs its own GL-only instance.
pub(crate) async fn open_gpu(canvas: HtmlCanvasElement, choice: BackendChoice) -> Result<Gpu, String> {
    let mut canvas = canvas;
    let mut webgpu_error = String::from("not offered by this browser");
    if choice != BackendChoice::WebGl2 && navigator_has_gpu() {
        match open_backend(&canvas, wgpu::Backends::BROWSER_WEBGPU).await {
            Ok(gpu) => return Ok(gpu),
            Err(e) => {
                webgpu_error = e;
                canvas = fresh_canvas(&canvas)?;
            }
        }
    }
    if choice == BackendChoice::WebGpu {
        return Err(format!("WebGPU is unavailable ({webgpu_error})"));
    }
    open_backend(&canvas, wgpu::Backends::GL).await.map_err(|gl| {
        if choice == BackendChoice::WebGl2 {
            format!("WebGL2 is unavailable ({gl})")
        } else {
            format!("this browser offers neither WebGPU ({webgpu_error}) nor WebGL2 ({gl})")
        }
    })
}

/// What draws on a device: the surface configuration, the view format and the renderer.
pub(crate) struct Drawing {
    pub config: wgpu::SurfaceConfiguration,
    /// The format of the surface views the renderer draws into.
    pub view_format: wgpu::TextureFormat,
    pub renderer: MeshRenderer,
}

/// Configures `gpu`'s surface at the canvas' size and builds a renderer on its device (on
/// opening, and again on the new device after a loss).
pub(crate) fn configure(gpu: &Gpu) -> Result<Drawing, String> {
    let (width, height) = physical_size(&gpu.canvas, gpu.device.limits().max_texture_dimension_2d);
    let config = gpu
        .surface
        .get_default_config(&gpu.adapter, width, height)
        .ok_or("the canvas surface is not supported by this adapter")?;
    // WebGL2's default format is sRGB; the WebGPU canvas' is not, and the renderer then
    // encodes sRGB in the shader (an sRGB view of the canvas lost the encoding on MSAA
    // resolve in SwiftShader).
    let view_format = config.format;
    gpu.canvas.set_width(width);
    gpu.canvas.set_height(height);
    gpu.surface.configure(&gpu.device, &config);
    let samples = fatpad_render::pick_sample_count(&gpu.adapter, view_format);
    let mut renderer = MeshRenderer::new(&gpu.device, view_format, samples);
    renderer.resize(&gpu.device, width, height);
    Ok(Drawing { config, view_format, renderer })
}

/// The canvas' size in device pixels, from its CSS size and `devicePixelRatio`.
pub(crate) fn physical_size(canvas: &HtmlCanvasElement, max: u32) -> (u32, u32) {
    let dpr = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio());
    let w = (f64::from(canvas.client_width()) * dpr).round() as u32;
    let h = (f64::from(canvas.client_height()) * dpr).round() as u32;
    (w.clamp(1, max), h.clamp(1, max))
}

/// Whether the canvas' WebGL2 context is lost (a `webglcontextlost` event may still be on its
/// way): no GL call may be made then. `false` for a WebGPU canvas.
pub(crate) fn webgl_context_lost(canvas: &HtmlCanvasElement) -> bool {
    // `getContext("webgl2")` on a canvas that has one returns it; on a WebGPU canvas, null.
    let Ok(Some(context)) = canvas.get_context("webgl2") else { return false };
    context.dyn_into::<web_sys::WebGl2RenderingContext>().is_ok_and(|gl| gl.is_context_lost())
}

/// The backends to reopen after a loss: the one that was in use, on the same canvas.
pub(crate) fn backends_of(backend: wgpu::Backend) -> wgpu::Backends {
    match backend {
        wgpu::Backend::BrowserWebGpu => wgpu::Backends::BROWSER_WEBGPU,
        _ => wgpu::Backends::GL,
    }
}

/// Calls `lost(message)` once when `device` is lost (WebGPU's `device.lost`: a driver reset, a
/// tab that held the GPU too long, `device.destroy()`). The callback must be `Send`, so it only
/// carries numbers; `lost` looks the viewer up by them.
pub(crate) fn on_device_lost(
    device: &wgpu::Device,
    handle: u32,
    generation: u32,
    lost: fn(u32, u32, String),
) {
    device.set_device_lost_callback(move |reason, message| {
        let why = match reason {
            wgpu::DeviceLostReason::Destroyed => format!("destroyed{}", suffix(&message)),
            _ => format!("lost{}", suffix(&message)),
        };
        lost(handle, generation, why);
    });
}

fn suffix(message: &str) -> String {
    if message.is_empty() {
        String::new()
    } else {
        format!(": {message}")
    }
}
