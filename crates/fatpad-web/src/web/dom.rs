//! wasm-only: the DOM plumbing shared by the editor and the embed: registered listeners (so
//! `destroy` removes them), the animation-frame loop, the canvas' size observer, the pointer
//! and wheel wiring of a canvas, the handle markers and the hold of a handle by a pointer.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use glam::Vec3;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::{HtmlCanvasElement, HtmlElement, PointerEvent, WheelEvent};

use crate::face::OpenFace;
use crate::gpu::physical_size;
use crate::view::{marker_sizes, pick_handle, Viewport, HANDLE_HIT_RADIUS_PX};

/// A plain JavaScript object of `pairs` (figures, handle lists).
pub(crate) fn js_object(pairs: &[(&str, JsValue)]) -> js_sys::Object {
    let object = js_sys::Object::new();
    for (key, value) in pairs {
        let _ = js_sys::Reflect::set(&object, &JsValue::from_str(key), value);
    }
    object
}

/// A registered DOM listener.
struct Listener {
    target: web_sys::EventTarget,
    event: &'static str,
    closure: Closure<dyn FnMut(JsValue)>,
}

/// The listeners a viewer registered, removed together by [`Listeners::remove_all`].
#[derive(Default)]
pub(crate) struct Listeners(RefCell<Vec<Listener>>);

impl Listeners {
    /// Calls `handler(owner, event)` on each `event` at `target` while `owner` lives.
    pub fn listen<S: 'static>(
        &self,
        owner: &Rc<S>,
        target: &web_sys::EventTarget,
        event: &'static str,
        passive: bool,
        mut handler: impl FnMut(&Rc<S>, JsValue) + 'static,
    ) -> Result<(), JsValue> {
        let weak = Rc::downgrade(owner);
        let closure = Closure::<dyn FnMut(JsValue)>::new(move |e: JsValue| {
            if let Some(owner) = weak.upgrade() {
                handler(&owner, e);
            }
        });
        let options = web_sys::AddEventListenerOptions::new();
        options.set_passive(passive);
        target.add_event_listener_with_callback_and_add_event_listener_options(
            event,
            closure.as_ref().unchecked_ref(),
            &options,
        )?;
        self.0.borrow_mut().push(Listener { target: target.clone(), event, closure });
        Ok(())
    }

    pub fn remove_all(&self) {
        for l in self.0.borrow_mut().drain(..) {
            let _ = l.target.remove_event_listener_with_callback(l.event, l.closure.as_ref().unchecked_ref());
        }
    }
}

/// One redraw on the next animation frame, however often it is asked for.
#[derive(Default)]
pub(crate) struct FrameLoop {
    requested: Cell<bool>,
    /// The pending `requestAnimationFrame` id, cancelled by [`FrameLoop::stop`] (a frame must
    /// never call the closure after the viewer dropped it).
    id: Cell<Option<i32>>,
    stopped: Cell<bool>,
    callback: RefCell<Option<Closure<dyn FnMut()>>>,
}

impl FrameLoop {
    /// Schedules `draw(owner)` on the next animation frame unless one is pending.
    pub fn request<S: 'static>(&self, owner: &Rc<S>, draw: fn(&Rc<S>)) {
        if crate::panic::has_panicked() || self.requested.get() || self.stopped.get() {
            return;
        }
        let Some(window) = web_sys::window() else { return };
        if self.callback.borrow().is_none() {
            let weak = Rc::downgrade(owner);
            *self.callback.borrow_mut() = Some(Closure::new(move || {
                if let Some(owner) = weak.upgrade() {
                    draw(&owner);
                }
            }));
        }
        if let Some(callback) = self.callback.borrow().as_ref() {
            if let Ok(id) = window.request_animation_frame(callback.as_ref().unchecked_ref()) {
                self.requested.set(true);
                self.id.set(Some(id));
            }
        }
    }

    /// The frame asked for has come (call first thing in `draw`).
    pub fn fired(&self) {
        self.requested.set(false);
        self.id.set(None);
    }

    /// Cancels the pending frame and asks for none again.
    pub fn stop(&self) {
        self.stopped.set(true);
        if let (Some(id), Some(window)) = (self.id.take(), web_sys::window()) {
            let _ = window.cancel_animation_frame(id);
        }
        self.requested.set(false);
        self.callback.borrow_mut().take();
    }
}

/// The canvas' `ResizeObserver` and the callback it calls (which must live as long).
pub(crate) struct SizeObserver {
    observer: web_sys::ResizeObserver,
    _callback: Closure<dyn FnMut(js_sys::Array)>,
}

