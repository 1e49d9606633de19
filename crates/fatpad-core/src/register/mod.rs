//! Registration of the template face onto a user's head of any topology.
//!
//! The template (the default HM08 face, welded) is deformed onto the user's mesh,
//! the *target*; the target is only queried for closest points
//! ([`TriangleBvh`]), so the cost follows the template's size. Three steps
//! (docs/registration.md gives the method, the parameters and the measured accuracy):
//!
//! 1. **Frame** ([`detect_head_frame`]): the similarity from the target's frame (any
//!    units, any of the 24 axis-aligned orientations, any placement) to the
//!    template's (+Y up, +Z front, metres). From landmarks by a closed-form fit when
//!    at least three are given, otherwise by similarity ICP of the template onto the
//!    target from each axis-aligned start, keeping the lowest robust residual.
//! 2. **Non-rigid fit** ([`register`]): non-rigid ICP of Amberg, Romdhani and Vetter
//!    (CVPR 2007): one affine transform per template vertex, a stiffness term over the
//!    template's edges with decreasing weight, a landmark term, and a data term on
//!    closest points with robust rejection (too far, normals at odds, hits on the
//!    target's boundary, free template vertices). Each step is a sparse symmetric
//!    positive definite system solved by `faer`'s sparse Cholesky factorisation (the
//!    symbolic analysis once, a numeric factorisation per step).
//! 3. **Landmarks**: the template's named landmarks carried onto the target surface
//!    (or the user's, projected onto it).
//!
//! Everything is deterministic: no clock, no thread, no randomness beyond a seeded
//! generator.

// `!(x > 0.0)` is deliberate throughout: it is true for NaN, which must be refused
// like a non-positive value; small dense matrices are indexed by row and column.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

mod frame;
mod nicp;
pub mod similarity;
#[cfg(test)]
mod tests;

use std::ops::ControlFlow;

use glam::DVec3;

pub use frame::detect_head_frame;
pub use similarity::{axis_rotations, fit_rigid, fit_similarity, Similarity};

use crate::hausdorff::TriangleBvh;
use crate::mesh::{MeshError, Topology, TriMesh};

/// A named point on a head surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    /// The landmark's name (one of the template's, e.g. `noseTip`).
    pub name: String,
    /// Its position, in the frame and units of the mesh it belongs to.
    pub position: DVec3,
}

/// The length unit a head's file most likely uses, from its size relative to the
/// template's head (the similarity's scale).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthUnit {
    /// About 1 unit per metre (scale within ×/÷ 3 of 1).
    Metres,
    /// About 100 units per metre.
    Centimetres,
    /// About 1000 units per metre.
    Millimetres,
    /// Anything else (decimetres, inches, an arbitrary scale).
    Other,
}

impl LengthUnit {
    /// The unit whose metres-per-unit is nearest (within a factor of 3) to `scale`,
    /// the factor that maps the file's lengths to the template's metres.
    pub fn from_scale(scale: f64) -> Self {
        let near = |unit: f64| (scale / unit).ln().abs() < 3f64.ln();
        if near(1.0) {
            Self::Metres
        } else if near(0.01) {
            Self::Centimetres
        } else if near(0.001) {
            Self::Millimetres
        } else {
            Self::Other
        }
    }

    /// Metres per unit (`None` for [`LengthUnit::Other`]).
    pub fn metres(self) -> Option<f64> {
        match self {
            Self::Metres => Some(1.0),
            Self::Centimetres => Some(0.01),
            Self::Millimetres => Some(0.001),
            Self::Other => None,
        }
    }
}

/// Where a head sits in its file: the similarity from the file's (target's) frame to
/// the template's frame (+Y up, +Z front, metres), with what it says about the file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadFrame {
    /// Target frame → template frame.
    pub to_template: Similarity,
    /// The file's likely unit, from `to_template.scale`.
    pub unit: LengthUnit,
    /// The template's up (+Y) as a unit direction of the target's frame.
    pub up: DVec3,
    /// The template's front (+Z, where the face looks) as a unit direction of the target's frame.
    pub front: DVec3,
    /// Robust residual of the alignment: the trimmed mean distance between the two
    /// surfaces (both directions, the closest 80 % of samples), metres at the
    /// template's scale.
    pub residual_m: f64,
}

