//! The default face's eyes, teeth and mouth (`fatpad face`, docs/default-face.md): read from
//! the committed `public/rig.glb` as a viewer reads them (`fatpad_gltf::read_props`), the
//! eyelids stay outside the eyeballs at rest and in a blink — the rig's eyeBlink units, and the
//! same blink reached with the rig's handles (`fatpad fit`'s fit) — and no static part crosses
//! the skin at rest.

use fatpad_core::deformer::{Deformer, Mode};
use fatpad_core::fit::{fit_pose, FitParams};
use fatpad_core::DVec3;
use fatpad_gltf::rig::RiggedFace;
use fatpad_gltf::PropMesh;

mod common;

fn rig_bytes() -> Vec<u8> {
    std::fs::read(common::repo().join("public/rig.glb")).expect("public/rig.glb")
}

fn prop<'a>(props: &'a [PropMesh], name: &str) -> &'a PropMesh {
    props.iter().find(|p| p.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("no mesh {name}"))
}

/// The sphere through an eyeball's vertices (least squares, exact for points on a sphere):
/// its centre and the largest distance of a vertex from it, so that a point outside the sphere
/// is outside the eyeball mesh (a polyhedron inscribed in it).
fn sphere(points: &[[f32; 3]]) -> (DVec3, f64) {
    // |p|² = 2 p·c + (r² − |c|²): linear in (c, k).
    let mut ata = glam::DMat4::ZERO;
    let mut atb = glam::DVec4::ZERO;
    for p in points {
        let p = DVec3::from_array(p.map(f64::from));
        let row = glam::DVec4::new(2.0 * p.x, 2.0 * p.y, 2.0 * p.z, 1.0);
        ata += glam::DMat4::from_cols(row * row.x, row * row.y, row * row.z, row * row.w);
        atb += row * p.length_squared();
    }
    let x = ata.inverse() * atb;
    let c = x.truncate();
    let r = points.iter().map(|p| (DVec3::from_array(p.map(f64::from)) - c).length()).fold(0.0, f64::max);
    (c, r)
}

/// The smallest distance of a skin vertex outside the sphere (negative: inside), metres.
fn clearance(skin: &[DVec3], (c, r): (DVec3, f64)) -> f64 {
    skin.iter().map(|p| (*p - c).length() - r).fold(f64::INFINITY, f64::min)
}

/// The welded skin with the face's morph targets `units` at weight 1.
fn with_units(face: &RiggedFace, rest: &[DVec3], units: &[&str]) -> Vec<DVec3> {
    let mut out = rest.to_vec();
    for name in units {
        let (_, offsets) = face.targets.iter().find(|(n, _)| n == name).expect("unit");
        // Seam copies carry the same offset: take each welded vertex's first render vertex.
        let mut done = vec![false; rest.len()];
        for (r, &w) in face.render_to_welded.iter().enumerate() {
            if !std::mem::replace(&mut done[w as usize], true) {
                out[w as usize] += offsets[r];
            }
        }
    }
    out
}

