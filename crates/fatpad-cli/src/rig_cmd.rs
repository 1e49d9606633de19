//! `fatpad rig`: rig a head of any topology (docs/transfer.md).
//!
//! The template is the default face (built into the binary) with the fat pad
//! template. The pipeline (register, transfer, bake, map back, the report and the rig
//! file) is the `fatpad-rig` crate's, shared with the page's worker; this module reads
//! the files, draws the progress bar and prints the report.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use fatpad_core::DVec3;
use fatpad_rig::{Flow, Head, LandmarksProblem, TemplateRig};
use serde_json::{json, Value};

use crate::bake::Progress;
use crate::template::{LoadTemplate, Template};

pub use fatpad_rig::stored_frame;

/// The default face, the template every head is fitted with.
pub const DEFAULT_FACE_GLB: &[u8] = include_bytes!("../../../public/face.glb");

/// The template's landmarks (`public/templates/hm08/landmarks.json`, docs/landmarks.md).
pub const LANDMARKS_JSON: &str = include_str!("../../../public/templates/hm08/landmarks.json");

/// `fatpad rig`.
#[derive(clap::Args)]
pub struct RigArgs {
    /// The head: .glb, .gltf or .obj, any topology, any units and axes.
    pub input: PathBuf,
    /// Landmarks JSON (`{"landmarks": [{"name": …, "position": [x, y, z]}]}`, the
    /// file's frame and units; what `--json` prints). Default: found automatically.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Fat pad template (default: the bundled HM08 template).
    #[arg(long)]
    pub template: Option<PathBuf>,
    /// The glTF mesh to rig, by name (default: the largest).
    #[arg(long = "mesh")]
    pub mesh_name: Option<String>,
    /// Output rig (.glb).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The built-in default face with `template`.
pub fn template_rig(template: &Template) -> Result<TemplateRig> {
    Ok(TemplateRig::new(DEFAULT_FACE_GLB, "built-in public/face.glb", template, LANDMARKS_JSON)?)
}

/// Reads `{"landmarks": [{"name": …, "position": [x, y, z]}]}`.
pub fn read_landmarks(path: &Path) -> Result<Vec<(String, DVec3)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    fatpad_rig::parse_landmarks(&text).map_err(|e| match e {
        LandmarksProblem::NotJson => anyhow::anyhow!("{}: not JSON", path.display()),
        LandmarksProblem::Shape => anyhow::anyhow!(
            r#"{}: expected {{"landmarks": [{{"name": …, "position": [x, y, z]}}]}}"#,
            path.display()
        ),
        LandmarksProblem::Landmark(m) => anyhow::anyhow!("in {}: {m}", path.display()),
    })
}

/// The head mesh of a file: `--mesh NAME`, else the glTF mesh with the most triangles;
/// with its document (a glTF), which the rig file is written into.
pub fn load_head(path: &Path, name: Option<&str>) -> Result<Head> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let ext = path.extension().and_then(|e| e.to_str());
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let resolve = move |uri: &str| fatpad_gltf::file_resolver(&base, uri);
    Ok(fatpad_rig::load_head(&bytes, ext, &resolve, name, &path.display().to_string())?)
}

/// `fatpad rig`.
pub fn run(args: &RigArgs, out: &mut impl Write) -> Result<()> {
    let started = Instant::now();
    let template = match &args.template {
        Some(p) => Template::load(p)?,
        None => Template::hm08()?,
    };
    let template = template_rig(&template)?;
    let landmarks = args.landmarks.as_deref().map(read_landmarks).transpose()?;
    let head = load_head(&args.input, args.mesh_name.as_deref())?;
    let bar = Progress::new();
    let result = fatpad_rig::rig_head(&template, &head.mesh, landmarks.as_deref(), &mut |p| {
        bar.stage(p.stage.label(), p.done, p.total);
        Flow::Continue
    });
    bar.clear();
    let r = result.map_err(|e| not_the_face(e, &head, args.mesh_name.is_some()))?;
    let report = fatpad_rig::report_json(
        &args.input.display().to_string(),
        &head.name,
        &args.output.display().to_string(),
        &head.mesh,
        &r,
        started.elapsed().as_secs_f64(),
    );
    let written = fatpad_rig::rig_glb(&head, &r, &report)?;
    crate::output::warn_dropped(&written.dropped_extensions);
    let bytes = written.glb;
    std::fs::write(&args.output, &bytes)
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    if args.json {
        let mut report = report;
        report["bytes"] = json!(bytes.len());
        writeln!(out, "{report}")?;
    } else {
        for line in report_lines(&report, bytes.len()) {
            writeln!(out, "{line}")?;
        }
    }
    Ok(())
}

/// A rig that failed on the mesh picked by default (the one with the most triangles) of
/// a file with several: the error says so and names the meshes, for `--mesh`.
fn not_the_face(e: fatpad_rig::RigError, head: &Head, named: bool) -> anyhow::Error {
    use fatpad_rig::RigError as E;
    let names: Vec<String> = head
        .document
        .as_ref()
        .and_then(|(d, _)| d.json().get("meshes").and_then(Value::as_array).cloned())
        .unwrap_or_default()
        .iter()
        .enumerate()
        .map(|(i, m)| m.get("name").and_then(Value::as_str).map_or_else(|| format!("#{i}"), str::to_string))
        .collect();
    if named || names.len() < 2 || !matches!(e, E::Register(_) | E::Transfer(_) | E::Bake(_)) {
        return e.into();
    }
    anyhow::anyhow!(
        "mesh `{}` (the one with the most triangles of {}: {}) did not rig as a face: {e}; name the face with --mesh NAME",
        head.name,
        names.len(),
        names.join(", ")
    )
}

fn report_lines(report: &Value, bytes: usize) -> Vec<String> {
    let mut lines = vec![format!(
        "{}: mesh {} ({} vertices) rigged in {:.2} s, {} bytes",
        report["output"].as_str().unwrap_or(""),
        report["mesh"].as_str().unwrap_or(""),
        report["welded_vertices"],
        report["seconds"].as_f64().unwrap_or(0.0),
        bytes
    )];
    lines.push(format!(
        "fit         residual {:.2} mm RMS, {:.2} mm max",
        report["residual_rms_mm"].as_f64().unwrap_or(f64::NAN),
        report["residual_max_mm"].as_f64().unwrap_or(f64::NAN)
    ));
    let lm = report["landmarks"].as_array().map_or(0, Vec::len);
    lines.push(format!("landmarks   {lm}"));
    let handles = report["handles"].as_array().cloned().unwrap_or_default();
    let worst = handles.iter().filter_map(|h| h["template_distance_mm"].as_f64()).fold(0.0, f64::max);
    lines.push(format!(
        "handles     {} placed (farthest {:.2} mm from the fitted template's)",
        handles.len(),
        worst
    ));
    for p in report["pads"].as_array().cloned().unwrap_or_default() {
        let mut note = String::new();
        if p["tiny"] == true {
            note.push_str(" TINY");
        }
        if p["fused"] == true {
            note.push_str(" (opening fused: border fixed)");
        }
        lines.push(format!(
            "pad         {:<24} {:>6} vertices ({} movable){note}",
            p["name"].as_str().unwrap_or(""),
            p["vertices"],
            p["movable"]
        ));
    }
    let fused = report["fused"].as_array().map_or(0, Vec::len);
    if fused > 0 {
        lines.push(format!(
            "fused       {fused} pads lost their movable border (the mesh has no opening there)"
        ));
    }
    lines
}
