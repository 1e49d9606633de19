//! fatpad-gltf: mesh import and export (OBJ, glTF 2.0 `.gltf` and `.glb`).
//!
//! Every reader returns an [`ImportedMesh`] or a typed [`ImportError`] that names
//! the offending element (OBJ line, glTF primitive, accessor, buffer, glb chunk).
//! No input makes a reader panic; `tests/no_panic.rs` feeds truncated and
//! bit-flipped files to prove it.
//!
//! # Vertices: file, render, welded
//!
//! Three vertex numberings exist side by side:
//! - **file vertices** ([`ImportedMesh::file_positions`]): an OBJ's `v` lines in
//!   order; a glTF mesh's primitive vertices, concatenated primitive after
//!   primitive. [`ImportedMesh::file_triangles`] index them.
//! - **render vertices** ([`RenderVertices`]): what a GPU draws, one per distinct
//!   (position, UV, normal) corner. For glTF they are the file vertices. For OBJ,
//!   where UVs and normals are indexed per face corner, they are the distinct
//!   `(v, vt, vn)` triples in order of first use; when the file has neither
//!   `vt` nor `vn` on every corner, they are the file vertices again.
//! - **welded vertices** ([`ImportedMesh::welded`]): one per distinct position
//!   (bit-exact, [`fatpad_core::weld_by_position`]), in order of first appearance,
//!   with the map from file vertices. All geometry (geodesics, pads, cages) runs on
//!   this mesh. An OBJ without duplicate `v` lines keeps its vertex order exactly.
//!
//! # Decisions
//!
//! - **glTF mesh choice**: [`MeshSelector`] picks a mesh by index or name (default:
//!   the first mesh). Every primitive of that mesh is imported and concatenated;
//!   each becomes a [`Group`] named `primitive <i>` with its triangle range.
//! - **Primitive modes**: `TRIANGLES` as is; `TRIANGLE_STRIP` and `TRIANGLE_FAN`
//!   converted to triangles by the glTF spec's formulas (strip triangles that
//!   repeat an index, the usual strip-joining trick, are dropped silently).
//!   `POINTS` and `LINE*` primitives are skipped with an
//!   [`ImportWarning::SkippedPrimitive`]; if nothing is left, the import fails
//!   with [`ImportError::EmptyMesh`]. A face file may carry a wireframe overlay,
//!   and refusing the whole file for it would help nobody.
//! - **Space**: positions are in the mesh's local space; node transforms are not
//!   applied (the rig is stored in the same mesh, in the same space).
//! - **Attributes**: `POSITION` (required), `NORMAL` and `TEXCOORD_0` (optional).
//!   If some primitives have an attribute and others lack it, it is dropped with an
//!   [`ImportWarning::DroppedAttribute`]. Float, and normalized or plain integer
//!   components (`KHR_mesh_quantization`) are read; sparse accessors are applied.
//! - **Extras**: the chosen mesh's `extras` are kept as a [`serde_json::Value`] in
//!   [`ImportedMesh::extras`] (the rig lives in `extras.fatpad`).
//! - **Own accessor and glb parsing**: the `gltf` crate (1.4.1) is used for its
//!   JSON document model only. Its glb splitter underflows on a header length below
//!   12 and its accessor iterators panic or debug-assert on counts of zero, bad
//!   strides and short sparse data, so this crate parses the glb container and reads
//!   accessors itself with checked arithmetic.
//! - **Compressed geometry**: `EXT_meshopt_compression` (and `KHR_meshopt_compression`
//!   with version-0 streams) is decoded with `meshopt-rs`, a pure-Rust port of
//!   meshoptimizer's decoders that builds for wasm32 (`gltf-transform meshopt` output opens;
//!   limits in the `meshopt` module). A required `KHR_draco_mesh_compression` is
//!   [`ImportError::Unsupported`], whose message says how to decompress the file
//!   (`npx @gltf-transform/cli copy IN.glb OUT.glb`: measured with gltf-transform 4.5.1 on
//!   the default face; of the Rust Draco crates looked at, `draco_decoder` binds the C++
//!   library and `draco-oxide`'s decoder is unfinished); other extensions do not affect
//!   geometry and are ignored.
//! - **OBJ**: `v x y z [w] [r g b]` (extra numbers ignored), `vt`, `vn`, `f` with
//!   `v`, `v/vt`, `v//vn`, `v/vt/vn` corners, negative (relative) indices, positive
//!   indices may refer forward. Polygons are fan-triangulated from their first
//!   corner. `g` and `o` open a new [`Group`] (empty groups are dropped; faces before
//!   the first `g`/`o` are in no group; a name used twice gives two groups).
//!   `usemtl`, `mtllib`, `s`, `l`, `p` and unknown statements are ignored;
//!   free-form geometry (`cstype`, `curv`, `surf`, …) is an
//!   [`ImportError::ObjSyntax`]. `#` starts a comment anywhere; CRLF and `\` line
//!   continuation are accepted.
//! - **Warnings** ([`ImportWarning`]): triangles that collapse when welded (two
//!   corners at one position) are dropped from the welded mesh and reported;
//!   [`fatpad_core::TriMesh::validate`]'s warnings (degenerate triangles, non-manifold
//!   edges, flipped orientation, unused vertices) are reported in welded numbering;
//!   [`ImportedMesh::welded_triangle_to_file`] maps welded triangles back.
//! - **Writers** ([`write_obj`], [`write_glb`], [`write_gltf_embedded`],
//!   [`write_gltf_external`]) write one mesh with one primitive, with optional
//!   morph targets ([`GlbMesh::targets`], named in `mesh.extras.targetNames`). glTF stores
//!   positions as f32, so a glTF round trip is exact only for f32 values; OBJ is
//!   written with full f64 precision.
//! - **Rig files** ([`rig`]: [`write_rig_glb`], [`write_rig_document`],
//!   [`read_rig_glb`]): the face plus the baked rig in `mesh.extras.fatpad`, every
//!   rig array an accessor referenced by index from the extras, the vertex maps as
//!   `_FATPAD_*` vertex attributes, fingerprints that tell a stale rig; the schema
//!   is `docs/rig-format.md`.
//! - **Lossless output** ([`document`]: [`SourceDocument`], [`MeshEdit`]): every file
//!   written from a face (rig, posed face, pose library) is its source document with
//!   one mesh's vertex data, targets and rig replaced or added; materials, textures,
//!   names, other meshes, `asset.copyright` are kept ([`write_posed_glb`],
//!   [`library::write_library_glb`]).
//! - **Pose files and pose libraries** ([`pose`], [`library`]): one pose parser
//!   (serde_json with `float_roundtrip`, so every number reads back to the same
//!   `f64`) for `fatpad pose --pose`, the editor and the libraries of saved
//!   expressions (`docs/library-format.md`), which carry the face's [`RigIdentity`].
//! - **Platforms**: the readers take byte slices and a resolver for external
//!   buffers, so they run in WebAssembly; [`load_mesh`] and [`load_rig`] (files,
//!   native only) resolve external buffers relative to the file's directory.
//! - **Resource policy** ([`policy`]): external buffers only inside the model's
//!   folder, regular files only, size-checked; a decode budget per file
//!   (`max(64 MiB, 64 × input)`, at most 1 GiB without an explicit override);
//!   coordinates within ±1e5 model units ([`fatpad_core::mesh::MAX_COORDINATE`]).

