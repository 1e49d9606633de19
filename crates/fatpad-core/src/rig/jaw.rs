//! The jaw: a special handle whose value is a rotation of the lower face about the
//! jaw joint (docs/design.md, "The jaw").
//!
//! The cages' handles cannot open a mouth: on `jawOpen` the chin travels 3–4 cm on an
//! arc about the condyles, and a single cage vertex moves its skin point by only
//! φ_h ≈ 0.1–0.2 of its own move (docs/rig-candidates.md). The jaw is a skinned bone:
//! every face vertex v has a jaw weight `w(v)` in [0, 1] (1 on the chin and lower lip,
//! 0 on the upper face and at the neck cut, harmonic in between), and the jaw's value
//! `j = (open, yaw, forward)` (radians, radians, metres) moves it by
//!
//! ```text
//! J(v) = p + R_up(w·yaw) · R_lateral(w·open) · (V0(v) − p) + w·forward·f − V0(v)
//! ```
//!
//! with `p` the pivot (between the condyles, on the midplane), `R_a(θ)` the rotation by
//! θ about axis a through p, and (lateral, up, forward) the jaw's axes. The pose is
//! `V0 + Σ_h W_h·Δ_h + J`: the handles' terms add on top of the jaw's, so the pose
//! stays a pure function of the handle values, and a jaw value of zero leaves every
//! vertex bit for bit at rest. In a [`Pose`] the jaw is the entry [`JAW_HANDLE`] of
//! `offsets`.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::*;

/// The name of the jaw in a pose's offsets: its value is `(open, yaw, forward)`, radians,
/// radians, metres. Opening turns the chin down and back about the lateral axis; yaw turns
/// it toward the face's left (+X, `jawLeft`) about the up axis; forward slides it along
/// the face's forward axis (`jawForward`).
pub const JAW_HANDLE: &str = "jaw";

/// What the bake needs to build a jaw ([`Jaw::new`]).
#[derive(Clone, Debug, PartialEq)]
pub struct JawSpec {
    /// The point the jaw turns about (between the condyles), model space.
    pub pivot: DVec3,
    /// The jaw handle's skin point (the chin), a face vertex.
    pub chin: u32,
    /// Half the width of the band across the border between lower-face and upper-face pads
    /// over which the weight falls from 1 to 0, metres along the mesh. Default 1.5 cm.
    pub band: f64,
    /// The same toward the vertices in no pad (the throat under the chin, the neck, the
    /// ears, the back of the head). Default 4.5 cm.
    pub neck_band: f64,
}

impl JawSpec {
    /// The default band (1.5 cm: the mouth corners and the lower cheek take about half
    /// of the jaw's motion, as in the default face's `jawOpen`).
    pub const BAND: f64 = 0.015;
    /// The default neck band (4.5 cm: the skin under the chin stretches toward the throat,
    /// as in the default face's `jawOpen`, instead of swinging with the jaw; of 1.5, 3, 4.5,
    /// 5.5 and 6.5 cm it leaves the least of `jawOpen` after the study's 10 drags,
    /// docs/rig-candidates.md).
    pub const NECK_BAND: f64 = 0.045;