#[test]
fn eyelids_stay_outside_the_eyeballs_at_rest_and_in_a_blink() {
    let bytes = rig_bytes();
    let (face, rig) = fatpad_gltf::rig::read_rig_glb(&bytes).expect("rig");
    let props = fatpad_gltf::read_props(&bytes, 0).expect("props");
    let eyes = [("eye.L", "eyeBlinkLeft"), ("eye.R", "eyeBlinkRight")];
    let spheres: Vec<(DVec3, f64)> = eyes.iter().map(|(n, _)| sphere(&prop(&props, n).positions)).collect();
    for ((name, _), (c, r)) in eyes.iter().zip(&spheres) {
        // +X is the face's left; a human eyeball is 11–13 mm in radius.
        assert_eq!(c.x > 0.0, *name == "eye.L", "{name} at {c}");
        assert!((0.010..0.0135).contains(r), "{name}: radius {:.2} mm", r * 1e3);
        eprintln!("{name}: centre {c:.4} m, radius {:.2} mm", r * 1e3);
    }
    let blink = with_units(&face, &rig.rest, &["eyeBlinkLeft", "eyeBlinkRight"]);
    // The same blink reached by moving handles (the fit `fatpad fit` runs, Fat Pad cages).
    let fit = fit_pose(&rig, &blink, Deformer::new(Mode::FatPad, None), &FitParams::default()).expect("fit");
    let poses = [
        ("rest", rig.rest.clone()),
        ("eyeBlinkLeft", with_units(&face, &rig.rest, &["eyeBlinkLeft"])),
        ("eyeBlinkRight", with_units(&face, &rig.rest, &["eyeBlinkRight"])),
        ("both blinks", blink.clone()),
        ("both blinks by the handles", fit.positions.clone()),
    ];
    for (pose, skin) in &poses {
        for ((name, _), s) in eyes.iter().zip(&spheres) {
            let d = clearance(skin, *s);
            eprintln!("{pose}: {name}: smallest eyelid clearance {:.3} mm", d * 1e3);
            assert!(d >= 0.0, "{pose}: the skin passes {:.3} mm into {name}", -d * 1e3);
        }
    }
    // The blink closes the lids: some upper-lid vertex moves down by more than 5 mm (by the
    // units; the handles' fit gets what the cages reach).
    let drop = |skin: &[DVec3]| rig.rest.iter().zip(skin).map(|(a, b)| a.y - b.y).fold(0.0, f64::max);
    eprintln!(
        "lids lowered by {:.1} mm (units), {:.1} mm (handles, fit RMS {:.2} mm from {:.2} mm at rest)",
        drop(&blink) * 1e3,
        drop(&fit.positions) * 1e3,
        fit.vertex_rms * 1e3,
        fit.rest_vertex_rms * 1e3
    );
    assert!(drop(&blink) > 5e-3, "the blink moves the lids by {:.1} mm only", drop(&blink) * 1e3);
}

/// Whether segment `p`–`q` crosses triangle `t` strictly inside both (Möller–Trumbore).
fn crosses(p: DVec3, q: DVec3, [a, b, c]: [DVec3; 3]) -> bool {
    let d = q - p;
    let (e1, e2) = (b - a, c - a);
    let h = d.cross(e2);
    let det = e1.dot(h);
    if det.abs() < 1e-18 {
        return false;
    }
    let s = p - a;
    let u = s.dot(h) / det;
    let qv = s.cross(e1);
    let v = d.dot(qv) / det;
    let t = e2.dot(qv) / det;
    let eps = 1e-6;
    u > eps && v > eps && u + v < 1.0 - eps && t > eps && t < 1.0 - eps
}

#[test]
fn no_static_part_crosses_the_skin_at_rest() {
    let bytes = rig_bytes();
    let (face, _) = fatpad_gltf::rig::read_rig_glb(&bytes).expect("rig");
    let props = fatpad_gltf::read_props(&bytes, 0).expect("props");
    let names: Vec<&str> = props.iter().filter_map(|p| p.name.as_deref()).collect();
    assert_eq!(names, ["eye.L", "eye.R", "teeth.upper", "teeth.lower", "tongue", "mouth"]);
    let skin: Vec<[DVec3; 3]> =
        face.triangles.iter().map(|t| t.map(|v| face.positions[v as usize])).collect();
    let boxes: Vec<(DVec3, DVec3)> =
        skin.iter().map(|t| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]))).collect();
    for prop in &props {
        let points: Vec<DVec3> = prop.positions.iter().map(|p| DVec3::from_array(p.map(f64::from))).collect();
        let mut crossings = 0;
        for t in &prop.triangles {
            for k in 0..3 {
                let (p, q) = (points[t[k] as usize], points[t[(k + 1) % 3] as usize]);
                let (lo, hi) = (p.min(q), p.max(q));
                crossings += skin
                    .iter()
                    .zip(&boxes)
                    .filter(|(_, (a, b))| a.cmple(hi).all() && b.cmpge(lo).all())
                    .filter(|(tri, _)| crosses(p, q, **tri))
                    .count();
            }
        }
        assert_eq!(crossings, 0, "{:?}: {crossings} edge crossings of the skin", prop.name);
    }
}
