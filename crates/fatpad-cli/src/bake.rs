//! `fatpad bake`: a face of the HM08 topology plus a fat pad template → a rigged face.
//!
//! The face must carry its base.obj vertex map: the vertex attribute
//! `_FATPAD_BASE_VERTEX` (rig files of schema 2, and what survives Blender with
//! `export_attributes=True`) or `mesh.extras.fatpad.baseVertexAccessor` (written by
//! `fatpad face`). That map is how a template keyed by base.obj indices finds its
//! vertices on any face of the topology. The rig is written into the face's own
//! document (materials, names, morph targets and the rest kept).

use std::path::Path;

use anyhow::{Context, Result};
use fatpad_core::rig::{bake, BakeParams, BakeStage, Rig};
use fatpad_core::TriMesh;

pub use fatpad_rig::{pad_specs, FaceInput};

use crate::template::Template;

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
    Ok(fatpad_rig::face_from(mesh, &bytes, &resolve, &path.display().to_string())?)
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

    pub(crate) fn finish(&self) {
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

/// The jaw of a face of the HM08 topology (docs/design.md, "The jaw"): its pivot and chin
/// from the template's landmarks `earTopLeft`, `earTopRight` and `chin`
/// (`public/templates/hm08/landmarks.json`, by base.obj vertex), found on the face through
/// its base.obj vertex map (`base_vertex` and `render_to_welded` per render vertex).
pub fn jaw_spec(
    rig: &Rig,
    base_vertex: &[u32],
    render_to_welded: &[u32],
) -> Result<fatpad_core::rig::JawSpec> {
    let doc: serde_json::Value = serde_json::from_str(crate::rig_cmd::LANDMARKS_JSON)?;
    let welded = |name: &str| -> Result<u32> {
        let base = doc["landmarks"]
            .as_array()
            .and_then(|l| l.iter().find(|l| l["name"] == name))
            .and_then(|l| l["baseVertex"].as_u64())
            .with_context(|| format!("the template's landmarks have no `{name}`"))?;
        let r = base_vertex
            .iter()
            .position(|&b| u64::from(b) == base)
            .with_context(|| format!("landmark `{name}` (base vertex {base}) is not on this face"))?;
        render_to_welded.get(r).copied().context("render vertex without a welded vertex")
    };
    let (l, r, c) = (welded("earTopLeft")?, welded("earTopRight")?, welded("chin")?);
    fatpad_core::rig::JawSpec::from_landmarks(rig, l, r, c).context("a jaw landmark is not a face vertex")
}