impl SizeObserver {
    /// Calls `resized(owner, (width, height))` with the canvas' size in device pixels whenever
    /// it changes.
    pub fn watch<S: 'static>(
        owner: &Rc<S>,
        canvas: &HtmlCanvasElement,
        resized: fn(&Rc<S>, (u32, u32)),
    ) -> Result<Self, JsValue> {
        let weak = Rc::downgrade(owner);
        let canvas_for_size = canvas.clone();
        let callback = Closure::<dyn FnMut(js_sys::Array)>::new(move |entries: js_sys::Array| {
            let Some(owner) = weak.upgrade() else { return };
            let entry: Option<web_sys::ResizeObserverEntry> = entries.get(0).dyn_into().ok();
            let size = entry.map(|entry| device_size(&entry));
            resized(&owner, size.unwrap_or_else(|| physical_size(&canvas_for_size, u32::MAX)));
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
        Ok(Self { observer, _callback: callback })
    }

    pub fn disconnect(&self) {
        self.observer.disconnect();
    }
}

/// The observed size in device pixels: exact where the browser reports them, so the image stays
/// sharp at fractional zoom. Emulated device scale factors (DevTools, Playwright) report CSS
/// pixels there, so it is trusted only when it agrees with CSS × `devicePixelRatio`.
fn device_size(entry: &web_sys::ResizeObserverEntry) -> (u32, u32) {
    let dpr = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio());
    let rect = entry.content_rect();
    let estimate = ((rect.width() * dpr).round() as u32, (rect.height() * dpr).round() as u32);
    let has_device_box =
        js_sys::Reflect::has(entry, &JsValue::from_str("devicePixelContentBoxSize")).unwrap_or(false);
    let device_box: Option<web_sys::ResizeObserverSize> =
        has_device_box.then(|| entry.device_pixel_content_box_size().get(0).dyn_into().ok()).flatten();
    match device_box.map(|b| (b.inline_size().round() as u32, b.block_size().round() as u32)) {
        Some(exact) if exact.0.abs_diff(estimate.0) <= 2 && exact.1.abs_diff(estimate.1) <= 2 => exact,
        _ => estimate,
    }
}

/// What a viewer does with the pointer and wheel events of its canvas.
pub(crate) trait PointerInput: 'static {
    fn listeners(&self) -> &Listeners;
    fn pointer_down(self: &Rc<Self>, e: &PointerEvent);
    fn pointer_move(self: &Rc<Self>, e: &PointerEvent);
    fn pointer_up(self: &Rc<Self>, e: &PointerEvent, cancelled: bool);
    /// A wheel turn of `pixels` (lines and pages converted).
    fn wheel(self: &Rc<Self>, pixels: f32);
}

/// Sends the canvas' pointer and wheel events to `owner`. Presses capture the pointer (a drag
/// that leaves the canvas keeps going and its `pointerup` arrives), the wheel does not scroll
/// the page and right-drag pans without a context menu.
pub(crate) fn attach_pointer<S: PointerInput>(
    owner: &Rc<S>,
    canvas: &HtmlCanvasElement,
) -> Result<(), JsValue> {
    let target: &web_sys::EventTarget = canvas.as_ref();
    let listeners = owner.listeners();
    let canvas_down = canvas.clone();
    listeners.listen(owner, target, "pointerdown", false, move |owner, e| {
        let Ok(e) = e.dyn_into::<PointerEvent>() else { return };
        e.prevent_default();
        let _ = canvas_down.set_pointer_capture(e.pointer_id());
        owner.pointer_down(&e);
    })?;
    listeners.listen(owner, target, "pointermove", true, |owner, e| {
        if let Ok(e) = e.dyn_into::<PointerEvent>() {
            owner.pointer_move(&e);
        }
    })?;
    for (event, cancelled) in [("pointerup", false), ("pointercancel", true)] {
        listeners.listen(owner, target, event, true, move |owner, e| {
            if let Ok(e) = e.dyn_into::<PointerEvent>() {
                owner.pointer_up(&e, cancelled);
            }
        })?;
    }
    listeners.listen(owner, target, "wheel", false, |owner, e| {
        let Ok(e) = e.dyn_into::<WheelEvent>() else { return };
        e.prevent_default();
        let pixels = match e.delta_mode() {
            WheelEvent::DOM_DELTA_LINE => e.delta_y() * 16.0,
            WheelEvent::DOM_DELTA_PAGE => e.delta_y() * 400.0,
            _ => e.delta_y(),
        };
        owner.wheel(pixels as f32);
    })?;
    listeners.listen(owner, target, "contextmenu", false, |_, e| {
        if let Ok(e) = e.dyn_into::<web_sys::Event>() {
            e.prevent_default();
        }
    })
}

