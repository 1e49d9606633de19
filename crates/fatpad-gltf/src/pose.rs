//! The pose file: `{"handles": {"NAME": [dx, dy, dz]}}`, offsets of the handles' cage
//! vertices in metres. One parser for `fatpad pose --pose`, the editor's pose files
//! and the poses of a pose library ([`crate::library`]); serde_json's
//! `float_roundtrip` reads every number back to the same `f64`.

use fatpad_core::rig::{Pose, Rig};
use fatpad_core::DVec3;
use serde_json::{Map, Value};

/// Why a pose was refused.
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
    /// An offset beyond the supported coordinate range ([`fatpad_core::mesh::MAX_COORDINATE`]).
    #[error("the offset {value:e} of handle {name} is beyond ±{limit:e} model units, the supported range")]
    OutOfRange {
        /// The handle.
        name: String,
        /// The offending component.
        value: f64,
        /// The range.
        limit: f64,
    },
}

/// Reads the pose of a JSON object `{"handles": {...}}` (a pose file, or one pose
/// of a library). With `rig`, every handle must be one of its handles. Offsets of
/// exactly zero are left out (a handle at rest).
pub fn pose_from_value(value: &Value, rig: Option<&Rig>) -> Result<Pose, PoseFileError> {
    let handles = value
        .as_object()
        .and_then(|o| o.get("handles"))
        .and_then(Value::as_object)
        .ok_or_else(|| PoseFileError::Shape("no \"handles\" object".into()))?;
    let mut pose = Pose::default();
    for (name, offset) in handles {
        if rig.is_some_and(|rig| rig.grab_index(name).is_none()) {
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
        let limit = fatpad_core::mesh::MAX_COORDINATE;
        if let Some(&value) = xyz.iter().find(|d| d.abs() > limit) {
            return Err(PoseFileError::OutOfRange { name: name.clone(), value, limit });
        }
        let offset = DVec3::from_array(xyz);
        if offset != DVec3::ZERO {
            pose.offsets.insert(name.clone(), offset);
        }
    }
    Ok(pose)
}

/// Reads a pose file's text (see [`pose_from_value`]); `rig: None` checks the shape only.
pub fn parse_pose(text: &str, rig: Option<&Rig>) -> Result<Pose, PoseFileError> {
    let value: Value = serde_json::from_str(text).map_err(|e| PoseFileError::Json(e.to_string()))?;
    pose_from_value(&value, rig)
}

/// Reads a pose and checks it against `rig`: every handle known, every offset finite.
pub fn pose_from_json(text: &str, rig: &Rig) -> Result<Pose, PoseFileError> {
    parse_pose(text, Some(rig))
}

/// `{"handles": {...}}` of `pose` (handles at rest left out), numbers in full `f64` precision.
pub fn pose_to_value(pose: &Pose) -> Value {
    let mut handles = Map::new();
    for (name, offset) in pose.offsets.iter().filter(|(_, d)| **d != DVec3::ZERO) {
        handles.insert(name.clone(), Value::from(offset.to_array().to_vec()));
    }
    let mut root = Map::new();
    root.insert("handles".into(), Value::Object(handles));
    Value::Object(root)
}

/// Writes `pose` as a pose file (see [`pose_to_value`]).
pub fn pose_to_json(pose: &Pose) -> String {
    pose_to_value(pose).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shortest_decimals_read_back_bit_for_bit() {
        // Values whose shortest decimal the default (non-roundtrip) parser misreads.
        let xs = [0.1 + 0.2, 1.0 / 3.0, 2.0f64.powi(-40) * 3.0, 0.0049999999999999975, -7.123456789012345e-5];
        let mut pose = Pose::default();
        for (i, x) in xs.iter().enumerate() {
            pose.offsets.insert(format!("h{i}"), DVec3::new(*x, -x * 0.7, x / 9.0));
        }
        let back = parse_pose(&pose_to_json(&pose), None).expect("reads");
        for (name, d) in &pose.offsets {
            let b = back.offsets[name];
            assert_eq!(b.to_array().map(f64::to_bits), d.to_array().map(f64::to_bits), "{name}");
        }
    }

    #[test]
    fn bad_shapes_are_typed() {
        assert!(matches!(parse_pose("{", None), Err(PoseFileError::Json(_))));
        assert!(matches!(parse_pose("{\"pose\": {}}", None), Err(PoseFileError::Shape(_))));
        assert!(matches!(parse_pose("{\"handles\": {\"a\": [1, 2]}}", None), Err(PoseFileError::Shape(_))));
        assert!(matches!(
            parse_pose("{\"handles\": {\"a\": [1, null, 2]}}", None),
            Err(PoseFileError::NotFinite(_))
        ));
        let p = parse_pose("{\"handles\": {\"a\": [0, 0, 0], \"b\": [0, 0.5, 0]}}", None).expect("reads");
        assert_eq!(p.offsets.len(), 1, "a handle at rest is left out");
    }
}
