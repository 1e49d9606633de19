//! Triangle meshes: validation, welding of seam-split vertices, topology.
//!
//! A face arrives from a file with its vertices split wherever UVs or normals
//! differ. Geodesics, pads and cages need one vertex per point of the surface,
//! so [`weld_by_position`] merges vertices whose positions are bit-for-bit equal
//! and keeps the map back to the file's vertices. Holes (eyes, mouth, neck) are
//! ordinary input: boundary edges are first-class in [`Topology`].

use std::collections::HashMap;

use glam::DVec3;

/// A triangle mesh in f64: the shape every numeric algorithm of the crate takes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions, metres.
    pub positions: Vec<DVec3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Input the numeric code cannot work with. Each variant names the element.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// The mesh has no vertices or no triangles.
    #[error("mesh is empty ({vertices} vertices, {triangles} triangles)")]
    Empty {
        /// Number of vertices.
        vertices: usize,
        /// Number of triangles.
        triangles: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {index}, but the mesh has {vertex_count} vertices")]
    IndexOutOfRange {
        /// Triangle number.
        triangle: usize,
        /// The offending index.
        index: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// A vertex position is NaN or infinite.
    #[error("vertex {vertex} has a non-finite position ({x}, {y}, {z})")]
    NonFinitePosition {
        /// Vertex number.
        vertex: usize,
        /// x coordinate.
        x: f64,
        /// y coordinate.
        y: f64,
        /// z coordinate.
        z: f64,
    },
    /// A triangle uses the same vertex twice; no algorithm can give it an orientation.
    #[error("triangle {triangle} repeats vertex {vertex}")]
    RepeatedVertex {
        /// Triangle number.
        triangle: usize,
        /// The repeated vertex.
        vertex: u32,
    },
    /// A coordinate beyond [`MAX_COORDINATE`]: no face is that large, and the
    /// algorithms' squared distances would lose all precision or overflow.
    #[error(
        "vertex {vertex} has a coordinate {value:e} beyond ±{limit:e} model units (the supported range)"
    )]
    CoordinateOutOfRange {
        /// Vertex number.
        vertex: usize,
        /// The coordinate.
        value: f64,
        /// [`MAX_COORDINATE`].
        limit: f64,
    },
    /// The bounding box is (nearly) a point: its diagonal is below [`MIN_EXTENT`].
    #[error("the mesh's bounding box is degenerate: its diagonal is {diagonal:e} model units (at least {min:e} needed)")]
    DegenerateBounds {
        /// The bounding box diagonal.
        diagonal: f64,
        /// [`MIN_EXTENT`].
        min: f64,
    },
    /// A vertex index does not exist (a query, not the mesh, is at fault).
    #[error("vertex {vertex} does not exist: the mesh has {vertex_count} vertices")]
    NoSuchVertex {
        /// Requested vertex.
        vertex: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
}

/// Something odd about a mesh that the algorithms tolerate but a user should see.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshWarning {
    /// A triangle with (near) zero area: its three points are collinear or coincide.
    DegenerateTriangle {
        /// Triangle number.
        triangle: usize,
        /// Its area, square metres.
        area: f64,
    },
    /// An edge shared by more than two triangles.
    NonManifoldEdge {
        /// Smaller vertex of the edge.
        a: u32,
        /// Larger vertex of the edge.
        b: u32,
        /// Number of triangles on it.
        triangles: usize,
    },
    /// Two triangles on one edge traverse it in the same direction (flipped orientation).
    InconsistentOrientation {
        /// Smaller vertex of the edge.
        a: u32,
        /// Larger vertex of the edge.
        b: u32,
    },
    /// A vertex no triangle uses.
    UnreferencedVertex {
        /// Vertex number.
        vertex: u32,
    },
}

impl std::fmt::Display for MeshWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MeshWarning::DegenerateTriangle { triangle, area } => {
                write!(f, "triangle {triangle} is degenerate (area {area:e} m²)")
            }
            MeshWarning::NonManifoldEdge { a, b, triangles } => {
                write!(f, "edge {a}-{b} is shared by {triangles} triangles (non-manifold)")
            }
            MeshWarning::InconsistentOrientation { a, b } => {
                write!(f, "triangles on edge {a}-{b} have opposite orientations")
            }
            MeshWarning::UnreferencedVertex { vertex } => {
                write!(f, "vertex {vertex} is not used by any triangle")
            }
        }
    }
}