/// Every handle's marker position on the canvas (CSS px), `None` when it is hidden (the skin
/// there faces away from the camera and the handle is not held).
pub(crate) fn marker_positions(face: &OpenFace, viewport: &Viewport) -> Vec<Option<(f32, f32)>> {
    (0..face.doc.rig().grab_count())
        .map(|h| {
            let visible = face.handle_faces(h, viewport.eye) || face.doc.is_dragging(h);
            visible.then(|| viewport.project(face.handle_point(h))).flatten()
        })
        .collect()
}

/// One `<div class="handle" data-name=…>` per handle of `face` in `overlay`.
pub(crate) fn create_markers(overlay: &HtmlElement, face: &OpenFace) -> Vec<HtmlElement> {
    let Some(document) = overlay.owner_document() else { return Vec::new() };
    let mut markers = Vec::new();
    let rig = face.doc.rig();
    for k in 0..rig.grab_count() {
        let Ok(marker) = document.create_element("div") else { continue };
        marker.set_class_name(if rig.is_jaw(k) { "handle jaw" } else { "handle" });
        // Names come from the file: attributes and text only, never markup.
        let _ = marker.set_attribute("data-name", rig.grab_name(k));
        if let (Ok(marker), Ok(())) =
            (marker.clone().dyn_into::<HtmlElement>(), overlay.append_child(&marker).map(drop))
        {
            markers.push(marker);
        }
    }
    markers
}

/// Moves the markers over their skin points (`away` when hidden, `held` when dragged).
pub(crate) fn place_markers(markers: &[HtmlElement], face: &OpenFace, viewport: &Viewport) {
    if markers.is_empty() {
        return;
    }
    let at = marker_positions(face, viewport);
    let sizes = marker_sizes(&at);
    for (h, (marker, (at, size))) in markers.iter().zip(at.iter().zip(sizes)).enumerate() {
        let size = if face.doc.is_dragging(h) { 1.0 } else { size };
        let classes = marker.class_list();
        let _ = classes.toggle_with_force("away", at.is_none());
        let _ = classes.toggle_with_force("held", face.doc.is_dragging(h));
        if let Some((x, y)) = at {
            // Rings shrink where handles crowd (a phone, a zoomed-out head), so neighbours
            // stay apart; the touch target (the hit test) does not shrink.
            let _ = marker
                .style()
                .set_property("transform", &format!("translate({x:.2}px, {y:.2}px) scale({size:.2})"));
        }
    }
}

/// A pointer holding a handle: the handle and the skin point at the press, through which the
/// drag plane (facing the camera) goes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Held {
    pub pointer: i32,
    pub handle: usize,
    pub anchor: Vec3,
    /// A finger (not a mouse or pen): it may be part of a two- or three-finger tap.
    pub touch: bool,
}

/// The handles held by pointers (one each; several at once on a touch screen).
#[derive(Debug, Default)]
pub(crate) struct Grip(Vec<Held>);

impl Grip {
    /// A primary press at canvas point `at` on a visible handle that no other pointer holds
    /// takes hold of it (the document begins its drag); returns the handle.
    pub fn grab(
        &mut self,
        face: &mut OpenFace,
        viewport: &Viewport,
        e: &PointerEvent,
        (x, y): (f32, f32),
    ) -> Option<usize> {
        if e.button() != 0 || e.shift_key() {
            return None;
        }
        let markers: Vec<_> = marker_positions(face, viewport)
            .into_iter()
            .enumerate()
            .map(|(h, m)| m.filter(|_| self.0.iter().all(|held| held.handle != h)))
            .collect();
        let handle = pick_handle(&markers, x, y, HANDLE_HIT_RADIUS_PX)?;
        face.doc.begin_drag(handle).ok()?;
        let anchor = face.handle_point(handle);
        self.0.retain(|h| h.pointer != e.pointer_id());
        self.0.push(Held { pointer: e.pointer_id(), handle, anchor, touch: e.pointer_type() == "touch" });
        Some(handle)
    }

    /// What this pointer holds, if anything.
    pub fn held_by(&self, pointer: i32) -> Option<Held> {
        self.0.iter().find(|h| h.pointer == pointer).copied()
    }

    /// Drags `held`'s handle under canvas point `at`; returns whether the pose changed.
    pub fn drag(face: &mut OpenFace, viewport: &Viewport, held: Held, (x, y): (f32, f32)) -> bool {
        viewport
            .drag_target(x, y, held.anchor)
            .is_some_and(|target| face.doc.drag_to(held.handle, target.as_dvec3()).is_ok())
    }

    /// Lets go of what this pointer holds; returns it.
    pub fn release(&mut self, pointer: i32) -> Option<Held> {
        let i = self.0.iter().position(|h| h.pointer == pointer)?;
        Some(self.0.remove(i))
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn clear(&mut self) {
        self.0.clear();
    }
}