mod accessor;
pub mod document;
mod export;
mod glb;
pub mod identity;
mod import;
pub mod library;
mod meshopt;
mod obj;
pub mod policy;
pub mod pose;
pub mod posed;
pub mod props;
pub mod rig;
mod weights;

use std::ops::Range;
#[cfg(not(target_arch = "wasm32"))]
use std::path::Path;
use std::path::PathBuf;

use fatpad_core::{weld_by_position, DVec3, MeshError, MeshWarning, TriMesh, WeldedMesh};

pub use accessor::{AccessorData, MAX_ZERO_FILLED_ELEMENTS};
pub use document::{DocumentError, MeshEdit, SourceDocument, TargetEdit, Written};
pub use export::{
    assemble_glb, encode_data_uri, write_glb, write_gltf_embedded, write_gltf_external, write_obj,
    ExportError, GlbMesh,
};
pub use glb::percent_decode;
pub use identity::{face_fingerprint, RigIdentity};
pub use import::{no_external, read_gltf, External, GltfAsset, MeshSelector};
pub use library::{
    write_library_glb, LibraryError, LibraryGlb, NamedPose, PoseLibrary, RigMatch, LIBRARY_VERSION,
};
pub use obj::{read_obj, read_obj_polygons, ObjCorner, ObjFace, ObjPolygons};
#[cfg(not(target_arch = "wasm32"))]
pub use policy::FileResolver;
pub use policy::ResourceError;
pub use pose::{parse_pose, pose_from_json, pose_to_json, PoseFileError};
pub use posed::{write_posed_glb, PosedAs};
pub use props::{read_props, PropMesh};
pub use rig::{
    read_rig, read_rig_glb, write_rig_document, write_rig_glb, write_rig_glb_quantised,
    write_rig_gltf_embedded, RigFileError, RiggedFace, BASE_VERTEX_ATTRIBUTE, RIG_SCHEMA,
    RIG_SCHEMA_VERTEX_HANDLES, RIG_UNITS, WELDED_ATTRIBUTE,
};
pub use weights::apply_default_weights;
#[cfg(not(target_arch = "wasm32"))]
pub use weights::load_mesh_weighted;