/// Relative area below which a triangle counts as degenerate: area < ε·(longest edge)².
/// 1e-12 flags collinear and coincident points while a sliver of 1e-6 rad stays legal.
pub const DEGENERATE_RELATIVE_AREA: f64 = 1e-12;

/// The largest coordinate magnitude a mesh may have, in model units (metres for a
/// face: 100 km). Beyond it squared distances lose their precision and geodesic
/// windows, Green coordinates and Hausdorff distances stop being meaningful.
pub const MAX_COORDINATE: f64 = 1e5;

/// The smallest bounding-box diagonal a mesh may have, in model units (a micrometre
/// for a face in metres): below it every triangle is numerically a point.
pub const MIN_EXTENT: f64 = 1e-6;

impl TriMesh {
    /// A mesh from positions and triangles, unchecked; call [`TriMesh::validate`].
    pub fn new(positions: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Self {
        Self { positions, triangles }
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Checks what would make the algorithms fail (typed errors) and collects
    /// what they tolerate (warnings). Never panics. Errors: empty, non-finite or
    /// out-of-range coordinates (|x| > [`MAX_COORDINATE`]), a bounding box whose
    /// diagonal is below [`MIN_EXTENT`], indices out of range, repeated corners.
    pub fn validate(&self) -> Result<Vec<MeshWarning>, MeshError> {
        if self.positions.is_empty() || self.triangles.is_empty() {
            return Err(MeshError::Empty { vertices: self.positions.len(), triangles: self.triangles.len() });
        }
        for (vertex, p) in self.positions.iter().enumerate() {
            if !p.is_finite() {
                return Err(MeshError::NonFinitePosition { vertex, x: p.x, y: p.y, z: p.z });
            }
            if let Some(&value) = p.to_array().iter().find(|c| c.abs() > MAX_COORDINATE) {
                return Err(MeshError::CoordinateOutOfRange { vertex, value, limit: MAX_COORDINATE });
            }
        }
        if let Some((lo, hi)) = self.bounds() {
            let diagonal = (hi - lo).length();
            if diagonal.is_nan() || diagonal < MIN_EXTENT {
                return Err(MeshError::DegenerateBounds { diagonal, min: MIN_EXTENT });
            }
        }
        let n = self.positions.len();
        let mut used = vec![false; n];
        for (triangle, t) in self.triangles.iter().enumerate() {
            for &index in t {
                if index as usize >= n {
                    return Err(MeshError::IndexOutOfRange { triangle, index, vertex_count: n });
                }
                used[index as usize] = true;
            }
            if t[0] == t[1] || t[0] == t[2] {
                return Err(MeshError::RepeatedVertex { triangle, vertex: t[0] });
            }
            if t[1] == t[2] {
                return Err(MeshError::RepeatedVertex { triangle, vertex: t[1] });
            }
        }
        let mut warnings = Vec::new();
        for (triangle, t) in self.triangles.iter().enumerate() {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let area = 0.5 * (b - a).cross(c - a).length();
            let longest =
                (b - a).length_squared().max((c - b).length_squared()).max((a - c).length_squared());
            if area.is_nan() || area <= DEGENERATE_RELATIVE_AREA * longest {
                warnings.push(MeshWarning::DegenerateTriangle { triangle, area });
            }
        }
        let mut edges: HashMap<(u32, u32), (usize, i32)> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (u, v) = (t[k], t[(k + 1) % 3]);
                let key = (u.min(v), u.max(v));
                let e = edges.entry(key).or_insert((0, 0));
                e.0 += 1;
                e.1 += if u < v { 1 } else { -1 };
            }
        }
        let mut keys: Vec<_> = edges.into_iter().collect();
        keys.sort_unstable_by_key(|(k, _)| *k);
        for ((a, b), (count, dir)) in keys {
            if count > 2 {
                warnings.push(MeshWarning::NonManifoldEdge { a, b, triangles: count });
            } else if count == 2 && dir != 0 {
                warnings.push(MeshWarning::InconsistentOrientation { a, b });
            }
        }
        for (vertex, u) in used.iter().enumerate() {
            if !u {
                warnings.push(MeshWarning::UnreferencedVertex { vertex: vertex as u32 });
            }
        }
        Ok(warnings)
    }

    /// Area-weighted vertex normals (unit length; zero for unused vertices).
    pub fn vertex_normals(&self) -> Vec<DVec3> {
        let mut normals = vec![DVec3::ZERO; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let n = (b - a).cross(c - a);
            for &i in t {
                normals[i as usize] += n;
            }
        }
        for n in &mut normals {
            *n = n.normalize_or_zero();
        }
        normals
    }

