//! Similarity transforms (uniform scale, rotation, translation) and their
//! closed-form least-squares fit to point pairs (Horn 1987, unit quaternions,
//! with the least-squares scale of Umeyama 1991).

use glam::{DMat3, DQuat, DVec3};

/// `p ↦ scale · rotation · p + translation`, with `scale > 0` and a proper rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Uniform scale factor (> 0).
    pub scale: f64,
    /// Rotation (orthonormal, determinant +1).
    pub rotation: DMat3,
    /// Translation, in the destination frame's units.
    pub translation: DVec3,
}

impl Default for Similarity {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Similarity {
    /// The identity map.
    pub const IDENTITY: Self = Self { scale: 1.0, rotation: DMat3::IDENTITY, translation: DVec3::ZERO };

    /// Maps a point.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.scale * (self.rotation * p) + self.translation
    }

    /// Maps a direction (rotation and scale, no translation).
    pub fn apply_vector(&self, v: DVec3) -> DVec3 {
        self.scale * (self.rotation * v)
    }

    /// The inverse map.
    pub fn inverse(&self) -> Self {
        let rt = self.rotation.transpose();
        let s = 1.0 / self.scale;
        Self { scale: s, rotation: rt, translation: -(s * (rt * self.translation)) }
    }

    /// `next ∘ self`: first `self`, then `next`.
    pub fn then(&self, next: &Self) -> Self {
        Self {
            scale: self.scale * next.scale,
            rotation: next.rotation * self.rotation,
            translation: next.apply(self.translation),
        }
    }

    /// Whether every field is finite and the scale positive.
    pub fn is_valid(&self) -> bool {
        self.scale.is_finite()
            && self.scale > 0.0
            && self.translation.is_finite()
            && self.rotation.to_cols_array().iter().all(|c| c.is_finite())
    }
}

/// The similarity `S` minimising `Σ wᵢ |S(srcᵢ) − dstᵢ|²` (weights 1 when `None`).
///
/// Rotation by Horn's method (the eigenvector of the largest eigenvalue of the 4×4
/// quaternion matrix of the cross-covariance), so it is always proper (no reflection);
/// scale `Σ w dst'·R src' / Σ w |src'|²` (primes: centred), the least-squares scale for
/// that rotation. `None` when fewer than three pairs carry weight, the weighted source
/// points are (nearly) collinear, or an input is not finite.
pub fn fit_similarity(src: &[DVec3], dst: &[DVec3], weights: Option<&[f64]>) -> Option<Similarity> {
    fit(src, dst, weights, true)
}

/// As [`fit_similarity`] with the scale fixed to 1 (a rigid motion).
pub fn fit_rigid(src: &[DVec3], dst: &[DVec3], weights: Option<&[f64]>) -> Option<Similarity> {
    fit(src, dst, weights, false)
}

