//! Head frame detection: units, orientation and placement of a target head as the
//! similarity that maps it onto the template (multi-start, trimmed, two-way
//! similarity ICP), or from landmarks.

use glam::DVec3;

use super::similarity::{axis_rotations, fit_similarity, jacobi_eigen, Similarity};
use super::{check_target, HeadFrame, RegisterError, RegisterParams, RegisterStage};
use crate::hausdorff::TriangleBvh;
use crate::mesh::TriMesh;
use crate::rng::SplitMix64;

/// Fraction of the closest pairs kept in each direction of the trimmed ICP.
const TRIM: f64 = 0.8;

/// Area-weighted centroid and RMS radius of a mesh's surface (triangle centroids).
pub(crate) fn area_moments(mesh: &TriMesh) -> (DVec3, f64) {
    let mut area = 0.0;
    let mut centroid = DVec3::ZERO;
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
        let w = 0.5 * (b - a).cross(c - a).length();
        area += w;
        centroid += w * (a + b + c) / 3.0;
    }
    if !(area > 0.0) {
        return (DVec3::ZERO, 0.0);
    }
    centroid /= area;
    let mut r2 = 0.0;
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
        let w = 0.5 * (b - a).cross(c - a).length();
        // Second moment of a triangle about a point: mean of the corners' and the
        // centroid's squared distances is exact for the vertex-rule quadrature used here.
        let m = ((a - centroid).length_squared()
            + (b - centroid).length_squared()
            + (c - centroid).length_squared())
            / 3.0;
        r2 += w * m;
    }
    (centroid, (r2 / area).sqrt())
}

/// Principal axes (columns, by decreasing spread) and the standard deviations along
/// them of a mesh's vertices that some triangle uses.
pub(crate) fn principal_extents(mesh: &TriMesh) -> ([DVec3; 3], [f64; 3]) {
    let mut used = vec![false; mesh.positions.len()];
    for t in &mesh.triangles {
        for &v in t {
            if let Some(u) = used.get_mut(v as usize) {
                *u = true;
            }
        }
    }
    let points: Vec<DVec3> = mesh.positions.iter().zip(&used).filter(|(_, &u)| u).map(|(p, _)| *p).collect();
    let n = points.len().max(1) as f64;
    let mean = points.iter().fold(DVec3::ZERO, |s, &p| s + p) / n;
    let mut cov = [[0.0; 3]; 3];
    for p in &points {
        let d = (*p - mean).to_array();
        for a in 0..3 {
            for b in 0..3 {
                cov[a][b] += d[a] * d[b] / n;
            }
        }
    }
    let (values, vectors) = jacobi_eigen::<3>(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    let axes = order.map(|k| DVec3::new(vectors[0][k], vectors[1][k], vectors[2][k]));
    let sd = order.map(|k| values[k].max(0.0).sqrt());
    (axes, sd)
}

/// `n` points spread over a mesh's surface with probability proportional to area
/// (stratified along the cumulative area, seeded).
pub(crate) fn surface_samples(mesh: &TriMesh, n: usize, seed: u64) -> Vec<DVec3> {
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0;
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
        total += 0.5 * (b - a).cross(c - a).length();
        cumulative.push(total);
    }
    if !(total > 0.0) || n == 0 {
        return Vec::new();
    }
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|k| {
            let r = (k as f64 + rng.next_f64()) / n as f64 * total;
            let i = cumulative.partition_point(|&c| c < r).min(mesh.triangles.len() - 1);
            let [a, b, c] = mesh.triangles[i].map(|v| mesh.positions[v as usize]);
            let (u, v) = (rng.next_f64(), rng.next_f64());
            let su = u.sqrt();
            a * (1.0 - su) + b * (su * (1.0 - v)) + c * (su * v)
        })
        .collect()
}

/// What the similarity ICP works on: both surfaces' samples and hierarchies.
pub(crate) struct FrameProblem<'a> {
    pub target_bvh: &'a TriangleBvh,
    pub template_bvh: &'a TriangleBvh,
    pub target_samples: Vec<DVec3>,
    pub template_samples: Vec<DVec3>,
    /// (target point, template point) pairs from landmarks, and the weight of each.
    pub landmarks: Vec<(DVec3, DVec3)>,
    pub landmark_weight: f64,
}

/// The `TRIM` quantile of `d` (the largest kept distance).
fn trim_limit(d: &[f64]) -> f64 {
    if d.is_empty() {
        return 0.0;
    }
    let mut s = d.to_vec();
    let k = ((TRIM * s.len() as f64) as usize).min(s.len() - 1);
    let (_, v, _) = s.select_nth_unstable_by(k, |a, b| a.total_cmp(b));
    *v
}

