//! Pose benchmarks on the default face (a `--bench` harness that prints figures):
//! the bake, one Fat Pad pose with one or every handle moved, the direct-manipulation
//! solve, and the paper's baseline (dense plain-GC evaluation of the same pose) side
//! by side in the same run. Medians over repeats; the machine is noisy, so read ratios.
//!
//! `cargo bench -p fatpad-cli --bench pose`

use std::time::Instant;

use fatpad_core::rig::{BakeParams, GcBaseline, Pose};
use fatpad_core::DVec3;

fn median_ms(repeat: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..repeat)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let face = root.join("public/face.glb");
    let bytes = std::fs::read(&face).expect("public/face.glb");
    let imported =
        fatpad_gltf::read_gltf(&bytes, &fatpad_gltf::no_external, Default::default()).expect("face");
    let mesh = &imported.welded.mesh;
    println!("face: {} welded vertices, {} triangles", mesh.positions.len(), mesh.triangles.len());

    // The bake, as `fatpad bake` runs it, through the committed rig file's reader.
    let status = std::process::Command::new(env!("CARGO"))
        .args(["build", "--release", "--quiet", "-p", "fatpad-cli"])
        .status()
        .expect("cargo build");
    assert!(status.success());
    let exe = root.join("target/release/fatpad");
    let out = std::env::temp_dir().join(format!("fatpad-bench-{}.glb", std::process::id()));
    let bake_ms = median_ms(5, || {
        let s = std::process::Command::new(&exe)
            .arg("bake")
            .arg(&face)
            .arg("-o")
            .arg(&out)
            .output()
            .expect("fatpad bake");
        assert!(s.status.success());
    });
    println!("bake (whole command, incl. I/O): median {bake_ms:.1} ms");
    let (_, rig) = fatpad_gltf::rig::read_rig_glb(&std::fs::read(&out).expect("rig")).expect("rig reads");
    let read_ms = median_ms(20, || {
        let _ = fatpad_gltf::rig::read_rig_glb(&std::fs::read(&out).expect("rig")).expect("rig reads");
    });
    println!("read rig file: median {read_ms:.2} ms");

    let one = Pose { offsets: [(rig.handles[0].name.clone(), DVec3::new(0.0, 0.005, 0.002))].into() };
    let all = rig.pose_of_all(|i| DVec3::new(0.001 * (i % 3) as f64, 0.004, 0.001));
    let fp_one = median_ms(200, || {
        std::hint::black_box(rig.deform(&one).expect("pose"));
    });
    let fp_all = median_ms(200, || {
        std::hint::black_box(rig.deform(&all).expect("pose"));
    });
    let gc_build = Instant::now();
    let gc = GcBaseline::new(&rig, &BakeParams::default()).expect("baseline");
    let gc_build_ms = gc_build.elapsed().as_secs_f64() * 1e3;
    let gc_all = median_ms(50, || {
        std::hint::black_box(gc.deform(&rig, &all).expect("pose"));
    });
    let h = rig.handle_index("brow.L.outer").expect("handle");
    let target = rig.skin_point(&all, h).expect("point") + DVec3::new(0.0, 0.003, 0.0);
    let solve = median_ms(200, || {
        std::hint::black_box(rig.solve_handle(&all, h, target).expect("solve"));
    });
    println!("fatpad deform, 1 handle moved:         median {fp_one:.3} ms");
    println!("fatpad deform, all {} handles moved:   median {fp_all:.3} ms", rig.handles.len());
    println!("plain GC deform (dense), same pose:    median {gc_all:.3} ms  (coordinates of every vertex: {gc_build_ms:.0} ms once)");
    println!("ratio dense GC / fatpad (all handles): {:.1}", gc_all / fp_all);
    println!("direct-manipulation solve, 1 handle:   median {solve:.3} ms");
    let _ = std::fs::remove_file(&out);
}
