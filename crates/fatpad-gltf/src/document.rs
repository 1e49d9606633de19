//! The lossless writer: a source glTF document, parsed once, rewritten with one
//! mesh's vertex data, morph targets and `extras.fatpad` replaced or added, and
//! everything else kept.
//!
//! Kept as in the source: the asset (`copyright`, `extras`, with fatpad as
//! `generator`), scenes, nodes, skins, cameras, materials, textures, images,
//! samplers, other meshes, every primitive's other attributes (`TEXCOORD_n`,
//! `COLOR_n`, `TANGENT`, `JOINTS_n`, `WEIGHTS_n`), indices, modes and materials,
//! animations, extras, and the extensions of [`SAFE_EXTENSIONS`]. Other
//! extensions are dropped (they might refer to data this writer renumbers) and
//! listed in [`Written::dropped_extensions`].
//!
//! Renumbered: accessors and buffer views. Only what is still referenced after the
//! edit is kept, in source order, then the new accessors follow; all data goes to
//! one buffer, the glb BIN chunk (buffers that were external files or data URIs
//! are embedded, and so are images named by an external URI that the resolver reads;
//! data-URI images stay as they are). Each view keeps its byte offset modulo 4, so every accessor
//! stays aligned. Accessor indices that other meshes' `extras` hold cannot be
//! known and are not rewritten (the edited mesh's `extras.fatpad` is written by the
//! caller in the new numbering).
//!
//! Per-vertex arrays of an edit are given per **render vertex** of the mesh (the
//! importer's numbering: its triangle primitives' vertices concatenated) and split
//! back per primitive. Primitives without triangles (lines, points) get zero
//! offsets for new morph targets, so every primitive has the same target count.

use std::collections::{BTreeMap, BTreeSet};

use fatpad_core::DVec3;
use serde_json::{json, Map, Value};

use crate::export::{bounds, flatten, to_f32, Buffers, MESH_QUANTIZATION};
use crate::{assemble_glb, glb, ExportError, GltfAsset, ImportError};

/// Extensions the writer keeps: they refer to materials, textures, images, lights or
/// nodes (never renumbered), or to nothing; `EXT_mesh_gpu_instancing`'s accessors
/// are renumbered like every other reference.
pub const SAFE_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_anisotropy",
    "KHR_materials_clearcoat",
    "KHR_materials_diffuse_transmission",
    "KHR_materials_dispersion",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_iridescence",
    "KHR_materials_sheen",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_unlit",
    "KHR_materials_variants",
    "KHR_materials_volume",
    "KHR_mesh_quantization",
    "KHR_texture_basisu",
    "KHR_texture_transform",
    "KHR_xmp_json_ld",
    "EXT_mesh_gpu_instancing",
    "EXT_texture_avif",
    "EXT_texture_webp",
];

/// Why a document cannot be rewritten.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DocumentError {
    /// The source cannot be read.
    #[error(transparent)]
    Import(#[from] ImportError),
    /// The output cannot be written (sizes, non-finite values).
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The edit does not fit the source mesh.
    #[error("cannot edit mesh {mesh}: {reason}")]
    Edit {
        /// The mesh index.
        mesh: usize,
        /// What does not fit.
        reason: String,
    },
}

fn edit_error(mesh: usize, reason: impl Into<String>) -> DocumentError {
    DocumentError::Edit { mesh, reason: reason.into() }
}

/// Morph targets of the edited mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum TargetEdit {
    /// The source's targets, untouched (names, `NORMAL`/`TANGENT` offsets, weights).
    #[default]
    Keep,
    /// The source's targets, then these (name, offset per render vertex, default weight).
    Append(Vec<(String, Vec<DVec3>, f64)>),
    /// Only these.
    Replace(Vec<(String, Vec<DVec3>, f64)>),
}

/// What to change in one mesh of a source document.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshEdit {
    /// The mesh's index in the document.
    pub mesh: usize,
    /// New `POSITION` per render vertex (`None`: keep).
    pub positions: Option<Vec<DVec3>>,
    /// New `NORMAL` per render vertex (`None`: keep).
    pub normals: Option<Vec<DVec3>>,
    /// Application attributes (names starting with `_`), one f32 per render vertex,
    /// added or replacing the source's of that name.
    pub scalar_attributes: Vec<(String, Vec<f32>)>,
    /// Application attributes of the source to remove.
    pub remove_attributes: Vec<String>,
    /// Morph targets.
    pub targets: TargetEdit,
    /// The mesh's and its nodes' name where the source has none.
    pub default_name: Option<String>,
    /// `asset.copyright` where the source has none.
    pub default_copyright: Option<String>,
    /// One animation per entry: (name, target index in the written mesh): the
    /// target's weight goes 0 → 1 (0 s → 0.5 s, linear) and holds to 1.5 s, the others 0.
    pub weight_clips: Vec<(String, usize)>,
    /// Keys set in the edited mesh's `extras` (besides `fatpad` and `targetNames`).
    pub mesh_extras: Vec<(String, Value)>,
    /// New morph targets whose offsets are all within ±1 unit are written as
    /// `KHR_mesh_quantization` normalized i16 (at most 1/65534 of a unit off; the
    /// document then uses and requires the extension); the others stay f32.
    pub quantise_targets: bool,
}

