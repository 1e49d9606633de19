//! fatpad-gltf: mesh import and export.
