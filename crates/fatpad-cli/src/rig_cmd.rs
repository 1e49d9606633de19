//! `fatpad rig`: rig a head of any topology (docs/transfer.md).
//!
//! The template is the default face (built into the binary) with the fat pad
//! template. Steps: register the template onto the head (its frame, then a
//! non-rigid fit), carry pads, handles, movable borders and expression units over
//! onto the head's own vertices ([`fatpad_core::transfer`]), bake there, and write the
//! rig in the file's own frame and units.
//!
//! The bake's distances (cage offsets, normal radius) are metres in the template's
//! axes (+Y up, +Z front), so the head is baked in the template's frame (the
//! registration's similarity applied to the head's vertices) and the rig is mapped
//! back ([`fatpad_core::transfer::map_rig`]): rest positions are the file's own, bit for
//! bit; cages, Green coordinates and units are moved by the similarity.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use fatpad_core::register::{register, vertices_near_boundary, Landmark, RegisterParams};
use fatpad_core::rig::{bake, BakeParams, PadSpec};
use fatpad_core::transfer::{map_rig, transfer, Similarity, TemplateFace, Transfer, TransferParams};
use fatpad_core::{DVec3, TriMesh};
use fatpad_gltf::{ImportedMesh, MeshSelector};
use serde_json::{json, Value};

use crate::bake::{load_face_bytes, pad_specs, FaceInput, Progress};
use crate::template::Template;

/// The default face, the template every head is fitted with.
pub const DEFAULT_FACE_GLB: &[u8] = include_bytes!("../../../public/face.glb");

/// A pad with fewer vertices than this is reported as tiny (the template's own minimum).
const TINY_PAD: usize = 12;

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

/// The template side: the default face's welded mesh, pads and units.
pub struct TemplateRig {
    /// The default face.
    pub face: FaceInput,
    /// Pads on its welded vertices.
    pub pads: Vec<PadSpec>,
    /// Units per welded vertex.
    pub units: Vec<(String, Vec<DVec3>)>,
}

impl TemplateRig {
    /// The built-in default face with `template`.
    pub fn new(template: &Template) -> Result<Self> {
        let face = load_face_bytes(DEFAULT_FACE_GLB, Path::new("built-in public/face.glb"))?;
        let pads = pad_specs(&face, template)?;
        let welded = &face.mesh.welded;
        let n = welded.mesh.positions.len();
        let mut first = vec![usize::MAX; n];
        for (r, &f) in face.mesh.render.file_vertex.iter().enumerate() {
            let w = welded.original_to_welded[f as usize] as usize;
            if first[w] == usize::MAX {
                first[w] = r;
            }
        }
        let units = face
            .targets
            .iter()
            .map(|(name, per_render)| {
                (
                    name.clone(),
                    first.iter().map(|&r| per_render.get(r).copied().unwrap_or(DVec3::ZERO)).collect(),
                )
            })
            .collect();
        Ok(Self { face, pads, units })
    }

    /// The template's welded mesh.
    pub fn mesh(&self) -> &TriMesh {
        &self.face.mesh.welded.mesh
    }
}

/// The template fitted onto the head.
pub struct Fit {
    /// Template welded vertices on the head, the head's frame.
    pub deformed: Vec<DVec3>,
    /// The head's frame → the template's frame.
    pub to_template: Similarity,
    /// Residual of the fit, metres.
    pub residual_rms_m: f64,
    /// Largest residual, metres.
    pub residual_max_m: f64,
    /// Landmarks, the head's frame.
    pub landmarks: Vec<(String, DVec3)>,
}

/// The template's landmarks (`public/templates/hm08/landmarks.json`, docs/landmarks.md).
pub const LANDMARKS_JSON: &str = include_str!("../../../public/templates/hm08/landmarks.json");

/// The template's landmarks as (name, welded vertex of the default face).
pub fn template_landmarks() -> Result<Vec<(String, u32)>> {
    let doc: Value = serde_json::from_str(LANDMARKS_JSON).context("built-in landmarks.json")?;
    doc["landmarks"]
        .as_array()
        .context("built-in landmarks.json: no landmarks")?
        .iter()
        .map(|l| {
            let name = l["name"].as_str().context("landmark without a name")?;
            let v = l["vertex"]
                .as_u64()
                .and_then(|v| u32::try_from(v).ok())
                .context("landmark without a vertex")?;
            Ok((name.to_string(), v))
        })
        .collect()
}

