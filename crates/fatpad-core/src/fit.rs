//! Fitting a pose to a reference expression: the handle offsets whose deformed face
//! is closest to a target of the same topology (the objective side of the paper's
//! "Evaluation": the best pose reachable with Fat Pad cages vs with one plain GC
//! cage; docs/design.md, "Measuring").
//!
//! Vertex correspondence is known (same topology), so the fit minimises
//!
//! ```text
//! E(δ) = Σ_v |V'(v; δ) − T(v)|² + λ Σ_h |δ_h|²
//! ```
//!
//! over the offsets δ_h of the *active* handles (those with target motion within
//! [`FitParams::active_radius`] of their skin point; the others stay at zero), by
//! Levenberg–Marquardt. Both deformers are nearly linear in δ — only the
//! stretch-scaled normals `s_j n'_j` of the cage faces around a moved vertex are
//! not — so a few Gauss–Newton steps converge. Jacobian columns:
//!
//! - **Fat Pad** (`V' = V0 + Σ_h W_h·Δ_h(δ_h)`, rig.rs): the pose is a sum of one
//!   term per handle, each a function of its own δ_h only, so the column of δ_h's
//!   coordinate k is the central difference of handle h's own term, over the
//!   vertices of its pad (sparse and cheap).
//! - **Plain GC** ([`GcBaseline`](crate::rig::GcBaseline)): `V'(v) = Σ_i φ_i(v) c_i + Σ_j ψ_j(v) s_j n'_j`,
//!   so `∂V'/∂c_hk = φ_h e_k + Σ_{j∋h} ψ_j ∂(s_j n'_j)/∂c_hk`, the face derivatives by
//!   central differences; dense over the face.
//!
//! The step is accepted only if it lowers E, and E(0) is the rest face's error, so
//! the fitted face is never farther from the target (vertex RMS) than the rest face;
//! the symmetric Hausdorff RMS of the result is checked too and the rest pose kept
//! if the fit did not improve it.

use std::collections::HashMap;

use glam::DVec3;

use crate::deformer::Deformer;
use crate::green::{scaled_normal, CoordinateTable};
use crate::hausdorff::{hausdorff, HausdorffReport};
use crate::mesh::{MeshError, TriMesh};
use crate::rig::{Pose, Rig, RigError};

/// Settings of [`fit_pose`].
#[derive(Clone, Debug)]
pub struct FitParams {
    /// Tikhonov weight λ on the offsets (dimensionless: squared metres of offset
    /// against squared metres of vertex error). 1e-3 makes a 1 cm cage move cost as
    /// much as 0.1 mm of error at ten vertices: negligible against real misfits, but
    /// it keeps handles with little effect (tiny φ_h) from running away.
    pub tikhonov: f64,
    /// A handle is fitted only if some vertex within this distance of its skin point
    /// (metres, straight line) moves in the target by more than `active_threshold`;
    /// the others stay at zero. 2.5 cm: about a pad's radius.
    pub active_radius: f64,
    /// Target motion below this (metres) counts as no change. 0.1 mm.
    pub active_threshold: f64,
    /// Levenberg–Marquardt iterations at most.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers E by less than this fraction. 1e-4: later
    /// steps change the RMS figures by well under a percent.
    pub relative_tolerance: f64,
}

impl Default for FitParams {
    fn default() -> Self {
        Self {
            tikhonov: 1e-3,
            active_radius: 0.025,
            active_threshold: 1e-4,
            max_iterations: 40,
            relative_tolerance: 1e-4,
        }
    }
}

/// A target face that cannot be compared with the rig's (the fit's and the study's).
#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    /// The target does not have the face's vertices.
    #[error("target has {target} vertices, the rig's face has {face}")]
    VertexCount {
        /// Target vertices.
        target: usize,
        /// Face (welded) vertices.
        face: usize,
    },
    /// A target vertex is NaN or infinite.
    #[error("target vertex {0} is not finite")]
    NonFinite(usize),
}

/// `target` as a face of `rig`'s vertices: as many, all finite.
pub(crate) fn check_target(rig: &Rig, target: &[DVec3]) -> Result<(), TargetError> {
    let n = rig.rest.len();
    if target.len() != n {
        return Err(TargetError::VertexCount { target: target.len(), face: n });
    }
    match target.iter().position(|p| !p.is_finite()) {
        Some(v) => Err(TargetError::NonFinite(v)),
        None => Ok(()),
    }
}

