//! `fatpad`: the command-line tool of the Fat Pad cages project.
//!
//! Output formats are an interface other tools rely on (see `fatpad help`):
//! numbers are printed with Rust's shortest round-trip `f64` formatting (full
//! precision), one record per line. Exit codes: 0 success, 2 bad input (one-line
//! message on stderr), never a panic or a backtrace.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use fatpad_core::geodesic::GeodesicSolver;
use fatpad_core::green::Cage;
use fatpad_core::{DVec3, Topology, TriMesh};
use fatpad_gltf::ImportedMesh;

mod bake;
mod expression;
mod face;
mod fit;
mod rig_cmd;
mod template;

#[derive(Parser)]
#[command(name = "fatpad", version, about = "Fat Pad cages for facial posing: geometry tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// How a pose deforms the face.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum PoseMode {
    /// Fat Pad cages: per-pad attenuated Green coordinates, two cages.
    Fatpad,
    /// One plain Green-coordinate cage over the whole face, no attenuation.
    Gc,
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
        /// Weight fall-off from handle to pad border: `quadratic` is the paper's eq. 1;
        /// `smooth` (1 − 3r² + 2r³, flat at the handle) fits expressions better
        /// (docs/evaluation.md).
        #[arg(long, value_enum, default_value_t = FalloffArg::Quadratic)]
        falloff: FalloffArg,
    },
    /// Writes the face of a rig deformed by a pose.
    Pose {
        /// Rig file made by `fatpad bake`.
        rig: PathBuf,
        /// Pose JSON: `{"handles": {"NAME": [dx, dy, dz], ...}}` (metres, cage-vertex offsets).
        #[arg(long)]
        pose: PathBuf,
        /// Output mesh (.glb or .obj), in the rig file's vertex order.
        #[arg(short, long)]
        output: PathBuf,
        /// `fatpad`: Fat Pad cages; `gc`: the paper's baseline, one plain Green-coordinate cage.
        #[arg(long, value_enum, default_value_t = PoseMode::Fatpad)]
        mode: PoseMode,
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
    /// Rigs a head of any topology: fits the template, carries the pads over, bakes.
    Rig(rig_cmd::RigArgs),
}

fn main() -> ExitCode {
    // A panic is a bug, not an answer: print one line, no backtrace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("fatpad: internal error: {info}");
    }));
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help and --version: clap's own output, exit 0.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // Usage errors get the same one-line form as every other bad input.
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("bad arguments").trim_start_matches("error: ");
            eprintln!("fatpad: error: {first} (see `fatpad --help`)");
            return ExitCode::from(2);
        }
    };
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let result = run(cli.command, &mut out).and_then(|()| out.flush().map_err(anyhow::Error::from));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fatpad: error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The error and its causes on one line: "context: cause: cause".
fn one_line(e: &anyhow::Error) -> String {
    format!("{e:#}").replace('\n', " ")
}