/// The file format a mesh was read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ text.
    Obj,
    /// glTF 2.0 JSON (`.gltf`), buffers external or in data URIs.
    Gltf,
    /// glTF 2.0 binary (`.glb`).
    Glb,
}

/// A named run of consecutive triangles: an OBJ `g`/`o` group or a glTF primitive.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Group {
    /// The group's name as written in the file (`primitive <i>` for glTF).
    pub name: String,
    /// Its triangles, as a range of [`ImportedMesh::file_triangles`].
    pub triangles: Range<usize>,
}

/// The vertices a renderer draws: one per distinct (position, UV, normal) corner.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderVertices {
    /// For each render vertex, its file vertex (its position is that file vertex's).
    pub file_vertex: Vec<u32>,
    /// Per render vertex normal, if every corner of the file has one.
    pub normals: Option<Vec<DVec3>>,
    /// Per render vertex texture coordinate (glTF convention: v down), if every
    /// corner of the file has one. OBJ `vt` are kept as written (v up).
    pub uvs: Option<Vec<[f64; 2]>>,
    /// Triangles in render vertex indices, parallel to [`ImportedMesh::file_triangles`].
    pub triangles: Vec<[u32; 3]>,
}

/// A mesh read from a file: its own vertex numbering, the render vertices and the
/// welded topological mesh. See the crate documentation for the three numberings.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportedMesh {
    /// Where it came from.
    pub format: MeshFormat,
    /// The glTF mesh's name (OBJ: the first `o` name, if any).
    pub name: Option<String>,
    /// Positions of the file vertices, in the file's units.
    pub file_positions: Vec<DVec3>,
    /// Triangles in file vertex indices, in file order.
    pub file_triangles: Vec<[u32; 3]>,
    /// The vertices a renderer draws.
    pub render: RenderVertices,
    /// Named triangle ranges (OBJ groups, glTF primitives).
    pub groups: Vec<Group>,
    /// The mesh welded by exact position, with the map from file vertices.
    pub welded: WeldedMesh,
    /// For each triangle of `welded.mesh`, its index in `file_triangles` (welding
    /// drops collapsed triangles, so the two lists can differ).
    pub welded_triangle_to_file: Vec<u32>,
    /// What the algorithms tolerate but a user should see.
    pub warnings: Vec<ImportWarning>,
    /// The glTF mesh's `extras`, raw (the rig lives in `extras.fatpad`).
    pub extras: Option<serde_json::Value>,
}

impl ImportedMesh {
    /// The welded topological mesh every algorithm takes.
    pub fn mesh(&self) -> &TriMesh {
        &self.welded.mesh
    }

    /// Positions of the render vertices.
    pub fn render_positions(&self) -> Vec<DVec3> {
        self.render
            .file_vertex
            .iter()
            .map(|&f| self.file_positions.get(f as usize).copied().unwrap_or(DVec3::ZERO))
            .collect()
    }
}