/// Why a fit cannot run.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// The target is not a face of the rig's vertices.
    #[error(transparent)]
    Target(#[from] TargetError),
    /// Deforming failed.
    #[error(transparent)]
    Rig(#[from] RigError),
    /// The face or target mesh is unusable for the distance.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// What [`fit_pose`] found.
#[derive(Clone, Debug)]
pub struct FitResult {
    /// The best pose: offsets of the active handles (zero offsets left out).
    pub pose: Pose,
    /// The deformed face under that pose (welded vertices), from the deformer itself.
    pub positions: Vec<DVec3>,
    /// RMS of the vertex-to-vertex distances to the target, metres.
    pub vertex_rms: f64,
    /// The same for the rest face.
    pub rest_vertex_rms: f64,
    /// Hausdorff (point-to-surface) distances of the result to the target.
    pub hausdorff: HausdorffReport,
    /// Hausdorff distances of the rest face to the target (the no-effort reference).
    pub rest_hausdorff: HausdorffReport,
    /// RMS over the face (divided by all vertices, like `vertex_rms`) of the target
    /// motion at vertices that no fitted handle can move: a floor under
    /// `vertex_rms` for Fat Pad (a handle moves only its pad). Zero for plain GC.
    pub unreachable_vertex_rms: f64,
    /// Indices of the fitted handles (into [`Rig::handles`]).
    pub active: Vec<usize>,
    /// Accepted Levenberg–Marquardt steps.
    pub iterations: usize,
}

/// One Jacobian column: d V'(v) / d x for the listed vertices (others zero).
struct Column {
    rows: Vec<u32>,
    values: Vec<DVec3>,
}

/// Central-difference step on offsets, metres: the maps are smooth (only the
/// stretch-scaled face normals are nonlinear), the truncation error is O(ε²) and
/// rounding about 1e-16/ε relative: 1e-6 m balances both at ~1e-10.
const FD_STEP: f64 = 1e-6;

/// The offsets of `rig`'s handles that bring `deformer`'s face closest to
/// `target` (welded vertices, the rig's order), see the module documentation.
pub fn fit_pose(
    rig: &Rig,
    target: &[DVec3],
    deformer: Deformer<'_>,
    params: &FitParams,
) -> Result<FitResult, FitError> {
    fit_pose_with_progress(rig, target, deformer, params, &mut |_| {})
}

/// [`fit_pose`], reporting progress: `progress(fraction)` once at the start (0), after
/// every Levenberg–Marquardt iteration (the fraction of [`FitParams::max_iterations`]
/// used), and 1 last on success. Non-decreasing; a fit that converges early jumps to 1.
pub fn fit_pose_with_progress(
    rig: &Rig,
    target: &[DVec3],
    deformer: Deformer<'_>,
    params: &FitParams,
    progress: &mut dyn FnMut(f64),
) -> Result<FitResult, FitError> {
    let n = rig.rest.len();
    check_target(rig, target)?;
    progress(0.0);
    let active = active_handles(rig, target, params);
    let model = Model::new(rig, deformer);
    let m = active.len() * 3;
    let mut x = vec![0.0; m];
    let residual =
        |pos: &[DVec3]| -> f64 { pos.iter().zip(target).map(|(a, b)| (*a - *b).length_squared()).sum() };
    let energy =
        |x: &[f64], pos: &[DVec3]| residual(pos) + params.tikhonov * x.iter().map(|v| v * v).sum::<f64>();

    let mut pos = model.positions(&active, &x)?;
    let mut e = energy(&x, &pos);
    let mut mu = 1e-4;
    let mut iterations = 0;
    if m > 0 {
        for iteration in 0..params.max_iterations {
            if iteration > 0 {
                // Iterations are steps of equal cost: the Jacobian and its normal equations.
                progress(iteration as f64 / params.max_iterations as f64);
            }
            let cols = model.jacobian(&active, &x)?;
            // Normal equations: (JᵀJ + λI + μ·diag) dx = −(Jᵀr + λx).
            let r: Vec<DVec3> = pos.iter().zip(target).map(|(a, b)| *a - *b).collect();
            let (jtj, jtr) = normal_equations(&cols, &r, n);
            let g: Vec<f64> = (0..m).map(|i| jtr[i] + params.tikhonov * x[i]).collect();
            let mut accepted = false;
            for _ in 0..12 {
                let mut a = jtj.clone();
                for i in 0..m {
                    a[i * m + i] += params.tikhonov + mu * jtj[i * m + i].max(1e-12);
                }
                let Some(dx) = cholesky_solve(&a, &g, m) else {
                    mu *= 10.0;
                    continue;
                };
                let next: Vec<f64> = x.iter().zip(&dx).map(|(a, d)| a - d).collect();
                let next_pos = model.positions(&active, &next)?;
                let next_e = energy(&next, &next_pos);
                if next_e.is_finite() && next_e < e {
                    let gain = (e - next_e) / e.max(f64::MIN_POSITIVE);
                    x = next;
                    pos = next_pos;
                    e = next_e;
                    mu = (mu * 0.1).max(1e-12);
                    accepted = true;
                    iterations += 1;
                    if gain < params.relative_tolerance {
                        accepted = false; // converged
                    }
                    break;
                }
                mu *= 10.0;
            }
            if !accepted {
                break;
            }
        }
    }

    let tris = &rig.triangles;
    let target_mesh = TriMesh::new(target.to_vec(), tris.clone());
    let rest_hausdorff = hausdorff(&TriMesh::new(rig.rest.clone(), tris.clone()), &target_mesh)?;
    let mut pose = Pose::default();
    for (k, &h) in active.iter().enumerate() {
        let d = DVec3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
        if d != DVec3::ZERO {
            pose.offsets.insert(rig.handles[h].name.clone(), d);
        }
    }
    let mut positions = model.deform(&pose)?;
    let mut report = hausdorff(&TriMesh::new(positions.clone(), tris.clone()), &target_mesh)?;
    if report.rms > rest_hausdorff.rms {
        // Closer vertex by vertex but not to the surface: keep the rest face.
        pose = Pose::default();
        positions = rig.rest.clone();
        report = rest_hausdorff;
    }
    let rms = |p: &[DVec3]| (residual(p) / n.max(1) as f64).sqrt();
    let unreachable_vertex_rms = match deformer {
        Deformer::Gc(_) => 0.0,
        Deformer::FatPad => {
            let mut reach = vec![false; n];
            for &h in &active {
                for &v in &rig.coordinates[h].vertices {
                    reach[v as usize] = true;
                }
            }
            let e: f64 =
                (0..n).filter(|&v| !reach[v]).map(|v| (target[v] - rig.rest[v]).length_squared()).sum();
            (e / n.max(1) as f64).sqrt()
        }
    };
    progress(1.0);
    Ok(FitResult {
        vertex_rms: rms(&positions),
        rest_vertex_rms: rms(&rig.rest),
        pose,
        positions,
        hausdorff: report,
        rest_hausdorff,
        unreachable_vertex_rms,
        active,
        iterations,
    })
}

/// Handles with target motion near their skin point, in rig order.
pub fn active_handles(rig: &Rig, target: &[DVec3], params: &FitParams) -> Vec<usize> {
    let moved: Vec<DVec3> = rig
        .rest
        .iter()
        .zip(target)
        .filter(|(a, b)| (**a - **b).length() > params.active_threshold)
        .map(|(a, _)| *a)
        .collect();
    (0..rig.handles.len())
        .filter(|&h| {
            let p = rig.handles[h].point.at(&rig.rest);
            moved.iter().any(|q| (*q - p).length() < params.active_radius)
        })
        .collect()
}

/// `JᵀJ` (row-major m×m) and `Jᵀr` of sparse columns over `n` vertices.
fn normal_equations(cols: &[Column], r: &[DVec3], n: usize) -> (Vec<f64>, Vec<f64>) {
    let m = cols.len();
    let mut jtj = vec![0.0; m * m];
    let jtr: Vec<f64> =
        cols.iter().map(|c| c.rows.iter().zip(&c.values).map(|(&v, d)| d.dot(r[v as usize])).sum()).collect();
    let mut dense = vec![DVec3::ZERO; n];
    for a in 0..m {
        for (&v, &d) in cols[a].rows.iter().zip(&cols[a].values) {
            dense[v as usize] = d;
        }
        for b in a..m {
            // Dense columns (plain GC) are in vertex order: a straight dot product.
            let s: f64 = if cols[a].rows.len() == n && cols[b].rows.len() == n {
                cols[a].values.iter().zip(&cols[b].values).map(|(p, q)| p.dot(*q)).sum()
            } else {
                cols[b].rows.iter().zip(&cols[b].values).map(|(&v, d)| d.dot(dense[v as usize])).sum()
            };
            jtj[a * m + b] = s;
            jtj[b * m + a] = s;
        }
        for &v in &cols[a].rows {
            dense[v as usize] = DVec3::ZERO;
        }
    }
    (jtj, jtr)
}

/// Solves `A x = b` for symmetric positive definite `A` (row-major m×m) by Cholesky;
/// `None` if `A` is not positive definite.
fn cholesky_solve(a: &[f64], b: &[f64], m: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..=i {
            let s: f64 = a[i * m + j] - (0..j).map(|k| l[i * m + k] * l[j * m + k]).sum::<f64>();
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return None;
                }
                l[i * m + i] = s.sqrt();
            } else {
                l[i * m + j] = s / l[j * m + j];
            }
        }
    }
    let mut y = vec![0.0; m];
    for i in 0..m {
        y[i] = (b[i] - (0..i).map(|k| l[i * m + k] * y[k]).sum::<f64>()) / l[i * m + i];
    }
    let mut x = vec![0.0; m];
    for i in (0..m).rev() {
        x[i] = (y[i] - (i + 1..m).map(|k| l[k * m + i] * x[k]).sum::<f64>()) / l[i * m + i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The deformation a fit drives, with its Jacobian.
struct Model<'a> {
    rig: &'a Rig,
    deformer: Deformer<'a>,
}

impl<'a> Model<'a> {
    fn new(rig: &'a Rig, deformer: Deformer<'a>) -> Self {
        Self { rig, deformer }
    }

    fn pose(&self, active: &[usize], x: &[f64]) -> Pose {
        let mut pose = Pose::default();
        for (k, &h) in active.iter().enumerate() {
            pose.offsets
                .insert(self.rig.handles[h].name.clone(), DVec3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]));
        }
        pose
    }

    fn deform(&self, pose: &Pose) -> Result<Vec<DVec3>, RigError> {
        self.deformer.deform(self.rig, pose)
    }

    fn positions(&self, active: &[usize], x: &[f64]) -> Result<Vec<DVec3>, RigError> {
        self.deform(&self.pose(active, x))
    }

    fn jacobian(&self, active: &[usize], x: &[f64]) -> Result<Vec<Column>, RigError> {
        let offset = |k: usize| DVec3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
        let mut cols = Vec::with_capacity(active.len() * 3);
        match self.deformer {
            Deformer::FatPad => {
                for (k, &h) in active.iter().enumerate() {
                    let d = offset(k);
                    for e in [DVec3::X, DVec3::Y, DVec3::Z] {
                        let plus = self.rig.handle_term(h, d + e * FD_STEP);
                        let minus = self.rig.handle_term(h, d - e * FD_STEP);
                        let values =
                            plus.iter().zip(&minus).map(|(a, b)| (*a - *b) / (2.0 * FD_STEP)).collect();
                        cols.push(Column { rows: self.rig.coordinates[h].vertices.clone(), values });
                    }
                }
            }
            Deformer::Gc(gc) => {
                let cage = &gc.cage.cage;
                let mut verts = cage.vertices().to_vec();
                for (k, &h) in active.iter().enumerate() {
                    verts[gc.handle_vertex[h] as usize] += offset(k);
                }
                let tris = cage.triangles();
                let mut around: HashMap<u32, Vec<u32>> = HashMap::new();
                for (f, t) in tris.iter().enumerate() {
                    for &c in t {
                        around.entry(c).or_default().push(f as u32);
                    }
                }
                let table: &CoordinateTable = &gc.table;
                let rows: Vec<u32> = (0..table.len() as u32).collect();
                for &h in active {
                    let cv = gc.handle_vertex[h];
                    let faces = around.get(&cv).cloned().unwrap_or_default();
                    for e in [DVec3::X, DVec3::Y, DVec3::Z] {
                        // d(s_j n'_j)/dc for the faces around the moved cage vertex.
                        let dn: Vec<DVec3> = faces
                            .iter()
                            .map(|&f| {
                                let t = tris[f as usize];
                                let rest = t.map(|i| cage.vertices()[i as usize]);
                                let at = |sign: f64| {
                                    t.map(|i| {
                                        verts[i as usize]
                                            + if i == cv { e * (sign * FD_STEP) } else { DVec3::ZERO }
                                    })
                                };
                                let area = cage.areas()[f as usize];
                                (scaled_normal(rest, area, at(1.0)) - scaled_normal(rest, area, at(-1.0)))
                                    / (2.0 * FD_STEP)
                            })
                            .collect();
                        let values = (0..table.len())
                            .map(|p| {
                                let psi = table.psi(p);
                                let mut d = e * table.phi(p)[cv as usize];
                                for (&f, n) in faces.iter().zip(&dn) {
                                    d += *n * psi[f as usize];
                                }
                                d
                            })
                            .collect();
                        cols.push(Column { rows: rows.clone(), values });
                    }
                }
            }
        }
        Ok(cols)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::pose_of as pose;
    use crate::rig::{BakeParams, GcBaseline};

    fn rig() -> Rig {
        crate::rig::dome_rig(31)
    }

    #[test]
    fn the_per_handle_terms_sum_to_the_rigs_deformation() {
        let rig = rig();
        let p = pose(&[("u.L.a", DVec3::new(0.003, 0.01, 0.002)), ("l.R.a", DVec3::new(0.0, -0.008, 0.004))]);
        let mut sum = rig.rest.clone();
        for (name, d) in &p.offsets {
            let h = rig.handle_index(name).expect("handle");
            for (&v, t) in rig.coordinates[h].vertices.iter().zip(rig.handle_term(h, *d)) {
                sum[v as usize] += t;
            }
        }
        let out = rig.deform(&p).expect("pose");
        for (a, b) in out.iter().zip(&sum) {
            // Same operations, summed in another order: a few ulps of 10 cm.
            assert!((*a - *b).length() < 1e-15, "{a} vs {b}");
        }
    }

    #[test]
    fn jacobians_match_finite_differences_of_the_deformers() {
        let rig = rig();
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        let active: Vec<usize> = (0..rig.handles.len()).collect();
        let x: Vec<f64> = (0..active.len() * 3).map(|i| 0.002 * ((i as f64) * 0.7).sin()).collect();
        for deformer in [Deformer::FatPad, Deformer::Gc(&gc)] {
            let model = Model::new(&rig, deformer);
            let cols = model.jacobian(&active, &x).expect("jacobian");
            for c in [0, 4, 11, active.len() * 3 - 1] {
                let step = 1e-5;
                let mut xp = x.clone();
                xp[c] += step;
                let mut xm = x.clone();
                xm[c] -= step;
                let (p, m) = (
                    model.positions(&active, &xp).expect("pose"),
                    model.positions(&active, &xm).expect("pose"),
                );
                let mut dense = vec![DVec3::ZERO; rig.rest.len()];
                for (&v, d) in cols[c].rows.iter().zip(&cols[c].values) {
                    dense[v as usize] = *d;
                }
                for v in 0..rig.rest.len() {
                    let fd = (p[v] - m[v]) / (2.0 * step);
                    // Both central differences: O(step²) curvature terms, ~1e-8 here.
                    assert!((fd - dense[v]).length() < 1e-6, "column {c} vertex {v}: {fd} vs {}", dense[v]);
                }
            }
        }
    }

    #[test]
    fn the_iteration_bound_holds() {
        let rig = rig();
        let truth = pose(&[("u.L.a", DVec3::new(0.002, 0.012, 0.003))]);
        let target = rig.deform(&truth).expect("pose");
        let free =
            fit_pose(&rig, &target, Deformer::FatPad, &FitParams { tikhonov: 0.0, ..FitParams::default() })
                .expect("fit");
        assert!(free.iterations > 1, "the bound must bind: {} iterations unbounded", free.iterations);
        for max_iterations in [0, 1] {
            let params = FitParams { tikhonov: 0.0, max_iterations, ..FitParams::default() };
            let fit = fit_pose(&rig, &target, Deformer::FatPad, &params).expect("fit");
            assert!(fit.iterations <= max_iterations, "{} > {max_iterations}", fit.iterations);
        }
    }

    #[test]
    fn a_pose_made_by_the_rig_is_recovered() {
        let rig = rig();
        let truth =
            pose(&[("u.L.a", DVec3::new(0.002, 0.012, 0.003)), ("l.L.a", DVec3::new(-0.002, -0.01, 0.002))]);
        let target = rig.deform(&truth).expect("pose");
        let params = FitParams { tikhonov: 0.0, ..FitParams::default() };
        let fit = fit_pose(&rig, &target, Deformer::FatPad, &params).expect("fit");
        // Exact data: the residual is limited by the stopping rule, far below a micrometre.
        assert!(fit.vertex_rms < 1e-7, "vertex rms {}", fit.vertex_rms);
        assert!(fit.hausdorff.rms < 1e-7, "hausdorff rms {}", fit.hausdorff.rms);
        assert!(fit.rest_vertex_rms > 1e-4);
        // With the default (weak) Tikhonov term the fit is still tight.
        let fit = fit_pose(&rig, &target, Deformer::FatPad, &FitParams::default()).expect("fit");
        assert!(fit.vertex_rms < 0.05 * fit.rest_vertex_rms, "{} vs {}", fit.vertex_rms, fit.rest_vertex_rms);

        // GC recovers a pose made by GC.
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        let target = gc.deform(&rig, &truth).expect("pose");
        let fit = fit_pose(&rig, &target, Deformer::Gc(&gc), &params).expect("fit");
        // Every handle sees motion (GC is global), all are fitted.
        assert_eq!(fit.active.len(), rig.handles.len());
        assert!(fit.vertex_rms < 1e-7, "gc vertex rms {}", fit.vertex_rms);
    }

    #[test]
    fn untouched_handles_stay_at_zero_and_the_fit_never_loses_to_the_rest_face() {
        let rig = rig();
        // A target that moves only the upper left of the dome, not by the rig.
        let target: Vec<DVec3> = rig
            .rest
            .iter()
            .map(|p| {
                let bump = (-((p.x + 0.04).powi(2) + (p.y - 0.04).powi(2)) / 0.0004).exp();
                *p + DVec3::new(0.0, 0.006, 0.002) * bump
            })
            .collect();
        let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
        for deformer in [Deformer::FatPad, Deformer::Gc(&gc)] {
            let fit = fit_pose(&rig, &target, deformer, &FitParams::default()).expect("fit");
            assert!(fit.vertex_rms <= fit.rest_vertex_rms);
            assert!(fit.hausdorff.rms <= fit.rest_hausdorff.rms);
            for name in ["u.R.a", "l.R.a"] {
                assert!(
                    !fit.pose.offsets.contains_key(name),
                    "{name} is far from the change: {:?}",
                    fit.pose
                );
            }
            assert!(fit.pose.offsets.contains_key("u.L.a"), "{:?}", fit.pose);
        }
        // The rest face as target: nothing to do.
        let fit = fit_pose(&rig, &rig.rest, Deformer::FatPad, &FitParams::default()).expect("fit");
        assert!(fit.pose.offsets.is_empty() && fit.active.is_empty());
        assert_eq!(fit.positions, rig.rest);
        // Wrong size, non-finite.
        assert!(matches!(
            fit_pose(&rig, &rig.rest[1..], Deformer::FatPad, &FitParams::default()),
            Err(FitError::Target(TargetError::VertexCount { .. }))
        ));
        let mut bad = rig.rest.clone();
        bad[3].x = f64::NAN;
        assert!(matches!(
            fit_pose(&rig, &bad, Deformer::FatPad, &FitParams::default()),
            Err(FitError::Target(TargetError::NonFinite(3)))
        ));
    }

    #[test]
    fn progress_is_monotone_and_the_result_is_the_plain_fit() {
        let rig = rig();
        let truth = pose(&[("u.L.a", DVec3::new(0.002, 0.012, 0.003))]);
        let target = rig.deform(&truth).expect("pose");
        let mut seen = Vec::new();
        let params = FitParams::default();
        let fit = fit_pose_with_progress(&rig, &target, Deformer::FatPad, &params, &mut |f| seen.push(f))
            .expect("fit");
        let plain = fit_pose(&rig, &target, Deformer::FatPad, &params).expect("fit");
        assert_eq!(fit.pose, plain.pose);
        assert_eq!(fit.positions, plain.positions);
        assert!(seen.len() >= 2 && seen[0] == 0.0 && seen.last() == Some(&1.0), "{seen:?}");
        assert!(seen.windows(2).all(|w| w[0] <= w[1]) && seen.iter().all(|f| (0.0..=1.0).contains(f)));
        assert!(seen.len() >= fit.iterations, "one call per iteration: {seen:?}");
    }

    #[test]
    fn cholesky_solves_a_small_system() {
        let a = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let x = cholesky_solve(&a, &[1.0, 2.0, 3.0], 3).expect("positive definite");
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| a[i * 3 + j] * x[j]).sum();
            assert!((r - [1.0, 2.0, 3.0][i]).abs() < 1e-12);
        }
        assert!(cholesky_solve(&[1.0, 2.0, 2.0, 1.0], &[1.0, 1.0], 2).is_none());
    }
}
