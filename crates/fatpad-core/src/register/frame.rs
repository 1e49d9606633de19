//! Head frame detection: units, orientation and placement of a target head as the
//! similarity that maps it onto the template (multi-start, trimmed, two-way
//! similarity ICP), or from landmarks.

use std::ops::ControlFlow;

use glam::DVec3;

use super::similarity::{axis_rotations, fit_similarity, jacobi_eigen, Similarity};
use super::{check_target, go_on, HeadFrame, RegisterError, RegisterParams, RegisterStage};
use crate::hausdorff::TriangleBvh;
use crate::mesh::TriMesh;
use crate::rng::SplitMix64;

/// Fraction of the closest pairs kept in each direction of the trimmed ICP.
const TRIM: f64 = 0.8;

/// Similarity ICP steps every one of the 24 starts gets before the search keeps
/// only the [`FRAME_SURVIVORS`] best (by robust residual) for the remaining steps.
const FRAME_EARLY_ITERATIONS: usize = 2;

/// Starts that go on after [`FRAME_EARLY_ITERATIONS`].
const FRAME_SURVIVORS: usize = 4;

/// The refinement stops once a step changes the scale and the rotation's entries by
/// less than this (relative; about 10 nm on a head).
const REFINE_TOLERANCE: f64 = 1e-7;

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
    surface_samples_on(mesh, n, seed).into_iter().map(|(p, _)| p).collect()
}

/// As [`surface_samples`], with the triangle of each sample.
pub(crate) fn surface_samples_on(mesh: &TriMesh, n: usize, seed: u64) -> Vec<(DVec3, u32)> {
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
            (a * (1.0 - su) + b * (su * (1.0 - v)) + c * (su * v), i as u32)
        })
        .collect()
}

/// What the similarity ICP works on: both surfaces' samples and hierarchies.
pub(crate) struct FrameProblem<'a> {
    pub target_bvh: &'a TriangleBvh,
    pub template_bvh: &'a TriangleBvh,
    pub target_samples: Vec<DVec3>,
    pub template_samples: Vec<DVec3>,
    /// The template triangle of each template sample.
    pub template_sample_triangles: Vec<u32>,
    /// Unit normal of each template triangle.
    pub template_normals: Vec<DVec3>,
    /// (target point, template point) pairs from landmarks, and the weight of each.
    pub landmarks: Vec<(DVec3, DVec3)>,
    pub landmark_weight: f64,
}

/// Each sample's last closest triangle (forward samples, then backward), where the
/// next query starts: ICP moves the samples a little per step.
#[derive(Clone, Debug, Default)]
pub(crate) struct Hints(Vec<Option<u32>>);

impl Hints {
    fn resize(&mut self, n: usize) {
        if self.0.len() != n {
            self.0 = vec![None; n];
        }
    }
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
    /// `hints` holds each sample's last closest triangle (forward then backward; a
    /// start for the queries, updated).
    fn pairs(&self, s: &Similarity, hints: &mut Hints) -> (Vec<DVec3>, Vec<DVec3>, Vec<f64>, usize) {
        let inv = s.inverse();
        let mut src = Vec::with_capacity(self.template_samples.len() + self.target_samples.len());
        let mut dst = Vec::with_capacity(src.capacity());
        let mut dist = Vec::with_capacity(src.capacity());
        hints.resize(self.template_samples.len() + self.target_samples.len());
        for (k, &p) in self.template_samples.iter().enumerate() {
            let hit = self.target_bvh.closest_point_hinted(inv.apply(p), hints.0[k]);
            hints.0[k] = Some(hit.triangle);
            let q = hit.point;
            src.push(q);
            dst.push(p);
            dist.push((s.apply(q) - p).length());
        }
        let forward = src.len();
        for (k, &r) in self.target_samples.iter().enumerate() {
            let m = s.apply(r);
            let t = self.template_bvh.closest_point_hinted(m, hints.0[forward + k]);
            hints.0[forward + k] = Some(t.triangle);
            src.push(r);
            dst.push(t.point);
            dist.push(t.distance);
        }
        (src, dst, dist, forward)
    }

