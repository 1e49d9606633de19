//! The pose file: `{"handles": {"NAME": [dx, dy, dz]}}`, offsets of the handles' cage vertices
//! in metres — the same file as `fatpad pose --pose`.

use fatpad_core::rig::{Pose, Rig};
use glam::DVec3;
use serde_json::{Map, Value};

/// Why a pose file was refused. The document is left as it was.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseFileError {
    /// Not JSON at all.
    #[error("the pose is not valid JSON: {0}")]
    Json(String),
    /// JSON, but not `{"handles": {NAME: [x, y, z]}}`.
    #[error("the pose file is not {{\"handles\": {{NAME: [dx, dy, dz]}}}}: {0}")]
    Shape(String),
    /// A handle the rig does not have.
    #[error("the pose names a handle this face does not have: {0}")]
    UnknownHandle(String),
    /// An offset that is NaN, infinite or `null` (what `JSON.stringify(NaN)` writes).
    #[error("the offset of handle {0} is not a finite number")]
    NotFinite(String),
}

/// Reads a pose and checks it against `rig`: every handle known, every offset finite.
pub fn pose_from_json(text: &str, rig: &Rig) -> Result<Pose, PoseFileError> {
    let value: Value = serde_json::from_str(text).map_err(|e| PoseFileError::Json(e.to_string()))?;
    let handles = value
        .as_object()
        .and_then(|o| o.get("handles"))
        .and_then(Value::as_object)
        .ok_or_else(|| PoseFileError::Shape("no \"handles\" object".into()))?;
    let mut pose = Pose::default();
    for (name, offset) in handles {
        if rig.handle_index(name).is_none() {
            return Err(PoseFileError::UnknownHandle(name.clone()));
        }
        let parts = offset
            .as_array()
            .filter(|a| a.len() == 3)
            .ok_or_else(|| PoseFileError::Shape(format!("{name}: not an array of three numbers")))?;
        let mut xyz = [0.0; 3];
        for (out, part) in xyz.iter_mut().zip(parts) {
            *out = match part {
                Value::Number(n) => n.as_f64().filter(|x| x.is_finite()),
                Value::Null => None,
                _ => return Err(PoseFileError::Shape(format!("{name}: not an array of three numbers"))),
            }
            .ok_or_else(|| PoseFileError::NotFinite(name.clone()))?;
        }
        let offset = DVec3::from_array(xyz);
        if offset != DVec3::ZERO {
            pose.offsets.insert(name.clone(), offset);
        }
    }
    Ok(pose)
}

/// Writes `pose` (handles at rest left out), numbers in full `f64` precision.
pub fn pose_to_json(pose: &Pose) -> String {
    let mut handles = Map::new();
    for (name, offset) in pose.offsets.iter().filter(|(_, d)| **d != DVec3::ZERO) {
        handles.insert(name.clone(), Value::from(offset.to_array().to_vec()));
    }
    let mut root = Map::new();
    root.insert("handles".into(), Value::Object(handles));
    Value::Object(root).to_string()
}