/// Something odd about an imported mesh that does not stop the import.
#[derive(Clone, Debug, PartialEq)]
pub enum ImportWarning {
    /// A finding of [`TriMesh::validate`] on the welded mesh (welded numbering).
    Mesh(MeshWarning),
    /// A file triangle whose corners weld together (two corners share a position):
    /// it is dropped from the welded mesh.
    CollapsedTriangle {
        /// Index in [`ImportedMesh::file_triangles`].
        triangle: usize,
    },
    /// A glTF primitive that is not made of triangles (points, lines) was skipped.
    SkippedPrimitive {
        /// Primitive number within the mesh.
        primitive: usize,
        /// Its mode, as the glTF spec names it (`POINTS`, `LINES`, …).
        mode: &'static str,
    },
    /// An attribute present on only some corners or primitives was dropped.
    DroppedAttribute {
        /// The attribute (`NORMAL`, `TEXCOORD_0`, `vt`, `vn`).
        attribute: &'static str,
        /// Why, naming a primitive or line that lacks it.
        reason: String,
    },
}

impl std::fmt::Display for ImportWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImportWarning::Mesh(w) => write!(f, "{w}"),
            ImportWarning::CollapsedTriangle { triangle } => {
                write!(f, "file triangle {triangle} collapses when welded (two corners coincide)")
            }
            ImportWarning::SkippedPrimitive { primitive, mode } => {
                write!(f, "primitive {primitive} skipped: mode {mode} has no triangles")
            }
            ImportWarning::DroppedAttribute { attribute, reason } => {
                write!(f, "{attribute} dropped: {reason}")
            }
        }
    }
}

