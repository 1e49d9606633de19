//! Exact geodesic distances on triangle meshes by window propagation: the MMP
//! algorithm (Mitchell, Mount, Papadimitriou 1987) in the form of Surazhsky,
//! Surazhsky, Kirsanov, Gortler, Hoppe, "Fast exact and approximate geodesics on
//! meshes", SIGGRAPH 2005 (§3 windows, §4 propagation and trimming).
//!
//! **Why this file is long** (~1,100 lines): window propagation is one algorithm whose parts
//! (insertion with clipping, the vertex test, the competition of two windows, propagation
//! across a face, pseudo-sources) work on the same per-edge window lists and read best in
//! the paper's order. The event queue is in `geodesic/queue.rs`, the tests in
//! `geodesic/tests.rs`.
//!
//! A *window* is a piece `[b0, b1]` of an edge whose shortest paths all come
//! straight (in the unfolding of the faces crossed) from one source image `S`,
//! at distance `σ + |x − S|` (σ: distance of the pseudo-source behind `S`).
//! Windows are kept in one sorted, non-overlapping list per edge: a new window
//! is clipped against the windows already there (the lower envelope of the two
//! distance functions, whose difference changes sign at most twice), then the
//! pieces it wins are queued by their smallest distance and later propagated
//! across the next face. Saddle vertices (angle sum ≥ 2π), boundary vertices,
//! vertices of non-manifold edges and of degenerate triangles become
//! pseudo-sources: paths may bend there, so they emit windows into every face
//! around them once their distance is final (they are events on the same queue).
//!
//! Conventions: the edge of a window runs from its vertex `v[0]` (x = 0) to
//! `v[1]` (x = length); the source image lies at `(sx, −sy)`, `sy ≥ 0`, on the far
//! side from the face the window propagates into.
//!
//! Numeric limits: pieces narrower than [`LEN_EPS`] × edge length are dropped
//! (vertices they touch still get their distance); a window must beat another by
//! [`TIE_REL`] × distance to replace it; windows whose source lies within
//! [`LEN_EPS`] × edge length of the edge line are not propagated (they graze the
//! edge and carry no area). Faces with an edge shorter than [`LEN_EPS`] × their
//! longest edge are not crossed by windows; their vertices are pseudo-sources, so
//! distances stay finite but are only upper bounds inside such faces.

// `!(a > b)` is deliberate throughout: a NaN must take the safe branch.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::sync::Arc;

use crate::mesh::{MeshError, TriMesh};

/// Relative length (× edge length) below which a window piece counts as a point.
pub const LEN_EPS: f64 = 1e-12;
/// Relative margin (× distance) by which a new window must beat an existing one.
/// Exact MMP on a flat mesh produces ties (the same straight line reached through
/// different faces); the margin keeps the first and stops fragmentation by noise.
pub const TIE_REL: f64 = 1e-12;
/// Vertices whose angle sum exceeds 2π − this (radians) are pseudo-sources. Flat
/// vertices (angle sum 2π, e.g. every inner vertex of a grid) must be included:
/// rays passing exactly through them would otherwise leave a zero-width gap behind.
pub const FLAT_ANGLE_TOL: f64 = 1e-6;

const NONE: u32 = u32::MAX;
/// Generation number that marks a vertex event on the queue.
const VERTEX_EVENT: u32 = u32::MAX;
/// Generation number of a window event superseded since it was queued.
const DEAD_EVENT: u32 = u32::MAX - 1;
/// Generation number of a live window event.
const WINDOW_EVENT: u32 = 0;

