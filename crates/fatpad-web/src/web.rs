//! wasm-only: wgpu on a canvas (WebGPU first, WebGL2 fallback), events, the `WebHandle` API.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;

use fatpad_render::{Bounds, MeshRenderer, OrbitCamera};
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::{HtmlCanvasElement, HtmlElement, PointerEvent, WheelEvent};

use crate::input::{CameraAction, Gestures};
use crate::model::{load_glb, MeshData};

/// The model loaded when the page has no `?model=` parameter, relative to the page (Trunk
/// copies the repository's `public/` to `dist/public/`).
const DEFAULT_MODEL: &str = "public/face.glb";

thread_local! {
    /// The page element that shows errors; set by `WebHandle::start`, read by the panic hook.
    static ERROR_LINE: RefCell<Option<HtmlElement>> = const { RefCell::new(None) };
    /// The first panic message, once the program has panicked.
    static PANIC_MESSAGE: RefCell<Option<String>> = const { RefCell::new(None) };
}

fn has_panicked() -> bool {
    PANIC_MESSAGE.with(|p| p.try_borrow().map(|p| p.is_some()).unwrap_or(true))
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
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        std::panic::set_hook(Box::new(|info| {
            console_error_panic_hook::hook(info);
            let message = info.to_string();
            PANIC_MESSAGE.with(|p| {
                if let Ok(mut p) = p.try_borrow_mut() {
                    p.get_or_insert(message.clone());
                }
            });
            show_error(&format!(
                "fatpad stopped because of an internal error. Reload the page to retry. ({message})"
            ));
        }));
    });
}

/// Which backends the page may use, from `?backend=`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BackendChoice {
    /// WebGPU when an adapter comes back, else WebGL2.
    Auto,
    /// WebGPU only (an error if unavailable).
    WebGpu,
    /// WebGL2 only.
    WebGl2,
}

/// The name the page shows and `fatpad.backend()` returns.
fn backend_name(backend: wgpu::Backend) -> &'static str {
    match backend {
        wgpu::Backend::BrowserWebGpu => "WebGPU",
        wgpu::Backend::Gl => "WebGL2",
        _ => "unknown",
    }
}

/// The GPU objects of one backend. The instance and surface must outlive the device.
struct Gpu {
    _instance: wgpu::Instance,
    surface: wgpu::Surface<'static>,
    adapter: wgpu::Adapter,
    device: wgpu::Device,
    queue: wgpu::Queue,
    canvas: HtmlCanvasElement,
}

/// Creates instance, surface (from the canvas, before the adapter: the GL backend needs it),
/// adapter and device for `backends`.
async fn open_backend(canvas: &HtmlCanvasElement, backends: wgpu::Backends) -> Result<Gpu, String> {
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
async fn open_gpu(canvas: HtmlCanvasElement, choice: BackendChoice) -> Result<Gpu, String> {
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
}

impl App {
    fn new(gpu: Gpu) -> Result<Self, String> {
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
        gpu.device.on_uncaptured_error(Arc::new(|error| {
            let message = format!("GPU error: {error}");
            web_sys::console::error_1(&JsValue::from_str(&message));
            show_error(&message);
        }));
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
        })
    }

    fn backend(&self) -> &'static str {
        backend_name(self.gpu.adapter.get_info().backend)
    }

    fn aspect(&self) -> f32 {
        self.config.width as f32 / self.config.height.max(1) as f32
    }

    fn set_mesh(&mut self, mesh: &MeshData) -> Result<(), String> {
        self.renderer
            .set_mesh(&self.gpu.device, &mesh.positions, &mesh.triangles)
            .map_err(|e| e.to_string())?;
        self.bounds = Bounds::from_positions(&mesh.positions);
        if let Some(bounds) = &self.bounds {
            self.camera = OrbitCamera::framing(bounds, self.aspect());
        }
        Ok(())
    }

    /// Follows the canvas' size in device pixels; returns whether it changed.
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
            CameraAction::Frame => {
                if let Some(bounds) = &self.bounds {
                    self.camera.frame(bounds, self.aspect());
                }
            }
        }
    }

    /// Draws one frame. Returns `true` when the frame must be retried (surface reconfigured).
    fn render(&mut self) -> bool {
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
        self.renderer.render(&mut encoder, &view);
        self.gpu.queue.submit([encoder.finish()]);
        self.gpu.queue.present(frame);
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

/// The canvas' size in device pixels, from its CSS size and `devicePixelRatio`.
fn physical_size(canvas: &HtmlCanvasElement, max: u32) -> (u32, u32) {
    let dpr = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio());
    let w = (f64::from(canvas.client_width()) * dpr).round() as u32;
    let h = (f64::from(canvas.client_height()) * dpr).round() as u32;
    (w.clamp(1, max), h.clamp(1, max))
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
        Self { shared: Rc::new(Shared::default()) }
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
        PANIC_MESSAGE.with(|p| p.try_borrow().ok().and_then(|p| p.clone()))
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
    // Start the download now; it runs while the GPU comes up.
    let model = fetch_bytes_promise(&model_url);
    shared.set_status("Starting the GPU…");
    let gpu = open_gpu(canvas, choice).await?;
    let canvas = gpu.canvas.clone();
    let app = App::new(gpu)?;
    let backend = app.backend().to_owned();
    let samples = app.renderer.sample_count();
    *shared.app.borrow_mut() = Some(app);
    shared.set_status(&format!("{backend} · loading the model…"));
    shared.observe_size(&canvas).map_err(|e| js_error_text(&e))?;
    shared.attach_input(&canvas).map_err(|e| js_error_text(&e))?;
    shared.request_redraw();

    let result: Result<(), String> = async {
        let bytes = model.await?;
        let mesh = load_glb(&bytes).map_err(|e| format!("Could not read the model “{model_url}”: {e}"))?;
        let mut app = shared.app.try_borrow_mut().map_err(|_| "busy")?;
        let app = app.as_mut().ok_or("the viewer was destroyed")?;
        app.set_mesh(&mesh).map_err(|e| format!("Could not show the model “{model_url}”: {e}"))?;
        // Draw now rather than on the next animation frame, so `ready` means "on screen";
        // a reconfigured surface gets a couple of retries.
        for _ in 0..3 {
            if !app.render() {
                break;
            }
        }
        Ok(())
    }
    .await;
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
