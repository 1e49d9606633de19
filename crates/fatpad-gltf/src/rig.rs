//! The rig inside glTF (the schema is documented in `docs/rig-format.md`).
//!
//! A rig file is an ordinary glTF 2.0 asset whose face mesh (its render vertices,
//! optional morph targets) holds the baked [`Rig`] in `mesh.extras.fatpad`: pads,
//! handles, cages and, per handle, the sparse attenuation weights and Green
//! coordinates a pose needs. Small per-item values are JSON; every rig array is a
//! binary accessor referenced by index. The two per-vertex maps (render → welded,
//! render → HM08 base vertex) are vertex attributes (`_FATPAD_WELDED`,
//! `_FATPAD_BASE_VERTEX`), which editors keep; fingerprints in the extras tell a rig
//! whose accessors an editor renumbered ([`RigFileError::Stale`]). Values are
//! computed in f64 and stored as f32, so reading a rig back needs no geodesic or
//! Green-coordinate computation, only [`Cage::new`] (normals and areas) per cage.
//!
//! Writing goes through the lossless document writer ([`crate::document`]): a rig
//! written into a source file keeps its materials, textures, other meshes and names.
//!
//! Reading validates every index and count and returns a [`RigFileError`] naming
//! the field; no input makes it panic. Writing runs the same checks, so a file that
//! [`write_rig_glb`] accepts reads back.

use std::collections::HashSet;

use fatpad_core::green::{Cage, GreenError};
use fatpad_core::rig::{Handle, HandleCoordinates, Pad, Rig, RigCage};
use fatpad_core::{DVec3, TriMesh};
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;
use serde_json::{json, Map, Value};

use crate::accessor::type_name;
use crate::document::{DocumentError, MeshEdit, SourceDocument, Written};
use crate::export::{document_with, Buffers};
use crate::identity::{data_fingerprint, face_fingerprint, rig_data_fingerprint, CageArrays};
use crate::{
    no_external, ExportError, External, GlbMesh, GltfAsset, ImportError, ImportedMesh, MeshSelector,
};

/// The schema version this crate writes (`mesh.extras.fatpad.schema`); it reads
/// this one, schema 2 (every rig array f32 or u32) and schema 1 (per-vertex maps as
/// accessor indices in the extras). Schema 3 stores the attenuation weights and the
/// Green coordinates φ, ψ quantised (normalized u16, [`Quantised`]) and vertex lists
/// as u16 where every index fits.
pub const RIG_SCHEMA: u32 = 3;

/// The vertex attribute of the render → welded map (one f32 per render vertex, an
/// exact integer), schema 2.
pub const WELDED_ATTRIBUTE: &str = "_FATPAD_WELDED";

/// The vertex attribute of the render → HM08 base.obj vertex map (f32, exact integers).
pub const BASE_VERTEX_ATTRIBUTE: &str = "_FATPAD_BASE_VERTEX";

/// Integers up to this are exact in f32 (the vertex-map attributes).
const F32_EXACT: u32 = 1 << 24;

/// The only length unit of rig files (`mesh.extras.fatpad.units`), as `fatpad face` writes it.
pub const RIG_UNITS: &str = "metres";

/// What a rig file holds besides the rig: the face as a renderer draws it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RiggedFace {
    /// Render vertex positions, metres (f32 in the file).
    pub positions: Vec<DVec3>,
    /// Per render vertex normals (`NORMAL`), if any; unit length for the validator.
    pub normals: Option<Vec<DVec3>>,
    /// Per render vertex texture coordinates (`TEXCOORD_0`, glTF convention: v down).
    pub uvs: Option<Vec<[f64; 2]>>,
    /// Triangles in render vertex indices, counter-clockwise front faces.
    pub triangles: Vec<[u32; 3]>,
    /// For each render vertex, its welded (rig) vertex: the index into [`Rig::rest`].
    pub render_to_welded: Vec<u32>,
    /// For each render vertex, its HM08 base.obj vertex (`fatpad face` writes it), if known.
    pub base_vertex: Option<Vec<u32>>,
    /// Morph targets (expressions): a name and a position offset per render vertex each.
    pub targets: Vec<(String, Vec<DVec3>)>,
    /// The mesh's name.
    pub name: Option<String>,
}

impl RiggedFace {
    /// The face of an imported mesh, the rig being baked on `mesh.welded.mesh`
    /// (as `fatpad bake` does): render positions, normals, UVs and triangles, the
    /// render → welded map through the file vertices, and the mesh's name.
    pub fn from_imported(mesh: &ImportedMesh, base_vertex: Option<Vec<u32>>) -> Self {
        let welded = &mesh.welded.original_to_welded;
        Self {
            positions: mesh.render_positions(),
            normals: mesh.render.normals.clone(),
            uvs: mesh.render.uvs.clone(),
            triangles: mesh.render.triangles.clone(),
            render_to_welded: mesh
                .render
                .file_vertex
                .iter()
                .map(|&f| welded.get(f as usize).copied().unwrap_or(u32::MAX))
                .collect(),
            base_vertex,
            targets: Vec::new(),
            name: mesh.name.clone(),
        }
    }

    /// The welded triangles: render triangles mapped through
    /// [`RiggedFace::render_to_welded`], those that collapse dropped (what
    /// [`fatpad_core::weld_by_position`] gives, and so [`Rig::triangles`]).
    pub fn welded_triangles(&self) -> Vec<[u32; 3]> {
        let map = |i: u32| self.render_to_welded.get(i as usize).copied().unwrap_or(u32::MAX);
        self.triangles
            .iter()
            .map(|t| t.map(map))
            .filter(|w| w[0] != w[1] && w[1] != w[2] && w[0] != w[2])
            .collect()
    }
}

