//! The head file's own frame, named: its length unit and its up and front axes, read off
//! the similarity the registration found (file → template: metres, +Y up, +Z front).
//!
//! A head arrives in metres, centimetres or millimetres, Y-up or Z-up, facing +Z or −Y
//! (issue 9); the rig stays in that frame. [`FileFrame`] says which it is, so the report,
//! the rig file (`mesh.extras.fatpadTransfer.frame`) and a viewer (to look at the face from
//! the front) need not guess.

use fatpad_core::register::Similarity;
use fatpad_core::DVec3;
use serde_json::{json, Value};

/// Length units a head may come in, with their metres per unit.
pub const UNITS: [(&str, f64); 5] =
    [("metres", 1.0), ("decimetres", 0.1), ("centimetres", 0.01), ("millimetres", 0.001), ("inches", 0.0254)];

/// A head whose size is within this factor of the template's in some unit is said to be
/// in that unit (heads differ in size; the nearest units are 2.54× apart).
const UNIT_TOLERANCE: f64 = 1.5;

/// An axis within this angle (degrees) of the file's up or front is named.
const AXIS_TOLERANCE_DEG: f64 = 30.0;

/// The file's frame, named.
#[derive(Clone, Debug, PartialEq)]
pub struct FileFrame {
    /// The unit of the file's lengths (one of [`UNITS`]), `None` when the head's size
    /// matches none (a giant, a miniature).
    pub units: Option<&'static str>,
    /// Metres per file unit as measured: the registration's scale (the head's size
    /// against the template's, so within [`UNIT_TOLERANCE`] of the unit's nominal value).
    pub metres_per_unit: f64,
    /// The file's up direction (unit vector, file frame): what the template's +Y is.
    pub up: DVec3,
    /// The file's front direction (unit vector, file frame): where the face looks.
    pub front: DVec3,
    /// `up` snapped to a file axis (`"+Y"`, `"+Z"`, …), `None` if tilted more than 30°.
    pub up_axis: Option<&'static str>,
    /// `front` snapped to a file axis, `None` if tilted more than 30°.
    pub front_axis: Option<&'static str>,
}

const AXES: [(&str, DVec3); 6] = [
    ("+X", DVec3::X),
    ("-X", DVec3::NEG_X),
    ("+Y", DVec3::Y),
    ("-Y", DVec3::NEG_Y),
    ("+Z", DVec3::Z),
    ("-Z", DVec3::NEG_Z),
];

fn axis_name(v: DVec3) -> Option<&'static str> {
    let cos = AXIS_TOLERANCE_DEG.to_radians().cos();
    AXES.iter().find(|(_, a)| a.dot(v) >= cos).map(|(n, _)| *n)
}

impl FileFrame {
    /// The frame of a file whose similarity to the template's frame is `to_template`.
    pub fn of(to_template: &Similarity) -> Self {
        // Template directions in the file: the rotation's inverse (its transpose).
        let back = to_template.rotation.transpose();
        let up = (back * DVec3::Y).normalize_or_zero();
        let front = (back * DVec3::Z).normalize_or_zero();
        let s = to_template.scale;
        let units = UNITS
            .iter()
            .map(|&(name, m)| (name, (s / m).ln().abs()))
            .filter(|&(_, d)| d <= UNIT_TOLERANCE.ln())
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(name, _)| name);
        Self { units, metres_per_unit: s, up, front, up_axis: axis_name(up), front_axis: axis_name(front) }
    }

    /// As JSON: `units` (a name or `null`), `metres_per_unit`, `up`, `front` (`[x, y, z]`,
    /// file frame), `up_axis`, `front_axis` (`"+Z"` or `null`).
    pub fn to_json(&self) -> Value {
        json!({
            "units": self.units,
            "metres_per_unit": self.metres_per_unit,
            "up": self.up.to_array(),
            "front": self.front.to_array(),
            "up_axis": self.up_axis,
            "front_axis": self.front_axis,
        })
    }

    /// The frame stored in a rig file's `mesh.extras` (`fatpadTransfer.frame`, as
    /// [`crate::rig_glb`] writes it); `None` for a rig of the default face or one made
    /// before the frame was stored (its `to_template`, if any, still gives it:
    /// [`crate::stored_frame`] then [`FileFrame::of`]).
    pub fn stored(extras: Option<&Value>) -> Option<Self> {
        let to_template = crate::stored_frame(extras)?;
        Some(Self::of(&to_template))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fatpad_core::transfer::DMat3;

    fn file(scale_to_template: f64, axes: DMat3) -> Similarity {
        // axes: template → file directions; the similarity maps file → template.
        Similarity { scale: scale_to_template, rotation: axes.transpose(), translation: DVec3::ZERO }
    }

    #[test]
    fn a_z_up_minus_y_front_millimetre_head_is_named_so() {
        let axes = DMat3::from_cols(DVec3::X, DVec3::Z, DVec3::NEG_Y);
        let f = FileFrame::of(&file(0.00093, axes));
        assert_eq!(f.units, Some("millimetres"));
        assert_eq!(f.up_axis, Some("+Z"));
        assert_eq!(f.front_axis, Some("-Y"));
        assert!((f.up - DVec3::Z).length() < 1e-12 && (f.front - DVec3::NEG_Y).length() < 1e-12);
    }

    #[test]
    fn the_template_frame_is_metres_y_up_z_front_and_sizes_pick_units() {
        let f = FileFrame::of(&Similarity::IDENTITY);
        assert_eq!((f.units, f.up_axis, f.front_axis), (Some("metres"), Some("+Y"), Some("+Z")));
        assert_eq!(FileFrame::of(&file(0.0108, DMat3::IDENTITY)).units, Some("centimetres"));
        assert_eq!(FileFrame::of(&file(0.024, DMat3::IDENTITY)).units, Some("inches"));
        assert_eq!(FileFrame::of(&file(0.1, DMat3::IDENTITY)).units, Some("decimetres"));
        assert_eq!(FileFrame::of(&file(30.0, DMat3::IDENTITY)).units, None, "no unit fits a 6 cm head in km");
        let tilted = DMat3::from_rotation_x(50f64.to_radians());
        assert_eq!(FileFrame::of(&file(1.0, tilted)).up_axis, None);
    }
}
