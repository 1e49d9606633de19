//! `fatpad rig` against known truth: the default face remeshed into other
//! topologies (subdivided, decimated, subdivided then decimated back to its own
//! density), rigged without landmarks and compared with the HM08 rig of the same
//! surface (`public/rig.glb`): handle skin points, pad areas, all 52 transferred
//! expression units and a pose (docs/transfer.md). Fixtures are generated here with
//! `fatpad_core::remesh`; nothing is committed.

use std::path::Path;

use fatpad_core::hausdorff::hausdorff;
use fatpad_core::register::Similarity;
use fatpad_core::remesh::{decimate, remesh, subdivide};
use fatpad_core::rig::{GcBaseline, Pose, Rig};
use fatpad_core::transfer::pad_area_jaccard;
use fatpad_core::{DVec3, TriMesh};
use fatpad_gltf::rig::RiggedFace;
use glam::{DMat3, DQuat};

mod common;
use common::*;

fn read_rig(path: &Path) -> (RiggedFace, Rig) {
    let bytes = std::fs::read(path).expect("rig file");
    fatpad_gltf::rig::read_rig_glb(&bytes).expect("a rig")
}

/// The default face's welded mesh (the HM08 rig's rest).
fn hm08() -> (RiggedFace, Rig) {
    read_rig(&repo().join("public/rig.glb"))
}

fn write_glb(path: &Path, m: &TriMesh) {
    let bytes = fatpad_gltf::write_glb(&fatpad_gltf::GlbMesh::with_normals(m)).expect("glb");
    std::fs::write(path, bytes).expect("write");
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Per welded vertex, a unit's offset (first render vertex of each).
fn welded_unit(face: &RiggedFace, rig: &Rig, name: &str) -> Vec<DVec3> {
    let (_, per_render) = face.targets.iter().find(|(n, _)| n == name).expect("unit");
    let mut out = vec![DVec3::ZERO; rig.rest.len()];
    for (r, &w) in face.render_to_welded.iter().enumerate().rev() {
        out[w as usize] = per_render[r];
    }
    out
}

struct Figures {
    handle_max_mm: f64,
    handle_median_mm: f64,
    jaccard_min: f64,
    unit_rms_max_mm: f64,
    unit_rms_median_mm: f64,
    pose_rms_mm: f64,
    pose_max_mm: f64,
    gc_rms_mm: f64,
}

/// Template frame → a Z-up, −Y-facing frame in `scale` units per metre, tilted and moved.
fn z_up(scale: f64) -> Similarity {
    let axes = DMat3::from_cols(DVec3::X, DVec3::Z, -DVec3::Y);
    let tilt = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::XYZ, 0.05, -0.08, 0.03));
    Similarity { scale, rotation: tilt * axes, translation: DVec3::new(0.2, -0.9, 1.1) * scale }
}