/// Why a rig file cannot be written or read. Paths (`handles[3].pad`) are relative
/// to `mesh.extras.fatpad`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigFileError {
    /// A plain glTF (or a face from `fatpad face`): no `mesh.extras.fatpad.schema`.
    #[error("this glTF has no fatpad rig (mesh.extras.fatpad missing)")]
    NoRig,
    /// A rig that no longer fits its file: an editor renumbered or dropped its
    /// accessors or attributes, or moved the face's vertices after rigging.
    #[error("the rig is stale: re-rig with `fatpad rig` (`fatpad bake` for an HM08 face): {reason}")]
    Stale {
        /// What no longer fits.
        reason: String,
    },
    /// A rig of another schema version.
    #[error("rig schema {found} is not supported (this version reads schemas 1 to {expected})")]
    Schema {
        /// `mesh.extras.fatpad.schema` as found.
        found: u64,
        /// [`RIG_SCHEMA`].
        expected: u32,
    },
    /// A field that is missing, of the wrong kind, out of range or inconsistent.
    #[error("rig field {path}: {reason}")]
    Field {
        /// Where, e.g. `handles[3].pad`.
        path: String,
        /// What is wrong, e.g. `40 out of range (30 pads)`.
        reason: String,
    },
    /// An accessor a field refers to is missing, of the wrong type or count, or unreadable.
    #[error("rig field {path}: accessor {accessor}: {reason}")]
    Accessor {
        /// The referring field.
        path: String,
        /// The accessor index.
        accessor: usize,
        /// What is wrong.
        reason: String,
    },
    /// A morph target that cannot be read.
    #[error("morph target {target}: {reason}")]
    Target {
        /// Target number.
        target: usize,
        /// What is wrong.
        reason: String,
    },
    /// A cage that is not a valid Green-coordinate cage (open, inward, degenerate…).
    #[error("cage `{cage}`: {source}")]
    Green {
        /// The cage's name.
        cage: String,
        /// Why.
        source: GreenError,
    },
    /// The glTF itself cannot be read.
    #[error(transparent)]
    Import(#[from] ImportError),
    /// The face cannot be written as glTF.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The source document cannot be rewritten.
    #[error(transparent)]
    Document(#[from] DocumentError),
}

fn field(path: impl Into<String>, reason: impl Into<String>) -> RigFileError {
    RigFileError::Field { path: path.into(), reason: reason.into() }
}

/// `index` is below `count` of `what`, else the typed error `"{index} out of range ({count} {what})"`.
fn in_range(path: impl FnOnce() -> String, index: u32, count: usize, what: &str) -> Result<(), RigFileError> {
    if (index as usize) < count {
        Ok(())
    } else {
        Err(field(path(), format!("{index} out of range ({count} {what})")))
    }
}

// ---------------------------------------------------------------------------
// Checks shared by the writer and the reader.

/// Everything [`Rig::deform`], [`Rig::skin_point`] and [`Rig::solve_handle`] index,
/// in range and consistent; every stored value finite.
fn check_rig(rig: &Rig) -> Result<(), RigFileError> {
    let n = rig.rest.len();
    if let Some(v) = rig.rest.iter().position(|p| !p.is_finite()) {
        return Err(field("rest", format!("welded vertex {v} is not finite")));
    }
    for (t, tri) in rig.triangles.iter().enumerate() {
        for &i in tri {
            in_range(|| format!("triangles[{t}]"), i, n, "welded vertices")?;
        }
    }
    for (c, rc) in rig.cages.iter().enumerate() {
        let vertices = rc.cage.vertex_count();
        if rc.fixed.len() != vertices {
            return Err(field(
                format!("cages[{c}].fixed"),
                format!("{} flags for {vertices} cage vertices", rc.fixed.len()),
            ));
        }
    }
    // Sorted vertex sets: memory proportional to the pads, whatever the vertex count.
    let mut pad_sets: Vec<Vec<u32>> = Vec::with_capacity(rig.pads.len());
    for (p, pad) in rig.pads.iter().enumerate() {
        in_range(|| format!("pads[{p}].cage"), pad.cage, rig.cages.len(), "cages")?;
        for (i, &v) in pad.vertices.iter().enumerate() {
            in_range(|| format!("pads[{p}].vertices[{i}]"), v, n, "welded vertices")?;
        }
        let mut set = pad.vertices.clone();
        set.sort_unstable();
        set.dedup();
        for (i, &(v, m)) in pad.movable.iter().enumerate() {
            if set.binary_search(&v).is_err() {
                return Err(field(
                    format!("pads[{p}].movable.vertices[{i}]"),
                    format!("{v} is not a vertex of the pad"),
                ));
            }
            if !(0.0..=1.0).contains(&m) {
                return Err(field(format!("pads[{p}].movable.m[{i}]"), format!("{m} is not in [0, 1]")));
            }
        }
        pad_sets.push(set);
    }
    let mut pad_names = HashSet::with_capacity(rig.pads.len());
    for (p, pad) in rig.pads.iter().enumerate() {
        if !pad_names.insert(pad.name.as_str()) {
            return Err(field(
                format!("pads[{p}].name"),
                format!("`{}` is used by an earlier pad", pad.name),
            ));
        }
    }
    // (cage, cage vertex) → the handle that moves it: one handle per cage vertex.
    let mut cage_vertices: std::collections::HashMap<(u32, u32), usize> =
        std::collections::HashMap::with_capacity(rig.handles.len());
    let mut names = HashSet::with_capacity(rig.handles.len());
    for (h, handle) in rig.handles.iter().enumerate() {
        let at = |f: &str| format!("handles[{h}].{f}");
        if !names.insert(handle.name.as_str()) {
            return Err(field(at("name"), format!("`{}` is used by an earlier handle", handle.name)));
        }
        in_range(|| at("vertex"), handle.vertex, n, "welded vertices")?;
        if let Some(twin) = handle.twin {
            in_range(|| at("twin"), twin, rig.handles.len(), "handles")?;
            let back = rig.handles[twin as usize].twin;
            if back != Some(h as u32) {
                let back = back.map_or_else(|| "none".to_string(), |b| format!("handle {b}"));
                return Err(field(
                    at("twin"),
                    format!(
                        "`{}` names handle {twin} (`{}`) as its twin, but that one's twin is {back}",
                        handle.name, rig.handles[twin as usize].name
                    ),
                ));
            }
        }
        in_range(|| at("pad"), handle.pad, rig.pads.len(), "pads")?;
        in_range(|| at("cage"), handle.cage, rig.cages.len(), "cages")?;
        let pad_cage = rig.pads[handle.pad as usize].cage;
        if handle.cage != pad_cage {
            return Err(field(at("cage"), format!("{} but its pad is on cage {pad_cage}", handle.cage)));
        }
        let cage = &rig.cages[handle.cage as usize].cage;
        in_range(|| at("cageVertex"), handle.cage_vertex, cage.vertex_count(), "cage vertices")?;
        if let Some(&other) = cage_vertices.get(&(handle.cage, handle.cage_vertex)) {
            return Err(field(
                at("cageVertex"),
                format!(
                    "`{}` moves cage {} vertex {}, which handle {other} (`{}`) already moves",
                    handle.name, handle.cage, handle.cage_vertex, rig.handles[other].name
                ),
            ));
        }
        cage_vertices.insert((handle.cage, handle.cage_vertex), h);
        if !handle.skin_factor.is_finite() {
            return Err(field(at("skinFactor"), "not finite"));
        }
    }
    if rig.coordinates.len() != rig.handles.len() {
        return Err(field(
            "coordinates",
            format!("{} entries for {} handles", rig.coordinates.len(), rig.handles.len()),
        ));
    }
    for (h, c) in rig.coordinates.iter().enumerate() {
        let at = |f: &str| format!("coordinates[{h}].{f}");
        let handle = &rig.handles[h];
        let cage = &rig.cages[handle.cage as usize].cage;
        let k = c.vertices.len();
        for (name, len) in [("weights", c.weights.len()), ("phi", c.phi.len())] {
            if len != k {
                return Err(field(at(name), format!("{len} values for {k} vertices")));
            }
        }
        let psi = k.checked_mul(c.faces.len());
        if psi != Some(c.psi.len()) {
            return Err(field(
                at("psi"),
                format!("{} values for {k} vertices × {} faces", c.psi.len(), c.faces.len()),
            ));
        }
        for (i, &f) in c.faces.iter().enumerate() {
            in_range(|| format!("coordinates[{h}].faces[{i}]"), f, cage.face_count(), "cage faces")?;
        }
        let pad = &pad_sets[handle.pad as usize];
        for (i, &v) in c.vertices.iter().enumerate() {
            if pad.binary_search(&v).is_err() {
                return Err(field(
                    format!("coordinates[{h}].vertices[{i}]"),
                    format!("{v} is not a vertex of pad {}", handle.pad),
                ));
            }
        }
        if let Some((i, w)) = c.weights.iter().enumerate().find(|(_, w)| !(0.0..=1.0).contains(*w)) {
            return Err(field(format!("coordinates[{h}].weights[{i}]"), format!("{w} is not in [0, 1]")));
        }
        for (name, values) in [("phi", &c.phi), ("psi", &c.psi)] {
            if let Some(i) = values.iter().position(|x| !x.is_finite()) {
                return Err(field(format!("coordinates[{h}].{name}[{i}]"), "not finite"));
            }
        }
    }
    Ok(())
}

/// The face fits the rig: every welded vertex has a render vertex at its exact
/// position, and the welded triangles are the rig's.
fn check_face(face: &RiggedFace, rig: &Rig) -> Result<(), RigFileError> {
    let (r, n) = (face.positions.len(), rig.rest.len());
    if face.render_to_welded.len() != r {
        return Err(field(
            "renderToWelded",
            format!("{} entries for {r} render vertices", face.render_to_welded.len()),
        ));
    }
    let mut seen = vec![false; n];
    for (i, &w) in face.render_to_welded.iter().enumerate() {
        in_range(|| format!("renderToWelded[{i}]"), w, n, "welded vertices")?;
        if face.positions[i] != rig.rest[w as usize] {
            return Err(field(
                format!("renderToWelded[{i}]"),
                format!(
                    "render vertex {i} is at {} but welded vertex {w} of the rig is at {}",
                    face.positions[i], rig.rest[w as usize]
                ),
            ));
        }
        seen[w as usize] = true;
    }
    if let Some(w) = seen.iter().position(|s| !s) {
        return Err(field("renderToWelded", format!("no render vertex maps to welded vertex {w}")));
    }
    if let Some(base) = &face.base_vertex {
        if base.len() != r {
            return Err(field(
                BASE_VERTEX_ATTRIBUTE,
                format!("{} entries for {r} render vertices", base.len()),
            ));
        }
        if let Some(i) = base.iter().position(|&b| b > F32_EXACT) {
            return Err(field(format!("{BASE_VERTEX_ATTRIBUTE}[{i}]"), "not exact in f32 (above 2^24)"));
        }
    }
    if n > F32_EXACT as usize {
        return Err(field("weldedVertexCount", format!("{n} is above 2^24 (not exact in f32)")));
    }
    let welded = face.welded_triangles();
    if welded != rig.triangles {
        let t = welded
            .iter()
            .zip(&rig.triangles)
            .position(|(a, b)| a != b)
            .unwrap_or(welded.len().min(rig.triangles.len()));
        return Err(field(
            "triangles",
            format!(
                "the rig's triangles ({}) differ from the face's, mapped through renderToWelded ({}), at triangle {t}",
                rig.triangles.len(),
                welded.len()
            ),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Writing.

/// `values` as f32, or a field error naming the first that overflows f32.
fn f32s(path: &str, values: &[f64]) -> Result<Vec<f32>, RigFileError> {
    let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(v),
        Some(i) => Err(field(format!("{path}[{i}]"), format!("{} is not finite in f32", values[i]))),
    }
}

/// The accessor index of a new index accessor (u16 when every value fits, else u32),
/// or `[]` for an empty list (glTF accessors hold at least one element).
fn u32_field(b: &mut Buffers, path: &str, values: &[u32]) -> Value {
    if values.is_empty() {
        json!([])
    } else if let Ok(small) = values.iter().map(|&v| u16::try_from(v)).collect::<Result<Vec<u16>, _>>() {
        json!(b.u16_scalars(&small, &format!("fatpad.{path}")))
    } else {
        json!(b.u32_scalars(values, &format!("fatpad.{path}")))
    }
}

/// Steps of a quantised array: normalized u16, as glTF reads it (`q / 65535`).
const QUANT_STEPS: f64 = 65535.0;

/// An array stored as `offset + scale · q / 65535` with `q` a normalized u16
/// (schema 3: attenuation weights, φ and ψ). The largest error is `scale / 131070`:
/// for φ and ψ, whose products with a handle's offset are the displacement, that is
/// micrometres under a centimetre drag (docs/rig-format.md gives the measured figure).
/// `offset` and `scale` are f32 values, so their JSON decimals read back exactly, and
/// reader and writer compute the same f64 per value.
#[derive(Clone, Debug, PartialEq)]
pub struct Quantised {
    /// The value of `q = 0`.
    pub offset: f64,
    /// The value of `q = 65535` minus `offset`.
    pub scale: f64,
    /// The stored steps.
    pub q: Vec<u16>,
}

impl Quantised {
    /// Quantises `values` over their own range (`None` if one is not finite).
    pub fn new(values: &[f64]) -> Option<Self> {
        if values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if values.is_empty() {
            return Some(Self { offset: 0.0, scale: 0.0, q: Vec::new() });
        }
        let offset = f64::from(lo as f32);
        let scale = f64::from((hi - offset) as f32).max(0.0);
        (offset.is_finite() && scale.is_finite()).then(|| Self::with_range(values, offset, scale))
    }

    /// Quantises `values` over the fixed range `[offset, offset + scale]` (f32 values).
    pub fn with_range(values: &[f64], offset: f64, scale: f64) -> Self {
        let q = values
            .iter()
            .map(|&v| {
                if scale > 0.0 {
                    ((v - offset) / scale * QUANT_STEPS).round().clamp(0.0, QUANT_STEPS) as u16
                } else {
                    0
                }
            })
            .collect();
        Self { offset, scale, q }
    }

    /// The stored values, as a reader gets them.
    pub fn values(&self) -> Vec<f64> {
        self.q.iter().map(|&q| dequantise(self.offset, self.scale, f64::from(q) / QUANT_STEPS)).collect()
    }
}

/// A quantised value from its normalized step (`q / 65535`, as the accessor reads).
fn dequantise(offset: f64, scale: f64, normalized: f64) -> f64 {
    offset + scale * normalized
}

/// A quantised array's JSON (`{"accessor", "offset", "scale"}`) with its accessor in
/// `b`, or `[]` when empty.
fn quantised_field(b: &mut Buffers, path: &str, q: &Quantised) -> Value {
    if q.q.is_empty() {
        return json!([]);
    }
    json!({
        "accessor": b.u16_normalized(&q.q, &format!("fatpad.{path}")),
        "offset": q.offset,
        "scale": q.scale,
    })
}

/// A handle's coordinates as schema 3 stores them: weights on the fixed range [0, 1],
/// φ and ψ over their own ranges.
struct StoredCoordinates {
    weights: Quantised,
    phi: Quantised,
    psi: Quantised,
}

impl StoredCoordinates {
    fn new(c: &HandleCoordinates, path: &str) -> Result<Self, RigFileError> {
        // Offsets and scales are f32: refuse, naming it, the first value that overflows.
        for (key, values) in [("weights", &c.weights), ("phi", &c.phi), ("psi", &c.psi)] {
            f32s(&format!("{path}.{key}"), values)?;
        }
        let bad = |key: &str| field(format!("{path}.{key}"), "the range of the values overflows f32");
        Ok(Self {
            weights: Quantised::with_range(&c.weights, 0.0, 1.0),
            phi: Quantised::new(&c.phi).ok_or_else(|| bad("phi"))?,
            psi: Quantised::new(&c.psi).ok_or_else(|| bad("psi"))?,
        })
    }

    /// The coordinates a reader gets back.
    fn read_back(&self, c: &HandleCoordinates) -> HandleCoordinates {
        HandleCoordinates {
            vertices: c.vertices.clone(),
            weights: self.weights.values(),
            phi: self.phi.values(),
            faces: c.faces.clone(),
            psi: self.psi.values(),
        }
    }
}

/// The rig as a reader of its file gets it back: weights, φ and ψ quantised
/// ([`Quantised`]); everything else as it is (f32-rounded on reading, like every value).
pub fn stored_rig(rig: &Rig) -> Result<Rig, RigFileError> {
    let mut out = rig.clone();
    for (h, c) in out.coordinates.iter_mut().enumerate() {
        *c = StoredCoordinates::new(c, &format!("coordinates[{h}]"))?.read_back(c);
    }
    Ok(out)
}

/// Like [`u32_field`] for f32 values, `components` (1 or 3) per element.
fn f32_field(b: &mut Buffers, path: &str, values: &[f64], components: usize) -> Result<Value, RigFileError> {
    if values.is_empty() {
        return Ok(json!([]));
    }
    Ok(json!(b.f32_elements(&f32s(path, values)?, components, &format!("fatpad.{path}"))))
}

/// `mesh.extras` of a rig file; the accessors go into `b`.
fn rig_extras(rig: &Rig, b: &mut Buffers) -> Result<Value, RigFileError> {
    let mut fatpad = Map::new();
    fatpad.insert("schema".into(), json!(RIG_SCHEMA));
    fatpad.insert("units".into(), json!(RIG_UNITS));
    fatpad.insert("weldedVertexCount".into(), json!(rig.rest.len()));
    let stored: Vec<StoredCoordinates> = rig
        .coordinates
        .iter()
        .enumerate()
        .map(|(h, c)| StoredCoordinates::new(c, &format!("coordinates[{h}]")))
        .collect::<Result<_, _>>()?;
    let read_back = Rig {
        coordinates: stored.iter().zip(&rig.coordinates).map(|(s, c)| s.read_back(c)).collect(),
        ..rig.clone()
    };
    fatpad.insert(
        "fingerprint".into(),
        json!({
            "face": face_fingerprint(&rig.rest, &rig.triangles),
            "data": rig_data_fingerprint(&read_back),
        }),
    );
    let mut pads = Vec::with_capacity(rig.pads.len());
    for (p, pad) in rig.pads.iter().enumerate() {
        let mut o = json!({
            "name": pad.name,
            "cage": pad.cage,
            "vertices": u32_field(b, &format!("pads[{p}].vertices"), &pad.vertices),
        });
        if !pad.movable.is_empty() {
            let (v, m): (Vec<u32>, Vec<f64>) = pad.movable.iter().copied().unzip();
            o["movable"] = json!({
                "vertices": u32_field(b, &format!("pads[{p}].movable.vertices"), &v),
                "m": f32_field(b, &format!("pads[{p}].movable.m"), &m, 1)?,
            });
        }
        pads.push(o);
    }
    fatpad.insert("pads".into(), json!(pads));
    let handles: Vec<Value> = rig
        .handles
        .iter()
        .map(|h| {
            let mut o = json!({
                "name": h.name,
                "vertex": h.vertex,
                "pad": h.pad,
                "cage": h.cage,
                "cageVertex": h.cage_vertex,
                // f32 like every stored value: the JSON decimal then reads back exactly.
                "skinFactor": f64::from(h.skin_factor as f32),
            });
            if let Some(twin) = h.twin {
                o["twin"] = json!(twin);
            }
            o
        })
        .collect();
    fatpad.insert("handles".into(), json!(handles));
    let mut cages = Vec::with_capacity(rig.cages.len());
    for (c, rc) in rig.cages.iter().enumerate() {
        let vertices: Vec<f64> = rc.cage.vertices().iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        let triangles: Vec<u32> = rc.cage.triangles().iter().flatten().copied().collect();
        let fixed: Vec<u8> = rc.fixed.iter().map(|&f| u8::from(f)).collect();
        cages.push(json!({
            "name": rc.name,
            "vertices": f32_field(b, &format!("cages[{c}].vertices"), &vertices, 3)?,
            "triangles": u32_field(b, &format!("cages[{c}].triangles"), &triangles),
            "fixed": if fixed.is_empty() { json!([]) } else { json!(b.u8_scalars(&fixed, &format!("fatpad.cages[{c}].fixed"))) },
        }));
    }
    fatpad.insert("cages".into(), json!(cages));
    let mut coordinates = Vec::with_capacity(rig.coordinates.len());
    for (h, (c, s)) in rig.coordinates.iter().zip(&stored).enumerate() {
        let at = |f: &str| format!("coordinates[{h}].{f}");
        coordinates.push(json!({
            "vertices": u32_field(b, &at("vertices"), &c.vertices),
            "weights": quantised_field(b, &at("weights"), &s.weights),
            "phi": quantised_field(b, &at("phi"), &s.phi),
            "faces": c.faces,
            "psi": quantised_field(b, &at("psi"), &s.psi),
        }));
    }
    fatpad.insert("coordinates".into(), json!(coordinates));
    Ok(json!({ "fatpad": fatpad }))
}

/// Writes `rig` into mesh `edit.mesh` of `source` (losslessly, see
/// [`crate::document`]): the face's vertex maps as the attributes
/// [`WELDED_ATTRIBUTE`] and [`BASE_VERTEX_ATTRIBUTE`], the rig in `extras.fatpad`,
/// and whatever else `edit` asks (new positions, targets, clips, names). `face` is
/// the mesh's render vertices as the importer reads them (its positions, triangles
/// and render → welded map are checked against the rig); its `uvs`, `normals` and
/// `targets` are not written (the source's are kept unless `edit` replaces them).
pub fn write_rig_document(
    source: &SourceDocument,
    edit: &MeshEdit,
    face: &RiggedFace,
    rig: &Rig,
) -> Result<Written, RigFileError> {
    check_face(face, rig)?;
    check_rig(rig)?;
    let mut edit = edit.clone();
    let as_f32 = |v: &[u32]| v.iter().map(|&i| i as f32).collect::<Vec<f32>>();
    edit.scalar_attributes.retain(|(n, _)| n != WELDED_ATTRIBUTE && n != BASE_VERTEX_ATTRIBUTE);
    edit.scalar_attributes.push((WELDED_ATTRIBUTE.into(), as_f32(&face.render_to_welded)));
    match &face.base_vertex {
        Some(base) => edit.scalar_attributes.push((BASE_VERTEX_ATTRIBUTE.into(), as_f32(base))),
        None => edit.remove_attributes.push(BASE_VERTEX_ATTRIBUTE.into()),
    }
    // A face's own keys (`source`) survive; the rig's are written anew.
    let kept: Map<String, Value> = source
        .json()
        .pointer(&format!("/meshes/{}/extras/fatpad", edit.mesh))
        .and_then(Value::as_object)
        .map(|f| {
            f.iter().filter(|(k, _)| k.as_str() == "source").map(|(k, v)| (k.clone(), v.clone())).collect()
        })
        .unwrap_or_default();
    source.write_glb_with(&edit, |b| {
        let mut extras = rig_extras(rig, b)?;
        if let Some(Value::Object(f)) = extras.get_mut("fatpad") {
            for (k, v) in kept {
                f.entry(k).or_insert(v);
            }
        }
        Ok::<_, RigFileError>(extras.get("fatpad").cloned())
    })
}

/// The face alone as a source document (one mesh, one primitive).
fn face_source(face: &RiggedFace) -> Result<SourceDocument, RigFileError> {
    let mesh = GlbMesh {
        positions: face.positions.clone(),
        triangles: face.triangles.clone(),
        normals: face.normals.clone(),
        uvs: face.uvs.clone(),
        name: face.name.clone(),
        extras: None,
        targets: face.targets.clone(),
    };
    let (json, bin) = document_with(&mesh, |_| Ok::<_, ExportError>(None))?;
    Ok(SourceDocument::from_parts(json, bin))
}

/// A rig file as binary glTF (`.glb`) of the face alone: one mesh with one
/// primitive (`POSITION`, optional `NORMAL`, `TEXCOORD_0`, morph targets, the vertex
/// maps) and the rig in `mesh.extras.fatpad` (see `docs/rig-format.md`). Checks
/// that the face fits the rig and that every index of the rig is in range, so the
/// file reads back. To keep a source file's materials and other content, use
/// [`write_rig_document`].
pub fn write_rig_glb(face: &RiggedFace, rig: &Rig) -> Result<Vec<u8>, RigFileError> {
    Ok(write_rig_document(&face_source(face)?, &MeshEdit::default(), face, rig)?.glb)
}

/// The same rig file as [`write_rig_glb`] as `.gltf` JSON with the buffer in a data URI.
pub fn write_rig_gltf_embedded(face: &RiggedFace, rig: &Rig) -> Result<String, RigFileError> {
    let glb = write_rig_glb(face, rig)?;
    Ok(crate::document::glb_to_embedded_gltf(&glb)?)
}

// ---------------------------------------------------------------------------
// Reading.

/// What an accessor referenced from the rig must hold.
#[derive(Clone, Copy)]
enum Kind {
    /// `SCALAR` of unsigned integers (u8, u16 or u32), not normalized.
    Indices,
    /// `SCALAR` float.
    Scalars,
    /// `VEC3` float.
    Vec3s,
    /// `SCALAR` normalized u16 (the steps of a [`Quantised`] array).
    Steps,
}

struct Reader<'b, 'a> {
    asset: &'b GltfAsset<'a>,
}

fn get<'v>(object: &'v Value, key: &str, path: &str) -> Result<&'v Value, RigFileError> {
    object.get(key).ok_or_else(|| field(join(path, key), "missing"))
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn as_u32(value: &Value, path: &str) -> Result<u32, RigFileError> {
    value
        .as_u64()
        .and_then(|v| u32::try_from(v).ok())
        .ok_or_else(|| field(path, format!("{value} is not an integer in 0..2^32")))
}

fn as_str<'v>(value: &'v Value, path: &str) -> Result<&'v str, RigFileError> {
    value.as_str().ok_or_else(|| field(path, "not a string"))
}

fn as_array<'v>(value: &'v Value, path: &str) -> Result<&'v [Value], RigFileError> {
    value.as_array().map(Vec::as_slice).ok_or_else(|| field(path, "not an array"))
}

