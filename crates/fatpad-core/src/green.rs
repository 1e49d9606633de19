//! Green coordinates of a closed triangle cage (Lipman, Levin, Cohen-Or 2008,
//! "Green Coordinates", ACM Transactions on Graphics 27(3)), inside and outside.
//!
//! A point η is written as `η = Σ φ_i(η) v_i + Σ ψ_j(η) n_j` over the vertices
//! `v_i` and the outward unit face normals `n_j` of the rest cage; moving the cage
//! moves it to `η' = Σ φ_i c'_i + Σ ψ_j s_j n'_j` (eq. 1 and §4 of the paper),
//! with `s_j` the stretch of face j ([`stretch_factors`]).
//!
//! # How the coordinates are computed
//! Inside the cage, `φ_i` is the double-layer potential of the hat function of
//! vertex i and `ψ_j` the single-layer potential of face j (eq. 5 of the paper).
//! Instead of the paper's `GCTriInt` pseudocode (NaN when η projects onto the line
//! of an edge, as the centre of a cube does, and cancellation in `1 − cos θ` near
//! edges), each face is integrated in closed form, the route of Urago (2000) and
//! Ben-Chen, Weber, Gotsman (2009, "Variational harmonic maps", appendix):
//! with `p_k = v_k − η`, `h = n·p_k` and the unit in-plane outward edge normals `m_k`,
//!
//! * `Ω = ∫ h/r³` is the signed solid angle of the face (Van Oosterom and Strackee
//!   1983, with `atan2`, so it is exact at ±2π and needs no `acos`);
//! * `I_k = ∫_edge 1/r = ln((|a|+|b|+L)/(|a|+|b|−L))`, where the small denominator is
//!   rewritten as `2(|a||b| + a·b)`, or `2|a×b|²/(|a||b| − a·b)` when `a·b < 0`, so
//!   no digit is lost next to the edge;
//! * `W = ∫ (ξ−η)/r³ = n Ω − Σ m_k I_k` (the tangential part by the gradient theorem);
//! * `φ_i += (p_{i+1} × p_{i+2})·W / (8π A)`, because the hat function of corner i is
//!   `(ξ−η)·(p_{i+1} × p_{i+2}) / (2A h)` on the face and `h` cancels;
//! * `ψ_j = (Σ (p_k·m_k) I_k − h Ω) / 4π`, from `div(ξ_∥/r) = 1/r + h²/r³` in the plane.
//!
//! Nothing here divides by a distance: on the plane of a face, on the line of an
//! edge, at a vertex, every quantity is finite. An edge log is infinite only when η
//! lies on that edge, where its coefficients vanish (`d·ln d → 0`), so it is set to 0.
//!
//! # Points on the cage
//! A point on a face (within [`ON_PLANE_RELATIVE`] of its plane, relatively) is
//! counted as inside: its solid angle is taken as +2π, and [`Cage::winding_number`]
//! says 1. The coordinates are continuous across the cage (see below), so the choice
//! changes nothing but the reported winding number.
//!
//! # Outside the cage: the exterior extension
//! Outside, the raw integrals give `Σ φ = 0` and `Σ φ v + Σ ψ n = 0`. The paper
//! (§3.1) continues the coordinates across the face t that η left the cage through:
//! solve `[v1 v2 v3 n; 1 1 1 0]·x = [η; 1]` and add `x_1..3` to φ of the face's
//! corners and `x_4` to ψ_t. The solution is the barycentric coordinates of η's
//! projection onto the face's plane and η's height above it, so it reproduces η
//! and its φ sum to 1; on the face it is exactly the jump of the double layer,
//! which makes the result continuous across t.
//!
//! Which face was crossed is the question. We take the shortest way out: the face
//! holding the closest point of the cage to η. The segment from that point to η
//! crosses nothing else, so the correction is the paper's analytic continuation
//! along a real path, for convex and non-convex cages alike (a ray from an
//! interior point crosses the surface several times in a concave cage and, worse,
//! jumps from one face to the next on every cone through an edge). Any rule that
//! names one face is discontinuous where the named face changes (the bisector
//! surfaces of the closest-point map, in front of every edge and vertex), by
//! `x_A(η) − x_B(η)`, which grows with the distance to the cage and shows in every
//! non-rigid deformation. So near those surfaces we blend: with `d_t` the distance
//! from η to face t and `D = min d_t`,
//!
//! `w_t = g((d_t − D) / (κ D))`, `g(u) = 1 − 3u² + 2u³` on [0, 1], 0 beyond,
//! correction `= Σ w_t x_t / Σ w_t`, with κ = [`EXTERIOR_BLEND`].
//!
//! Where the second-closest face is farther than `(1+κ)·D` (the bulk of the region
//! in front of a face) this is exactly the paper's extension through that face, so
//! the coordinates are harmonic there. Elsewhere it is a partition of unity over
//! affine reproducing corrections, so `Σφ = 1`, `η` and every similarity of the cage
//! are still reproduced exactly, and the weights are continuous: the deformation is
//! continuous everywhere outside and across the cage (on an edge or vertex all
//! candidate corrections coincide). The weights depend on distance ratios only,
//! so the rule is invariant under similarities of the whole cage.
//!
//! In general the correction is multiplied by `1 − w`, `w` the computed winding
//! number: 1 outside, 0 inside (skipped), and whatever makes `Σφ = 1` exactly on
//! the surface itself or in a self-overlapping cage.
//!
//! # Numeric limits (tested)
//! * `Σφ = 1` to 1e-12 everywhere, including on faces, edges and vertices.
//! * `Σ φ v + Σ ψ n = η` at rest, and similarities of the cage, to 1e-12 relative
//!   to `max(|η|, 1)`, inside, outside and 1e6 cage sizes away.
//! * Within δ of an edge or vertex each face's solid angle is only known to about
//!   ε/δ (the direction to the edge is); reproduction there is still within 1e-9
//!   at δ = 1e-9. Exactly on an edge or at a vertex the coordinates are finite and
//!   sum to 1; which one-sided limit they take is not specified.
//! * Deformed positions of points 1e-7 apart, across a face or anywhere outside,
//!   differ by a few 1e-7 under a random deformation (no seam).
//!
//! Cost per point: one square root per cage vertex, one log per edge, one `atan2`
//! and a few cross products per face; outside, a point-to-triangle distance per
//! face on top.

use std::collections::HashMap;
use std::f64::consts::PI;

use glam::DVec3;

use crate::mesh::{MeshError, MeshWarning, TriMesh};

/// A point counts as lying on a face's plane when `|p1·(p2×p3)| ≤ ε·|p1||p2||p3|`
/// (`p_k` the corners relative to the point): about ten times the rounding error of
/// that triple product, so only points within rounding of the plane are affected.
pub const ON_PLANE_RELATIVE: f64 = 1e-14;

/// Width κ of the blend between the exterior extensions of neighbouring faces,
/// relative to the distance to the cage (see the module documentation). 0.5 blends
/// within about 48° of the normal planes through an edge; smaller is closer to a
/// single-face rule but steeper.
pub const EXTERIOR_BLEND: f64 = 0.5;

/// Below this `|1 − winding number|` a point is inside and needs no extension. Deep
/// inside, the winding number is 1 up to rounding (~1e-15); next to an edge it is
/// off by up to ε/distance, and the extension (scaled by that tiny amount) keeps
/// `Σφ = 1` there. Skipping costs at most this in `Σφ` and this times |η|.
const INSIDE_TOLERANCE: f64 = 1e-13;

const FOUR_PI: f64 = 4.0 * PI;

/// How many times [`Cage::coordinates_many_with_progress`] reports progress, about.
const PROGRESS_STEPS: usize = 100;

