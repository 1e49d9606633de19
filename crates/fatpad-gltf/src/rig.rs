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
use fatpad_core::register::Similarity;
use fatpad_core::rig::{Handle, HandleCoordinates, Jaw, Pad, Rig, RigCage, SkinPoint};
use fatpad_core::{DVec3, TriMesh};
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;
use serde_json::{json, Map, Value};

use crate::accessor::type_name;
use crate::document::{DocumentError, MeshEdit, SourceDocument, Written};
use crate::export::{document_with_targets, Buffers};
use crate::identity::{data_fingerprint, face_fingerprint, rig_data_fingerprint, CageArrays};
use crate::{
    no_external, ExportError, External, GlbMesh, GltfAsset, ImportError, ImportedMesh, MeshSelector,
};

/// The schema version this crate writes (`mesh.extras.fatpad.schema`); it reads
/// this one, schema 2 (every rig array f32 or u32) and schema 1 (per-vertex maps as
/// accessor indices in the extras). Schema 3 stores the attenuation weights and the
/// Green coordinates φ, ψ quantised (normalized u16, [`Quantised`]) and vertex lists
/// as u16 where every index fits. Schema 4 is schema 3 with handles whose skin point
/// may be a point of a triangle (`handles[i].point`); a rig whose handles all sit on
/// vertices is written as schema 3 ([`RIG_SCHEMA_VERTEX_HANDLES`]), byte for byte as before.
pub const RIG_SCHEMA: u32 = 4;

/// The schema written for a rig whose handles all sit on vertices (schema 3, which
/// readers before schema 4 read).
pub const RIG_SCHEMA_VERTEX_HANDLES: u32 = 3;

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
    /// Which way the head faces in its file, when `fatpad rig` stored it
    /// (`mesh.extras.fatpadTransfer.frame`); `None`: the default face's convention, +Y up,
    /// looking along +Z. Read only (the rig writers never write it from here): viewers turn
    /// their camera to it, so a Z-up head is seen from the front.
    pub facing: Option<Facing>,
    /// The similarity from the file's frame to the template's (+Y up, +Z front, metres),
    /// when `fatpad rig` stored it (`mesh.extras.fatpadTransfer.frame.to_template`,
    /// [`stored_to_template`]); `None`: the rig is in the template's frame (`fatpad bake`).
    /// Read only, like [`RiggedFace::facing`]: the plain-GC baseline is built in it.
    pub to_template: Option<Similarity>,
}

/// The similarity from a rig's file frame to the template's frame as `fatpad rig` stores
/// it in the face mesh's extras (`fatpadTransfer.frame.to_template`: `scale`, `rotation`
/// column-major, `translation`); `None` when absent or not a valid similarity.
pub fn stored_to_template(extras: Option<&Value>) -> Option<Similarity> {
    let f = extras?.pointer("/fatpadTransfer/frame/to_template")?;
    let nums = |v: &Value| -> Option<Vec<f64>> { v.as_array()?.iter().map(Value::as_f64).collect() };
    let r = nums(&f["rotation"]).filter(|r| r.len() == 9)?;
    let t = nums(&f["translation"]).filter(|t| t.len() == 3)?;
    let s = Similarity {
        scale: f["scale"].as_f64()?,
        rotation: fatpad_core::transfer::DMat3::from_cols_slice(&r),
        translation: DVec3::new(t[0], t[1], t[2]),
    };
    s.is_valid().then_some(s)
}

/// The up and front directions of a head in its file's frame (unit vectors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Facing {
    /// Where the top of the head points.
    pub up: DVec3,
    /// Where the face looks.
    pub front: DVec3,
}