fn fit(src: &[DVec3], dst: &[DVec3], weights: Option<&[f64]>, with_scale: bool) -> Option<Similarity> {
    let n = src.len().min(dst.len());
    let w = |i: usize| weights.map_or(1.0, |w| w.get(i).copied().unwrap_or(0.0));
    let mut wsum = 0.0;
    let mut cs = DVec3::ZERO;
    let mut cd = DVec3::ZERO;
    let mut count = 0;
    for i in 0..n {
        let wi = w(i);
        if !(wi > 0.0) {
            continue;
        }
        if !src[i].is_finite() || !dst[i].is_finite() || !wi.is_finite() {
            return None;
        }
        wsum += wi;
        cs += wi * src[i];
        cd += wi * dst[i];
        count += 1;
    }
    if count < 3 || !(wsum > 0.0) {
        return None;
    }
    cs /= wsum;
    cd /= wsum;
    // Cross-covariance M[a][b] = Σ w s'_a d'_b and the source spread.
    let mut m = [[0.0f64; 3]; 3];
    let mut ss = 0.0;
    let mut scov = [[0.0f64; 3]; 3];
    for i in 0..n {
        let wi = w(i);
        if !(wi > 0.0) {
            continue;
        }
        let s = src[i] - cs;
        let d = dst[i] - cd;
        let (sa, da) = (s.to_array(), d.to_array());
        for a in 0..3 {
            for b in 0..3 {
                m[a][b] += wi * sa[a] * da[b];
                scov[a][b] += wi * sa[a] * sa[b];
            }
        }
        ss += wi * s.length_squared();
    }
    if !(ss > 0.0) {
        return None;
    }
    // Collinear sources leave the rotation about their line undetermined: the second
    // largest eigenvalue of their covariance vanishes.
    let (sev, _) = jacobi_eigen::<3>(scov);
    let mut sorted = sev;
    sorted.sort_by(|a, b| b.total_cmp(a));
    if sorted[1] <= 1e-12 * sorted[0] {
        return None;
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = m;
    let nmat = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let (values, vectors) = jacobi_eigen::<4>(nmat);
    let best = (0..4).max_by(|&a, &b| values[a].total_cmp(&values[b]))?;
    let q = [vectors[0][best], vectors[1][best], vectors[2][best], vectors[3][best]];
    let quat = DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize();
    let rotation = DMat3::from_quat(quat);
    let scale = if with_scale {
        let mut num = 0.0;
        for i in 0..n {
            let wi = w(i);
            if wi > 0.0 {
                num += wi * (dst[i] - cd).dot(rotation * (src[i] - cs));
            }
        }
        num / ss
    } else {
        1.0
    };
    if !(scale > 0.0) || !scale.is_finite() {
        return None;
    }
    let translation = cd - scale * (rotation * cs);
    let s = Similarity { scale, rotation, translation };
    s.is_valid().then_some(s)
}

/// Eigen-decomposition of a symmetric N×N matrix by cyclic Jacobi rotations:
/// `(eigenvalues, V)` with eigenvector `k` in column `k` of `V` (`V[row][k]`).
/// Converges quadratically; 64 sweeps are far more than N ≤ 4 needs.
pub(crate) fn jacobi_eigen<const N: usize>(mut a: [[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    let mut v = [[0.0; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _ in 0..64 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for i in 0..N {
            diag += a[i][i] * a[i][i];
            for j in 0..N {
                if i != j {
                    off += a[i][j] * a[i][j];
                }
            }
        }
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let (vkp, vkq) = (row[p], row[q]);
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut values = [0.0; N];
    for (i, value) in values.iter_mut().enumerate() {
        *value = a[i][i];
    }
    (values, v)
}

/// The 24 proper rotations that map coordinate axes to coordinate axes (signed
/// permutation matrices of determinant +1), identity first.
pub fn axis_rotations() -> Vec<DMat3> {
    let mut out = vec![DMat3::IDENTITY];
    let perms = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    for perm in perms {
        for signs in 0..8u32 {
            let mut cols = [DVec3::ZERO; 3];
            for (k, col) in cols.iter_mut().enumerate() {
                let mut e = DVec3::ZERO;
                e[perm[k]] = if signs & (1 << k) != 0 { -1.0 } else { 1.0 };
                *col = e;
            }
            let m = DMat3::from_cols(cols[0], cols[1], cols[2]);
            if m.determinant() > 0.0 && m != DMat3::IDENTITY {
                out.push(m);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn random_rotation(rng: &mut SplitMix64) -> DMat3 {
        let q = DQuat::from_xyzw(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        )
        .normalize();
        DMat3::from_quat(q)
    }

    #[test]
    fn fit_recovers_a_known_similarity_to_rounding() {
        let mut rng = SplitMix64::new(7);
        for _ in 0..20 {
            let truth = Similarity {
                scale: rng.range(0.001, 100.0),
                rotation: random_rotation(&mut rng),
                translation: DVec3::new(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)),
            };
            let src: Vec<DVec3> = (0..12)
                .map(|_| DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)))
                .collect();
            let dst: Vec<DVec3> = src.iter().map(|&p| truth.apply(p)).collect();
            let fit = fit_similarity(&src, &dst, None).expect("fit");
            assert!(
                (fit.scale - truth.scale).abs() <= 1e-12 * truth.scale,
                "{} vs {}",
                fit.scale,
                truth.scale
            );
            let r =
                (fit.rotation - truth.rotation).to_cols_array().iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(r < 1e-12, "rotation error {r}");
            for &p in &src {
                assert!((fit.apply(p) - truth.apply(p)).length() < 1e-11 * (1.0 + truth.scale));
            }
            let back = fit.inverse().then(&fit);
            assert!((back.apply(DVec3::ONE) - DVec3::ONE).length() < 1e-9);
        }
    }

    #[test]
    fn collinear_or_too_few_points_give_none() {
        let line: Vec<DVec3> = (0..5).map(|i| DVec3::new(i as f64, 2.0 * i as f64, 0.0)).collect();
        assert!(fit_similarity(&line, &line, None).is_none());
        let two = [DVec3::ZERO, DVec3::X];
        assert!(fit_similarity(&two, &two, None).is_none());
        let tri = [DVec3::ZERO, DVec3::X, DVec3::Y];
        assert!(fit_similarity(&tri, &[DVec3::ZERO, DVec3::NAN, DVec3::Y], None).is_none());
    }

    #[test]
    fn there_are_24_distinct_axis_rotations() {
        let all = axis_rotations();
        assert_eq!(all.len(), 24);
        for (i, a) in all.iter().enumerate() {
            assert!((a.determinant() - 1.0).abs() < 1e-15);
            for b in &all[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }
}