/// Why a cage, a point or a deformed cage cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GreenError {
    /// The cage mesh fails [`TriMesh::validate`] (empty, index out of range,
    /// non-finite vertex, repeated vertex in a triangle).
    #[error("invalid cage: {0}")]
    InvalidCage(#[from] MeshError),
    /// An edge has only one triangle: the cage is not closed.
    #[error("the cage is open: edge {a}-{b} has only one triangle")]
    OpenCage {
        /// Smaller vertex of the edge.
        a: u32,
        /// Larger vertex of the edge.
        b: u32,
    },
    /// An edge has more than two triangles.
    #[error("the cage is not a manifold: edge {a}-{b} has {triangles} triangles")]
    NonManifoldEdge {
        /// Smaller vertex of the edge.
        a: u32,
        /// Larger vertex of the edge.
        b: u32,
        /// Number of triangles on it.
        triangles: usize,
    },
    /// The two triangles on an edge traverse it in the same direction.
    #[error("the triangles on cage edge {a}-{b} have opposite orientations")]
    InconsistentOrientation {
        /// Smaller vertex of the edge.
        a: u32,
        /// Larger vertex of the edge.
        b: u32,
    },
    /// A face has (near) zero area, so it has no normal
    /// (area below [`crate::mesh::DEGENERATE_RELATIVE_AREA`] × longest edge²).
    #[error("cage face {face} is degenerate (area {area:e})")]
    DegenerateFace {
        /// Face number.
        face: usize,
        /// Its area.
        area: f64,
    },
    /// A cage vertex no face uses: it would have no influence at all.
    #[error("cage vertex {vertex} is used by no face")]
    UnusedVertex {
        /// Vertex number.
        vertex: u32,
    },
    /// The cage encloses no positive volume: its normals point inward, or it is flat.
    #[error("the cage encloses a signed volume of {volume:e}: its normals must point outward")]
    NotOutward {
        /// Signed enclosed volume (negative for an inward cage).
        volume: f64,
    },
    /// A query point is NaN or infinite.
    #[error("point {index} is not finite ({x}, {y}, {z})")]
    NonFinitePoint {
        /// Index in the slice of points (0 for a single point).
        index: usize,
        /// x coordinate.
        x: f64,
        /// y coordinate.
        y: f64,
        /// z coordinate.
        z: f64,
    },
    /// A deformed cage vertex is NaN or infinite.
    #[error("deformed cage vertex {vertex} is not finite")]
    NonFiniteVertex {
        /// Vertex number.
        vertex: usize,
    },
    /// The deformed cage does not have as many vertices as the rest cage.
    #[error("the cage has {expected} vertices but {actual} deformed vertices were given")]
    VertexCountMismatch {
        /// Vertices of the rest cage.
        expected: usize,
        /// Vertices given.
        actual: usize,
    },
    /// Coordinates made for another cage (other vertex or face count).
    #[error(
        "coordinates for {vertices} vertices and {faces} faces do not fit a cage with \
         {cage_vertices} vertices and {cage_faces} faces"
    )]
    CoordinateMismatch {
        /// Vertices the coordinates have.
        vertices: usize,
        /// Faces the coordinates have.
        faces: usize,
        /// Vertices of the cage.
        cage_vertices: usize,
        /// Faces of the cage.
        cage_faces: usize,
    },
    /// Flat coordinate arrays whose lengths do not make a table of whole rows
    /// ([`CoordinateTable::from_parts`]).
    #[error(
        "a coordinate table for {vertex_count} cage vertices and {face_count} faces cannot have \
         {phi_len} φ and {psi_len} ψ values"
    )]
    TableShape {
        /// Cage vertices (φ per row).
        vertex_count: usize,
        /// Cage faces (ψ per row).
        face_count: usize,
        /// φ values given.
        phi_len: usize,
        /// ψ values given.
        psi_len: usize,
    },
    /// A coordinate in a table is NaN or infinite ([`CoordinateTable::from_parts`]).
    #[error("the coordinates of point {point} are not finite")]
    NonFiniteCoordinate {
        /// Row (point) of the first non-finite value.
        point: usize,
    },
}

/// Green coordinates of one point: `φ` per cage vertex, `ψ` per cage face.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GreenCoordinates {
    /// One value per cage vertex; sums to 1.
    pub phi: Vec<f64>,
    /// One value per cage face, the weight of its (stretched) normal.
    pub psi: Vec<f64>,
}

/// Green coordinates of many points in two flat arrays, one row per point: what
/// [`Cage::coordinates_many`] returns, without an allocation per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CoordinateTable {
    vertex_count: usize,
    face_count: usize,
    phi: Vec<f64>,
    psi: Vec<f64>,
}

impl CoordinateTable {
    /// A table from its flat parts, as [`CoordinateTable::phi_flat`] and
    /// [`CoordinateTable::psi_flat`] give them back: `phi` point-major with
    /// `vertex_count` values per point, `psi` with `face_count` per point.
    ///
    /// Errors: [`GreenError::TableShape`] if either count is 0 or the lengths are not
    /// the same whole number of rows, [`GreenError::NonFiniteCoordinate`] for a NaN
    /// or infinite value (naming its point).
    pub fn from_parts(
        vertex_count: usize,
        face_count: usize,
        phi: Vec<f64>,
        psi: Vec<f64>,
    ) -> Result<Self, GreenError> {
        let shape =
            || GreenError::TableShape { vertex_count, face_count, phi_len: phi.len(), psi_len: psi.len() };
        if vertex_count == 0 || face_count == 0 {
            return Err(shape());
        }
        let points = phi.len() / vertex_count;
        if points * vertex_count != phi.len() || points.checked_mul(face_count) != Some(psi.len()) {
            return Err(shape());
        }
        let bad_phi = phi.iter().position(|x| !x.is_finite()).map(|i| i / vertex_count);
        let bad_psi = psi.iter().position(|x| !x.is_finite()).map(|i| i / face_count);
        if let Some(point) = match (bad_phi, bad_psi) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        } {
            return Err(GreenError::NonFiniteCoordinate { point });
        }
        Ok(Self { vertex_count, face_count, phi, psi })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.phi.len().checked_div(self.vertex_count).unwrap_or(0)
    }

    /// Whether the table has no points.
    pub fn is_empty(&self) -> bool {
        self.phi.is_empty()
    }

    /// Number of cage vertices (length of a φ row).
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// Number of cage faces (length of a ψ row).
    pub fn face_count(&self) -> usize {
        self.face_count
    }

    /// φ of point `point`. Panics if `point ≥ len()`, as slice indexing does.
    pub fn phi(&self, point: usize) -> &[f64] {
        &self.phi[point * self.vertex_count..(point + 1) * self.vertex_count]
    }

    /// ψ of point `point`. Panics if `point ≥ len()`, as slice indexing does.
    pub fn psi(&self, point: usize) -> &[f64] {
        &self.psi[point * self.face_count..(point + 1) * self.face_count]
    }

    /// The coordinates of point `point` as an owned value; `None` if out of range.
    pub fn get(&self, point: usize) -> Option<GreenCoordinates> {
        (point < self.len())
            .then(|| GreenCoordinates { phi: self.phi(point).to_vec(), psi: self.psi(point).to_vec() })
    }

    /// All φ, point-major (`len() × vertex_count()`).
    pub fn phi_flat(&self) -> &[f64] {
        &self.phi
    }

    /// All ψ, point-major (`len() × face_count()`).
    pub fn psi_flat(&self) -> &[f64] {
        &self.psi
    }
}

/// What a face needs at every query, computed once.
#[derive(Clone, Debug)]
struct Face {
    corners: [usize; 3],
    /// Edge k joins corner k and corner k+1 (index into `Cage::edges`).
    edges: [usize; 3],
    normal: DVec3,
    /// `(e2 × n)/2A` and `(n × e1)/2A`, e1, e2 the edges from corner 0: dotted with
    /// η − v1 they give the barycentric coordinates of corners 1 and 2.
    bary_gradients: [DVec3; 2],
    /// Edge k as a vector, corner k to corner k+1, and its inverse squared length.
    edge_vectors: [DVec3; 3],
    inv_edge_length_squared: [f64; 3],
    /// Unit vectors in the face's plane, perpendicular to edge k, pointing out of the face.
    edge_normals: [DVec3; 3],
    inv_8pi_area: f64,
}

/// Per-query buffers, reused across the points of one call.
#[derive(Clone, Debug, Default)]
struct Scratch {
    /// Cage vertex minus query point.
    rel: Vec<DVec3>,
    /// Length of `rel`.
    dist: Vec<f64>,
    /// `∫ 1/r` along each edge.
    edge_log: Vec<f64>,
    /// Squared distance from the query point to each face, then its blend weight
    /// (exterior points only).
    face_dist: Vec<f64>,
}