/// Registers the template onto the head (`fatpad_core::register`: the head's frame,
/// then non-rigid ICP), from the user's landmarks if given. Free template vertices:
/// one ring round every opening and the neck cut.
pub fn register_head(
    template: &TemplateRig,
    head: &TriMesh,
    landmarks: Option<&[(String, DVec3)]>,
    bar: &Progress,
) -> Result<Fit> {
    let names = template_landmarks()?;
    let free = vertices_near_boundary(template.mesh(), 1);
    let given: Option<Vec<Landmark>> = landmarks.map(|l| {
        l.iter().map(|(name, position)| Landmark { name: name.clone(), position: *position }).collect()
    });
    let r = register(
        template.mesh(),
        &names,
        &free,
        head,
        given.as_deref(),
        &RegisterParams::default(),
        &mut |stage, f| bar.stage(stage.label(), (f.clamp(0.0, 1.0) * 100.0) as usize, 100),
    )?;
    Ok(Fit {
        deformed: r.deformed,
        to_template: r.frame.to_template,
        residual_rms_m: r.residual_rms_m,
        residual_max_m: r.residual_max_m,
        landmarks: r.landmarks.into_iter().map(|l| (l.name, l.position)).collect(),
    })
}

/// Reads `{"landmarks": [{"name": …, "position": [x, y, z]}]}`.
pub fn read_landmarks(path: &Path) -> Result<Vec<(String, DVec3)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: Value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let list = v.get("landmarks").and_then(Value::as_array).with_context(|| {
        format!(r#"{}: expected {{"landmarks": [{{"name": …, "position": [x, y, z]}}]}}"#, path.display())
    })?;
    list.iter()
        .enumerate()
        .map(|(i, l)| {
            let name =
                l.get("name").and_then(Value::as_str).with_context(|| format!("landmark {i}: no name"))?;
            let p = l
                .get("position")
                .and_then(Value::as_array)
                .filter(|a| a.len() == 3)
                .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
                .filter(|p| p.iter().all(|x| x.is_finite()))
                .with_context(|| format!("landmark `{name}`: position must be [x, y, z] finite numbers"))?;
            Ok((name.to_string(), DVec3::new(p[0], p[1], p[2])))
        })
        .collect::<Result<Vec<_>>>()
        .with_context(|| format!("in {}", path.display()))
}

/// The head mesh of a file: `--mesh NAME`, else the glTF mesh with the most triangles.
pub fn load_head(path: &Path, name: Option<&str>) -> Result<(ImportedMesh, String)> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let ext = path.extension().and_then(|e| e.to_str());
    let is_gltf = fatpad_gltf::is_gltf_file(&bytes, ext)
        .with_context(|| format!("{}: neither glTF nor OBJ", path.display()))?;
    if !is_gltf {
        if name.is_some() {
            bail!("--mesh picks a glTF mesh; {} is an OBJ", path.display());
        }
        let m = fatpad_gltf::read_obj(&String::from_utf8_lossy(&bytes))
            .with_context(|| format!("cannot read {}", path.display()))?;
        let label = m.name.clone().unwrap_or_else(|| "obj".into());
        return Ok((m, label));
    }
    let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let resolve = move |uri: &str| fatpad_gltf::file_resolver(&base, uri);
    let asset = fatpad_gltf::GltfAsset::parse(&bytes, &resolve)
        .with_context(|| format!("cannot read {}", path.display()))?;
    if let Some(n) = name {
        let m = asset
            .import_mesh(&MeshSelector::Name(n.to_string()))
            .with_context(|| format!("{}", path.display()))?;
        return Ok((m, n.to_string()));
    }
    let count = asset.root().meshes.len();
    let mut best: Option<(ImportedMesh, usize)> = None;
    let mut last_error = None;
    for i in 0..count {
        match asset.import_mesh(&MeshSelector::Index(i)) {
            Ok(m) => {
                if best
                    .as_ref()
                    .is_none_or(|(b, _)| m.welded.mesh.triangles.len() > b.welded.mesh.triangles.len())
                {
                    best = Some((m, i));
                }
            }
            Err(e) => last_error = Some(e),
        }
    }
    match best {
        Some((m, i)) => {
            let label = m.name.clone().unwrap_or_else(|| format!("#{i}"));
            Ok((m, label))
        }
        None => match last_error {
            Some(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
            None => bail!("{} has no mesh", path.display()),
        },
    }
}

