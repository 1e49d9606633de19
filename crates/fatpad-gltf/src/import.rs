//! glTF 2.0 import: `.gltf` (external or data-URI buffers) and `.glb`.

use std::borrow::Cow;
use std::cell::OnceCell;

use fatpad_core::DVec3;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;
use gltf::json::Root;

use crate::accessor::{self, type_name, AccessorData};
use crate::meshopt;
use crate::policy::{Budget, OverBudget, ResourceError};
use crate::{finish, glb, FileMesh, Group, ImportError, ImportWarning, ImportedMesh, MeshFormat};
use crate::{ImportError as E, RenderVertices};

/// Loads an external buffer by its URI as written in the file (percent-encoded,
/// relative to the document), or says why not: [`no_external`], or
/// [`crate::FileResolver`]'s policy natively.
pub type External<'a> = dyn Fn(&str) -> Result<Vec<u8>, ResourceError> + 'a;

/// Which mesh of a glTF file to import.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum MeshSelector {
    /// The first mesh of the file.
    #[default]
    First,
    /// The mesh at this index of the file's `meshes`.
    Index(usize),
    /// The first mesh with this name.
    Name(String),
}

/// Required extensions that change how geometry is stored: refused with
/// [`ImportError::Unsupported`] because the accessors alone would read wrong data.
/// (`EXT_meshopt_compression` is decoded with the `meshopt` feature: [`crate::meshopt`].)
const GEOMETRY_EXTENSIONS: &[&str] = if cfg!(feature = "meshopt") {
    &["KHR_draco_mesh_compression"]
} else {
    &["KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression"]
};

/// A parsed glTF document with lazily resolved buffers: the JSON is parsed once,
/// and buffers are loaded (glb BIN chunk, data URI or the external resolver) the
/// first time an accessor needs them.
pub struct GltfAsset<'a> {
    root: Root,
    format: MeshFormat,
    bin: Option<&'a [u8]>,
    external: &'a External<'a>,
    buffers: Vec<OnceCell<Cow<'a, [u8]>>>,
    /// Per buffer view, its meshopt compression (empty when the file uses none).
    compressed: Vec<Option<meshopt::Compressed>>,
    /// The decoded bytes of compressed views, once read.
    decoded: Vec<OnceCell<Vec<u8>>>,
    budget: Budget,
}

impl std::fmt::Debug for GltfAsset<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GltfAsset")
            .field("format", &self.format)
            .field("meshes", &self.root.meshes.len())
            .field("buffers", &self.root.buffers.len())
            .finish_non_exhaustive()
    }
}

/// An external-buffer resolver that finds nothing: for `.glb` and data-URI files.
pub fn no_external(uri: &str) -> Result<Vec<u8>, ResourceError> {
    Err(ResourceError::NotAvailable { uri: uri.to_string() })
}

impl OverBudget {
    fn error(self, what: String) -> ImportError {
        E::OverBudget { what, used: self.used, asked: self.asked, budget: self.budget }
    }
}

