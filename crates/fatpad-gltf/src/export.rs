//! Writers: OBJ text, and a minimal valid glTF 2.0 asset (one mesh, one
//! primitive, one node, one scene) as `.glb` or `.gltf`.

use std::fmt::Write as _;

use fatpad_core::{DVec3, TriMesh};
use serde_json::{json, Value};

use crate::glb;

/// Why a mesh could not be written.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// No vertices or no triangles (glTF accessors need at least one element).
    #[error("cannot write an empty mesh ({vertices} vertices, {triangles} triangles)")]
    Empty {
        /// Number of vertices.
        vertices: usize,
        /// Number of triangles.
        triangles: usize,
    },
    /// An attribute array whose length differs from the positions'.
    #[error("{attribute} has {count} entries but there are {expected} positions")]
    AttributeCount {
        /// `normals`, `uvs` or `morph target`.
        attribute: &'static str,
        /// Its length.
        count: usize,
        /// Number of positions.
        expected: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {index} ({vertex_count} vertices)")]
    IndexOutOfRange {
        /// Triangle number.
        triangle: usize,
        /// The offending index.
        index: u32,
        /// Number of vertices.
        vertex_count: usize,
    },
    /// A value that is NaN, infinite, or overflows f32.
    #[error("{attribute} {vertex} is not finite in f32")]
    NonFinite {
        /// `position`, `normal`, `uv` or `morph target`.
        attribute: &'static str,
        /// Vertex number.
        vertex: usize,
    },
    /// More than a glb's 32-bit length field can hold.
    #[error("the glb would exceed 4 GiB")]
    TooLarge,
    /// Morph target names go in `mesh.extras.targetNames`, but the extras are not a JSON object.
    #[error("mesh extras must be a JSON object to hold targetNames")]
    ExtrasNotAnObject,
}

/// One mesh to write as glTF: one primitive, u32 indices, optional normals and UVs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GlbMesh {
    /// Vertex positions (written as f32).
    pub positions: Vec<DVec3>,
    /// Triangles, counter-clockwise front faces.
    pub triangles: Vec<[u32; 3]>,
    /// Per vertex normals (`NORMAL`), if any.
    pub normals: Option<Vec<DVec3>>,
    /// Per vertex texture coordinates (`TEXCOORD_0`), if any.
    pub uvs: Option<Vec<[f64; 2]>>,
    /// The mesh's name.
    pub name: Option<String>,
    /// The mesh's `extras` (the rig goes in `extras.fatpad`).
    pub extras: Option<Value>,
    /// Morph targets: a name and a position offset per vertex each. Written as
    /// primitive `targets` (`POSITION` with min/max), `mesh.weights` all zero and
    /// the names in `mesh.extras.targetNames` (the Blender / three.js convention).
    pub targets: Vec<(String, Vec<DVec3>)>,
}

impl GlbMesh {
    /// A triangle mesh with its area-weighted vertex normals, nothing else.
    pub fn with_normals(mesh: &TriMesh) -> Self {
        Self {
            positions: mesh.positions.clone(),
            triangles: mesh.triangles.clone(),
            normals: Some(mesh.vertex_normals()),
            ..Default::default()
        }
    }
}

/// OBJ text: `v` lines with full f64 precision (Rust's shortest round-trip
/// `Display`), then 1-based `f` lines. Reading it back gives the same numbers.
pub fn write_obj(positions: &[DVec3], triangles: &[[u32; 3]]) -> String {
    let mut out = String::with_capacity(positions.len() * 40 + triangles.len() * 24);
    out.push_str("# fatpad\n");
    for p in positions {
        let _ = writeln!(out, "v {} {} {}", p.x, p.y, p.z);
    }
    for t in triangles {
        let _ = writeln!(out, "f {} {} {}", u64::from(t[0]) + 1, u64::from(t[1]) + 1, u64::from(t[2]) + 1);
    }
    out
}

/// `data:application/octet-stream;base64,…` for embedding a buffer in glTF JSON.
pub fn encode_data_uri(bytes: &[u8]) -> String {
    format!("data:application/octet-stream;base64,{}", glb::base64_encode(bytes))
}