/// Why a mesh could not be imported. Each variant names the offending element.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImportError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A file is neither OBJ nor glTF by extension or content.
    #[error("{}: not an OBJ, .gltf or .glb file", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// An OBJ line that cannot be read.
    #[error("line {line}: {message}")]
    ObjSyntax {
        /// 1-based line number (the first line of a `\`-continued line).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An OBJ face refers to a `v`, `vt` or `vn` that does not exist.
    #[error("line {line}: {kind} index {index} is out of range ({count} {kind} in the file)")]
    ObjIndexOutOfRange {
        /// 1-based line number of the face.
        line: usize,
        /// `v`, `vt` or `vn`.
        kind: &'static str,
        /// The index as written (1-based, or negative for relative).
        index: i64,
        /// How many of that kind exist (so far, for a relative index).
        count: usize,
    },
    /// A file vertex has a NaN or infinite coordinate.
    #[error("file vertex {vertex} has a non-finite position ({x}, {y}, {z})")]
    NonFinitePosition {
        /// File vertex number (0-based; OBJ: the `v` line ordinal minus one).
        vertex: usize,
        /// x coordinate.
        x: f64,
        /// y coordinate.
        y: f64,
        /// z coordinate.
        z: f64,
    },
    /// A glTF primitive's index refers past its vertices.
    #[error(
        "primitive {primitive}, triangle {triangle}: vertex index {index} is out of range \
         ({vertex_count} vertices)"
    )]
    IndexOutOfRange {
        /// Primitive number within the mesh.
        primitive: usize,
        /// Triangle number within the primitive.
        triangle: usize,
        /// The offending index.
        index: u32,
        /// The primitive's vertex count.
        vertex_count: usize,
    },
    /// A glTF attribute has a different count than `POSITION`.
    #[error("primitive {primitive}: {attribute} has {count} elements but POSITION has {expected}")]
    AttributeCountMismatch {
        /// Primitive number within the mesh.
        primitive: usize,
        /// The attribute (`NORMAL`, `TEXCOORD_0`).
        attribute: &'static str,
        /// Its count.
        count: usize,
        /// `POSITION`'s count.
        expected: usize,
    },
    /// A `TRIANGLES` primitive whose index (or vertex) count is not a multiple of 3.
    #[error("primitive {primitive}: {count} {what} is not a multiple of 3 (mode TRIANGLES)")]
    IndexCountNotMultipleOf3 {
        /// Primitive number within the mesh.
        primitive: usize,
        /// The count.
        count: usize,
        /// `indices` or `vertices` (non-indexed).
        what: &'static str,
    },
    /// A primitive lacks a required attribute.
    #[error("primitive {primitive} has no {attribute} attribute")]
    MissingAttribute {
        /// Primitive number within the mesh.
        primitive: usize,
        /// The attribute.
        attribute: &'static str,
    },
    /// An accessor cannot be read (bad type, out of its buffer view, bad sparse data).
    #[error("accessor {accessor}: {reason}")]
    InvalidAccessor {
        /// Accessor index.
        accessor: usize,
        /// What is wrong.
        reason: String,
    },
    /// A glb whose header declares more bytes than there are (or no full header).
    #[error("truncated glb: the header declares {declared} bytes but the data has {actual}")]
    TruncatedGlb {
        /// Length in the header (12 when even the header is incomplete).
        declared: u64,
        /// Bytes present.
        actual: usize,
    },
    /// A glb chunk that runs past the end of the file.
    #[error("glb chunk {chunk} at byte {offset} declares {length} bytes but only {available} remain")]
    GlbChunkPastEnd {
        /// Chunk number (0 is the JSON chunk).
        chunk: usize,
        /// Byte offset of the chunk header.
        offset: usize,
        /// Declared chunk length (8, the chunk header's own size, when the header is cut).
        length: u64,
        /// Bytes left after the chunk header.
        available: usize,
    },
    /// A glb container that is not glTF 2.0 binary (bad version, first chunk not JSON).
    #[error("invalid glb: {reason}")]
    InvalidGlb {
        /// What is wrong.
        reason: String,
    },
    /// A buffer whose data could not be found.
    #[error("buffer {buffer}: {}", match uri {
        Some(u) => format!("external file \"{u}\" could not be loaded"),
        None => "no uri and no glb BIN chunk".to_string(),
    })]
    MissingBuffer {
        /// Buffer index.
        buffer: usize,
        /// Its uri (`None`: it should have been the glb BIN chunk).
        uri: Option<String>,
    },
    /// An external buffer the resource policy refuses, or that cannot be read.
    #[error("buffer {buffer}: {source}")]
    Resource {
        /// Buffer index.
        buffer: usize,
        /// Why (the URI is named).
        #[source]
        source: ResourceError,
    },
    /// Decoding would pass the file's decode budget ([`policy`]).
    #[error(
        "{what}: decoding it would pass the decode budget ({used} of {budget} bytes used, {asked} more \
         asked; `--decode-budget` raises it)"
    )]
    OverBudget {
        /// The accessor or primitive that asked.
        what: String,
        /// Bytes already decoded.
        used: u64,
        /// Bytes it asked for.
        asked: u64,
        /// The budget.
        budget: u64,
    },
    /// A buffer shorter than its declared `byteLength`.
    #[error("buffer {buffer} declares {declared} bytes but only {actual} were found")]
    BufferTooShort {
        /// Buffer index.
        buffer: usize,
        /// `byteLength`.
        declared: u64,
        /// Bytes found.
        actual: usize,
    },
    /// A buffer's data URI cannot be decoded.
    #[error("buffer {buffer}: bad data uri: {reason}")]
    InvalidBufferUri {
        /// Buffer index.
        buffer: usize,
        /// What is wrong.
        reason: String,
    },
    /// The glTF JSON does not parse (or is not a glTF document).
    #[error("invalid glTF JSON: {source}")]
    InvalidJson {
        /// The parser's message, with line and column.
        #[source]
        source: serde_json::Error,
    },
    /// An index in the glTF JSON that refers to nothing.
    #[error("{from} refers to {kind} {index}, which does not exist ({count} in the file)")]
    BrokenReference {
        /// The referring element (`accessor 3`, `primitive 0 POSITION`).
        from: String,
        /// The kind referred to (`accessor`, `buffer view`, `buffer`).
        kind: &'static str,
        /// The missing index.
        index: usize,
        /// How many of that kind exist.
        count: usize,
    },
    /// The glTF file has no mesh at all.
    #[error("the glTF file contains no mesh")]
    NoMesh,
    /// No mesh has the requested name.
    #[error("no mesh named \"{name}\" (meshes: {})", available.join(", "))]
    MeshNotFound {
        /// The requested name.
        name: String,
        /// The names present (unnamed meshes as `#<index>`).
        available: Vec<String>,
    },
    /// The requested mesh index is past the end.
    #[error("mesh {index} requested but the file has {count} meshes")]
    MeshIndexOutOfRange {
        /// The requested index.
        index: usize,
        /// Number of meshes.
        count: usize,
    },
    /// A compressed buffer view (`EXT_meshopt_compression`) that is malformed or does not decode.
    #[error("buffer view {view}: EXT_meshopt_compression: {reason}")]
    Compressed {
        /// Buffer view index.
        view: usize,
        /// What is wrong.
        reason: String,
    },
    /// Valid input this crate does not read.
    #[error("unsupported: {what}")]
    Unsupported {
        /// What, and where.
        what: String,
    },
    /// No triangles to import.
    #[error("the mesh has no triangles ({vertices} vertices)")]
    EmptyMesh {
        /// Number of file vertices.
        vertices: usize,
    },
    /// More elements than 32-bit indices can address.
    #[error("too large: {what}")]
    TooLarge {
        /// What overflowed.
        what: String,
    },
    /// The welded mesh failed [`TriMesh::validate`].
    #[error("invalid mesh: {0}")]
    Mesh(#[from] MeshError),
}

