//! The head-frame search on a head turned far from every axis-aligned start: an
//! egg-shaped head (its back rounder than its front, a nose and a chin) turned 110°
//! about the vertical is found facing the right way, not back to front. An egg is
//! nearly symmetric front to back, so a search that judges its starts after a step or
//! two can keep only back-to-front survivors; this test catches that.

use fatpad_core::register::{detect_head_frame, RegisterParams};
use fatpad_core::{shapes, DVec3, TriMesh};

/// An egg-shaped head with a nose (unit directions → radius), metres, +Y up, +Z front;
/// `egg` makes the back fuller than the front (0: the head of `frame_bound.rs`).
fn head_egg(egg: f64) -> TriMesh {
    let mut m = shapes::icosphere(3, 1.0);
    for p in &mut m.positions {
        let d = p.normalize();
        let nose = 0.3 * (-(d - DVec3::new(0.0, -0.1, 1.0).normalize()).length_squared() / 0.03).exp();
        let chin = 0.1 * (-(d - DVec3::new(0.0, -0.7, 0.7).normalize()).length_squared() / 0.05).exp();
        // Egg: the back (−Z) a little fuller than the front.
        let back = 1.0 - egg * d.z;
        *p = DVec3::new(0.075 * d.x, 0.11 * d.y, 0.095 * d.z * back) * (1.0 + nose + chin);
    }
    m
}

/// `m` turned `degrees` about +Y and scaled by `scale`.
fn turned(m: &TriMesh, degrees: f64, scale: f64) -> (TriMesh, DVec3) {
    let (sin, cos) = degrees.to_radians().sin_cos();
    let mut t = m.clone();
    for p in &mut t.positions {
        *p = DVec3::new(p.x * cos + p.z * sin, p.y, -p.x * sin + p.z * cos) * scale;
    }
    // Where the template's front (+Z) points in the target.
    (t, DVec3::new(sin, 0.0, cos))
}

#[test]
fn a_head_turned_110_degrees_is_found_facing_front() {
    for egg in [0.0, 0.12] {
        let template = head_egg(egg);
        let (target, front) = turned(&template, 110.0, 1000.0);
        let frame = detect_head_frame(&target, &template, &RegisterParams::default()).expect("the frame");
        let angle = frame.front.angle_between(front).to_degrees();
        assert!(
            angle < 3.0,
            "egg {egg}: front {} is {angle:.1}° from the true front {front} (180°: back to front)",
            frame.front
        );
        // The target's nose tip lands on the template's.
        let nose = (0..template.positions.len())
            .max_by(|&a, &b| template.positions[a].z.total_cmp(&template.positions[b].z))
            .expect("vertices");
        let err = frame.to_template.apply(target.positions[nose]).distance(template.positions[nose]);
        assert!(err < 2e-3, "the nose tip lands {err} m from the template's");
    }
}

#[test]
fn every_turn_about_the_vertical_is_found_facing_front() {
    for egg in [0.0, 0.12] {
        let template = head_egg(egg);
        for degrees in (0..360).step_by(20).map(f64::from).chain([45.0, 110.0, 135.0, 250.0]) {
            let (target, front) = turned(&template, degrees, 1.0);
            let frame = detect_head_frame(&target, &template, &RegisterParams::default()).expect("the frame");
            let angle = frame.front.angle_between(front).to_degrees();
            assert!(angle < 3.0, "egg {egg}, turned {degrees}°: front {} is {angle:.1}° off", frame.front);
        }
    }
}