    /// The jaw of a rig's face in the rig frame (+Y up, +Z forward) from three landmarks
    /// (face vertices): the tops of the ears and the chin (docs/landmarks.md). The
    /// condyles sit just in front of the tragus, at its height: the pivot is on the
    /// midplane between the ear tops, lowered by 0.3 and moved forward by 0.1 of the
    /// height and depth from the ear tops to the chin (on the default face 3.1 cm below
    /// and 1.0 cm in front of the ear tops). The jaw's skin point is that of the
    /// lower-face handle nearest the chin landmark (the default face's `chin.center`, 6 mm
    /// below it), so that a person who grabs the chin can take the jaw or the chin's pad;
    /// the landmark itself when the rig has no lower-face handle. `None` when a landmark
    /// is not one of the face's vertices.
    pub fn from_landmarks(rig: &Rig, ear_left: u32, ear_right: u32, chin: u32) -> Option<JawSpec> {
        let rest = &rig.rest;
        let (l, r, c) =
            (rest.get(ear_left as usize)?, rest.get(ear_right as usize)?, rest.get(chin as usize)?);
        let ears = (*l + *r) * 0.5;
        let to_chin = *c - ears;
        let pivot = ears + DVec3::new(0.0, 0.3 * to_chin.y, 0.1 * to_chin.z);
        let skin = rig
            .handles
            .iter()
            .filter(|h| h.cage == 1)
            .map(|h| h.point.nearest_vertex())
            .min_by(|&a, &b| rest[a as usize].distance(*c).total_cmp(&rest[b as usize].distance(*c)))
            .unwrap_or(chin);
        Some(JawSpec { pivot, chin: skin, band: Self::BAND, neck_band: Self::NECK_BAND })
    }
}

/// A baked jaw: pivot, axes, the chin and the per-vertex jaw weights.
#[derive(Clone, Debug, PartialEq)]
pub struct Jaw {
    /// The point the jaw turns about.
    pub pivot: DVec3,
    /// Unit axes: lateral (opening turns about it; toward the face's left), up (yaw turns
    /// about it), forward (protrusion slides along it). The rig's +X, +Y, +Z when baked.
    pub axes: [DVec3; 3],
    /// The jaw handle's skin point, a face vertex.
    pub chin: u32,
    /// Face vertices with a non-zero jaw weight, ascending.
    pub vertices: Vec<u32>,
    /// The jaw weight of each, in (0, 1].
    pub weights: Vec<f64>,
}

/// Why a jaw cannot be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum JawError {
    /// The pivot or the band is not a finite number (the band also not negative).
    #[error("jaw: pivot {pivot:?} or band {band} is not usable")]
    BadSpec {
        /// The pivot given.
        pivot: [f64; 3],
        /// The band given.
        band: f64,
    },
    /// The chin is not a face vertex.
    #[error("jaw: chin vertex {chin} is not one of the face's {count} vertices")]
    NoSuchChin {
        /// The chin given.
        chin: u32,
        /// Face vertex count.
        count: usize,
    },
    /// No vertex of a lower-face pad is far enough from the upper-face pads to ride the
    /// jaw fully (the rig has no lower-face pads, or the band swallows them).
    #[error("jaw: no lower-face vertex lies {band} m or more from the upper-face pads")]
    NoJawRegion {
        /// The band.
        band: f64,
    },
    /// The chin does not ride the jaw (its weight is below ½).
    #[error("jaw: the chin (vertex {chin}) has jaw weight {weight}, under 0.5")]
    ChinOffJaw {
        /// The chin.
        chin: u32,
        /// Its weight.
        weight: f64,
    },
    /// Stored jaw data that does not fit the rig (a reader's check).
    #[error("jaw: {0}")]
    Parts(String),
}

/// Conjugate-gradient iterations per free vertex at most in the weights' solve (a bound,
/// never reached on a face: it converges in a few hundred).
const CG_ITERATIONS_PER_VERTEX: usize = 4;