/// Rigs `mesh` (the default face's surface in another topology) moved into the file
/// frame `truth`, and compares with HM08 in the template's frame.
fn rig_and_compare(name: &str, mesh: &TriMesh, truth: &Similarity) -> Figures {
    let dir = scratch(name);
    let input = dir.join("head.glb");
    let moved =
        TriMesh::new(mesh.positions.iter().map(|&p| truth.apply(p)).collect(), mesh.triangles.clone());
    write_glb(&input, &moved);
    let back = truth.inverse();
    let output = dir.join("rig.glb");
    let report = rig_report(&input, &output, "the moved head");
    // The file's own frame, named: its unit and its up and front axes.
    let frame = &report["frame"];
    let units = match truth.scale.round() as u32 {
        1 => "metres",
        100 => "centimetres",
        1000 => "millimetres",
        s => panic!("no unit of {s} per metre in these tests"),
    };
    let up = truth.rotation * DVec3::Y;
    let axis = |v: DVec3| {
        ["+X", "-X", "+Y", "-Y", "+Z", "-Z"][[DVec3::X, -DVec3::X, DVec3::Y, -DVec3::Y, DVec3::Z, -DVec3::Z]
            .iter()
            .position(|a| a.dot(v) > 0.9)
            .expect("an axis")]
    };
    assert_eq!(frame["units"], units, "{frame}");
    assert_eq!(frame["up_axis"], axis(up), "{frame}");
    assert_eq!(frame["front_axis"], axis(truth.rotation * DVec3::Z), "{frame}");
    let found_up: Vec<f64> =
        frame["up"].as_array().expect("up").iter().filter_map(serde_json::Value::as_f64).collect();
    assert!((DVec3::from_slice(&found_up) - up).length() < 0.05, "up {found_up:?} vs {up}");

    let inspect = inspect_with_valid_cages(&output, name);
    let r = &inspect["rig"];
    let listed = r["handles"].as_array().expect("handles listed");
    assert_eq!(listed.len(), 61);
    for h in listed {
        assert!(h["name"].is_string() && h["twin"].is_string() && h["pad"].is_string(), "{h}");
        assert_eq!(h["position"].as_array().map(Vec::len), Some(3), "{h}");
        assert!(h["skin_factor"].as_f64().is_some_and(|f| f > 0.0), "{h}");
    }
    assert!(r["landmarks"].is_array(), "the landmarks the rig was made from: {r}");
    assert_eq!(r["frame"]["up_axis"], axis(up), "inspect lists the frame the rig was made in: {r}");
    // The reader hands viewers the same facing (the page turns its camera to it).
    let (read_face, _) = read_rig(&output);
    let facing = read_face.facing.expect("a transfer rig stores its facing");
    assert!((facing.up - up).length() < 0.05, "facing up {} vs {up}", facing.up);

    let (ref_face, reference) = hm08();
    let (face, rig) = read_rig(&output);
    assert_eq!(rig.rest.len(), mesh.positions.len(), "the head's own vertices");
    let file = fatpad_gltf::load_mesh(&input).expect("the head file");
    let stored = fatpad_gltf::load_mesh(&output).expect("the rig file");
    let stored = fatpad_rig::FileFrame::stored(stored.extras.as_ref()).expect("the rig's frame");
    assert_eq!((stored.units, stored.up_axis), (Some(units), Some(axis(up))), "the rig file's frame");
    assert!(rig.rest == file.welded.mesh.positions, "the file's own positions, bit for bit");
    // Everything compared in the template's frame.
    let rest: Vec<DVec3> = rig.rest.iter().map(|&p| back.apply(p)).collect();
    let ref_mesh = TriMesh::new(reference.rest.clone(), reference.triangles.clone());
    let own = TriMesh::new(rest.clone(), rig.triangles.clone());

    // Handles: skin points (a point of a triangle of the head, or a vertex), as surface points.
    let mut d = Vec::new();
    for h in &reference.handles {
        let i = rig.handle_index(&h.name).expect("every handle");
        let target = h.point.at(&reference.rest);
        d.push((rig.handles[i].point.at(&rest) - target).length() * 1e3);
        if d[d.len() - 1] > 1.0 {
            let nd = rest.iter().map(|p| (*p - target).length() * 1e3).fold(f64::INFINITY, f64::min);
            eprintln!(
                "{name}: handle {} {:.2} mm off (the head's nearest vertex {nd:.2} mm; point {:?})",
                h.name,
                d[d.len() - 1],
                rig.handles[i].point
            );
        }
    }
    let handle_max_mm = d.iter().copied().fold(0.0, f64::max);
    let handle_median_mm = median(d);

    // Pads.
    let mut jaccard_min: f64 = 1.0;
    for p in &reference.pads {
        let q = rig.pads.iter().find(|q| q.name == p.name).expect("every pad");
        let j = pad_area_jaccard(&own, &q.vertices, &ref_mesh, &p.vertices).expect("jaccard");
        jaccard_min = jaccard_min.min(j);
        if j < 0.85 {
            eprintln!(
                "{name}: pad {} Jaccard {j:.3} ({} vs {} vertices)",
                p.name,
                q.vertices.len(),
                p.vertices.len()
            );
        }
    }

    // Units: every transferred expression against the original, as surfaces. The rest
    // surfaces' own distance is the floor of that measure (printed).
    let rest_h = hausdorff(&own, &ref_mesh).expect("hausdorff");
    eprintln!("{name}: rest surfaces RMS Hausdorff {:.3} mm", rest_h.rms * 1e3);
    assert_eq!(ref_face.targets.len(), 52, "the HM08 rig's 52 units");
    let mut units_mm: Vec<(f64, &str)> = Vec::new();
    for (unit, _) in &ref_face.targets {
        let a: Vec<DVec3> = welded_unit(&face, &rig, unit).iter().map(|&o| back.apply_vector(o)).collect();
        let b = welded_unit(&ref_face, &reference, unit);
        let ma = TriMesh::new(rest.iter().zip(&a).map(|(p, o)| *p + *o).collect(), rig.triangles.clone());
        let mb = TriMesh::new(
            reference.rest.iter().zip(&b).map(|(p, o)| *p + *o).collect(),
            reference.triangles.clone(),
        );
        let h = hausdorff(&ma, &mb).expect("hausdorff");
        units_mm.push((h.rms * 1e3, unit));
        if h.rms > 0.3e-3 {
            eprintln!("{name}: unit {unit} RMS Hausdorff {:.3} mm", h.rms * 1e3);
        }
    }
    let (unit_rms_max_mm, worst_unit) =
        units_mm.iter().copied().max_by(|a, b| a.0.total_cmp(&b.0)).expect("52 units");
    let unit_rms_median_mm = median(units_mm.iter().map(|u| u.0).collect());
    eprintln!(
        "{name}: the 52 units: RMS Hausdorff median {unit_rms_median_mm:.3} mm, worst {unit_rms_max_mm:.3} mm ({worst_unit})"
    );

    // A pose with handles all over the face.
    let offsets: Vec<(&str, DVec3)> = vec![
        ("upperLip.L.corner", DVec3::new(0.004, 0.004, 0.0)),
        ("upperLip.R.corner", DVec3::new(-0.004, 0.004, 0.0)),
        ("brow.L.middle", DVec3::new(0.0, 0.005, 0.0)),
        ("lowerLip.L.inner", DVec3::new(0.0, -0.004, 0.0)),
        ("chin.center", DVec3::new(0.0, -0.004, 0.002)),
        ("middleCheek.R.upper", DVec3::new(0.0, 0.003, 0.002)),
    ];
    let pose = Pose { offsets: offsets.iter().map(|(k, v)| (k.to_string(), *v)).collect() };
    for k in pose.offsets.keys() {
        assert!(reference.handle_index(k).is_some(), "{k}");
    }
    let file_pose =
        Pose { offsets: pose.offsets.iter().map(|(k, v)| (k.clone(), truth.apply_vector(*v))).collect() };
    let posed: Vec<DVec3> = rig.deform(&file_pose).expect("pose").iter().map(|&p| back.apply(p)).collect();
    let pa = TriMesh::new(posed, rig.triangles.clone());
    let pb = TriMesh::new(reference.deform(&pose).expect("pose"), reference.triangles.clone());
    let h = hausdorff(&pa, &pb).expect("hausdorff");

    // The same pose under the plain-GC baseline, built in the rig file's stored frame
    // (what `fatpad pose --mode gc` and the page's worker build), against the HM08 rig's
    // baseline: the comparison of the two deformations means the same on this head.
    let params = fatpad_core::rig::BakeParams::default();
    let frame = face.to_template.expect("a transfer rig stores its frame");
    let gc = GcBaseline::in_frame(&rig, &frame, &params, &mut |_| {}).expect("plain GC in the file's frame");
    let gc_posed: Vec<DVec3> =
        gc.deform(&rig, &file_pose).expect("GC pose").iter().map(|&p| back.apply(p)).collect();
    let gc_ref = GcBaseline::new(&reference, &params).expect("HM08 plain GC");
    let gc_ref =
        TriMesh::new(gc_ref.deform(&reference, &pose).expect("GC pose"), reference.triangles.clone());
    let gc_h = hausdorff(&TriMesh::new(gc_posed, rig.triangles.clone()), &gc_ref).expect("hausdorff");
    // Before: the baseline built in the file's frame with metre lengths and +Z front.
    let naive = match GcBaseline::new(&rig, &params).and_then(|g| g.deform(&rig, &file_pose)) {
        Ok(p) => {
            let p: Vec<DVec3> = p.iter().map(|&q| back.apply(q)).collect();
            let n = hausdorff(&TriMesh::new(p, rig.triangles.clone()), &gc_ref).expect("hausdorff");
            format!("RMS {:.3} mm max {:.3} mm from the HM08 plain-GC pose", n.rms * 1e3, n.max * 1e3)
        }
        Err(e) => format!("not built: {e}"),
    };
    eprintln!(
        "{name}: plain GC in the rig's frame: pose RMS {:.3} mm max {:.3} mm from HM08's; built in the file's frame as before: {naive}",
        gc_h.rms * 1e3,
        gc_h.max * 1e3
    );
    let f = Figures {
        handle_max_mm,
        handle_median_mm,
        jaccard_min,
        unit_rms_max_mm,
        unit_rms_median_mm,
        pose_rms_mm: h.rms * 1e3,
        pose_max_mm: h.max * 1e3,
        gc_rms_mm: gc_h.rms * 1e3,
    };
    eprintln!(
        "{name}: {} vertices; handles max {:.2} mm median {:.2} mm; pad Jaccard min {:.3}; 52 units RMS ≤ {:.3} mm (median {:.3}); pose RMS {:.3} mm max {:.3} mm",
        mesh.positions.len(),
        f.handle_max_mm,
        f.handle_median_mm,
        f.jaccard_min,
        f.unit_rms_max_mm,
        f.unit_rms_median_mm,
        f.pose_rms_mm,
        f.pose_max_mm
    );
    f
}

