//! wasm-only: which files the page rigs instead of opening. The rigging itself runs in the
//! rig worker's own wasm module (`crates/fatpad-rig-web`, `web/rigging-worker.js`), so this
//! page's module does not carry the registration, transfer and bake code.

use wasm_bindgen::prelude::*;

/// What the fatpad rig of `bytes` (a file named `name`) is, in one reading of the file:
/// `"working"` (the page opens it), `"none"` (an OBJ, a glTF whose meshes carry no rig, or a
/// meshopt-compressed file, which the rig worker decodes: this wasm leaves the decoder out) or
/// `"stale"` (an editor renumbered or dropped what the rig names). The page rigs a file whose
/// rig is not working instead of opening it, and says when its own rig was stale.
#[wasm_bindgen]
pub fn model_rig_state(bytes: &[u8], name: &str) -> String {
    use fatpad_gltf::RigFileError;
    let ext = name.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase());
    let state = match fatpad_gltf::is_gltf_file(bytes, ext.as_deref()) {
        Some(false) => "none",
        Some(true) if !fatpad_gltf::DECODES_MESHOPT && fatpad_gltf::requires_meshopt(bytes) => "none",
        Some(true) => match fatpad_gltf::read_rig_glb(bytes) {
            Err(RigFileError::NoRig) => "none",
            Err(RigFileError::Stale { .. }) => "stale",
            // A working rig, or one that fails otherwise: the page opens it and says why.
            _ => "working",
        },
        None => "working",
    };
    state.to_string()
}