impl HeadFrame {
    /// A frame from a similarity, with its derived fields.
    pub fn from_similarity(to_template: Similarity, residual_m: f64) -> Self {
        let back = to_template.inverse();
        Self {
            to_template,
            unit: LengthUnit::from_scale(to_template.scale),
            up: back.apply_vector(DVec3::Y).normalize_or_zero(),
            front: back.apply_vector(DVec3::Z).normalize_or_zero(),
            residual_m,
        }
    }
}

/// What went wrong, in words a user can act on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RegisterError {
    /// The target mesh is unusable as a mesh.
    #[error("the mesh is invalid: {0}")]
    Mesh(#[from] MeshError),
    /// The template is unusable (a programming or data error, not the user's).
    #[error("the template is invalid: {0}")]
    Template(String),
    /// Too few vertices or triangles to be a head.
    #[error("not a head: the mesh has only {vertices} vertices and {triangles} triangles (a head needs at least {min_vertices} vertices)")]
    TooSmall {
        /// Vertices used by a triangle.
        vertices: usize,
        /// Triangles.
        triangles: usize,
        /// The minimum accepted.
        min_vertices: usize,
    },
    /// The mesh is (nearly) flat: a plane, a card, a decal.
    #[error("not a head: the mesh is flat (its thinnest extent is {percent:.1} % of its largest)")]
    Flat {
        /// Thinnest over largest principal extent, percent.
        percent: f64,
    },
    /// No orientation of the template fits the mesh well.
    #[error("no face found: the best alignment of the template leaves {residual_percent:.1} % of the head's size between the surfaces (at most {limit_percent:.1} % for a head)")]
    NoFace {
        /// The alignment's robust residual relative to the template's head size, percent.
        residual_percent: f64,
        /// The acceptance limit, percent.
        limit_percent: f64,
    },
    /// A landmark name the template does not define.
    #[error("unknown landmark {name:?} (the template defines: {known})")]
    UnknownLandmark {
        /// The unknown name.
        name: String,
        /// The template's names, comma-separated.
        known: String,
    },
    /// A landmark given twice.
    #[error("landmark {0:?} is given twice")]
    DuplicateLandmark(String),
    /// A landmark with a non-finite position.
    #[error("landmark {0:?} has a non-finite position")]
    NonFiniteLandmark(String),
    /// Landmarks that determine no frame (all on one line or point).
    #[error("the {count} landmarks given lie on a line: at least three not in a line are needed to place the head")]
    DegenerateLandmarks {
        /// Number of landmarks given.
        count: usize,
    },
    /// The non-rigid fit did not reach the surface.
    #[error("the fit failed: {0}")]
    FitFailed(String),
    /// The sparse solver failed.
    #[error("the sparse solver failed: {0}")]
    Solver(String),
    /// The progress callback of [`register_with`] answered `Break`.
    #[error("cancelled")]
    Cancelled,
}

/// `Err(Cancelled)` where a progress callback answered `Break`.
pub(crate) fn go_on(flow: ControlFlow<()>) -> Result<(), RegisterError> {
    match flow {
        ControlFlow::Continue(()) => Ok(()),
        ControlFlow::Break(()) => Err(RegisterError::Cancelled),
    }
}

/// The stage a progress report is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RegisterStage {
    /// Detecting units and orientation (multi-start similarity ICP; the fraction counts
    /// starts, survivors and refinement steps).
    Frame,
    /// Non-rigid ICP (the fraction counts stiffness levels and their ICP steps).
    NonRigid,
    /// Placing the landmarks and measuring the residual.
    Finish,
}

