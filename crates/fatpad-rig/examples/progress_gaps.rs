//! How often `rig_head` reports progress on a remeshed head: the rig's time, the number
//! of reports and the longest stretches without one (with the reports around them).
//!
//! `cargo run --release -p fatpad-rig --example progress_gaps -- [VERTICES] [RUNS] [--out RIG.glb]`
//! (default 20000 vertices, 1 run; the head as tests/browser/rig-page.test.mjs makes it;
//! `--out` writes the last run's rig file, to compare the bytes of two builds).

#[path = "../tests/common/gaps.rs"]
mod gaps;

fn main() {
    let all: Vec<String> = std::env::args().skip(1).collect();
    let out = all.iter().position(|a| a == "--out").and_then(|i| all.get(i + 1));
    let args: Vec<usize> = all.iter().filter_map(|a| a.parse().ok()).collect();
    let vertices = args.first().copied().unwrap_or(20_000);
    let runs = args.get(1).copied().unwrap_or(1).max(1);
    let template = gaps::template();
    let head = gaps::remeshed_head(&template, vertices);
    println!("head: {} welded vertices", head.mesh.welded.mesh.positions.len());
    for run in 0..runs {
        let r = gaps::measure(&template, &head);
        let mut sorted = r.gaps.clone();
        sorted.sort_by_key(|g| std::cmp::Reverse(g.cpu));
        println!(
            "run {run}: rig_head {:.3} s wall, {:.3} s CPU; {} progress reports; longest gap {:.1} ms wall, {:.1} ms CPU",
            r.total.as_secs_f64(),
            r.total_cpu.as_secs_f64(),
            r.reports,
            r.longest().length.as_secs_f64() * 1e3,
            r.longest_cpu().cpu.as_secs_f64() * 1e3
        );
        let written = std::time::Instant::now();
        let report = fatpad_rig::report_json("head.glb", &head.name, "", &head.mesh, &r.result, 0.0);
        let glb = fatpad_rig::rig_glb(&head, &r.result, &report).expect("rig file").glb;
        if let Some(path) = out {
            std::fs::write(path, &glb).expect("write the rig file");
        }
        println!(
            "  then report and rig file ({} bytes): {:.1} ms",
            glb.len(),
            written.elapsed().as_secs_f64() * 1e3
        );
        for g in sorted.iter().take(8) {
            println!(
                "  {:7.1} ms CPU ({:7.1} ms wall)  {} -> {}",
                g.cpu.as_secs_f64() * 1e3,
                g.length.as_secs_f64() * 1e3,
                gaps::at(g.from),
                gaps::at(g.to)
            );
        }
    }
}
