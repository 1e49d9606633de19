//! Green coordinates benchmark: 20 000 points (half inside, half outside) against a
//! 60-vertex, 116-face sphere-like cage, and deforming them from their coordinates.
//! Prints medians; run with `cargo bench -p fatpad-core --bench green`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use fatpad_core::green::{Cage, DeformedCage};
use fatpad_core::rng::SplitMix64;
use fatpad_core::{shapes, DVec3, TriMesh};

const POINTS: usize = 20_000;
const RUNS: usize = 5;

/// An icosphere (42 vertices, 80 faces) with 18 faces split at their centroid
/// (60 vertices, 116 faces: the size of a closed genus-0 cage with 60 vertices),
/// every vertex then moved to a random radius in [0.85, 1.15]: non-convex, uneven.
fn bench_cage() -> TriMesh {
    let mut mesh = shapes::icosphere(1, 1.0);
    for k in 0..18 {
        let f = k * 4;
        let [a, b, c] = mesh.triangles[f];
        let centre =
            (mesh.positions[a as usize] + mesh.positions[b as usize] + mesh.positions[c as usize]) / 3.0;
        mesh.positions.push(centre.normalize());
        let m = (mesh.positions.len() - 1) as u32;
        mesh.triangles[f] = [a, b, m];
        mesh.triangles.push([b, c, m]);
        mesh.triangles.push([c, a, m]);
    }
    let mut rng = SplitMix64::new(2024);
    for p in &mut mesh.positions {
        *p *= rng.range(0.85, 1.15);
    }
    mesh
}

/// Uniform in the ball of `radius` (rejection), or in the shell [r0, r1].
fn random_in_shell(rng: &mut SplitMix64, r0: f64, r1: f64) -> DVec3 {
    loop {
        let p = DVec3::new(rng.range(-r1, r1), rng.range(-r1, r1), rng.range(-r1, r1));
        let l = p.length();
        if l >= r0 && l <= r1 {
            return p;
        }
    }
}

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort_unstable();
    times[times.len() / 2]
}

fn time<T>(mut f: impl FnMut() -> T) -> Duration {
    let mut times = Vec::with_capacity(RUNS);
    for _ in 0..RUNS {
        let start = Instant::now();
        black_box(f());
        times.push(start.elapsed());
    }
    median(times)
}

fn report(what: &str, n: usize, t: Duration) {
    println!(
        "{what:<34} {:>9.2} ms   {:>12.0} points/s   {:>7.2} µs/point",
        t.as_secs_f64() * 1e3,
        n as f64 / t.as_secs_f64(),
        t.as_secs_f64() * 1e6 / n as f64
    );
}

fn main() {
    let mesh = bench_cage();
    let cage = match Cage::new(mesh) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("benchmark cage is invalid: {e}");
            std::process::exit(1);
        }
    };
    let mut rng = SplitMix64::new(7);
    let inside: Vec<DVec3> = (0..POINTS / 2).map(|_| random_in_shell(&mut rng, 0.0, 0.6)).collect();
    let outside: Vec<DVec3> = (0..POINTS / 2).map(|_| random_in_shell(&mut rng, 1.25, 2.0)).collect();
    let points: Vec<DVec3> = inside.iter().chain(&outside).copied().collect();
    let truly_inside = points.iter().filter(|&&p| cage.winding_number(p) > 0.5).count();
    println!(
        "cage: {} vertices, {} faces; {} points, {} inside by winding number; median of {RUNS} runs",
        cage.vertex_count(),
        cage.face_count(),
        points.len(),
        truly_inside
    );

    let coordinates = |pts: &[DVec3]| cage.coordinates_many(pts).expect("finite points");
    report("coordinates, 10k inside", inside.len(), time(|| coordinates(&inside)));
    report("coordinates, 10k outside", outside.len(), time(|| coordinates(&outside)));
    report("coordinates, 20k mixed", points.len(), time(|| coordinates(&points)));

    let table = coordinates(&points);
    let mut drng = SplitMix64::new(9);
    let moved: Vec<DVec3> = cage
        .vertices()
        .iter()
        .map(|&v| v + DVec3::new(drng.range(-0.1, 0.1), drng.range(-0.1, 0.1), drng.range(-0.1, 0.1)))
        .collect();
    report(
        "deformed cage (normals, stretch)",
        1,
        time(|| DeformedCage::new(&cage, moved.clone()).expect("same vertex count")),
    );
    let deformed = DeformedCage::new(&cage, moved).expect("same vertex count");
    report("deform, 20k points from table", points.len(), time(|| deformed.deform_table(&table)));

    // Accuracy beside the time: reproduction at rest and partition of unity.
    let rest = DeformedCage::new(&cage, cage.vertices().to_vec()).expect("rest pose");
    let back = rest.deform_table(&table).expect("same cage");
    let repro = back.iter().zip(&points).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
    let unity = (0..table.len()).map(|i| (table.phi(i).iter().sum::<f64>() - 1.0).abs()).fold(0.0, f64::max);
    println!("max |Σφv + Σψn − η| = {repro:.2e}, max |Σφ − 1| = {unity:.2e}");
}