fn run(command: Command, out: &mut impl Write) -> Result<()> {
    match command {
        Command::Geodesic { mesh, sources, max_distance } => geodesic(&mesh, &sources, max_distance, out),
        Command::Green { cage, points } => green(&cage, &points, out),
        Command::Hausdorff { a, b, json } => hausdorff(&a, &b, json, out),
        Command::Inspect { mesh, json } => inspect(&mesh, json, out),
        Command::Face(args) => face::run(&args),
        Command::Expression(args) => expression::run(&args),
        Command::Fit(args) => fit::run(&args, out),
        Command::Rig(args) => rig_cmd::run(&args, out),
        Command::Pose { rig, pose, output, mode } => pose_command(&rig, &pose, &output, mode),
        Command::Convert { input, output, weld } => convert(&input, &output, weld),
        Command::Bake { face, template, output, falloff } => {
            let params = fatpad_core::rig::BakeParams { falloff: falloff.into(), ..Default::default() };
            bake_command(&face, template.as_deref(), &output, &params, out)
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

fn load(path: &Path) -> Result<ImportedMesh> {
    fatpad_gltf::load_mesh(path).with_context(|| format!("cannot read {}", path.display()))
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
    let text = std::fs::read_to_string(points_path)
        .with_context(|| format!("cannot read {}", points_path.display()))?;
    let points = parse_points(&text).with_context(|| format!("in {}", points_path.display()))?;
    let mut line = String::new();
    for p in points {
        let c = cage.coordinates(p)?;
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
        }
        points.push(DVec3::from_array(xyz));
    }
    Ok(points)
}

fn hausdorff(a_path: &Path, b_path: &Path, json: bool, out: &mut impl Write) -> Result<()> {
    let a = load(a_path)?;
    let b = load(b_path)?;
    let r = fatpad_core::hausdorff::hausdorff(&a.welded.mesh, &b.welded.mesh)?;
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
    out: &mut impl Write,
) -> Result<()> {
    let template = match template {
        Some(p) => template::Template::load(p)?,
        None => template::Template::hm08()?,
    };
    let face = bake::load_face(face_path)?;
    let rig = bake::bake_face(&face, &template, params)?;
    let rigged = fatpad_gltf::rig::RiggedFace {
        targets: face.targets.clone(),
        ..fatpad_gltf::rig::RiggedFace::from_imported(&face.mesh, Some(face.base_vertex.clone()))
    };
    let bytes = fatpad_gltf::rig::write_rig_glb(&rigged, &rig)?;
    std::fs::write(output, &bytes).with_context(|| format!("cannot write {}", output.display()))?;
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

/// Reads `{"handles": {"NAME": [dx, dy, dz]}}`.
fn read_pose(path: &Path) -> Result<fatpad_core::rig::Pose> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    parse_pose(&text).with_context(|| format!("in {}", path.display()))
}

fn parse_pose(text: &str) -> Result<fatpad_core::rig::Pose> {
    let v: serde_json::Value = serde_json::from_str(text).context("not JSON")?;
    let handles = v
        .get("handles")
        .and_then(|h| h.as_object())
        .context(r#"expected {"handles": {"NAME": [dx, dy, dz], ...}}"#)?;
    let mut pose = fatpad_core::rig::Pose::default();
    for (name, offset) in handles {
        let xyz = offset
            .as_array()
            .filter(|a| a.len() == 3)
            .and_then(|a| a.iter().map(|x| x.as_f64()).collect::<Option<Vec<f64>>>())
            .with_context(|| format!("handle `{name}`: expected [dx, dy, dz] numbers"))?;
        pose.offsets.insert(name.clone(), DVec3::new(xyz[0], xyz[1], xyz[2]));
    }
    Ok(pose)
}

fn pose_command(rig_path: &Path, pose_path: &Path, output: &Path, mode: PoseMode) -> Result<()> {
    let bytes = std::fs::read(rig_path).with_context(|| format!("cannot read {}", rig_path.display()))?;
    let (face, rig) = fatpad_gltf::rig::read_rig_glb(&bytes)
        .with_context(|| format!("cannot read the rig of {}", rig_path.display()))?;
    let pose = read_pose(pose_path)?;
    let welded = match mode {
        PoseMode::Fatpad => rig.deform(&pose)?,
        PoseMode::Gc => {
            let gc = fatpad_core::rig::GcBaseline::new(&rig, &fatpad_core::rig::BakeParams::default())?;
            gc.deform(&rig, &pose)?
        }
    };
    // Smooth normals on the welded surface, so seams stay invisible.
    let welded_normals = TriMesh::new(welded.clone(), rig.triangles.clone()).vertex_normals();
    let positions: Vec<DVec3> = face.render_to_welded.iter().map(|&w| welded[w as usize]).collect();
    let normals: Vec<DVec3> = face.render_to_welded.iter().map(|&w| welded_normals[w as usize]).collect();
    write_mesh(output, &positions, &face.triangles, Some(normals), face.uvs.clone())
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

/// The rig of a file, if it has one (`mesh.extras.fatpad.pads`); an error if it has
/// one that cannot be read.
fn rig_report(path: &Path, m: &ImportedMesh) -> Result<Option<RigReport>> {
    let has_rig = m.extras.as_ref().and_then(|e| e.pointer("/fatpad/pads")).is_some();
    if !has_rig {
        return Ok(None);
    }
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (_, rig) = fatpad_gltf::rig::read_rig_glb(&bytes)
        .with_context(|| format!("cannot read the rig of {}", path.display()))?;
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
                    skin.positions[h.vertex as usize],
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
    // DESIGN.md: flag handles whose skin point follows little of the cage move.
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
                "position": rig.rest[h.vertex as usize].to_array(),
                "skin_factor": h.skin_factor,
            })
        })
        .collect();
    let transfer = m.extras.as_ref().and_then(|e| e.get("fatpadTransfer"));
    let json = serde_json::json!({
        "pads": rig.pads.len(),
        "handles": handles,
        "landmarks": transfer.and_then(|t| t.get("landmarks")).cloned().unwrap_or(serde_json::Value::Null),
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
