//! `fatpad bake`: a face of the HM08 topology plus a fat pad template → a rigged face.
//!
//! The face must carry its base.obj vertex map (`mesh.extras.fatpad.baseVertexAccessor`,
//! written by `fatpad face`), which is how a template keyed by base.obj indices
//! finds its vertices on any face of the topology.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use fatpad_core::cage::CageRegion;
use fatpad_core::rig::{bake, BakeParams, BakeStage, HandleSpec, PadSpec, Rig};
use fatpad_core::{DVec3, TriMesh};
use fatpad_gltf::ImportedMesh;

use crate::template::{CageSide, Template};

/// A face ready to bake: its file, its topological mesh, its base.obj map.
pub struct FaceInput {
    /// The imported file.
    pub mesh: ImportedMesh,
    /// For each render (file) vertex, its HM08 base.obj vertex.
    pub base_vertex: Vec<u32>,
    /// The face's morph targets (the reference expressions `fatpad face` stores):
    /// a name (`mesh.extras.targetNames`) and an offset per render vertex, metres.
    /// The bake carries them into the rig file unchanged.
    pub targets: Vec<(String, Vec<DVec3>)>,
}

/// Reads a face file, its base.obj vertex map and its morph targets.
pub fn load_face(path: &Path) -> Result<FaceInput> {
    let mesh = fatpad_gltf::load_mesh(path).with_context(|| format!("cannot read {}", path.display()))?;
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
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
    resolve: &dyn Fn(&str) -> Option<Vec<u8>>,
    path: &Path,
) -> Result<FaceInput> {
    let base_vertex = base_vertex_map(path, &mesh, bytes, resolve)?;
    let targets = morph_targets(path, &mesh, bytes, resolve)?;
    Ok(FaceInput { mesh, base_vertex, targets })
}

/// The morph targets of the face's (single) primitive, mapped to render vertices,
/// named by `mesh.extras.targetNames` (else `target <i>`). Sparse accessors are
/// applied by the reader.
fn morph_targets(
    path: &Path,
    mesh: &ImportedMesh,
    bytes: &[u8],
    resolve: &dyn Fn(&str) -> Option<Vec<u8>>,
) -> Result<Vec<(String, Vec<DVec3>)>> {
    if mesh.format == fatpad_gltf::MeshFormat::Obj {
        return Ok(Vec::new());
    }
    let asset = fatpad_gltf::GltfAsset::parse(bytes, resolve)?;
    let Some(gltf_mesh) = asset.root().meshes.first() else { return Ok(Vec::new()) };
    let with_targets: Vec<_> =
        gltf_mesh.primitives.iter().filter_map(|p| p.targets.as_ref().filter(|t| !t.is_empty())).collect();
    let Some(targets) = with_targets.first() else { return Ok(Vec::new()) };
    if gltf_mesh.primitives.len() != 1 {
        bail!("{}: morph targets are read from single-primitive faces only", path.display());
    }
    let names = mesh.extras.as_ref().and_then(|e| e.get("targetNames")).and_then(|n| n.as_array());
    let files = mesh.file_positions.len();
    let mut out = Vec::with_capacity(targets.len());
    for (t, target) in targets.iter().enumerate() {
        let name = names
            .and_then(|n| n.get(t))
            .and_then(|n| n.as_str())
            .map_or_else(|| format!("target {t}"), str::to_string);
        let per_file = match target.positions {
            None => vec![DVec3::ZERO; files],
            Some(index) => {
                let data = asset
                    .read_accessor(index.value())
                    .with_context(|| format!("{}: morph target `{name}`", path.display()))?;
                if data.count != files || data.components != 3 {
                    bail!(
                        "{}: morph target `{name}` has {}×{} values for {files} vertices",
                        path.display(),
                        data.count,
                        data.components
                    );
                }
                data.values.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])).collect()
            }
        };
        if per_file.iter().any(|d| !d.is_finite()) {
            bail!("{}: morph target `{name}` has a non-finite offset", path.display());
        }
        let per_render = mesh.render.file_vertex.iter().map(|&f| per_file[f as usize]).collect();
        out.push((name, per_render));
    }
    Ok(out)
}

fn base_vertex_map(
    path: &Path,
    mesh: &ImportedMesh,
    bytes: &[u8],
    resolve: &dyn Fn(&str) -> Option<Vec<u8>>,
) -> Result<Vec<u32>> {
    let accessor = mesh
        .extras
        .as_ref()
        .and_then(|e| e.pointer("/fatpad/baseVertexAccessor"))
        .and_then(|v| v.as_u64())
        .with_context(|| {
            format!(
                "{} has no base.obj vertex map (mesh.extras.fatpad.baseVertexAccessor): make faces with `fatpad face`",
                path.display()
            )
        })?;
    let asset = fatpad_gltf::GltfAsset::parse(bytes, resolve)?;
    let data = asset.read_accessor(accessor as usize)?;
    if data.count != mesh.file_positions.len() || data.components != 1 {
        bail!(
            "{}: base vertex accessor {accessor} has {}×{} values for {} vertices",
            path.display(),
            data.count,
            data.components,
            mesh.file_positions.len()
        );
    }
    Ok(data.values.iter().map(|&v| v as u32).collect())
}

/// The template mapped onto the face's welded vertices, as the core's pad specification.
pub fn pad_specs(face: &FaceInput, template: &Template) -> Result<Vec<PadSpec>> {
    let mut base_to_welded = HashMap::new();
    for (r, &b) in face.base_vertex.iter().enumerate() {
        base_to_welded.insert(b, face.mesh.welded.original_to_welded[r]);
    }
    let mapped = template.to_face(&base_to_welded)?;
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
    let started = Instant::now();
    let rig = bake(mesh, &specs, params, &mut |stage, done, total| bar.update(stage, done, total))?;
    bar.finish(started.elapsed().as_secs_f64());
    Ok(rig)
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

    pub(crate) fn finish(&self, seconds: f64) {
        self.bar.finish_and_clear();
        eprintln!("baked in {seconds:.2} s");
    }
}