/// A written document.
#[derive(Clone, Debug, PartialEq)]
pub struct Written {
    /// The `.glb` bytes.
    pub glb: Vec<u8>,
    /// Extensions of the source that were dropped (not in [`SAFE_EXTENSIONS`]).
    pub dropped_extensions: Vec<String>,
}

/// A source glTF document: its JSON as written (unknown fields kept), its buffers, and
/// the bytes of the images it names by an external URI (embedded when written).
#[derive(Clone, Debug)]
pub struct SourceDocument {
    json: Value,
    buffers: Vec<Vec<u8>>,
    /// Per image: `Ok(bytes)` of an external (not `data:`) URI that resolved, `Err(why)`
    /// for one that did not, `None` for images in a buffer view or a data URI.
    images: Vec<Option<Result<Vec<u8>, String>>>,
}

/// The media type of image bytes by their signature (PNG, JPEG, WebP, KTX2), or `None`.
fn sniff_image_type(bytes: &[u8]) -> Option<&'static str> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some("image/png")
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some("image/jpeg")
    } else if bytes.len() >= 12 && &bytes[0..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
        Some("image/webp")
    } else if bytes.starts_with(b"\xABKTX 20\xBB\r\n\x1a\n") {
        Some("image/ktx2")
    } else {
        None
    }
}

/// The accessor reference sites of the glTF JSON that this writer renumbers.
fn for_each_accessor_ref(doc: &mut Value, f: &mut dyn FnMut(&mut Value)) {
    if let Some(meshes) = doc.get_mut("meshes").and_then(Value::as_array_mut) {
        for mesh in meshes {
            for prim in mesh.get_mut("primitives").and_then(Value::as_array_mut).into_iter().flatten() {
                // Only triangle primitives get new vertex data; lines and points keep theirs.
                let triangles = is_triangles(prim);
                if let Some(a) =
                    prim.get_mut("attributes").and_then(Value::as_object_mut).filter(|_| triangles)
                {
                    a.values_mut().for_each(&mut *f);
                }
                if let Some(i) = prim.get_mut("indices") {
                    f(i);
                }
                for t in prim.get_mut("targets").and_then(Value::as_array_mut).into_iter().flatten() {
                    if let Some(t) = t.as_object_mut() {
                        t.values_mut().for_each(&mut *f);
                    }
                }
            }
        }
    }
    for skin in doc.get_mut("skins").and_then(Value::as_array_mut).into_iter().flatten() {
        if let Some(i) = skin.get_mut("inverseBindMatrices") {
            f(i);
        }
    }
    for anim in doc.get_mut("animations").and_then(Value::as_array_mut).into_iter().flatten() {
        for s in anim.get_mut("samplers").and_then(Value::as_array_mut).into_iter().flatten() {
            for key in ["input", "output"] {
                if let Some(i) = s.get_mut(key) {
                    f(i);
                }
            }
        }
    }
    for node in doc.get_mut("nodes").and_then(Value::as_array_mut).into_iter().flatten() {
        if let Some(a) =
            node.pointer_mut("/extensions/EXT_mesh_gpu_instancing/attributes").and_then(Value::as_object_mut)
        {
            a.values_mut().for_each(&mut *f);
        }
    }
}