/// What the format readers hand to [`finish`]: the file-level mesh before welding.
pub(crate) struct FileMesh {
    pub format: MeshFormat,
    pub name: Option<String>,
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    pub render: RenderVertices,
    pub groups: Vec<Group>,
    pub warnings: Vec<ImportWarning>,
    pub extras: Option<serde_json::Value>,
}

/// Checks the file mesh, welds it and validates the result: the common tail of
/// every reader.
pub(crate) fn finish(file: FileMesh) -> Result<ImportedMesh, ImportError> {
    let FileMesh { format, name, positions, triangles, render, groups, mut warnings, extras } = file;
    if triangles.is_empty() {
        return Err(ImportError::EmptyMesh { vertices: positions.len() });
    }
    if let Some((vertex, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(ImportError::NonFinitePosition { vertex, x: p.x, y: p.y, z: p.z });
    }
    // The documented range, reported in file numbering (validate checks it again, welded).
    let limit = fatpad_core::mesh::MAX_COORDINATE;
    for (vertex, p) in positions.iter().enumerate() {
        if let Some(&value) = p.to_array().iter().find(|c| c.abs() > limit) {
            return Err(ImportError::Mesh(MeshError::CoordinateOutOfRange { vertex, value, limit }));
        }
    }
    let file_mesh = TriMesh::new(positions, triangles);
    // The readers check indices with their own locations; this is the safety net
    // for weld_by_position, which maps out-of-range indices to u32::MAX.
    for (triangle, t) in file_mesh.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= file_mesh.positions.len()) {
            return Err(ImportError::Mesh(MeshError::IndexOutOfRange {
                triangle,
                index,
                vertex_count: file_mesh.positions.len(),
            }));
        }
    }
    let welded = weld_by_position(&file_mesh);
    let mut welded_triangle_to_file = Vec::with_capacity(welded.mesh.triangles.len());
    for (triangle, t) in file_mesh.triangles.iter().enumerate() {
        let w = t.map(|i| welded.original_to_welded[i as usize]);
        if w[0] != w[1] && w[1] != w[2] && w[0] != w[2] {
            welded_triangle_to_file.push(triangle as u32);
        } else {
            warnings.push(ImportWarning::CollapsedTriangle { triangle });
        }
    }
    if welded.mesh.triangles.is_empty() {
        return Err(ImportError::EmptyMesh { vertices: file_mesh.positions.len() });
    }
    warnings.extend(welded.mesh.validate()?.into_iter().map(ImportWarning::Mesh));
    Ok(ImportedMesh {
        format,
        name,
        file_positions: file_mesh.positions,
        file_triangles: file_mesh.triangles,
        render,
        groups,
        welded,
        welded_triangle_to_file,
        warnings,
        extras,
    })
}

/// Reads a mesh file: OBJ, `.gltf` or `.glb`, by extension, else by content
/// (glb magic, a JSON object, else OBJ if the extension is `.obj`). glTF external
/// buffers are resolved under the resource policy ([`FileResolver`]: inside the
/// file's folder, regular files only); the first mesh is read.
#[cfg(not(target_arch = "wasm32"))]
pub fn load_mesh(path: &Path) -> Result<ImportedMesh, ImportError> {
    load_mesh_with(path, MeshSelector::First)
}