impl Reader<'_, '_> {
    /// The values of the accessor `value` refers to (`[]`: none), checked against
    /// `kind` and, if given, its element count.
    fn accessor(
        &self,
        value: &Value,
        path: &str,
        kind: Kind,
        count: Option<usize>,
    ) -> Result<Vec<f64>, RigFileError> {
        if value.as_array().is_some_and(Vec::is_empty) {
            return match count {
                Some(c) if c > 0 => Err(field(path, format!("empty, but {c} elements are needed"))),
                _ => Ok(Vec::new()),
            };
        }
        let index = value
            .as_u64()
            .and_then(|v| usize::try_from(v).ok())
            .ok_or_else(|| field(path, format!("{value} is not an accessor index (or [] when empty)")))?;
        let err = |reason: String| RigFileError::Accessor { path: path.to_string(), accessor: index, reason };
        if let Some((ty, ct, normalized)) = self.asset.accessor_type(index) {
            let ok = match kind {
                Kind::Indices => {
                    ty == Type::Scalar
                        && matches!(ct, ComponentType::U8 | ComponentType::U16 | ComponentType::U32)
                        && !normalized
                }
                Kind::Scalars => ty == Type::Scalar && ct == ComponentType::F32,
                Kind::Vec3s => ty == Type::Vec3 && ct == ComponentType::F32,
                Kind::Steps => ty == Type::Scalar && ct == ComponentType::U16 && normalized,
            };
            if !ok {
                let want = match kind {
                    Kind::Indices => "SCALAR unsigned integers",
                    Kind::Scalars => "SCALAR FLOAT",
                    Kind::Vec3s => "VEC3 FLOAT",
                    Kind::Steps => "SCALAR UNSIGNED_SHORT normalized",
                };
                let norm = if normalized { " normalized" } else { "" };
                return Err(err(format!("must be {want}, not {} {ct:?}{norm}", type_name(ty))));
            }
        }
        let data = self.asset.read_accessor_from(index, path).map_err(|e| match e {
            ImportError::InvalidAccessor { reason, .. } => err(reason),
            other => err(other.to_string()),
        })?;
        if let Some(c) = count.filter(|&c| c != data.count) {
            return Err(err(format!("{} elements, {c} expected", data.count)));
        }
        if let Some(i) = data.values.iter().position(|v| !v.is_finite()) {
            return Err(err(format!("value {i} is not finite")));
        }
        Ok(data.values)
    }