impl Jaw {
    /// Builds the jaw of a face from its pads (`Pad::cage` 0: upper face, 1: lower face).
    ///
    /// Weights: 1 on vertices of lower-face pads only that lie at least `band` along the
    /// mesh (Dijkstra over edges) from every upper-face-only vertex and at least
    /// `neck_band` from every vertex in no pad; 0 on upper-face-only vertices at least
    /// `band` from every lower-face-only vertex, on vertices in no pad at least
    /// `neck_band` from every lower-face-only vertex, and on open borders outside every pad
    /// (the neck cut); the rest (the bands, the overlap rings, the underside of the chin)
    /// the harmonic interpolation of those (uniform graph Laplacian, conjugate gradients),
    /// so the skin between the jaw and the fixed face stretches smoothly and never tears. Across the mouth the mesh distance goes round
    /// the corners, so the lower lip rides the jaw and the upper lip stays.
    pub fn new(
        rest: &[DVec3],
        triangles: &[[u32; 3]],
        pads: &[Pad],
        spec: &JawSpec,
    ) -> Result<Jaw, JawError> {
        let n = rest.len();
        let usable = |b: f64| b.is_finite() && b >= 0.0;
        if !(spec.pivot.is_finite() && usable(spec.band) && usable(spec.neck_band)) {
            return Err(JawError::BadSpec { pivot: spec.pivot.to_array(), band: spec.band });
        }
        if spec.chin as usize >= n {
            return Err(JawError::NoSuchChin { chin: spec.chin, count: n });
        }
        let mut upper = vec![false; n];
        let mut lower = vec![false; n];
        for p in pads {
            let side = if p.cage == 0 { &mut upper } else { &mut lower };
            for &v in &p.vertices {
                if let Some(s) = side.get_mut(v as usize) {
                    *s = true;
                }
            }
        }
        let neighbours = neighbours(n, triangles);
        let upper_only: Vec<bool> = (0..n).map(|v| upper[v] && !lower[v]).collect();
        let lower_only: Vec<bool> = (0..n).map(|v| lower[v] && !upper[v]).collect();
        let d_up = mesh_distance(rest, &neighbours, &upper_only);
        let d_low = mesh_distance(rest, &neighbours, &lower_only);
        let no_pad: Vec<bool> = (0..n).map(|v| !upper[v] && !lower[v]).collect();
        let d_none = mesh_distance(rest, &neighbours, &no_pad);
        let border = border_vertices(n, triangles);
        let mut fixed: Vec<Option<f64>> = vec![None; n];
        for v in 0..n {
            if lower_only[v] && d_up[v] >= spec.band && d_none[v] >= spec.neck_band {
                fixed[v] = Some(1.0);
            } else if (upper_only[v] && d_low[v] >= spec.band)
                || (no_pad[v] && (d_low[v] >= spec.neck_band || border[v]))
            {
                fixed[v] = Some(0.0);
            }
        }
        if !fixed.contains(&Some(1.0)) {
            return Err(JawError::NoJawRegion { band: spec.band });
        }
        let w = harmonic(&neighbours, &fixed);
        let chin_weight = w[spec.chin as usize];
        if chin_weight < 0.5 {
            return Err(JawError::ChinOffJaw { chin: spec.chin, weight: chin_weight });
        }
        let (vertices, weights) =
            (0..n as u32).zip(w).filter(|&(_, w)| w > WEIGHT_FLOOR).map(|(v, w)| (v, w.min(1.0))).unzip();
        Ok(Jaw {
            pivot: spec.pivot,
            axes: [DVec3::X, DVec3::Y, DVec3::Z],
            chin: spec.chin,
            vertices,
            weights,
        })
    }

    /// Checks stored jaw data against a face of `n` vertices: finite pivot, unit and
    /// orthogonal axes, ascending in-range vertices, weights in (0, 1], the chin a face
    /// vertex. What a rig reader calls.
    pub fn check(&self, n: usize) -> Result<(), JawError> {
        let bad = |what: String| Err(JawError::Parts(what));
        if !self.pivot.is_finite() {
            return bad("the pivot is not finite".into());
        }
        let [a, b, c] = self.axes;
        let unit = |v: DVec3| v.is_finite() && (v.length() - 1.0).abs() < 1e-6;
        if !(unit(a)
            && unit(b)
            && unit(c)
            && a.dot(b).abs() < 1e-6
            && a.dot(c).abs() < 1e-6
            && b.dot(c).abs() < 1e-6)
        {
            return bad("the axes are not orthonormal".into());
        }
        if self.chin as usize >= n {
            return bad(format!("chin vertex {} of a face of {n}", self.chin));
        }
        if self.vertices.len() != self.weights.len() {
            return bad(format!("{} vertices and {} weights", self.vertices.len(), self.weights.len()));
        }
        if self.vertices.windows(2).any(|p| p[0] >= p[1])
            || self.vertices.last().is_some_and(|&v| v as usize >= n)
        {
            return bad("vertices are not ascending face vertices".into());
        }
        if let Some(w) = self.weights.iter().find(|w| !(**w > 0.0 && **w <= 1.0)) {
            return bad(format!("weight {w} is not in (0, 1]"));
        }
        Ok(())
    }

