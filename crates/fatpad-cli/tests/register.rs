//! Registration of the template onto the real default face (`public/face.glb`) moved
//! into other units and axes, and onto versions of it with another topology, where the
//! true place of every template vertex is known.
//!
//! Figures: `cargo test --release -p fatpad-cli --test register -- --nocapture`.

use std::path::{Path, PathBuf};

use fatpad_core::register::{
    register, vertices_near_boundary, Landmark, LengthUnit, RegisterParams, Registration, Similarity,
};
use fatpad_core::subdivide::{loop_subdivide, split_longest_edges};
use fatpad_core::{DVec3, TriMesh};
use glam::{DMat3, DQuat};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn template() -> TriMesh {
    fatpad_gltf::load_mesh(&repo().join("public/face.glb")).expect("face.glb").mesh().clone()
}

fn template_landmarks() -> Vec<(String, u32)> {
    let text =
        std::fs::read_to_string(repo().join("public/templates/hm08/landmarks.json")).expect("landmarks.json");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    doc["landmarks"]
        .as_array()
        .expect("array")
        .iter()
        .map(|l| {
            (l["name"].as_str().expect("name").to_string(), l["vertex"].as_u64().expect("vertex") as u32)
        })
        .collect()
}

fn transformed(mesh: &TriMesh, s: &Similarity) -> TriMesh {
    TriMesh::new(mesh.positions.iter().map(|&p| s.apply(p)).collect(), mesh.triangles.clone())
}

/// Template frame → a Z-up, −Y-facing file frame in `scale` units per metre, tilted and moved.
fn z_up(scale: f64) -> Similarity {
    let axes = DMat3::from_cols(DVec3::X, DVec3::Z, -DVec3::Y);
    let tilt = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::XYZ, 0.06, 0.1, -0.04));
    Similarity { scale, rotation: tilt * axes, translation: DVec3::new(0.3, -1.1, 0.8) * scale }
}

struct Errors {
    median_mm: f64,
    p90_mm: f64,
    max_mm: f64,
}

/// Distances (template metres → mm) between the deformed template mapped back by the
/// true frame and the template itself, over `mask` vertices.
fn vertex_errors(r: &Registration, truth: &Similarity, template: &TriMesh, mask: &[bool]) -> Errors {
    let back = truth.inverse();
    let mut e: Vec<f64> = r
        .deformed
        .iter()
        .zip(&template.positions)
        .zip(mask)
        .filter(|(_, &m)| m)
        .map(|((&q, &p), _)| 1e3 * (back.apply(q) - p).length())
        .collect();
    e.sort_by(f64::total_cmp);
    let at = |f: f64| e[((e.len() - 1) as f64 * f) as usize];
    Errors { median_mm: at(0.5), p90_mm: at(0.9), max_mm: at(1.0) }
}

