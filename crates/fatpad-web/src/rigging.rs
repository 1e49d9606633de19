//! wasm-only: which files the page rigs instead of opening. The rigging itself runs in the
//! rig worker's own wasm module (`crates/fatpad-rig-web`, `web/rigging-worker.js`), so this
//! page's module does not carry the registration, transfer and bake code.

use wasm_bindgen::prelude::*;

/// Whether `bytes` (a file named `name`) is a model without a working fatpad rig: an OBJ, a
/// glTF whose meshes carry no rig, or one whose rig is stale. The page rigs such a file
/// instead of opening it.
#[wasm_bindgen]
pub fn model_needs_rig(bytes: &[u8], name: &str) -> bool {
    let ext = name.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase());
    match fatpad_gltf::is_gltf_file(bytes, ext.as_deref()) {
        Some(false) => true,
        // A meshopt-compressed file: the rig worker decodes it (this wasm leaves the decoder out).
        Some(true) if !fatpad_gltf::DECODES_MESHOPT && fatpad_gltf::requires_meshopt(bytes) => true,
        // A stale rig (an editor renumbered what it names) is rigged again, as `fatpad rig` does.
        Some(true) => matches!(
            fatpad_gltf::read_rig_glb(bytes),
            Err(fatpad_gltf::RigFileError::NoRig | fatpad_gltf::RigFileError::Stale { .. })
        ),
        None => false,
    }
}

/// Why the rig in `bytes` is stale (an editor renumbered or dropped what it names), `None`
/// when it is not a stale rig: the rig panel says so over its proposal.
#[wasm_bindgen]
pub fn stale_rig_reason(bytes: &[u8]) -> Option<String> {
    match fatpad_gltf::read_rig_glb(bytes) {
        Err(e @ fatpad_gltf::RigFileError::Stale { .. }) => Some(e.to_string()),
        _ => None,
    }
}