fn default_surface() -> TriMesh {
    let (_, r) = hm08();
    TriMesh::new(r.rest, r.triangles)
}

#[test]
fn a_subdivided_default_face_rigs_like_the_hm08_rig() {
    let f = rig_and_compare("subdivided", &subdivide(&default_surface()), &z_up(100.0));
    // Subdivision keeps the template's vertices: each handle's closest point is its
    // vertex (to the registration's round-off, well under a micrometre).
    assert!(f.handle_max_mm < 1e-3, "handles {} mm", f.handle_max_mm);
    assert!(f.handle_median_mm <= 1.0);
    assert!(f.jaccard_min >= 0.85);
    assert!(f.unit_rms_max_mm <= 0.3, "the worst of the 52 units: RMS {} mm", f.unit_rms_max_mm);
    assert!(f.pose_rms_mm <= 0.5);
    assert!(f.gc_rms_mm <= 0.5, "plain GC {} mm", f.gc_rms_mm);
}

#[test]
fn a_remeshed_default_face_of_its_own_density_rigs_like_the_hm08_rig() {
    let m = default_surface();
    let n = m.positions.len();
    let f = rig_and_compare("remeshed", &remesh(&m, n).expect("remesh"), &z_up(1000.0));
    // The handle target: every skin point within 3 mm of its HM08 place, the
    // median within 1 mm. A handle is a point of a head triangle (the closest point to
    // the registered template handle), not a vertex: on this remesh, whose quadric
    // decimation thins the temple, no vertex lies within 3 mm of the temple handles'
    // places (the nearest 5.5 mm off), docs/transfer.md. Pad areas (indicator ≥ ½ on
    // both meshes; pad membership at ½, `fatpad_rig::pipeline::transfer_params`): 0.865
    // at the worst pad, over the 0.85.
    assert!(
        f.handle_max_mm <= 3.0 && f.handle_median_mm <= 1.0,
        "handles {} / {} mm",
        f.handle_max_mm,
        f.handle_median_mm
    );
    assert!(f.jaccard_min >= 0.85, "pad Jaccard {}", f.jaccard_min);
    // The 0.3 mm, on every unit. The floor is the rest surfaces' own distance (0.178 mm: the
    // remesh's chords under the original's curved surface, printed above).
    assert!(f.unit_rms_max_mm <= 0.3, "the worst of the 52 units: RMS {} mm", f.unit_rms_max_mm);
    assert!(f.pose_rms_mm <= 0.5);
    assert!(f.gc_rms_mm <= 0.5, "plain GC {} mm", f.gc_rms_mm);
}

