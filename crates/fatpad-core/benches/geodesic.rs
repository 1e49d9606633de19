//! Exact geodesics (window propagation): solve time on bumpy height fields of
//! 64², 128² and 256² vertices, or on an OBJ file.
//!
//! Run: `cargo bench -p fatpad-core --bench geodesic -- [--obj FILE --source V]
//! [--repeat N] [--max-distance D] [--print]`. Prints, per mesh, the vertex count,
//! the time of `GeodesicSolver::new`, and the median and minimum of `solve()` over
//! N repeats (lines `median_ms` / `min_ms`, parsed by `tests/geodesic/oracle.py`).
//! `--print` instead prints the distances, one per line (`inf` beyond the bound):
//! the same output as `fatpad geodesic`. Asserts nothing.

use std::hint::black_box;
use std::time::Instant;

use fatpad_core::geodesic::GeodesicSolver;
use fatpad_core::rng::SplitMix64;
use fatpad_core::{shapes, DVec3, TriMesh};

/// A face-like test surface: an `n × n` grid over the unit square, jittered by 0.2
/// of a cell, with a dozen smooth bumps and dips of a few centimetres and height
/// noise of 2 % of a cell (saddles, convex and concave vertices everywhere), the
/// same recipe as `bumpy()` in `tests/geodesic/oracle.py`.
fn bumpy_height_field(n: usize, seed: u64) -> TriMesh {
    let mut mesh = shapes::grid(n, n, 1.0, 0.2, seed);
    let mut rng = SplitMix64::new(seed ^ 0xface);
    let bumps: Vec<[f64; 4]> = (0..12)
        .map(|_| [rng.next_f64(), rng.next_f64(), rng.range(0.08, 0.25), rng.range(-0.08, 0.08)])
        .collect();
    for p in &mut mesh.positions {
        p.z = bumps
            .iter()
            .map(|&[x, y, r, a]| a * (-((p.x - x).powi(2) + (p.y - y).powi(2)) / (r * r)).exp())
            .sum::<f64>()
            + rng.range(-0.02, 0.02) / (n - 1) as f64;
    }
    mesh
}

/// Minimal OBJ reader: `v x y z` and `f a b c ...` lines (1-based or negative
/// indices, `a/b/c` forms), polygons fanned into triangles; everything else skipped.
fn read_obj(path: &str) -> Result<TriMesh, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for (no, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it
                    .take(3)
                    .map(|t| t.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|e| format!("{path}:{}: bad vertex: {e}", no + 1))?;
                if c.len() != 3 {
                    return Err(format!("{path}:{}: vertex needs 3 coordinates", no + 1));
                }
                positions.push(DVec3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let mut idx = Vec::new();
                for t in it {
                    let first = t.split('/').next().unwrap_or("");
                    let i: i64 =
                        first.parse().map_err(|e| format!("{path}:{}: bad face index: {e}", no + 1))?;
                    let i = if i < 0 { positions.len() as i64 + i } else { i - 1 };
                    idx.push(u32::try_from(i).map_err(|_| format!("{path}:{}: bad index", no + 1))?);
                }
                for k in 1..idx.len().saturating_sub(1) {
                    triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(TriMesh::new(positions, triangles))
}

/// The vertex nearest the centre of the bounding box.
fn central_vertex(mesh: &TriMesh) -> u32 {
    let (lo, hi) = mesh.bounds().unwrap_or((DVec3::ZERO, DVec3::ZERO));
    let c = 0.5 * (lo + hi);
    let mut best = (f64::INFINITY, 0u32);
    for (i, p) in mesh.positions.iter().enumerate() {
        let d = (*p - c).length_squared();
        if d < best.0 {
            best = (d, i as u32);
        }
    }
    best.1
}

fn bench(
    name: &str,
    mesh: &TriMesh,
    source: u32,
    repeat: usize,
    max_distance: Option<f64>,
) -> Result<(), String> {
    let t = Instant::now();
    let solver = GeodesicSolver::new(mesh).map_err(|e| e.to_string())?;
    let build = t.elapsed().as_secs_f64() * 1e3;
    let mut times = Vec::with_capacity(repeat);
    let mut windows = 0;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let field = solver.solve(&[source], max_distance).map_err(|e| e.to_string())?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        windows = black_box(field).window_count();
    }
    times.sort_by(f64::total_cmp);
    println!("mesh {name}");
    println!("vertices {} triangles {} source {source}", mesh.positions.len(), mesh.triangles.len());
    println!("build_ms {build:.3}");
    println!("median_ms {:.3}", times[times.len() / 2]);
    println!("min_ms {:.3}", times[0]);
    println!("windows {windows}");
    Ok(())
}

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let (mut obj, mut source, mut repeat, mut print, mut max_distance) = (None, None, 7usize, false, None);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--obj" => obj = Some(value("--obj")?),
            "--source" => source = Some(value("--source")?.parse::<u32>().map_err(|e| e.to_string())?),
            "--repeat" => repeat = value("--repeat")?.parse().map_err(|e| format!("--repeat: {e}"))?,
            "--max-distance" => {
                max_distance = Some(value("--max-distance")?.parse::<f64>().map_err(|e| e.to_string())?)
            }
            "--print" => print = true,
            "--bench" => {} // added by `cargo bench`
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if let Some(path) = obj {
        let mesh = read_obj(&path)?;
        let source = source.unwrap_or_else(|| central_vertex(&mesh));
        if print {
            let solver = GeodesicSolver::new(&mesh).map_err(|e| e.to_string())?;
            let field = solver.solve(&[source], max_distance).map_err(|e| e.to_string())?;
            let mut out = String::with_capacity(mesh.positions.len() * 20);
            for d in field.distances() {
                out.push_str(&format!("{d}\n"));
            }
            print!("{out}");
            return Ok(());
        }
        return bench(&path, &mesh, source, repeat, max_distance);
    }
    for n in [64, 128, 256] {
        let mesh = bumpy_height_field(n, 1);
        let source = source.unwrap_or_else(|| central_vertex(&mesh));
        bench(&format!("bumpy {n}x{n}"), &mesh, source, repeat, max_distance)?;
    }
    Ok(())
}
