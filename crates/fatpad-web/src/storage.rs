//! The pose's autosave in `localStorage`: when to write (debounced), and what to do with an
//! autosave that cannot be used (set aside under another key, with a message, never dropped
//! silently and never a crash). The policy is plain Rust, tested natively; the storage calls
//! are wasm-only.

/// localStorage key prefix of the autosaved pose; the model's URL or `file:NAME` follows.
pub const AUTOSAVE_PREFIX: &str = "fatpad.pose:";

/// Where an unusable autosave is moved: this prefix, then the autosave's own key.
pub const SET_ASIDE_PREFIX: &str = "fatpad.pose-set-aside:";

/// During a gesture the pose is written at most this often, ms (and once when it ends).
pub const AUTOSAVE_INTERVAL_MS: f64 = 500.0;

/// When to write the autosave: at once for an edit outside a gesture (undo, import, the end of
/// a drag), at most every [`AUTOSAVE_INTERVAL_MS`] while handles are held.
#[derive(Clone, Copy, Debug, Default)]
pub struct Debounce {
    last_write_ms: Option<f64>,
    dirty: bool,
}

impl Debounce {
    /// The pose changed at `now_ms`; `in_gesture` while a handle is held. Returns whether to
    /// write it now.
    pub fn changed(&mut self, now_ms: f64, in_gesture: bool) -> bool {
        self.dirty = true;
        let due = self.last_write_ms.is_none_or(|t| now_ms - t >= AUTOSAVE_INTERVAL_MS || now_ms < t);
        if !in_gesture || due {
            self.dirty = false;
            self.last_write_ms = Some(now_ms);
            return true;
        }
        false
    }

    /// Whether a change is not written yet.
    pub fn dirty(&self) -> bool {
        self.dirty
    }
}

/// The message shown when the autosave under `key` could not be used because of `why` and was
/// moved to `aside`.
pub fn set_aside_message(key: &str, why: &str, aside: &str) -> String {
    let model = key.strip_prefix(AUTOSAVE_PREFIX).unwrap_or(key);
    let why: String = why.chars().take(200).collect();
    format!(
        "The pose saved for “{model}” could not be used ({why}); the face opens at rest. \
         The saved text was kept in localStorage under “{aside}”."
    )
}

#[cfg(target_arch = "wasm32")]
mod web {
    use super::{set_aside_message, SET_ASIDE_PREFIX};

    fn storage() -> Option<web_sys::Storage> {
        web_sys::window()?.local_storage().ok()?
    }

    /// The text autosaved under `key`, if any (no storage, or storage refused: none).
    pub fn read(key: &str) -> Option<String> {
        storage()?.get_item(key).ok().flatten()
    }

    /// Writes `text` under `key`; a full or refused storage is not an error worth a message
    /// (the pose on screen is intact), so it only returns whether it was written.
    pub fn write(key: &str, text: &str) -> bool {
        storage().is_some_and(|s| s.set_item(key, text).is_ok())
    }

    /// Moves the unusable autosave under `key` to the set-aside key and returns the message
    /// for the page.
    pub fn set_aside(key: &str, text: &str, why: &str) -> String {
        let aside = format!("{SET_ASIDE_PREFIX}{key}");
        let kept = storage().is_some_and(|s| s.set_item(&aside, text).is_ok());
        if let Some(s) = storage() {
            let _ = s.remove_item(key);
        }
        if kept {
            set_aside_message(key, why, &aside)
        } else {
            set_aside_message(key, why, "(nowhere: the storage is full)")
        }
    }
}

#[cfg(target_arch = "wasm32")]
pub use web::{read, set_aside, write};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edits_write_at_once_and_a_drag_at_most_every_half_second_then_at_its_end() {
        let mut d = Debounce::default();
        assert!(d.changed(0.0, false), "an edit writes");
        let writes: Vec<f64> =
            (1..=60).map(|i| f64::from(i) * 16.0).filter(|&t| d.changed(t, true)).collect();
        assert_eq!(writes, vec![512.0], "one write in a second of 60 Hz drag after the edit at 0");
        assert!(d.dirty());
        assert!(d.changed(970.0, false), "the end of the gesture writes");
        assert!(!d.dirty());
        // A clock that goes back (another page's performance.now origin) does not stall it.
        assert!(d.changed(10.0, true));
    }

    #[test]
    fn the_message_names_the_model_the_reason_and_where_the_text_went() {
        let m = set_aside_message(
            "fatpad.pose:public/rig.glb",
            "expected value at line 1",
            "fatpad.pose-set-aside:x",
        );
        assert!(
            m.contains("“public/rig.glb”")
                && m.contains("expected value")
                && m.contains("fatpad.pose-set-aside:x")
        );
        assert!(set_aside_message("k", &"é".repeat(10_000), "a").chars().count() < 400);
    }
}