#[test]
fn a_decimated_default_face_rigs() {
    let f = rig_and_compare("decimated", &decimate(&default_surface(), 2000), &Similarity::IDENTITY);
    // Six handle places have no vertex within 3 mm on this 2k head (the temples 6.5 mm):
    // the handles are points of its triangles.
    assert!(
        f.handle_max_mm <= 3.0 && f.handle_median_mm <= 1.0,
        "handles {} / {} mm",
        f.handle_max_mm,
        f.handle_median_mm
    );
    assert!(f.jaccard_min >= 0.85, "pad Jaccard {}", f.jaccard_min);
    // Every one of the 52 units within the 0.3 mm. Before a facing-away closest
    // triangle was checked against the other triangles holding the same closest point
    // (`fatpad_core::transfer`, `facing_holder`), mouthClose read 0.329 mm here: three
    // mouth-corner vertices on the template's fold took no offset.
    assert!(f.unit_rms_max_mm <= 0.3, "the worst of the 52 units: RMS {} mm", f.unit_rms_max_mm);
    assert!(f.pose_rms_mm <= 0.5);
    assert!(f.gc_rms_mm <= 0.5, "plain GC {} mm", f.gc_rms_mm);
}

/// The size figure: the 50k-vertex head's rig file (the default face subdivided
/// twice, metres, as `cargo bench -p fatpad-cli --bench rig` rigs it) is at most 12 MB,
/// its morph targets quantised (`KHR_mesh_quantization`, normalized i16) and its rest
/// pose the head's own positions bit for bit.
#[test]
fn a_50k_head_rig_file_is_at_most_12_mb_with_quantised_units() {
    let mesh = subdivide(&subdivide(&default_surface()));
    assert!(mesh.positions.len() > 50_000);
    let dir = scratch("size-50k");
    let input = dir.join("head.glb");
    write_glb(&input, &mesh);
    let output = dir.join("rig.glb");
    ok(&fatpad(&["rig", &input.display().to_string(), "-o", &output.display().to_string()]));
    let bytes = std::fs::read(&output).expect("rig file");
    eprintln!("50k head: {} vertices, rig file {:.2} MB", mesh.positions.len(), bytes.len() as f64 / 1e6);
    assert!(bytes.len() <= 12_000_000, "rig file {} bytes", bytes.len());
    let doc =
        fatpad_gltf::SourceDocument::parse(&bytes, &fatpad_gltf::no_external).expect("glb").json().clone();
    assert_eq!(doc["extensionsRequired"], serde_json::json!(["KHR_mesh_quantization"]));
    let (face, rig) = read_rig(&output);
    assert_eq!(face.targets.len(), 52, "every unit");
    let file = fatpad_gltf::load_mesh(&input).expect("the head file");
    assert!(rig.rest == file.welded.mesh.positions, "the rest pose, bit for bit");
    // The quantised units still match the originals as surfaces (what `rig_and_compare`
    // measures, here on one unit): the 15 µm step is far under the 0.3 mm asked.
    let (ref_face, reference) = hm08();
    let moved = |f: &RiggedFace, r: &Rig| {
        let u = welded_unit(f, r, "jawOpen");
        TriMesh::new(r.rest.iter().zip(&u).map(|(p, o)| *p + *o).collect(), r.triangles.clone())
    };
    let h = hausdorff(&moved(&face, &rig), &moved(&ref_face, &reference)).expect("hausdorff");
    eprintln!("50k head: jawOpen RMS Hausdorff {:.3} mm", h.rms * 1e3);
    assert!(h.rms <= 0.3e-3, "jawOpen RMS {} mm", h.rms * 1e3);
}

#[test]
fn a_mesh_that_is_not_the_face_is_refused_with_exit_2() {
    let dir = scratch("sphere");
    let input = dir.join("ball.glb");
    write_glb(&input, &fatpad_core::shapes::icosphere(3, 0.1));
    let output = dir.join("rig.glb");
    let o = fatpad(&["rig", &input.display().to_string(), "-o", &output.display().to_string()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!output.exists(), "no rig written");
}