impl<'a> GltfAsset<'a> {
    /// Parses a `.glb` (recognised by its magic) or a `.gltf` JSON document.
    /// `external` loads a buffer's URI as written in the file (percent-encoded,
    /// relative to the document); it is only called for buffers an accessor reads.
    ///
    /// Everything decoded from it afterwards is charged to one decode budget
    /// ([`crate::policy`]), sized by `bytes.len()` plus the external buffers loaded.
    pub fn parse(bytes: &'a [u8], external: &'a External<'a>) -> Result<Self, ImportError> {
        let (format, json, bin) = if bytes.starts_with(glb::MAGIC) {
            let chunks = glb::split(bytes)?;
            (MeshFormat::Glb, chunks.json, chunks.bin)
        } else {
            (MeshFormat::Gltf, bytes, None)
        };
        let json = json.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(json);
        // Some writers pad the JSON chunk with NULs instead of spaces.
        let end = json.iter().rposition(|&b| b != 0 && !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
        let root: Root = serde_json::from_slice(&json[..end]).map_err(|source| E::InvalidJson { source })?;
        if !root.asset.version.starts_with("2.") {
            return Err(E::Unsupported { what: format!("glTF version {}", root.asset.version) });
        }
        if let Some(ext) = root.extensions_required.iter().find(|e| GEOMETRY_EXTENSIONS.contains(&e.as_str()))
        {
            return Err(E::Unsupported {
                what: format!(
                    "required extension {ext} (compressed geometry: decompress it first with \
                     `npx @gltf-transform/cli copy IN.glb OUT.glb`)"
                ),
            });
        }
        let buffers = root.buffers.iter().map(|_| OnceCell::new()).collect();
        // The `gltf` crate drops unknown view extensions: read them from the JSON again, only
        // for files that declare meshopt compression.
        let compressed = if cfg!(feature = "meshopt")
            && root.extensions_used.iter().any(|e| meshopt::EXTENSIONS.contains(&e.as_str()))
        {
            let doc: serde_json::Value =
                serde_json::from_slice(&json[..end]).map_err(|source| E::InvalidJson { source })?;
            meshopt::views_of(&doc)?
        } else {
            Vec::new()
        };
        let decoded = compressed.iter().map(|_| OnceCell::new()).collect();
        Ok(Self {
            root,
            format,
            bin,
            external,
            buffers,
            compressed,
            decoded,
            budget: Budget::new(bytes.len()),
        })
    }

    /// The glTF document (the `gltf` crate's JSON model), for readers of extras.
    pub fn root(&self) -> &Root {
        &self.root
    }

    /// `Glb` or `Gltf`.
    pub fn format(&self) -> MeshFormat {
        self.format
    }

    /// The bytes of buffer `index`, truncated to its `byteLength`; `from` names the
    /// referring element for the error if the buffer does not exist.
    pub(crate) fn buffer(&self, index: usize, from: &str) -> Result<&[u8], ImportError> {
        let (Some(b), Some(cell)) = (self.root.buffers.get(index), self.buffers.get(index)) else {
            return Err(E::BrokenReference {
                from: from.to_string(),
                kind: "buffer",
                index,
                count: self.root.buffers.len(),
            });
        };
        if let Some(data) = cell.get() {
            return Ok(data);
        }
        let data: Cow<'a, [u8]> = match &b.uri {
            None => Cow::Borrowed(self.bin.ok_or(E::MissingBuffer { buffer: index, uri: None })?),
            Some(uri) => match glb::decode_data_uri(uri) {
                Some(Ok(d)) => Cow::Owned(d),
                Some(Err(reason)) => return Err(E::InvalidBufferUri { buffer: index, reason }),
                None => {
                    let d = (self.external)(uri).map_err(|source| E::Resource { buffer: index, source })?;
                    self.budget.add_input(d.len());
                    Cow::Owned(d)
                }
            },
        };
        let declared = b.byte_length.0;
        let declared_len = match usize::try_from(declared) {
            Ok(d) if d <= data.len() => d,
            _ => return Err(E::BufferTooShort { buffer: index, declared, actual: data.len() }),
        };
        let data = match data {
            Cow::Borrowed(d) => Cow::Borrowed(&d[..declared_len]),
            Cow::Owned(mut d) => {
                d.truncate(declared_len);
                Cow::Owned(d)
            }
        };
        Ok(cell.get_or_init(|| data))
    }

    /// The decoded bytes of buffer view `view` when it is meshopt-compressed (decoded once,
    /// charged to the decode budget first), `None` for a plain view.
    pub(crate) fn decoded_view(&self, view: usize) -> Result<Option<&[u8]>, ImportError> {
        let (Some(Some(c)), Some(cell)) = (self.compressed.get(view), self.decoded.get(view)) else {
            return Ok(None);
        };
        if let Some(data) = cell.get() {
            return Ok(Some(data));
        }
        let cost = c
            .decode_cost()
            .ok_or_else(|| E::Compressed { view, reason: "count × byteStride overflows".into() })?;
        self.charge(cost as u64, || format!("buffer view {view} (decoded)"))?;
        let buffer = self.buffer(c.buffer, &format!("buffer view {view}'s compressed data"))?;
        let data =
            c.offset.checked_add(c.length).and_then(|end| buffer.get(c.offset..end)).ok_or_else(|| {
                E::Compressed {
                    view,
                    reason: format!(
                    "its compressed bytes (offset {}, length {}) run past the end of buffer {} ({} bytes)",
                    c.offset,
                    c.length,
                    c.buffer,
                    buffer.len()
                ),
                }
            })?;
        let out = meshopt::decode(view, c, data)?;
        Ok(Some(cell.get_or_init(|| out)))
    }

