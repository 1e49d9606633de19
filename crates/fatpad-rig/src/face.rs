//! Faces and heads from bytes: a face of the HM08 topology with its base.obj vertex map
//! (what `fatpad bake` and the template side of `fatpad rig` read), the head a user
//! brings (any glTF or OBJ), and the template's pads on a face's welded vertices.

use std::collections::HashMap;

use fatpad_core::cage::CageRegion;
use fatpad_core::rig::{HandleSpec, PadSpec, SkinPoint};
use fatpad_core::DVec3;
use fatpad_gltf::{External, ImportedMesh, MeshSelector, SourceDocument};

use crate::template::{CageSide, Template};
use crate::RigError;

/// A face ready to bake: its file, its topological mesh, its base.obj map.
pub struct FaceInput {
    /// The imported file (its first mesh).
    pub mesh: ImportedMesh,
    /// For each render (file) vertex, its HM08 base.obj vertex.
    pub base_vertex: Vec<u32>,
    /// The face's morph targets (the expression units), an offset per render vertex.
    pub targets: Vec<(String, Vec<DVec3>)>,
    /// The whole source document, which the rig file keeps.
    pub document: SourceDocument,
}

/// A face from the bytes of a self-contained `.glb` (the default face); `label` names
/// it in messages.
pub fn load_face_bytes(bytes: &[u8], label: &str) -> Result<FaceInput, RigError> {
    let mesh = fatpad_gltf::read_gltf(bytes, &fatpad_gltf::no_external, MeshSelector::First)
        .map_err(|source| RigError::Import { label: label.into(), source })?;
    face_from(mesh, bytes, &fatpad_gltf::no_external, label)
}

/// A face from its imported first mesh and its file's bytes (`resolve` loads the
/// buffers and images a `.gltf` names): the base.obj map, the targets, the document.
pub fn face_from(
    mesh: ImportedMesh,
    bytes: &[u8],
    resolve: &External<'_>,
    label: &str,
) -> Result<FaceInput, RigError> {
    let asset = fatpad_gltf::GltfAsset::parse(bytes, resolve)
        .map_err(|source| RigError::Import { label: label.into(), source })?;
    let base_vertex = fatpad_gltf::rig::read_base_vertex_map(&asset, &mesh, 0)
        .map_err(|source| RigError::RigFile { label: label.into(), what: "the base.obj vertex map", source })?
        .ok_or_else(|| RigError::NoBaseVertexMap { label: label.into() })?;
    let targets =
        fatpad_gltf::rig::read_targets(&asset, 0, mesh.extras.as_ref(), mesh.render.file_vertex.len())
            .map_err(|source| RigError::RigFile { label: label.into(), what: "morph targets", source })?;
    let document = SourceDocument::parse(bytes, resolve)
        .map_err(|source| RigError::Document { label: label.into(), source })?;
    Ok(FaceInput { mesh, base_vertex, targets, document })
}

/// The template mapped onto the face's welded vertices, as the core's pad specification.
pub fn pad_specs(face: &FaceInput, template: &Template) -> Result<Vec<PadSpec>, RigError> {
    let mut base_to_welded = HashMap::new();
    for (r, &b) in face.base_vertex.iter().enumerate() {
        base_to_welded.insert(b, face.mesh.welded.original_to_welded[r]);
    }
    let mapped = template.to_face(&base_to_welded)?;
    mapped.check_sides(&face.mesh.welded.mesh.positions)?;
    Ok(mapped
        .pads
        .iter()
        .map(|p| PadSpec {
            name: p.name.clone(),
            cage: match p.cage {
                CageSide::Upper => CageRegion::Upper,
                CageSide::Lower => CageRegion::Lower,
            },
            vertices: p.vertices.clone(),
            movable_border: p.movable_border.clone(),
            handles: p
                .handles
                .iter()
                .map(|h| HandleSpec {
                    name: h.name.clone(),
                    point: SkinPoint::vertex(h.vertex),
                    twin: Some(h.twin.clone()),
                })
                .collect(),
        })
        .collect())
}

/// The head a user brings: the mesh to rig and, for a glTF, the whole document it came
/// from, which the rig file is written into ([`crate::rig_glb`]: every other mesh, node,
/// material, texture and animation kept).
pub struct Head {
    /// The mesh to rig.
    pub mesh: ImportedMesh,
    /// Its label: its name, else `#index`, else `obj`.
    pub name: String,
    /// The file's label, for messages.
    pub file: String,
    /// The glTF document and the mesh's index in it; `None` for an OBJ.
    pub document: Option<(SourceDocument, usize)>,
    /// Every mesh of the file that reads as triangles, in file order (the page's mesh
    /// choice); an OBJ's one mesh.
    pub meshes: Vec<MeshChoice>,
}