    /// The robust residual under `s`: the mean of the trimmed mean distances of the
    /// two directions (template frame).
    /// `hints`: the samples' last closest triangles (updated).
    fn residual_hinted(&self, s: &Similarity, hints: &mut Hints) -> f64 {
        let (_, _, dist, forward) = self.pairs(s, hints);
        trimmed_mean(&dist[..forward]) * 0.5 + trimmed_mean(&dist[forward..]) * 0.5
    }

    /// What picks the orientation among the search's survivors: the robust residual
    /// averaged with the untrimmed mean distance (both directions). The trimmed
    /// residual alone cannot see a small feature such as the nose (its distances are in
    /// the trimmed 20 %), so on a head nearly symmetric front to back the right way
    /// round and back to front tie and either could win; the untrimmed mean counts
    /// the nose and breaks the tie.
    fn selection_residual(&self, s: &Similarity, hints: &mut Hints) -> f64 {
        let (_, _, dist, forward) = self.pairs(s, hints);
        let mean = |d: &[f64]| d.iter().sum::<f64>() / d.len().max(1) as f64;
        let (fwd, back) = dist.split_at(forward);
        0.25 * (trimmed_mean(fwd) + trimmed_mean(back) + mean(fwd) + mean(back))
    }

    /// The trimmed mean distance of the target's samples to the template under `s`.
    fn target_residual(&self, s: &Similarity, hints: &mut Hints) -> f64 {
        let (_, _, dist, forward) = self.pairs(s, hints);
        trimmed_mean(&dist[forward..])
    }