/// A rest cage ready for Green coordinates: a closed, consistently oriented,
/// manifold triangle mesh with outward normals and no degenerate face.
#[derive(Clone, Debug)]
pub struct Cage {
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    normals: Vec<DVec3>,
    areas: Vec<f64>,
    faces: Vec<Face>,
    /// Undirected edges `[a, b]`, `a < b`, sorted.
    edges: Vec<[usize; 2]>,
    edge_lengths: Vec<f64>,
}

impl Cage {
    /// Validates the mesh as a cage and precomputes per-face data.
    ///
    /// Errors: anything [`TriMesh::validate`] rejects, an open, non-manifold or
    /// inconsistently oriented edge, a degenerate face, an unused vertex, or a
    /// non-positive enclosed volume (inward normals).
    pub fn new(mesh: TriMesh) -> Result<Self, GreenError> {
        let warnings = mesh.validate()?;
        for w in warnings {
            match w {
                MeshWarning::DegenerateTriangle { triangle, area } => {
                    return Err(GreenError::DegenerateFace { face: triangle, area })
                }
                MeshWarning::UnreferencedVertex { vertex } => {
                    return Err(GreenError::UnusedVertex { vertex })
                }
                // Edges are checked below, with open edges, in one sorted pass.
                MeshWarning::NonManifoldEdge { .. } | MeshWarning::InconsistentOrientation { .. } => {}
            }
        }
        let TriMesh { positions: vertices, triangles } = mesh;

        // Undirected edges: number of triangles and net direction (+1 for a<b).
        let mut edge_map: HashMap<(u32, u32), (usize, i32)> = HashMap::new();
        for t in &triangles {
            for k in 0..3 {
                let (u, v) = (t[k], t[(k + 1) % 3]);
                let e = edge_map.entry((u.min(v), u.max(v))).or_insert((0, 0));
                e.0 += 1;
                e.1 += if u < v { 1 } else { -1 };
            }
        }
        let mut edge_list: Vec<((u32, u32), (usize, i32))> = edge_map.into_iter().collect();
        edge_list.sort_unstable_by_key(|(k, _)| *k);
        for &((a, b), (count, dir)) in &edge_list {
            match count {
                1 => return Err(GreenError::OpenCage { a, b }),
                2 if dir != 0 => return Err(GreenError::InconsistentOrientation { a, b }),
                2 => {}
                _ => return Err(GreenError::NonManifoldEdge { a, b, triangles: count }),
            }
        }
        let edge_index: HashMap<(u32, u32), usize> =
            edge_list.iter().enumerate().map(|(i, (k, _))| (*k, i)).collect();
        let edges: Vec<[usize; 2]> = edge_list.iter().map(|((a, b), _)| [*a as usize, *b as usize]).collect();
        let edge_lengths = edges.iter().map(|[a, b]| (vertices[*b] - vertices[*a]).length()).collect();

        let mut volume6 = 0.0;
        let mut faces = Vec::with_capacity(triangles.len());
        let mut normals = Vec::with_capacity(triangles.len());
        let mut areas = Vec::with_capacity(triangles.len());
        for t in &triangles {
            let corners = t.map(|i| i as usize);
            let [a, b, c] = corners.map(|i| vertices[i]);
            let cross = (b - a).cross(c - a);
            let double_area = cross.length();
            let normal = cross / double_area;
            volume6 += a.dot(b.cross(c));
            let pts = [a, b, c];
            let edge_normals =
                [0, 1, 2].map(|k| (pts[(k + 1) % 3] - pts[k]).cross(normal).normalize_or_zero());
            let edges = [0, 1, 2].map(|k| {
                let (u, v) = (t[k], t[(k + 1) % 3]);
                edge_index.get(&(u.min(v), u.max(v))).copied().unwrap_or(0)
            });
            faces.push(Face {
                corners,
                edges,
                normal,
                edge_vectors: [b - a, c - b, a - c],
                inv_edge_length_squared: [b - a, c - b, a - c].map(|e| 1.0 / e.length_squared()),
                bary_gradients: [(c - a).cross(normal) / double_area, normal.cross(b - a) / double_area],
                edge_normals,
                inv_8pi_area: 1.0 / (4.0 * PI * double_area),
            });
            normals.push(normal);
            areas.push(0.5 * double_area);
        }
        let volume = volume6 / 6.0;
        if volume <= 0.0 || volume.is_nan() {
            return Err(GreenError::NotOutward { volume });
        }
        Ok(Self { vertices, triangles, normals, areas, faces, edges, edge_lengths })
    }

    /// Rest positions of the cage vertices.
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// The cage triangles, counter-clockwise seen from outside.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Outward unit normal of each face at rest.
    pub fn normals(&self) -> &[DVec3] {
        &self.normals
    }

    /// Area of each face at rest.
    pub fn areas(&self) -> &[f64] {
        &self.areas
    }

    /// Number of cage vertices (length of φ).
    pub fn vertex_count(&self) -> usize {
        self.vertices.len()
    }

    /// Number of cage faces (length of ψ).
    pub fn face_count(&self) -> usize {
        self.triangles.len()
    }

    /// Green coordinates of one point, inside or outside the cage (with the
    /// exterior extension, see the module documentation). Error only for a
    /// non-finite point.
    pub fn coordinates(&self, point: DVec3) -> Result<GreenCoordinates, GreenError> {
        let mut scratch = self.scratch();
        let mut coords =
            GreenCoordinates { phi: vec![0.0; self.vertex_count()], psi: vec![0.0; self.face_count()] };
        self.coordinates_into(point, 0, &mut scratch, &mut coords.phi, &mut coords.psi)?;
        Ok(coords)
    }

    /// Green coordinates of many points, in one flat table (no allocation per point).
    /// Fails on the first non-finite point, naming its index.
    pub fn coordinates_many(&self, points: &[DVec3]) -> Result<CoordinateTable, GreenError> {
        self.coordinates_many_with_progress(points, &mut |_| {})
    }

    /// [`Cage::coordinates_many`], reporting progress: `progress(fraction)` with the
    /// fraction of points done, non-decreasing in [0, 1], about a hundred times (once
    /// per chunk of points), and 1 last when every point is done. The result is the
    /// same table.
    pub fn coordinates_many_with_progress(
        &self,
        points: &[DVec3],
        progress: &mut dyn FnMut(f64),
    ) -> Result<CoordinateTable, GreenError> {
        let (nv, nf) = (self.vertex_count(), self.face_count());
        let mut table = CoordinateTable {
            vertex_count: nv,
            face_count: nf,
            phi: vec![0.0; points.len() * nv],
            psi: vec![0.0; points.len() * nf],
        };
        let mut scratch = self.scratch();
        let chunk = points.len().div_ceil(PROGRESS_STEPS).max(1);
        let mut next_report = chunk;
        progress(0.0);
        for (index, ((&point, phi), psi)) in
            points.iter().zip(table.phi.chunks_exact_mut(nv)).zip(table.psi.chunks_exact_mut(nf)).enumerate()
        {
            self.coordinates_into(point, index, &mut scratch, phi, psi)?;
            if index + 1 == next_report && next_report < points.len() {
                progress(next_report as f64 / points.len() as f64);
                next_report += chunk;
            }
        }
        progress(1.0);
        Ok(table)
    }

    /// Generalised winding number of the cage around `point`: the solid angle it
    /// subtends over 4π. 1 inside, 0 outside (up to rounding), 1 on a face (see
    /// the module documentation), fractional on an edge or vertex; NaN for a
    /// non-finite point.
    pub fn winding_number(&self, point: DVec3) -> f64 {
        let mut total = 0.0;
        for f in &self.faces {
            let [p1, p2, p3] = f.corners.map(|i| self.vertices[i] - point);
            total += solid_angle(p1, p2, p3, p1.length(), p2.length(), p3.length());
        }
        total / FOUR_PI
    }

