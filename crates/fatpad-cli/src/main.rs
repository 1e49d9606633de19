//! `fatpad`: the command-line tool of the Fat Pad cages project.
//!
//! Output formats are an interface other tools rely on (see `fatpad help`):
//! numbers are printed with Rust's shortest round-trip `f64` formatting (full
//! precision), one record per line. Exit codes: 0 success, 2 bad input (one-line
//! message on stderr), never a panic or a backtrace.
//!
//! Messages are a contract ([`report`]): on any failure exactly one line on
//! stderr, `fatpad: error: …`, control characters escaped, echoed input cut to
//! [`report::MAX_ECHO`] characters, each cause once; write errors (a full disk, `--help`
//! into `/dev/full`) exit 2 like bad input. No command writes a non-finite number
//! with exit 0 (`inf` beyond `geodesic --max-distance` is the one documented value).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use fatpad_core::deformer::{Deformer, Mode};
use fatpad_core::geodesic::GeodesicSolver;
use fatpad_core::green::Cage;
use fatpad_core::rig::{BakeParams, GcBaseline, Rig};
use fatpad_core::{DVec3, Topology, TriMesh};
use fatpad_gltf::ImportedMesh;

mod arkit;
mod bake;
mod expression;
mod face;
mod fit;
mod head_rules;
mod library;
mod output;
mod report;
mod rig_cmd;
mod study;
mod template;
mod template_cmd;
mod template_rules;

#[derive(Parser)]
#[command(name = "fatpad", version, about = "Fat Pad cages for facial posing: geometry tools")]
struct Cli {
    /// Decode budget per input file in MiB (default: max(64, 64 × the file's size in MiB),
    /// at most 1024): what a file may make fatpad allocate for its decoded data.
    #[arg(long, global = true, value_name = "MIB")]
    decode_budget: Option<u64>,
    #[command(subcommand)]
    command: Command,
}

/// `--mode`: how a pose deforms the face, a [`Mode`] by its name.
fn mode_arg() -> impl clap::builder::TypedValueParser<Value = Mode> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new([
        PossibleValue::new(Mode::FatPad.name())
            .help("Fat Pad cages: per-pad attenuated Green coordinates, two cages"),
        PossibleValue::new(Mode::Gc.name())
            .help("One plain Green-coordinate cage over the whole face, no attenuation"),
    ])
    .map(|name| Mode::from_name(&name).unwrap_or_default())
}

/// The plain-GC baseline of `rig` (default bake settings) when `mode` needs one.
/// The plain-GC baseline under `--mode gc`: built in the template's frame where the rig
/// file stores its own (`fatpad rig` on a head in another unit or axes,
/// [`fatpad_gltf::RiggedFace::to_template`]), so its cage means the same on any head.
pub(crate) fn baseline(rig: &Rig, face: &fatpad_gltf::RiggedFace, mode: Mode) -> Result<Option<GcBaseline>> {
    let params = BakeParams::default();
    Ok(match (mode, &face.to_template) {
        (Mode::FatPad, _) => None,
        (Mode::Gc, None) => Some(GcBaseline::new(rig, &params)?),
        (Mode::Gc, Some(frame)) => Some(GcBaseline::in_frame(rig, frame, &params, &mut |_| {})?),
    })
}