/// Why a geodesic computation cannot be done.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GeodesicError {
    /// The mesh does not pass [`TriMesh::validate`].
    #[error("invalid mesh: {0}")]
    InvalidMesh(#[from] MeshError),
    /// A source or query vertex does not exist.
    #[error("vertex {vertex} does not exist: the mesh has {vertex_count} vertices")]
    NoSuchVertex {
        /// The requested vertex.
        vertex: u32,
        /// Number of vertices of the mesh.
        vertex_count: usize,
    },
    /// A source face does not exist.
    #[error("face {face} does not exist: the mesh has {face_count} triangles")]
    NoSuchFace {
        /// The requested face.
        face: u32,
        /// Number of triangles of the mesh.
        face_count: usize,
    },
    /// `solve` was called with an empty list of sources.
    #[error("no source vertex given")]
    NoSources,
    /// Two vertices that no edge of the mesh joins.
    #[error("vertices {a} and {b} are not joined by an edge of the mesh")]
    NotAnEdge {
        /// First vertex.
        a: u32,
        /// Second vertex.
        b: u32,
    },
    /// A numeric argument outside its domain (NaN, negative distance, t ∉ [0, 1]).
    #[error("{name} = {value} is out of range: expected {expected}")]
    BadParameter {
        /// The argument's name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// The propagation processed more events than its work bound
    /// ([`GeodesicSolver::work_limit`]) without finishing: geometry the algorithm
    /// cannot resolve (extreme scales), not a result.
    #[error("the geodesic propagation did not finish within {limit} events (work bound)")]
    WorkLimit {
        /// The bound.
        limit: u64,
    },
}

/// Work bound per mesh edge: events a solve may process, per edge, on top of
/// [`WORK_BASE`]. Real meshes need tens per edge (about 40 windows per vertex).
pub const WORK_PER_EDGE: u64 = 1000;
/// Events every solve may process whatever the mesh size.
pub const WORK_BASE: u64 = 1_000_000;

/// An undirected edge `v[0] < v[1]` and the first two triangles on it.
#[derive(Clone, Copy, Debug)]
struct Edge {
    v: [u32; 2],
    faces: [u32; 2],
    len: f64,
}

/// The edges of a mesh and a vertex → edge lookup; shared by a solver and its fields.
#[derive(Debug)]
struct EdgeTable {
    vertex_count: usize,
    edges: Vec<Edge>,
    /// CSR: the edges around vertex `a` are `around[offsets[a]..offsets[a + 1]]`,
    /// as `(other vertex, edge)` sorted by other vertex.
    offsets: Vec<u32>,
    around: Vec<(u32, u32)>,
}

impl EdgeTable {
    fn find(&self, a: u32, b: u32) -> Option<u32> {
        let (lo, hi) = (self.offsets[a as usize] as usize, self.offsets[a as usize + 1] as usize);
        let list = &self.around[lo..hi];
        list.binary_search_by_key(&b, |&(o, _)| o).ok().map(|i| list[i].1)
    }

    /// The other face on edge `e` than `f`, or [`NONE`] (boundary, or `f` is a third face).
    fn other_face(&self, e: u32, f: u32) -> u32 {
        let faces = self.edges[e as usize].faces;
        if faces[0] == f {
            faces[1]
        } else if faces[1] == f {
            faces[0]
        } else {
            NONE
        }
    }
}

/// A triangle: its vertices, its edges (`e[k]` joins `v[k]` and `v[k+1]`) and, for
/// each local edge `k`, the opposite vertex `v[k+2]` in the frame where `v[k]` is
/// the origin and `v[k+1]` lies at `(len, 0)`; y ≥ 0.
#[derive(Clone, Copy, Debug)]
struct Face {
    v: [u32; 3],
    e: [u32; 3],
    opposite: [[f64; 2]; 3],
    traversable: bool,
}

/// A window template emitted by a pseudo-source vertex onto the edge opposite it in one face.
#[derive(Clone, Copy, Debug)]
struct Emission {
    edge: u32,
    sx: f64,
    sy: f64,
    into: u32,
}

/// Precomputed geometry of one mesh for exact geodesics (edge table, unfolded
/// face frames, pseudo-source flags, emission templates). Build once with
/// [`GeodesicSolver::new`], then [`GeodesicSolver::solve`] for any sources.
#[derive(Clone, Debug)]
pub struct GeodesicSolver {
    table: Arc<EdgeTable>,
    faces: Vec<Face>,
    pseudo: Vec<bool>,
    emit_offsets: Vec<u32>,
    emissions: Vec<Emission>,
    /// Key width of one bucket of the propagation queue.
    bucket_width: f64,
    /// Events a solve may process before it gives up with [`GeodesicError::WorkLimit`].
    work_limit: u64,
}

impl GeodesicSolver {
    /// Validates the mesh ([`TriMesh::validate`]) and precomputes what every solve needs.
    ///
    /// Tolerated (warnings of `validate`): degenerate triangles, boundaries,
    /// non-manifold edges (windows cross only the first two triangles of an edge),
    /// inconsistent orientation, unreferenced vertices (distance `INFINITY` unless a source).
    pub fn new(mesh: &TriMesh) -> Result<Self, GeodesicError> {
        mesh.validate()?;
        let n = mesh.positions.len();
        let p = &mesh.positions;

        // Edges: sort the 3·F directed half-edges by their undirected key.
        let mut half: Vec<(u64, u32)> = Vec::with_capacity(mesh.triangles.len() * 3);
        for (f, t) in mesh.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
                half.push((key, (f * 3 + k) as u32));
            }
        }
        half.sort_unstable();
        let mut edges: Vec<Edge> = Vec::with_capacity(half.len() / 2 + 1);
        let mut faces: Vec<Face> = mesh
            .triangles
            .iter()
            .map(|&v| Face { v, e: [NONE; 3], opposite: [[0.0; 2]; 3], traversable: true })
            .collect();
        let mut pseudo = vec![false; n];
        let mut i = 0;
        while i < half.len() {
            let key = half[i].0;
            let mut j = i;
            while j < half.len() && half[j].0 == key {
                j += 1;
            }
            let (a, b) = ((key >> 32) as u32, key as u32);
            let id = edges.len() as u32;
            let mut ef = [NONE; 2];
            for (slot, &(_, fk)) in half[i..j].iter().enumerate() {
                let (f, k) = ((fk / 3) as usize, (fk % 3) as usize);
                faces[f].e[k] = id;
                if slot < 2 {
                    ef[slot] = f as u32;
                }
            }
            if j - i != 2 {
                // Boundary (one face) or non-manifold (three or more): paths may bend here.
                pseudo[a as usize] = true;
                pseudo[b as usize] = true;
            }
            edges.push(Edge { v: [a, b], faces: ef, len: (p[b as usize] - p[a as usize]).length() });
            i = j;
        }

        let mut angle_sum = vec![0.0f64; n];
        for face in &mut faces {
            let q = face.v.map(|v| p[v as usize]);
            let lens = face.e.map(|e| edges[e as usize].len);
            let longest = lens[0].max(lens[1]).max(lens[2]);
            let area2 = (q[1] - q[0]).cross(q[2] - q[0]).length();
            if !(lens[0].min(lens[1]).min(lens[2]) > LEN_EPS * longest) {
                face.traversable = false;
            }
            if !(area2 > crate::mesh::DEGENERATE_RELATIVE_AREA * longest * longest) || !face.traversable {
                for &v in &face.v {
                    pseudo[v as usize] = true;
                }
            }
            for k in 0..3 {
                let (o, x, c) = (q[k], q[(k + 1) % 3], q[(k + 2) % 3]);
                let (u, w) = (x - o, c - o);
                angle_sum[face.v[k] as usize] += u.cross(w).length().atan2(u.dot(w));
                let len = lens[k];
                face.opposite[k] = if len > 0.0 {
                    // Coordinates from 3D dot and cross products, not from the three
                    // lengths: the law of cosines loses the height of slivers.
                    [u.dot(w) / len, u.cross(w).length() / len]
                } else {
                    [0.0, w.length()]
                };
            }
        }
        for v in 0..n {
            if angle_sum[v] >= std::f64::consts::TAU - FLAT_ANGLE_TOL {
                pseudo[v] = true;
            }
        }

        // Emission templates: for each vertex, the edge opposite it in each face.
        let mut emit_offsets = vec![0u32; n + 1];
        for face in &faces {
            for &v in &face.v {
                emit_offsets[v as usize + 1] += 1;
            }
        }
        for v in 0..n {
            emit_offsets[v + 1] += emit_offsets[v];
        }
        let mut fill = emit_offsets.clone();
        let mut emissions = vec![Emission { edge: NONE, sx: 0.0, sy: 0.0, into: NONE }; 3 * faces.len()];
        let mut around_count = vec![0u32; n + 1];
        for e in &edges {
            around_count[e.v[0] as usize + 1] += 1;
            around_count[e.v[1] as usize + 1] += 1;
        }
        for v in 0..n {
            around_count[v + 1] += around_count[v];
        }
        let offsets = around_count;
        let mut around = vec![(0u32, 0u32); 2 * edges.len()];
        let mut at = offsets.clone();
        for (id, e) in edges.iter().enumerate() {
            for s in 0..2 {
                let v = e.v[s] as usize;
                around[at[v] as usize] = (e.v[1 - s], id as u32);
                at[v] += 1;
            }
        }
        for v in 0..n {
            around[offsets[v] as usize..offsets[v + 1] as usize].sort_unstable();
        }
        let table = EdgeTable { vertex_count: n, edges, offsets, around };
        for (f, face) in faces.iter().enumerate() {
            for j in 0..3 {
                // Vertex v[j] is opposite local edge k = j + 1 (it is v[k + 2]).
                let k = (j + 1) % 3;
                let e = face.e[k];
                let edge = table.edges[e as usize];
                let [cx, cy] = face.opposite[k];
                let sx = if edge.v[0] == face.v[k] { cx } else { edge.len - cx };
                let v = face.v[j] as usize;
                emissions[fill[v] as usize] =
                    Emission { edge: e, sx, sy: cy, into: table.other_face(e, f as u32) };
                fill[v] += 1;
            }
        }
        let mean_len = table.edges.iter().map(|e| e.len).sum::<f64>() / table.edges.len().max(1) as f64;
        let bucket_width = mean_len / 64.0;
        let work_limit = WORK_BASE.saturating_add(WORK_PER_EDGE.saturating_mul(table.edges.len() as u64));
        Ok(Self { table: Arc::new(table), faces, pseudo, emit_offsets, emissions, bucket_width, work_limit })
    }

    /// The work bound of a solve: queue events processed before it stops with
    /// [`GeodesicError::WorkLimit`] (default [`WORK_BASE`] + [`WORK_PER_EDGE`] × edges).
    pub fn work_limit(&self) -> u64 {
        self.work_limit
    }

    /// Sets the work bound (see [`GeodesicSolver::work_limit`]).
    pub fn with_work_limit(mut self, events: u64) -> Self {
        self.work_limit = events;
        self
    }

    /// Number of vertices of the mesh.
    pub fn vertex_count(&self) -> usize {
        self.table.vertex_count
    }

    /// Exact geodesic distances from the nearest of `sources` (window propagation,
    /// Surazhsky et al. 2005, §3–4; pseudo-sources as in MMP).
    ///
    /// With `max_distance`, windows whose smallest distance exceeds the bound are
    /// neither kept nor propagated: vertices within the bound get their exact
    /// distance, the others `INFINITY`.
    pub fn solve(&self, sources: &[u32], max_distance: Option<f64>) -> Result<GeodesicField, GeodesicError> {
        if sources.is_empty() {
            return Err(GeodesicError::NoSources);
        }
        let n = self.table.vertex_count;
        if let Some(&vertex) = sources.iter().find(|&&s| s as usize >= n) {
            return Err(GeodesicError::NoSuchVertex { vertex, vertex_count: n });
        }
        let bound = distance_bound(max_distance)?;
        let mut run = Propagation::new(self, bound);
        for &s in sources {
            run.dist[s as usize] = 0.0;
            run.heap.push(Event { key: 0.0, id: s, gen: VERTEX_EVENT, win: Window::default() });
        }
        if !run.run(self.work_limit) {
            return Err(GeodesicError::WorkLimit { limit: self.work_limit });
        }
        Ok(run.into_field())
    }

    /// Exact geodesic distances from one point of the surface: the point of triangle
    /// `face` (an index into the mesh's triangles) with barycentric weights `bary` (on
    /// that triangle's vertices, in its order; non-negative, summing to 1 up to
    /// round-off, normalised here). A point on a vertex (two weights exactly 0) is
    /// [`GeodesicSolver::solve`] from that vertex, bit for bit.
    ///
    /// The source is a point inside a face, as MMP allows (Mitchell, Mount,
    /// Papadimitriou 1987; Surazhsky et al. 2005, §3.2): its initial windows cover the
    /// three edges of the face, each seeing the source at its position in the face's
    /// plane (σ = 0), and propagate into the neighbouring faces. A point on an edge
    /// (one weight 0) also seeds the face on the other side of that edge, whose three
    /// edges it sees the same way.
    pub fn solve_from_point(
        &self,
        face: u32,
        bary: [f64; 3],
        max_distance: Option<f64>,
    ) -> Result<GeodesicField, GeodesicError> {
        let Some(f) = self.faces.get(face as usize) else {
            return Err(GeodesicError::NoSuchFace { face, face_count: self.faces.len() });
        };
        for &value in &bary {
            if !(value >= 0.0 && value.is_finite()) {
                return Err(GeodesicError::BadParameter {
                    name: "bary",
                    value,
                    expected: "finite non-negative barycentric weights",
                });
            }
        }
        let sum = bary[0] + bary[1] + bary[2];
        if !((sum - 1.0).abs() <= 1e-6) {
            return Err(GeodesicError::BadParameter {
                name: "bary (sum)",
                value: sum,
                expected: "weights summing to 1",
            });
        }
        let zeros = bary.iter().filter(|&&b| b == 0.0).count();
        if zeros >= 2 {
            let k = bary.iter().position(|&b| b != 0.0).unwrap_or(0);
            return self.solve(&[f.v[k]], max_distance);
        }
        let bound = distance_bound(max_distance)?;
        let bary = bary.map(|b| b / sum);
        let mut run = Propagation::new(self, bound);
        run.emit_point(face, bary);
        if let Some(k) = (0..3).find(|&k| bary[(k + 2) % 3] == 0.0) {
            // On the edge v[k]–v[k+1]: the face across it sees the point too.
            let g = self.table.other_face(f.e[k], face);
            if g != NONE {
                let other = &self.faces[g as usize];
                let mut bg = [0.0; 3];
                for (j, &v) in other.v.iter().enumerate() {
                    if v == f.v[k] {
                        bg[j] = bary[k];
                    } else if v == f.v[(k + 1) % 3] {
                        bg[j] = bary[(k + 1) % 3];
                    }
                }
                run.emit_point(g, bg);
            }
        }
        if !run.run(self.work_limit) {
            return Err(GeodesicError::WorkLimit { limit: self.work_limit });
        }
        Ok(run.into_field())
    }
}