    /// Reads accessor `index` as f64 values. `from` names the referring element
    /// for the error when the accessor does not exist.
    pub(crate) fn read_accessor_from(&self, index: usize, from: &str) -> Result<AccessorData, ImportError> {
        accessor::read_accessor(self, index, from)
    }

    /// Reads accessor `index` (see [`AccessorData`]): for attributes, indices, and the
    /// rig's arrays referenced from extras. Charged to the file's decode budget.
    pub fn read_accessor(&self, index: usize) -> Result<AccessorData, ImportError> {
        self.read_accessor_from(index, "the caller")
    }

    /// The declared type of accessor `index`, if it exists and is valid.
    pub(crate) fn accessor_type(&self, index: usize) -> Option<(Type, ComponentType, bool)> {
        accessor::accessor_type(&self.root, index)
    }

    /// Charges `bytes` of assembled data (`what` names it) to the decode budget.
    pub(crate) fn charge(&self, bytes: u64, what: impl FnOnce() -> String) -> Result<(), ImportError> {
        self.budget.charge(bytes).map_err(|o| o.error(what()))
    }

    /// Bytes charged to the decode budget so far.
    pub fn decoded_bytes(&self) -> u64 {
        self.budget.used()
    }

    /// The index of the mesh `selector` picks.
    pub fn mesh_index(&self, selector: &MeshSelector) -> Result<usize, ImportError> {
        let meshes = &self.root.meshes;
        if meshes.is_empty() {
            return Err(E::NoMesh);
        }
        match selector {
            MeshSelector::First => Ok(0),
            MeshSelector::Index(i) if *i < meshes.len() => Ok(*i),
            MeshSelector::Index(i) => Err(E::MeshIndexOutOfRange { index: *i, count: meshes.len() }),
            MeshSelector::Name(name) => {
                meshes.iter().position(|m| m.name.as_deref() == Some(name)).ok_or_else(|| E::MeshNotFound {
                    name: name.clone(),
                    available: meshes
                        .iter()
                        .enumerate()
                        .map(|(i, m)| m.name.clone().unwrap_or_else(|| format!("#{i}")))
                        .collect(),
                })
            }
        }
    }

    /// Reads a vertex attribute, checking its accessor type first.
    fn attribute(
        &self,
        primitive: usize,
        prim: &gltf::json::mesh::Primitive,
        semantic: Semantic,
        name: &'static str,
        ty: Type,
    ) -> Result<Option<Vec<f64>>, ImportError> {
        let Some(index) = prim.attributes.get(&Checked::Valid(semantic)) else {
            return Ok(None);
        };
        let index = index.value();
        let from = format!("primitive {primitive} {name}");
        if let Some((t, c, _)) = self.accessor_type(index) {
            if t != ty {
                return Err(E::InvalidAccessor {
                    accessor: index,
                    reason: format!("{from} must be {}, not {}", type_name(ty), type_name(t)),
                });
            }
            if c == ComponentType::U32 {
                return Err(E::InvalidAccessor {
                    accessor: index,
                    reason: format!("{from} cannot have UNSIGNED_INT components"),
                });
            }
        }
        Ok(Some(self.read_accessor_from(index, &from)?.values))
    }

    /// Reads a primitive's index accessor as u32.
    fn indices(&self, primitive: usize, index: usize) -> Result<Vec<u32>, ImportError> {
        let from = format!("primitive {primitive} indices");
        if let Some((t, c, normalized)) = self.accessor_type(index) {
            let unsigned = matches!(c, ComponentType::U8 | ComponentType::U16 | ComponentType::U32);
            if t != Type::Scalar || !unsigned || normalized {
                return Err(E::InvalidAccessor {
                    accessor: index,
                    reason: format!("{from} must be SCALAR unsigned integers"),
                });
            }
        }
        // Unsigned integer components convert to f64 and back exactly.
        Ok(self.read_accessor_from(index, &from)?.values.into_iter().map(|v| v as u32).collect())
    }