/// Reads a model file whole, refusing what is not a regular file (a device, a FIFO)
/// before opening it and anything over [`policy::MAX_EXTERNAL_BYTES`].
#[cfg(not(target_arch = "wasm32"))]
pub fn read_model_file(path: &Path) -> Result<Vec<u8>, ImportError> {
    let io = |source| ImportError::Io { path: path.to_owned(), source };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        let kind = std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file");
        return Err(io(kind));
    }
    if meta.len() > policy::MAX_EXTERNAL_BYTES {
        let e = std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} bytes, more than the {}-byte limit", meta.len(), policy::MAX_EXTERNAL_BYTES),
        );
        return Err(io(e));
    }
    std::fs::read(path).map_err(io)
}

/// Like [`load_mesh`], choosing the glTF mesh (ignored for OBJ).
#[cfg(not(target_arch = "wasm32"))]
pub fn load_mesh_with(path: &Path, mesh: MeshSelector) -> Result<ImportedMesh, ImportError> {
    let bytes = read_model_file(path)?;
    let ext = path.extension().and_then(|e| e.to_str());
    let Some(is_gltf) = is_gltf_file(&bytes, ext) else {
        return Err(ImportError::UnknownFormat { path: path.to_owned() });
    };
    if is_gltf {
        let resolver = FileResolver::new(path.parent().unwrap_or(Path::new("")));
        let resolve = |uri: &str| resolver.load(uri);
        read_gltf(&bytes, &resolve, mesh)
    } else {
        read_obj(&String::from_utf8_lossy(&bytes))
    }
}

/// Reads a rig file (`.glb`, or `.gltf` with data-URI or external buffers, the latter
/// under the resource policy).
#[cfg(not(target_arch = "wasm32"))]
pub fn load_rig(path: &Path) -> Result<(RiggedFace, fatpad_core::rig::Rig), RigFileError> {
    let bytes = read_model_file(path)?;
    let resolver = FileResolver::new(path.parent().unwrap_or(Path::new("")));
    let resolve = |uri: &str| resolver.load(uri);
    read_rig(&bytes, &resolve)
}

/// Whether this build decodes `EXT_meshopt_compression` (the `meshopt` feature).
pub const DECODES_MESHOPT: bool = cfg!(feature = "meshopt");

/// Whether `bytes` (a `.glb` or `.gltf`) requires meshopt compression (`extensionsRequired`
/// names `EXT_meshopt_compression` or `KHR_meshopt_compression`); `false` for anything
/// unreadable. The page's own wasm, built without the `meshopt` feature, hands such a file to
/// the rig worker, which decodes it.
pub fn requires_meshopt(bytes: &[u8]) -> bool {
    let json =
        if bytes.starts_with(glb::MAGIC) { glb::split(bytes).map(|c| c.json).ok() } else { Some(bytes) };
    let Some(json) = json else { return false };
    let end = json.iter().rposition(|&b| b != 0 && !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
    let start = if json.starts_with(b"\xEF\xBB\xBF") { 3 } else { 0 };
    serde_json::from_slice::<serde_json::Value>(json.get(start..end).unwrap_or_default())
        .ok()
        .and_then(|doc| doc.get("extensionsRequired").and_then(serde_json::Value::as_array).cloned())
        .is_some_and(|r| r.iter().any(|e| e.as_str().is_some_and(|e| meshopt::EXTENSIONS.contains(&e))))
}

/// Whether a mesh file is glTF (`Some(true)`) or OBJ (`Some(false)`): by its extension
/// (`gltf`/`glb`, `obj`; any case), else by content (glb magic or a JSON object is glTF);
/// `None` when neither tells.
pub fn is_gltf_file(bytes: &[u8], extension: Option<&str>) -> Option<bool> {
    match extension.map(str::to_ascii_lowercase).as_deref() {
        Some("gltf" | "glb") => Some(true),
        Some("obj") => Some(false),
        _ => {
            let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
            (bytes.starts_with(b"glTF") || first == Some(&b'{')).then_some(true)
        }
    }
}

/// Loads an external glTF buffer: `uri` (percent-encoded, relative) below `base`,
/// under the resource policy ([`FileResolver`]).
#[cfg(not(target_arch = "wasm32"))]
pub fn file_resolver(base: &Path, uri: &str) -> Result<Vec<u8>, ResourceError> {
    FileResolver::new(base).load(uri)
}
