//! Green coordinates of a closed triangle cage (Lipman, Levin, Cohen-Or 2008,
//! "Green Coordinates", ACM Transactions on Graphics 27(3)), inside and outside.
//!
//! **Why this file is long** (~880 lines): the closed-form integrals, the exterior
//! extension and its blending, and the cage's precomputed per-face data belong to one
//! formula; the tests are in `green/tests.rs`.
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

use crate::mesh::{signed_volume, MeshError, MeshWarning, TriMesh};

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

        let mut faces = Vec::with_capacity(triangles.len());
        let mut normals = Vec::with_capacity(triangles.len());
        let mut areas = Vec::with_capacity(triangles.len());
        for t in &triangles {
            let corners = t.map(|i| i as usize);
            let [a, b, c] = corners.map(|i| vertices[i]);
            let cross = (b - a).cross(c - a);
            let double_area = cross.length();
            let normal = cross / double_area;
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
        let volume = signed_volume(&vertices, &triangles);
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
        winding_number(&self.vertices, &self.triangles, point)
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

/// Generalised winding number of a closed triangle surface about `point`: the sum of its
/// faces' signed solid angles over 4π (Van Oosterom and Strackee 1983), 1 inside an outward
/// surface, 0 outside, 1 on a face ([`Cage::winding_number`]); NaN for a non-finite point.
/// Every index must be in range.
pub fn winding_number(vertices: &[DVec3], triangles: &[[u32; 3]], point: DVec3) -> f64 {
    let mut total = 0.0;
    for t in triangles {
        let [p1, p2, p3] = t.map(|i| vertices[i as usize] - point);
        total += solid_angle(p1, p2, p3, p1.length(), p2.length(), p3.length());
    }
    total / FOUR_PI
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
            stretch_factor(
                t.map(|i| rest.vertices[i as usize]),
                area,
                t.map(|i| deformed_vertices[i as usize]),
            )
        })
        .collect())
}

/// The stretch factor `s_j` of one face ([`stretch_factors`]): rest corners `rest` of area
/// `area`, deformed corners `moved`.
pub fn stretch_factor([a, b, c]: [DVec3; 3], area: f64, [a2, b2, c2]: [DVec3; 3]) -> f64 {
    let (u, v, u2, v2) = (b - a, c - a, b2 - a2, c2 - a2);
    let radicand = u2.length_squared() * v.length_squared() - 2.0 * u2.dot(v2) * u.dot(v)
        + v2.length_squared() * u.length_squared();
    radicand.max(0.0).sqrt() / (8f64.sqrt() * area)
}

/// `s_j n'_j` of one face: its [`stretch_factor`] times the unit normal of the deformed face
/// (zero for a collapsed one), the term the ψ coordinates weigh (Lipman et al. 2008, eq. 13).
pub fn scaled_normal(rest: [DVec3; 3], area: f64, moved: [DVec3; 3]) -> DVec3 {
    let n = (moved[1] - moved[0]).cross(moved[2] - moved[0]).normalize_or_zero();
    n * stretch_factor(rest, area, moved)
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
mod tests;