    /// Imports the selected mesh: every triangle primitive, concatenated, then
    /// welded and validated (see the crate documentation for the rules).
    pub fn import_mesh(&self, selector: &MeshSelector) -> Result<ImportedMesh, ImportError> {
        let mesh_index = self.mesh_index(selector)?;
        let mesh = self.root.meshes.get(mesh_index).ok_or(E::NoMesh)?;
        let mut positions: Vec<DVec3> = Vec::new();
        let mut triangles: Vec<[u32; 3]> = Vec::new();
        let mut groups = Vec::new();
        let mut warnings = Vec::new();
        let mut normals: Vec<(usize, Option<Vec<f64>>)> = Vec::new();
        let mut uvs: Vec<(usize, Option<Vec<f64>>)> = Vec::new();
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            let mode = match &prim.mode {
                Checked::Valid(m) => *m,
                Checked::Invalid => {
                    return Err(E::Unsupported { what: format!("primitive {pi}: unknown mode") })
                }
            };
            let skipped = match mode {
                Mode::Points => Some("POINTS"),
                Mode::Lines => Some("LINES"),
                Mode::LineLoop => Some("LINE_LOOP"),
                Mode::LineStrip => Some("LINE_STRIP"),
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan => None,
            };
            if let Some(mode) = skipped {
                warnings.push(ImportWarning::SkippedPrimitive { primitive: pi, mode });
                continue;
            }
            let pos = self
                .attribute(pi, prim, Semantic::Positions, "POSITION", Type::Vec3)?
                .ok_or(E::MissingAttribute { primitive: pi, attribute: "POSITION" })?;
            let n = pos.len() / 3;
            // An optional attribute has one element of `width` floats per vertex.
            let same_count = |v: &Option<Vec<f64>>, attribute: &'static str, width: usize| match v {
                Some(v) if v.len() / width != n => Err(E::AttributeCountMismatch {
                    primitive: pi,
                    attribute,
                    count: v.len() / width,
                    expected: n,
                }),
                _ => Ok(()),
            };
            let nor = self.attribute(pi, prim, Semantic::Normals, "NORMAL", Type::Vec3)?;
            same_count(&nor, "NORMAL", 3)?;
            let uv = self.attribute(pi, prim, Semantic::TexCoords(0), "TEXCOORD_0", Type::Vec2)?;
            same_count(&uv, "TEXCOORD_0", 2)?;
            let offset = positions.len();
            let too_large = || E::TooLarge { what: format!("primitive {pi}: more than 2^32 vertices") };
            let n32 = u32::try_from(n).map_err(|_| too_large())?;
            let offset32 = u32::try_from(offset).ok().filter(|o| o.checked_add(n32).is_some());
            let offset32 = offset32.ok_or_else(too_large)?;
            let indices = match prim.indices {
                Some(i) => self.indices(pi, i.value())?,
                None => (0..n32).collect(),
            };
            let local = primitive_triangles(pi, mode, &indices, prim.indices.is_some())?;
            // What this primitive adds to the mesh (an accessor shared by many
            // primitives is decoded once but assembled once per primitive).
            let corners = 1 + usize::from(nor.is_some()) + usize::from(uv.is_some());
            let assembled = (n as u64 * 24).saturating_mul(corners as u64) + local.len() as u64 * 12;
            self.charge(assembled, || format!("primitive {pi}: {n} vertices, {} triangles", local.len()))?;
            for (triangle, t) in local.iter().enumerate() {
                if let Some(&index) = t.iter().find(|&&i| i >= n32) {
                    return Err(E::IndexOutOfRange { primitive: pi, triangle, index, vertex_count: n });
                }
            }
            let start = triangles.len();
            triangles.extend(local.iter().map(|t| t.map(|i| i + offset32)));
            positions.extend(pos.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])));
            if triangles.len() > start {
                groups.push(Group { name: format!("primitive {pi}"), triangles: start..triangles.len() });
            }
            normals.push((pi, nor));
            uvs.push((pi, uv));
        }
        let normals = merge_attribute(normals, "NORMAL", &mut warnings)
            .map(|v| v.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect());
        let uvs = merge_attribute(uvs, "TEXCOORD_0", &mut warnings)
            .map(|v| v.chunks_exact(2).map(|c| [c[0], c[1]]).collect());
        let extras = match &mesh.extras {
            Some(raw) => Some(serde_json::from_str(raw.get()).map_err(|source| E::InvalidJson { source })?),
            None => None,
        };
        let render = RenderVertices {
            file_vertex: (0..positions.len() as u32).collect(),
            normals,
            uvs,
            triangles: triangles.clone(),
        };
        finish(FileMesh {
            format: self.format,
            name: mesh.name.clone(),
            positions,
            triangles,
            render,
            groups,
            warnings,
            extras,
        })
    }
}

