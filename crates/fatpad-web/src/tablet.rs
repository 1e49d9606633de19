//! Tablet habits, independent of the DOM so they are tested natively: a two-finger tap undoes,
//! a three-finger tap redoes (Procreate's convention). A tap is short and nearly still: every
//! finger down and up within [`FINGER_TAP_MS`] of the first touch, none travelling more than
//! [`FINGER_TAP_SLOP_PX`]. So a two-finger pan, a pinch or a two-finger drag of two handles
//! (fingers that travel) is never a tap; and a finger that lands on a handle does not move it
//! while it may still be part of a tap ([`FingerTaps::still`]), so a tap over the face leaves
//! the pose as it was before it undoes.

/// Every finger of a tap is up within this time of the first touch, ms.
pub const FINGER_TAP_MS: f64 = 300.0;
/// No finger of a tap travels farther than this, CSS px.
pub const FINGER_TAP_SLOP_PX: f32 = 10.0;

/// What a multi-finger tap asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FingerTap {
    /// Two fingers.
    Undo,
    /// Three fingers.
    Redo,
}

#[derive(Clone, Copy, Debug)]
struct Finger {
    id: i32,
    x: f32,
    y: f32,
    down: bool,
}

#[derive(Clone, Debug)]
struct Sequence {
    start: f64,
    fingers: Vec<Finger>,
    most_at_once: usize,
    spoiled: bool,
}

/// The recogniser: feed it the touch pointers (all of them, on handles or not).
#[derive(Clone, Debug, Default)]
pub struct FingerTaps {
    sequence: Option<Sequence>,
}

impl FingerTaps {
    /// A finger touched at `x, y` (CSS px) at `t` ms.
    pub fn down(&mut self, id: i32, x: f32, y: f32, t: f64) {
        let seq = self.sequence.get_or_insert(Sequence {
            start: t,
            fingers: Vec::new(),
            most_at_once: 0,
            spoiled: false,
        });
        if t - seq.start > FINGER_TAP_MS || seq.fingers.iter().any(|f| f.id == id) {
            seq.spoiled = true;
        }
        seq.fingers.retain(|f| f.id != id);
        seq.fingers.push(Finger { id, x, y, down: true });
        seq.most_at_once = seq.most_at_once.max(seq.fingers.iter().filter(|f| f.down).count());
    }

    /// A finger moved to `x, y`.
    pub fn moved(&mut self, id: i32, x: f32, y: f32) {
        let Some(seq) = &mut self.sequence else { return };
        if let Some(f) = seq.fingers.iter().find(|f| f.id == id && f.down) {
            if ((x - f.x).powi(2) + (y - f.y).powi(2)).sqrt() > FINGER_TAP_SLOP_PX {
                seq.spoiled = true;
            }
        }
    }

    /// A finger lifted (or was cancelled) at `t` ms. When it was the last one down, returns
    /// the tap the sequence made, if any.
    pub fn up(&mut self, id: i32, t: f64, cancelled: bool) -> Option<FingerTap> {
        let seq = self.sequence.as_mut()?;
        if let Some(f) = seq.fingers.iter_mut().find(|f| f.id == id) {
            f.down = false;
        }
        if cancelled || t - seq.start > FINGER_TAP_MS {
            seq.spoiled = true;
        }
        if seq.fingers.iter().any(|f| f.down) {
            return None;
        }
        let seq = self.sequence.take()?;
        if seq.spoiled || seq.most_at_once < 2 {
            return None;
        }
        match seq.fingers.len() {
            2 => Some(FingerTap::Undo),
            3 => Some(FingerTap::Redo),
            _ => None,
        }
    }

    /// Whether finger `id` may still be part of a tap at `t` ms: down, not travelled past the
    /// slop, within the tap time. A handle under such a finger is held but not moved yet.
    pub fn still(&self, id: i32, t: f64) -> bool {
        self.sequence.as_ref().is_some_and(|seq| {
            !seq.spoiled && t - seq.start <= FINGER_TAP_MS && seq.fingers.iter().any(|f| f.id == id && f.down)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_fingers_undo_three_redo_one_nothing() {
        let mut taps = FingerTaps::default();
        taps.down(1, 100.0, 100.0, 0.0);
        taps.down(2, 200.0, 100.0, 30.0);
        taps.moved(1, 103.0, 101.0);
        assert_eq!(taps.up(1, 120.0, false), None, "a finger is still down");
        assert_eq!(taps.up(2, 140.0, false), Some(FingerTap::Undo));
        for (i, id) in [5, 6, 7].into_iter().enumerate() {
            taps.down(id, 100.0 + 50.0 * i as f32, 100.0, 1000.0 + 10.0 * i as f64);
        }
        assert_eq!(taps.up(5, 1100.0, false), None);
        assert_eq!(taps.up(6, 1110.0, false), None);
        assert_eq!(taps.up(7, 1120.0, false), Some(FingerTap::Redo));
        taps.down(9, 10.0, 10.0, 2000.0);
        assert_eq!(taps.up(9, 2050.0, false), None, "a one-finger tap is not an undo");
    }

    #[test]
    fn pans_pinches_slow_presses_and_cancelled_touches_are_not_taps() {
        let mut taps = FingerTaps::default();
        // A two-finger pan: both travel.
        taps.down(1, 100.0, 100.0, 0.0);
        taps.down(2, 200.0, 100.0, 10.0);
        assert!(taps.still(1, 20.0));
        taps.moved(1, 100.0, 125.0);
        assert!(!taps.still(2, 30.0), "once a finger travelled, the others drag too");
        taps.up(1, 100.0, false);
        assert_eq!(taps.up(2, 110.0, false), None);
        // Held too long.
        taps.down(1, 100.0, 100.0, 1000.0);
        taps.down(2, 200.0, 100.0, 1010.0);
        assert!(!taps.still(1, 1000.0 + FINGER_TAP_MS + 1.0));
        taps.up(1, 1400.0, false);
        assert_eq!(taps.up(2, 1410.0, false), None);
        // Two fingers one after the other, never down together.
        taps.down(1, 100.0, 100.0, 2000.0);
        taps.up(1, 2050.0, false);
        taps.down(2, 100.0, 100.0, 2100.0);
        assert_eq!(taps.up(2, 2150.0, false), None);
        // Cancelled by the browser.
        taps.down(1, 100.0, 100.0, 3000.0);
        taps.down(2, 200.0, 100.0, 3010.0);
        taps.up(1, 3050.0, true);
        assert_eq!(taps.up(2, 3060.0, false), None);
    }
}