    /// The jaw weight of face vertex `v` (0 off the jaw).
    pub fn weight(&self, v: u32) -> f64 {
        self.vertices.binary_search(&v).map_or(0.0, |i| self.weights[i])
    }

    /// `J(v)` of the module documentation for a point at rest `p` of weight `w`.
    pub fn displacement(&self, p: DVec3, w: f64, value: DVec3) -> DVec3 {
        let [lateral, up, forward] = self.axes;
        let r = DMat3::from_axis_angle(up, w * value.y) * DMat3::from_axis_angle(lateral, w * value.x);
        self.pivot + r * (p - self.pivot) + forward * (w * value.z) - p
    }

    /// Adds the jaw's displacement under `value` to `out` (face vertices, rest `rest`).
    pub(crate) fn add(&self, rest: &[DVec3], value: DVec3, out: &mut [DVec3]) {
        for (&v, &w) in self.vertices.iter().zip(&self.weights) {
            out[v as usize] += self.displacement(rest[v as usize], w, value);
        }
    }

    /// The jaw value that puts the chin at `target`, the chin being at `base` with the jaw
    /// at rest (what the handles make there), starting from `start`. Returns the value and
    /// the residual distance (the same Levenberg–Marquardt as a handle's drag).
    pub(crate) fn solve(&self, rest: &[DVec3], base: DVec3, target: DVec3, start: DVec3) -> (DVec3, f64) {
        let (p, w) = (rest[self.chin as usize], self.weight(self.chin));
        let f = |j: DVec3| base + self.displacement(p, w, j) - target;
        match solve3(f, start, 1.0, SOLVE_ITERATIONS) {
            Ok(found) => found,
            Err(_) => (start, f(start).length()),
        }
    }
}

/// Harmonic weights smaller than this are dropped (their displacement is under a
/// nanometre for a 10 cm jaw at any angle).
const WEIGHT_FLOOR: f64 = 1e-8;

/// Each vertex's neighbours along the triangles' edges, ascending, without repeats.
fn neighbours(n: usize, triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut out = vec![Vec::new(); n];
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if (a as usize) < n && (b as usize) < n && a != b {
                out[a as usize].push(b);
                out[b as usize].push(a);
            }
        }
    }
    for list in &mut out {
        list.sort_unstable();
        list.dedup();
    }
    out
}

/// Vertices on an edge used by one triangle only (open borders: eyes, mouth, neck cut).
fn border_vertices(n: usize, triangles: &[[u32; 3]]) -> Vec<bool> {
    let mut count: HashMap<(u32, u32), u32> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut border = vec![false; n];
    for ((a, b), c) in count {
        if c == 1 {
            for v in [a, b] {
                if let Some(f) = border.get_mut(v as usize) {
                    *f = true;
                }
            }
        }
    }
    border
}

/// Shortest distance along mesh edges from the `source` vertices (Dijkstra); infinite
/// where none is reachable.
fn mesh_distance(rest: &[DVec3], neighbours: &[Vec<u32>], source: &[bool]) -> Vec<f64> {
    #[derive(PartialEq)]
    struct Key(f64);
    impl Eq for Key {}
    impl PartialOrd for Key {
        fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(other))
        }
    }
    impl Ord for Key {
        fn cmp(&self, other: &Self) -> std::cmp::Ordering {
            self.0.total_cmp(&other.0)
        }
    }
    let mut dist = vec![f64::INFINITY; rest.len()];
    let mut heap = BinaryHeap::new();
    for (v, &s) in source.iter().enumerate() {
        if s {
            dist[v] = 0.0;
            heap.push(Reverse((Key(0.0), v as u32)));
        }
    }
    while let Some(Reverse((Key(d), v))) = heap.pop() {
        if d > dist[v as usize] {
            continue;
        }
        for &u in &neighbours[v as usize] {
            let nd = d + rest[v as usize].distance(rest[u as usize]);
            if nd < dist[u as usize] {
                dist[u as usize] = nd;
                heap.push(Reverse((Key(nd), u)));
            }
        }
    }
    dist
}