/// Removes extensions not in [`SAFE_EXTENSIONS`] from every `extensions` object, and
/// from `extensionsUsed` / `extensionsRequired`; returns their names.
fn drop_unknown_extensions(doc: &mut Value) -> Vec<String> {
    fn walk(v: &mut Value, dropped: &mut BTreeSet<String>) {
        match v {
            Value::Object(map) => {
                if let Some(Value::Object(ext)) = map.get_mut("extensions") {
                    let unknown: Vec<String> =
                        ext.keys().filter(|k| !SAFE_EXTENSIONS.contains(&k.as_str())).cloned().collect();
                    for k in unknown {
                        ext.remove(&k);
                        dropped.insert(k);
                    }
                }
                for (k, child) in map.iter_mut() {
                    if k != "extras" {
                        walk(child, dropped);
                    }
                }
            }
            Value::Array(items) => items.iter_mut().for_each(|c| walk(c, dropped)),
            _ => {}
        }
    }
    let mut dropped = BTreeSet::new();
    walk(doc, &mut dropped);
    for key in ["extensionsUsed", "extensionsRequired"] {
        if let Some(list) = doc.get_mut(key).and_then(Value::as_array_mut) {
            list.retain(|e| match e.as_str() {
                Some(name) if SAFE_EXTENSIONS.contains(&name) => true,
                Some(name) => {
                    dropped.insert(name.to_string());
                    false
                }
                None => false,
            });
        }
        if doc.get(key).and_then(Value::as_array).is_some_and(Vec::is_empty) {
            if let Some(o) = doc.as_object_mut() {
                o.remove(key);
            }
        }
    }
    dropped.into_iter().collect()
}

fn index_of(v: &Value) -> Option<usize> {
    v.as_u64().and_then(|i| usize::try_from(i).ok())
}

/// Whether a primitive's mode draws triangles (the importer's rule).
fn is_triangles(prim: &Value) -> bool {
    matches!(prim.get("mode").and_then(Value::as_u64), None | Some(4..=6))
}

/// Replaces every meshopt-compressed buffer view by its decoded bytes (a buffer of its own,
/// the view's extension removed) and drops the compression from `extensionsUsed` /
/// `extensionsRequired`: what is written is plain glTF, readable by any client.
fn decompress_views(
    asset: &GltfAsset<'_>,
    json: &mut Value,
    buffers: &mut Vec<Vec<u8>>,
) -> Result<(), DocumentError> {
    let count = json.get("bufferViews").and_then(Value::as_array).map_or(0, Vec::len);
    let mut any = false;
    for v in 0..count {
        let Some(data) = asset.decoded_view(v)? else { continue };
        any = true;
        let index = buffers.len();
        buffers.push(data.to_vec());
        if let Some(Value::Array(list)) = json.get_mut("buffers") {
            list.push(json!({"byteLength": data.len()}));
        }
        if let Some(Value::Object(view)) = json.pointer_mut(&format!("/bufferViews/{v}")) {
            view.insert("buffer".into(), json!(index));
            view.insert("byteLength".into(), json!(data.len()));
            view.remove("byteOffset");
            if let Some(Value::Object(ext)) = view.get_mut("extensions") {
                for name in crate::meshopt::EXTENSIONS {
                    ext.remove(name);
                }
                if ext.is_empty() {
                    view.remove("extensions");
                }
            }
        }
    }
    if any {
        for buffer in json.get_mut("buffers").and_then(Value::as_array_mut).into_iter().flatten() {
            if let Some(Value::Object(ext)) = buffer.get_mut("extensions") {
                for name in crate::meshopt::EXTENSIONS {
                    ext.remove(name);
                }
            }
        }
        for key in ["extensionsUsed", "extensionsRequired"] {
            if let Some(list) = json.get_mut(key).and_then(Value::as_array_mut) {
                list.retain(|e| !e.as_str().is_some_and(|n| crate::meshopt::EXTENSIONS.contains(&n)));
            }
        }
    }
    Ok(())
}