    /// `iterations` steps of trimmed two-way similarity ICP from `s`, stopping once a
    /// step changes the scale and the rotation's entries by less than `tolerance`.
    /// `tick` is called before every step; `Break` stops with [`RegisterError::Cancelled`].
    pub fn icp_until(
        &self,
        mut s: Similarity,
        iterations: usize,
        tolerance: f64,
        hints: &mut Hints,
        tick: &mut dyn FnMut() -> ControlFlow<()>,
    ) -> Result<Similarity, RegisterError> {
        for _ in 0..iterations {
            go_on(tick())?;
            let (mut src, mut dst, dist, forward) = self.pairs(&s, hints);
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
                    if moved < tolerance {
                        break;
                    }
                }
                None => break,
            }
        }
        Ok(s)
    }

    /// `iterations` steps of trimmed two-way point-to-plane similarity ICP from `s`
    /// (template normals; a linearised 7-parameter step: scale, rotation, translation
    /// about the moving points' centroid). Converges quadratically on surfaces that
    /// match, where point-to-point ICP creeps. `tick` as in [`FrameProblem::icp_until`].
    pub fn icp_point_to_plane(
        &self,
        mut s: Similarity,
        iterations: usize,
        hints: &mut Hints,
        tick: &mut dyn FnMut() -> ControlFlow<()>,
    ) -> Result<Similarity, RegisterError> {
        hints.resize(self.template_samples.len() + self.target_samples.len());
        let forward_hints = self.template_samples.len();
        for _ in 0..iterations {
            go_on(tick())?;
            let inv = s.inverse();
            // (moving point y in the template frame, fixed point d, normal n at d)
            let mut rows: Vec<(DVec3, DVec3, DVec3)> =
                Vec::with_capacity(self.template_samples.len() + self.target_samples.len());
            for (k, &p) in self.template_samples.iter().enumerate() {
                let hit = self.target_bvh.closest_point_hinted(inv.apply(p), hints.0[k]);
                hints.0[k] = Some(hit.triangle);
                let q = hit.point;
                let n = self.template_normals[self.template_sample_triangles[k] as usize];
                rows.push((s.apply(q), p, n));
            }
            let forward = rows.len();
            for (k, &r) in self.target_samples.iter().enumerate() {
                let y = s.apply(r);
                let t = self.template_bvh.closest_point_hinted(y, hints.0[forward_hints + k]);
                hints.0[forward_hints + k] = Some(t.triangle);
                rows.push((y, t.point, self.template_normals[t.triangle as usize]));
            }
            let dist: Vec<f64> = rows.iter().map(|(y, d, _)| (*y - *d).length()).collect();
            let lf = trim_limit(&dist[..forward]);
            let lb = trim_limit(&dist[forward..]);
            let kept: Vec<usize> =
                (0..rows.len()).filter(|&i| dist[i] <= if i < forward { lf } else { lb }).collect();
            if kept.len() < 7 {
                break;
            }
            let c = kept.iter().fold(DVec3::ZERO, |a, &i| a + rows[i].0) / kept.len() as f64;
            let mut a = [[0.0f64; 7]; 7];
            let mut b = [0.0f64; 7];
            let mut add = |j: [f64; 7], r: f64, w: f64| {
                for u in 0..7 {
                    b[u] += w * j[u] * r;
                    for v in 0..7 {
                        a[u][v] += w * j[u] * j[v];
                    }
                }
            };
            for &i in &kept {
                let (y, d, n) = rows[i];
                let v = y - c;
                let x = v.cross(n);
                add([n.dot(v), x.x, x.y, x.z, n.x, n.y, n.z], n.dot(d - y), 1.0);
            }
            for &(t, d) in &self.landmarks {
                let y = s.apply(t);
                let v = y - c;
                for e in [DVec3::X, DVec3::Y, DVec3::Z] {
                    let x = v.cross(e);
                    add([e.dot(v), x.x, x.y, x.z, e.x, e.y, e.z], e.dot(d - y), self.landmark_weight);
                }
            }
            let trace: f64 = (0..7).map(|k| a[k][k]).sum();
            for (k, row) in a.iter_mut().enumerate() {
                row[k] += 1e-12 * trace;
            }
            let Some(x) = solve_spd::<7>(a, b) else { break };
            let omega = DVec3::new(x[1], x[2], x[3]);
            let grow = 1.0 + x[0];
            if !(grow > 0.0) || !omega.is_finite() {
                break;
            }
            let r = glam::DMat3::from_quat(glam::DQuat::from_scaled_axis(omega));
            let tau = DVec3::new(x[4], x[5], x[6]);
            let next = Similarity {
                scale: grow * s.scale,
                rotation: r * s.rotation,
                translation: grow * (r * (s.translation - c)) + c + tau,
            };
            if !next.is_valid() {
                break;
            }
            s = next;
            if x.iter().map(|v| v.abs()).fold(0.0, f64::max) < 1e-10 {
                break;
            }
        }
        Ok(s)
    }
}