impl Facing {
    /// The facing stored in a mesh's extras (`fatpadTransfer.frame.up` and `.front`, as
    /// `[x, y, z]`); `None` when absent, not finite, not unit-length or not perpendicular.
    pub fn from_extras(extras: Option<&Value>) -> Option<Self> {
        let frame = extras?.pointer("/fatpadTransfer/frame")?;
        let vector = |key: &str| -> Option<DVec3> {
            let a = frame.get(key)?.as_array()?;
            let c: Vec<f64> = a.iter().map(Value::as_f64).collect::<Option<_>>()?;
            let [x, y, z] = c[..] else { return None };
            let v = DVec3::new(x, y, z);
            (v.is_finite() && (v.length() - 1.0).abs() < 1e-3).then_some(v)
        };
        let (up, front) = (vector("up")?, vector("front")?);
        (up.dot(front).abs() < 1e-3).then_some(Self { up, front })
    }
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
            facing: Facing::from_extras(mesh.extras.as_ref()),
            to_template: stored_to_template(mesh.extras.as_ref()),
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
        for (k, &c) in handle.point.corners.iter().enumerate() {
            in_range(|| at(&format!("point.vertices[{k}]")), c, n, "welded vertices")?;
        }
        if let Some(why) = handle.point.problem(n) {
            return Err(field(at("point"), why));
        }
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
    if let Some(jaw) = &rig.jaw {
        jaw.check(n).map_err(|e| field("jaw", e.to_string()))?;
        if names.contains(fatpad_core::rig::JAW_HANDLE) {
            return Err(field(
                "jaw",
                format!("a handle is named `{}`, the jaw's name", fatpad_core::rig::JAW_HANDLE),
            ));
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
        if !c.moved.is_empty() {
            let why = "a handle that moves several cage vertices (`Rig::with_reach`) is not in this schema";
            return Err(field(format!("{path}.moved"), why));
        }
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
            moved: Vec::new(),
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
    let on_vertices = rig.handles.iter().all(|h| h.point.as_vertex().is_some());
    fatpad.insert("schema".into(), json!(if on_vertices { RIG_SCHEMA_VERTEX_HANDLES } else { RIG_SCHEMA }));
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
                // The skin point's vertex, or its corner of the largest weight (schema 4).
                "vertex": h.point.nearest_vertex(),
                "pad": h.pad,
                "cage": h.cage,
                "cageVertex": h.cage_vertex,
                // f32 like every stored value: the JSON decimal then reads back exactly.
                "skinFactor": f64::from(h.skin_factor as f32),
            });
            if let Some(twin) = h.twin {
                o["twin"] = json!(twin);
            }
            if h.point.as_vertex().is_none() {
                // Welded vertices, like every vertex the rig stores: they survive an
                // editor's renumbering through `_FATPAD_WELDED`. The weights are f64
                // JSON numbers (they read back exactly).
                o["point"] = json!({"vertices": h.point.corners, "weights": h.point.weights});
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
    if let Some(jaw) = &rig.jaw {
        // Pivot and axes as JSON numbers (f64, exact); the weights f32 like every stored value.
        fatpad.insert(
            "jaw".into(),
            json!({
                "pivot": jaw.pivot.to_array(),
                "axes": jaw.axes.map(|a| a.to_array()),
                "chin": jaw.chin,
                "vertices": u32_field(b, "jaw.vertices", &jaw.vertices),
                "weights": f32_field(b, "jaw.weights", &jaw.weights, 1)?,
            }),
        );
    }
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

/// The face alone as a source document (one mesh, one primitive, its targets f32), for
/// [`write_rig_document`] where there is no source file (an OBJ, computed arrays).
pub fn face_document(face: &RiggedFace) -> Result<SourceDocument, RigFileError> {
    face_source_with(face, false)
}

/// [`face_source`], its morph targets quantised where they fit (`quantise_targets`).
fn face_source_with(face: &RiggedFace, quantise_targets: bool) -> Result<SourceDocument, RigFileError> {
    let mesh = GlbMesh {
        positions: face.positions.clone(),
        triangles: face.triangles.clone(),
        normals: face.normals.clone(),
        uvs: face.uvs.clone(),
        name: face.name.clone(),
        extras: None,
        targets: face.targets.clone(),
    };
    let (json, bin) = document_with_targets(&mesh, quantise_targets, |_| Ok::<_, ExportError>(None))?;
    Ok(SourceDocument::from_parts(json, bin))
}

/// A rig file as binary glTF (`.glb`) of the face alone: one mesh with one
/// primitive (`POSITION`, optional `NORMAL`, `TEXCOORD_0`, morph targets, the vertex
/// maps) and the rig in `mesh.extras.fatpad` (see `docs/rig-format.md`). Checks
/// that the face fits the rig and that every index of the rig is in range, so the
/// file reads back. To keep a source file's materials and other content, use
/// [`write_rig_document`].
pub fn write_rig_glb(face: &RiggedFace, rig: &Rig) -> Result<Vec<u8>, RigFileError> {
    Ok(write_rig_document(&face_document(face)?, &MeshEdit::default(), face, rig)?.glb)
}

/// [`write_rig_glb`] with the morph targets quantised: each target whose offsets are
/// all within ±1 unit of the mesh is stored as `KHR_mesh_quantization` normalized i16
/// (sparse where smaller), at most 1/65534 of a unit off (15 µm in metres); the others
/// stay f32. The file then requires `KHR_mesh_quantization` (three.js, Blender and the
/// Khronos validator read it). Positions, normals and the rig are written as by
/// [`write_rig_glb`]: the rest pose is bit for bit the face's.
pub fn write_rig_glb_quantised(face: &RiggedFace, rig: &Rig) -> Result<Vec<u8>, RigFileError> {
    Ok(write_rig_document(&face_source_with(face, true)?, &MeshEdit::default(), face, rig)?.glb)
}

/// The same rig file as [`write_rig_glb`] as `.gltf` JSON with the buffer in a data URI.
pub fn write_rig_gltf_embedded(face: &RiggedFace, rig: &Rig) -> Result<String, RigFileError> {
    let glb = write_rig_glb(face, rig)?;
    Ok(crate::document::glb_to_embedded_gltf(&glb)?)
}

mod read;
pub use read::*;
