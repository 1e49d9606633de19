//! wasm-only: the editor's DOM events: pointers (grab, drag and release handles; orbit, pan
//! and zoom the camera; two- and three-finger taps), the wheel, the canvas' size, the WebGL
//! context's loss and return, and the page being hidden (the autosave is flushed).

use std::rc::Rc;

use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::{HtmlCanvasElement, PointerEvent};

use super::app::App;
use super::dom::{attach_pointer, marker_positions, Grip, Listeners, PointerInput, SizeObserver};
use super::runner::Shared;
use super::stage::now_ms;
use crate::input::CameraAction;
use crate::tablet::FingerTap;
use crate::view::{pick_handle, HANDLE_HIT_RADIUS_PX};

impl App {
    /// A primary press on a handle takes hold of it; returns whether it did.
    fn grab(&mut self, e: &PointerEvent) -> bool {
        let at = self.stage.canvas_point(e);
        let viewport = self.stage.viewport();
        let Some(face) = &mut self.face else { return false };
        if self.grip.grab(face, &viewport, e, at).is_none() {
            return false;
        }
        self.held_changed();
        true
    }

    /// A mouse or pen hovering over a handle shows a grab cursor.
    fn hover(&self, e: &PointerEvent) {
        let Some(face) = self.face.as_ref().filter(|_| e.pointer_type() != "touch") else { return };
        let (x, y) = self.stage.canvas_point(e);
        let markers = marker_positions(face, &self.stage.viewport());
        let cursor = if !self.grip.is_empty() {
            "grabbing"
        } else if pick_handle(&markers, x, y, HANDLE_HIT_RADIUS_PX).is_some() {
            "grab"
        } else {
            ""
        };
        let _ = self.stage.gpu.canvas.style().set_property("cursor", cursor);
    }

    /// Moves the handle held by this pointer, if any; returns whether one is held.
    fn drag(&mut self, e: &PointerEvent) -> bool {
        let Some(held) = self.grip.held_by(e.pointer_id()) else { return false };
        // A finger that may still be part of a two- or three-finger tap holds the handle
        // without moving it, so the tap leaves the pose as it was before it undoes.
        if held.touch && self.taps.still(e.pointer_id(), e.time_stamp()) {
            return true;
        }
        let (at, viewport) = (self.stage.canvas_point(e), self.stage.viewport());
        let Some(face) = &mut self.face else { return true };
        if Grip::drag(face, &viewport, held, at) {
            self.pose_changed();
        }
        true
    }

    /// Lets go of the handle held by this pointer, if any; returns whether one was held.
    fn release(&mut self, pointer: i32) -> bool {
        let Some(held) = self.grip.release(pointer) else { return false };
        if let Some(face) = &mut self.face {
            if face.doc.end_drag(held.handle) {
                self.changes.push("history");
            }
        }
        self.held_changed();
        // The gesture's end: the autosave writes now.
        self.pose_changed();
        true
    }

    /// A two-finger tap undoes, a three-finger tap redoes.
    fn finger_tap(&mut self, tap: FingerTap) -> bool {
        match tap {
            FingerTap::Undo => self.edit(fatpad_editor::Document::undo),
            FingerTap::Redo => self.edit(fatpad_editor::Document::redo),
        }
        .is_some()
    }

    /// Moves the camera; returns whether there was anything to do.
    fn camera(&mut self, actions: impl IntoIterator<Item = CameraAction>) -> bool {
        let mut any = false;
        for action in actions {
            if !self.stage.apply(action) {
                self.frame_with_ghost();
            }
            any = true;
        }
        any
    }
}

impl PointerInput for Shared {
    fn listeners(&self) -> &Listeners {
        &self.listeners
    }

    fn pointer_down(self: &Rc<Self>, e: &PointerEvent) {
        self.with_app(|app| {
            if e.pointer_type() == "touch" {
                app.taps.down(e.pointer_id(), e.client_x() as f32, e.client_y() as f32, e.time_stamp());
            }
            if app.grab(e) {
                return true;
            }
            let (x, y) = (e.client_x() as f32, e.client_y() as f32);
            app.gestures.down(e.pointer_id(), x, y, e.button(), e.shift_key(), e.time_stamp());
            false
        });
    }

    fn pointer_move(self: &Rc<Self>, e: &PointerEvent) {
        self.with_app(|app| {
            if e.pointer_type() == "touch" {
                app.taps.moved(e.pointer_id(), e.client_x() as f32, e.client_y() as f32);
            }
            if app.drag(e) {
                return true;
            }
            if app.gestures.active() == 0 {
                app.hover(e);
            }
            let actions = app.gestures.moved(e.pointer_id(), e.client_x() as f32, e.client_y() as f32);
            app.camera(actions)
        });
    }

    fn pointer_up(self: &Rc<Self>, e: &PointerEvent, cancelled: bool) {
        self.with_app(|app| {
            let tap = (e.pointer_type() == "touch")
                .then(|| app.taps.up(e.pointer_id(), e.time_stamp(), cancelled))
                .flatten();
            if app.release(e.pointer_id()) {
                return tap.is_none_or(|tap| app.finger_tap(tap));
            }
            let (x, y) = (e.client_x() as f32, e.client_y() as f32);
            if let Some(tap) = tap {
                app.gestures.up(e.pointer_id(), x, y, e.time_stamp(), true);
                return app.finger_tap(tap);
            }
            let action = app.gestures.up(e.pointer_id(), x, y, e.time_stamp(), cancelled);
            app.camera(action)
        });
    }

    fn wheel(self: &Rc<Self>, pixels: f32) {
        self.with_app(|app| {
            let action = app.gestures.wheel(pixels);
            app.camera([action])
        });
    }
}

impl Shared {
    /// Listens to the canvas (pointers, wheel, size, WebGL context) and the page (hidden).
    pub fn attach_input(self: &Rc<Self>, canvas: &HtmlCanvasElement) -> Result<(), JsValue> {
        attach_pointer(self, canvas)?;
        let target: &web_sys::EventTarget = canvas.as_ref();
        // A lost WebGL context: stop drawing, and say we want it back (without preventDefault
        // the browser never restores it); rebuild on its return.
        self.listeners.listen(self, target, "webglcontextlost", false, |shared, e| {
            if let Ok(e) = e.dyn_into::<web_sys::Event>() {
                e.prevent_default();
            }
            let shared = Rc::clone(shared);
            wasm_bindgen_futures::spawn_local(async move {
                shared.gpu_lost(None, "lost (webglcontextlost)".to_owned()).await;
            });
        })?;
        self.listeners.listen(self, target, "webglcontextrestored", false, |shared, _| {
            let shared = Rc::clone(shared);
            wasm_bindgen_futures::spawn_local(async move { shared.restore_gpu().await });
        })?;
        // A tab closed or hidden in the middle of a drag keeps the pose of its last move.
        if let Some(window) = web_sys::window() {
            self.listeners.listen(self, window.as_ref(), "pagehide", true, |shared, _| {
                shared.with_app(|app| {
                    if let Some(face) = &app.face {
                        app.autosave.flush(face, now_ms());
                    }
                    false
                });
            })?;
        }
        let observer = SizeObserver::watch(self, canvas, |shared, (width, height)| {
            shared.with_app(|app| app.resize(width, height));
        })?;
        *self.resize_observer.borrow_mut() = Some(observer);
        Ok(())
    }
}