    /// A scalar array: an f32 accessor (schemas 1, 2), or (schema 3) a quantised one,
    /// `{"accessor": normalized u16, "offset": f32, "scale": f32}` ([`Quantised`]).
    fn scalars(&self, value: &Value, path: &str, count: Option<usize>) -> Result<Vec<f64>, RigFileError> {
        let Some(object) = value.as_object() else {
            return self.accessor(value, path, Kind::Scalars, count);
        };
        let number = |key: &str| -> Result<f64, RigFileError> {
            let v = object.get(key).ok_or_else(|| field(join(path, key), "missing"))?;
            v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| field(join(path, key), "not a finite number"))
        };
        let (offset, scale) = (number("offset")?, number("scale")?);
        let accessor = object.get("accessor").ok_or_else(|| field(join(path, "accessor"), "missing"))?;
        let steps = self.accessor(accessor, path, Kind::Steps, count)?;
        Ok(steps.into_iter().map(|s| dequantise(offset, scale, s)).collect())
    }

    /// Unsigned integers (exact in f64).
    fn indices(&self, value: &Value, path: &str, count: Option<usize>) -> Result<Vec<u32>, RigFileError> {
        Ok(self.accessor(value, path, Kind::Indices, count)?.into_iter().map(|v| v as u32).collect())
    }
}