    fn scratch(&self) -> Scratch {
        Scratch {
            rel: vec![DVec3::ZERO; self.vertices.len()],
            dist: vec![0.0; self.vertices.len()],
            edge_log: vec![0.0; self.edges.len()],
            face_dist: vec![0.0; self.faces.len()],
        }
    }

    /// The coordinates of `point` into `phi` and `psi` (lengths vertex and face count).
    fn coordinates_into(
        &self,
        point: DVec3,
        index: usize,
        scratch: &mut Scratch,
        phi: &mut [f64],
        psi: &mut [f64],
    ) -> Result<(), GreenError> {
        if !point.is_finite() {
            return Err(GreenError::NonFinitePoint { index, x: point.x, y: point.y, z: point.z });
        }
        let winding = self.boundary_integrals(point, scratch, phi, psi);
        let missing = 1.0 - winding;
        if missing.abs() > INSIDE_TOLERANCE {
            self.add_exterior_extension(missing, scratch, phi, psi);
        }
        Ok(())
    }

    /// The boundary integrals of Lipman et al. 2008, eq. 5 (`φ_i = ∫ Γ_i ∂G/∂n`,
    /// `ψ_j = −∫_{t_j} G`, G = −1/(4π r)), in the closed form of the module
    /// documentation. Leaves `rel`/`dist` in the scratch and returns `Σ φ`, the
    /// winding number.
    fn boundary_integrals(&self, point: DVec3, s: &mut Scratch, phi: &mut [f64], psi: &mut [f64]) -> f64 {
        for ((v, rel), dist) in self.vertices.iter().zip(&mut s.rel).zip(&mut s.dist) {
            *rel = *v - point;
            *dist = rel.length();
        }
        for ((&[a, b], &len), out) in self.edges.iter().zip(&self.edge_lengths).zip(&mut s.edge_log) {
            *out = edge_integral(s.rel[a], s.rel[b], s.dist[a], s.dist[b], len);
        }
        phi.fill(0.0);
        let mut omega_total = 0.0;
        for (f, psi_j) in self.faces.iter().zip(psi.iter_mut()) {
            let [i1, i2, i3] = f.corners;
            let (p1, p2, p3) = (s.rel[i1], s.rel[i2], s.rel[i3]);
            let omega = solid_angle(p1, p2, p3, s.dist[i1], s.dist[i2], s.dist[i3]);
            omega_total += omega;
            let h = f.normal.dot(p1 + p2 + p3) * (1.0 / 3.0);
            let mut w = f.normal * omega;
            let mut single = -h * omega;
            for ((&edge, &m), start) in f.edges.iter().zip(&f.edge_normals).zip([p1, p2, p3]) {
                let log = s.edge_log[edge];
                w -= m * log;
                single += m.dot(start) * log;
            }
            *psi_j = single / FOUR_PI;
            phi[i1] += p2.cross(p3).dot(w) * f.inv_8pi_area;
            phi[i2] += p3.cross(p1).dot(w) * f.inv_8pi_area;
            phi[i3] += p1.cross(p2).dot(w) * f.inv_8pi_area;
        }
        omega_total / FOUR_PI
    }

    /// Lipman et al. 2008, §3.1, the exterior extension: `amount` times the
    /// solution x of `[v1 v2 v3 n; 1 1 1 0]·x = [η; 1]` for the face crossed on
    /// the shortest way out, blended between faces near the switch surfaces
    /// (module documentation). Uses the `rel` vectors left by `boundary_integrals`.
    fn add_exterior_extension(&self, amount: f64, s: &mut Scratch, phi: &mut [f64], psi: &mut [f64]) {
        // Squared distance to each face: the height where η projects into the face,
        // else the distance to the edges opposite the negative barycentric
        // coordinates (the only edges whose Voronoi regions lie on that side).
        let mut nearest2 = f64::INFINITY;
        for (f, d2) in self.faces.iter().zip(s.face_dist.iter_mut()) {
            let (bary, height) = face_frame(f, &s.rel);
            *d2 = if bary.iter().all(|&b| b >= 0.0) {
                height * height
            } else {
                let mut best = f64::INFINITY;
                for (i, &b) in bary.iter().enumerate() {
                    if b < 0.0 {
                        let k = (i + 1) % 3;
                        let (a, ab) = (s.rel[f.corners[k]], f.edge_vectors[k]);
                        let t = (-a.dot(ab) * f.inv_edge_length_squared[k]).clamp(0.0, 1.0);
                        best = best.min((a + ab * t).length_squared());
                    }
                }
                best
            };
            nearest2 = nearest2.min(*d2);
        }
        // Weights in place of the squared distances; only faces within (1+κ)·D count.
        let nearest = nearest2.sqrt();
        let reach2 = nearest2 * (1.0 + EXTERIOR_BLEND) * (1.0 + EXTERIOR_BLEND);
        let mut total = 0.0;
        for w in s.face_dist.iter_mut() {
            *w = if nearest == 0.0 {
                f64::from(*w == 0.0)
            } else if *w >= reach2 {
                0.0
            } else {
                let u = ((w.sqrt() - nearest) / (EXTERIOR_BLEND * nearest)).clamp(0.0, 1.0);
                1.0 - u * u * (3.0 - 2.0 * u)
            };
            total += *w;
        }
        for ((f, &w), psi_j) in self.faces.iter().zip(&s.face_dist).zip(psi.iter_mut()) {
            if w == 0.0 {
                continue;
            }
            let scale = amount * w / total;
            let (bary, height) = face_frame(f, &s.rel);
            for (&corner, b) in f.corners.iter().zip(bary) {
                phi[corner] += scale * b;
            }
            *psi_j += scale * height;
        }
    }
}

/// Barycentric coordinates of the query point's projection onto the face's plane
/// and its signed height above it (positive in front): the solution of
/// `[v1 v2 v3 n; 1 1 1 0]·x = [η; 1]`. `rel` holds vertex − point. Computed from
/// `η − v1` and the rest edges, not from cross products of the long `rel` vectors,
/// so a point far away keeps its digits.
fn face_frame(f: &Face, rel: &[DVec3]) -> ([f64; 3], f64) {
    let q = -rel[f.corners[0]];
    let (b2, b3) = (q.dot(f.bary_gradients[0]), q.dot(f.bary_gradients[1]));
    ([1.0 - b2 - b3, b2, b3], f.normal.dot(q))
}

/// Signed solid angle of the triangle `p1 p2 p3` seen from the origin, positive
/// when the origin is behind it (on the side its normal points away from):
/// Van Oosterom and Strackee 1983, `tan(Ω/2) = det / (l1 l2 l3 + (p1·p2) l3 + …)`.
/// A point within rounding of the plane gets `det = +0`, hence +2π on the face.
fn solid_angle(p1: DVec3, p2: DVec3, p3: DVec3, l1: f64, l2: f64, l3: f64) -> f64 {
    let det = p1.dot(p2.cross(p3));
    let det = if det.abs() <= ON_PLANE_RELATIVE * (l1 * l2 * l3) { 0.0 } else { det };
    let den = l1 * l2 * l3 + p1.dot(p2) * l3 + p1.dot(p3) * l2 + p2.dot(p3) * l1;
    2.0 * det.atan2(den)
}

/// `∫ 1/r ds` along the segment from `a` to `b` (relative to the query point),
/// `ln((la+lb+L)/(la+lb−L))`, with the denominator computed without cancellation
/// (module documentation). 0 when the point lies on the segment, where every
/// coefficient of this term vanishes.
fn edge_integral(a: DVec3, b: DVec3, la: f64, lb: f64, len: f64) -> f64 {
    let dot = a.dot(b);
    // (la + lb)² − L² = 2 (la·lb + a·b); for a·b < 0 use la·lb + a·b = |a×b|² / (la·lb − a·b).
    let half = if dot >= 0.0 { la * lb + dot } else { a.cross(b).length_squared() / (la * lb - dot) };
    if half <= 0.0 || half.is_nan() {
        return 0.0;
    }
    let sum = la + lb + len;
    let ratio = sum * sum / (2.0 * half);
    if ratio.is_finite() {
        ratio.ln()
    } else {
        2.0 * sum.ln() - (2.0 * half).ln()
    }
}

