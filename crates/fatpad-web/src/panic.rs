//! wasm-only: the panic hook shared by the page (`WebHandle`) and the worker (`Compute`). A
//! panic is logged to the console and its first message kept, so that the instance can say it
//! is dead instead of failing obscurely on the next call.

use std::cell::RefCell;

thread_local! {
    /// The first panic message, once this instance has panicked.
    static PANIC_MESSAGE: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Installs the hook once per instance; `then` runs after the message is kept (the page shows
/// it; the worker has nowhere to show it).
pub(crate) fn install(then: fn(&str)) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        std::panic::set_hook(Box::new(move |info| {
            console_error_panic_hook::hook(info);
            let message = info.to_string();
            PANIC_MESSAGE.with(|p| {
                if let Ok(mut p) = p.try_borrow_mut() {
                    p.get_or_insert(message.clone());
                }
            });
            then(&message);
        }));
    });
}

/// Whether this instance has panicked (a message being written counts as yes).
pub(crate) fn has_panicked() -> bool {
    PANIC_MESSAGE.with(|p| p.try_borrow().map(|p| p.is_some()).unwrap_or(true))
}

/// The first panic message, if any.
pub(crate) fn message() -> Option<String> {
    PANIC_MESSAGE.with(|p| p.try_borrow().ok().and_then(|p| p.clone()))
}
