//! wasm-only: the running editor: the state its handle, listeners and animation frames share
//! (`Shared`), the start (GPU, first model, share link), opening a model's bytes, telling the
//! page what changed, and the GPU's loss and restoration.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use wasm_bindgen::prelude::*;
use web_sys::{HtmlCanvasElement, HtmlElement};

use super::app::App;
use super::dom::{FrameLoop, Listeners, SizeObserver};
use super::page::{
    dispatch_changes, fetch_bytes_promise, hide_error, js_error_text, query_param, show_error, thousands,
};
use super::stage::now_ms;
use crate::face::OpenFace;
use crate::gpu::{self, backend_name, open_gpu, BackendChoice};
use crate::panic::has_panicked;

/// The model loaded when the page has no `?model=` parameter, relative to the page (Trunk
/// copies the repository's `public/` to `dist/public/`): the default face's baked rig.
const DEFAULT_MODEL: &str = "public/rig.glb";

/// State shared by the handle, the event listeners and the animation-frame callback.
#[derive(Default)]
pub(crate) struct Shared {
    pub app: RefCell<Option<App>>,
    pub status: RefCell<Option<HtmlElement>>,
    pub frames: FrameLoop,
    pub listeners: Listeners,
    pub resize_observer: RefCell<Option<SizeObserver>>,
    /// This viewer's number in [`VIEWERS`] (several may run on one page).
    pub id: Cell<u32>,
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
    /// A new viewer, numbered in [`VIEWERS`].
    pub fn register() -> Rc<Self> {
        let shared = Rc::new(Self::default());
        VIEWERS.with(|v| {
            let mut v = v.borrow_mut();
            v.retain(|(_, w)| w.strong_count() > 0);
            let id = v.iter().map(|(i, _)| i + 1).max().unwrap_or(1);
            shared.id.set(id);
            v.push((id, Rc::downgrade(&shared)));
        });
        shared
    }

    /// Schedules one redraw on the next animation frame (coalescing repeated requests).
    pub fn request_redraw(self: &Rc<Self>) {
        self.frames.request(self, Self::draw);
    }

    fn draw(self: &Rc<Self>) {
        self.frames.fired();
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

    /// Runs `f` on the app (from an event); redraws when it returns true, then tells the page
    /// what changed.
    pub fn with_app(self: &Rc<Self>, f: impl FnOnce(&mut App) -> bool) {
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

    /// Tells the page what changed (a `fatpad-change` event on the canvas, `detail` the
    /// kinds), once the app is no longer borrowed (a listener may call back into the handle).
    pub fn flush_changes(&self) {
        let (changes, canvas) = match self.app.try_borrow_mut() {
            Ok(mut app) => match app.as_mut() {
                Some(a) => (std::mem::take(&mut a.changes), a.stage.gpu.canvas.clone()),
                None => return,
            },
            Err(_) => return,
        };
        if !changes.is_empty() {
            dispatch_changes(canvas.as_ref(), &changes);
        }
    }

    /// Watches the device in use for loss (WebGPU `device.lost`).
    fn watch_device(&self) {
        if let Ok(app) = self.app.try_borrow() {
            if let Some(app) = app.as_ref() {
                gpu::on_device_lost(&app.stage.gpu.device, self.id.get(), app.health.generation, device_lost);
            }
        }
    }

    /// The GPU was lost (`generation`: the WebGPU device it was reported for; `None` for the
    /// WebGL context of the canvas). Stops every GPU call, says so in the status line, and
    /// rebuilds: at once on WebGPU, on `webglcontextrestored` on WebGL.
    pub async fn gpu_lost(self: Rc<Self>, generation: Option<u32>, why: String) {
        let backend = {
            let Ok(mut app) = self.app.try_borrow_mut() else { return };
            let Some(app) = app.as_mut() else { return };
            if app.health.lost || generation.is_some_and(|g| g != app.health.generation) {
                return;
            }
            app.health.lost = true;
            app.changes.push("gpu");
            app.stage.gpu.adapter.get_info().backend
        };
        self.flush_changes();
        let name = backend_name(backend);
        self.set_status(&format!("{name}: the GPU was {why}; restoring the view…"));
        if backend != wgpu::Backend::Gl {
            self.restore_gpu().await;
        }
    }

    /// Opens a new device of the lost backend on the same canvas and hands it to the app.
    pub async fn restore_gpu(self: &Rc<Self>) {
        let (backend, canvas) = {
            let Ok(app) = self.app.try_borrow() else { return };
            let Some(app) = app.as_ref().filter(|a| a.health.lost) else { return };
            (app.stage.gpu.adapter.get_info().backend, app.stage.gpu.canvas.clone())
        };
        let name = backend_name(backend);
        let replaced = match gpu::open_backend(&canvas, gpu::backends_of(backend)).await {
            Ok(gpu) => match self.app.try_borrow_mut() {
                Ok(mut app) => match app.as_mut() {
                    Some(app) => app
                        .replace_gpu(gpu)
                        .map(|()| (app.health.restores, app.stage.renderer.triangle_count())),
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

    pub fn set_status(&self, text: &str) {
        if let Some(status) = self.status.borrow().as_ref() {
            status.set_text_content(Some(text));
        }
    }

    /// Removes every listener and releases the GPU.
    pub fn destroy(&self) {
        self.listeners.remove_all();
        if let Some(size) = self.resize_observer.borrow_mut().take() {
            size.disconnect();
        }
        self.frames.stop();
        self.app.borrow_mut().take();
    }
}

/// Starts the editor on `canvas`: the GPU (`?backend=`), the model (`?model=`, fetched while
/// the GPU comes up), the listeners, a share link's pose. Resolves with the backend's name.
pub(crate) async fn run(shared: &Rc<Shared>, canvas: HtmlCanvasElement) -> Result<String, String> {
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
    let backend = app.stage.backend().to_owned();
    let samples = app.stage.renderer.sample_count();
    *shared.app.borrow_mut() = Some(app);
    shared.watch_device();
    shared.set_status(&format!("{backend} · loading the model…"));
    shared.attach_input(&canvas).map_err(|e| js_error_text(&e))?;
    shared.request_redraw();

    let result: Result<(), String> = async {
        let bytes = model.await?;
        open_bytes(shared, bytes, &model_url, &model_url)
    }
    .await;
    // A share link's pose (`#p1=…`) goes on top of the autosaved one, as one undo step.
    let result = result.and_then(|()| open_share_link(shared));
    shared.flush_changes();
    match result {
        Ok(()) => {
            let triangles = shared.app.borrow().as_ref().map_or(0, |a| a.stage.renderer.triangle_count());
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
pub(crate) fn open_bytes(shared: &Rc<Shared>, bytes: Vec<u8>, label: &str, key: &str) -> Result<(), String> {
    crate::policy::check_model_size(bytes.len() as f64, label)?;
    let t0 = now_ms();
    let face = OpenFace::from_glb(&bytes).map_err(|e| {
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
    app.model_bytes = Rc::new(bytes);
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