/// The values of vertex attribute `name` (an application attribute, `_NAME`) of
/// mesh `mesh`'s triangle primitives, concatenated in the importer's order, as exact
/// non-negative integers; `None` if no primitive has it.
fn index_attribute(
    asset: &GltfAsset<'_>,
    mesh: usize,
    name: &str,
    count: usize,
) -> Result<Option<Vec<u32>>, RigFileError> {
    let Some(m) = asset.root().meshes.get(mesh) else { return Ok(None) };
    let semantic = Checked::Valid(Semantic::Extras(name.trim_start_matches('_').to_string()));
    let kept: Vec<_> = m
        .primitives
        .iter()
        .filter(|p| {
            matches!(p.mode, Checked::Valid(Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan))
        })
        .collect();
    if kept.iter().all(|p| !p.attributes.contains_key(&semantic)) {
        return Ok(None);
    }
    let mut out = Vec::with_capacity(count);
    for (p, prim) in kept.iter().enumerate() {
        let Some(index) = prim.attributes.get(&semantic) else {
            return Err(field(name, format!("triangle primitive {p} lacks it")));
        };
        let index = index.value();
        let err = |reason: String| RigFileError::Accessor { path: name.to_string(), accessor: index, reason };
        let data = asset.read_accessor_from(index, name).map_err(|e| err(e.to_string()))?;
        if data.components != 1 {
            return Err(err(format!("{} components per vertex, expected 1", data.components)));
        }
        for (i, &v) in data.values.iter().enumerate() {
            if !(v >= 0.0 && v.fract() == 0.0 && v <= f64::from(F32_EXACT)) {
                return Err(err(format!("value {i} ({v}) is not a vertex index")));
            }
            out.push(v as u32);
        }
    }
    if out.len() != count {
        return Err(field(name, format!("{} values for {count} render vertices", out.len())));
    }
    Ok(Some(out))
}