#[derive(Subcommand)]
enum Command {
    /// Exact geodesic distances (MMP window propagation) from source vertices.
    ///
    /// Prints one line per vertex of the file, in file vertex order (vertices split
    /// at seams share their welded distance): the distance in the file's units with
    /// full f64 precision, `inf` beyond --max-distance.
    Geodesic {
        /// Mesh file: .obj, .gltf or .glb.
        mesh: PathBuf,
        /// Source vertex (file vertex index, 0-based); repeat for several sources.
        #[arg(long = "source", required = true)]
        sources: Vec<u32>,
        /// Stop propagating at this distance; farther vertices print `inf`.
        #[arg(long, allow_negative_numbers = true)]
        max_distance: Option<f64>,
    },
    /// Green coordinates of points with respect to a closed triangle cage.
    ///
    /// Prints one line per point: φ of every cage vertex (OBJ `v` order), then ψ of
    /// every cage face (file face order), space-separated, full f64 precision.
    Green {
        /// Closed, outward-oriented triangle cage (.obj, .gltf or .glb).
        cage: PathBuf,
        /// Text file with one point `x y z` per line (blank lines and `#` comments skipped).
        points: PathBuf,
    },
    /// Hausdorff distance between two meshes (every vertex to the other surface, both ways).
    Hausdorff {
        /// First mesh.
        a: PathBuf,
        /// Second mesh.
        b: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Counts, welding, boundary loops and warnings of a mesh file.
    Inspect {
        /// Mesh file: .obj, .gltf or .glb.
        mesh: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Bakes the rig of a face (HM08 topology) from a fat pad template into a .glb.
    Bake {
        /// Face made by `fatpad face` (.glb with its base.obj vertex map).
        face: PathBuf,
        /// Fat pad template (default: the bundled HM08 template).
        #[arg(long)]
        template: Option<PathBuf>,
        /// Output rig file (.glb).
        #[arg(short, long)]
        output: PathBuf,
        /// Weight fall-off from handle to pad border: `smooth` (1 − 3r² + 2r³, flat at the
        /// handle) gets the scripted person closer to the references (docs/evaluation.md);
        /// `quadratic` is the paper's eq. 1.
        #[arg(long, value_enum, default_value_t = FalloffArg::Smooth)]
        falloff: FalloffArg,
        /// What a handle's cage move does to its pad (docs/design.md, "The handle's field"):
        /// `vertex` moves it by the Green coordinates' vertex term φ·δ alone; `green` adds
        /// the face-normal term, the paper's full Green-coordinate displacement.
        #[arg(long, value_enum, default_value_t = FieldArg::Vertex)]
        field: FieldArg,
        /// Cage offset k in metres: how far upper-face handles sit off the skin (the lower
        /// face uses 2k).
        #[arg(long, value_name = "METRES", default_value_t = fatpad_core::cage::CageParams::default().offset)]
        cage_offset: f64,
        /// How far along a movable border (lip, nostril, eyelid margin) each handle's own
        /// share of it reaches, as a multiple of the distance from the handle to the
        /// border's farthest vertex (docs/design.md, "Movable borders"); 0: the paper's
        /// movable border, which every handle of the pad moves whole.
        #[arg(long, value_name = "SCALE", default_value_t = fatpad_core::rig::BakeParams::MOVABLE_FALLOFF)]
        movable_falloff: f64,
        /// Bake no jaw (docs/design.md, "The jaw"). By default the rig has one: its pivot
        /// and weights from the template's landmarks, stored in the rig file.
        #[arg(long)]
        no_jaw: bool,
    },
    /// Writes the face of a rig deformed by a pose.
    Pose {
        /// Rig file made by `fatpad bake`.
        rig: PathBuf,
        /// Pose JSON: `{"handles": {"NAME": [dx, dy, dz], ...}}` (metres, cage-vertex offsets).
        #[arg(long)]
        pose: PathBuf,
        /// Output (.glb, .gltf or .obj), in the rig file's vertex order. glTF keeps all of the
        /// rig file (materials, names, expression units as morph targets); the pose is baked
        /// into the base mesh unless --as-target names it.
        #[arg(short, long)]
        output: PathBuf,
        /// `fatpad`: Fat Pad cages; `gc`: the paper's baseline, one plain Green-coordinate cage.
        #[arg(long, default_value = "fatpad", value_parser = mode_arg())]
        mode: Mode,
        /// Keep the rest face (and the rig) and add the pose as a morph target of this name,
        /// weight 1 in `mesh.weights`.
        #[arg(long, value_name = "NAME")]
        as_target: Option<String>,
    },
    /// Converts a mesh between .obj and .glb (positions, triangles; normals and UVs for .glb).
    Convert {
        /// Input mesh (.obj, .gltf, .glb).
        input: PathBuf,
        /// Output mesh (.obj or .glb).
        output: PathBuf,
        /// Write the welded mesh (one vertex per position) instead of the file's vertices.
        #[arg(long)]
        weld: bool,
    },
    /// Builds the default face (MakeHuman HM08 head, anny 0.6.2) with optional MakeHuman targets.
    Face(face::FaceArgs),
    /// Writes a rig's face with a weighted mix of its reference expressions (morph targets).
    Expression(expression::ExpressionArgs),
    /// Fits handle offsets to a target face of the same topology (Fat Pad or plain GC).
    Fit(fit::FitArgs),
    /// Exports a pose library (JSON) as one .glb: each expression a morph target and an animation.
    Library(library::LibraryArgs),
    /// The closest mix of a rig's expression units (ARKit weights in [0, 1]) to a pose.
    Arkit(arkit::ArkitArgs),
    /// Replays the paper's user study: a scripted person drags one handle at a time
    /// toward a reference (Fat Pad or plain GC), undoing drags that do not help.
    Study(study::StudyArgs),
    /// Rigs a head of any topology: fits the template, carries the pads over, bakes.
    Rig(rig_cmd::RigArgs),
    /// The evaluation's FACS combinations (for `expression --combination`).
    Combinations {
        /// Print one JSON array instead of text.
        #[arg(long)]
        json: bool,
    },
    /// The fat pad template from its anatomical rules: generate fatpads.json, or check the committed one.
    #[command(subcommand)]
    Template(template_cmd::TemplateCommand),
}

fn main() -> ExitCode {
    // A panic is a bug, not an answer: print one line, no backtrace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("fatpad: internal error: {}", report::sanitize(&info.to_string()));
    }));
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version: clap's own text on stdout, exit 0 unless it cannot be written.
            let mut stdout = std::io::stdout().lock();
            let written = write!(stdout, "{}", e.render()).and_then(|()| stdout.flush());
            return match written {
                Ok(()) => ExitCode::SUCCESS,
                Err(err) if err.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
                Err(err) => report::fail(&format!("cannot write the help text: {err}")),
            };
        }
        Err(e) => return report::fail(&format!("{} (see `fatpad --help`)", report::usage_line(&e))),
    };
    fatpad_gltf::policy::set_decode_budget_override(cli.decode_budget.map(|m| m.saturating_mul(1 << 20)));
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let result = run(cli.command, &mut out).and_then(|()| out.flush().map_err(anyhow::Error::from));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => report::fail(&report::one_line(&e)),
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn run(command: Command, out: &mut impl Write) -> Result<()> {
    match command {
        Command::Geodesic { mesh, sources, max_distance } => geodesic(&mesh, &sources, max_distance, out),
        Command::Green { cage, points } => green(&cage, &points, out),
        Command::Hausdorff { a, b, json } => hausdorff(&a, &b, json, out),
        Command::Inspect { mesh, json } => inspect(&mesh, json, out),
        Command::Face(args) => face::run(&args),
        Command::Template(cmd) => template_cmd::run(&cmd),
        Command::Combinations { json } => expression::list_combinations(json, out),
        Command::Expression(args) => expression::run(&args),
        Command::Fit(args) => fit::run(&args, out),
        Command::Pose { rig, pose, output, mode, as_target } => {
            pose_command(&rig, &pose, &output, mode, as_target.as_deref())
        }
        Command::Library(args) => library::run(&args, out),
        Command::Arkit(args) => arkit::run(&args, out),
        Command::Study(args) => study::run(&args, out),
        Command::Rig(args) => rig_cmd::run(&args, out),
        Command::Convert { input, output, weld } => convert(&input, &output, weld),
        Command::Bake { face, template, output, falloff, field, cage_offset, movable_falloff, no_jaw } => {
            if !(cage_offset.is_finite() && cage_offset > 0.0) {
                bail!("--cage-offset must be a positive number of metres, got {cage_offset}");
            }
            let cage = fatpad_core::cage::CageParams { offset: cage_offset, ..Default::default() };
            let params = fatpad_core::rig::BakeParams {
                falloff: falloff.into(),
                field: field.into(),
                movable_falloff,
                cage,
                ..Default::default()
            };
            bake_command(&face, template.as_deref(), &output, &params, !no_jaw, out)
        }
    }
}