/// The propagation bound of `max_distance` (`INFINITY` without one).
fn distance_bound(max_distance: Option<f64>) -> Result<f64, GeodesicError> {
    match max_distance {
        None => Ok(f64::INFINITY),
        Some(d) if d >= 0.0 => Ok(d),
        Some(value) => Err(GeodesicError::BadParameter {
            name: "max_distance",
            value,
            expected: "a non-negative number",
        }),
    }
}

/// Exact geodesic distances of one solve, with the windows left on every edge so
/// that distances inside edges can be asked for ([`GeodesicField::on_edge`]).
#[derive(Clone, Debug)]
pub struct GeodesicField {
    table: Arc<EdgeTable>,
    distances: Vec<f64>,
    bound: f64,
    /// The sorted window list of every edge, as the propagation left it (moved,
    /// not copied: copying ~40 windows per vertex into one array cost ~5 % of a solve).
    lists: Vec<Vec<Slot>>,
    window_count: usize,
}

impl GeodesicField {
    /// Distance of every vertex; `INFINITY` beyond the bound or where no path exists.
    pub fn distances(&self) -> &[f64] {
        &self.distances
    }

    /// Distance of vertex `v`; `INFINITY` for a vertex that does not exist.
    pub fn at_vertex(&self, v: u32) -> f64 {
        self.distances.get(v as usize).copied().unwrap_or(f64::INFINITY)
    }