/// A glb from a JSON document and an optional BIN chunk, each padded to 4 bytes
/// (JSON with spaces, BIN with zeros) as the spec requires.
pub fn assemble_glb(json: &[u8], bin: Option<&[u8]>) -> Result<Vec<u8>, ExportError> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let json_len = json.len() + pad(json.len());
    let bin_len = bin.map(|b| b.len() + pad(b.len()));
    let total = 12 + 8 + json_len + bin_len.map_or(0, |l| 8 + l);
    let total32 = u32::try_from(total).map_err(|_| ExportError::TooLarge)?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(glb::MAGIC);
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    out.extend_from_slice(&(json_len as u32).to_le_bytes());
    out.extend_from_slice(&glb::CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(json);
    out.resize(out.len() + pad(json.len()), b' ');
    if let (Some(bin), Some(bin_len)) = (bin, bin_len) {
        out.extend_from_slice(&(bin_len as u32).to_le_bytes());
        out.extend_from_slice(&glb::CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(bin);
        out.resize(out.len() + pad(bin.len()), 0);
    }
    Ok(out)
}

/// glTF `componentType` of f32 components.
pub(crate) const FLOAT: u32 = 5126;
/// glTF `componentType` of u32 components.
pub(crate) const UNSIGNED_INT: u32 = 5125;
/// glTF `componentType` of u8 components.
pub(crate) const UNSIGNED_BYTE: u32 = 5121;
/// The glTF extension that allows quantised (integer) vertex attributes and morph targets.
pub(crate) const MESH_QUANTIZATION: &str = "KHR_mesh_quantization";
/// glTF `componentType` SHORT (i16).
pub(crate) const SHORT: u32 = 5122;
/// glTF `componentType` UNSIGNED_SHORT.
pub(crate) const UNSIGNED_SHORT: u32 = 5123;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// The binary buffer of a document being written, with its buffer views and
/// accessors. Every view starts on a 4-byte boundary (the buffer is zero-padded
/// after each view), so accessors of any component type are aligned.
#[derive(Default)]
pub(crate) struct Buffers {
    pub bin: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
}

impl Buffers {
    /// Appends `data` as a buffer view (with `target` if it feeds the GPU) and
    /// returns the view's index.
    pub(crate) fn view(&mut self, data: &[u8], target: Option<u32>) -> usize {
        let mut view = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": data.len()});
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        self.views.push(view);
        self.bin.extend_from_slice(data);
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        self.views.len() - 1
    }

    /// Appends a tightly packed accessor over a new view and returns its index.
    /// `fields` (`min`, `max`, `name`, …) are merged into the accessor object.
    fn accessor(
        &mut self,
        data: &[u8],
        component_type: u32,
        count: usize,
        ty: &str,
        target: Option<u32>,
        fields: Value,
    ) -> usize {
        let view = self.view(data, target);
        let mut accessor =
            json!({"bufferView": view, "componentType": component_type, "count": count, "type": ty});
        if let (Some(a), Value::Object(extra)) = (accessor.as_object_mut(), fields) {
            a.extend(extra);
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// A morph target's `POSITION` accessor of f32 offsets (three per vertex, finite),
    /// with `min`/`max` and an optional name. An expression moves a small part of the
    /// face: only the moved vertices are stored (a sparse accessor: u32 indices + f32
    /// offsets) when that is smaller than the dense array; the indices are u16 when every
    /// vertex fits. Returns its index.
    pub(crate) fn position_target(&mut self, deltas: &[f32], name: Option<&str>) -> usize {
        let n = deltas.len() / 3;
        let mut fields = bounds(deltas);
        if let Some(name) = name {
            fields["name"] = json!(name);
        }
        let moved: Vec<usize> =
            (0..n).filter(|&v| deltas[3 * v..3 * v + 3].iter().any(|&x| x != 0.0)).collect();
        let index_size = if n <= usize::from(u16::MAX) + 1 { 2 } else { 4 };
        if moved.len() * (12 + index_size) >= n * 12 {
            let data: Vec<u8> = deltas.iter().flat_map(|x| x.to_le_bytes()).collect();
            return self.accessor(&data, FLOAT, n, "VEC3", Some(ARRAY_BUFFER), fields);
        }
        let mut accessor = json!({"componentType": FLOAT, "count": n, "type": "VEC3"});
        if !moved.is_empty() {
            let values: Vec<u8> = moved
                .iter()
                .flat_map(|&v| deltas[3 * v..3 * v + 3].iter().flat_map(|x| x.to_le_bytes()))
                .collect();
            accessor["sparse"] = self.sparse(&moved, index_size, &values);
        }
        if let (Some(a), Value::Object(extra)) = (accessor.as_object_mut(), fields) {
            a.extend(extra);
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// A morph target's `POSITION` accessor like [`Buffers::position_target`], quantised
    /// as `KHR_mesh_quantization` allows (`SHORT`, `normalized`: a reader gets
    /// `max(q / 32767, −1)`, `q = round(x · 32767)`, at most 1/65534 of a unit off) when
    /// every offset is within ±1 unit of the mesh; `None` (nothing written) otherwise,
    /// for the caller to write f32. Sparse (u16 or u32 indices) or dense with an 8-byte
    /// stride (glTF aligns vertex attributes to 4 bytes), whichever is smaller.
    pub(crate) fn position_target_i16(&mut self, deltas: &[f32], name: Option<&str>) -> Option<usize> {
        if deltas.iter().any(|x| !x.is_finite() || x.abs() > 1.0) {
            return None;
        }
        let n = deltas.len() / 3;
        let q: Vec<i16> = deltas.iter().map(|&x| (f64::from(x) * 32767.0).round() as i16).collect();
        let mut lo = [i16::MAX; 3];
        let mut hi = [i16::MIN; 3];
        for p in q.chunks_exact(3) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let mut accessor = json!({
            "componentType": SHORT, "normalized": true, "count": n, "type": "VEC3",
            "min": lo, "max": hi,
        });
        if let Some(name) = name {
            accessor["name"] = json!(name);
        }
        let moved: Vec<usize> = (0..n).filter(|&v| q[3 * v..3 * v + 3].iter().any(|&x| x != 0)).collect();
        let index_size = if n <= usize::from(u16::MAX) + 1 { 2 } else { 4 };
        if moved.len() * (6 + index_size) >= n * 8 {
            let data: Vec<u8> =
                q.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 0]).flat_map(i16::to_le_bytes).collect();
            let view = self.view(&data, Some(ARRAY_BUFFER));
            self.views[view]["byteStride"] = json!(8);
            accessor["bufferView"] = json!(view);
        } else if !moved.is_empty() {
            let values: Vec<u8> = moved
                .iter()
                .flat_map(|&v| q[3 * v..3 * v + 3].iter().flat_map(|x| x.to_le_bytes()))
                .collect();
            accessor["sparse"] = self.sparse(&moved, index_size, &values);
        }
        self.accessors.push(accessor);
        Some(self.accessors.len() - 1)
    }

    /// A sparse accessor's `sparse` object: the `moved` vertex indices (u16 where
    /// `index_size` is 2, which glTF allows for sparse indices, else u32) and their
    /// `values`, each in a buffer view of its own.
    fn sparse(&mut self, moved: &[usize], index_size: usize, values: &[u8]) -> Value {
        let (indices, index_type): (Vec<u8>, u32) = if index_size == 2 {
            (moved.iter().flat_map(|&v| (v as u16).to_le_bytes()).collect(), UNSIGNED_SHORT)
        } else {
            (moved.iter().flat_map(|&v| (v as u32).to_le_bytes()).collect(), UNSIGNED_INT)
        };
        let (vi, vv) = (self.view(&indices, None), self.view(values, None));
        json!({
            "count": moved.len(),
            "indices": {"bufferView": vi, "componentType": index_type},
            "values": {"bufferView": vv},
        })
    }

    /// A vertex attribute accessor (`ARRAY_BUFFER`) of f32 values, `ty` `SCALAR`,
    /// `VEC2` or `VEC3` (`components` per element); `fields` merged in (e.g. min/max).
    pub(crate) fn f32_attribute(
        &mut self,
        values: &[f32],
        components: usize,
        ty: &str,
        fields: Value,
    ) -> usize {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.accessor(&data, FLOAT, values.len() / components.max(1), ty, Some(ARRAY_BUFFER), fields)
    }

    /// An f32 accessor (`SCALAR` or `VEC3` by `components`; no target) with `fields`
    /// merged in (e.g. min/max of animation times).
    pub(crate) fn f32_elements_with(&mut self, values: &[f32], components: usize, fields: Value) -> usize {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let ty = if components == 3 { "VEC3" } else { "SCALAR" };
        self.accessor(&data, FLOAT, values.len() / components.max(1), ty, None, fields)
    }

    /// A `SCALAR` accessor of u32 values (not a vertex attribute, no target).
    pub(crate) fn u32_scalars(&mut self, values: &[u32], name: &str) -> usize {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.accessor(&data, UNSIGNED_INT, values.len(), "SCALAR", None, json!({"name": name}))
    }

    /// A `SCALAR` accessor of u16 values (not a vertex attribute, no target).
    pub(crate) fn u16_scalars(&mut self, values: &[u16], name: &str) -> usize {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.accessor(&data, UNSIGNED_SHORT, values.len(), "SCALAR", None, json!({"name": name}))
    }

    /// A `SCALAR` accessor of normalized u16 values (`q / 65535` as read; no target).
    pub(crate) fn u16_normalized(&mut self, values: &[u16], name: &str) -> usize {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.accessor(
            &data,
            UNSIGNED_SHORT,
            values.len(),
            "SCALAR",
            None,
            json!({"name": name, "normalized": true}),
        )
    }

    /// A `SCALAR` accessor of u8 values (not a vertex attribute, no target).
    pub(crate) fn u8_scalars(&mut self, values: &[u8], name: &str) -> usize {
        self.accessor(values, UNSIGNED_BYTE, values.len(), "SCALAR", None, json!({"name": name}))
    }

    /// An f32 accessor of `values.len() / components` elements (`SCALAR` or `VEC3`;
    /// not a vertex attribute, no target). The caller has checked the values are
    /// finite in f32.
    pub(crate) fn f32_elements(&mut self, values: &[f32], components: usize, name: &str) -> usize {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let ty = if components == 3 { "VEC3" } else { "SCALAR" };
        self.accessor(&data, FLOAT, values.len() / components.max(1), ty, None, json!({"name": name}))
    }
}

/// `values` as f32, or [`ExportError::NonFinite`] naming the first element
/// (`values.len() / components` elements) that is not finite in f32.
pub(crate) fn to_f32(
    attribute: &'static str,
    values: &[f64],
    components: usize,
) -> Result<Vec<f32>, ExportError> {
    let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(v),
        Some(i) => Err(ExportError::NonFinite { attribute, vertex: i / components.max(1) }),
    }
}

/// Per-component min and max of f32 VEC3 data, as the exact f64 value of each
/// f32 bound so that a validator's check holds.
pub(crate) fn bounds(data: &[f32]) -> Value {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in data.chunks_exact(3) {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    json!({"min": lo.map(f64::from), "max": hi.map(f64::from)})
}

pub(crate) fn flatten(v: &[DVec3]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// The document (with its one buffer left without `uri`) and the buffer's bytes.
fn document(mesh: &GlbMesh) -> Result<(Value, Vec<u8>), ExportError> {
    document_with(mesh, |_| Ok::<_, ExportError>(None))
}

/// [`document`], with `extras` called after the mesh's own accessors are written:
/// it may add accessors and returns extras that replace `mesh.extras` (`None`:
/// keep them). With morph targets, `targetNames` is added to the extras object.
pub(crate) fn document_with<E: From<ExportError>>(
    mesh: &GlbMesh,
    extras: impl FnOnce(&mut Buffers) -> Result<Option<Value>, E>,
) -> Result<(Value, Vec<u8>), E> {
    document_with_targets(mesh, false, extras)
}

/// [`document_with`]; with `quantise_targets`, each morph target whose offsets are all
/// within ±1 unit is written as normalized i16 ([`Buffers::position_target_i16`]) and
/// the document uses and requires `KHR_mesh_quantization`.
pub(crate) fn document_with_targets<E: From<ExportError>>(
    mesh: &GlbMesh,
    quantise_targets: bool,
    extras: impl FnOnce(&mut Buffers) -> Result<Option<Value>, E>,
) -> Result<(Value, Vec<u8>), E> {
    let n = mesh.positions.len();
    if n == 0 || mesh.triangles.is_empty() {
        return Err(ExportError::Empty { vertices: n, triangles: mesh.triangles.len() }.into());
    }
    for (attribute, count) in
        [("normals", mesh.normals.as_ref().map(Vec::len)), ("uvs", mesh.uvs.as_ref().map(Vec::len))]
            .into_iter()
            .chain(mesh.targets.iter().map(|(_, d)| ("morph target", Some(d.len()))))
    {
        if let Some(count) = count.filter(|&c| c != n) {
            return Err(ExportError::AttributeCount { attribute, count, expected: n }.into());
        }
    }
    for (triangle, t) in mesh.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= n) {
            return Err(ExportError::IndexOutOfRange { triangle, index, vertex_count: n }.into());
        }
    }

    let mut buffers = Buffers::default();
    let mut attributes = serde_json::Map::new();
    let positions = to_f32("position", &flatten(&mesh.positions), 3)?;
    let fields = bounds(&positions);
    let data: Vec<u8> = positions.iter().flat_map(|x| x.to_le_bytes()).collect();
    let a = buffers.accessor(&data, FLOAT, n, "VEC3", Some(ARRAY_BUFFER), fields);
    attributes.insert("POSITION".into(), json!(a));
    if let Some(normals) = &mesh.normals {
        let data: Vec<u8> =
            to_f32("normal", &flatten(normals), 3)?.iter().flat_map(|x| x.to_le_bytes()).collect();
        let a = buffers.accessor(&data, FLOAT, n, "VEC3", Some(ARRAY_BUFFER), json!({}));
        attributes.insert("NORMAL".into(), json!(a));
    }
    if let Some(uvs) = &mesh.uvs {
        let flat: Vec<f64> = uvs.iter().flatten().copied().collect();
        let data: Vec<u8> = to_f32("uv", &flat, 2)?.iter().flat_map(|x| x.to_le_bytes()).collect();
        let a = buffers.accessor(&data, FLOAT, n, "VEC2", Some(ARRAY_BUFFER), json!({}));
        attributes.insert("TEXCOORD_0".into(), json!(a));
    }
    // u16 indices when every vertex fits (half the bytes; any glTF reader takes them).
    // glTF forbids the type's largest value (65535, a primitive restart) in indices.
    let (data, index_type): (Vec<u8>, u32) = if n <= usize::from(u16::MAX) {
        (mesh.triangles.iter().flatten().flat_map(|&i| (i as u16).to_le_bytes()).collect(), UNSIGNED_SHORT)
    } else {
        (mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect(), UNSIGNED_INT)
    };
    let indices = buffers.accessor(
        &data,
        index_type,
        mesh.triangles.len() * 3,
        "SCALAR",
        Some(ELEMENT_ARRAY_BUFFER),
        json!({}),
    );
    let mut targets = Vec::with_capacity(mesh.targets.len());
    let mut quantised_any = false;
    for (name, deltas) in &mesh.targets {
        let deltas = to_f32("morph target", &flatten(deltas), 3)?;
        let quantised =
            if quantise_targets { buffers.position_target_i16(&deltas, Some(name)) } else { None };
        quantised_any |= quantised.is_some();
        let a = quantised.unwrap_or_else(|| buffers.position_target(&deltas, Some(name)));
        targets.push(json!({"POSITION": a}));
    }

    let mut primitive = json!({"attributes": attributes, "indices": indices, "mode": 4});
    let mut gltf_mesh = json!({});
    if !targets.is_empty() {
        primitive["targets"] = json!(targets);
        gltf_mesh["weights"] = json!(vec![0.0; targets.len()]);
    }
    gltf_mesh["primitives"] = json!([primitive]);
    if let Some(name) = &mesh.name {
        gltf_mesh["name"] = json!(name);
    }
    let mut extras = extras(&mut buffers)?.or_else(|| mesh.extras.clone());
    if !mesh.targets.is_empty() {
        let names: Vec<&str> = mesh.targets.iter().map(|(name, _)| name.as_str()).collect();
        match &mut extras {
            Some(Value::Object(map)) => {
                map.insert("targetNames".into(), json!(names));
            }
            None => extras = Some(json!({"targetNames": names})),
            // Extras that are not an object cannot name the targets.
            Some(_) => return Err(ExportError::ExtrasNotAnObject.into()),
        }
    }
    if let Some(extras) = extras {
        gltf_mesh["extras"] = extras;
    }
    let Buffers { bin, views, accessors } = buffers;
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("fatpad-gltf ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [gltf_mesh],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    if quantised_any {
        doc["extensionsUsed"] = json!([MESH_QUANTIZATION]);
        doc["extensionsRequired"] = json!([MESH_QUANTIZATION]);
    }
    Ok((doc, bin))
}

/// A minimal valid glTF 2.0 binary: one mesh with one indexed `TRIANGLES`
/// primitive (`POSITION` with min/max, optional `NORMAL` and `TEXCOORD_0`, u32
/// indices, optional morph targets), one node, one scene, the mesh's extras if any.
pub fn write_glb(mesh: &GlbMesh) -> Result<Vec<u8>, ExportError> {
    let (doc, bin) = document(mesh)?;
    assemble_glb(doc.to_string().as_bytes(), Some(&bin))
}

/// The same asset as [`write_glb`] as `.gltf` JSON with the buffer in a data URI.
pub fn write_gltf_embedded(mesh: &GlbMesh) -> Result<String, ExportError> {
    let (mut doc, bin) = document(mesh)?;
    doc["buffers"][0]["uri"] = json!(encode_data_uri(&bin));
    Ok(doc.to_string())
}

/// The same asset as [`write_glb`] as `.gltf` JSON referring to an external
/// buffer file `bin_uri` (write it, percent-encoded if needed, beside the JSON),
/// and that buffer's bytes.
pub fn write_gltf_external(mesh: &GlbMesh, bin_uri: &str) -> Result<(String, Vec<u8>), ExportError> {
    let (mut doc, bin) = document(mesh)?;
    doc["buffers"][0]["uri"] = json!(bin_uri);
    Ok((doc.to_string(), bin))
}