impl RegisterStage {
    /// A short name for a progress bar.
    pub fn label(self) -> &'static str {
        match self {
            Self::Frame => "detecting the head's frame",
            Self::NonRigid => "fitting the template",
            Self::Finish => "placing landmarks",
        }
    }
}

/// Parameters of [`detect_head_frame`] and [`register`]. Lengths are metres at the
/// template's scale (the target scaled into the template's frame). See
/// docs/registration.md for how the defaults were chosen.
#[derive(Clone, Debug, PartialEq)]
pub struct RegisterParams {
    /// Stiffness weights α of the non-rigid ICP, decreasing (Amberg et al.'s schedule).
    pub stiffness: Vec<f64>,
    /// Weight γ of the translation part against the linear part in the stiffness
    /// term (lengths are measured in units of the template's RMS radius).
    pub gamma: f64,
    /// Landmark weight β at the first stiffness level (one landmark counts as that
    /// many data vertices) ...
    pub landmark_weight: f64,
    /// ... and at the last (interpolated geometrically in between).
    pub landmark_weight_final: f64,
    /// Most ICP iterations per stiffness level.
    pub iterations_per_level: usize,
    /// A level ends early when no vertex moves more than this, metres.
    pub convergence_m: f64,
    /// Correspondences farther than this are rejected, metres.
    pub reject_distance_m: f64,
    /// Correspondences whose normals differ by more than this angle are rejected, radians.
    pub reject_angle: f64,
    /// Similarity ICP iterations from each of the 24 starts.
    pub frame_iterations: usize,
    /// Similarity ICP iterations refining the best start (and after a landmark fit).
    pub frame_refine_iterations: usize,
    /// Surface samples taken on each mesh for the frame search.
    pub frame_samples: usize,
    /// A frame whose robust residual exceeds this fraction of the template's RMS
    /// radius is refused ([`RegisterError::NoFace`]).
    pub max_frame_residual: f64,
    /// Move every accepted vertex onto its closest target point at the end.
    pub project_to_surface: bool,
}

impl Default for RegisterParams {
    fn default() -> Self {
        Self {
            stiffness: vec![50.0, 20.0, 8.0, 3.0, 1.0, 0.4, 0.15, 0.05],
            gamma: 1.0,
            landmark_weight: 10.0,
            landmark_weight_final: 1.0,
            iterations_per_level: 6,
            convergence_m: 2e-5,
            reject_distance_m: 0.03,
            reject_angle: 60f64.to_radians(),
            frame_iterations: 8,
            frame_refine_iterations: 40,
            frame_samples: 600,
            max_frame_residual: 0.12,
            project_to_surface: false,
        }
    }
}

/// The result of [`register`].
#[derive(Clone, Debug, PartialEq)]
pub struct Registration {
    /// The template's welded vertices deformed onto the target, in the target's own
    /// frame and units.
    pub deformed: Vec<DVec3>,
    /// The landmarks used, on the target surface, target frame: every template
    /// landmark, the user's where given (projected onto the surface), the template's
    /// carried by the fit elsewhere.
    pub landmarks: Vec<Landmark>,
    /// Which of `landmarks` the user gave.
    pub landmarks_given: Vec<bool>,
    /// Target frame → template frame.
    pub frame: HeadFrame,
    /// RMS distance of the deformed non-free vertices to the target surface, metres
    /// at the template's scale.
    pub residual_rms_m: f64,
    /// Largest such distance, metres at the template's scale.
    pub residual_max_m: f64,
    /// Non-free template vertices whose last correspondence was accepted.
    pub matched: usize,
    /// Non-free template vertices.
    pub non_free: usize,
    /// Sparse solves done (ICP iterations over all stiffness levels).
    pub solves: usize,
}

/// Fewest vertices (used by a triangle) a target may have.
pub const MIN_TARGET_VERTICES: usize = 50;

