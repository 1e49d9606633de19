//! ARKit-style weights of a pose: the closest mix of a face's expression units
//! (its morph targets, e.g. the 52 ARKit blendshapes) to a displacement,
//!
//! `min_w ‖Σ_i w_i U_i − D‖²  subject to  0 ≤ w_i ≤ 1`,
//!
//! a bounded-variable least-squares problem. It is solved on the normal equations
//! `G = UᵀU`, `c = UᵀD` (m × m, m the number of units, independent of the vertex
//! count) by cyclic coordinate descent — each step minimises exactly over one weight
//! and clamps it to [0, 1], which converges for any positive semi-definite `G` — and
//! then polished by an active-set step: the free weights (strictly inside the box)
//! are solved exactly with the bound ones fixed, and the result is kept if it stays
//! in the box and lowers the objective. Iteration-bounded; pure.

use glam::DVec3;

/// Why a fit cannot be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum UnitFitError {
    /// A unit or the target has another vertex count than the first unit.
    #[error("{what} has {count} vertices, expected {expected}")]
    Count {
        /// `target` or `unit <i>`.
        what: String,
        /// Its count.
        count: usize,
        /// The expected count.
        expected: usize,
    },
    /// A non-finite offset.
    #[error("{0} has a non-finite offset")]
    NonFinite(String),
    /// Finite offsets so large that their products overflow (|offset| ≳ 1e150).
    #[error("the offsets are too large to fit (their products overflow)")]
    Overflow,
}

/// Bounds of the solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitFitParams {
    /// Most coordinate-descent sweeps.
    pub max_sweeps: usize,
    /// Stop when no weight changes by more than this in a sweep.
    pub tolerance: f64,
}

impl Default for UnitFitParams {
    fn default() -> Self {
        Self { max_sweeps: 20_000, tolerance: 1e-12 }
    }
}

/// The fitted mix.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitFit {
    /// One weight per unit, in [0, 1].
    pub weights: Vec<f64>,
    /// RMS over vertices of `|Σ w_i U_i − D|` (the target's units, e.g. metres).
    pub residual_rms: f64,
    /// Largest `|Σ w_i U_i − D|` over vertices.
    pub residual_max: f64,
    /// RMS over vertices of `|D|` (the residual of all weights 0).
    pub target_rms: f64,
    /// Coordinate-descent sweeps made.
    pub sweeps: usize,
}

fn check(units: &[Vec<DVec3>], target: &[DVec3]) -> Result<(), UnitFitError> {
    let n = target.len();
    if target.iter().any(|d| !d.is_finite()) {
        return Err(UnitFitError::NonFinite("target".into()));
    }
    for (i, u) in units.iter().enumerate() {
        if u.len() != n {
            return Err(UnitFitError::Count { what: format!("unit {i}"), count: u.len(), expected: n });
        }
        if u.iter().any(|d| !d.is_finite()) {
            return Err(UnitFitError::NonFinite(format!("unit {i}")));
        }
    }
    Ok(())
}

/// `½ wᵀGw − cᵀw`.
fn objective(g: &[Vec<f64>], c: &[f64], w: &[f64]) -> f64 {
    let mut f = 0.0;
    for i in 0..w.len() {
        let gw: f64 = g[i].iter().zip(w).map(|(a, b)| a * b).sum();
        f += 0.5 * w[i] * gw - c[i] * w[i];
    }
    f
}

