//! The reference expressions of the evaluation: the paper's two action units and its
//! two study expressions as FACS combinations of ARKit units (weights are our choice,
//! stated in docs/evaluation.md). The one list: the editor's reference panel, `fatpad
//! expression --combination`, `fatpad combinations` and `scripts/evaluate` all read it.

/// A named mix of expression units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Combination {
    /// Short stable key (`au2`, `sadness`, …).
    pub id: &'static str,
    /// What people read (the editor's panel, docs/evaluation.md's tables).
    pub label: &'static str,
    /// Units (ARKit names, as `fatpad face` stores them) and weights.
    pub mix: &'static [(&'static str, f64)],
}

impl Combination {
    /// The mix as owned (name, weight) pairs.
    pub fn units(&self) -> Vec<(String, f64)> {
        self.mix.iter().map(|&(name, w)| (name.to_string(), w)).collect()
    }

    /// The combination with this id.
    pub fn find(id: &str) -> Option<&'static Combination> {
        COMBINATIONS.iter().find(|c| c.id == id)
    }
}

/// AU-2, AU-12, sadness (AU 1+4+15) and disgust (AU 9+15+16), in this order.
pub const COMBINATIONS: &[Combination] = &[
    Combination {
        id: "au2",
        label: "AU-2 outer brow raiser",
        mix: &[("browOuterUpLeft", 1.0), ("browOuterUpRight", 1.0)],
    },
    Combination {
        id: "au12",
        label: "AU-12 lip corner puller",
        mix: &[("mouthSmileLeft", 1.0), ("mouthSmileRight", 1.0)],
    },
    Combination {
        id: "sadness",
        label: "sadness (AU 1+4+15)",
        mix: &[
            ("browInnerUp", 1.0),
            ("browDownLeft", 0.5),
            ("browDownRight", 0.5),
            ("mouthFrownLeft", 1.0),
            ("mouthFrownRight", 1.0),
        ],
    },
    Combination {
        id: "disgust",
        label: "disgust (AU 9+15+16)",
        mix: &[
            ("noseSneerLeft", 1.0),
            ("noseSneerRight", 1.0),
            ("mouthFrownLeft", 0.6),
            ("mouthFrownRight", 0.6),
            ("mouthLowerDownLeft", 0.6),
            ("mouthLowerDownRight", 0.6),
        ],
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_unique_and_found() {
        for c in COMBINATIONS {
            assert_eq!(Combination::find(c.id), Some(c));
            assert!(!c.mix.is_empty() && c.mix.iter().all(|(_, w)| *w > 0.0 && *w <= 1.0), "{}", c.id);
        }
        assert_eq!(Combination::find("nope"), None);
    }
}