impl SourceDocument {
    /// Parses a `.glb` or `.gltf` and loads every buffer (`external` resolves URIs
    /// of external buffer files, as in [`GltfAsset::parse`]).
    pub fn parse(bytes: &[u8], external: &crate::External<'_>) -> Result<Self, DocumentError> {
        let asset = GltfAsset::parse(bytes, external)?;
        let json_bytes = if bytes.starts_with(glb::MAGIC) { glb::split(bytes)?.json } else { bytes };
        let json_bytes = json_bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(json_bytes);
        let end = json_bytes.iter().rposition(|&b| b != 0 && !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
        let mut json: Value = serde_json::from_slice(&json_bytes[..end])
            .map_err(|source| DocumentError::Import(ImportError::InvalidJson { source }))?;
        let count = asset.root().buffers.len();
        let mut buffers = Vec::with_capacity(count);
        for b in 0..count {
            // A meshopt fallback buffer has no data; only compressed views name it.
            if json.pointer(&format!("/buffers/{b}")).is_some_and(crate::meshopt::is_fallback) {
                buffers.push(Vec::new());
                continue;
            }
            buffers.push(asset.buffer(b, &format!("buffer {b}"))?.to_vec());
        }
        decompress_views(&asset, &mut json, &mut buffers)?;
        // Images named by a URI beside the file: read through the same resolver (the
        // resource policy), to be embedded; one that cannot be read stays a URI
        // ([`SourceDocument::unresolved_images`] names it).
        let images = json
            .get("images")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
            .map(|image| {
                let uri = image.get("uri").and_then(Value::as_str)?;
                (image.get("bufferView").is_none() && !uri.starts_with("data:"))
                    .then(|| external(uri).map_err(|e| e.to_string()))
            })
            .collect();
        Ok(Self { json, buffers, images })
    }

    /// A source made by [`crate::write_glb`]'s document model (for faces that come
    /// from an OBJ or from computed arrays).
    pub(crate) fn from_parts(json: Value, bin: Vec<u8>) -> Self {
        Self { json, buffers: vec![bin], images: Vec::new() }
    }

    /// The images named by an external URI that could not be read (index, URI, why):
    /// they stay URIs in what [`SourceDocument::write_glb`] writes, so that file is not
    /// self-contained. Every other image is written inside the `.glb`.
    pub fn unresolved_images(&self) -> Vec<(usize, String, String)> {
        self.images
            .iter()
            .enumerate()
            .filter_map(|(i, r)| {
                let why = r.as_ref()?.as_ref().err()?;
                let uri = self.json.pointer(&format!("/images/{i}/uri")).and_then(Value::as_str)?;
                Some((i, uri.to_string(), why.clone()))
            })
            .collect()
    }

    /// The source's JSON.
    pub fn json(&self) -> &Value {
        &self.json
    }

    /// The index of the first mesh whose `extras.fatpad.schema` is set (a rig),
    /// else of the first mesh.
    pub fn rig_mesh(&self) -> usize {
        self.json
            .get("meshes")
            .and_then(Value::as_array)
            .and_then(|m| m.iter().position(|m| m.pointer("/extras/fatpad/schema").is_some()))
            .unwrap_or(0)
    }

    /// Vertex counts (`POSITION` count) of each primitive of `mesh`, with whether it
    /// draws triangles (only those count as render vertices).
    fn primitive_counts(&self, mesh: usize) -> Result<Vec<(usize, bool)>, DocumentError> {
        let m =
            self.json.pointer(&format!("/meshes/{mesh}")).ok_or_else(|| edit_error(mesh, "no such mesh"))?;
        let accessors = self.json.get("accessors").and_then(Value::as_array);
        let mut out = Vec::new();
        for (p, prim) in m.get("primitives").and_then(Value::as_array).into_iter().flatten().enumerate() {
            let count = prim
                .pointer("/attributes/POSITION")
                .and_then(index_of)
                .and_then(|a| accessors.and_then(|acc| acc.get(a)))
                .and_then(|a| a.get("count"))
                .and_then(index_of)
                .ok_or_else(|| edit_error(mesh, format!("primitive {p} has no readable POSITION")))?;
            out.push((count, is_triangles(prim)));
        }
        Ok(out)
    }

    /// Writes the document with `edit` applied as `.glb`. `fatpad` gives the edited
    /// mesh's `extras.fatpad` (`None`: removed), adding its accessors to the buffers
    /// it is handed (indices in the written numbering).
    pub(crate) fn write_glb_with<E: From<DocumentError>>(
        &self,
        edit: &MeshEdit,
        fatpad: impl FnOnce(&mut Buffers) -> Result<Option<Value>, E>,
    ) -> Result<Written, E> {
        let mi = edit.mesh;
        let counts = self.primitive_counts(mi)?;
        let render: usize = counts.iter().filter(|c| c.1).map(|c| c.0).sum();
        let check = |what: &str, len: usize| -> Result<(), DocumentError> {
            if len == render {
                Ok(())
            } else {
                Err(edit_error(mi, format!("{what} has {len} entries for {render} render vertices")))
            }
        };
        if let Some(p) = &edit.positions {
            check("positions", p.len())?;
        }
        if let Some(n) = &edit.normals {
            check("normals", n.len())?;
        }
        for (name, values) in &edit.scalar_attributes {
            if !name.starts_with('_') {
                return Err(edit_error(mi, format!("attribute {name} must start with `_`")).into());
            }
            check(name, values.len())?;
        }
        let (new_targets, replace_targets) = match &edit.targets {
            TargetEdit::Keep => (&[][..], false),
            TargetEdit::Append(t) => (t.as_slice(), false),
            TargetEdit::Replace(t) => (t.as_slice(), true),
        };
        for (name, d, w) in new_targets {
            check(&format!("morph target {name}"), d.len())?;
            if !w.is_finite() {
                return Err(edit_error(mi, format!("morph target {name}: weight {w} is not finite")).into());
            }
        }

        let mut doc = self.json.clone();
        let dropped_extensions = drop_unknown_extensions(&mut doc);
        // 1. Detach what the edit replaces from the edited mesh.
        let old_target_count;
        let mut old_names: Vec<String>;
        let mut old_weights: Vec<f64>;
        {
            let mesh =
                doc.pointer_mut(&format!("/meshes/{mi}")).ok_or_else(|| edit_error(mi, "no such mesh"))?;
            let prims = mesh.get("primitives").and_then(Value::as_array);
            old_target_count = prims
                .and_then(|p| p.first())
                .and_then(|p| p.get("targets"))
                .and_then(Value::as_array)
                .map_or(0, Vec::len);
            old_names = (0..old_target_count)
                .map(|t| {
                    mesh.pointer(&format!("/extras/targetNames/{t}"))
                        .and_then(Value::as_str)
                        .map_or_else(|| format!("target {t}"), str::to_string)
                })
                .collect();
            old_weights = (0..old_target_count)
                .map(|t| mesh.pointer(&format!("/weights/{t}")).and_then(Value::as_f64).unwrap_or(0.0))
                .collect();
            for prim in mesh.get_mut("primitives").and_then(Value::as_array_mut).into_iter().flatten() {
                // Only triangle primitives get new vertex data; lines and points keep theirs.
                let triangles = is_triangles(prim);
                if let Some(a) =
                    prim.get_mut("attributes").and_then(Value::as_object_mut).filter(|_| triangles)
                {
                    if edit.positions.is_some() {
                        a.remove("POSITION");
                    }
                    if edit.normals.is_some() {
                        a.remove("NORMAL");
                    }
                    for (name, _) in &edit.scalar_attributes {
                        a.remove(name);
                    }
                    for name in &edit.remove_attributes {
                        a.remove(name);
                    }
                }
                if replace_targets {
                    if let Some(p) = prim.as_object_mut() {
                        p.remove("targets");
                    }
                }
            }
        }
        if replace_targets {
            old_names.clear();
            old_weights.clear();
        }
        let target_count = old_names.len() + new_targets.len();
        if let Some((name, t)) = edit.weight_clips.iter().find(|(_, t)| *t >= target_count) {
            return Err(edit_error(mi, format!("clip {name}: target {t} of {target_count}")).into());
        }

        // 2. Keep the still referenced accessors and their views, in source order.
        let mut used = BTreeSet::new();
        for_each_accessor_ref(&mut doc, &mut |v| {
            if let Some(i) = index_of(v) {
                used.insert(i);
            }
        });
        let source_accessors = doc.get("accessors").and_then(Value::as_array).cloned().unwrap_or_default();
        let source_views = doc.get("bufferViews").and_then(Value::as_array).cloned().unwrap_or_default();
        let accessor_map: BTreeMap<usize, usize> = used
            .iter()
            .filter(|&&i| i < source_accessors.len())
            .enumerate()
            .map(|(new, &old)| (old, new))
            .collect();
        let mut used_views = BTreeSet::new();
        let view_refs = |a: &Value| {
            [
                a.get("bufferView"),
                a.pointer("/sparse/indices/bufferView"),
                a.pointer("/sparse/values/bufferView"),
            ]
            .into_iter()
            .flatten()
            .filter_map(index_of)
            .collect::<Vec<_>>()
        };
        for &old in accessor_map.keys() {
            used_views.extend(view_refs(&source_accessors[old]));
        }
        for image in doc.get("images").and_then(Value::as_array).into_iter().flatten() {
            used_views.extend(image.get("bufferView").and_then(index_of));
        }
        let mut b = Buffers::default();
        let mut view_map = BTreeMap::new();
        for &old in &used_views {
            let Some(view) = source_views.get(old) else {
                return Err(edit_error(mi, format!("buffer view {old} does not exist")).into());
            };
            let buffer = view.get("buffer").and_then(index_of).unwrap_or(usize::MAX);
            let offset = view.get("byteOffset").and_then(index_of).unwrap_or(0);
            let length = view.get("byteLength").and_then(index_of).unwrap_or(0);
            let data = self
                .buffers
                .get(buffer)
                .and_then(|d| d.get(offset..offset.checked_add(length)?))
                .ok_or_else(|| edit_error(mi, format!("buffer view {old} is outside its buffer")))?;
            // Same offset modulo 4 as in the source: accessors inside stay aligned.
            while b.bin.len() % 4 != offset % 4 {
                b.bin.push(0);
            }
            let mut v = view.clone();
            v["buffer"] = json!(0);
            v["byteOffset"] = json!(b.bin.len());
            b.bin.extend_from_slice(data);
            view_map.insert(old, b.views.len());
            b.views.push(v);
        }
        b.bin.resize(b.bin.len().next_multiple_of(4), 0);
        for &old in accessor_map.keys() {
            let mut a = source_accessors[old].clone();
            for ptr in ["/bufferView", "/sparse/indices/bufferView", "/sparse/values/bufferView"] {
                if let Some(v) = a.pointer_mut(ptr) {
                    *v = json!(index_of(v).and_then(|i| view_map.get(&i)).copied().unwrap_or(0));
                }
            }
            b.accessors.push(a);
        }
        for_each_accessor_ref(&mut doc, &mut |v| {
            if let Some(new) = index_of(v).and_then(|i| accessor_map.get(&i)) {
                *v = json!(new);
            }
        });
        for (i, image) in
            doc.get_mut("images").and_then(Value::as_array_mut).into_iter().flatten().enumerate()
        {
            if let Some(v) = image.get_mut("bufferView") {
                *v = json!(index_of(v).and_then(|i| view_map.get(&i)).copied().unwrap_or(0));
            } else if let Some(Some(Ok(bytes))) = self.images.get(i) {
                // An external image file: embedded, its media type as declared, else
                // by its signature (glTF requires one for an image in a buffer view).
                let declared = image.get("mimeType").and_then(Value::as_str).map(str::to_string);
                let Some(mime) = declared.or_else(|| sniff_image_type(bytes).map(str::to_string)) else {
                    return Err(
                        edit_error(mi, format!("image {i}: not a PNG, JPEG, WebP or KTX2 file")).into()
                    );
                };
                let view = b.view(bytes, None);
                if let Some(o) = image.as_object_mut() {
                    o.remove("uri");
                    o.insert("bufferView".into(), json!(view));
                    o.insert("mimeType".into(), json!(mime));
                }
            }
        }

        // 3. The new vertex data, per primitive.
        let f32s = |what, v: &[DVec3]| to_f32(what, &flatten(v), 3).map_err(DocumentError::from);
        let positions = edit.positions.as_ref().map(|p| f32s("position", p)).transpose()?;
        let normals = edit.normals.as_ref().map(|n| f32s("normal", n)).transpose()?;
        let targets: Vec<Vec<f32>> =
            new_targets.iter().map(|(_, d, _)| f32s("morph target", d)).collect::<Result<_, _>>()?;
        let mut start = 0usize;
        let mut quantised_any = false;
        let mut attributes_per_prim = Vec::with_capacity(counts.len());
        for &(count, triangles) in &counts {
            let mut attributes = Map::new();
            let mut prim_targets = Vec::new();
            if triangles {
                let range3 = 3 * start..3 * (start + count);
                if let Some(p) = &positions {
                    let p = &p[range3.clone()];
                    attributes.insert("POSITION".into(), json!(b.f32_attribute(p, 3, "VEC3", bounds(p))));
                }
                if let Some(n) = &normals {
                    attributes.insert(
                        "NORMAL".into(),
                        json!(b.f32_attribute(&n[range3.clone()], 3, "VEC3", json!({}))),
                    );
                }
                for (name, values) in &edit.scalar_attributes {
                    let a = b.f32_attribute(&values[start..start + count], 1, "SCALAR", json!({}));
                    attributes.insert(name.clone(), json!(a));
                }
                for t in &targets {
                    let t = &t[range3.clone()];
                    let quantised = if edit.quantise_targets { b.position_target_i16(t, None) } else { None };
                    quantised_any |= quantised.is_some();
                    let a = quantised.unwrap_or_else(|| b.position_target(t, None));
                    prim_targets.push(json!({"POSITION": a}));
                }
                start += count;
            } else {
                // Zero offsets for primitives that draw no triangles (an accessor without
                // data reads as zeros).
                for _ in &targets {
                    b.accessors.push(json!({"componentType": 5126, "count": count, "type": "VEC3",
                        "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0]}));
                    prim_targets.push(json!({"POSITION": b.accessors.len() - 1}));
                }
            }
            attributes_per_prim.push((attributes, prim_targets));
        }
        let fatpad = fatpad(&mut b)?;

        // 4. The edited mesh: attributes, targets, names, weights, extras.
        {
            let mesh =
                doc.pointer_mut(&format!("/meshes/{mi}")).ok_or_else(|| edit_error(mi, "no such mesh"))?;
            if let Some(prims) = mesh.get_mut("primitives").and_then(Value::as_array_mut) {
                for (prim, (attributes, prim_targets)) in prims.iter_mut().zip(attributes_per_prim) {
                    if let Some(a) = prim.get_mut("attributes").and_then(Value::as_object_mut) {
                        a.extend(attributes);
                    }
                    if !prim_targets.is_empty() {
                        let list =
                            prim.as_object_mut().map(|p| p.entry("targets").or_insert_with(|| json!([])));
                        if let Some(Value::Array(list)) = list {
                            list.extend(prim_targets);
                        }
                    }
                }
            }
            let names: Vec<String> =
                old_names.iter().cloned().chain(new_targets.iter().map(|(n, _, _)| n.clone())).collect();
            let weights: Vec<f64> =
                old_weights.iter().copied().chain(new_targets.iter().map(|t| t.2)).collect();
            let Some(m) = mesh.as_object_mut() else { return Err(edit_error(mi, "not an object").into()) };
            if m.get("name").and_then(Value::as_str).is_none() {
                if let Some(name) = &edit.default_name {
                    m.insert("name".into(), json!(name));
                }
            }
            let extras = m.entry("extras").or_insert_with(|| json!({}));
            if !extras.is_object() {
                return Err(DocumentError::Export(ExportError::ExtrasNotAnObject).into());
            }
            if let Some(e) = extras.as_object_mut() {
                match fatpad {
                    Some(f) => {
                        e.insert("fatpad".into(), f);
                    }
                    None => {
                        e.remove("fatpad");
                    }
                }
                for (k, v) in &edit.mesh_extras {
                    e.insert(k.clone(), v.clone());
                }
                if names.is_empty() {
                    e.remove("targetNames");
                } else {
                    e.insert("targetNames".into(), json!(names));
                }
            }
            if extras.as_object().is_some_and(Map::is_empty) {
                m.remove("extras");
            }
            if weights.is_empty() {
                m.remove("weights");
            } else {
                m.insert("weights".into(), json!(weights));
            }
        }
        // Nodes of the mesh: named where unnamed; node weights dropped if the target
        // count changed (they would no longer match).
        let changed = target_count != old_target_count;
        let mut mesh_nodes = Vec::new();
        for (i, node) in doc.get_mut("nodes").and_then(Value::as_array_mut).into_iter().flatten().enumerate()
        {
            if node.get("mesh").and_then(index_of) != Some(mi) {
                continue;
            }
            mesh_nodes.push(i);
            if let Some(n) = node.as_object_mut() {
                if changed {
                    n.remove("weights");
                }
                if n.get("name").and_then(Value::as_str).is_none() {
                    if let Some(name) = &edit.default_name {
                        n.insert("name".into(), json!(name));
                    }
                }
            }
        }
        if changed {
            // Weight animations of the mesh's nodes no longer fit: drop those channels.
            for anim in doc.get_mut("animations").and_then(Value::as_array_mut).into_iter().flatten() {
                if let Some(ch) = anim.get_mut("channels").and_then(Value::as_array_mut) {
                    ch.retain(|c| {
                        !(c.pointer("/target/path").and_then(Value::as_str) == Some("weights")
                            && c.pointer("/target/node")
                                .and_then(index_of)
                                .is_some_and(|n| mesh_nodes.contains(&n)))
                    });
                }
            }
            if let Some(anims) = doc.get_mut("animations").and_then(Value::as_array_mut) {
                anims.retain(|a| a.get("channels").and_then(Value::as_array).is_some_and(|c| !c.is_empty()));
            }
        }
        if mesh_nodes.is_empty() {
            // A mesh no node shows: give it a node in the default scene.
            let nodes = doc.as_object_mut().map(|d| d.entry("nodes").or_insert_with(|| json!([])));
            if let Some(Value::Array(nodes)) = nodes {
                let mut node = json!({"mesh": mi});
                if let Some(name) = &edit.default_name {
                    node["name"] = json!(name);
                }
                nodes.push(node);
                mesh_nodes.push(nodes.len() - 1);
            }
            let scene = doc.get("scene").and_then(index_of).unwrap_or(0);
            if doc.get("scenes").and_then(Value::as_array).is_none_or(Vec::is_empty) {
                doc["scenes"] = json!([{"nodes": []}]);
                doc["scene"] = json!(0);
            }
            if let Some(Value::Array(list)) = doc
                .pointer_mut(&format!("/scenes/{scene}"))
                .and_then(|s| s.as_object_mut().map(|s| s.entry("nodes").or_insert_with(|| json!([]))))
            {
                list.push(json!(mesh_nodes[0]));
            }
        }
        // 5. Expression clips: one animation each on the mesh's first node.
        if !edit.weight_clips.is_empty() {
            let times = [0.0f32, 0.5, 1.5];
            let input = b.f32_elements_with(&times, 1, json!({"min": [0.0], "max": [1.5]}));
            let node = mesh_nodes[0];
            let mut anims = Vec::with_capacity(edit.weight_clips.len());
            for (name, t) in &edit.weight_clips {
                let mut out = vec![0.0f32; 3 * target_count];
                out[target_count + t] = 1.0;
                out[2 * target_count + t] = 1.0;
                let output = b.f32_elements_with(&out, 1, json!({}));
                anims.push(json!({
                    "name": name,
                    "samplers": [{"input": input, "output": output, "interpolation": "LINEAR"}],
                    "channels": [{"sampler": 0, "target": {"node": node, "path": "weights"}}],
                }));
            }
            let list = doc.as_object_mut().map(|d| d.entry("animations").or_insert_with(|| json!([])));
            if let Some(Value::Array(list)) = list {
                list.extend(anims);
            }
        }
        // 6. Asset, buffers.
        let asset =
            doc.as_object_mut().map(|d| d.entry("asset").or_insert_with(|| json!({"version": "2.0"})));
        if let Some(Value::Object(asset)) = asset {
            asset.insert("generator".into(), json!(concat!("fatpad-gltf ", env!("CARGO_PKG_VERSION"))));
            if !asset.contains_key("copyright") {
                if let Some(c) = &edit.default_copyright {
                    asset.insert("copyright".into(), json!(c));
                }
            }
        }
        if quantised_any {
            for key in ["extensionsUsed", "extensionsRequired"] {
                let list = doc.as_object_mut().map(|d| d.entry(key).or_insert_with(|| json!([])));
                if let Some(Value::Array(list)) = list {
                    if !list.iter().any(|e| e == MESH_QUANTIZATION) {
                        list.push(json!(MESH_QUANTIZATION));
                    }
                }
            }
        }
        let Buffers { bin, views, accessors } = b;
        let o = doc.as_object_mut().ok_or_else(|| edit_error(mi, "the document is not an object"))?;
        o.insert("accessors".into(), json!(accessors));
        o.insert("bufferViews".into(), json!(views));
        o.insert("buffers".into(), json!([{"byteLength": bin.len()}]));
        let glb = assemble_glb(doc.to_string().as_bytes(), Some(&bin)).map_err(DocumentError::from)?;
        Ok(Written { glb, dropped_extensions })
    }

    /// [`SourceDocument::write_glb_with`] keeping the edited mesh's `extras.fatpad`
    /// unchanged only when it holds no accessor index (a face's `units`/`source`);
    /// a rig's or a face's accessor references are removed.
    pub fn write_glb(&self, edit: &MeshEdit) -> Result<Written, DocumentError> {
        let kept = self
            .json
            .pointer(&format!("/meshes/{}/extras/fatpad", edit.mesh))
            .and_then(Value::as_object)
            .map(|f| {
                let mut f = f.clone();
                for key in [
                    "schema",
                    "renderToWelded",
                    "baseVertexAccessor",
                    "pads",
                    "handles",
                    "cages",
                    "coordinates",
                    "fingerprint",
                    "weldedVertexCount",
                ] {
                    f.remove(key);
                }
                Value::Object(f)
            })
            .filter(|f| f.as_object().is_some_and(|o| !o.is_empty()));
        self.write_glb_with(edit, |_| Ok::<_, DocumentError>(kept))
    }
}

/// A `.glb` as `.gltf` JSON with its BIN chunk in a data URI (`buffers[0]`).
pub fn glb_to_embedded_gltf(glb_bytes: &[u8]) -> Result<String, DocumentError> {
    let chunks = glb::split(glb_bytes)?;
    let mut doc: Value = serde_json::from_slice(chunks.json)
        .map_err(|source| DocumentError::Import(ImportError::InvalidJson { source }))?;
    if let Some(bin) = chunks.bin {
        let len = doc.pointer("/buffers/0/byteLength").and_then(index_of).unwrap_or(bin.len()).min(bin.len());
        doc["buffers"][0]["uri"] = json!(crate::encode_data_uri(&bin[..len]));
    }
    Ok(doc.to_string())
}
