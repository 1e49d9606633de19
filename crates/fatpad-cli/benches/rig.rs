//! `fatpad rig` benchmarks (a `--bench` harness that prints figures): the default face
//! in three topologies (its own 3.3k vertices, a 20k remesh, a 52k subdivision), each
//! rigged by the whole command (I/O included), beside `fatpad bake` of the default face
//! in the same run; then per rig the file size and one deform with every handle moved
//! (what a drag costs natively), medians over repeats. Read ratios: the machine is shared.
//!
//! `cargo bench -p fatpad-cli --bench rig`; `FATPAD_BENCH_KEEP=DIR` also writes each head
//! there (`head-3k.glb`, `head-20k.glb`, `head-50k.glb`) for profiling single runs;
//! `FATPAD_BENCH_BASELINE=BIN` times another `fatpad` binary (e.g. one built from
//! main) on the same heads in the same run.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use fatpad_core::remesh::{remesh, subdivide};
use fatpad_core::{DVec3, TriMesh};

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn timed_ms(repeat: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..repeat)
            .map(|_| {
                let start = Instant::now();
                f();
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

/// CPU seconds (user + system) of this process's waited-for children so far, from
/// `/proc/self/stat` (Linux; `None` elsewhere). On a shared, loaded machine the wall
/// clock of a child mostly measures the queue for a core; its CPU time does not.
fn children_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split(' ').collect();
    // cutime and cstime are fields 16 and 17 of the whole line: 14 and 15 here.
    let ticks: f64 = f.get(13)?.parse::<f64>().ok()? + f.get(14)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Median wall time (ms) of `repeat` runs of `f`, and the median CPU time (ms) of the
/// children those runs waited for.
fn timed_cpu_ms(repeat: usize, mut f: impl FnMut()) -> (f64, f64) {
    let mut wall = Vec::new();
    let mut cpu = Vec::new();
    for _ in 0..repeat {
        let c0 = children_cpu_s();
        let start = Instant::now();
        f();
        wall.push(start.elapsed().as_secs_f64() * 1e3);
        if let (Some(a), Some(b)) = (c0, children_cpu_s()) {
            cpu.push((b - a) * 1e3);
        }
    }
    (median(wall), if cpu.is_empty() { f64::NAN } else { median(cpu) })
}

fn run(args: &[&str]) {
    run_with(env!("CARGO_BIN_EXE_fatpad"), args)
}

fn run_with(bin: &str, args: &[&str]) {
    let o = Command::new(bin).args(args).output().expect("fatpad runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = std::env::temp_dir().join(format!("fatpad-bench-rig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let face = root.join("public/face.glb");
    let bytes = std::fs::read(&face).expect("public/face.glb");
    let imported =
        fatpad_gltf::read_gltf(&bytes, &fatpad_gltf::no_external, Default::default()).expect("face");
    let surface = imported.welded.mesh.clone();
    let repeat: usize = std::env::var("FATPAD_BENCH_REPEAT").ok().and_then(|r| r.parse().ok()).unwrap_or(3);

    let out = dir.join("baked.glb");
    let (f, o) = (face.display().to_string(), out.display().to_string());
    let (bake_ms, bake_cpu) = timed_cpu_ms(repeat, || run(&["bake", &f, "-o", &o]));
    println!("baseline: fatpad bake public/face.glb: median {bake_ms:.0} ms wall, {bake_cpu:.0} ms CPU");

    let heads: Vec<(&str, TriMesh)> = vec![
        ("3k (default face itself)", surface.clone()),
        // Subdivided twice first: one subdivision (12.9k vertices) is too coarse to remesh to 20k.
        ("20k (remeshed)", remesh(&subdivide(&subdivide(&surface)), 20_000).expect("remesh")),
        ("50k (subdivided twice)", subdivide(&subdivide(&surface))),
    ];
    let keep = std::env::var_os("FATPAD_BENCH_KEEP").map(std::path::PathBuf::from);
    let baseline = std::env::var("FATPAD_BENCH_BASELINE").ok();
    for (name, mesh) in &heads {
        let input = dir.join("head.glb");
        let glb = fatpad_gltf::write_glb(&fatpad_gltf::GlbMesh::with_normals(mesh)).expect("glb");
        if let Some(k) = &keep {
            let short = name.split(' ').next().unwrap_or("head");
            std::fs::write(k.join(format!("head-{short}.glb")), &glb).expect("write kept head");
        }
        std::fs::write(&input, glb).expect("write");
        let rig_path = dir.join("rig.glb");
        let (i, r) = (input.display().to_string(), rig_path.display().to_string());
        let (rig_ms, rig_cpu) = timed_cpu_ms(repeat, || run(&["rig", &i, "-o", &r]));
        if let Some(bin) = &baseline {
            let old = dir.join("rig-baseline.glb").display().to_string();
            let (base_ms, base_cpu) = timed_cpu_ms(repeat, || run_with(bin, &["rig", &i, "-o", &old]));
            let base_bytes = std::fs::metadata(&old).map_or(0, |m| m.len());
            println!(
                "{name}: baseline {bin}: fatpad rig median {base_ms:.0} ms wall, {base_cpu:.0} ms CPU, \
                 rig file {:.2} MB; this build {rig_ms:.0} ms wall, {rig_cpu:.0} ms CPU \
                 ({:.2}× less CPU)",
                base_bytes as f64 / 1e6,
                base_cpu / rig_cpu
            );
        }
        let file = std::fs::read(&rig_path).expect("rig file");
        let (_, rig) = fatpad_gltf::rig::read_rig_glb(&file).expect("rig reads");
        let pad_vertices: usize = rig.pads.iter().map(|p| p.vertices.len()).sum();
        let pairs: usize = rig.coordinates.iter().map(|c| c.vertices.len()).sum();
        let all = rig.pose_of_all(|k| DVec3::new(0.0005 * (k % 5) as f64, 0.003, 0.001));
        let deform_ms = timed_ms(21, || {
            std::hint::black_box(rig.deform(&all).expect("pose"));
        });
        println!(
            "{name}: {} vertices, {} triangles; fatpad rig median {rig_ms:.0} ms wall, \
             {rig_cpu:.0} ms CPU ({:.1}× bake's CPU); \
             rig file {:.2} MB; {pad_vertices} pad vertices, {pairs} vertex-handle pairs; \
             deform, all {} handles moved: median {deform_ms:.2} ms",
            mesh.positions.len(),
            mesh.triangles.len(),
            rig_cpu / bake_cpu,
            file.len() as f64 / 1e6,
            rig.handles.len()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