impl FrameProblem<'_> {
    /// Pairs and distances (template frame) under `s`: forward (template samples to
    /// the target) then backward (target samples to the template).
    fn pairs(&self, s: &Similarity) -> (Vec<DVec3>, Vec<DVec3>, Vec<f64>, usize) {
        let inv = s.inverse();
        let mut src = Vec::with_capacity(self.template_samples.len() + self.target_samples.len());
        let mut dst = Vec::with_capacity(src.capacity());
        let mut dist = Vec::with_capacity(src.capacity());
        for &p in &self.template_samples {
            let q = self.target_bvh.closest_point(inv.apply(p)).point;
            src.push(q);
            dst.push(p);
            dist.push((s.apply(q) - p).length());
        }
        let forward = src.len();
        for &r in &self.target_samples {
            let m = s.apply(r);
            let t = self.template_bvh.closest_point(m);
            src.push(r);
            dst.push(t.point);
            dist.push(t.distance);
        }
        (src, dst, dist, forward)
    }

    /// The robust residual under `s`: the mean of the trimmed mean distances of the
    /// two directions (template frame).
    pub fn residual(&self, s: &Similarity) -> f64 {
        let (_, _, dist, forward) = self.pairs(s);
        trimmed_mean(&dist[..forward]) * 0.5 + trimmed_mean(&dist[forward..]) * 0.5
    }

    /// `iterations` steps of trimmed two-way similarity ICP from `s`.
    pub fn icp(&self, mut s: Similarity, iterations: usize) -> Similarity {
        for _ in 0..iterations {
            let (mut src, mut dst, dist, forward) = self.pairs(&s);
            let lf = trim_limit(&dist[..forward]);
            let lb = trim_limit(&dist[forward..]);
            let mut w: Vec<f64> = dist
                .iter()
                .enumerate()
                .map(|(i, &d)| if d <= if i < forward { lf } else { lb } { 1.0 } else { 0.0 })
                .collect();
            for &(a, b) in &self.landmarks {
                src.push(a);
                dst.push(b);
                w.push(self.landmark_weight);
            }
            match fit_similarity(&src, &dst, Some(&w)) {
                Some(next) => {
                    let moved = (next.scale / s.scale - 1.0).abs()
                        + (next.rotation - s.rotation)
                            .to_cols_array()
                            .iter()
                            .fold(0.0f64, |m, x| m.max(x.abs()));
                    s = next;
                    if moved < 1e-13 {
                        break;
                    }
                }
                None => break,
            }
        }
        s
    }
}

fn trimmed_mean(d: &[f64]) -> f64 {
    if d.is_empty() {
        return 0.0;
    }
    let limit = trim_limit(d);
    let (sum, n) = d.iter().filter(|&&x| x <= limit).fold((0.0, 0usize), |(s, n), &x| (s + x, n + 1));
    sum / n.max(1) as f64
}

/// Detects the similarity mapping `target`'s frame to `template`'s: multi-start
/// similarity ICP from the 24 axis-aligned orientations (centroids matched, scale from
/// the RMS radii), the best start by robust residual refined.
///
/// Errors: the target is invalid, too small or flat, or no orientation fits
/// ([`RegisterError::NoFace`]).
pub fn detect_head_frame(
    target: &TriMesh,
    template: &TriMesh,
    params: &RegisterParams,
) -> Result<HeadFrame, RegisterError> {
    check_target(target)?;
    let target_bvh = TriangleBvh::new(target)?;
    frame_with_landmarks(target, &target_bvh, template, &[], params, &mut |_, _| {})
}

/// The frame from landmark pairs `(target point, template point)` when three or more
/// are given, refined by ICP with them; otherwise the multi-start search (with any
/// landmarks pulling in the refinement).
pub(crate) fn frame_with_landmarks(
    target: &TriMesh,
    target_bvh: &TriangleBvh,
    template: &TriMesh,
    landmarks: &[(DVec3, DVec3)],
    params: &RegisterParams,
    progress: &mut dyn FnMut(RegisterStage, f64),
) -> Result<HeadFrame, RegisterError> {
    let template_bvh = TriangleBvh::new(template).map_err(|e| RegisterError::Template(e.to_string()))?;
    let (tc, tr) = area_moments(template);
    let (gc, gr) = area_moments(target);
    if !(tr > 0.0) || !(gr > 0.0) {
        return Err(RegisterError::Flat { percent: 0.0 });
    }
    let n = params.frame_samples.max(16);
    let mut problem = FrameProblem {
        target_bvh,
        template_bvh: &template_bvh,
        target_samples: surface_samples(target, n, 0x7a46),
        template_samples: surface_samples(template, n, 0x7e3b),
        landmarks: landmarks.to_vec(),
        landmark_weight: (2 * n) as f64 / landmarks.len().max(1) as f64,
    };
    let best = if landmarks.len() >= 3 {
        let (src, dst): (Vec<DVec3>, Vec<DVec3>) = landmarks.iter().copied().unzip();
        fit_similarity(&src, &dst, None)
            .ok_or(RegisterError::DegenerateLandmarks { count: landmarks.len() })?
    } else {
        let starts = axis_rotations();
        let mut best: Option<(f64, Similarity)> = None;
        let s0 = tr / gr;
        for (k, r) in starts.iter().enumerate() {
            let start = Similarity { scale: s0, rotation: *r, translation: tc - s0 * (*r * gc) };
            let s = problem.icp(start, params.frame_iterations);
            let e = problem.residual(&s);
            if best.is_none_or(|(b, _)| e < b) {
                best = Some((e, s));
            }
            progress(RegisterStage::Frame, 0.8 * (k + 1) as f64 / starts.len() as f64);
        }
        match best {
            Some((_, s)) => s,
            None => {
                return Err(RegisterError::NoFace { residual_percent: f64::INFINITY, limit_percent: 0.0 })
            }
        }
    };
    // Refine on denser samples.
    problem.target_samples = surface_samples(target, 4 * n, 0x51ed);
    problem.template_samples = surface_samples(template, 4 * n, 0x9e37);
    problem.landmark_weight = (8 * n) as f64 / landmarks.len().max(1) as f64;
    let refined = problem.icp(best, params.frame_refine_iterations);
    let residual = problem.residual(&refined);
    let limit = params.max_frame_residual * tr;
    if !(residual <= limit) || !refined.is_valid() {
        return Err(RegisterError::NoFace {
            residual_percent: 100.0 * residual / tr,
            limit_percent: 100.0 * params.max_frame_residual,
        });
    }
    Ok(HeadFrame::from_similarity(refined, residual))
}