/// The HM08 base-vertex map of a face or rig file's mesh `mesh`: the attribute
/// [`BASE_VERTEX_ATTRIBUTE`] (schema 2, and what survives an editor), else the
/// accessor `extras.fatpad.baseVertexAccessor` (`fatpad face`, schema 1 rigs);
/// `None` if it has neither. One value per render vertex.
pub fn read_base_vertex_map(
    asset: &GltfAsset<'_>,
    mesh: &ImportedMesh,
    index: usize,
) -> Result<Option<Vec<u32>>, RigFileError> {
    let count = mesh.render.file_vertex.len();
    if let Some(map) = index_attribute(asset, index, BASE_VERTEX_ATTRIBUTE, count)? {
        return Ok(Some(map));
    }
    match mesh.extras.as_ref().and_then(|e| e.pointer("/fatpad/baseVertexAccessor")) {
        Some(v) => Ok(Some(Reader { asset }.indices(v, "baseVertexAccessor", Some(count))?)),
        None => Ok(None),
    }
}

/// Reads a rig file: `.glb` or `.gltf`, its buffers in the glb BIN chunk, data URIs
/// or external files that `external` loads by URI. The rig is in the first mesh
/// with `extras.fatpad.schema` (else the first mesh). Every index and count is
/// checked; only the cages' normals and areas are computed. A schema 2 rig whose
/// accessors or vertex maps an editor changed is [`RigFileError::Stale`], and so is
/// a file that kept fatpad's vertex attributes but lost the rig (its extras).
pub fn read_rig(bytes: &[u8], external: &External<'_>) -> Result<(RiggedFace, Rig), RigFileError> {
    let asset = GltfAsset::parse(bytes, external)?;
    let meshes = &asset.root().meshes;
    let index = meshes
        .iter()
        .position(|m| {
            m.extras.as_ref().is_some_and(|e| {
                serde_json::from_str::<Value>(e.get()).is_ok_and(|v| v.pointer("/fatpad/schema").is_some())
            })
        })
        .unwrap_or(0);
    let mesh = asset.import_mesh(&MeshSelector::Index(index))?;
    let count = mesh.render.file_vertex.len();
    let schema = mesh.extras.as_ref().and_then(|e| e.get("fatpad")).and_then(|f| f.get("schema"));
    let Some(schema) = schema else {
        // `fatpad face` writes extras.fatpad without a schema: a face, not yet a rig.
        // The vertex maps without the rig: an editor dropped the extras.
        if index_attribute(&asset, index, WELDED_ATTRIBUTE, count).ok().flatten().is_some() {
            return Err(RigFileError::Stale {
                reason: format!("the file keeps fatpad's vertex attribute {WELDED_ATTRIBUTE} but not the rig in mesh.extras.fatpad (an editor dropped the extras)"),
            });
        }
        return Err(RigFileError::NoRig);
    };
    let found =
        schema.as_u64().ok_or_else(|| field("schema", format!("{schema} is not a version number")))?;
    if found == 0 || found > u64::from(RIG_SCHEMA) {
        return Err(RigFileError::Schema { found, expected: RIG_SCHEMA });
    }
    let fatpad = mesh.extras.as_ref().and_then(|e| e.get("fatpad")).cloned().ok_or(RigFileError::NoRig)?;
    // Schema 2: an accessor that no longer holds what the extras expect means an
    // editor renumbered them.
    // A refusal of the resource policy (the decode budget) is the file's own fault, not
    // an editor's renumbering: it stays what it is.
    let stale = |e: RigFileError| match e {
        RigFileError::Accessor { ref reason, .. } if found >= 2 && !reason.contains("decode budget") => {
            RigFileError::Stale {
                reason: format!("{e}; an editor renumbered or dropped the rig's accessors"),
            }
        }
        other => other,
    };
    read_rig_mesh(&asset, index, mesh, found, fatpad).map_err(stale)
}

