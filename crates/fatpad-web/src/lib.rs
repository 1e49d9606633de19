//! The browser glue of fatpad: the only crate that touches JavaScript.
//!
//! It owns the canvas, the wgpu surface and device, pointer input and the page's status and
//! error lines, and exposes one opaque `WebHandle` to the page's `app.js`. Everything that can
//! be decided without a browser (reading a `.glb`, turning pointer events into camera actions)
//! lives in plain modules tested natively; `web` is the wasm-only remainder.
//!
//! Errors become `JsValue` exactly once, where a `WebHandle` method returns to JavaScript.
#![deny(clippy::unwrap_used)]

pub mod face;
pub mod input;
pub mod reference;
pub mod share;
pub mod storage;
pub mod tablet;
pub mod view;

#[cfg(target_arch = "wasm32")]
mod compute;
#[cfg(target_arch = "wasm32")]
mod gpu;
#[cfg(target_arch = "wasm32")]
mod panic;
#[cfg(target_arch = "wasm32")]
mod policy;
#[cfg(target_arch = "wasm32")]
mod rigging;
#[cfg(target_arch = "wasm32")]
mod web;

#[cfg(target_arch = "wasm32")]
pub use compute::Compute;
#[cfg(target_arch = "wasm32")]
pub use rigging::model_rig_state;
#[cfg(target_arch = "wasm32")]
pub use web::{FaceView, WebHandle};
