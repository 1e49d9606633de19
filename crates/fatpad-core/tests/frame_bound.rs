//! The head-frame search's iteration bounds (`RegisterParams::frame_iterations`,
//! `frame_refine_iterations`): with no ICP iterations at all the search returns the
//! best of its 24 unrefined starts (or a typed `NoFace`), never loops; with its
//! default bounds it finds the frame. Issue 12: every iterative algorithm has a bound
//! a test drives it into.

use fatpad_core::register::{detect_head_frame, RegisterError, RegisterParams};
use fatpad_core::{shapes, DVec3, TriMesh};

/// An egg-shaped head with a nose (unit directions → radius), metres, +Y up, +Z front.
fn head() -> TriMesh {
    let mut m = shapes::icosphere(3, 1.0);
    for p in &mut m.positions {
        let d = p.normalize();
        let nose = 0.3 * (-(d - DVec3::new(0.0, -0.1, 1.0).normalize()).length_squared() / 0.03).exp();
        let chin = 0.1 * (-(d - DVec3::new(0.0, -0.7, 0.7).normalize()).length_squared() / 0.05).exp();
        *p = DVec3::new(0.075 * d.x, 0.11 * d.y, 0.095 * d.z) * (1.0 + nose + chin);
    }
    m
}

#[test]
fn the_frame_search_stops_at_its_iteration_bounds() {
    let template = head();
    // The target: the head turned 100° about Y (10° past an axis-aligned start) and in
    // millimetres.
    let (sin, cos) = 100f64.to_radians().sin_cos();
    let mut target = template.clone();
    for p in &mut target.positions {
        *p = DVec3::new(p.x * cos + p.z * sin, p.y, -p.x * sin + p.z * cos) * 1000.0;
    }
    let full = detect_head_frame(&target, &template, &RegisterParams::default()).expect("the frame");
    assert!((full.front - DVec3::new(sin, 0.0, cos)).length() < 0.05, "front {}", full.front);
    assert!((full.to_template.scale - 1e-3).abs() < 1e-5, "scale {}", full.to_template.scale);
    for (frame_iterations, frame_refine_iterations) in [(0, 0), (1, 0), (0, 2)] {
        let params =
            RegisterParams { frame_iterations, frame_refine_iterations, ..RegisterParams::default() };
        match detect_head_frame(&target, &template, &params) {
            // The bounded result: a valid similarity, finite residual.
            Ok(f) => {
                assert!(f.to_template.is_valid() && f.residual_m.is_finite());
                if frame_iterations + frame_refine_iterations == 0 {
                    // No ICP at all: the best axis-aligned start, 10° off, worse than the search.
                    assert!(
                        f.residual_m > 2.0 * full.residual_m + 1e-4,
                        "{} vs {}",
                        f.residual_m,
                        full.residual_m
                    );
                }
            }
            Err(RegisterError::NoFace { .. }) => {}
            Err(e) => panic!("({frame_iterations}, {frame_refine_iterations}): {e}"),
        }
    }
}