/// Concatenates an attribute over primitives if every primitive has it; drops it
/// with a warning naming the first primitive without it otherwise.
fn merge_attribute(
    per_primitive: Vec<(usize, Option<Vec<f64>>)>,
    attribute: &'static str,
    warnings: &mut Vec<ImportWarning>,
) -> Option<Vec<f64>> {
    if per_primitive.iter().all(|(_, a)| a.is_none()) {
        return None;
    }
    if let Some((pi, _)) = per_primitive.iter().find(|(_, a)| a.is_none()) {
        warnings
            .push(ImportWarning::DroppedAttribute { attribute, reason: format!("primitive {pi} has none") });
        return None;
    }
    Some(per_primitive.into_iter().flat_map(|(_, a)| a.unwrap_or_default()).collect())
}

/// Triangles of one primitive in its own vertex indices, by the glTF spec's rules
/// for each mode. Strip triangles repeating an index (strip joins) are dropped.
fn primitive_triangles(
    primitive: usize,
    mode: Mode,
    indices: &[u32],
    indexed: bool,
) -> Result<Vec<[u32; 3]>, ImportError> {
    let k = indices.len();
    let distinct = |t: &[u32; 3]| t[0] != t[1] && t[1] != t[2] && t[0] != t[2];
    Ok(match mode {
        Mode::Triangles => {
            if k % 3 != 0 {
                return Err(E::IndexCountNotMultipleOf3 {
                    primitive,
                    count: k,
                    what: if indexed { "indices" } else { "vertices" },
                });
            }
            indices.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        }
        // p_i = {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}
        Mode::TriangleStrip => (0..k.saturating_sub(2))
            .map(|i| [indices[i], indices[i + 1 + i % 2], indices[i + 2 - i % 2]])
            .filter(distinct)
            .collect(),
        // p_i = {v_{i+1}, v_{i+2}, v_0}
        Mode::TriangleFan => {
            (0..k.saturating_sub(2)).map(|i| [indices[i + 1], indices[i + 2], indices[0]]).collect()
        }
        Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip => Vec::new(),
    })
}

/// Reads one mesh from a `.glb` or `.gltf` (told apart by the glb magic).
/// `external` loads external buffers by URI as written in the file; pass
/// [`no_external`] for self-contained files.
pub fn read_gltf(
    bytes: &[u8],
    external: &External<'_>,
    mesh: MeshSelector,
) -> Result<ImportedMesh, ImportError> {
    GltfAsset::parse(bytes, external)?.import_mesh(&mesh)
}

impl accessor::Source for GltfAsset<'_> {
    fn root(&self) -> &Root {
        &self.root
    }

    fn view_bytes(&self, view: usize, accessor: usize) -> Result<(&[u8], Option<usize>), ImportError> {
        let root = &self.root;
        let v = root.buffer_views.get(view).ok_or_else(|| ImportError::BrokenReference {
            from: format!("accessor {accessor}"),
            kind: "buffer view",
            index: view,
            count: root.buffer_views.len(),
        })?;
        if let Some(data) = self.decoded_view(view)? {
            return Ok((data, v.byte_stride.map(|s| s.0)));
        }
        let buffer_index = v.buffer.value();
        let buffer = self.buffer(buffer_index, &format!("buffer view {view}"))?;
        let start = v.byte_offset.map_or(Some(0), |o| usize::try_from(o.0).ok());
        let end = start.zip(usize::try_from(v.byte_length.0).ok()).and_then(|(s, l)| s.checked_add(l));
        match (start, end) {
            (Some(start), Some(end)) if end <= buffer.len() => {
                Ok((&buffer[start..end], v.byte_stride.map(|s| s.0)))
            }
            _ => Err(ImportError::InvalidAccessor {
                accessor,
                reason: format!(
                    "buffer view {view} (offset {}, length {}) runs past the end of buffer \
                     {buffer_index} ({} bytes)",
                    v.byte_offset.map_or(0, |o| o.0),
                    v.byte_length.0,
                    buffer.len()
                ),
            }),
        }
    }

    fn charge_accessor(&self, accessor: usize, bytes: u64) -> Result<(), ImportError> {
        self.budget.charge_accessor(accessor, bytes).map_err(|o| o.error(format!("accessor {accessor}")))
    }
}
