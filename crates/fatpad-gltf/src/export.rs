//! Writers: OBJ text, and a minimal valid glTF 2.0 asset (one mesh, one
//! primitive, one node, one scene) as `.glb` or `.gltf`.

use std::fmt::Write as _;

use fatpad_core::DVec3;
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
        /// `normals` or `uvs`.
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
        /// `position`, `normal` or `uv`.
        attribute: &'static str,
        /// Vertex number.
        vertex: usize,
    },
    /// More than a glb's 32-bit length field can hold.
    #[error("the glb would exceed 4 GiB")]
    TooLarge,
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

/// The document (with its one buffer left without `uri`) and the buffer's bytes.
fn document(mesh: &GlbMesh) -> Result<(Value, Vec<u8>), ExportError> {
    let n = mesh.positions.len();
    if n == 0 || mesh.triangles.is_empty() {
        return Err(ExportError::Empty { vertices: n, triangles: mesh.triangles.len() });
    }
    for (attribute, count) in
        [("normals", mesh.normals.as_ref().map(Vec::len)), ("uvs", mesh.uvs.as_ref().map(Vec::len))]
    {
        if let Some(count) = count.filter(|&c| c != n) {
            return Err(ExportError::AttributeCount { attribute, count, expected: n });
        }
    }
    for (triangle, t) in mesh.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= n) {
            return Err(ExportError::IndexOutOfRange { triangle, index, vertex_count: n });
        }
    }
    let f32s = |attribute: &'static str, vertex: usize, values: &[f64]| -> Result<Vec<f32>, ExportError> {
        let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
        if v.iter().all(|x| x.is_finite()) {
            Ok(v)
        } else {
            Err(ExportError::NonFinite { attribute, vertex })
        }
    };

    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut attributes = serde_json::Map::new();
    // Every section is a multiple of 4 bytes (f32 and u32 elements), so offsets
    // stay aligned without padding.
    let mut section = |bin: &mut Vec<u8>, data: &[u8], target: u32| -> usize {
        views.push(json!({
            "buffer": 0, "byteOffset": bin.len(), "byteLength": data.len(), "target": target
        }));
        bin.extend_from_slice(data);
        views.len() - 1
    };

    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut data = Vec::with_capacity(n * 12);
    for (vertex, p) in mesh.positions.iter().enumerate() {
        let v = f32s("position", vertex, &[p.x, p.y, p.z])?;
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
            data.extend_from_slice(&v[k].to_le_bytes());
        }
    }
    let view = section(&mut bin, &data, 34962);
    // min/max as the exact f64 value of each f32 bound, so a validator's check holds.
    accessors.push(json!({
        "bufferView": view, "componentType": 5126, "count": n, "type": "VEC3",
        "min": lo.map(f64::from), "max": hi.map(f64::from)
    }));
    attributes.insert("POSITION".into(), json!(accessors.len() - 1));

    if let Some(normals) = &mesh.normals {
        let mut data = Vec::with_capacity(n * 12);
        for (vertex, p) in normals.iter().enumerate() {
            for x in f32s("normal", vertex, &[p.x, p.y, p.z])? {
                data.extend_from_slice(&x.to_le_bytes());
            }
        }
        let view = section(&mut bin, &data, 34962);
        accessors.push(json!({"bufferView": view, "componentType": 5126, "count": n, "type": "VEC3"}));
        attributes.insert("NORMAL".into(), json!(accessors.len() - 1));
    }
    if let Some(uvs) = &mesh.uvs {
        let mut data = Vec::with_capacity(n * 8);
        for (vertex, uv) in uvs.iter().enumerate() {
            for x in f32s("uv", vertex, uv)? {
                data.extend_from_slice(&x.to_le_bytes());
            }
        }
        let view = section(&mut bin, &data, 34962);
        accessors.push(json!({"bufferView": view, "componentType": 5126, "count": n, "type": "VEC2"}));
        attributes.insert("TEXCOORD_0".into(), json!(accessors.len() - 1));
    }
    let data: Vec<u8> = mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
    let view = section(&mut bin, &data, 34963);
    accessors.push(json!({
        "bufferView": view, "componentType": 5125, "count": mesh.triangles.len() * 3, "type": "SCALAR"
    }));
    let indices = accessors.len() - 1;

    let mut gltf_mesh = json!({"primitives": [{"attributes": attributes, "indices": indices, "mode": 4}]});
    if let Some(name) = &mesh.name {
        gltf_mesh["name"] = json!(name);
    }
    if let Some(extras) = &mesh.extras {
        gltf_mesh["extras"] = extras.clone();
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": concat!("fatpad-gltf ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [gltf_mesh],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    Ok((doc, bin))
}

/// A minimal valid glTF 2.0 binary: one mesh with one indexed `TRIANGLES`
/// primitive (`POSITION` with min/max, optional `NORMAL` and `TEXCOORD_0`, u32
/// indices), one node, one scene, the mesh's extras if any.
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
