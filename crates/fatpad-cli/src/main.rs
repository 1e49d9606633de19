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

mod face;
mod template;


#[derive(Parser)]
#[command(name = "fatpad", version, about = "Fat Pad cages for facial posing: geometry tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
        #[arg(long)]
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
    /// Builds the default face (MakeHuman HM08 head, anny 0.6.2) with optional MakeHuman targets.
    Face(face::FaceArgs),
}

fn main() -> ExitCode {
    // A panic is a bug, not an answer: print one line, no backtrace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("fatpad: internal error: {info}");
    }));
    let cli = Cli::parse();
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
    e.chain()
        .any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe))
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
    }
}

fn load(path: &Path) -> Result<ImportedMesh> {
    fatpad_gltf::load_mesh(path).with_context(|| format!("cannot read {}", path.display()))
}

fn geodesic(path: &Path, sources: &[u32], max_distance: Option<f64>, out: &mut impl Write) -> Result<()> {
    if let Some(d) = max_distance {
        if !(d >= 0.0) {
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
        let one = |w: &fatpad_core::hausdorff::OneWayDistance| {
            serde_json::json!({"rms": w.rms, "max": w.max, "mean": w.mean, "max_vertex": w.max_vertex})
        };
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
    writeln!(out, "warnings    {}", warnings.len())?;
    for w in warnings.iter().take(50) {
        writeln!(out, "  {w}")?;
    }
    if warnings.len() > 50 {
        writeln!(out, "  … and {} more (see --json)", warnings.len() - 50)?;
    }
    Ok(())
}
