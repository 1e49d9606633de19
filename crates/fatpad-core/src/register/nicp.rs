//! Optimal-step non-rigid ICP (Amberg, Romdhani, Vetter, CVPR 2007).
//!
//! Unknowns: one affine map per template vertex, `Xᵢ` (4×3: `uᵢ = [xᵢ 1] Xᵢ`).
//! Each step minimises, for the current correspondences `tᵢ` and weights `wᵢ ∈ {0, 1}`,
//!
//! ```text
//! E(X) = α² Σ_edges ‖G (Xᵢ − Xⱼ)‖² + Σᵢ wᵢ ‖[xᵢ 1] Xᵢ − tᵢ‖² + β² Σ_landmarks ‖[xₗ 1] Xₗ − lₗ‖² + λ ‖X − X_prev‖²
//! ```
//!
//! with `G = diag(1, 1, 1, γ)`, in coordinates centred on the template and scaled by
//! its RMS radius (so γ and α do not depend on units). The normal equations are one
//! sparse symmetric positive definite 4n×4n system with three right-hand sides; its
//! pattern (dense 4×4 blocks on the diagonal, diagonal blocks on the template's edges)
//! never changes, so the symbolic Cholesky analysis is done once and each step is a
//! numeric factorisation and a solve. λ = 10⁻⁶ keeps vertices with neither data nor
//! landmark in a component of their own well-posed (they stay where they are).

use std::ops::ControlFlow;

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Mat, Side};
use glam::DVec3;

use super::frame::area_moments;
use super::similarity::Similarity;
use super::{go_on, vertex_neighbours, RegisterError, RegisterParams, RegisterStage};
use crate::hausdorff::{closest_point_on_triangle, TriangleBvh};
use crate::mesh::{Topology, TriMesh};

/// Tikhonov weight toward the previous step's transforms.
const LAMBDA: f64 = 1e-6;

/// What [`fit`] returns, in the template's frame (metres).
pub(crate) struct Fit {
    pub positions: Vec<DVec3>,
    pub residual_rms: f64,
    pub residual_max: f64,
    pub matched: usize,
    pub non_free: usize,
    pub solves: usize,
}

/// The target, mapped into the template's normalised coordinates, with what the
/// rejection tests need.
struct Target {
    bvh: TriangleBvh,
    mesh: TriMesh,
    normals: Vec<DVec3>,
    /// Per triangle, bit k set when edge (k, k+1) lies on the boundary.
    boundary: Vec<u8>,
}

impl Target {
    fn new(target: &TriMesh, to: impl Fn(DVec3) -> DVec3) -> Result<Self, RegisterError> {
        let mesh = TriMesh::new(target.positions.iter().map(|&p| to(p)).collect(), target.triangles.clone());
        let bvh = TriangleBvh::new(&mesh)?;
        let normals = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| mesh.positions[v as usize]);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        let topology = Topology::new(&mesh);
        let boundary = mesh
            .triangles
            .iter()
            .map(|t| {
                (0..3).fold(0u8, |m, k| {
                    if topology.is_boundary_edge(t[k], t[(k + 1) % 3]) {
                        m | (1 << k)
                    } else {
                        m
                    }
                })
            })
            .collect();
        Ok(Self { bvh, mesh, normals, boundary })
    }

    /// Whether `q` (a closest point on triangle `t`) lies on a boundary edge of it.
    fn on_boundary(&self, t: u32, q: DVec3) -> bool {
        let mask = self.boundary[t as usize];
        if mask == 0 {
            return false;
        }
        let tri = self.mesh.triangles[t as usize];
        (0..3).any(|k| {
            if mask & (1 << k) == 0 {
                return false;
            }
            let (a, b) =
                (self.mesh.positions[tri[k] as usize], self.mesh.positions[tri[(k + 1) % 3] as usize]);
            // The closest point on a degenerate "triangle" a-b-b is on segment ab.
            let on = closest_point_on_triangle(q, a, b, b);
            (on - q).length_squared() <= 1e-18
        })
    }
}

/// The sparsity pattern of the normal matrix (lower triangle, CSC) and where each
/// entry lives.
struct Pattern {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Neighbours with a larger index, per vertex (in row order).
    upper: Vec<Vec<u32>>,
    degree: Vec<f64>,
}