/// Solves `A x = b` for symmetric positive definite `A` (Cholesky); `None` if it is not.
fn cholesky_solve(a: &[Vec<f64>], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    let mut l = vec![vec![0.0; n]; n];
    let scale = (0..n).map(|i| a[i][i].abs()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s <= 1e-13 * scale {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = vec![0.0; n];
    for i in 0..n {
        y[i] = (b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        x[i] = (y[i] - (i + 1..n).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    Some(x)
}

/// The weights in [0, 1] of `units` (each an offset per vertex) whose sum is closest
/// to `target` (an offset per vertex), in the least-squares sense over all vertices.
/// A unit that moves nothing gets weight 0.
pub fn fit_units(
    units: &[Vec<DVec3>],
    target: &[DVec3],
    params: &UnitFitParams,
) -> Result<UnitFit, UnitFitError> {
    check(units, target)?;
    let m = units.len();
    let mut g = vec![vec![0.0; m]; m];
    let mut c = vec![0.0; m];
    for i in 0..m {
        c[i] = units[i].iter().zip(target).map(|(u, d)| u.dot(*d)).sum();
        for j in 0..=i {
            let v: f64 = units[i].iter().zip(&units[j]).map(|(a, b)| a.dot(*b)).sum();
            g[i][j] = v;
            g[j][i] = v;
        }
    }
    if c.iter().chain(g.iter().flatten()).any(|v| !v.is_finite()) {
        return Err(UnitFitError::Overflow);
    }
    let mut w = vec![0.0; m];
    let mut sweeps = 0;
    while sweeps < params.max_sweeps {
        sweeps += 1;
        let mut change: f64 = 0.0;
        for i in 0..m {
            if g[i][i] <= 0.0 {
                continue;
            }
            let rest: f64 = (0..m).filter(|&j| j != i).map(|j| g[i][j] * w[j]).sum();
            let next = ((c[i] - rest) / g[i][i]).clamp(0.0, 1.0);
            change = change.max((next - w[i]).abs());
            w[i] = next;
        }
        if change <= params.tolerance {
            break;
        }
    }
    // Active-set polish: the free weights solved exactly, the bound ones fixed.
    let free: Vec<usize> = (0..m).filter(|&i| g[i][i] > 0.0 && w[i] > 1e-9 && w[i] < 1.0 - 1e-9).collect();
    if !free.is_empty() {
        let a: Vec<Vec<f64>> = free.iter().map(|&i| free.iter().map(|&j| g[i][j]).collect()).collect();
        let b: Vec<f64> = free
            .iter()
            .map(|&i| c[i] - (0..m).filter(|j| !free.contains(j)).map(|j| g[i][j] * w[j]).sum::<f64>())
            .collect();
        if let Some(x) = cholesky_solve(&a, &b) {
            if x.iter().all(|v| (0.0..=1.0).contains(v)) {
                let mut polished = w.clone();
                for (k, &i) in free.iter().enumerate() {
                    polished[i] = x[k];
                }
                if objective(&g, &c, &polished) <= objective(&g, &c, &w) {
                    w = polished;
                }
            }
        }
    }
    let n = target.len().max(1) as f64;
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    let mut target_sum = 0.0;
    for (v, d) in target.iter().enumerate() {
        let mix: DVec3 = units.iter().zip(&w).map(|(u, &wi)| u[v] * wi).sum();
        let r = (mix - *d).length();
        sum += r * r;
        max = max.max(r);
        target_sum += d.length_squared();
    }
    Ok(UnitFit {
        weights: w,
        residual_rms: (sum / n).sqrt(),
        residual_max: max,
        target_rms: (target_sum / n).sqrt(),
        sweeps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn basis(m: usize, n: usize, seed: u64) -> Vec<Vec<DVec3>> {
        let mut rng = SplitMix64::new(seed);
        (0..m)
            .map(|_| {
                (0..n)
                    .map(|_| DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)))
                    .collect()
            })
            .collect()
    }

    fn mix(units: &[Vec<DVec3>], w: &[f64]) -> Vec<DVec3> {
        (0..units[0].len()).map(|v| units.iter().zip(w).map(|(u, &wi)| u[v] * wi).sum()).collect()
    }

    #[test]
    fn an_exact_mix_inside_the_box_is_recovered() {
        let units = basis(12, 300, 7);
        let truth = [0.0, 1.0, 0.25, 0.5, 0.0, 0.9, 0.1, 0.0, 0.75, 0.33, 1.0, 0.6];
        let fit = fit_units(&units, &mix(&units, &truth), &UnitFitParams::default()).expect("fits");
        for (w, t) in fit.weights.iter().zip(truth) {
            assert!((w - t).abs() < 1e-9, "{w} vs {t}");
        }
        assert!(fit.residual_rms < 1e-9 && fit.target_rms > 0.1, "{fit:?}");
    }

    #[test]
    fn weights_outside_the_box_are_clamped_to_the_constrained_optimum() {
        // Orthogonal units: the constrained optimum is the clamped unconstrained one.
        let n = 30;
        let unit =
            |k: usize| (0..n).map(|v| if v % 3 == k { DVec3::X } else { DVec3::ZERO }).collect::<Vec<_>>();
        let units = vec![unit(0), unit(1), unit(2), vec![DVec3::ZERO; n]];
        let target = mix(&units[..3], &[1.7, -0.4, 0.3]);
        let fit = fit_units(&units, &target, &UnitFitParams::default()).expect("fits");
        let expected = [1.0, 0.0, 0.3, 0.0];
        for (w, e) in fit.weights.iter().zip(expected) {
            assert!((w - e).abs() < 1e-12, "{:?}", fit.weights);
        }
        // Residual: 0.7 on a third of the vertices, 0.4 on another third.
        let rms = ((0.7f64.powi(2) + 0.4f64.powi(2)) / 3.0).sqrt();
        assert!((fit.residual_rms - rms).abs() < 1e-12 && (fit.residual_max - 0.7).abs() < 1e-12);
    }

    #[test]
    fn correlated_units_satisfy_the_optimality_conditions() {
        // Left/right-like pairs that overlap; a target with noise: check KKT.
        let mut units = basis(8, 200, 11);
        for k in 0..4 {
            let twin: Vec<DVec3> =
                units[2 * k].iter().zip(&units[2 * k + 1]).map(|(a, b)| *a * 0.8 + *b * 0.2).collect();
            units[2 * k + 1] = twin;
        }
        let mut rng = SplitMix64::new(3);
        let target: Vec<DVec3> = mix(&units, &[0.5, 0.2, 1.2, 0.0, -0.3, 0.7, 0.4, 0.4])
            .into_iter()
            .map(|d| d + DVec3::new(rng.range(-0.05, 0.05), rng.range(-0.05, 0.05), 0.0))
            .collect();
        let fit = fit_units(&units, &target, &UnitFitParams::default()).expect("fits");
        let residual: Vec<DVec3> =
            mix(&units, &fit.weights).iter().zip(&target).map(|(a, b)| *a - *b).collect();
        for (i, u) in units.iter().enumerate() {
            let grad: f64 = u.iter().zip(&residual).map(|(a, r)| a.dot(*r)).sum();
            let w = fit.weights[i];
            assert!((0.0..=1.0).contains(&w));
            if w > 1e-9 && w < 1.0 - 1e-9 {
                assert!(grad.abs() < 1e-6, "free weight {i}: gradient {grad}");
            } else if w <= 1e-9 {
                assert!(grad > -1e-6, "weight {i} at 0 would decrease: {grad}");
            } else {
                assert!(grad < 1e-6, "weight {i} at 1 would increase: {grad}");
            }
        }
    }

    #[test]
    fn bad_input_is_typed() {
        let units = basis(2, 5, 1);
        assert!(matches!(
            fit_units(&units, &[DVec3::ZERO; 4], &UnitFitParams::default()),
            Err(UnitFitError::Count { .. })
        ));
        let mut t = vec![DVec3::ZERO; 5];
        t[2].x = f64::NAN;
        assert!(matches!(fit_units(&units, &t, &UnitFitParams::default()), Err(UnitFitError::NonFinite(_))));
        // Finite but huge: the normal equations overflow; an error, not NaN weights.
        let huge: Vec<Vec<DVec3>> = units.iter().map(|u| u.iter().map(|d| *d * 1e200).collect()).collect();
        let target = mix(&huge, &[0.5, 0.5]);
        assert_eq!(fit_units(&huge, &target, &UnitFitParams::default()), Err(UnitFitError::Overflow));
    }

    #[test]
    fn the_sweep_bound_holds_and_gives_weights_in_the_box() {
        let units = basis(8, 200, 11);
        let target = mix(&units, &[0.5, 0.2, 1.2, 0.0, -0.3, 0.7, 0.4, 0.4]);
        // A negative tolerance is never met: every run goes to its bound.
        for max_sweeps in [0, 1, 3, 50] {
            let params = UnitFitParams { max_sweeps, tolerance: -1.0 };
            let fit = fit_units(&units, &target, &params).expect("fits");
            assert_eq!(fit.sweeps, max_sweeps);
            assert!(fit.weights.iter().all(|w| (0.0..=1.0).contains(w)), "{:?}", fit.weights);
            // The bounded result: never worse than all weights 0.
            assert!(fit.residual_rms.is_finite() && fit.residual_rms <= fit.target_rms, "{fit:?}");
        }
        let zero =
            fit_units(&units, &target, &UnitFitParams { max_sweeps: 0, tolerance: 0.0 }).expect("fits");
        assert!(
            zero.weights.iter().all(|&w| w == 0.0) && (zero.residual_rms - zero.target_rms).abs() < 1e-12
        );
        let default = fit_units(&units, &target, &UnitFitParams::default()).expect("fits");
        assert!(default.sweeps < UnitFitParams::default().max_sweeps, "converges before the bound");
    }
}
