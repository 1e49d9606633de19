//! wasm-only: which files the page rigs instead of opening. The rigging itself runs in the
//! rig worker's own wasm module (`crates/fatpad-rig-web`, `web/rigging-worker.js`), so this
//! page's module does not carry the registration, transfer and bake code.

use wasm_bindgen::prelude::*;

/// Whether `bytes` (a file named `name`) is a model without a fatpad rig: an OBJ, or a
/// glTF whose meshes carry no rig. The page rigs such a file instead of opening it.
#[wasm_bindgen]
pub fn model_needs_rig(bytes: &[u8], name: &str) -> bool {
    let ext = name.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase());
    match fatpad_gltf::is_gltf_file(bytes, ext.as_deref()) {
        Some(false) => true,
        // A meshopt-compressed file: the rig worker decodes it (this wasm leaves the decoder out).
        Some(true) if !fatpad_gltf::DECODES_MESHOPT && fatpad_gltf::requires_meshopt(bytes) => true,
        Some(true) => matches!(fatpad_gltf::read_rig_glb(bytes), Err(fatpad_gltf::RigFileError::NoRig)),
        None => false,
    }
}