/// Solves the symmetric positive definite system `a x = b` by Cholesky; `None` if
/// `a` is not positive definite.
fn solve_spd<const N: usize>(a: [[f64; N]; N], b: [f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0f64; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut sum = a[i][j];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if !(sum > 0.0) {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; N];
    for i in 0..N {
        let mut sum = b[i];
        for k in 0..i {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    let mut x = [0.0f64; N];
    for i in (0..N).rev() {
        let mut sum = y[i];
        for k in i + 1..N {
            sum -= l[k][i] * x[k];
        }
        x[i] = sum / l[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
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
    frame_with_landmarks(target, &target_bvh, template, &[], params, &mut |_, _| ControlFlow::Continue(()))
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
    progress: &mut dyn FnMut(RegisterStage, f64) -> ControlFlow<()>,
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
        template_samples: Vec::new(),
        template_sample_triangles: Vec::new(),
        template_normals: template
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| template.positions[v as usize]);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect(),
        landmarks: landmarks.to_vec(),
        landmark_weight: (2 * n) as f64 / landmarks.len().max(1) as f64,
    };
    (problem.template_samples, problem.template_sample_triangles) =
        surface_samples_on(template, n, 0x7e3b).into_iter().unzip();
    let best = if landmarks.len() >= 3 {
        let (src, dst): (Vec<DVec3>, Vec<DVec3>) = landmarks.iter().copied().unzip();
        fit_similarity(&src, &dst, None)
            .ok_or(RegisterError::DegenerateLandmarks { count: landmarks.len() })?
    } else {
        // Every start gets a few steps; only the most promising go on (a wrong
        // orientation is far off after two steps already: the search's cost is then
        // that of the survivors, not of all 24 starts).
        let starts = axis_rotations();
        let s0 = tr / gr;
        let early = params.frame_iterations.min(FRAME_EARLY_ITERATIONS);
        let mut scored: Vec<(f64, Similarity, Hints)> = Vec::with_capacity(starts.len());
        for (k, r) in starts.iter().enumerate() {
            let start = Similarity { scale: s0, rotation: *r, translation: tc - s0 * (*r * gc) };
            let mut hints = Hints::default();
            // `0.4 · (k / n)`: exactly 0.4 after the last start, where the survivors begin.
            let at = 0.4 * (k as f64 / starts.len() as f64);
            let s = problem
                .icp_until(start, early, 1e-13, &mut hints, &mut || progress(RegisterStage::Frame, at))?;
            scored.push((problem.residual_hinted(&s, &mut hints), s, hints));
            go_on(progress(RegisterStage::Frame, 0.4 * ((k + 1) as f64 / starts.len() as f64)))?;
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        scored.truncate(FRAME_SURVIVORS);
        let mut best: Option<(f64, Similarity)> = None;
        let survivors = scored.len();
        for (k, (_, s, mut hints)) in scored.into_iter().enumerate() {
            let at = 0.4 + 0.4 * (k as f64 / survivors as f64);
            let s = problem.icp_until(s, params.frame_iterations - early, 1e-13, &mut hints, &mut || {
                progress(RegisterStage::Frame, at)
            })?;
            let e = problem.selection_residual(&s, &mut hints);
            if best.is_none_or(|(b, _)| e < b) {
                best = Some((e, s));
            }
            go_on(progress(RegisterStage::Frame, 0.4 + 0.4 * ((k + 1) as f64 / survivors as f64)))?;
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
    (problem.template_samples, problem.template_sample_triangles) =
        surface_samples_on(template, 4 * n, 0x9e37).into_iter().unzip();
    problem.landmark_weight = (8 * n) as f64 / landmarks.len().max(1) as f64;
    let mut hints = Hints::default();
    // One report per refinement step (the steps on the denser samples are the longest
    // of the search), the fraction counting steps toward the most both may take.
    let half = params.frame_refine_iterations / 2;
    let mut step = 0usize;
    let mut tick = || {
        step += 1;
        progress(RegisterStage::Frame, 0.8 + 0.2 * (step - 1) as f64 / (2 * half).max(1) as f64)
    };
    let refined = problem.icp_until(best, half, REFINE_TOLERANCE, &mut hints, &mut tick)?;
    let refined = problem.icp_point_to_plane(refined, half, &mut hints, &mut tick)?;
    // With three or more landmarks the user has placed the head; the target may then be
    // part of one (a face mask, no back of the head), so only the target's side is
    // judged: how far its samples are from the template (the other direction measures
    // how much of the template the target lacks).
    let residual = if landmarks.len() >= 3 {
        problem.target_residual(&refined, &mut hints)
    } else {
        problem.residual_hinted(&refined, &mut hints)
    };
    let limit = params.max_frame_residual * tr;
    if !(residual <= limit) || !refined.is_valid() {
        return Err(RegisterError::NoFace {
            residual_percent: 100.0 * residual / tr,
            limit_percent: 100.0 * params.max_frame_residual,
        });
    }
    Ok(HeadFrame::from_similarity(refined, residual))
}
