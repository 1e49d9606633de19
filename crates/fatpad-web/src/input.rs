//! Pointer gestures → camera actions, independent of the DOM so it is tested natively.
//!
//! One pointer: primary button (mouse left, a finger, a pen) orbits; middle or right button, or
//! shift + left, pans. Two pointers (fingers): pinch zooms, moving both pans. The wheel zooms.
//! A double tap or double click (two short, still presses close in time and space) frames the
//! model. Coordinates are CSS pixels; times are milliseconds.

/// What the camera should do in response to input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraAction {
    /// Rotate by a pointer movement of `dx, dy` CSS pixels.
    Orbit {
        /// Horizontal movement, positive to the right.
        dx: f32,
        /// Vertical movement, positive downwards.
        dy: f32,
    },
    /// Translate by a pointer movement of `dx, dy` CSS pixels.
    Pan {
        /// Horizontal movement, positive to the right.
        dx: f32,
        /// Vertical movement, positive downwards.
        dy: f32,
    },
    /// Multiply the camera distance by `factor` (< 1 is closer).
    Zoom {
        /// Distance factor.
        factor: f32,
    },
    /// Frame the whole model from the front.
    Frame,
}

/// How a held pointer moves the camera when it is the only one down.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drag {
    Orbit,
    Pan,
}

#[derive(Clone, Copy, Debug)]
struct Pointer {
    id: i32,
    x: f32,
    y: f32,
    drag: Drag,
}

/// A press that may become a tap: where and when it started, and whether it travelled.
#[derive(Clone, Copy, Debug)]
struct Press {
    id: i32,
    x: f32,
    y: f32,
    t: f64,
    moved: bool,
}

/// The gesture recogniser. Feed it pointer events; it returns camera actions.
#[derive(Debug, Default)]
pub struct Gestures {
    pointers: Vec<Pointer>,
    press: Option<Press>,
    last_tap: Option<(f32, f32, f64)>,
}

/// A press longer than this is not a tap, ms.
const TAP_MAX_MS: f64 = 300.0;
/// A pointer travelling farther than this while pressed is not tapping, CSS px.
const TAP_SLOP_PX: f32 = 8.0;
/// Two taps at most this far apart in time make a double tap, ms.
const DOUBLE_TAP_MS: f64 = 400.0;
/// …and at most this far apart on screen, CSS px.
const DOUBLE_TAP_PX: f32 = 30.0;
/// Wheel zoom: distance factor per pixel of wheel delta (100 px ≈ one notch ≈ ×1.12).
const WHEEL_ZOOM_PER_PX: f32 = 0.0011;

impl Gestures {
    /// Number of pointers currently held.
    pub fn active(&self) -> usize {
        self.pointers.len()
    }

    /// A pointer went down. `button` is the DOM `MouseEvent.button` (0 left/touch/pen, 1 middle,
    /// 2 right).
    pub fn down(&mut self, id: i32, x: f32, y: f32, button: i16, shift: bool, t: f64) {
        self.pointers.retain(|p| p.id != id);
        let drag = if button == 1 || button == 2 || (button == 0 && shift) { Drag::Pan } else { Drag::Orbit };
        self.pointers.push(Pointer { id, x, y, drag });
        // Only a lone press may be a tap; a second finger cancels it.
        self.press = (self.pointers.len() == 1).then_some(Press { id, x, y, t, moved: false });
    }

    /// A held pointer moved to `x, y`. Pointers that are not held are ignored (hover). Two
    /// fingers may zoom and pan in the same move, hence up to two actions.
    pub fn moved(&mut self, id: i32, x: f32, y: f32) -> Vec<CameraAction> {
        let Some(i) = self.pointers.iter().position(|p| p.id == id) else {
            return Vec::new();
        };
        if let Some(press) = &mut self.press {
            if press.id == id && ((x - press.x).powi(2) + (y - press.y).powi(2)).sqrt() > TAP_SLOP_PX {
                press.moved = true;
            }
        }
        let action = match self.pointers.as_slice() {
            [only] => {
                let (dx, dy) = (x - only.x, y - only.y);
                vec![match only.drag {
                    Drag::Orbit => CameraAction::Orbit { dx, dy },
                    Drag::Pan => CameraAction::Pan { dx, dy },
                }]
            }
            [a, b, ..] => {
                // Two fingers: compare the pair before and after this pointer's move.
                let (mut a2, mut b2) = (*a, *b);
                if i == 0 {
                    (a2.x, a2.y) = (x, y);
                } else if i == 1 {
                    (b2.x, b2.y) = (x, y);
                }
                let dist = |p: &Pointer, q: &Pointer| ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt();
                let (before, after) = (dist(a, b), dist(&a2, &b2));
                let (cx, cy) = ((a2.x + b2.x - a.x - b.x) * 0.5, (a2.y + b2.y - a.y - b.y) * 0.5);
                let mut actions = vec![CameraAction::Pan { dx: cx, dy: cy }];
                // Fingers closer than a pixel give no meaningful ratio.
                if before > 1.0 && after > 1.0 {
                    actions.push(CameraAction::Zoom { factor: before / after });
                }
                actions
            }
            [] => Vec::new(),
        };
        self.pointers[i].x = x;
        self.pointers[i].y = y;
        action
    }