/// The harmonic function of the uniform graph Laplacian with the `fixed` values as
/// Dirichlet conditions: every free vertex the mean of its neighbours. Conjugate
/// gradients on the free vertices (the system is symmetric positive definite on every
/// part of the mesh that touches a fixed vertex; a part that touches none stays 0).
fn harmonic(neighbours: &[Vec<u32>], fixed: &[Option<f64>]) -> Vec<f64> {
    let n = fixed.len();
    let free: Vec<u32> = (0..n as u32).filter(|&v| fixed[v as usize].is_none()).collect();
    let mut slot = vec![usize::MAX; n];
    for (i, &v) in free.iter().enumerate() {
        slot[v as usize] = i;
    }
    // A x = b with A = D − adjacency on the free vertices, b = Σ fixed neighbour values.
    let apply = |x: &[f64], out: &mut [f64]| {
        for (i, &v) in free.iter().enumerate() {
            let nb = &neighbours[v as usize];
            let mut s = nb.len() as f64 * x[i];
            for &u in nb {
                if let Some(&j) = slot.get(u as usize).filter(|&&j| j != usize::MAX) {
                    s -= x[j];
                }
            }
            out[i] = s;
        }
    };
    let b: Vec<f64> = free
        .iter()
        .map(|&v| neighbours[v as usize].iter().filter_map(|&u| fixed[u as usize]).sum())
        .collect();
    let m = free.len();
    let mut x = vec![0.0; m];
    let mut r = b.clone();
    let mut p = r.clone();
    let mut ap = vec![0.0; m];
    let mut rr: f64 = r.iter().map(|v| v * v).sum();
    let tolerance = 1e-26 * b.iter().map(|v| v * v).sum::<f64>().max(1e-300);
    for _ in 0..CG_ITERATIONS_PER_VERTEX * m.max(1) {
        if rr <= tolerance {
            break;
        }
        apply(&p, &mut ap);
        let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
        if pap <= 0.0 || !pap.is_finite() {
            break;
        }
        let alpha = rr / pap;
        for i in 0..m {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let next: f64 = r.iter().map(|v| v * v).sum();
        let beta = next / rr;
        rr = next;
        for i in 0..m {
            p[i] = r[i] + beta * p[i];
        }
    }
    let mut w: Vec<f64> = fixed.iter().map(|f| f.unwrap_or(0.0)).collect();
    for (i, &v) in free.iter().enumerate() {
        w[v as usize] = x[i].clamp(0.0, 1.0);
    }
    w
}

impl Rig {
    /// This rig with a jaw built from `spec` ([`Jaw::new`] on the rig's rest face and pads).
    pub fn with_jaw(&self, spec: &JawSpec) -> Result<Rig, RigError> {
        if self.handle_index(JAW_HANDLE).is_some() {
            return Err(RigError::Spec(format!("a handle is named `{JAW_HANDLE}`, the jaw's name")));
        }
        let mut rig = self.clone();
        rig.jaw = Some(Jaw::new(&self.rest, &self.triangles, &self.pads, spec)?);
        Ok(rig)
    }

    /// How many things a person can grab: the handles, then the jaw if the rig has one
    /// (grab index `handles.len()`).
    pub fn grab_count(&self) -> usize {
        self.handles.len() + usize::from(self.jaw.is_some())
    }

    /// The name of grab `k` ([`Rig::grab_count`]): a handle's, or [`JAW_HANDLE`].
    pub fn grab_name(&self, k: usize) -> &str {
        self.handles.get(k).map_or(JAW_HANDLE, |h| h.name.as_str())
    }

    /// The skin point of grab `k`: a handle's, or the jaw's chin vertex.
    pub fn grab_point(&self, k: usize) -> Option<SkinPoint> {
        match self.handles.get(k) {
            Some(h) => Some(h.point),
            None if k == self.handles.len() => self.jaw.as_ref().map(|j| SkinPoint::vertex(j.chin)),
            None => None,
        }
    }

    /// The grab of this name: a handle's index, or `handles.len()` for [`JAW_HANDLE`] when
    /// the rig has a jaw.
    pub fn grab_index(&self, name: &str) -> Option<usize> {
        self.handle_index(name)
            .or_else(|| (name == JAW_HANDLE && self.jaw.is_some()).then_some(self.handles.len()))
    }

    /// Whether grab `k` is the jaw.
    pub fn is_jaw(&self, k: usize) -> bool {
        k == self.handles.len() && self.jaw.is_some()
    }

    /// The jaw's value under `pose` (zero when the pose has none).
    pub fn jaw_value(&self, pose: &Pose) -> Result<DVec3, RigError> {
        match pose.offsets.get(JAW_HANDLE) {
            None => Ok(DVec3::ZERO),
            Some(_) if self.jaw.is_none() => Err(RigError::UnknownHandle(JAW_HANDLE.into())),
            Some(d) if !d.is_finite() => Err(RigError::NonFiniteOffset(JAW_HANDLE.into())),
            Some(&d) => Ok(d),
        }
    }

    /// Adds the jaw's displacement under `pose` to `out`; nothing when its value is zero.
    pub(crate) fn add_jaw(&self, pose: &Pose, out: &mut [DVec3]) -> Result<(), RigError> {
        let value = self.jaw_value(pose)?;
        if let (Some(jaw), false) = (&self.jaw, value == DVec3::ZERO) {
            jaw.add(&self.rest, value, out);
        }
        Ok(())
    }

    /// The jaw's displacement of face vertex `v` under `pose`.
    pub(crate) fn jaw_displacement_at(&self, pose: &Pose, v: u32) -> Result<DVec3, RigError> {
        let value = self.jaw_value(pose)?;
        Ok(match &self.jaw {
            Some(jaw) if value != DVec3::ZERO => {
                let w = jaw.weight(v);
                if w == 0.0 {
                    DVec3::ZERO
                } else {
                    jaw.displacement(self.rest[v as usize], w, value)
                }
            }
            _ => DVec3::ZERO,
        })
    }

    /// The jaw's displacement of the surface point `point` under `pose`: its corners'
    /// displacements mixed by its weights (the vertex's own for a point on a vertex).
    pub(crate) fn jaw_displacement_at_point(
        &self,
        pose: &Pose,
        point: &SkinPoint,
    ) -> Result<DVec3, RigError> {
        match point.as_vertex() {
            Some(v) => self.jaw_displacement_at(pose, v),
            None => {
                let mut sum = DVec3::ZERO;
                for k in 0..3 {
                    sum += self.jaw_displacement_at(pose, point.corners[k])? * point.weights[k];
                }
                Ok(sum)
            }
        }
    }

    /// Direct manipulation of the jaw: the value that puts the chin at `target`, the
    /// handles of `pose` unchanged; `chin_without_jaw` is where they put the chin with the
    /// jaw at rest. Returns the value and the residual distance.
    pub(crate) fn solve_jaw(
        &self,
        pose: &Pose,
        chin_without_jaw: DVec3,
        target: DVec3,
    ) -> Result<(DVec3, f64), RigError> {
        let jaw = self.jaw.as_ref().ok_or_else(|| RigError::UnknownHandle(JAW_HANDLE.into()))?;
        if !target.is_finite() {
            return Err(RigError::NonFiniteOffset(JAW_HANDLE.into()));
        }
        let start = self.jaw_value(pose)?;
        Ok(jaw.solve(&self.rest, chin_without_jaw, target, start))
    }
}

#[cfg(test)]
mod tests;