/// A mesh of a head's file that could be the face: what the page's rig panel lists.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshChoice {
    /// Its index in the file's `meshes` (0 for an OBJ).
    pub index: usize,
    /// Its name, else `#index` (an OBJ's: its object name, else `obj`).
    pub name: String,
    /// Its triangles, welded (what the default pick compares).
    pub triangles: usize,
}

/// Which mesh of a glTF file is the face.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadMesh<'a> {
    /// The mesh with the most triangles (the first of equals).
    Largest,
    /// The first mesh with this name (`fatpad rig --mesh NAME`).
    Name(&'a str),
    /// The mesh at this index of the file's `meshes` (the page's choice).
    Index(usize),
}

/// The head to rig from a file's bytes: `.glb`, `.gltf` (its other files through
/// `resolve`) or `.obj` (by content, else by `extension`). `mesh` picks a glTF mesh by
/// name; otherwise the one with the most triangles. `label` names the file in messages.
pub fn load_head(
    bytes: &[u8],
    extension: Option<&str>,
    resolve: &External<'_>,
    mesh: Option<&str>,
    label: &str,
) -> Result<Head, RigError> {
    let pick = mesh.map_or(HeadMesh::Largest, HeadMesh::Name);
    load_head_mesh(bytes, extension, resolve, pick, label)
}

/// [`load_head`] with the face picked by [`HeadMesh`] (an OBJ has one mesh: only
/// [`HeadMesh::Largest`] or index 0).
pub fn load_head_mesh(
    bytes: &[u8],
    extension: Option<&str>,
    resolve: &External<'_>,
    pick: HeadMesh<'_>,
    label: &str,
) -> Result<Head, RigError> {
    let is_gltf = fatpad_gltf::is_gltf_file(bytes, extension)
        .ok_or_else(|| RigError::NotAModel { label: label.into() })?;
    let import = |source| RigError::Import { label: label.into(), source };
    let mesh_error = |source| RigError::Mesh { label: label.into(), source };
    if !is_gltf {
        match pick {
            HeadMesh::Largest | HeadMesh::Index(0) => {}
            _ => return Err(RigError::MeshNameOnObj { label: label.into() }),
        }
        let m = fatpad_gltf::read_obj(&String::from_utf8_lossy(bytes)).map_err(import)?;
        let name = m.name.clone().unwrap_or_else(|| "obj".into());
        let meshes =
            vec![MeshChoice { index: 0, name: name.clone(), triangles: m.welded.mesh.triangles.len() }];
        return Ok(Head { mesh: m, name, file: label.into(), document: None, meshes });
    }
    let asset = fatpad_gltf::GltfAsset::parse(bytes, resolve).map_err(import)?;
    let wanted = match pick {
        HeadMesh::Largest => None,
        HeadMesh::Name(n) => Some(asset.mesh_index(&MeshSelector::Name(n.to_string())).map_err(mesh_error)?),
        HeadMesh::Index(i) => Some(asset.mesh_index(&MeshSelector::Index(i)).map_err(mesh_error)?),
    };
    let label_of = |m: &ImportedMesh, i: usize| m.name.clone().unwrap_or_else(|| format!("#{i}"));
    let mut meshes = Vec::new();
    let mut best: Option<(ImportedMesh, usize)> = None;
    let mut last_error = None;
    for i in 0..asset.root().meshes.len() {
        match asset.import_mesh(&MeshSelector::Index(i)) {
            Ok(m) => {
                let triangles = m.welded.mesh.triangles.len();
                meshes.push(MeshChoice { index: i, name: label_of(&m, i), triangles });
                let better = match wanted {
                    Some(w) => w == i,
                    None => best.as_ref().is_none_or(|(b, _)| triangles > b.welded.mesh.triangles.len()),
                };
                if better {
                    best = Some((m, i));
                }
            }
            Err(e) if wanted == Some(i) => return Err(mesh_error(e)),
            Err(e) => last_error = Some(e),
        }
    }
    match best {
        Some((m, i)) => {
            let name = match pick {
                HeadMesh::Name(n) => n.to_string(),
                _ => label_of(&m, i),
            };
            let document = SourceDocument::parse(bytes, resolve)
                .map_err(|source| RigError::Document { label: label.into(), source })?;
            Ok(Head { mesh: m, name, file: label.into(), document: Some((document, i)), meshes })
        }
        None => match last_error {
            Some(e) => Err(import(e)),
            None => Err(RigError::NoMesh { label: label.into() }),
        },
    }
}