/// Marks the vertices within `rings` edges of a boundary loop (the openings' rims and
/// the neck cut): the usual free vertices of the data term.
pub fn vertices_near_boundary(mesh: &TriMesh, rings: usize) -> Vec<bool> {
    let topology = Topology::new(mesh);
    let mut mark = vec![false; mesh.positions.len()];
    for cycle in topology.boundary_loops(mesh) {
        for v in cycle {
            if let Some(m) = mark.get_mut(v as usize) {
                *m = true;
            }
        }
    }
    let neighbours = vertex_neighbours(mesh);
    for _ in 0..rings {
        let current = mark.clone();
        for (v, n) in neighbours.iter().enumerate() {
            if !current[v] && n.iter().any(|&u| current[u as usize]) {
                mark[v] = true;
            }
        }
    }
    mark
}

/// Sorted unique neighbours of each vertex along triangle edges.
pub(crate) fn vertex_neighbours(mesh: &TriMesh) -> Vec<Vec<u32>> {
    let mut n = vec![Vec::new(); mesh.positions.len()];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if let (Some(_), Some(_)) = (n.get(a as usize), n.get(b as usize)) {
                n[a as usize].push(b);
                n[b as usize].push(a);
            }
        }
    }
    for list in &mut n {
        list.sort_unstable();
        list.dedup();
    }
    n
}

/// Checks the target is a plausible mesh before any fitting: valid, big enough, not flat.
pub(crate) fn check_target(target: &TriMesh) -> Result<(), RegisterError> {
    target.validate()?;
    let mut used = vec![false; target.positions.len()];
    for t in &target.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let vertices = used.iter().filter(|&&u| u).count();
    if vertices < MIN_TARGET_VERTICES {
        return Err(RegisterError::TooSmall {
            vertices,
            triangles: target.triangles.len(),
            min_vertices: MIN_TARGET_VERTICES,
        });
    }
    let (_, extents) = frame::principal_extents(target);
    if extents[2] <= 0.05 * extents[0] {
        return Err(RegisterError::Flat { percent: 100.0 * extents[2] / extents[0].max(f64::MIN_POSITIVE) });
    }
    Ok(())
}

/// Checks the template inputs (the caller's data, not the user's).
fn check_template(
    template: &TriMesh,
    template_landmarks: &[(String, u32)],
    free: &[bool],
) -> Result<(), RegisterError> {
    template.validate().map_err(|e| RegisterError::Template(e.to_string()))?;
    if free.len() != template.positions.len() {
        return Err(RegisterError::Template(format!(
            "the free-vertex mask has {} entries for {} template vertices",
            free.len(),
            template.positions.len()
        )));
    }
    for (name, v) in template_landmarks {
        if *v as usize >= template.positions.len() {
            return Err(RegisterError::Template(format!(
                "landmark {name:?} is on vertex {v}, but the template has {} vertices",
                template.positions.len()
            )));
        }
    }
    Ok(())
}

/// The user's landmarks matched to the template's: `(template vertex, target position)`
/// per template landmark, `None` where not given.
fn match_landmarks(
    template_landmarks: &[(String, u32)],
    given: &[Landmark],
) -> Result<Vec<Option<DVec3>>, RegisterError> {
    let mut out = vec![None; template_landmarks.len()];
    for l in given {
        let Some(k) = template_landmarks.iter().position(|(n, _)| *n == l.name) else {
            let known = template_landmarks.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ");
            return Err(RegisterError::UnknownLandmark { name: l.name.clone(), known });
        };
        if out[k].is_some() {
            return Err(RegisterError::DuplicateLandmark(l.name.clone()));
        }
        if !l.position.is_finite() {
            return Err(RegisterError::NonFiniteLandmark(l.name.clone()));
        }
        out[k] = Some(l.position);
    }
    Ok(out)
}