/// Stretch factor of each face, Lipman et al. 2008 §4 (eq. 13 in the form of
/// docs/design.md): `s_j = sqrt(|u'|²|v|² − 2(u'·v')(u·v) + |v'|²|u|²) / (√8 · area(t_j))`,
/// u, v the edges from the first corner of the rest face, u', v' of the deformed
/// face. 1 at rest, σ under a uniform scale by σ, `sqrt((a² + b²)/2)` under a
/// stretch by a and b in the face's plane; finite for a collapsed face.
pub fn stretch_factors(rest: &Cage, deformed_vertices: &[DVec3]) -> Result<Vec<f64>, GreenError> {
    check_deformed(rest, deformed_vertices)?;
    Ok(rest
        .triangles
        .iter()
        .zip(&rest.areas)
        .map(|(t, &area)| {
            let [a, b, c] = t.map(|i| rest.vertices[i as usize]);
            let [a2, b2, c2] = t.map(|i| deformed_vertices[i as usize]);
            let (u, v, u2, v2) = (b - a, c - a, b2 - a2, c2 - a2);
            let radicand = u2.length_squared() * v.length_squared() - 2.0 * u2.dot(v2) * u.dot(v)
                + v2.length_squared() * u.length_squared();
            radicand.max(0.0).sqrt() / (8f64.sqrt() * area)
        })
        .collect())
}

/// Unit normal of each deformed face (zero for a collapsed face, which then moves
/// no point along its normal). Error if a triangle refers to a vertex that does not exist.
pub fn deformed_normals(
    deformed_vertices: &[DVec3],
    triangles: &[[u32; 3]],
) -> Result<Vec<DVec3>, GreenError> {
    triangles
        .iter()
        .enumerate()
        .map(|(triangle, t)| {
            if let Some(&index) = t.iter().find(|&&i| i as usize >= deformed_vertices.len()) {
                return Err(GreenError::InvalidCage(MeshError::IndexOutOfRange {
                    triangle,
                    index,
                    vertex_count: deformed_vertices.len(),
                }));
            }
            let [a, b, c] = t.map(|i| deformed_vertices[i as usize]);
            Ok((b - a).cross(c - a).normalize_or_zero())
        })
        .collect()
}

/// The deformed position `η' = Σ φ_i c'_i + Σ ψ_j s_j n'_j` (Lipman et al. 2008,
/// eq. 1 with §4's stretch). The slices must match the coordinates' lengths (extra
/// entries are ignored); [`DeformedCage`] checks this once and is faster.
pub fn deform_point(
    coords: &GreenCoordinates,
    deformed_vertices: &[DVec3],
    deformed_normals: &[DVec3],
    stretch: &[f64],
) -> DVec3 {
    debug_assert_eq!(coords.phi.len(), deformed_vertices.len());
    debug_assert_eq!(coords.psi.len(), deformed_normals.len());
    let from_vertices: DVec3 = coords.phi.iter().zip(deformed_vertices).map(|(&f, &c)| c * f).sum();
    let from_normals: DVec3 =
        coords.psi.iter().zip(deformed_normals).zip(stretch).map(|((&p, &n), &s)| n * (p * s)).sum();
    from_vertices + from_normals
}

fn check_deformed(rest: &Cage, deformed_vertices: &[DVec3]) -> Result<(), GreenError> {
    if deformed_vertices.len() != rest.vertex_count() {
        return Err(GreenError::VertexCountMismatch {
            expected: rest.vertex_count(),
            actual: deformed_vertices.len(),
        });
    }
    match deformed_vertices.iter().position(|v| !v.is_finite()) {
        Some(vertex) => Err(GreenError::NonFiniteVertex { vertex }),
        None => Ok(()),
    }
}

/// A deformed pose of a [`Cage`]: its vertices, unit face normals and stretch
/// factors, with `s_j n'_j` precomputed, to deform many points.
#[derive(Clone, Debug)]
pub struct DeformedCage {
    vertices: Vec<DVec3>,
    normals: Vec<DVec3>,
    stretch: Vec<f64>,
    scaled_normals: Vec<DVec3>,
}

impl DeformedCage {
    /// The cage `rest` with its vertices moved to `vertices` (same order).
    /// Errors: wrong vertex count, non-finite vertex. Collapsed faces are allowed.
    pub fn new(rest: &Cage, vertices: Vec<DVec3>) -> Result<Self, GreenError> {
        let stretch = stretch_factors(rest, &vertices)?;
        let normals = deformed_normals(&vertices, &rest.triangles)?;
        let scaled_normals = normals.iter().zip(&stretch).map(|(&n, &s)| n * s).collect();
        Ok(Self { vertices, normals, stretch, scaled_normals })
    }

    /// Deformed vertex positions.
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// Deformed unit face normals.
    pub fn normals(&self) -> &[DVec3] {
        &self.normals
    }

    /// Stretch factor of each face.
    pub fn stretch(&self) -> &[f64] {
        &self.stretch
    }

    /// Deformed position of a point from its coordinates (see [`deform_point`]).
    pub fn deform(&self, coords: &GreenCoordinates) -> DVec3 {
        self.deform_slices(&coords.phi, &coords.psi)
    }

    /// Deformed position from one row of φ and ψ.
    pub fn deform_slices(&self, phi: &[f64], psi: &[f64]) -> DVec3 {
        let mut out = DVec3::ZERO;
        for (&f, &c) in phi.iter().zip(&self.vertices) {
            out += c * f;
        }
        for (&p, &n) in psi.iter().zip(&self.scaled_normals) {
            out += n * p;
        }
        out
    }

    /// Deformed positions of every point of a table made for this cage.
    pub fn deform_table(&self, table: &CoordinateTable) -> Result<Vec<DVec3>, GreenError> {
        if table.vertex_count != self.vertices.len() || table.face_count != self.normals.len() {
            return Err(GreenError::CoordinateMismatch {
                vertices: table.vertex_count,
                faces: table.face_count,
                cage_vertices: self.vertices.len(),
                cage_faces: self.normals.len(),
            });
        }
        Ok((0..table.len()).map(|i| self.deform_slices(table.phi(i), table.psi(i))).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use crate::shapes;
    use glam::DQuat;

    fn cube() -> Cage {
        Cage::new(shapes::unit_cube()).expect("the unit cube is a valid cage")
    }

    /// `Σ φ v + Σ ψ n` at rest: η again if the coordinates are right.
    fn reproduce(cage: &Cage, c: &GreenCoordinates) -> DVec3 {
        deform_point(c, cage.vertices(), cage.normals(), &vec![1.0; cage.face_count()])
    }

    fn deform(cage: &Cage, deformed: &[DVec3], point: DVec3) -> DVec3 {
        let d = DeformedCage::new(cage, deformed.to_vec()).expect("deformed cage");
        d.deform(&cage.coordinates(point).expect("finite point"))
    }

    fn random_unit(rng: &mut SplitMix64) -> DVec3 {
        loop {
            let v = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            let l = v.length();
            if l > 0.1 && l <= 1.0 {
                return v / l;
            }
        }
    }

    /// A star-shaped, generally non-convex cage: an icosphere with each vertex at a
    /// random radius in [lo, hi].
    fn star_cage(seed: u64, level: u32, lo: f64, hi: f64) -> Cage {
        let mut rng = SplitMix64::new(seed);
        let mut mesh = shapes::icosphere(level, 1.0);
        for p in &mut mesh.positions {
            *p *= rng.range(lo, hi);
        }
        Cage::new(mesh).expect("a star-shaped icosphere is a valid cage")
    }

    /// The boundary of a union of unit voxels, each quad split in two, vertices
    /// jittered by up to `jitter` (seeded) so no two faces are coplanar.
    fn voxel_cage(cells: &[[i32; 3]], jitter: f64, seed: u64) -> Cage {
        let filled = |c: [i32; 3]| cells.contains(&c);
        let mut index: HashMap<[i32; 3], u32> = HashMap::new();
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut rng = SplitMix64::new(seed);
        for &cell in cells {
            for axis in 0..3 {
                for sign in [1, -1] {
                    let mut nb = cell;
                    nb[axis] += sign;
                    if filled(nb) {
                        continue;
                    }
                    let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                    let mut quad = [(0, 0), (1, 0), (1, 1), (0, 1)].map(|(db, dc)| {
                        let mut k = cell;
                        k[axis] += i32::from(sign > 0);
                        k[b] += db;
                        k[c] += dc;
                        *index.entry(k).or_insert_with(|| {
                            let j =
                                DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                            positions.push(DVec3::new(k[0] as f64, k[1] as f64, k[2] as f64) + j * jitter);
                            (positions.len() - 1) as u32
                        })
                    });
                    if sign < 0 {
                        quad.reverse();
                    }
                    triangles.push([quad[0], quad[1], quad[2]]);
                    triangles.push([quad[0], quad[2], quad[3]]);
                }
            }
        }
        Cage::new(TriMesh::new(positions, triangles)).expect("a voxel union is a valid cage")
    }

    /// A U-shaped (not star-shaped) cage with a concave notch.
    fn u_cage(seed: u64) -> Cage {
        voxel_cage(&[[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [2, 1, 0], [0, 2, 0], [2, 2, 0]], 0.08, seed)
    }

    fn test_cages() -> Vec<(&'static str, Cage)> {
        vec![
            ("cube", cube()),
            ("star a", star_cage(1, 1, 0.8, 1.2)),
            ("star b (spiky)", star_cage(2, 2, 0.5, 1.5)),
            ("U a", u_cage(3)),
            ("U b", u_cage(4)),
        ]
    }

    fn bounds(cage: &Cage) -> (DVec3, DVec3) {
        let v = cage.vertices();
        v.iter().fold((v[0], v[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)))
    }

    /// Seeded points in the cage's bounding box grown by `grow` on every side,
    /// split by the winding number into (inside, outside).
    fn sample_points(cage: &Cage, seed: u64, n: usize, grow: f64) -> (Vec<DVec3>, Vec<DVec3>) {
        let (lo, hi) = bounds(cage);
        let (lo, hi) = (lo - DVec3::splat(grow), hi + DVec3::splat(grow));
        let mut rng = SplitMix64::new(seed);
        let (mut inside, mut outside) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let p = DVec3::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y), rng.range(lo.z, hi.z));
            if cage.winding_number(p) > 0.5 {
                inside.push(p);
            } else {
                outside.push(p);
            }
        }
        (inside, outside)
    }

