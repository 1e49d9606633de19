//! Registration benchmark (a `--bench` harness that prints figures): the template
//! (the default face, 3260 vertices) registered onto the default face in centimetres,
//! Z up, at three densities — itself (3k), Loop-subdivided then edge-split to 20k,
//! Loop-subdivided twice (51k). Per target: the frame detection alone, the whole
//! registration with its stages (frame / non-rigid / finish, from the progress
//! callback), and as a baseline in the same run one closest-point pass of the template
//! onto the target (hierarchy build + 3260 queries: the floor of any ICP). Medians
//! over repeats; the machine is noisy, so read ratios.
//!
//! Here rather than in fatpad-core's benches because it reads `public/face.glb`
//! (fatpad-gltf). `cargo bench -p fatpad-cli --bench register`

use std::time::Instant;

use fatpad_core::hausdorff::TriangleBvh;
use fatpad_core::register::{
    detect_head_frame, register, vertices_near_boundary, RegisterParams, RegisterStage, Similarity,
};
use fatpad_core::subdivide::{loop_subdivide, split_longest_edges};
use fatpad_core::{DVec3, TriMesh};

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let template = fatpad_gltf::load_mesh(&root.join("public/face.glb")).expect("face.glb").mesh().clone();
    let free = vertices_near_boundary(&template, 1);
    let to_file = Similarity {
        scale: 100.0,
        rotation: fatpad_core::register::axis_rotations()
            .into_iter()
            .find(|r| r.mul_vec3(DVec3::Y) == DVec3::Z && r.mul_vec3(DVec3::Z) == -DVec3::Y)
            .expect("z-up rotation"),
        translation: DVec3::new(3.0, -20.0, 110.0),
    };
    let once = loop_subdivide(&template);
    let targets: Vec<(&str, TriMesh)> = vec![
        ("3k (the face itself)", template.clone()),
        ("20k (Loop + edge splits)", split_longest_edges(&once, 20_000)),
        ("51k (Loop twice)", loop_subdivide(&once)),
    ];
    let params = RegisterParams::default();
    let repeat = 3;
    println!(
        "template: {} vertices, {} triangles; {} repeats, medians",
        template.positions.len(),
        template.triangles.len(),
        repeat
    );
    println!(
        "{:<26} {:>8} {:>11} {:>10} {:>10} {:>10} {:>10} {:>10} {:>7}",
        "target",
        "vertices",
        "baseline ms",
        "frame ms",
        "total ms",
        "  frame",
        "  nicp",
        "  finish",
        "solves"
    );
    let mut first_total = None;
    for (name, surface) in &targets {
        let target = TriMesh::new(
            surface.positions.iter().map(|&p| to_file.apply(p)).collect(),
            surface.triangles.clone(),
        );
        let baseline = median(
            (0..repeat)
                .map(|_| {
                    let start = Instant::now();
                    let bvh = TriangleBvh::new(&target).expect("bvh");
                    let s: f64 = template
                        .positions
                        .iter()
                        .map(|&p| bvh.closest_point(to_file.apply(p)).distance)
                        .sum();
                    std::hint::black_box(s);
                    start.elapsed().as_secs_f64() * 1e3
                })
                .collect(),
        );
        let frame = median(
            (0..repeat)
                .map(|_| {
                    let start = Instant::now();
                    std::hint::black_box(detect_head_frame(&target, &template, &params).expect("frame"));
                    start.elapsed().as_secs_f64() * 1e3
                })
                .collect(),
        );
        let mut stages = [Vec::new(), Vec::new(), Vec::new()];
        let mut totals = Vec::new();
        let mut solves = 0;
        for _ in 0..repeat {
            let start = Instant::now();
            let mut marks: Vec<(RegisterStage, f64)> = Vec::new();
            let r = register(&template, &[], &free, &target, None, &params, &mut |s, _| {
                marks.push((s, start.elapsed().as_secs_f64() * 1e3))
            })
            .expect("registers");
            let total = start.elapsed().as_secs_f64() * 1e3;
            solves = r.solves;
            let first = |s: RegisterStage| marks.iter().find(|m| m.0 == s).map_or(0.0, |m| m.1);
            let (f, n, e) =
                (first(RegisterStage::Frame), first(RegisterStage::NonRigid), first(RegisterStage::Finish));
            stages[0].push(n - f);
            stages[1].push(e - n);
            stages[2].push(total - e);
            totals.push(total);
        }
        let total = median(totals);
        let base = *first_total.get_or_insert(total);
        println!(
            "{:<26} {:>8} {:>11.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>10.1} {:>7}   ({:.2}x the 3k total)",
            name,
            target.positions.len(),
            baseline,
            frame,
            total,
            median(stages[0].clone()),
            median(stages[1].clone()),
            median(stages[2].clone()),
            solves,
            total / base
        );
    }
}