/// Registers `template` onto `target`; see the module documentation.
///
/// - `template_landmarks`: the template's named landmarks as `(name, welded vertex)`;
/// - `free`: per template vertex, whether it is left out of the data term (openings'
///   rims, the neck cut, the back of the head: they follow their neighbours through the
///   stiffness term);
/// - `target_landmarks`: the user's landmarks in the target's frame; three or more
///   (not in a line) set the initial frame, and all of them pull in the non-rigid fit.
///
/// Errors: the target is not a mesh, too small, flat, fits no head orientation, or the
/// landmarks are inconsistent ([`RegisterError`]); never a result that does not lie on
/// the target.
pub fn register(
    template: &TriMesh,
    template_landmarks: &[(String, u32)],
    free: &[bool],
    target: &TriMesh,
    target_landmarks: Option<&[Landmark]>,
    params: &RegisterParams,
    progress: &mut dyn FnMut(RegisterStage, f64),
) -> Result<Registration, RegisterError> {
    register_with(template, template_landmarks, free, target, target_landmarks, params, &mut |s, f| {
        progress(s, f);
        ControlFlow::Continue(())
    })
}

/// [`register`] with a progress callback that may stop it: it hears every ICP step of
/// the frame search and of the non-rigid fit (tens of milliseconds apart natively: the
/// template's size sets the cost of a step), and answering `Break` ends the
/// registration there with [`RegisterError::Cancelled`].
pub fn register_with(
    template: &TriMesh,
    template_landmarks: &[(String, u32)],
    free: &[bool],
    target: &TriMesh,
    target_landmarks: Option<&[Landmark]>,
    params: &RegisterParams,
    progress: &mut dyn FnMut(RegisterStage, f64) -> ControlFlow<()>,
) -> Result<Registration, RegisterError> {
    check_template(template, template_landmarks, free)?;
    check_target(target)?;
    let given = match target_landmarks {
        Some(l) => match_landmarks(template_landmarks, l)?,
        None => vec![None; template_landmarks.len()],
    };
    let target_bvh = TriangleBvh::new(target)?;
    // The frame from the landmarks as given; the fit and the output use them projected
    // onto the surface.
    let pairs: Vec<(DVec3, DVec3)> = template_landmarks
        .iter()
        .zip(&given)
        .filter_map(|((_, v), g)| g.map(|g| (g, template.positions[*v as usize])))
        .collect();
    let given: Vec<Option<DVec3>> =
        given.iter().map(|p| p.map(|p| target_bvh.closest_point(p).point)).collect();
    go_on(progress(RegisterStage::Frame, 0.0))?;
    let frame = frame::frame_with_landmarks(target, &target_bvh, template, &pairs, params, progress)?;
    go_on(progress(RegisterStage::Frame, 1.0))?;

    let landmark_targets: Vec<(u32, DVec3)> = template_landmarks
        .iter()
        .zip(&given)
        .filter_map(|((_, v), g)| g.map(|g| (*v, frame.to_template.apply(g))))
        .collect();
    go_on(progress(RegisterStage::NonRigid, 0.0))?;
    let fit = nicp::fit(template, free, target, &frame.to_template, &landmark_targets, params, progress)?;
    go_on(progress(RegisterStage::Finish, 0.0))?;

    let back = frame.to_template.inverse();
    let deformed: Vec<DVec3> = fit.positions.iter().map(|&p| back.apply(p)).collect();
    if deformed.iter().any(|p| !p.is_finite()) {
        return Err(RegisterError::FitFailed("the deformed template is not finite".into()));
    }
    let mut landmarks = Vec::with_capacity(template_landmarks.len());
    let mut landmarks_given = Vec::with_capacity(template_landmarks.len());
    for ((name, v), g) in template_landmarks.iter().zip(&given) {
        let position = match g {
            Some(p) => *p,
            None => target_bvh.closest_point(deformed[*v as usize]).point,
        };
        landmarks.push(Landmark { name: name.clone(), position });
        landmarks_given.push(g.is_some());
    }
    go_on(progress(RegisterStage::Finish, 1.0))?;
    Ok(Registration {
        deformed,
        landmarks,
        landmarks_given,
        frame,
        residual_rms_m: fit.residual_rms,
        residual_max_m: fit.residual_max,
        matched: fit.matched,
        non_free: fit.non_free,
        solves: fit.solves,
    })
}