    /// A pointer went up at `x, y` (or was cancelled: pass `cancelled`). Returns
    /// [`CameraAction::Frame`] when this completes a double tap.
    pub fn up(&mut self, id: i32, x: f32, y: f32, t: f64, cancelled: bool) -> Option<CameraAction> {
        self.pointers.retain(|p| p.id != id);
        let press = self.press.take_if(|p| p.id == id)?;
        if cancelled || press.moved || t - press.t > TAP_MAX_MS {
            self.last_tap = None;
            return None;
        }
        match self.last_tap.take() {
            Some((lx, ly, lt))
                if t - lt <= DOUBLE_TAP_MS
                    && ((x - lx).powi(2) + (y - ly).powi(2)).sqrt() <= DOUBLE_TAP_PX =>
            {
                Some(CameraAction::Frame)
            }
            _ => {
                self.last_tap = Some((x, y, t));
                None
            }
        }
    }

    /// A wheel turned by `delta_y` CSS pixels (positive: away from the user, zoom out).
    pub fn wheel(&self, delta_y: f32) -> CameraAction {
        // Trackpads send many small deltas, mice a few large ones; clamp a single event.
        CameraAction::Zoom { factor: (delta_y.clamp(-500.0, 500.0) * WHEEL_ZOOM_PER_PX).exp() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_drag_orbits_right_drag_pans() {
        let mut g = Gestures::default();
        g.down(1, 10.0, 10.0, 0, false, 0.0);
        assert_eq!(g.moved(1, 15.0, 8.0), vec![CameraAction::Orbit { dx: 5.0, dy: -2.0 }]);
        g.up(1, 15.0, 8.0, 50.0, false);
        g.down(2, 0.0, 0.0, 2, false, 100.0);
        assert_eq!(g.moved(2, 3.0, 4.0), vec![CameraAction::Pan { dx: 3.0, dy: 4.0 }]);
        g.up(2, 3.0, 4.0, 150.0, false);
        g.down(3, 0.0, 0.0, 0, true, 200.0);
        assert!(matches!(g.moved(3, 1.0, 0.0)[..], [CameraAction::Pan { .. }]));
        // Hover without a press does nothing.
        g.up(3, 1.0, 0.0, 250.0, false);
        assert!(g.moved(3, 9.0, 9.0).is_empty());
        assert_eq!(g.active(), 0);
    }

    #[test]
    fn pinch_zooms_and_two_finger_drag_pans() {
        let mut g = Gestures::default();
        g.down(1, 100.0, 100.0, 0, false, 0.0);
        g.down(2, 200.0, 100.0, 0, false, 10.0);
        // Spreading the fingers from 100 px to 200 px halves the distance.
        match g.moved(2, 300.0, 100.0)[..] {
            [CameraAction::Pan { .. }, CameraAction::Zoom { factor }] => assert!((factor - 0.5).abs() < 1e-6),
            ref other => panic!("{other:?}"),
        }
        // Moving both fingers down together pans (the centroid moves half of each move) and
        // barely zooms.
        g.moved(1, 100.0, 120.0);
        match g.moved(2, 300.0, 140.0)[..] {
            [CameraAction::Pan { dx, dy }, CameraAction::Zoom { factor }] => {
                assert!(dx.abs() < 1e-6 && (dy - 20.0).abs() < 1e-4 && (factor - 1.0).abs() < 1e-3)
            }
            ref other => panic!("{other:?}"),
        }
    }

    #[test]
    fn double_tap_frames_but_slow_or_moving_taps_do_not() {
        let mut g = Gestures::default();
        g.down(1, 50.0, 50.0, 0, false, 0.0);
        assert_eq!(g.up(1, 50.0, 50.0, 80.0, false), None);
        g.down(1, 52.0, 51.0, 0, false, 200.0);
        assert_eq!(g.up(1, 52.0, 51.0, 260.0, false), Some(CameraAction::Frame));
        // Too slow between taps.
        g.down(1, 50.0, 50.0, 0, false, 1000.0);
        g.up(1, 50.0, 50.0, 1050.0, false);
        g.down(1, 50.0, 50.0, 0, false, 1600.0);
        assert_eq!(g.up(1, 50.0, 50.0, 1650.0, false), None);
        // A drag is not a tap.
        g.down(1, 50.0, 50.0, 0, false, 1700.0);
        g.moved(1, 80.0, 50.0);
        assert_eq!(g.up(1, 80.0, 50.0, 1750.0, false), None);
    }

    #[test]
    fn wheel_zoom_direction_and_clamp() {
        let g = Gestures::default();
        let CameraAction::Zoom { factor: out } = g.wheel(100.0) else { panic!() };
        let CameraAction::Zoom { factor: back } = g.wheel(-100.0) else { panic!() };
        assert!(out > 1.0 && back < 1.0 && (out * back - 1.0).abs() < 1e-6);
        let CameraAction::Zoom { factor: huge } = g.wheel(1e9) else { panic!() };
        assert!(huge.is_finite() && huge < 2.0);
    }
}
