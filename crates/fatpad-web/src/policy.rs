//! wasm-only: what the page agrees to read. The same rules as the command line's resource
//! policy, from the page's side:
//!
//! - **Models come from the page's own origin.** `?model=URL` and `fatpad.loadModel(URL)`
//!   resolve against the page's address and are refused, before any request, when the result
//!   is on another origin (the CSP's `connect-src 'self'` would block the request anyway, but
//!   only with a console error). `data:` URLs have no origin and are refused too.
//! - **A rig is one self-contained `.glb`.** The page fetches nothing a file names: a buffer
//!   with a `uri` (external or data) is not a rig the page reads, so no fetch ever resolves a
//!   URI from a file.
//! - **Files are size-checked before they are read.** A picked or dropped file's `File.size`,
//!   or a response's `Content-Length`, above [`MAX_MODEL_BYTES`] is refused with a message
//!   naming both sizes; the bytes are checked again once read.

/// The largest model the page opens: 64 MiB (67.1 MB). The default face's rig (3311 render
/// vertices, 52 expression units) is 1.1 MB, so this leaves room for faces some 50 times
/// denser; a file beyond it would take the tab's memory several times over once decoded.
pub const MAX_MODEL_BYTES: u64 = 64 << 20;

fn mib(bytes: f64) -> String {
    format!("{:.1} MB", bytes / 1e6)
}

/// Refuses a model of `bytes` bytes above [`MAX_MODEL_BYTES`].
pub fn check_model_size(bytes: f64, label: &str) -> Result<(), String> {
    if bytes > MAX_MODEL_BYTES as f64 {
        return Err(format!(
            "Could not open the model “{label}”: it is {}, larger than the {} this page opens",
            mib(bytes),
            mib(MAX_MODEL_BYTES as f64)
        ));
    }
    Ok(())
}

/// Refuses a model URL that is not on the page's origin.
pub fn check_model_url(url: &str) -> Result<(), String> {
    let location = web_sys::window().ok_or("no window")?.location();
    let page = location.href().map_err(|_| "the page has no address")?;
    let origin = location.origin().map_err(|_| "the page has no origin")?;
    let shown: String = url.chars().take(200).collect();
    let parsed = web_sys::Url::new_with_base(url, &page)
        .map_err(|_| format!("Could not load the model “{shown}”: not a URL"))?;
    if parsed.origin() != origin {
        return Err(format!(
            "Could not load the model “{shown}”: it is on another origin ({}); this page opens models from its own origin ({origin}) only",
            parsed.origin()
        ));
    }
    Ok(())
}