/// Everything `fatpad rig` did, for the report.
pub struct RigResult {
    /// The rig in the file's frame.
    pub rig: fatpad_core::rig::Rig,
    /// The transfer.
    pub transfer: Transfer,
    /// The fit.
    pub fit: Fit,
    /// Units per render vertex, file frame.
    pub render_units: Vec<(String, Vec<DVec3>)>,
}

/// Rigs a head (already read) with a template.
pub fn rig_head(
    template: &TemplateRig,
    head: &ImportedMesh,
    landmarks: Option<&[(String, DVec3)]>,
    bar: &Progress,
) -> Result<RigResult> {
    let user = &head.welded.mesh;
    bar.stage("register", 0, 1);
    let fit = register_head(template, user, landmarks, bar)?;
    bar.stage("transfer", 0, 1);
    let to_t = fit.to_template;
    let user_t =
        TriMesh::new(user.positions.iter().map(|&p| to_t.apply(p)).collect(), user.triangles.clone());
    let deformed_t: Vec<DVec3> = fit.deformed.iter().map(|&p| to_t.apply(p)).collect();
    let t = TemplateFace { mesh: template.mesh(), pads: &template.pads, units: &template.units };
    let tr = transfer(&t, &deformed_t, &user_t, &TransferParams::default())?;
    let params = tr.bake_params(&BakeParams::default());
    let rig_t = bake(&user_t, &tr.pads, &params, &mut |stage, done, total| bar.update(stage, done, total))?;
    let back = to_t.inverse();
    let rig = map_rig(rig_t, &back, user.positions.clone())?;
    let welded_of_render: Vec<usize> = head
        .render
        .file_vertex
        .iter()
        .map(|&f| head.welded.original_to_welded[f as usize] as usize)
        .collect();
    let render_units = tr
        .units
        .iter()
        .map(|(name, per_welded)| {
            (name.clone(), welded_of_render.iter().map(|&w| back.apply_vector(per_welded[w])).collect())
        })
        .collect();
    Ok(RigResult { rig, transfer: tr, fit, render_units })
}