/// `fatpad bake --falloff`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum FalloffArg {
    /// The paper's eq. 1, `(1 − r)²`.
    Quadratic,
    /// The smooth step `1 − 3r² + 2r³`.
    Smooth,
}

impl From<FalloffArg> for fatpad_core::attenuation::Falloff {
    fn from(f: FalloffArg) -> Self {
        match f {
            FalloffArg::Quadratic => Self::Quadratic,
            FalloffArg::Smooth => Self::Smooth,
        }
    }
}

/// `fatpad bake --field`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum FieldArg {
    /// The Green coordinates' vertex term alone, `φ_h·δ`.
    Vertex,
    /// The paper's full Green-coordinate displacement (vertex and face-normal terms).
    Green,
}

impl From<FieldArg> for fatpad_core::rig::HandleField {
    fn from(f: FieldArg) -> Self {
        match f {
            FieldArg::Vertex => Self::Vertex,
            FieldArg::Green => Self::Green,
        }
    }
}

fn load(path: &Path) -> Result<ImportedMesh> {
    fatpad_gltf::load_mesh(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Reads a text input file (pose, points, template): regular files only, size-checked.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = fatpad_gltf::read_model_file(path)?;
    String::from_utf8(bytes).with_context(|| format!("{} is not UTF-8 text", path.display()))
}

/// Reads a rig file (`.glb`, `.gltf` with embedded or external buffers).
pub(crate) fn load_rig(path: &Path) -> Result<(fatpad_gltf::RiggedFace, fatpad_core::rig::Rig)> {
    fatpad_gltf::load_rig(path).with_context(|| format!("cannot read the rig of {}", path.display()))
}

/// Refuses a non-finite value, or a coordinate outside the supported range, before
/// anything is written (`what` names it).
fn check_finite(what: impl FnOnce() -> String, value: f64) -> Result<()> {
    if !value.is_finite() {
        bail!("{} is not finite ({value}): nothing written", what());
    }
    Ok(())
}

fn geodesic(path: &Path, sources: &[u32], max_distance: Option<f64>, out: &mut impl Write) -> Result<()> {
    if let Some(d) = max_distance {
        if d.is_nan() || d < 0.0 {
            bail!("--max-distance must be a non-negative number, got {d}");
        }
    }
    let mesh = load(path)?;
    let map = &mesh.welded.original_to_welded;
    let welded_sources = sources
        .iter()
        .map(|&s| {
            map.get(s as usize).copied().with_context(|| {
                format!("source vertex {s} does not exist: {} has {} vertices", path.display(), map.len())
            })
        })
        .collect::<Result<Vec<u32>>>()?;
    let solver = GeodesicSolver::new(&mesh.welded.mesh)?;
    let field = solver.solve(&welded_sources, max_distance)?;
    let distances = field.distances();
    for (v, &w) in map.iter().enumerate() {
        let d = distances[w as usize];
        // +inf is the documented "beyond --max-distance" (or unreachable); NaN never is.
        if d.is_nan() || d < 0.0 {
            bail!("the geodesic distance of vertex {v} came out as {d}: nothing written");
        }
    }
    for &w in map {
        writeln!(out, "{}", distances[w as usize])?;
    }
    Ok(())
}

/// The cage as written in the file: OBJ `v` order, no welding (φ is reported per file vertex).
fn green(cage_path: &Path, points_path: &Path, out: &mut impl Write) -> Result<()> {
    let file = load(cage_path)?;
    let cage = Cage::new(TriMesh::new(file.file_positions.clone(), file.file_triangles.clone()))
        .with_context(|| format!("{} is not a usable cage", cage_path.display()))?;
    let text = read_text(points_path)?;
    let points = parse_points(&text).with_context(|| format!("in {}", points_path.display()))?;
    let mut line = String::new();
    for (i, p) in points.into_iter().enumerate() {
        let c = cage.coordinates(p)?;
        for (k, v) in c.phi.iter().chain(c.psi.iter()).enumerate() {
            check_finite(|| format!("coordinate {k} of point {}", i + 1), *v)?;
        }
        line.clear();
        for (k, v) in c.phi.iter().chain(c.psi.iter()).enumerate() {
            if k > 0 {
                line.push(' ');
            }
            line.push_str(&v.to_string());
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// Points as `x y z` per line; blank lines and `#` comments are skipped.
fn parse_points(text: &str) -> Result<Vec<DVec3>> {
    let mut points = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != 3 {
            bail!("line {}: expected three numbers `x y z`, found {} fields", n + 1, fields.len());
        }
        let mut xyz = [0.0; 3];
        for (k, f) in fields.iter().enumerate() {
            xyz[k] = f.parse::<f64>().with_context(|| format!("line {}: `{f}` is not a number", n + 1))?;
            if !xyz[k].is_finite() {
                bail!("line {}: coordinate `{f}` is not finite", n + 1);
            }
            let limit = fatpad_core::mesh::MAX_COORDINATE;
            if xyz[k].abs() > limit {
                bail!("line {}: coordinate `{f}` is beyond ±{limit:e}, the supported range", n + 1);
            }
        }
        points.push(DVec3::from_array(xyz));
    }
    Ok(points)
}

fn hausdorff(a_path: &Path, b_path: &Path, json: bool, out: &mut impl Write) -> Result<()> {
    // Each mesh as its file shows it: default morph weights applied.
    let weighted =
        |p: &Path| fatpad_gltf::load_mesh_weighted(p).with_context(|| format!("cannot read {}", p.display()));
    let a = weighted(a_path)?;
    let b = weighted(b_path)?;
    let r = fatpad_core::hausdorff::hausdorff(&a.welded.mesh, &b.welded.mesh)?;
    for (name, v) in
        [("rms", r.rms), ("max", r.max), ("a_to_b mean", r.a_to_b.mean), ("b_to_a mean", r.b_to_a.mean)]
    {
        check_finite(|| format!("the Hausdorff {name}"), v)?;
    }
    if json {
        let one = |w: &fatpad_core::hausdorff::OneWayDistance| serde_json::json!({"rms": w.rms, "max": w.max, "mean": w.mean, "max_vertex": w.max_vertex});
        let v = serde_json::json!({
            "a": a_path.display().to_string(),
            "b": b_path.display().to_string(),
            "a_to_b": one(&r.a_to_b),
            "b_to_a": one(&r.b_to_a),
            "rms": r.rms,
            "max": r.max,
        });
        writeln!(out, "{v}")?;
    } else {
        writeln!(out, "a_to_b rms {} max {} mean {}", r.a_to_b.rms, r.a_to_b.max, r.a_to_b.mean)?;
        writeln!(out, "b_to_a rms {} max {} mean {}", r.b_to_a.rms, r.b_to_a.max, r.b_to_a.mean)?;
        writeln!(out, "symmetric rms {} max {}", r.rms, r.max)?;
    }
    Ok(())
}

fn inspect(path: &Path, json: bool, out: &mut impl Write) -> Result<()> {
    let m = load(path)?;
    let welded = &m.welded.mesh;
    let topo = Topology::new(welded);
    let loops = topo.boundary_loops(welded);
    let (lo, hi) = welded.bounds().unwrap_or((DVec3::ZERO, DVec3::ZERO));
    let warnings: Vec<String> = m.warnings.iter().map(|w| w.to_string()).collect();
    let rig = rig_report(path, &m)?;
    if json {
        let v = serde_json::json!({
            "file": path.display().to_string(),
            "format": format!("{:?}", m.format),
            "file_vertices": m.file_positions.len(),
            "file_triangles": m.file_triangles.len(),
            "welded_vertices": welded.positions.len(),
            "welded_triangles": welded.triangles.len(),
            "boundary_loops": loops.iter().map(|l| l.len()).collect::<Vec<_>>(),
            "bounds": {"min": lo.to_array(), "max": hi.to_array()},
            "groups": m.groups.iter().map(|g| serde_json::json!({"name": g.name, "triangles": g.triangles.len()})).collect::<Vec<_>>(),
            "warnings": warnings,
            "rig": rig.as_ref().map(|r| r.json.clone()),
        });
        writeln!(out, "{v}")?;
        return Ok(());
    }
    writeln!(out, "file        {}", path.display())?;
    writeln!(out, "format      {:?}", m.format)?;
    writeln!(out, "vertices    {} in file, {} welded", m.file_positions.len(), welded.positions.len())?;
    writeln!(out, "triangles   {} in file, {} welded", m.file_triangles.len(), welded.triangles.len())?;
    writeln!(out, "bounds      [{} {} {}] .. [{} {} {}]", lo.x, lo.y, lo.z, hi.x, hi.y, hi.z)?;
    let lens: Vec<String> = loops.iter().map(|l| l.len().to_string()).collect();
    writeln!(out, "boundary    {} loops (vertices: {})", loops.len(), lens.join(", "))?;
    for g in &m.groups {
        writeln!(out, "group       {} ({} triangles)", g.name, g.triangles.len())?;
    }
    if let Some(r) = &rig {
        for line in &r.lines {
            writeln!(out, "{line}")?;
        }
    }
    writeln!(out, "warnings    {}", warnings.len())?;
    for w in warnings.iter().take(50) {
        writeln!(out, "  {w}")?;
    }
    if warnings.len() > 50 {
        writeln!(out, "  … and {} more (see --json)", warnings.len() - 50)?;
    }
    Ok(())
}

fn bake_command(
    face_path: &Path,
    template: Option<&Path>,
    output: &Path,
    params: &fatpad_core::rig::BakeParams,
    jaw: bool,
    out: &mut impl Write,
) -> Result<()> {
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "glb" {
        bail!("output {} must end in .glb: bake writes a binary glTF rig", output.display());
    }
    let template = match template {
        Some(p) => <template::Template as template::LoadTemplate>::load(p)?,
        None => template::Template::hm08()?,
    };
    let face = bake::load_face(face_path)?;
    let started = std::time::Instant::now();
    let mut rig = bake::bake_face(&face, &template, params)?;
    if jaw {
        let spec = bake::jaw_spec(&rig, &face.base_vertex, &face.mesh.welded.original_to_welded)?;
        rig = rig.with_jaw(&spec)?;
    }
    let seconds = started.elapsed().as_secs_f64();
    let rigged = fatpad_gltf::rig::RiggedFace::from_imported(&face.mesh, Some(face.base_vertex.clone()));
    let edit = fatpad_gltf::MeshEdit {
        default_name: Some(fatpad_gltf::posed::DEFAULT_MESH_NAME.into()),
        ..Default::default()
    };
    let written = fatpad_gltf::write_rig_document(&face.document, &edit, &rigged, &rig)?;
    output::warn_dropped(&written.dropped_extensions);
    let bytes = written.glb;
    std::fs::write(output, &bytes).with_context(|| format!("cannot write {}", output.display()))?;
    bake::report_time(seconds);
    let pairs: usize = rig.coordinates.iter().map(|c| c.vertices.len()).sum();
    writeln!(
        out,
        "{}: {} pads, {} handles, cages of {} vertices, {} weighted vertex-handle pairs, {} bytes",
        output.display(),
        rig.pads.len(),
        rig.handles.len(),
        rig.cages.iter().map(|c| c.cage.vertex_count().to_string()).collect::<Vec<_>>().join(" and "),
        pairs,
        bytes.len()
    )?;
    Ok(())
}

/// Reads a pose file `{"handles": {"NAME": [dx, dy, dz]}}` (the one parser of
/// `fatpad_gltf::pose`; exact `f64`s).
fn read_pose(path: &Path, rig: &fatpad_core::rig::Rig) -> Result<fatpad_core::rig::Pose> {
    let text = read_text(path)?;
    fatpad_gltf::parse_pose(&text, Some(rig)).with_context(|| format!("in {}", path.display()))
}

fn pose_command(
    rig_path: &Path,
    pose_path: &Path,
    output: &Path,
    mode: Mode,
    as_target: Option<&str>,
) -> Result<()> {
    let input = output::read_rig_input(rig_path)?;
    let rig = &input.rig;
    let pose = read_pose(pose_path, rig)?;
    let gc = baseline(rig, &input.face, mode)?;
    let welded = Deformer::new(mode, gc.as_ref()).deform(rig, &pose)?;
    output::write_posed(output, &input, &welded, as_target)
}

/// Writes a mesh as .obj or .glb (normals computed if not given) by the output's extension.
fn write_mesh(
    output: &Path,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    normals: Option<Vec<DVec3>>,
    uvs: Option<Vec<[f64; 2]>>,
) -> Result<()> {
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !matches!(ext.as_str(), "obj" | "glb") {
        bail!("output {} must end in .obj or .glb", output.display());
    }
    let limit = fatpad_core::mesh::MAX_COORDINATE;
    if let Some((v, p)) =
        positions.iter().enumerate().find(|(_, p)| !p.is_finite() || p.abs().max_element() > limit)
    {
        bail!(
            "vertex {v} of the result is at ({}, {}, {}), outside ±{limit:e} model units: nothing written to {}",
            p.x,
            p.y,
            p.z,
            output.display()
        );
    }
    let bytes = match ext.as_str() {
        "obj" => fatpad_gltf::write_obj(positions, triangles).into_bytes(),
        "glb" => {
            let normals = normals
                .unwrap_or_else(|| TriMesh::new(positions.to_vec(), triangles.to_vec()).vertex_normals());
            fatpad_gltf::write_glb(&fatpad_gltf::GlbMesh {
                positions: positions.to_vec(),
                triangles: triangles.to_vec(),
                normals: Some(normals),
                uvs,
                ..Default::default()
            })?
        }
        _ => bail!("output {} must end in .obj or .glb", output.display()),
    };
    std::fs::write(output, bytes).with_context(|| format!("cannot write {}", output.display()))
}

/// What `inspect` says of a rig: counts, and each cage checked against the skin.
struct RigReport {
    json: serde_json::Value,
    lines: Vec<String>,
}

/// The rig of a file, if it has one; an error if it has one that cannot be read. A stale
/// rig (an editor renumbered its accessors or dropped its extras) is reported, not an error.
fn rig_report(path: &Path, m: &ImportedMesh) -> Result<Option<RigReport>> {
    if m.format == fatpad_gltf::MeshFormat::Obj {
        return Ok(None);
    }
    let bytes = fatpad_gltf::read_model_file(path)?;
    let base = path.parent().map(Path::to_owned).unwrap_or_default();
    let resolve = |uri: &str| fatpad_gltf::file_resolver(&base, uri);
    let rig = match fatpad_gltf::rig::read_rig(&bytes, &resolve) {
        Ok((_, rig)) => rig,
        Err(fatpad_gltf::RigFileError::NoRig) => return Ok(None),
        Err(e @ fatpad_gltf::RigFileError::Stale { .. }) => {
            let text = e.to_string();
            return Ok(Some(RigReport {
                json: serde_json::json!({"stale": text}),
                lines: vec![format!("rig         {text}")],
            }));
        }
        Err(e) => return Err(e).with_context(|| format!("cannot read the rig of {}", path.display())),
    };
    // Cages are checked in the template's frame (front = +Z): a rig made by `fatpad rig`
    // in another frame is mapped there first.
    let to_template = rig_cmd::stored_frame(m.extras.as_ref()).unwrap_or_default();
    let skin = TriMesh::new(rig.rest.iter().map(|&p| to_template.apply(p)).collect(), rig.triangles.clone());
    let mut cages = Vec::new();
    let mut lines = vec![format!("rig         {} pads, {} handles", rig.pads.len(), rig.handles.len())];
    for (ci, rc) in rig.cages.iter().enumerate() {
        let members: Vec<&fatpad_core::rig::Handle> =
            rig.handles.iter().filter(|h| h.cage == ci as u32).collect();
        let built = fatpad_core::cage::BuiltCage {
            region: if ci == 0 {
                fatpad_core::cage::CageRegion::Upper
            } else {
                fatpad_core::cage::CageRegion::Lower
            },
            vertices: rc.cage.vertices().iter().map(|&p| to_template.apply(p)).collect(),
            triangles: rc.cage.triangles().to_vec(),
            fixed: rc.fixed.clone(),
            handle_vertex: members.iter().map(|h| h.cage_vertex).collect(),
        };
        let handles: Vec<fatpad_core::cage::CageHandle> = members
            .iter()
            .map(|h| {
                fatpad_core::cage::CageHandle::new(
                    h.name.clone(),
                    h.point.at(&skin.positions),
                    DVec3::Z,
                    fatpad_core::cage::OffsetRule::Normal,
                )
            })
            .collect();
        let r = fatpad_core::cage::check_cage(&built, &handles, Some(&skin));
        lines.push(format!(
            "cage        {}: {} vertices, {} triangles, closed {}, manifold {}, outward {}, handles {} ({} inside), skin crossings {}, min angle {:.1}°",
            rc.name,
            rc.cage.vertex_count(),
            rc.cage.face_count(),
            r.closed,
            r.manifold,
            r.outward,
            members.len(),
            if r.handles_inside { "all" } else { "not all" },
            r.skin_crossings,
            r.min_angle_deg
        ));
        cages.push(serde_json::json!({
            "name": rc.name,
            "vertices": rc.cage.vertex_count(),
            "triangles": rc.cage.face_count(),
            "handles": members.len(),
            "closed": r.closed,
            "manifold": r.manifold,
            "outward": r.outward,
            "handles_present": r.handles_present,
            "handles_inside": r.handles_inside,
            "skin_crossings": r.skin_crossings,
            "skin_outside": r.skin_outside,
            "self_intersections": r.self_intersections,
            "min_angle_deg": r.min_angle_deg,
        }));
    }
    // docs/design.md: flag handles whose skin point follows little of the cage move.
    let weak: Vec<&str> =
        rig.handles.iter().filter(|h| h.skin_factor < 0.05).map(|h| h.name.as_str()).collect();
    if !weak.is_empty() {
        lines.push(format!("weak        φ_h < 0.05 (hard to drag directly): {}", weak.join(", ")));
    }
    let handles: Vec<serde_json::Value> = rig
        .handles
        .iter()
        .map(|h| {
            serde_json::json!({
                "name": h.name,
                "twin": h.twin.and_then(|t| rig.handles.get(t as usize)).map(|t| t.name.clone()),
                "pad": rig.pads.get(h.pad as usize).map(|p| p.name.clone()),
                // The skin point (a vertex, or a point of a triangle), the file's frame.
                "position": h.point.at(&rig.rest).to_array(),
                "skin_factor": h.skin_factor,
            })
        })
        .collect();
    let transfer = m.extras.as_ref().and_then(|e| e.get("fatpadTransfer"));
    let json = serde_json::json!({
        "pads": rig.pads.len(),
        "handles": handles,
        "landmarks": transfer.and_then(|t| t.get("landmarks")).cloned().unwrap_or(serde_json::Value::Null),
        // The head's units and axes as `fatpad rig` detected them (null for the default face).
        "frame": transfer.and_then(|t| t.get("frame")).cloned().unwrap_or(serde_json::Value::Null),
        "cages": cages,
        "weak_handles": weak,
    });
    Ok(Some(RigReport { json, lines }))
}

fn convert(input: &Path, output: &Path, weld: bool) -> Result<()> {
    let m = load(input)?;
    if weld {
        let w = &m.welded.mesh;
        return write_mesh(output, &w.positions, &w.triangles, None, None);
    }
    let positions = m.render_positions();
    // OBJ keeps `vt` as written (v up); glTF wants v down.
    let flip = matches!(m.format, fatpad_gltf::MeshFormat::Obj);
    let uvs = m
        .render
        .uvs
        .clone()
        .map(|uv| uv.into_iter().map(|[u, v]| if flip { [u, 1.0 - v] } else { [u, v] }).collect());
    let normals = m.render.normals.clone();
    write_mesh(output, &positions, &m.render.triangles, normals, uvs)
}