    fn random_deformation(cage: &Cage, seed: u64, amplitude: f64) -> Vec<DVec3> {
        let mut rng = SplitMix64::new(seed);
        cage.vertices()
            .iter()
            .map(|&v| {
                v + DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * amplitude
            })
            .collect()
    }

    #[test]
    fn cube_test_vector() {
        // docs/design.md's oracle; 1e-12 leaves room for summation order only.
        let c = cube().coordinates(DVec3::new(0.3, 0.2, 0.7)).expect("finite point");
        assert!((c.phi[0] - 0.20686562876883288).abs() < 1e-12, "{}", c.phi[0]);
        assert!((c.phi[4] - 0.2894817554903007).abs() < 1e-12, "{}", c.phi[4]);
        assert!((c.psi[0] - 0.04726614145540621).abs() < 1e-12, "{}", c.psi[0]);
        assert!((c.psi[5] - 0.11750961746572536).abs() < 1e-12, "{}", c.psi[5]);
    }

    #[test]
    fn partition_of_unity_and_reproduction_at_rest() {
        // Each coordinate is a sum of a few hundred O(1) terms, so rounding is ~1e-14;
        // outside, the extension adds the height above a face, hence relative to |η|.
        for (name, cage) in test_cages() {
            let (inside, outside) = sample_points(&cage, 11, 400, 0.5);
            assert!(inside.len() > 20 && outside.len() > 20, "{name}: {} / {}", inside.len(), outside.len());
            for p in inside.iter().chain(&outside) {
                let c = cage.coordinates(*p).expect("finite point");
                let sum: f64 = c.phi.iter().sum();
                assert!((sum - 1.0).abs() < 1e-12, "{name}: Σφ = {sum} at {p}");
                let err = (reproduce(&cage, &c) - *p).length();
                assert!(err < 1e-12 * p.length().max(1.0), "{name}: error {err:e} at {p}");
            }
        }
    }

