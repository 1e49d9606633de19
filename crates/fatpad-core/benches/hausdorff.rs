//! Symmetric Hausdorff distance between two ~20k and two ~41k vertex meshes:
//! hierarchy build, queries, and brute force on a subsample for the speed ratio.
//!
//! Run: `cargo bench -p fatpad-core --bench hausdorff`. Prints medians; asserts nothing.

use std::hint::black_box;
use std::time::{Duration, Instant};

use fatpad_core::hausdorff::{distance_exhaustive, hausdorff, one_way_distances, TriangleBvh};
use fatpad_core::rng::SplitMix64;
use fatpad_core::{shapes, TriMesh};

/// Median wall time of `runs` calls of `f`.
fn median<T>(runs: usize, mut f: impl FnMut() -> T) -> Duration {
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            black_box(f());
            start.elapsed()
        })
        .collect();
    times.sort_unstable();
    times[runs / 2]
}

/// A 140 × 140 jittered grid with smooth bumps, plus seeded noise of `noise` metres in z.
fn bumpy_grid(seed: u64, noise: f64) -> TriMesh {
    let mut mesh = shapes::grid(140, 140, 1.0, 0.3, seed);
    let mut rng = SplitMix64::new(seed ^ 0xb0b);
    for p in &mut mesh.positions {
        p.z = 0.05 * ((7.0 * p.x).sin() * (5.0 * p.y).cos()) + rng.range(-noise, noise);
    }
    mesh
}

/// An icosphere of level 6 (40 962 vertices) with radii perturbed by up to `noise`.
fn rough_sphere(seed: u64, noise: f64) -> TriMesh {
    let mut mesh = shapes::icosphere(6, 1.0);
    let mut rng = SplitMix64::new(seed);
    for p in &mut mesh.positions {
        *p *= 1.0 + rng.range(-noise, noise);
    }
    mesh
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn bench_pair(name: &str, a: &TriMesh, b: &TriMesh) {
    println!(
        "{name}: A {} vertices / {} triangles, B {} vertices / {} triangles",
        a.positions.len(),
        a.triangles.len(),
        b.positions.len(),
        b.triangles.len()
    );
    let build = median(7, || TriangleBvh::new(b).expect("valid"));
    let validate = median(7, || b.validate().expect("valid"));
    let bvh_a = TriangleBvh::new(a).expect("valid");
    let bvh_b = TriangleBvh::new(b).expect("valid");
    let queries = median(5, || (one_way_distances(a, &bvh_b), one_way_distances(b, &bvh_a)));
    let total = median(5, || hausdorff(a, b).expect("valid"));
    let report = hausdorff(a, b).expect("valid");
    let n_queries = a.positions.len() + b.positions.len();
    println!(
        "  build BVH over B            {:9.2} ms  (of which validate() {:.2} ms)",
        ms(build),
        ms(validate)
    );
    println!(
        "  queries, both directions    {:9.2} ms  ({:.2} µs per vertex)",
        ms(queries),
        queries.as_secs_f64() * 1e6 / n_queries as f64
    );
    println!("  hausdorff() end to end      {:9.2} ms", ms(total));

    // Brute force on every k-th vertex of A, extrapolated to both directions.
    let step = a.positions.len() / 200;
    let sample: Vec<usize> = (0..a.positions.len()).step_by(step).collect();
    let start = Instant::now();
    let brute: Vec<f64> = sample.iter().map(|&v| distance_exhaustive(b, a.positions[v])).collect();
    let brute_per_vertex = start.elapsed().as_secs_f64() / sample.len() as f64;
    let by_bvh = one_way_distances(a, &bvh_b);
    let worst = sample.iter().zip(&brute).map(|(&v, &d)| (by_bvh[v] - d).abs()).fold(0.0, f64::max);
    let brute_estimate = brute_per_vertex * n_queries as f64;
    println!(
        "  brute force, {} vertices    {:9.2} µs per vertex → {:.1} s for both directions",
        sample.len(),
        brute_per_vertex * 1e6,
        brute_estimate
    );
    println!(
        "  speed-up of the queries     {:9.0}×   (BVH vs brute force differ by at most {worst:.1e} m)",
        brute_estimate / queries.as_secs_f64()
    );
    println!(
        "  result: rms {:.6e} m, max {:.6e} m (A→B rms {:.6e}, B→A rms {:.6e})",
        report.rms, report.max, report.a_to_b.rms, report.b_to_a.rms
    );
}

fn main() {
    bench_pair("140×140 bumpy grid vs perturbed copy", &bumpy_grid(1, 0.0), &bumpy_grid(2, 0.002));
    bench_pair(
        "icosphere level 6 vs radially perturbed copy",
        &shapes::icosphere(6, 1.0),
        &rough_sphere(3, 0.01),
    );
}