    /// Axis-aligned bounds `(min, max)`; `None` for an empty mesh.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }
}

/// A mesh welded by exact position, with the map back to the original vertices.
#[derive(Clone, Debug, PartialEq)]
pub struct WeldedMesh {
    /// The welded mesh: one vertex per distinct position, in order of first appearance.
    pub mesh: TriMesh,
    /// For each original vertex, its welded vertex.
    pub original_to_welded: Vec<u32>,
}

/// Merges vertices with bit-for-bit equal positions (−0.0 and +0.0 count as equal).
///
/// Welded vertices keep the order in which their positions first appear, so a
/// mesh without duplicates (an OBJ's `v` list) keeps its vertex order exactly.
/// Triangles that collapse (two corners welded together) are dropped.
pub fn weld_by_position(mesh: &TriMesh) -> WeldedMesh {
    let key = |p: DVec3| [p.x, p.y, p.z].map(|c| if c == 0.0 { 0u64 } else { c.to_bits() });
    let mut index: HashMap<[u64; 3], u32> = HashMap::with_capacity(mesh.positions.len());
    let mut positions = Vec::new();
    let original_to_welded = mesh
        .positions
        .iter()
        .map(|&p| {
            *index.entry(key(p)).or_insert_with(|| {
                positions.push(p);
                (positions.len() - 1) as u32
            })
        })
        .collect::<Vec<_>>();
    let triangles = mesh
        .triangles
        .iter()
        .filter_map(|t| {
            let w = t.map(|i| original_to_welded.get(i as usize).copied().unwrap_or(u32::MAX));
            (w[0] != w[1] && w[1] != w[2] && w[0] != w[2]).then_some(w)
        })
        .collect();
    WeldedMesh { mesh: TriMesh { positions, triangles }, original_to_welded }
}

/// Half-edge style adjacency of a triangle mesh, for walking the surface.
#[derive(Clone, Debug)]
pub struct Topology {
    /// For each undirected edge `(a, b)` with `a < b`: the triangles on it (one or two
    /// for a manifold mesh; more are kept but the algorithms use the first two).
    pub edge_triangles: HashMap<(u32, u32), Vec<u32>>,
    /// For each vertex, the triangles around it (unordered).
    pub vertex_triangles: Vec<Vec<u32>>,
}

impl Topology {
    /// Builds the adjacency. Indices must be in range (see [`TriMesh::validate`]).
    pub fn new(mesh: &TriMesh) -> Self {
        let mut edge_triangles: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        let mut vertex_triangles = vec![Vec::new(); mesh.positions.len()];
        for (ti, t) in mesh.triangles.iter().enumerate() {
            for k in 0..3 {
                let (u, v) = (t[k], t[(k + 1) % 3]);
                edge_triangles.entry((u.min(v), u.max(v))).or_default().push(ti as u32);
                if let Some(list) = vertex_triangles.get_mut(t[k] as usize) {
                    list.push(ti as u32);
                }
            }
        }
        Self { edge_triangles, vertex_triangles }
    }

    /// Whether the undirected edge lies on the boundary (exactly one triangle).
    pub fn is_boundary_edge(&self, a: u32, b: u32) -> bool {
        self.edge_triangles.get(&(a.min(b), a.max(b))).is_some_and(|t| t.len() == 1)
    }

    /// Boundary loops as vertex cycles, each following the boundary edges in the
    /// direction of their triangle (so the surface lies to the left). Sorted by
    /// their smallest vertex; each loop starts at its smallest vertex.
    pub fn boundary_loops(&self, mesh: &TriMesh) -> Vec<Vec<u32>> {
        // Directed boundary edges u→v as they appear in their one triangle.
        let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
        for (&(a, b), tris) in &self.edge_triangles {
            if tris.len() != 1 {
                continue;
            }
            let t = mesh.triangles[tris[0] as usize];
            let forward = (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b);
            let (u, v) = if forward { (a, b) } else { (b, a) };
            next.entry(u).or_default().push(v);
        }
        for list in next.values_mut() {
            list.sort_unstable();
        }
        let mut starts: Vec<u32> = next.keys().copied().collect();
        starts.sort_unstable();
        let mut loops = Vec::new();
        for start in starts {
            while let Some(first) = next.get_mut(&start).and_then(|l| l.pop()) {
                let mut cycle = vec![start];
                let mut at = first;
                while at != start {
                    cycle.push(at);
                    match next.get_mut(&at).and_then(|l| l.pop()) {
                        Some(n) => at = n,
                        None => break, // open chain on a non-manifold boundary; keep what we walked
                    }
                }
                loops.push(cycle);
            }
        }
        loops
    }
}

