//! The longest stretch without a progress report while `rig_head` rigs a head: shared
//! by the test (tests/progress.rs) and the measurement (examples/progress_gaps.rs).
// Each of the two uses part of it.
#![allow(dead_code)]

use std::time::{Duration, Instant};

use fatpad_core::{DVec3, TriMesh};
use fatpad_rig::{Flow, Head, Progress, RigResult, Template, TemplateRig};

/// The default face (the template's own file).
pub const FACE: &[u8] = include_bytes!("../../../../public/face.glb");
/// The template's landmarks.
pub const LANDMARKS: &str = include_str!("../../../../public/templates/hm08/landmarks.json");

/// The built-in template on the default face.
pub fn template() -> TemplateRig {
    let t = Template::hm08().expect("built-in template");
    TemplateRig::new(FACE, "face.glb", &t, LANDMARKS).expect("template rig")
}

/// A plain head of another topology, as the page's rig test makes it
/// (crates/fatpad-cli/examples/remesh.rs with `--cm-z-up`): the default face's welded
/// surface remeshed to about `vertices` vertices, in centimetres and Z-up, read back from
/// a `.glb` with normals only.
pub fn remeshed_head(template: &TemplateRig, vertices: usize) -> Head {
    let m = fatpad_core::remesh::remesh(template.mesh(), vertices).expect("remesh");
    let moved = m.positions.iter().map(|&p| DVec3::new(p.x, -p.z, p.y) * 100.0).collect();
    let m = TriMesh::new(moved, m.triangles);
    let bytes = fatpad_gltf::write_glb(&fatpad_gltf::GlbMesh::with_normals(&m)).expect("glb");
    fatpad_rig::load_head(&bytes, Some("glb"), &fatpad_gltf::no_external, None, "head.glb").expect("head")
}

/// The CPU time this thread has run (Linux: `/proc/thread-self/schedstat`, nanoseconds;
/// zero elsewhere): what a stretch costs, whatever else the machine runs (the wall time
/// of a stretch on a loaded machine is mostly waiting for a core).
pub fn thread_cpu_time() -> Duration {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .map_or(Duration::ZERO, Duration::from_nanos)
}

/// One stretch between two progress reports (the first from the start of the run).
#[derive(Clone, Debug)]
pub struct Gap {
    /// How long, wall clock.
    pub length: Duration,
    /// The CPU time this thread spent in it.
    pub cpu: Duration,
    /// The report before it (`None`: the start of the run).
    pub from: Option<Progress>,
    /// The report that ended it (`None`: the end of the run).
    pub to: Option<Progress>,
}

/// What one run measured.
pub struct Run {
    /// `rig_head`'s wall time.
    pub total: Duration,
    /// Its CPU time.
    pub total_cpu: Duration,
    /// Progress reports heard.
    pub reports: usize,
    /// Every stretch, in order (start → first report, …, last report → the end).
    pub gaps: Vec<Gap>,
    /// The rig.
    pub result: RigResult,
}

impl Run {
    /// The longest stretch, wall clock.
    pub fn longest(&self) -> &Gap {
        self.gaps.iter().max_by_key(|g| g.length).expect("a run has a stretch")
    }

    /// The longest stretch in CPU time.
    pub fn longest_cpu(&self) -> &Gap {
        self.gaps.iter().max_by_key(|g| g.cpu).expect("a run has a stretch")
    }
}

/// Rigs `head` (automatic landmarks), timing every stretch between progress reports.
pub fn measure(template: &TemplateRig, head: &Head) -> Run {
    let (started, started_cpu) = (Instant::now(), thread_cpu_time());
    let (mut last, mut last_cpu) = (started, started_cpu);
    let mut from = None;
    let mut gaps = Vec::new();
    let r = fatpad_rig::rig_head(template, &head.mesh, None, &mut |p| {
        let (now, now_cpu) = (Instant::now(), thread_cpu_time());
        gaps.push(Gap { length: now - last, cpu: now_cpu - last_cpu, from, to: Some(p) });
        (last, last_cpu) = (now, now_cpu);
        from = Some(p);
        Flow::Continue
    });
    let (end, end_cpu) = (Instant::now(), thread_cpu_time());
    let result = r.expect("the head rigs");
    let reports = gaps.len();
    gaps.push(Gap { length: end - last, cpu: end_cpu - last_cpu, from, to: None });
    Run { total: end - started, total_cpu: end_cpu - started_cpu, reports, gaps, result }
}

/// A stage and step as a line says it.
pub fn at(p: Option<Progress>) -> String {
    match p {
        Some(p) => format!("{} {}/{}", p.stage.label(), p.done, p.total),
        None => "-".into(),
    }
}