    /// Number of windows kept on the edges (a measure of the work done).
    pub fn window_count(&self) -> usize {
        self.window_count
    }

    /// Exact distance at the point `(1 − t)·p_a + t·p_b` of the mesh edge `a`–`b`:
    /// the smallest of the windows covering it and of the paths through either end
    /// vertex along the edge. `INFINITY` beyond the bound.
    pub fn on_edge(&self, a: u32, b: u32, t: f64) -> Result<f64, GeodesicError> {
        let n = self.table.vertex_count;
        for vertex in [a, b] {
            if vertex as usize >= n {
                return Err(GeodesicError::NoSuchVertex { vertex, vertex_count: n });
            }
        }
        if !(0.0..=1.0).contains(&t) {
            return Err(GeodesicError::BadParameter { name: "t", value: t, expected: "a number in [0, 1]" });
        }
        let e = self.table.find(a, b).ok_or(GeodesicError::NotAnEdge { a, b })?;
        let edge = self.table.edges[e as usize];
        let x = if edge.v[0] == a { t * edge.len } else { (1.0 - t) * edge.len };
        let [d0, d1] = edge.v.map(|v| self.distances[v as usize]);
        let mut best = (d0 + x).min(d1 + (edge.len - x));
        let slack = LEN_EPS * edge.len;
        for w in &self.lists[e as usize] {
            if w.b0 - slack <= x && x <= w.b1 + slack {
                best = best.min(w.src.at(x));
            }
        }
        Ok(if best <= self.bound { best } else { f64::INFINITY })
    }
}

/// Geodesic distances from `sources` to every vertex in one call (builds a
/// [`GeodesicSolver`] and solves once). See [`GeodesicSolver::solve`].
pub fn geodesic_distances(
    mesh: &TriMesh,
    sources: &[u32],
    max_distance: Option<f64>,
) -> Result<Vec<f64>, GeodesicError> {
    let solver = GeodesicSolver::new(mesh)?;
    Ok(solver.solve(sources, max_distance)?.distances)
}

// ---------------------------------------------------------------------------------
// Propagation

/// The distance function of a window: `σ + |(x, 0) − (sx, −sy)|`.
#[derive(Clone, Copy, Debug, Default)]
struct Source {
    sx: f64,
    sy: f64,
    sigma: f64,
}

impl Source {
    #[inline]
    fn at(&self, x: f64) -> f64 {
        let dx = x - self.sx;
        self.sigma + (dx * dx + self.sy * self.sy).sqrt()
    }

    /// Smallest distance over `[b0, b1]` (the function is convex in x).
    #[inline]
    fn min_over(&self, b0: f64, b1: f64) -> f64 {
        self.at(self.sx.clamp(b0, b1))
    }

    /// Largest distance over `[b0, b1]`: at an end, by convexity.
    #[inline]
    fn max_over(&self, b0: f64, b1: f64) -> f64 {
        self.at(b0).max(self.at(b1))
    }
}

/// A window being inserted: not yet in the slab.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    src: Source,
    b0: f64,
    b1: f64,
    edge: u32,
    into: u32,
}

/// What propagating a window needs; queue entries carry it, so that popping
/// reads the queue sequentially instead of a slab at random.
#[derive(Clone, Copy, Debug, Default)]
struct Window {
    src: Source,
    b0: f64,
    b1: f64,
    edge: u32,
    into: u32,
}

/// A queue entry: window `id` (`gen == WINDOW_EVENT`; [`DEAD_EVENT`] once the
/// window changed or died after queueing), or a vertex event (`gen ==
/// VERTEX_EVENT`, `id` the vertex).
#[derive(Clone, Copy, Debug)]
struct Event {
    key: f64,
    id: u32,
    gen: u32,
    win: Window,
}