fn rotation_error(a: &DMat3, b: &DMat3) -> f64 {
    (*a - *b).to_cols_array().iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The face (not the back of the head, not the neck): in front of the ears.
fn face_mask(template: &TriMesh) -> Vec<bool> {
    template.positions.iter().map(|p| p.z > 0.07 && p.y > 0.63).collect()
}

fn check_frame(r: &Registration, truth: &Similarity, unit: LengthUnit) {
    let expect = truth.inverse();
    let s = &r.frame.to_template;
    assert!((s.scale / expect.scale - 1.0).abs() < 2e-3, "scale {} vs {}", s.scale, expect.scale);
    assert!(
        rotation_error(&s.rotation, &expect.rotation) < 5e-3,
        "{:?} vs {:?}",
        s.rotation,
        expect.rotation
    );
    assert_eq!(r.frame.unit, unit);
    // Up and front, in the file's frame.
    assert!(r.frame.up.dot(truth.rotation * DVec3::Y) > 0.999);
    assert!(r.frame.front.dot(truth.rotation * DVec3::Z) > 0.999);
}

#[test]
fn the_default_face_in_other_units_and_axes_registers_automatically() {
    let template = template();
    let landmarks = template_landmarks();
    let free = vertices_near_boundary(&template, 1);
    let all = vec![true; template.positions.len()];
    let params = RegisterParams::default();
    for (truth, unit, what) in [
        (z_up(100.0), LengthUnit::Centimetres, "cm, Z up, facing -Y"),
        (z_up(1000.0), LengthUnit::Millimetres, "mm, Z up, facing -Y"),
        (
            Similarity {
                scale: 1.0,
                rotation: DMat3::from_quat(DQuat::from_rotation_x(std::f64::consts::PI)),
                translation: DVec3::new(2.0, 0.5, -3.0),
            },
            LengthUnit::Metres,
            "m, upside down, facing -Z",
        ),
    ] {
        let target = transformed(&template, &truth);
        let r = register(&template, &landmarks, &free, &target, None, &params, &mut |_, _| {})
            .expect("registers");
        check_frame(&r, &truth, unit);
        let e = vertex_errors(&r, &truth, &template, &all);
        eprintln!(
            "same topology, {what}: vertex error median {:.4} mm, p90 {:.4} mm, max {:.4} mm; residual rms {:.4} mm; {} solves",
            e.median_mm,
            e.p90_mm,
            e.max_mm,
            1e3 * r.residual_rms_m,
            r.solves
        );
        assert!(e.median_mm < 0.05, "median {} mm", e.median_mm);
        assert!(e.max_mm < 1.0, "max {} mm", e.max_mm);
        // Automatic landmarks land on the template's own landmark vertices.
        for ((name, v), l) in landmarks.iter().zip(&r.landmarks) {
            assert_eq!(name, &l.name);
            let d = 1e3 * (truth.inverse().apply(l.position) - template.positions[*v as usize]).length();
            assert!(d < 0.5, "{name}: {d} mm");
        }
    }
}

/// Registers onto `surface` (template frame) moved by `truth`; returns the errors on
/// the face and on all vertices.
fn other_topology(name: &str, surface: &TriMesh, given: bool) -> (Errors, Errors) {
    let template = template();
    let landmarks = template_landmarks();
    let free = vertices_near_boundary(&template, 1);
    let truth = z_up(100.0);
    let target = transformed(surface, &truth);
    let user: Option<Vec<Landmark>> = given.then(|| {
        landmarks
            .iter()
            .map(|(n, v)| Landmark {
                name: n.clone(),
                position: truth.apply(template.positions[*v as usize]),
            })
            .collect()
    });
    let r = register(
        &template,
        &landmarks,
        &free,
        &target,
        user.as_deref(),
        &RegisterParams::default(),
        &mut |_, _| {},
    )
    .expect("registers");
    check_frame(&r, &truth, LengthUnit::Centimetres);
    let face = vertex_errors(&r, &truth, &template, &face_mask(&template));
    let all = vertex_errors(&r, &truth, &template, &vec![true; template.positions.len()]);
    eprintln!(
        "{name} ({} vertices{}): face median {:.3} mm, p90 {:.3} mm, max {:.3} mm; all median {:.3} mm, max {:.3} mm; residual rms {:.3} mm, max {:.3} mm; {}/{} matched; {} solves",
        surface.positions.len(),
        if given { ", landmarks given" } else { "" },
        face.median_mm,
        face.p90_mm,
        face.max_mm,
        all.median_mm,
        all.max_mm,
        1e3 * r.residual_rms_m,
        1e3 * r.residual_max_m,
        r.matched,
        r.non_free,
        r.solves
    );
    (face, all)
}

#[test]
fn a_loop_subdivided_face_registers_within_a_millimetre() {
    let template = template();
    let surface = loop_subdivide(&template);
    let (face, all) = other_topology("Loop-subdivided face", &surface, false);
    assert!(face.median_mm < 1.0 && all.median_mm < 1.0, "{} {}", face.median_mm, all.median_mm);
    assert!(face.p90_mm < 2.0);
    let (face, _) = other_topology("Loop-subdivided face", &surface, true);
    assert!(face.median_mm < 1.0);
}

#[test]
fn an_irregularly_split_face_registers_within_a_millimetre() {
    let template = template();
    let surface = split_longest_edges(&template, 9000);
    let (face, all) = other_topology("split-edge face", &surface, false);
    assert!(face.median_mm < 1.0 && all.median_mm < 1.0, "{} {}", face.median_mm, all.median_mm);
    assert!(face.p90_mm < 2.0);
}

#[test]
fn the_landmark_file_matches_the_default_face() {
    let template = template();
    let text =
        std::fs::read_to_string(repo().join("public/templates/hm08/landmarks.json")).expect("landmarks.json");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let head: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(repo().join("public/templates/hm08/head.json")).expect("head.json"),
    )
    .expect("JSON");
    let base = head["base_vertices"].as_array().expect("base vertices");
    let list = doc["landmarks"].as_array().expect("landmarks");
    assert!((10..=20).contains(&list.len()));
    for l in list {
        let v = l["vertex"].as_u64().expect("vertex") as usize;
        assert_eq!(l["baseVertex"], base[v], "{l}");
        let p = l["position"].as_array().expect("position");
        let want = template.positions[v];
        for (k, c) in p.iter().enumerate() {
            assert!((c.as_f64().expect("number") - want[k]).abs() < 1e-6, "{l}");
        }
        // Twins mirror each other.
        let name = l["name"].as_str().expect("name");
        if let Some(stem) = name.strip_suffix("Left") {
            let twin = list.iter().find(|t| t["name"] == format!("{stem}Right")).expect("twin");
            let t = template.positions[twin["vertex"].as_u64().expect("vertex") as usize];
            assert!((t - DVec3::new(-want.x, want.y, want.z)).length() < 1e-6, "{name}");
        }
    }
}
