//! The pose file: `{"handles": {"NAME": [dx, dy, dz]}}`, offsets of the handles' cage vertices
//! in metres — the same file as `fatpad pose --pose`, read by the one parser of
//! `fatpad_gltf::pose` (exact `f64` round trip).

pub use fatpad_gltf::pose::{pose_from_json, pose_to_json, PoseFileError};