impl Pattern {
    fn new(neighbours: &[Vec<u32>]) -> Self {
        let n = neighbours.len();
        let upper: Vec<Vec<u32>> = neighbours
            .iter()
            .enumerate()
            .map(|(i, l)| l.iter().copied().filter(|&j| j as usize > i).collect())
            .collect();
        let degree = neighbours.iter().map(|l| l.len() as f64).collect();
        let mut col_ptr = Vec::with_capacity(4 * n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for (i, up) in upper.iter().enumerate() {
            for a in 0..4 {
                for b in a..4 {
                    row_idx.push(4 * i + b);
                }
                for &j in up {
                    row_idx.push(4 * j as usize + a);
                }
                col_ptr.push(row_idx.len());
            }
        }
        Self { col_ptr, row_idx, upper, degree }
    }
}

/// Runs the non-rigid ICP of the template (its own frame) onto `target` (mapped by
/// `to_template`), with landmark targets `(template vertex, template-frame point)`.
/// `progress` hears the setup and each ICP step twice (before its correspondences and
/// before its factorisation); `Break` stops with [`RegisterError::Cancelled`].
pub(crate) fn fit(
    template: &TriMesh,
    free: &[bool],
    target: &TriMesh,
    to_template: &Similarity,
    landmarks: &[(u32, DVec3)],
    params: &RegisterParams,
    progress: &mut dyn FnMut(RegisterStage, f64) -> ControlFlow<()>,
) -> Result<Fit, RegisterError> {
    let (centre, radius) = area_moments(template);
    if !(radius > 0.0) {
        return Err(RegisterError::Template("the template has no area".into()));
    }
    let norm = |p: DVec3| (p - centre) / radius;
    let target = Target::new(target, |p| norm(to_template.apply(p)))?;
    go_on(progress(RegisterStage::NonRigid, 0.0))?;
    let x: Vec<DVec3> = template.positions.iter().map(|&p| norm(p)).collect();
    let n = x.len();
    let neighbours = vertex_neighbours(template);
    let pattern = Pattern::new(&neighbours);
    let symbolic = SymbolicSparseColMat::<usize>::new_checked(
        4 * n,
        4 * n,
        pattern.col_ptr.clone(),
        None,
        pattern.row_idx.clone(),
    );
    let llt_symbolic = SymbolicLlt::try_new(symbolic.as_ref(), Side::Lower)
        .map_err(|e| RegisterError::Solver(format!("{e:?}")))?;
    go_on(progress(RegisterStage::NonRigid, 0.0))?;
    let mut landmark_at: Vec<Option<DVec3>> = vec![None; n];
    for &(v, p) in landmarks {
        if let Some(slot) = landmark_at.get_mut(v as usize) {
            *slot = Some(norm(p));
        }
    }
    let non_free = free.iter().filter(|&&f| !f).count();
    let cos_limit = params.reject_angle.cos();
    let gamma2 = params.gamma * params.gamma;
    let g2 = [1.0, 1.0, 1.0, gamma2];

    // X rows: u = x·X[0] + y·X[1] + z·X[2] + X[3].
    let mut xf: Vec<[DVec3; 4]> = vec![[DVec3::X, DVec3::Y, DVec3::Z, DVec3::ZERO]; n];
    let apply = |xf: &[[DVec3; 4]]| -> Vec<DVec3> {
        x.iter().zip(xf).map(|(p, m)| p.x * m[0] + p.y * m[1] + p.z * m[2] + m[3]).collect()
    };
    let mut u = apply(&xf);
    let limit = params.reject_distance_m / radius;
    let mut solves = 0;
    let mut matches = Matches {
        target: &target,
        free,
        limits: (limit, cos_limit),
        flip: None,
        hints: vec![None; n],
        weight: vec![0.0; n],
        corr: vec![DVec3::ZERO; n],
        deformed: TriMesh::new(u.clone(), template.triangles.clone()),
    };
    let mut values = vec![0.0; pattern.row_idx.len()];
    let levels = params.stiffness.len();
    for (level, &alpha) in params.stiffness.iter().enumerate() {
        let t = if levels > 1 { level as f64 / (levels - 1) as f64 } else { 1.0 };
        let beta = params.landmark_weight * (params.landmark_weight_final / params.landmark_weight).powf(t);
        let beta = if beta.is_finite() { beta } else { params.landmark_weight };
        let alpha2 = alpha * alpha;
        for iteration in 0..params.iterations_per_level {
            // Progress twice per ICP step (a level takes seconds on a 20k-vertex head in wasm).
            let at = |half: f64| {
                let within = (iteration as f64 + half) / params.iterations_per_level.max(1) as f64;
                (level as f64 + within) / levels as f64
            };
            go_on(progress(RegisterStage::NonRigid, at(0.0)))?;
            let matched = matches.update(&u);
            if matched < 3 && landmarks.len() < 3 {
                return Err(RegisterError::FitFailed(format!(
                    "only {matched} of {non_free} template vertices found the target surface"
                )));
            }
            // Assemble.
            values.iter_mut().for_each(|v| *v = 0.0);
            let mut rhs = Mat::<f64>::zeros(4 * n, 3);
            for i in 0..n {
                let xt = [x[i].x, x[i].y, x[i].z, 1.0];
                let mut data = matches.weight[i];
                let mut target_point = data * matches.corr[i];
                if let Some(l) = landmark_at[i] {
                    let b2 = beta * beta;
                    data += b2;
                    target_point += b2 * l;
                }
                for a in 0..4 {
                    let col = 4 * i + a;
                    let start = pattern.col_ptr[col];
                    for b in a..4 {
                        let mut v = data * xt[a] * xt[b];
                        if a == b {
                            v += alpha2 * pattern.degree[i] * g2[a] + LAMBDA;
                        }
                        values[start + (b - a)] = v;
                    }
                    for k in 0..pattern.upper[i].len() {
                        values[start + (4 - a) + k] = -alpha2 * g2[a];
                    }
                    let prev = xf[i][a];
                    for c in 0..3 {
                        rhs[(col, c)] = xt[a] * target_point[c] + LAMBDA * prev[c];
                    }
                }
            }
            go_on(progress(RegisterStage::NonRigid, at(0.5)))?;
            let matrix = SparseColMatRef::<usize, f64>::new(symbolic.as_ref(), &values);
            let llt = Llt::try_new_with_symbolic(llt_symbolic.clone(), matrix, Side::Lower)
                .map_err(|e| RegisterError::Solver(format!("{e:?}")))?;
            llt.solve_in_place(rhs.as_mut());
            solves += 1;
            for (i, m) in xf.iter_mut().enumerate() {
                for (a, row) in m.iter_mut().enumerate() {
                    *row = DVec3::new(rhs[(4 * i + a, 0)], rhs[(4 * i + a, 1)], rhs[(4 * i + a, 2)]);
                }
            }
            let next = apply(&xf);
            if next.iter().any(|p| !p.is_finite()) {
                return Err(RegisterError::Solver("the step is not finite".into()));
            }
            let moved = next.iter().zip(&u).fold(0.0f64, |m, (a, b)| m.max((*a - *b).length()));
            u = next;
            if moved * radius < params.convergence_m {
                break;
            }
        }
        go_on(progress(RegisterStage::NonRigid, (level + 1) as f64 / levels as f64))?;
    }
    // Final correspondences and residual.
    let matched = matches.update(&u);
    let Matches { hints, weight, corr, .. } = matches;
    let mut sum2 = 0.0;
    let mut max = 0.0f64;
    for i in (0..n).filter(|&i| !free[i]) {
        let d = target.bvh.closest_point_hinted(u[i], hints[i]).distance;
        sum2 += d * d;
        max = max.max(d);
    }
    if params.project_to_surface {
        for i in 0..n {
            if weight[i] > 0.0 {
                u[i] = corr[i];
            }
        }
    }
    let residual_rms = radius * (sum2 / non_free.max(1) as f64).sqrt();
    let positions = u.iter().map(|&p| centre + radius * p).collect();
    Ok(Fit { positions, residual_rms, residual_max: radius * max, matched, non_free, solves })
}

/// The closest-point correspondences of the deformed template and what carries over
/// from one ICP step to the next.
struct Matches<'a> {
    target: &'a Target,
    /// Vertices that take no correspondence (holes' borders).
    free: &'a [bool],
    /// Rejection: (distance limit, cosine limit).
    limits: (f64, f64),
    /// Whether the target's triangles face the other way overall (decided by the first call).
    flip: Option<bool>,
    /// Each vertex's last closest target triangle: the next query starts there.
    hints: Vec<Option<u32>>,
    /// 1 kept, 0 rejected.
    weight: Vec<f64>,
    /// The kept closest points.
    corr: Vec<DVec3>,
    /// The template at the current positions (for its normals).
    deformed: TriMesh,
}