fn read_rig_mesh(
    asset: &GltfAsset<'_>,
    index: usize,
    mesh: ImportedMesh,
    schema: u64,
    fatpad: Value,
) -> Result<(RiggedFace, Rig), RigFileError> {
    let fatpad = &fatpad;
    let units = as_str(get(fatpad, "units", "")?, "units")?;
    if units != RIG_UNITS {
        return Err(field("units", format!("\"{units}\", expected \"{RIG_UNITS}\"")));
    }
    let r = Reader { asset };
    let positions = mesh.render_positions();
    let count = positions.len();

    // Welded vertices: each at the position of its render vertices, which agree.
    let n = as_u32(get(fatpad, "weldedVertexCount", "")?, "weldedVertexCount")? as usize;
    if n == 0 || n > count {
        return Err(field("weldedVertexCount", format!("{n}, but there are {count} render vertices")));
    }
    let (render_to_welded, base_vertex) = if schema == 1 {
        let map = r.indices(get(fatpad, "renderToWelded", "")?, "renderToWelded", Some(count))?;
        let base = match fatpad.get("baseVertexAccessor") {
            Some(v) => Some(r.indices(v, "baseVertexAccessor", Some(count))?),
            None => None,
        };
        (map, base)
    } else {
        let map =
            index_attribute(asset, index, WELDED_ATTRIBUTE, count)?.ok_or_else(|| RigFileError::Stale {
                reason: format!("the vertex attribute {WELDED_ATTRIBUTE} is missing (an editor dropped it)"),
            })?;
        (map, index_attribute(asset, index, BASE_VERTEX_ATTRIBUTE, count)?)
    };
    let path = if schema == 1 { "renderToWelded" } else { WELDED_ATTRIBUTE };
    let mut rest: Vec<Option<DVec3>> = vec![None; n];
    for (i, &w) in render_to_welded.iter().enumerate() {
        in_range(|| format!("{path}[{i}]"), w, n, "welded vertices")?;
        match rest[w as usize] {
            None => rest[w as usize] = Some(positions[i]),
            Some(p) if p == positions[i] => {}
            Some(p) => {
                return Err(field(
                    format!("{path}[{i}]"),
                    format!(
                        "render vertex {i} at {} and an earlier one at {p} map to welded vertex {w}",
                        positions[i]
                    ),
                ))
            }
        }
    }
    let rest = rest
        .into_iter()
        .enumerate()
        .map(|(w, p)| p.ok_or_else(|| field(path, format!("no render vertex maps to welded vertex {w}"))))
        .collect::<Result<Vec<_>, _>>()?;

    let mut pads = Vec::new();
    for (p, v) in as_array(get(fatpad, "pads", "")?, "pads")?.iter().enumerate() {
        let at = format!("pads[{p}]");
        let mut movable = Vec::new();
        if let Some(m) = v.get("movable") {
            let at = join(&at, "movable");
            let vertices = r.indices(get(m, "vertices", &at)?, &join(&at, "vertices"), None)?;
            let values =
                r.accessor(get(m, "m", &at)?, &join(&at, "m"), Kind::Scalars, Some(vertices.len()))?;
            movable = vertices.into_iter().zip(values).collect();
        }
        pads.push(Pad {
            name: as_str(get(v, "name", &at)?, &join(&at, "name"))?.to_string(),
            cage: as_u32(get(v, "cage", &at)?, &join(&at, "cage"))?,
            vertices: r.indices(get(v, "vertices", &at)?, &join(&at, "vertices"), None)?,
            movable,
        });
    }

    let mut handles = Vec::new();
    for (h, v) in as_array(get(fatpad, "handles", "")?, "handles")?.iter().enumerate() {
        let at = format!("handles[{h}]");
        let u = |key: &str| as_u32(get(v, key, &at)?, &join(&at, key));
        let twin = match v.get("twin") {
            None | Some(Value::Null) => None,
            Some(t) => Some(as_u32(t, &join(&at, "twin"))?),
        };
        let skin = get(v, "skinFactor", &at)?;
        let skin_factor = skin.as_f64().ok_or_else(|| field(join(&at, "skinFactor"), "not a number"))?;
        handles.push(Handle {
            name: as_str(get(v, "name", &at)?, &join(&at, "name"))?.to_string(),
            vertex: u("vertex")?,
            twin,
            pad: u("pad")?,
            cage: u("cage")?,
            cage_vertex: u("cageVertex")?,
            skin_factor: f64::from(skin_factor as f32),
        });
    }

    let mut raw_cages = Vec::new();
    for (c, v) in as_array(get(fatpad, "cages", "")?, "cages")?.iter().enumerate() {
        let at = format!("cages[{c}]");
        let name = as_str(get(v, "name", &at)?, &join(&at, "name"))?.to_string();
        let vertices = r.accessor(get(v, "vertices", &at)?, &join(&at, "vertices"), Kind::Vec3s, None)?;
        let vertices: Vec<DVec3> = vertices.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])).collect();
        let corners = r.indices(get(v, "triangles", &at)?, &join(&at, "triangles"), None)?;
        if corners.len() % 3 != 0 {
            return Err(field(
                join(&at, "triangles"),
                format!("{} indices is not a multiple of 3", corners.len()),
            ));
        }
        let triangles: Vec<[u32; 3]> = corners.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let fixed = r.indices(get(v, "fixed", &at)?, &join(&at, "fixed"), Some(vertices.len()))?;
        let fixed = fixed
            .iter()
            .enumerate()
            .map(|(i, &f)| match f {
                0 => Ok(false),
                1 => Ok(true),
                _ => Err(field(format!("{at}.fixed[{i}]"), format!("{f} is not 0 or 1"))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        raw_cages.push((name, vertices, triangles, fixed));
    }

    let mut coordinates = Vec::new();
    for (h, v) in as_array(get(fatpad, "coordinates", "")?, "coordinates")?.iter().enumerate() {
        let at = format!("coordinates[{h}]");
        let key = |k: &str| join(&at, k);
        let vertices = r.indices(get(v, "vertices", &at)?, &key("vertices"), None)?;
        let k = vertices.len();
        let faces = as_array(get(v, "faces", &at)?, &key("faces"))?
            .iter()
            .enumerate()
            .map(|(i, f)| as_u32(f, &format!("{at}.faces[{i}]")))
            .collect::<Result<Vec<_>, _>>()?;
        let psi_count = k.checked_mul(faces.len()).ok_or_else(|| field(key("psi"), "too many values"))?;
        coordinates.push(HandleCoordinates {
            weights: r.scalars(get(v, "weights", &at)?, &key("weights"), Some(k))?,
            phi: r.scalars(get(v, "phi", &at)?, &key("phi"), Some(k))?,
            psi: r.scalars(get(v, "psi", &at)?, &key("psi"), Some(psi_count))?,
            vertices,
            faces,
        });
    }

    let face = RiggedFace {
        targets: read_targets(asset, index, mesh.extras.as_ref(), count)?,
        positions,
        normals: mesh.render.normals,
        uvs: mesh.render.uvs,
        triangles: mesh.render.triangles,
        render_to_welded,
        base_vertex,
        name: mesh.name,
    };
    let triangles = face.welded_triangles();
    // The fingerprints, before anything is built from the arrays: a renumbered
    // accessor is reported as such, not as the odd cage it happens to make.
    if let Some(fp) = fatpad.get("fingerprint") {
        let stored = |key: &str| fp.get(key).and_then(Value::as_str);
        if stored("face").is_some_and(|f| f != face_fingerprint(&rest, &triangles)) {
            return Err(RigFileError::Stale {
                reason: "the face's vertices or triangles changed after rigging".into(),
            });
        }
        let arrays: Vec<CageArrays<'_>> = raw_cages
            .iter()
            .map(|(_, vertices, triangles, fixed)| CageArrays { vertices, triangles, fixed })
            .collect();
        if stored("data").is_some_and(|f| f != data_fingerprint(&pads, &arrays, &coordinates)) {
            return Err(RigFileError::Stale {
                reason: "the rig's accessors no longer hold the arrays written for it (an editor renumbered or changed them)".into(),
            });
        }
    }
    let mut cages = Vec::with_capacity(raw_cages.len());
    for (name, vertices, triangles, fixed) in raw_cages {
        let cage = Cage::new(TriMesh::new(vertices, triangles))
            .map_err(|source| RigFileError::Green { cage: name.clone(), source })?;
        cages.push(RigCage { name, cage, fixed });
    }
    let rig = Rig { triangles, rest, pads, handles, cages, coordinates };
    check_rig(&rig)?;
    Ok((face, rig))
}

/// [`read_rig`] for a self-contained file (`.glb`, or `.gltf` with data URIs).
pub fn read_rig_glb(bytes: &[u8]) -> Result<(RiggedFace, Rig), RigFileError> {
    read_rig(bytes, &no_external)
}

/// Mesh `mesh`'s morph targets, concatenated over its triangle primitives in
/// the importer's order; names from `mesh.extras.targetNames` (else `target <i>`).
/// A target without `POSITION` offsets nothing.
pub fn read_targets(
    asset: &GltfAsset<'_>,
    mesh: usize,
    extras: Option<&Value>,
    count: usize,
) -> Result<Vec<(String, Vec<DVec3>)>, RigFileError> {
    let Some(mesh) = asset.root().meshes.get(mesh) else { return Ok(Vec::new()) };
    let kept: Vec<_> = mesh
        .primitives
        .iter()
        .filter(|p| {
            matches!(p.mode, Checked::Valid(Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan))
        })
        .collect();
    let per_primitive: Vec<usize> = kept.iter().map(|p| p.targets.as_ref().map_or(0, Vec::len)).collect();
    let Some(&targets) = per_primitive.first() else { return Ok(Vec::new()) };
    if let Some(i) = per_primitive.iter().position(|&t| t != targets) {
        return Err(RigFileError::Target {
            target: 0,
            reason: format!(
                "triangle primitive {i} has {} targets, the first has {targets}",
                per_primitive[i]
            ),
        });
    }
    let names = extras.and_then(|e| e.get("targetNames")).and_then(Value::as_array);
    let mut out = Vec::with_capacity(targets.min(1024));
    for t in 0..targets {
        let err = |reason: String| RigFileError::Target { target: t, reason };
        // Targets sharing one accessor decode it once but each assembles its offsets.
        asset.charge(count as u64 * 24, || format!("morph target {t}: {count} offsets"))?;
        let mut deltas = Vec::with_capacity(count);
        for prim in &kept {
            let vertices = prim
                .attributes
                .get(&Checked::Valid(gltf::json::mesh::Semantic::Positions))
                .and_then(|a| asset.root().accessors.get(a.value()))
                .map_or(0, |a| a.count.0 as usize);
            let target = prim.targets.as_ref().and_then(|ts| ts.get(t));
            match target.and_then(|target| target.positions) {
                None => deltas.extend(std::iter::repeat_n(DVec3::ZERO, vertices.min(count))),
                Some(index) => {
                    let index = index.value();
                    match asset.accessor_type(index) {
                        Some((Type::Vec3, ComponentType::F32, _)) | None => {}
                        Some((ty, ct, _)) => {
                            return Err(err(format!(
                                "POSITION accessor {index} is {} {ct:?}, not VEC3 FLOAT",
                                type_name(ty)
                            )))
                        }
                    }
                    let data = asset
                        .read_accessor_from(index, &format!("morph target {t} POSITION"))
                        .map_err(|e| err(e.to_string()))?;
                    if data.count != vertices {
                        return Err(err(format!("{} offsets for {vertices} vertices", data.count)));
                    }
                    deltas.extend(data.values.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])));
                }
            }
            if deltas.len() > count {
                break;
            }
        }
        if deltas.len() != count {
            return Err(err(format!("{} offsets for {count} render vertices", deltas.len())));
        }
        if deltas.iter().any(|d| !d.is_finite()) {
            return Err(err("an offset is not finite".into()));
        }
        let name = names
            .and_then(|n| n.get(t))
            .and_then(Value::as_str)
            .map_or_else(|| format!("target {t}"), str::to_string);
        out.push((name, deltas));
    }
    Ok(out)
}
