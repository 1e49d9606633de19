//! wasm-only: the editor page and the `<fatpad-face>` embed, split by platform service (in the
//! manner of eframe's and ruffle's web crates):
//!
//! - `handle`: `WebHandle`, the editor's JavaScript surface (thin forwarding);
//! - `runner`: the running editor (`Shared`): start, opening a model, change events, GPU loss;
//! - `app`: the editor's state and what keeps the GPU's copy of it current;
//! - `stage`: one canvas' GPU, renderer, camera and frame figures (editor and embed);
//! - `events`: the editor's DOM events (pointers, touch taps, wheel, size, context loss);
//! - `dom`: listeners, the animation-frame loop, the size observer, pointer wiring, handle
//!   markers and holds (editor and embed);
//! - `page`: the editor's page services: error line, fetch, URL parameters, change events,
//!   the pose's autosave;
//! - `library`: the pose library panel's side of `WebHandle`;
//! - `embed`: `FaceView`, the viewer behind `<fatpad-face>`.
//!
//! GPU setup itself (WebGPU first, WebGL2 fallback, device loss) is `crate::gpu`.

mod app;
mod dom;
mod embed;
mod events;
mod handle;
mod library;
mod page;
mod runner;
mod stage;

pub use embed::FaceView;
pub use handle::WebHandle;
