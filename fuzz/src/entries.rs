//! The fuzzing entry functions: arbitrary bytes in, never a panic, a hang or an
//! allocation past the decode budget out. Compiled into the cargo-fuzz targets
//! (`fuzz/fuzz_targets/`) and into the stable replay of `tests/fuzz-corpus/`
//! (`crates/fatpad-editor/tests/fuzz_corpus.rs`), so every input the fuzzer found
//! is checked by a plain `cargo test`.

use std::sync::OnceLock;

use fatpad_core::cage::CageRegion;
use fatpad_core::geodesic::GeodesicSolver;
use fatpad_core::rig::{bake as bake_rig, BakeParams, HandleSpec, PadSpec, Pose, Rig, SkinPoint};
use fatpad_core::DVec3;
use fatpad_gltf::{no_external, read_gltf, read_obj, GltfAsset, MeshSelector};

/// Meshes up to this many welded vertices also go through the geodesic solver and
/// the Hausdorff distance (their iteration bounds are part of what is fuzzed).
const SMALL: usize = 200;

/// glb / glTF / OBJ import: the bytes as glTF (glb magic or JSON) and as OBJ text;
/// every accessor of a parsed glTF is read (each charged to the decode budget);
/// small meshes that import are solved for geodesics and Hausdorff distances.
pub fn mesh(data: &[u8]) {
    if let Ok(asset) = GltfAsset::parse(data, &no_external) {
        for index in 0..asset.root().accessors.len().min(64) {
            let _ = asset.read_accessor(index);
        }
    }
    if let Ok(m) = read_gltf(data, &no_external, MeshSelector::First) {
        numeric(m.mesh());
    }
    if let Ok(m) = read_obj(&String::from_utf8_lossy(data)) {
        numeric(m.mesh());
    }
}

fn numeric(mesh: &fatpad_core::TriMesh) {
    if mesh.positions.len() > SMALL {
        return;
    }
    if let Ok(solver) = GeodesicSolver::new(mesh) {
        if let Ok(field) = solver.solve(&[0], None) {
            assert!(field.distances().iter().all(|d| !d.is_nan()), "NaN geodesic distance");
        }
    }
    if let Ok(r) = fatpad_core::hausdorff::hausdorff(mesh, mesh) {
        // The BVH treats a sliver as its edges, within 1e-6 of the mesh size.
        assert!(r.max.is_finite() && r.max <= 1e-6 * bounds_size(mesh) + 1e-12, "self-distance {}", r.max);
    }
}

fn bounds_size(mesh: &fatpad_core::TriMesh) -> f64 {
    mesh.bounds().map_or(0.0, |(lo, hi)| (hi - lo).length())
}

/// The rig reader (`read_rig_glb`, what the page and `fatpad pose` run on a
/// dropped file); a rig that reads is deformed and dragged.
pub fn rig(data: &[u8]) {
    let Ok((face, rig)) = fatpad_gltf::read_rig_glb(data) else { return };
    exercise(&rig);
    assert_eq!(face.render_to_welded.len(), face.positions.len());
}

fn exercise(rig: &Rig) {
    let rest = rig.deform(&Pose::default()).expect("the rest pose of a valid rig");
    assert_eq!(rest, rig.rest, "the rest pose is the rest mesh");
    if let Some(h) = rig.handles.first() {
        let mut pose = Pose::default();
        pose.offsets.insert(h.name.clone(), DVec3::new(0.001, 0.002, -0.001));
        let _ = rig.deform(&pose);
        let target = h.point.at(&rig.rest) + DVec3::new(0.0, 0.003, 0.0);
        let _ = rig.solve_handle(&Pose::default(), 0, target);
    }
}

/// The committed default rig, read once: what pose JSON is checked against.
fn default_rig() -> &'static Rig {
    static RIG: OnceLock<Rig> = OnceLock::new();
    RIG.get_or_init(|| {
        let bytes = include_bytes!("../../public/rig.glb");
        fatpad_gltf::read_rig_glb(bytes).expect("public/rig.glb reads").1
    })
}

/// The pose file reader (`Import pose…` in the page, `fatpad pose --pose`'s
/// format) against the default rig; a pose that reads is deformed.
pub fn pose_json(data: &[u8]) {
    let rig = default_rig();
    let text = String::from_utf8_lossy(data);
    if let Ok(pose) = fatpad_editor::pose_file::pose_from_json(&text, rig) {
        let _ = rig.deform(&pose);
        let back = fatpad_editor::pose_file::pose_to_json(&pose);
        let again = fatpad_editor::pose_file::pose_from_json(&back, rig).expect("a written pose reads back");
        assert_eq!(again.offsets.len(), pose.offsets.len(), "pose JSON round trip");
        for (name, d) in &pose.offsets {
            let e = again.offsets[name];
            assert!((e - *d).abs().max_element() <= 1e-15 * d.abs().max_element(), "{name}: {d} → {e}");
        }
    }
}

/// The bake on small meshes: the bytes shape a grid of 3–8 × 3–8 vertices (heights,
/// jitter) and one to three pads with handles; a bake that succeeds is exercised.
pub fn bake(data: &[u8]) {
    let mut bytes = data.iter().copied();
    let mut next = move || bytes.next().unwrap_or(0);
    let nx = 3 + usize::from(next() % 6);
    let ny = 3 + usize::from(next() % 6);
    let mut mesh = fatpad_core::shapes::grid(nx, ny, 0.1, 0.0, 0);
    for p in &mut mesh.positions {
        let (a, b) = (next(), next());
        p.z = (f64::from(a) - 128.0) / 128.0 * 0.05;
        p.x += (f64::from(b) - 128.0) / 128.0 * 0.004;
    }
    let n = mesh.positions.len() as u32;
    let pads = 1 + usize::from(next() % 3);
    let mut specs = Vec::new();
    for k in 0..pads {
        // Pad k: the vertex columns of its third of the grid, overlapping by `extra` columns.
        let extra = usize::from(next() % 2);
        let (lo, hi) = (k * nx / pads, ((k + 1) * nx / pads + extra).min(nx));
        let vertices: Vec<u32> = (0..n).filter(|&v| (lo..hi).contains(&(v as usize % nx))).collect();
        if vertices.is_empty() {
            continue;
        }
        let handles = 1 + usize::from(next() % 2);
        let handles = (0..handles)
            .map(|j| HandleSpec {
                name: format!("h{k}.{j}"),
                point: SkinPoint::vertex(vertices[usize::from(next()) % vertices.len()]),
                twin: (next() % 2 == 0).then(|| format!("h{k}.{j}")),
            })
            .collect();
        specs.push(PadSpec {
            name: format!("pad{k}"),
            cage: if next() % 2 == 0 { CageRegion::Upper } else { CageRegion::Lower },
            vertices,
            movable_border: Vec::new(),
            handles,
        });
    }
    if let Ok(rig) = bake_rig(&mesh, &specs, &BakeParams::default(), &mut |_, _, _| {}) {
        exercise(&rig);
    }
}