/// One piece of an edge in the new partition built while inserting a window.
#[derive(Clone, Copy, Debug)]
struct Segment {
    a: f64,
    b: f64,
    /// Existing window id, or [`NONE`] for the window being inserted.
    owner: u32,
    into: u32,
    src: Source,
    /// The existing window's range before this insertion.
    old: [f64; 2],
}

/// An entry of an edge's sorted window list: the range and distance function
/// inline, so that clipping reads one contiguous array.
#[derive(Clone, Copy, Debug)]
struct Slot {
    b0: f64,
    b1: f64,
    src: Source,
    id: u32,
    into: u32,
}

/// Pieces of an overlap `[l, r]`, each won by the new window or by the existing one.
#[derive(Clone, Copy, Debug, Default)]
struct Pieces {
    bounds: [f64; 6],
    new_wins: [bool; 5],
    n: usize,
}

impl Pieces {
    fn push(&mut self, b: f64, new_wins: bool) {
        if self.n > 0 && self.new_wins[self.n - 1] == new_wins {
            self.bounds[self.n] = b;
        } else if self.n < 5 {
            self.new_wins[self.n] = new_wins;
            self.n += 1;
            self.bounds[self.n] = b;
        } else {
            self.bounds[self.n] = b;
        }
    }
}

struct Propagation<'a> {
    solver: &'a GeodesicSolver,
    bound: f64,
    dist: Vec<f64>,
    /// σ with which each vertex last emitted pseudo-source windows.
    emitted: Vec<f64>,
    /// Per window id: the queue slot of its live queue entry, [`NONE`] when it is
    /// not queued. A window that changes or dies marks that entry dead, so
    /// popping needs no look-up here (a cache miss per event, ~3 % of a solve).
    qslot: Vec<u32>,
    free: Vec<u32>,
    lists: Vec<Vec<Slot>>,
    heap: BucketQueue,
    segs: Vec<Segment>,
    repl: Vec<Slot>,
    dead: Vec<u32>,
}

/// Replaces `list[lo..hi]` by `repl` (what `Vec::splice` does, without its
/// iterator machinery: the run is short and usually keeps its length).
#[inline]
fn replace_run(list: &mut Vec<Slot>, lo: usize, hi: usize, repl: &[Slot]) {
    let (k, m, len) = (repl.len(), hi - lo, list.len());
    if k > m {
        list.resize(len + (k - m), repl[0]);
        list.copy_within(hi..len, hi + (k - m));
    } else if k < m {
        list.copy_within(hi..len, lo + k);
        list.truncate(len - (m - k));
    }
    list[lo..lo + k].copy_from_slice(repl);
}

/// Where the path through the vertex at x = 0 and then along the edge, `d0 + x`,
/// beats the window: a prefix `[0, x*)` because `σ + |x − S| − x` does not increase
/// with x. Returns the new start of the window (`b0` when nothing is dominated) or
/// `None` when the whole window is. This is the "vertex test" of window pruning
/// (Surazhsky et al. 2005, §4): it never removes a window that carries a shortest path.
fn trim_start(d0: f64, b0: f64, b1: f64, s: &Source) -> Option<f64> {
    if !d0.is_finite() {
        return Some(b0);
    }
    // Common case first, without square roots: the path through the vertex is
    // no shorter at b0, hence nowhere (`d0 + x − σ − r(x)` does not decrease).
    let (k, dx) = (d0 + b0 - s.sigma, b0 - s.sx);
    if k >= 0.0 && k * k >= dx * dx + s.sy * s.sy {
        return Some(b0);
    }
    let r1 = s.at(b1) - s.sigma;
    let tol = TIE_REL * (s.sigma + r1);
    if d0 + b1 < s.sigma + r1 - tol {
        return None;
    }
    let r0 = s.at(b0) - s.sigma;
    if d0 + b0 >= s.sigma + r0 - tol {
        return Some(b0);
    }
    // Solve d0 + x = σ + r(x) with x = b0 + y: (y + k)² = (y − s)² + sy², k = d0 + b0 − σ.
    let k = d0 + b0 - s.sigma;
    let sh = s.sx - b0;
    let y = (r0 - k) * (r0 + k) / (2.0 * (k + sh));
    let x = b0 + y;
    Some(if x.is_finite() { x.clamp(b0, b1) } else { b0 })
}

/// Roots in `(lo, hi)` of `σw + |x − Sw| = σe + |x − Se|` (after squaring twice; spurious
/// roots are harmless, the caller decides each piece by sampling). Coordinates are
/// shifted by `m` to limit cancellation.
fn crossings(w: &Source, e: &Source, m: f64, lo: f64, hi: f64, out: &mut [f64; 2]) -> usize {
    let (a, b) = (w.sx - m, e.sx - m);
    let (pw, pe) = (w.sy, e.sy);
    let delta = e.sigma - w.sigma;
    let alpha = 2.0 * (b - a);
    let kk = (a * a + pw * pw) - (b * b + pe * pe);
    let beta = kk - delta * delta;
    let d2 = delta * delta;
    let qa = alpha * alpha - 4.0 * d2;
    let qb = 2.0 * alpha * beta + 8.0 * d2 * b;
    let qc = beta * beta - 4.0 * d2 * (b * b + pe * pe);
    let mut roots = [f64::NAN; 2];
    if qa.abs() <= 1e-14 * (alpha * alpha + 4.0 * d2) {
        if qb != 0.0 {
            roots[0] = -qc / qb;
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let q = -0.5 * (qb + disc.sqrt().copysign(qb));
            roots[0] = q / qa;
            if q != 0.0 {
                roots[1] = qc / q;
            }
        }
    }
    let mut n = 0;
    for r in roots {
        let x = r + m;
        if x > lo && x < hi {
            out[n] = x;
            n += 1;
        }
    }
    if n == 2 && out[0] > out[1] {
        out.swap(0, 1);
    }
    n
}