impl Matches<'_> {
    /// Matches the non-free vertices at positions `u` (fills `weight` and `corr`, updates
    /// `hints`); returns the count kept.
    fn update(&mut self, u: &[DVec3]) -> usize {
        self.deformed.positions.clear();
        self.deformed.positions.extend_from_slice(u);
        let normals = self.deformed.vertex_normals();
        let Self { target, free, limits: (limit, cos_limit), flip, hints, weight, corr, .. } = self;
        let (limit, cos_limit) = (*limit, *cos_limit);
        let hits: Vec<Option<(DVec3, f64)>> = u
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                if free[i] {
                    return None;
                }
                let s = target.bvh.closest_point_hinted(p, hints[i]);
                hints[i] = Some(s.triangle);
                if !(s.distance <= limit) || target.on_boundary(s.triangle, s.point) {
                    return None;
                }
                Some((s.point, normals[i].dot(target.normals[s.triangle as usize])))
            })
            .collect();
        let sign =
            *flip.get_or_insert_with(|| {
                let (pos, neg) = hits.iter().flatten().fold((0usize, 0usize), |(p, n), &(_, c)| {
                    if c > 0.0 {
                        (p + 1, n)
                    } else {
                        (p, n + 1)
                    }
                });
                neg > pos
            });
        let mut kept = 0;
        for (i, h) in hits.iter().enumerate() {
            weight[i] = 0.0;
            if let Some((q, c)) = h {
                let c = if sign { -c } else { *c };
                if c >= cos_limit {
                    weight[i] = 1.0;
                    corr[i] = *q;
                    kept += 1;
                }
            }
        }
        kept
    }
}
