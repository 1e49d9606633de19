//! `fatpad bake`: a face of the HM08 topology plus a fat pad template → a rigged face.
//!
//! The face must carry its base.obj vertex map: the vertex attribute
//! `_FATPAD_BASE_VERTEX` (rig files of schema 2, and what survives Blender with
//! `export_attributes=True`) or `mesh.extras.fatpad.baseVertexAccessor` (written by
//! `fatpad face`). That map is how a template keyed by base.obj indices finds its
//! vertices on any face of the topology. The rig is written into the face's own
//! document (materials, names, morph targets and the rest kept).

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result};
use fatpad_core::cage::CageRegion;
use fatpad_core::rig::{bake, BakeParams, BakeStage, HandleSpec, PadSpec, Rig};
use fatpad_core::{DVec3, TriMesh};
use fatpad_gltf::{ImportedMesh, SourceDocument};

use crate::template::{CageSide, Template};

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

/// Reads a face file (.glb or .gltf), its base.obj vertex map and its document.
pub fn load_face(path: &Path) -> Result<FaceInput> {
    let mesh = fatpad_gltf::load_mesh(path).with_context(|| format!("cannot read {}", path.display()))?;
    if mesh.format == fatpad_gltf::MeshFormat::Obj {
        anyhow::bail!(
            "{}: an OBJ has no base.obj vertex map: bake a face made by `fatpad face`",
            path.display()
        );
    }
    let bytes = fatpad_gltf::read_model_file(path)?;
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let resolve = move |uri: &str| fatpad_gltf::file_resolver(&base, uri);
    face_from(mesh, &bytes, &resolve, path)
}

/// A face from the bytes of a self-contained `.glb` (the built-in default face);
/// `label` names it in messages.
pub fn load_face_bytes(bytes: &[u8], label: &Path) -> Result<FaceInput> {
    let mesh = fatpad_gltf::read_gltf(bytes, &fatpad_gltf::no_external, fatpad_gltf::MeshSelector::First)
        .with_context(|| format!("cannot read {}", label.display()))?;
    face_from(mesh, bytes, &fatpad_gltf::no_external, label)
}

fn face_from(
    mesh: ImportedMesh,
    bytes: &[u8],
    resolve: &fatpad_gltf::External<'_>,
    path: &Path,
) -> Result<FaceInput> {
    let asset = fatpad_gltf::GltfAsset::parse(bytes, resolve)?;
    let base_vertex = fatpad_gltf::rig::read_base_vertex_map(&asset, &mesh, 0)
        .with_context(|| format!("{}: the base.obj vertex map", path.display()))?
        .with_context(|| {
            format!(
                "{} has no base.obj vertex map (attribute _FATPAD_BASE_VERTEX or mesh.extras.fatpad.baseVertexAccessor): make faces with `fatpad face`",
                path.display()
            )
        })?;
    let targets =
        fatpad_gltf::rig::read_targets(&asset, 0, mesh.extras.as_ref(), mesh.render.file_vertex.len())
            .with_context(|| format!("{}: morph targets", path.display()))?;
    let document =
        SourceDocument::parse(bytes, resolve).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(FaceInput { mesh, base_vertex, targets, document })
}

/// The template mapped onto the face's welded vertices, as the core's pad specification.
pub fn pad_specs(face: &FaceInput, template: &Template) -> Result<Vec<PadSpec>> {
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
                .map(|h| HandleSpec { name: h.name.clone(), vertex: h.vertex, twin: Some(h.twin.clone()) })
                .collect(),
        })
        .collect())
}

/// Bakes the rig of a face, with a progress bar on stderr when it is a terminal.
pub fn bake_face(face: &FaceInput, template: &Template, params: &BakeParams) -> Result<Rig> {
    let specs = pad_specs(face, template)?;
    let mesh: &TriMesh = &face.mesh.welded.mesh;
    let bar = Progress::new();
    let rig = bake(mesh, &specs, params, &mut |stage, done, total| bar.update(stage, done, total));
    bar.finish();
    Ok(rig?)
}

/// A terminal progress bar (indicatif), silent when stderr is not a terminal.
pub(crate) struct Progress {
    bar: indicatif::ProgressBar,
}

impl Progress {
    pub(crate) fn new() -> Self {
        use std::io::IsTerminal;
        let bar = if std::io::stderr().is_terminal() {
            indicatif::ProgressBar::new(1)
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        Self { bar }
    }

    pub(crate) fn update(&self, stage: BakeStage, done: usize, total: usize) {
        let msg = match stage {
            BakeStage::Cages => "cages",
            BakeStage::Weights => "weights",
            BakeStage::Coordinates => "coordinates",
        };
        self.stage(msg, done, total);
    }

    /// Any named stage, `done` of `total` steps.
    pub(crate) fn stage(&self, msg: &'static str, done: usize, total: usize) {
        self.bar.set_message(msg);
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
    }

    /// Removes the bar.
    pub(crate) fn clear(&self) {
        self.bar.finish_and_clear();
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// After the rig is written: the bake time on stderr, for a terminal only (a
/// failure prints its one error line and nothing else).
pub fn report_time(seconds: f64) {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        eprintln!("baked in {seconds:.2} s");
    }
}
