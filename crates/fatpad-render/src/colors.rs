//! Colour maps for the per-vertex colour mode: a categorical palette for the pad map and a
//! sequential heat map for how far each vertex moved. Both return linear RGB, what
//! [`crate::MeshRenderer::set_colors`] takes.

/// OKLab lightness levels of the palette's candidates: all well above the skin's shadows, so a
/// pad never reads as a hole, and spread enough that lightness alone separates some pairs.
const PALETTE_LIGHTNESS: [f32; 4] = [0.62, 0.70, 0.78, 0.86];

/// Smallest OKLab chroma of a candidate: near-greys would read as unlit skin, not as a pad.
const PALETTE_MIN_CHROMA: f32 = 0.04;

/// Spacing of the candidate grid on OKLab's `a` and `b` axes, and its half extent (beyond every
/// sRGB colour's chroma).
const PALETTE_STEP: f32 = 0.01;
const PALETTE_HALF_STEPS: i32 = 40;

/// `n` clearly distinguishable colours in linear RGB, one per pad in index order.
///
/// Farthest-point sampling in OKLab (perceptually uniform, unlike HSV or RGB): the candidates are
/// the in-gamut colours of a grid at a few bright lightness levels, the first is the most
/// saturated, and each next one is the candidate farthest from all colours chosen so far. So every
/// prefix is as spread out as the greedy choice allows (thirty pads stay about 0.1 apart in OKLab,
/// several just-noticeable differences), a colour never resembles any earlier one, and adding pads
/// does not recolour the existing ones. Golden-angle hues at one chroma were tried first: the
/// sRGB gamut squeezes some hues so much that thirty of them came within 0.04. Past the few
/// thousand candidates colours repeat.
pub fn pad_palette(n: usize) -> Vec<[f32; 3]> {
    if n == 0 {
        return Vec::new();
    }
    let mut candidates: Vec<[f32; 3]> = Vec::new();
    for &l in &PALETTE_LIGHTNESS {
        for i in -PALETTE_HALF_STEPS..=PALETTE_HALF_STEPS {
            for j in -PALETTE_HALF_STEPS..=PALETTE_HALF_STEPS {
                let (a, b) = (i as f32 * PALETTE_STEP, j as f32 * PALETTE_STEP);
                let fits = oklab_to_linear(l, a, b).iter().all(|v| (0.0..=1.0).contains(v));
                if fits && a.hypot(b) >= PALETTE_MIN_CHROMA {
                    candidates.push([l, a, b]);
                }
            }
        }
    }
    let distance2 =
        |p: &[f32; 3], q: &[f32; 3]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
    // Ties resolve to the first candidate in grid order, so the palette is the same everywhere.
    let argmax = |score: &mut dyn Iterator<Item = f32>| {
        score
            .enumerate()
            .fold((0, f32::NEG_INFINITY), |best, (i, s)| if s > best.1 { (i, s) } else { best })
            .0
    };
    let first = argmax(&mut candidates.iter().map(|c| c[1].hypot(c[2])));
    let mut chosen = vec![first];
    let mut nearest: Vec<f32> = candidates.iter().map(|c| distance2(c, &candidates[first])).collect();
    while chosen.len() < n {
        let next = argmax(&mut nearest.iter().copied());
        chosen.push(next);
        for (d, c) in nearest.iter_mut().zip(&candidates) {
            *d = d.min(distance2(c, &candidates[next]));
        }
    }
    chosen
        .into_iter()
        .map(|k| {
            let [l, a, b] = candidates[k];
            oklab_to_linear(l, a, b).map(|v| v.clamp(0.0, 1.0))
        })
        .collect()
}

/// Stops of [`heat_color`] in linear RGB at evenly spaced `t`: dark blue, blue, cyan, green,
/// yellow, red. Luminance rises from the first stop to yellow, so "more motion" reads as
/// "brighter" up to the top of the scale, where red marks the maximum.
const HEAT_STOPS: [[f32; 3]; 6] = [
    [0.010, 0.015, 0.200],
    [0.030, 0.120, 0.850],
    [0.020, 0.550, 0.750],
    [0.150, 0.800, 0.120],
    [0.950, 0.800, 0.030],
    [0.900, 0.050, 0.020],
];

