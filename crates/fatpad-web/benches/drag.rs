//! What a drag event costs the page natively, without the GPU (a `--bench` harness that
//! prints figures): `App::pose_changed`'s CPU work for one step of a one-handle drag (the
//! handle nearest the face's middle, symmetry on) with every handle offset a few mm, as
//! `scripts/bench-heads` poses it in the page. Two paths in the same run on the same steps:
//!
//! - whole: `Rig::deform` of the pose, the copy of every render vertex, the finite check and
//!   the smooth normals of every triangle (what each event did before the incremental path);
//! - step: `OpenFace::refresh` inside the gesture (the held handles' terms over their pads,
//!   [`fatpad_core::rig::MovingDeform`]), the copy of their render vertices, the check of those
//!   and the normals around them (`SmoothNormals::update`, bit for bit the whole ones).
//!
//! The drag's solve (`Document::drag_to`) is not timed: the page's `deformMs` does not
//! count it either. Medians over the steps; read the ratio, the machine is shared.
//!
//! `cargo bench -p fatpad-web --bench drag` (the default face; `FATPAD_BENCH_HEADS=DIR` adds
//! `rig-3k.glb`, `rig-20k.glb`, `rig-50k.glb` of DIR, as `scripts/bench-heads` makes them in
//! `target/bench-heads`).

use std::time::Instant;

use fatpad_core::DVec3;
use fatpad_render::SmoothNormals;
use fatpad_web::face::OpenFace;

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// A few mm on every handle, varied in sign and size (`tests/browser/bench/heads.mjs`'s pose).
fn every_handle_pose(face: &OpenFace) -> fatpad_core::rig::Pose {
    face.doc.rig().pose_of_all(|i| {
        let mm =
            |k: usize| (((i * 7 + k * 3) % 5) + 1) as f64 * 0.001 * if (i + k) % 2 == 1 { -1.0 } else { 1.0 };
        DVec3::new(mm(0) * 0.6, mm(1), mm(2) * 0.5)
    })
}

fn points(flat: &[f32]) -> &[[f32; 3]] {
    bytemuck::cast_slice(flat)
}

fn bench(name: &str, bytes: &[u8], steps: usize) {
    let mut face = match OpenFace::from_glb(bytes) {
        Ok(face) => face,
        Err(e) => {
            println!("| {name} | cannot read: {e} |");
            return;
        }
    };
    let pose = every_handle_pose(&face);
    face.doc.set_pose(pose).expect("a pose of the rig's handles");
    face.doc.set_symmetry(true);
    face.refresh().expect("deforms");
    let mut solver = SmoothNormals::new(points(face.rest_positions()), &face.triangles);
    let mut normals = solver.compute(points(face.positions()));
    // The handle nearest the middle of the face's bounds, in x and y.
    let rig = face.doc.rig();
    let (lo, hi) = rig.rest.iter().fold((DVec3::MAX, DVec3::MIN), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let middle = (lo + hi) * 0.5;
    let h = (0..rig.handles.len())
        .min_by(|&a, &b| {
            let d = |k: usize| (face.handle_point(k).as_dvec3() - middle).truncate().length();
            d(a).total_cmp(&d(b))
        })
        .expect("a handle");
    let start = face.handle_point(h).as_dvec3();
    face.doc.begin_drag(h).expect("a handle");
    let (mut whole, mut step, mut refresh, mut moved) = (Vec::new(), Vec::new(), Vec::new(), 0);
    for i in 1..=steps {
        let a = 4.0 * std::f64::consts::PI * i as f64 / steps as f64;
        let target = start + DVec3::new(0.003 * a.sin(), 0.003 * (1.0 - a.cos()), 0.0);
        face.doc.drag_to(h, target).expect("a finite target");

        let t = Instant::now();
        let welded = face.doc.deform();
        let flat = face.to_render(&welded);
        assert!(flat.iter().all(|c| c.is_finite()));
        let all = solver.compute(points(&flat));
        whole.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(all);

        let t = Instant::now();
        face.refresh().expect("deforms");
        refresh.push(t.elapsed().as_secs_f64() * 1e3);
        let positions = points(face.positions());
        match face.moved() {
            Some(render) => {
                assert!(render.iter().all(|&r| positions[r as usize].iter().all(|c| c.is_finite())));
                solver.update(positions, render, &mut normals);
                moved = render.len();
            }
            None => normals = solver.compute(positions),
        }
        step.push(t.elapsed().as_secs_f64() * 1e3);
    }
    face.doc.end_drag(h);
    face.refresh().expect("deforms");
    assert_eq!(face.welded(), face.doc.deform().as_slice(), "the gesture ends on the whole deform");
    // The first step builds the gesture's sum of the still handles (a whole deform and more).
    let first = step[0];
    let (whole, step, refresh) = (median(whole), median(step[1..].to_vec()), median(refresh[1..].to_vec()));
    println!(
        "| {name} | {} | {} | {} | `{}` | {moved} | {whole:.3} | {step:.3} ({refresh:.3} + {:.3}) | {first:.3} | {:.1}× |",
        rig_vertices(&face),
        face.triangles.len(),
        face.doc.rig().handles.len(),
        face.doc.rig().grab_name(h),
        step - refresh,
        whole / step
    );
}

fn rig_vertices(face: &OpenFace) -> usize {
    face.welded().len()
}

fn main() {
    let steps = std::env::var("FATPAD_BENCH_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(60);
    let mut rigs = vec![(
        "default face".to_owned(),
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/rig.glb").to_owned(),
    )];
    if let Ok(dir) = std::env::var("FATPAD_BENCH_HEADS") {
        for k in ["3k", "20k", "50k"] {
            rigs.push((format!("{k} head"), format!("{dir}/rig-{k}.glb")));
        }
    }
    println!("# one drag of {steps} steps, every handle offset, symmetry on; medians (the first step apart)");
    println!("| rig | welded vertices | triangles | handles | dragged | render vertices a step moves | whole ms | step ms (deform + normals) | first step ms | whole / step |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, path) in rigs {
        match std::fs::read(&path) {
            Ok(bytes) => bench(&name, &bytes, steps),
            Err(e) => println!("| {name} | {path}: {e} |"),
        }
    }
}