/// Signed volume enclosed by a closed triangle surface, cubic units: `Σ a·(b×c) / 6` over its
/// triangles, positive for an outward-oriented one. Triangles with an index out of range are
/// skipped.
pub fn signed_volume(vertices: &[DVec3], triangles: &[[u32; 3]]) -> f64 {
    triangles
        .iter()
        .filter(|t| t.iter().all(|&i| (i as usize) < vertices.len()))
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            a.dot(b.cross(c))
        })
        .sum::<f64>()
        / 6.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;

    #[test]
    fn coordinates_beyond_the_range_and_point_like_meshes_are_refused() {
        let tri = |s: f64| TriMesh::new(vec![DVec3::ZERO, DVec3::X * s, DVec3::Y * s], vec![[0, 1, 2]]);
        assert!(tri(1.0).validate().is_ok());
        assert!(tri(MAX_COORDINATE).validate().is_ok());
        assert!(matches!(
            tri(2.0 * MAX_COORDINATE).validate(),
            Err(MeshError::CoordinateOutOfRange { vertex: 1, .. })
        ));
        assert!(matches!(tri(1e-100).validate(), Err(MeshError::DegenerateBounds { .. })));
        assert!(tri(10.0 * MIN_EXTENT).validate().is_ok());
    }

    #[test]
    fn weld_merges_seam_duplicates_and_keeps_order() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        let mesh = TriMesh::new(p.to_vec(), vec![[0, 1, 2], [3, 4, 5]]);
        let w = weld_by_position(&mesh);
        assert_eq!(w.mesh.positions.len(), 4);
        assert_eq!(w.original_to_welded, vec![0, 1, 2, 1, 3, 2]);
        assert_eq!(w.mesh.triangles, vec![[0, 1, 2], [1, 3, 2]]);
    }

    #[test]
    fn weld_treats_signed_zero_as_equal() {
        let mesh = TriMesh::new(
            vec![DVec3::new(0.0, 0.0, 0.0), DVec3::X, DVec3::Y, DVec3::new(-0.0, 0.0, -0.0)],
            vec![[0, 1, 2], [3, 1, 2]],
        );
        assert_eq!(weld_by_position(&mesh).mesh.positions.len(), 3);
    }

    #[test]
    fn validate_names_the_bad_element() {
        let mut mesh = shapes::grid(3, 3, 1.0, 0.0, 1);
        mesh.triangles[4][1] = 99;
        assert_eq!(
            mesh.validate(),
            Err(MeshError::IndexOutOfRange { triangle: 4, index: 99, vertex_count: 9 })
        );
        let mut mesh = shapes::grid(3, 3, 1.0, 0.0, 1);
        mesh.positions[5].y = f64::NAN;
        assert!(matches!(mesh.validate(), Err(MeshError::NonFinitePosition { vertex: 5, .. })));
        assert!(matches!(TriMesh::default().validate(), Err(MeshError::Empty { .. })));
    }

    #[test]
    fn validate_warns_about_degenerate_and_non_manifold() {
        let mut mesh = shapes::grid(3, 3, 1.0, 0.0, 1);
        let n = mesh.positions.len() as u32;
        mesh.positions.push(DVec3::new(0.5, 0.0, 0.0)); // on the line of vertices 0 and 1
        mesh.triangles.push([0, 1, n]);
        mesh.triangles.push([0, 1, 4]); // third triangle on edge 0-1
        let w = mesh.validate().expect("valid indices");
        assert!(w.iter().any(|w| matches!(w, MeshWarning::DegenerateTriangle { .. })));
        assert!(w.iter().any(|w| matches!(w, MeshWarning::NonManifoldEdge { a: 0, b: 1, .. })));
    }

    #[test]
    fn boundary_loops_of_annulus() {
        let mesh = shapes::grid_with_hole(9, 9, 1.0, 3, 5);
        let topo = Topology::new(&mesh);
        let loops = topo.boundary_loops(&mesh);
        assert_eq!(loops.len(), 2);
        let lens: Vec<usize> = loops.iter().map(|l| l.len()).collect();
        assert!(lens.contains(&32) && lens.contains(&8), "{lens:?}");
    }

    #[test]
    fn closed_sphere_has_no_boundary_and_no_warnings() {
        let mesh = shapes::icosphere(2, 1.0);
        assert!(mesh.validate().expect("valid").is_empty());
        assert!(Topology::new(&mesh).boundary_loops(&mesh).is_empty());
    }
}