/// `fatpad rig`.
pub fn run(args: &RigArgs, out: &mut impl Write) -> Result<()> {
    let started = Instant::now();
    let template = match &args.template {
        Some(p) => Template::load(p)?,
        None => Template::hm08()?,
    };
    let template = TemplateRig::new(&template)?;
    let landmarks = args.landmarks.as_deref().map(read_landmarks).transpose()?;
    let (head, mesh_label) = load_head(&args.input, args.mesh_name.as_deref())?;
    let bar = Progress::new();
    let result = rig_head(&template, &head, landmarks.as_deref(), &bar);
    bar.clear();
    let r = result?;
    let rigged = fatpad_gltf::rig::RiggedFace {
        targets: r.render_units.clone(),
        ..fatpad_gltf::rig::RiggedFace::from_imported(&head, None)
    };
    let bytes = fatpad_gltf::rig::write_rig_glb(&rigged, &r.rig)?;
    let report = report_json(args, &mesh_label, &head, &r, started.elapsed().as_secs_f64());
    let bytes = with_transfer_extras(&bytes, &report).context("writing the rig's landmarks")?;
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

fn report_json(args: &RigArgs, mesh: &str, head: &ImportedMesh, r: &RigResult, seconds: f64) -> Value {
    let s = &r.fit.to_template;
    let pads: Vec<Value> = r
        .transfer
        .pad_report
        .iter()
        .map(|p| {
            json!({
                "name": p.name, "vertices": p.vertices, "template_vertices": p.template_vertices,
                "dropped": p.dropped, "movable": p.movable, "template_movable": p.template_movable,
                "fused": p.fused, "tiny": p.vertices < TINY_PAD,
            })
        })
        .collect();
    let handles: Vec<Value> = r
        .transfer
        .handle_report
        .iter()
        .map(|h| {
            json!({"name": h.name, "vertex": h.vertex, "position": r.rig.rest[h.vertex as usize].to_array(),
                   "template_distance_mm": h.distance * 1e3})
        })
        .collect();
    let fused: Vec<&str> =
        r.transfer.pad_report.iter().filter(|p| p.fused).map(|p| p.name.as_str()).collect();
    let openings: Vec<Value> = r
        .transfer
        .openings
        .iter()
        .map(|o| json!({"pads": o.pads, "matched": o.user_loop.is_some(), "user_loop_vertices": o.user_loop.as_ref().map(Vec::len)}))
        .collect();
    json!({
        "input": args.input.display().to_string(),
        "mesh": mesh,
        "output": args.output.display().to_string(),
        "welded_vertices": head.welded.mesh.positions.len(),
        "welded_triangles": head.welded.mesh.triangles.len(),
        "landmarks": r.fit.landmarks.iter().map(|(n, p)| json!({"name": n, "position": p.to_array()})).collect::<Vec<_>>(),
        "frame": {
            "to_template": {"scale": s.scale, "rotation": s.rotation.to_cols_array(), "translation": s.translation.to_array()},
        },
        "residual_rms_mm": r.fit.residual_rms_m * 1e3,
        "residual_max_mm": r.fit.residual_max_m * 1e3,
        "handles": handles,
        "pads": pads,
        "empty_pads": Vec::<String>::new(),
        "tiny_pads": r.transfer.pad_report.iter().filter(|p| p.vertices < TINY_PAD).map(|p| p.name.clone()).collect::<Vec<_>>(),
        "fused": fused,
        "openings": openings,
        "seconds": seconds,
    })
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

/// The rig file with `mesh.extras.fatpadTransfer`: the landmarks and the frame the rig
/// was made from (what `fatpad inspect` lists).
fn with_transfer_extras(glb: &[u8], report: &Value) -> Result<Vec<u8>> {
    let (json_chunk, bin) = split_glb(glb)?;
    let mut doc: Value = serde_json::from_slice(json_chunk)?;
    let extras = doc
        .pointer_mut("/meshes/0")
        .and_then(Value::as_object_mut)
        .context("the rig file has no mesh")?
        .entry("extras")
        .or_insert_with(|| json!({}));
    let obj = extras.as_object_mut().context("mesh extras is not an object")?;
    obj.insert(
        "fatpadTransfer".into(),
        json!({
            "template": "hm08 default face",
            "landmarks": report["landmarks"],
            "frame": report["frame"],
            "residual_rms_mm": report["residual_rms_mm"],
            "fused": report["fused"],
        }),
    );
    Ok(fatpad_gltf::assemble_glb(&serde_json::to_vec(&doc)?, bin)?)
}

/// The similarity from a rig's file frame to the template's frame, as `fatpad rig`
/// stores it (`mesh.extras.fatpadTransfer.frame.to_template`); `None` for other rigs.
pub fn stored_frame(extras: Option<&Value>) -> Option<Similarity> {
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

/// The JSON and BIN chunks of a glb the project wrote.
fn split_glb(glb: &[u8]) -> Result<(&[u8], Option<&[u8]>)> {
    let u32_at = |o: usize| -> Result<usize> {
        let b: [u8; 4] = glb.get(o..o + 4).context("truncated glb")?.try_into()?;
        Ok(u32::from_le_bytes(b) as usize)
    };
    if glb.get(0..4) != Some(b"glTF") {
        bail!("not a glb");
    }
    let json_len = u32_at(12)?;
    let json = glb.get(20..20 + json_len).context("truncated glb JSON")?;
    let at = 20 + json_len;
    if at + 8 > glb.len() {
        return Ok((json, None));
    }
    let bin_len = u32_at(at)?;
    let bin = glb.get(at + 8..at + 8 + bin_len).context("truncated glb BIN")?;
    Ok((json, Some(bin)))
}
