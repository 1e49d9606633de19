//! wasm-only: the editor's page services: the error line (and the panic hook and GPU error
//! handler that write to it), fetching a model, the page URL's parameters, the change events
//! the page listens to, and the autosave of the pose in `localStorage`.

use std::cell::RefCell;
use std::sync::Arc;

use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::HtmlElement;

use crate::face::OpenFace;
use crate::storage::{self, Debounce, AUTOSAVE_PREFIX};

thread_local! {
    /// The page element that shows errors; set by `WebHandle::start`, read by the panic hook.
    static ERROR_LINE: RefCell<Option<HtmlElement>> = const { RefCell::new(None) };
}

/// Makes `element` the page's error line.
pub(crate) fn set_error_line(element: HtmlElement) {
    ERROR_LINE.with(|line| *line.borrow_mut() = Some(element));
}

fn with_error_line(f: impl FnOnce(&HtmlElement)) {
    ERROR_LINE.with(|line| {
        if let Some(line) = line.try_borrow().ok().as_deref().and_then(Option::as_ref) {
            f(line);
        }
    });
}

/// Shows `message` in the page's error line (as text, never as markup) and unhides it.
pub(crate) fn show_error(message: &str) {
    with_error_line(|line| {
        line.set_text_content(Some(message));
        line.set_hidden(false);
    });
}

/// Hides the page's error line (a later success supersedes an earlier failure).
pub(crate) fn hide_error() {
    with_error_line(|line| line.set_hidden(true));
}

/// Panics show in the page (and the console); the autosave keeps the pose.
pub(crate) fn install_panic_hook() {
    crate::panic::install(|message| {
        show_error(&format!(
            "fatpad stopped because of an internal error. Reload the page to retry. ({message})"
        ))
    });
}

/// Shows the GPU's validation and out-of-memory errors in the page and the console.
pub(crate) fn watch_errors(device: &wgpu::Device) {
    device.on_uncaptured_error(Arc::new(|error| {
        let message = format!("GPU error: {error}");
        web_sys::console::error_1(&JsValue::from_str(&message));
        show_error(&message);
    }));
}

/// Shows an error in the page and turns it into the `JsValue` JavaScript gets (the one place
/// where errors cross to JS).
pub(crate) fn finish<T>(result: Result<T, String>) -> Result<T, JsValue> {
    result.map_err(|message| {
        show_error(&message);
        js_sys::Error::new(&message).into()
    })
}

/// The message of a JavaScript exception.
pub(crate) fn js_error_text(e: &JsValue) -> String {
    e.dyn_ref::<js_sys::Error>().map(|e| String::from(e.message())).unwrap_or_else(|| format!("{e:?}"))
}

/// Fetches `url` and returns its bytes, with an error message naming the URL.
pub(crate) async fn fetch_bytes(url: &str) -> Result<Vec<u8>, String> {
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

/// Starts `fetch_bytes` immediately and returns a future of its result.
pub(crate) fn fetch_bytes_promise(url: &str) -> impl std::future::Future<Output = Result<Vec<u8>, String>> {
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

/// Reads `?name=` from the page URL.
pub(crate) fn query_param(name: &str) -> Option<String> {
    let search = web_sys::window()?.location().search().ok()?;
    web_sys::UrlSearchParams::new_with_str(&search).ok()?.get(name)
}

/// `n` with thousands separators (`12,345`).
pub(crate) fn thousands(n: u32) -> String {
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

/// The DOM event the editor's canvas sends when something the page shows changed; it bubbles
/// to the document. `detail` lists the kinds, each once: `"pose"`, `"history"`, `"figures"`,
/// `"mode"`, `"model"`, `"gpu"`.
pub(crate) const CHANGE_EVENT: &str = "fatpad-change";

/// Dispatches [`CHANGE_EVENT`] on `target` with `kinds` (duplicates dropped, order kept).
pub(crate) fn dispatch_changes(target: &web_sys::EventTarget, kinds: &[&'static str]) {
    let detail = js_sys::Array::new();
    for (i, kind) in kinds.iter().enumerate() {
        if !kinds[..i].contains(kind) {
            detail.push(&JsValue::from_str(kind));
        }
    }
    let init = web_sys::CustomEventInit::new();
    init.set_detail(&detail);
    init.set_bubbles(true);
    match web_sys::CustomEvent::new_with_event_init_dict(CHANGE_EVENT, &init) {
        // A listener's exception is reported by the browser, not here.
        Ok(event) => {
            let _ = target.dispatch_event(&event);
        }
        Err(e) => web_sys::console::error_2(&JsValue::from_str("fatpad change event:"), &e),
    }
}

/// The autosave of the open face's pose: its localStorage key and when to write
/// ([`Debounce`]: at once after an edit or a gesture's end, at most every 0.5 s during one).
#[derive(Debug, Default)]
pub(crate) struct Autosave {
    pub key: String,
    debounce: Debounce,
    /// How many times the pose was written (for `stats()`).
    pub writes: u32,
}

impl Autosave {
    /// The autosave of the face opened as `key` (a URL or `file:NAME`).
    pub fn for_model(key: &str) -> Self {
        Self { key: format!("{AUTOSAVE_PREFIX}{key}"), ..Self::default() }
    }

    /// Restores the pose autosaved for `face`. An autosave that does not read as a pose of this
    /// face (damaged, another face's, another version of the file) is moved aside, not dropped,
    /// and the message saying so is returned; the face then opens at rest.
    pub fn restore(&self, face: &mut OpenFace) -> Option<String> {
        let text = storage::read(&self.key)?;
        let restored = fatpad_editor::pose_from_json(&text, face.doc.rig())
            .map_err(|e| e.to_string())
            .and_then(|pose| face.doc.restore_pose(pose).map_err(|e| e.to_string()));
        restored.err().map(|why| storage::set_aside(&self.key, &text, &why))
    }

    /// The pose changed at `now_ms` (`in_gesture`: handles are held): writes it when due.
    pub fn changed(&mut self, face: &OpenFace, now_ms: f64, in_gesture: bool) {
        if self.debounce.changed(now_ms, in_gesture) {
            self.write(face);
        }
    }

    /// Writes a change not written yet (the page is being hidden in the middle of a gesture).
    pub fn flush(&mut self, face: &OpenFace, now_ms: f64) {
        if self.debounce.dirty() && self.debounce.changed(now_ms, false) {
            self.write(face);
        }
    }

    fn write(&mut self, face: &OpenFace) {
        if !self.key.is_empty() && storage::write(&self.key, &face.doc.pose_json()) {
            self.writes += 1;
        }
    }
}