/// A heat colour in linear RGB for `t` in `[0, 1]`: dark blue at 0 (a static vertex), through
/// blue, cyan, green and yellow to red at 1. `t` is clamped; NaN counts as 0 so a vertex with no
/// meaningful value reads as static rather than as the maximum.
pub fn heat_color(t: f32) -> [f32; 3] {
    // `clamp` keeps NaN, so map it to the static end first.
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (HEAT_STOPS.len() - 1) as f32;
    let i = (x.floor() as usize).min(HEAT_STOPS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (HEAT_STOPS[i], HEAT_STOPS[i + 1]);
    // Weights rather than `a + (b − a) f`, so t = 1 gives the last stop exactly.
    [a[0] * (1.0 - f) + b[0] * f, a[1] * (1.0 - f) + b[1] * f, a[2] * (1.0 - f) + b[2] * f]
}

/// OKLab (Ottosson 2020) to linear sRGB, unclamped.
fn oklab_to_linear(l: f32, a: f32, b: f32) -> [f32; 3] {
    let l_ = l + 0.396_337_78 * a + 0.215_803_76 * b;
    let m_ = l - 0.105_561_346 * a - 0.063_854_17 * b;
    let s_ = l - 0.089_484_18 * a - 1.291_485_5 * b;
    let (l3, m3, s3) = (l_ * l_ * l_, m_ * m_ * m_, s_ * s_ * s_);
    [
        4.076_741_7 * l3 - 3.307_711_6 * m3 + 0.230_969_94 * s3,
        -1.268_438 * l3 + 2.609_757_4 * m3 - 0.341_319_38 * s3,
        -0.004_196_086_3 * l3 - 0.703_418_6 * m3 + 1.707_614_7 * s3,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Linear sRGB to OKLab, the inverse of [`oklab_to_linear`], to measure perceptual distance.
    fn linear_to_oklab(c: [f32; 3]) -> [f32; 3] {
        let l = (0.412_221_46 * c[0] + 0.536_302_1 * c[1] + 0.051_445_995 * c[2]).cbrt();
        let m = (0.211_903_5 * c[0] + 0.680_699_5 * c[1] + 0.107_396_96 * c[2]).cbrt();
        let s = (0.088_302_46 * c[0] + 0.281_718_84 * c[1] + 0.629_978_7 * c[2]).cbrt();
        [
            0.210_454_26 * l + 0.793_617_8 * m - 0.004_072_047 * s,
            1.977_998_5 * l - 2.428_592_2 * m + 0.450_593_7 * s,
            0.025_904_037 * l + 0.782_771_77 * m - 0.808_675_77 * s,
        ]
    }

    fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
        let (a, b) = (linear_to_oklab(a), linear_to_oklab(b));
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    fn luminance(c: [f32; 3]) -> f32 {
        0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
    }

    #[test]
    fn oklab_round_trips() {
        for c in [[0.2, 0.5, 0.9], [1.0, 1.0, 1.0], [0.9, 0.1, 0.05]] {
            let lab = linear_to_oklab(c);
            let back = oklab_to_linear(lab[0], lab[1], lab[2]);
            for k in 0..3 {
                assert!((back[k] - c[k]).abs() < 1e-3, "{c:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn palette_of_thirty_is_pairwise_distinct_bright_and_in_gamut() {
        let p = pad_palette(30);
        assert_eq!(p.len(), 30);
        let mut min = f32::INFINITY;
        for (i, a) in p.iter().enumerate() {
            assert!(a.iter().all(|v| (0.0..=1.0).contains(v)), "{i}: {a:?}");
            // Not too dark: OKLab lightness 0.62 is at least about 20 % luminance.
            assert!(luminance(*a) > 0.15, "{i}: {a:?}");
            for b in &p[i + 1..] {
                min = min.min(distance(*a, *b));
            }
        }
        // 0.08 in OKLab is several just-noticeable differences (about 0.02) apart.
        assert!(min > 0.08, "closest pair {min}");
        // A prefix is stable: adding pads does not recolour the existing ones.
        assert_eq!(pad_palette(5), p[..5]);
        assert!(pad_palette(0).is_empty());
    }

    #[test]
    fn heat_runs_from_dark_blue_to_red() {
        let cold = heat_color(0.0);
        assert!(cold[2] > cold[0] && cold[2] > cold[1], "{cold:?}");
        assert!(luminance(cold) < 0.05, "{cold:?}");
        let hot = heat_color(1.0);
        assert!(hot[0] > 2.0 * hot[1] && hot[0] > 2.0 * hot[2], "{hot:?}");
        // Luminance rises from the static end up to yellow.
        let mut last = luminance(cold);
        for k in 1..=80 {
            let l = luminance(heat_color(k as f32 / 100.0));
            assert!(l >= last, "t {k}%: {l} < {last}");
            last = l;
        }
        // The static end is the darkest point of the whole scale.
        for k in 1..=100 {
            assert!(luminance(heat_color(k as f32 / 100.0)) > luminance(cold));
        }
    }

    #[test]
    fn heat_clamps_and_maps_nan_to_static() {
        assert_eq!(heat_color(-3.0), heat_color(0.0));
        assert_eq!(heat_color(f32::NEG_INFINITY), heat_color(0.0));
        assert_eq!(heat_color(f32::NAN), heat_color(0.0));
        assert_eq!(heat_color(7.0), heat_color(1.0));
        assert_eq!(heat_color(f32::INFINITY), heat_color(1.0));
        assert_eq!(heat_color(1.0), HEAT_STOPS[5]);
        for k in 0..=100 {
            assert!(heat_color(k as f32 / 100.0).iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
        }
    }
}