    #[test]
    fn without_the_extension_the_exterior_collapses() {
        // The raw integrals give Σφ = winding number: 0 outside, which is why the
        // extension exists.
        let cage = cube();
        let p = DVec3::new(1.4, 0.3, 0.6);
        let mut s = cage.scratch();
        let (mut phi, mut psi) = (vec![0.0; 8], vec![0.0; 12]);
        let w = cage.boundary_integrals(p, &mut s, &mut phi, &mut psi);
        assert!(w.abs() < 1e-14 && phi.iter().sum::<f64>().abs() < 1e-14);
        assert!((cage.winding_number(p)).abs() < 1e-14);
        assert!((cage.winding_number(DVec3::splat(0.5)) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn in_front_of_a_face_the_extension_is_lipmans() {
        // Above triangle [4,5,6] of the top face, far (relative to the height) from
        // its edges: exactly raw + the solution of [v1 v2 v3 n; 1 1 1 0]x = [η; 1].
        let cage = cube();
        let p = DVec3::new(0.7, 0.2, 1.05);
        let c = cage.coordinates(p).expect("finite point");
        let mut s = cage.scratch();
        let (mut phi, mut psi) = (vec![0.0; 8], vec![0.0; 12]);
        cage.boundary_integrals(p, &mut s, &mut phi, &mut psi);
        // Barycentric of (0.7, 0.2) in (0,0), (1,0), (1,1): 0.3, 0.5, 0.2; height 0.05.
        let expected_phi = [(4, 0.3), (5, 0.5), (6, 0.2)];
        for (v, (full, raw)) in c.phi.iter().zip(&phi).enumerate() {
            let extra = expected_phi.iter().find(|(i, _)| *i == v).map_or(0.0, |(_, x)| *x);
            assert!((full - raw - extra).abs() < 1e-14, "vertex {v}");
        }
        for (f, (full, raw)) in c.psi.iter().zip(&psi).enumerate() {
            let extra = if f == 2 { 0.05 } else { 0.0 };
            assert!((full - raw - extra).abs() < 1e-14, "face {f}");
        }
    }

    #[test]
    fn similarities_are_reproduced_inside_and_outside() {
        // Green coordinates are similarity invariant (Lipman et al. 2008, §4.1):
        // translation, rotation and uniform scale, alone and together. 1e-12 relative
        // to the size of the moved point: rounding of a few hundred terms.
        let mut rng = SplitMix64::new(5);
        for (name, cage) in test_cages() {
            let (inside, outside) = sample_points(&cage, 12, 200, 0.7);
            for case in 0..4 {
                let axis = random_unit(&mut rng);
                let rot = if case == 1 || case == 3 {
                    DQuat::from_axis_angle(axis, rng.range(-3.0, 3.0))
                } else {
                    DQuat::IDENTITY
                };
                let scale = if case >= 2 { rng.range(0.3, 3.0) } else { 1.0 };
                let shift = if case != 1 && case != 2 { random_unit(&mut rng) * 2.5 } else { DVec3::ZERO };
                let map = |v: DVec3| rot * (v * scale) + shift;
                let moved = DeformedCage::new(&cage, cage.vertices().iter().map(|&v| map(v)).collect())
                    .expect("moved cage");
                for s in moved.stretch() {
                    assert!((s - scale).abs() < 1e-13, "{name}: stretch {s} for scale {scale}");
                }
                for p in inside.iter().chain(&outside) {
                    let c = cage.coordinates(*p).expect("finite point");
                    let target = map(*p);
                    let err = (moved.deform(&c) - target).length();
                    assert!(err < 1e-12 * target.length().max(1.0), "{name}, case {case}: {err:e} at {p}");
                }
            }
        }
    }

    #[test]
    fn deformation_is_continuous_across_every_face() {
        // Points 1e-7 apart on either side of a face, under a random deformation:
        // the deformation is Lipschitz with a constant of a few units, so 1e-6.
        let mut rng = SplitMix64::new(21);
        for (name, cage) in test_cages() {
            let deformed = random_deformation(&cage, 22, 0.15);
            for _ in 0..40 {
                let f = rng.below(cage.face_count() as u64) as usize;
                let (a, b) = (rng.range(0.05, 0.9), rng.next_f64());
                let bary = [1.0 - a, a * (1.0 - b), a * b];
                let [p, q, r] = cage.triangles()[f].map(|i| cage.vertices()[i as usize]);
                let on = p * bary[0] + q * bary[1] + r * bary[2];
                let n = cage.normals()[f];
                let (inner, outer) = (on - n * 5e-8, on + n * 5e-8);
                assert!(cage.winding_number(inner) > 0.5 && cage.winding_number(outer) < 0.5);
                let gap = (deform(&cage, &deformed, inner) - deform(&cage, &deformed, outer)).length();
                assert!(gap < 1e-6, "{name}, face {f}: jump {gap:e}");
            }
        }
    }

    #[test]
    fn exterior_is_continuous_where_the_crossed_face_changes() {
        // A single-face rule jumps on the bisector surfaces of the closest-point map
        // (in front of edges, vertices, concave corners) by x_A − x_B, which is O(1)
        // times the distance under a random deformation. The blend must not: pairs
        // 1e-7 apart straddling those surfaces, and random exterior pairs, agree to 1e-6.
        let mut rng = SplitMix64::new(31);
        let cage = cube();
        let deformed = random_deformation(&cage, 32, 0.2);
        let gap = |a: DVec3, b: DVec3| (deform(&cage, &deformed, a) - deform(&cage, &deformed, b)).length();
        let d = 1e-7 / 2f64.sqrt();
        for r in [0.05, 0.3, 1.0, 3.0] {
            // Bisector in front of the convex edge x = 1, z = 1.
            let on = DVec3::new(1.0 + r, 0.37, 1.0 + r);
            assert!(gap(on + DVec3::new(d, 0.0, -d), on - DVec3::new(d, 0.0, -d)) < 1e-6, "edge, r = {r}");
            // Above the diagonal 4–6 of the top face (two coplanar triangles).
            let on = DVec3::new(0.6, 0.6, 1.0 + r);
            assert!(
                gap(on + DVec3::new(d, -d, 0.0), on - DVec3::new(d, -d, 0.0)) < 1e-6,
                "diagonal, r = {r}"
            );
            // Vertex cone of (1, 1, 1).
            let on = DVec3::splat(1.0 + r / 3f64.sqrt());
            assert!(gap(on, on + random_unit(&mut rng) * 1e-7) < 1e-6, "vertex, r = {r}");
        }
        for (name, cage) in test_cages() {
            let deformed = random_deformation(&cage, 33, 0.15);
            let (_, outside) = sample_points(&cage, 34, 300, 1.0);
            for p in outside {
                let q = p + random_unit(&mut rng) * 1e-7;
                let g = (deform(&cage, &deformed, p) - deform(&cage, &deformed, q)).length();
                assert!(g < 1e-6, "{name}: jump {g:e} at {p}");
            }
        }
        // The U's notch: concave edges, where two faces face each other.
        let cage = u_cage(3);
        let deformed = random_deformation(&cage, 35, 0.15);
        for k in 0..200 {
            let t = k as f64 / 200.0;
            let p = DVec3::new(1.0 + t * 0.98, 1.02 + 0.9 * t * t, 0.5);
            let q = p + random_unit(&mut rng) * 1e-7;
            let g = (deform(&cage, &deformed, p) - deform(&cage, &deformed, q)).length();
            assert!(g < 1e-6, "notch: jump {g:e} at {p}");
        }
    }

    #[test]
    fn degenerate_positions_are_finite() {
        // The literal GCTriInt fails at the cube centre (it projects onto the
        // diagonal edges) and on edge lines. Every such point must give finite
        // coordinates with Σφ = 1 and reproduce η. Tolerances: 1e-12 off the cage;
        // 1e-9 within 1e-9 of an edge or vertex, where the solid angle of each face
        // is only known to ε/distance ≈ 1e-7 but the sum's error mostly cancels;
        // exactly on an edge or vertex the limit from one side is a choice, so only
        // Σφ = 1 and finiteness are required there.
        let cage = cube();
        let e = 1e-9;
        let points: Vec<(DVec3, f64)> = vec![
            (DVec3::splat(0.5), 1e-12),
            (DVec3::new(0.5, 0.5, 0.0), 1e-12), // on a face, on its diagonal edge
            (DVec3::new(0.3, 0.6, 0.0), 1e-12), // on a face
            (DVec3::new(2.0, 0.5, 0.0), 1e-12), // on a face plane, outside the face
            (DVec3::new(0.5, 0.5, -3.0), 1e-12), // on the line of a diagonal edge? no: below the centre
            (DVec3::new(2.0, 2.0, 0.0), 1e-12), // on the line of the diagonal 0–2
            (DVec3::new(-1.0, 0.0, 0.0), 1e-12), // on the line of edge 0–1
            (DVec3::new(2.0, 0.0, 1.0), 1e-12), // on the line of edge 4–5
            (DVec3::new(0.4, 0.7, e), 1e-12),   // 1e-9 inside a face
            (DVec3::new(0.4, 0.7, -e), 1e-12),  // 1e-9 outside a face
            (DVec3::new(0.5, e, e), 1e-9),      // 1e-9 inside an edge
            (DVec3::new(0.5, -e, -e), 1e-9),    // outside an edge
            (DVec3::new(0.5, -e, e), 1e-9),     // beside an edge
            (DVec3::new(0.5 + e, 0.5, 0.0), 1e-9), // on a face, 1e-9 from its diagonal
            (DVec3::new(0.5, 0.5 + e, -e), 1e-9), // outside, 1e-9 from the diagonal
            (DVec3::splat(e), 1e-9),            // inside a vertex
            (DVec3::splat(-e), 1e-9),           // outside a vertex
            (DVec3::new(1.0 + e, 1.0, 1.0 - e), 1e-9), // beside a vertex
            (DVec3::new(0.5, 0.0, 0.0), f64::INFINITY), // on an edge
            (DVec3::new(0.5, 0.5, 1.0), 1e-12), // on the top diagonal
            (DVec3::ZERO, f64::INFINITY),       // at a vertex
            (DVec3::ONE, f64::INFINITY),        // at a vertex
        ];
        for (p, tol) in points {
            let c = cage.coordinates(p).expect("finite point");
            assert!(c.phi.iter().chain(&c.psi).all(|x| x.is_finite()), "non-finite at {p}: {c:?}");
            let sum: f64 = c.phi.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "Σφ = {sum} at {p}");
            let err = (reproduce(&cage, &c) - p).length();
            assert!(err < tol, "error {err:e} at {p}");
        }
        // A point on a face counts as inside.
        assert!((cage.winding_number(DVec3::new(0.3, 0.6, 0.0)) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn near_degenerate_positions_are_finite_on_random_cages() {
        // Points at and within 1e-9 of vertices, edges (and their lines) and faces of
        // non-convex cages: finite everywhere, Σφ = 1 (the extension enforces it).
        let mut rng = SplitMix64::new(41);
        for (name, cage) in test_cages() {
            for _ in 0..60 {
                let f = rng.below(cage.face_count() as u64) as usize;
                let [p, q, r] = cage.triangles()[f].map(|i| cage.vertices()[i as usize]);
                let t = rng.next_f64();
                let offset = random_unit(&mut rng) * [0.0, 1e-9, 1e-12][rng.below(3) as usize];
                let candidates = [p, p + (q - p) * t, p + (q - p) * (1.0 + t), (p + q + r) / 3.0];
                for x in candidates {
                    let x = x + offset;
                    let c = cage.coordinates(x).expect("finite point");
                    assert!(c.phi.iter().chain(&c.psi).all(|v| v.is_finite()), "{name}: non-finite at {x}");
                    let sum: f64 = c.phi.iter().sum();
                    assert!((sum - 1.0).abs() < 1e-12, "{name}: Σφ = {sum} at {x}");
                }
            }
        }
    }

    #[test]
    fn far_points_are_reproduced() {
        // 1e6 cage sizes away the extension's height dominates; relative 1e-12, as
        // η itself is only known to ε|η| after `v − η`.
        let cage = star_cage(7, 1, 0.8, 1.2);
        let mut rng = SplitMix64::new(8);
        for _ in 0..20 {
            let p = random_unit(&mut rng) * 1e6;
            let c = cage.coordinates(p).expect("finite point");
            assert!((reproduce(&cage, &c) - p).length() < 1e-12 * p.length());
        }
    }

    #[test]
    fn many_points_match_single_points() {
        let cage = u_cage(9);
        let (inside, outside) = sample_points(&cage, 10, 50, 1.0);
        let points: Vec<DVec3> = inside.into_iter().chain(outside).collect();
        let table = cage.coordinates_many(&points).expect("finite points");
        assert_eq!(table.len(), points.len());
        let deformed = DeformedCage::new(&cage, random_deformation(&cage, 11, 0.2)).expect("deformed");
        let positions = deformed.deform_table(&table).expect("same cage");
        for (i, &p) in points.iter().enumerate() {
            let c = cage.coordinates(p).expect("finite point");
            assert_eq!(table.get(i).as_ref(), Some(&c));
            let free = deform_point(&c, deformed.vertices(), deformed.normals(), deformed.stretch());
            assert!((free - positions[i]).length() < 1e-12);
        }
        assert_eq!(table.get(points.len()), None);
    }

    #[test]
    fn stretch_factors_follow_the_paper() {
        let cage = cube();
        let rest = stretch_factors(&cage, cage.vertices()).expect("same count");
        assert!(rest.iter().all(|s| (s - 1.0).abs() < 1e-15));
        // Stretching x by 2: faces in the xy plane get sqrt((2² + 1²)/2).
        let stretched: Vec<DVec3> = cage.vertices().iter().map(|v| DVec3::new(2.0 * v.x, v.y, v.z)).collect();
        let s = stretch_factors(&cage, &stretched).expect("same count");
        assert!((s[0] - 2.5f64.sqrt()).abs() < 1e-15, "{}", s[0]);
        // A collapsed face: zero normal, finite stretch.
        let mut flat = cage.vertices().to_vec();
        flat[1] = flat[0];
        let d = DeformedCage::new(&cage, flat).expect("collapsed faces are allowed");
        assert!(d.stretch()[4].is_finite());
        assert_eq!(d.normals()[4], DVec3::ZERO);
        let n = deformed_normals(cage.vertices(), cage.triangles()).expect("valid indices");
        assert!(n.iter().zip(cage.normals()).all(|(a, b)| (*a - *b).length() < 1e-15));
    }

    #[test]
    fn bad_cages_and_points_give_typed_errors() {
        let mut open = shapes::unit_cube();
        open.triangles.pop();
        assert!(matches!(Cage::new(open), Err(GreenError::OpenCage { .. })));

        let mut degenerate = shapes::unit_cube();
        degenerate.positions[1] = degenerate.positions[0] * 0.5 + degenerate.positions[2] * 0.5;
        assert!(matches!(Cage::new(degenerate), Err(GreenError::DegenerateFace { face: 0, .. })));

        let mut out_of_range = shapes::unit_cube();
        out_of_range.triangles[3][2] = 99;
        assert!(matches!(
            Cage::new(out_of_range),
            Err(GreenError::InvalidCage(MeshError::IndexOutOfRange { triangle: 3, index: 99, .. }))
        ));

        let mut inward = shapes::unit_cube();
        for t in &mut inward.triangles {
            t.swap(1, 2);
        }
        assert!(matches!(Cage::new(inward), Err(GreenError::NotOutward { .. })));

        let mut flipped = shapes::unit_cube();
        flipped.triangles[0].swap(1, 2);
        assert!(matches!(Cage::new(flipped), Err(GreenError::InconsistentOrientation { .. })));

        let mut unused = shapes::unit_cube();
        unused.positions.push(DVec3::splat(5.0));
        assert_eq!(Cage::new(unused).err(), Some(GreenError::UnusedVertex { vertex: 8 }));

        let mut nonmanifold = shapes::unit_cube();
        nonmanifold.positions.push(DVec3::new(0.5, -1.0, 0.5));
        nonmanifold.triangles.extend([[0, 1, 8], [1, 0, 8]]);
        assert!(matches!(Cage::new(nonmanifold), Err(GreenError::NonManifoldEdge { a: 0, b: 1, .. })));

        let mut nan = shapes::unit_cube();
        nan.positions[2].x = f64::NAN;
        assert!(matches!(Cage::new(nan), Err(GreenError::InvalidCage(MeshError::NonFinitePosition { .. }))));

        let cage = cube();
        assert!(matches!(
            cage.coordinates(DVec3::new(0.1, f64::NAN, 0.2)),
            Err(GreenError::NonFinitePoint { index: 0, .. })
        ));
        let points = [DVec3::splat(0.5), DVec3::splat(2.0), DVec3::new(f64::INFINITY, 0.0, 0.0)];
        assert!(matches!(cage.coordinates_many(&points), Err(GreenError::NonFinitePoint { index: 2, .. })));
        assert!(cage.winding_number(DVec3::splat(f64::NAN)).is_nan());

        assert_eq!(
            DeformedCage::new(&cage, vec![DVec3::ZERO; 7]).err(),
            Some(GreenError::VertexCountMismatch { expected: 8, actual: 7 })
        );
        let mut bad = cage.vertices().to_vec();
        bad[5].z = f64::INFINITY;
        assert_eq!(stretch_factors(&cage, &bad).err(), Some(GreenError::NonFiniteVertex { vertex: 5 }));
        assert!(deformed_normals(&cage.vertices()[..4], cage.triangles()).is_err());

        let other = Cage::new(shapes::icosphere(1, 1.0)).expect("valid");
        let table = other.coordinates_many(&[DVec3::ZERO]).expect("finite");
        let d = DeformedCage::new(&cage, cage.vertices().to_vec()).expect("rest pose");
        assert!(matches!(d.deform_table(&table), Err(GreenError::CoordinateMismatch { .. })));
    }

    #[test]
    fn tables_round_trip_through_their_parts_and_progress_is_monotone() {
        let cage = u_cage(9);
        let (inside, outside) = sample_points(&cage, 12, 150, 1.0);
        let points: Vec<DVec3> = inside.into_iter().chain(outside).collect();
        let mut seen = Vec::new();
        let table =
            cage.coordinates_many_with_progress(&points, &mut |f| seen.push(f)).expect("finite points");
        assert_eq!(table, cage.coordinates_many(&points).expect("finite points"));
        assert!(seen.len() > 10 && seen.len() <= 102, "{} progress calls", seen.len());
        assert!(seen.windows(2).all(|w| w[0] <= w[1]) && seen[0] == 0.0 && seen.last() == Some(&1.0));
        let mut empty = Vec::new();
        cage.coordinates_many_with_progress(&[], &mut |f| empty.push(f)).expect("no points");
        assert_eq!(empty.last(), Some(&1.0));

        let (nv, nf) = (table.vertex_count(), table.face_count());
        let back = CoordinateTable::from_parts(nv, nf, table.phi_flat().to_vec(), table.psi_flat().to_vec())
            .expect("parts");
        assert_eq!(back, table);
        assert!(CoordinateTable::from_parts(nv, nf, vec![], vec![]).expect("no points").is_empty());
        let shape = |r: Result<CoordinateTable, GreenError>| matches!(r, Err(GreenError::TableShape { .. }));
        assert!(shape(CoordinateTable::from_parts(
            nv,
            nf,
            table.phi_flat()[1..].to_vec(),
            table.psi_flat().to_vec()
        )));
        assert!(shape(CoordinateTable::from_parts(
            nv,
            nf,
            table.phi_flat().to_vec(),
            table.psi_flat()[nf..].to_vec()
        )));
        assert!(shape(CoordinateTable::from_parts(0, nf, vec![], vec![])));
        let mut psi = table.psi_flat().to_vec();
        psi[3 * nf + 1] = f64::NAN;
        assert_eq!(
            CoordinateTable::from_parts(nv, nf, table.phi_flat().to_vec(), psi).err(),
            Some(GreenError::NonFiniteCoordinate { point: 3 })
        );
    }
}