/// Splits the overlap `[l, r]` between a new window `w` and an existing one `e` into
/// pieces won by one or the other: the lower envelope of Surazhsky et al. 2005, §3.3
/// ("window intersection"), computed from the at most two crossings and then checked
/// by sampling, with a bisection where sampling finds a crossing the algebra missed.
fn compete(w: &Source, e: &Source, l: f64, r: f64, eps: f64) -> Pieces {
    let mut out = Pieces { bounds: [l, 0.0, 0.0, 0.0, 0.0, 0.0], ..Pieces::default() };
    let tol = |x: f64| TIE_REL * e.at(x);
    // Quick decisions from bounds of both convex functions.
    let (w_lo, e_hi) = (w.min_over(l, r), e.max_over(l, r));
    if w_lo >= e_hi - TIE_REL * e_hi {
        out.push(r, false);
        return out;
    }
    let (e_lo, w_hi) = (e.min_over(l, r), w.max_over(l, r));
    if w_hi < e_lo - TIE_REL * e_lo {
        out.push(r, true);
        return out;
    }
    let mut pts = [l, 0.0, 0.0, r];
    let mut np = 1;
    if r - l > 2.0 * eps {
        let mut roots = [0.0; 2];
        let nr = crossings(w, e, 0.5 * (l + r), l + eps, r - eps, &mut roots);
        for &x in &roots[..nr] {
            if x - pts[np - 1] > eps {
                pts[np] = x;
                np += 1;
            }
        }
    }
    pts[np] = r;
    let f = |x: f64| w.at(x) - e.at(x);
    let mut fa = f(l);
    for i in 0..np {
        let (a, b) = (pts[i], pts[i + 1]);
        let m = 0.5 * (a + b);
        let (fm, fb) = (f(m), f(b));
        let (ta, tm, tb) = (tol(a), tol(m), tol(b));
        let strong_neg = |v: f64, t: f64| v < -t;
        let strong_pos = |v: f64, t: f64| v > t;
        if (strong_neg(fa, ta) && strong_pos(fb, tb)) || (strong_pos(fa, ta) && strong_neg(fb, tb)) {
            // A crossing the algebra missed: bisect on the unsquared difference.
            let (mut lo, mut hi) = (a, b);
            let lo_neg = fa < 0.0;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if hi - lo <= eps {
                    break;
                }
                if (f(mid) < 0.0) == lo_neg {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let x = 0.5 * (lo + hi);
            out.push(x, lo_neg);
            out.push(b, !lo_neg);
        } else {
            let new_wins = if strong_neg(fm, tm) {
                true
            } else if strong_pos(fm, tm) {
                false
            } else {
                (strong_neg(fa, ta) || strong_neg(fb, tb)) && !(strong_pos(fa, ta) || strong_pos(fb, tb))
            };
            out.push(b, new_wins);
        }
        fa = fb;
    }
    out
}

impl<'a> Propagation<'a> {
    fn new(solver: &'a GeodesicSolver, bound: f64) -> Self {
        let n = solver.table.vertex_count;
        let ne = solver.table.edges.len();
        Self {
            solver,
            bound,
            dist: vec![f64::INFINITY; n],
            emitted: vec![f64::INFINITY; n],
            qslot: Vec::with_capacity(4 * ne),
            free: Vec::new(),
            lists: vec![Vec::new(); ne],
            heap: BucketQueue::new(solver.bucket_width),
            segs: Vec::with_capacity(16),
            repl: Vec::with_capacity(16),
            dead: Vec::with_capacity(8),
        }
    }

    /// Propagates until the queue is empty (true) or `limit` events were processed (false).
    fn run(&mut self, limit: u64) -> bool {
        let mut events = 0u64;
        while let Some(ev) = self.heap.pop() {
            events += 1;
            if events > limit {
                return false;
            }
            if ev.gen == VERTEX_EVENT {
                let v = ev.id as usize;
                // The queue may have raised the key by round-off, so read the
                // distance itself; later events of the same vertex find it emitted.
                let d = self.dist[v];
                if !(d < self.emitted[v] - TIE_REL * d) || d > self.bound {
                    continue;
                }
                self.emitted[v] = d;
                self.emit(ev.id, d);
            } else if ev.gen == WINDOW_EVENT {
                self.qslot[ev.id as usize] = NONE;
                self.propagate(&ev.win);
            }
        }
        true
    }

    /// Lowers the distance of vertex `v` to `d` if shorter; a pseudo-source then
    /// queues an event to emit windows once its distance is final.
    #[inline]
    fn relax(&mut self, v: u32, d: f64) {
        let vi = v as usize;
        if d < self.dist[vi] {
            self.dist[vi] = d;
            if self.solver.pseudo[vi] && d <= self.bound && d < self.emitted[vi] - TIE_REL * d {
                self.heap.push(Event { key: d, id: v, gen: VERTEX_EVENT, win: Window::default() });
            }
        }
    }

    /// A pseudo-source (or source) vertex at distance `sigma` emits a window onto
    /// the opposite edge of every face around it (MMP; Surazhsky et al. 2005, §3.2).
    fn emit(&mut self, v: u32, sigma: f64) {
        let s = self.solver;
        let range = s.emit_offsets[v as usize] as usize..s.emit_offsets[v as usize + 1] as usize;
        for em in &s.emissions[range] {
            let len = s.table.edges[em.edge as usize].len;
            self.insert(Candidate {
                src: Source { sx: em.sx, sy: em.sy, sigma },
                b0: 0.0,
                b1: len,
                edge: em.edge,
                into: em.into,
            });
        }
    }

    /// The point of face `f` with barycentric weights `b` (summing to 1) is a source
    /// (σ = 0): a window over each edge of the face, the source at its place in the
    /// face's frame, propagating into the face across that edge. For a vertex (weight
    /// 1) these are exactly that vertex's emissions into `f`.
    fn emit_point(&mut self, f: u32, b: [f64; 3]) {
        let s = self.solver;
        let face = s.faces[f as usize];
        for k in 0..3 {
            let e = face.e[k];
            let edge = s.table.edges[e as usize];
            let len = edge.len;
            let [cx, cy] = face.opposite[k];
            // v[k] at the origin, v[k+1] at (len, 0), v[k+2] at (cx, cy).
            let x = b[(k + 1) % 3] * len + b[(k + 2) % 3] * cx;
            let y = b[(k + 2) % 3] * cy;
            let sx = if edge.v[0] == face.v[k] { x } else { len - x };
            self.insert(Candidate {
                src: Source { sx, sy: y, sigma: 0.0 },
                b0: 0.0,
                b1: len,
                edge: e,
                into: s.table.other_face(e, f),
            });
        }
    }

    /// A window id, not queued.
    fn alloc(&mut self) -> u32 {
        if let Some(id) = self.free.pop() {
            id
        } else {
            self.qslot.push(NONE);
            (self.qslot.len() - 1) as u32
        }
    }

    /// Marks the queue entry of window `id`, if any, dead: it will be skipped.
    fn unqueue(&mut self, id: u32) {
        let slot = std::mem::replace(&mut self.qslot[id as usize], NONE);
        if slot != NONE {
            self.heap.event_mut(slot).gen = DEAD_EVENT;
        }
    }

    /// Queues window `id` (not queued) by its smallest distance.
    fn enqueue(&mut self, id: u32, win: Window) {
        let key = win.src.min_over(win.b0, win.b1);
        let slot = self.heap.push(Event { key, id, gen: WINDOW_EVENT, win });
        self.qslot[id as usize] = slot;
    }

    /// Inserts a window on its edge: updates the end vertices it reaches, prunes it
    /// against them, then clips it against the windows already on the edge.
    fn insert(&mut self, mut c: Candidate) {
        let table = &self.solver.table;
        let edge = table.edges[c.edge as usize];
        let len = edge.len;
        c.b0 = c.b0.max(0.0);
        c.b1 = c.b1.min(len);
        if !(c.b1 >= c.b0) {
            return;
        }
        let eps = LEN_EPS * len;
        if c.b0 <= eps {
            self.relax(edge.v[0], c.src.at(0.0));
        }
        if c.b1 >= len - eps {
            self.relax(edge.v[1], c.src.at(len));
        }
        if c.b1 - c.b0 <= eps {
            return;
        }
        // Vertex test against both ends of the edge.
        let [d0, d1] = edge.v.map(|v| self.dist[v as usize]);
        match trim_start(d0, c.b0, c.b1, &c.src) {
            Some(b0) => c.b0 = b0,
            None => return,
        }
        let mirrored = Source { sx: len - c.src.sx, ..c.src };
        match trim_start(d1, len - c.b1, len - c.b0, &mirrored) {
            Some(x) => c.b1 = len - x,
            None => return,
        }
        if c.b1 - c.b0 <= eps || c.src.min_over(c.b0, c.b1) > self.bound {
            return;
        }
        self.clip_and_link(c, eps);
    }

    fn clip_and_link(&mut self, c: Candidate, eps: f64) {
        let e = c.edge as usize;
        let mut list = std::mem::take(&mut self.lists[e]);
        let mut segs = std::mem::take(&mut self.segs);
        let mut dead = std::mem::take(&mut self.dead);
        segs.clear();
        dead.clear();
        // The list is sorted and non-overlapping: the windows that overlap the new
        // one are a contiguous run.
        let lo = list.partition_point(|s| s.b1 <= c.b0);
        let mut hi = lo;
        while hi < list.len() && list[hi].b0 < c.b1 {
            hi += 1;
        }
        let mut new_wins_any = false;
        let mut cursor = c.b0;
        for ex in &list[lo..hi] {
            let (eb0, eb1, id) = (ex.b0, ex.b1, ex.id);
            let mine =
                |a: f64, b: f64| Segment { a, b, owner: id, into: ex.into, src: ex.src, old: [eb0, eb1] };
            if eb0 > cursor {
                if eb0 - cursor > eps {
                    segs.push(Segment {
                        a: cursor,
                        b: eb0,
                        owner: NONE,
                        into: c.into,
                        src: c.src,
                        old: [0.0; 2],
                    });
                    new_wins_any = true;
                }
                cursor = eb0;
            }
            let (l, r) = (eb0.max(c.b0), eb1.min(c.b1));
            let mut survives = false;
            if l - eb0 > eps {
                segs.push(mine(eb0, l));
                survives = true;
            }
            let pieces = compete(&c.src, &ex.src, l, r, eps);
            for i in 0..pieces.n {
                let (a, b) = (pieces.bounds[i], pieces.bounds[i + 1]);
                segs.push(if pieces.new_wins[i] {
                    Segment { a, b, owner: NONE, into: c.into, src: c.src, old: [0.0; 2] }
                } else {
                    mine(a, b)
                });
                new_wins_any |= pieces.new_wins[i];
                survives |= !pieces.new_wins[i];
            }
            if eb1 - r > eps {
                segs.push(mine(r, eb1));
                survives = true;
            }
            if !survives {
                dead.push(id);
            }
            cursor = cursor.max(r);
        }
        if c.b1 - cursor > eps {
            segs.push(Segment { a: cursor, b: c.b1, owner: NONE, into: c.into, src: c.src, old: [0.0; 2] });
            new_wins_any = true;
        }
        if new_wins_any {
            let mut repl = std::mem::take(&mut self.repl);
            repl.clear();
            self.relink(&c, &segs, &mut repl);
            replace_run(&mut list, lo, hi, &repl);
            self.repl = repl;
            for &d in &dead {
                self.unqueue(d);
                self.free.push(d);
            }
        }
        self.lists[e] = list;
        self.segs = segs;
        self.dead = dead;
    }

    /// Turns the new partition of the overlapped run into list entries, merging
    /// neighbouring pieces of one owner, reusing slots, and requeueing queued
    /// windows that shrank.
    fn relink(&mut self, c: &Candidate, segs: &[Segment], repl: &mut Vec<Slot>) {
        let propagates = c.into != NONE
            && self.solver.faces[c.into as usize].traversable
            && c.src.sy > LEN_EPS * self.solver.table.edges[c.edge as usize].len;
        let mut last_existing = NONE;
        let mut i = 0;
        while i < segs.len() {
            let Segment { a, mut b, owner, into, src, old } = segs[i];
            let mut j = i + 1;
            while j < segs.len() && segs[j].owner == owner && segs[j].a <= b {
                b = segs[j].b;
                j += 1;
            }
            i = j;
            let win = Window { src, b0: a, b1: b, edge: c.edge, into };
            let id = if owner == NONE {
                let id = self.alloc();
                if propagates {
                    self.enqueue(id, win);
                }
                id
            } else if owner == last_existing {
                // Second piece of a window split by the new one.
                let queued = self.qslot[owner as usize] != NONE;
                let id = self.alloc();
                if queued {
                    self.enqueue(id, win);
                }
                id
            } else {
                last_existing = owner;
                let slot = self.qslot[owner as usize];
                if old != [a, b] && slot != NONE {
                    // A queued window that shrank: if its smallest distance is
                    // unchanged, its queue entry is still in the right place and
                    // only needs the new range (~40 % of the cases); else requeue.
                    let ev = self.heap.event_mut(slot);
                    if ev.key.to_bits() == win.src.min_over(a, b).to_bits() {
                        ev.win = win;
                    } else {
                        ev.gen = DEAD_EVENT;
                        self.enqueue(owner, win);
                    }
                }
                owner
            };
            repl.push(Slot { b0: a, b1: b, src, id, into });
        }
    }

    /// Propagates a window across the face it points into (Surazhsky et al. 2005,
    /// §3.1, Fig. 3): the rays from the source image through `[b0, b1]` hit the two
    /// other edges of the face; each hit piece becomes a window with the source
    /// re-expressed in that edge's frame. The ray through the opposite vertex splits them.
    fn propagate(&mut self, w: &Window) {
        let s = self.solver;
        let f = w.into;
        let face = s.faces[f as usize];
        let Some(k) = face.e.iter().position(|&e| e == w.edge) else {
            return;
        };
        let edge = s.table.edges[w.edge as usize];
        let len = edge.len;
        let forward = edge.v[0] == face.v[k];
        let (mut x0, mut x1, sx) =
            if forward { (w.b0, w.b1, w.src.sx) } else { (len - w.b1, len - w.b0, len - w.src.sx) };
        let sy = w.src.sy;
        let src = Source { sx, sy, sigma: w.src.sigma };
        // Vertex test again: the end vertices may have got closer since insertion.
        let (d0, d1) = (self.dist[face.v[k] as usize], self.dist[face.v[(k + 1) % 3] as usize]);
        match trim_start(d0, x0, x1, &src) {
            Some(b0) => x0 = b0,
            None => return,
        }
        match trim_start(d1, len - x1, len - x0, &Source { sx: len - sx, ..src }) {
            Some(x) => x1 = len - x,
            None => return,
        }
        if !(x1 - x0 > LEN_EPS * len) {
            return;
        }
        let [cx, cy] = face.opposite[k];
        let xc = sx + (cx - sx) * sy / (cy + sy);
        let hit = |num: f64, den: f64| {
            if !(num > 0.0) {
                0.0
            } else if num >= den {
                1.0
            } else {
                num / den
            }
        };
        let s2 = [sx, -sy];
        let (vk, vk1) = (face.v[k], face.v[(k + 1) % 3]);
        if x0 < xc {
            // Edge from v[k] (origin) to c.
            let hi = x1.min(xc);
            let t_of = |x: f64| hit(sy * x, cx * sy - cy * (x - sx));
            let t0 = t_of(x0);
            let t1 = if x1 >= xc { 1.0 } else { t_of(hi) };
            let ea = face.e[(k + 2) % 3];
            self.child(ea, f, [0.0, 0.0], vk, [cx, cy], [t0, t1], s2, w.src.sigma);
        }
        if x1 > xc {
            // Edge from v[k+1] at (len, 0) to c.
            let lo = x0.max(xc);
            let t_of = |x: f64| hit(sy * (len - x), cy * (x - sx) - (cx - len) * sy);
            let t0 = t_of(x1);
            let t1 = if x0 <= xc { 1.0 } else { t_of(lo) };
            let eb = face.e[(k + 1) % 3];
            self.child(eb, f, [len, 0.0], vk1, [cx, cy], [t0, t1], s2, w.src.sigma);
        }
    }

    /// Inserts the child window on edge `e` of face `f`, whose ends are `p` (vertex
    /// `vp`) and `q` in the face frame, covering the parameters
    /// `t ∈ [t[0], t[1]]` from `p` towards `q`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn child(
        &mut self,
        e: u32,
        f: u32,
        p: [f64; 2],
        vp: u32,
        q: [f64; 2],
        t: [f64; 2],
        s: [f64; 2],
        sigma: f64,
    ) {
        let table = &self.solver.table;
        let edge = table.edges[e as usize];
        let len = edge.len;
        // Express in the edge's own orientation: from edge.v[0].
        let (p, q, t) = if edge.v[0] == vp { (p, q, t) } else { (q, p, [1.0 - t[1], 1.0 - t[0]]) };
        let d = [q[0] - p[0], q[1] - p[1]];
        let lq = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if !(lq > 0.0) {
            return;
        }
        let r = [s[0] - p[0], s[1] - p[1]];
        let sx = (r[0] * d[0] + r[1] * d[1]) / lq;
        let sy = (d[0] * r[1] - d[1] * r[0]).abs() / lq;
        let into = table.other_face(e, f);
        self.insert(Candidate {
            src: Source { sx, sy, sigma },
            b0: t[0] * len,
            b1: t[1] * len,
            edge: e,
            into,
        });
    }

    fn into_field(self) -> GeodesicField {
        let table = Arc::clone(&self.solver.table);
        let window_count = self.lists.iter().map(Vec::len).sum();
        let bound = self.bound;
        let distances = self.dist.iter().map(|&d| if d <= bound { d } else { f64::INFINITY }).collect();
        GeodesicField { table, distances, bound, lists: self.lists, window_count }
    }
}

mod queue;
use queue::BucketQueue;

#[cfg(test)]
mod tests;
