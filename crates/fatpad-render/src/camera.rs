//! An orbit camera around a target point and the uniform block the shaders read.
//!
//! The camera is a plain value: input handling (pointer events, gestures) lives in the
//! platform crate and calls [`OrbitCamera::orbit`], [`OrbitCamera::zoom`] and
//! [`OrbitCamera::pan`]. When `fatpad-editor` exists the camera state moves there; the math
//! stays here because the renderer needs the same matrices.

use glam::{Mat3, Mat4, Vec3};

/// An axis-aligned bounding box in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Bounds {
    /// The bounds of `positions`, or `None` when empty or when a coordinate is not finite.
    pub fn from_positions(positions: &[[f32; 3]]) -> Option<Self> {
        // Checked first: `f32::min` silently drops NaN.
        if !positions.iter().flatten().all(|c| c.is_finite()) {
            return None;
        }
        let mut it = positions.iter().map(|p| Vec3::from_array(*p));
        let first = it.next()?;
        let (min, max) = it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)));
        Some(Self { min, max })
    }

    /// The centre of the box.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Radius of the sphere around the box (half its diagonal).
    pub fn radius(&self) -> f32 {
        (self.max - self.min).length() * 0.5
    }
}

/// The camera uniform block of `mesh.wgsl` (`struct Camera`), laid out for `std140`/WGSL
/// uniform rules: a mat4 then vec4s.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CameraUniform {
    /// World → clip, wgpu depth convention (0 at near, 1 at far).
    pub view_proj: [[f32; 4]; 4],
    /// Eye position in world space (w = 1).
    pub eye: [f32; 4],
    /// Direction towards the key light in world space (unit, w = 0).
    pub key_dir: [f32; 4],
    /// Direction towards the fill light in world space (unit, w = 0).
    pub fill_dir: [f32; 4],
}

/// A camera orbiting `target` at `distance`, `basis`'s Y up (+Y unless the model says otherwise).
///
/// `yaw` turns around the up axis (0 looks from the front, `basis`'s +Z, towards −Z, i.e. at a
/// face that looks along +Z); `pitch` tilts up (positive looks from above) and is clamped short
/// of the poles so the view never flips.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// The point the camera looks at and orbits around.
    pub target: Vec3,
    /// Distance from the eye to `target`, metres.
    pub distance: f32,
    /// Rotation around +Y, radians.
    pub yaw: f32,
    /// Elevation, radians, within ±[`OrbitCamera::MAX_PITCH`].
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// The model's right, up and front axes (columns, orthonormal, right-handed): identity
    /// for +Y up and a face looking along +Z; [`OrbitCamera::facing`] makes one for a head
    /// that faces another way (a Z-up scan), so the home view is still its front.
    pub basis: Mat3,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::ZERO,
            distance: 1.0,
            yaw: 0.0,
            pitch: 0.0,
            fov_y: 30f32.to_radians(),
            basis: Mat3::IDENTITY,
        }
    }
}

impl OrbitCamera {
    /// Pitch limit: 89°, so `look_at` with +Y up stays well defined.
    pub const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;
    /// Zoom limits relative to the framed distance are up to the caller; absolute bounds keep
    /// the projection finite.
    const MIN_DISTANCE: f32 = 1e-3;
    const MAX_DISTANCE: f32 = 1e4;

    /// A camera in front of `bounds` (looking along −Z) at the distance where the bounding
    /// sphere fills about 95% of the smaller viewport dimension (the box's corners are empty
    /// space for a head, so the head itself fills less).
    pub fn framing(bounds: &Bounds, aspect: f32) -> Self {
        let mut cam = Self::default();
        cam.frame(bounds, aspect);
        cam
    }

    /// The basis of a model whose top points along `up` and whose face looks along `front`
    /// (`front` is made perpendicular to `up`); `None` if either is zero, not finite, or
    /// they are parallel.
    pub fn facing(up: Vec3, front: Vec3) -> Option<Mat3> {
        let y = up.try_normalize()?;
        let z = (front - y * front.dot(y)).try_normalize()?;
        Some(Mat3::from_cols(y.cross(z), y, z))
    }

    /// Re-targets the camera on `bounds` from the front, keeping the field of view and the
    /// basis.
    pub fn frame(&mut self, bounds: &Bounds, aspect: f32) {
        let radius = bounds.radius().max(1e-3);
        // The tighter half-angle is the vertical one when the viewport is wider than tall.
        let half_v = self.fov_y * 0.5;
        let half_h = (half_v.tan() * aspect.max(1e-3)).atan();
        let half = half_v.min(half_h);
        self.target = bounds.center();
        self.distance = (radius / (half.sin() * 0.95)).clamp(Self::MIN_DISTANCE, Self::MAX_DISTANCE);
        self.yaw = 0.0;
        self.pitch = 0.0;
    }

    /// Eye position in world space.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * (self.basis * Vec3::new(sy * cp, sp, cy * cp))
    }

    /// Turns the camera: `d_yaw` around the up axis, `d_pitch` up (radians).
    pub fn orbit(&mut self, d_yaw: f32, d_pitch: f32) {
        self.yaw = (self.yaw + d_yaw).rem_euclid(std::f32::consts::TAU);
        self.pitch = (self.pitch + d_pitch).clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
    }

    /// Multiplies the distance by `factor` (< 1 moves closer), clamped to `[min, max]`.
    pub fn zoom(&mut self, factor: f32, min: f32, max: f32) {
        if factor.is_finite() && factor > 0.0 {
            let (lo, hi) = (min.max(Self::MIN_DISTANCE), max.min(Self::MAX_DISTANCE));
            self.distance = (self.distance * factor).clamp(lo, hi.max(lo));
        }
    }

    /// Moves the target in the view plane by a screen-space offset in pixels, so that the point
    /// under the pointer at the target's depth follows the pointer. `viewport_height` in pixels.
    pub fn pan(&mut self, dx_px: f32, dy_px: f32, viewport_height: f32) {
        if viewport_height <= 0.0 {
            return;
        }
        let world_per_px = 2.0 * self.distance * (self.fov_y * 0.5).tan() / viewport_height;
        let forward = (self.target - self.eye()).normalize_or_zero();
        let right = forward.cross(self.basis.y_axis).normalize_or_zero();
        let up = right.cross(forward);
        // Dragging right moves the scene right, i.e. the target left.
        self.target += (-dx_px * right + dy_px * up) * world_per_px;
    }

    /// World → view matrix.
    pub fn view(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye(), self.target, self.basis.y_axis)
    }

    /// View → clip matrix for `aspect` = width / height. Near and far scale with the distance so
    /// depth precision follows the zoom.
    pub fn projection(&self, aspect: f32) -> Mat4 {
        let near = self.distance * 0.01;
        let far = self.distance * 100.0;
        // WebGPU's NDC: z in [0, 1], y up (glam calls it the DirectX convention).
        glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), near, far)
    }

    /// The uniform block for this camera with lights attached to the view (a key light above
    /// left of the eye, a dim fill from the right), so the face stays lit while orbiting.
    pub fn uniform(&self, aspect: f32) -> CameraUniform {
        let view = self.view();
        let inv = view.inverse();
        let to_world = |v: Vec3| inv.transform_vector3(v.normalize()).normalize_or_zero();
        let key = to_world(Vec3::new(-0.60, 0.60, 0.52));
        let fill = to_world(Vec3::new(0.75, -0.15, 0.45));
        CameraUniform {
            view_proj: (self.projection(aspect) * view).to_cols_array_2d(),
            eye: self.eye().extend(1.0).to_array(),
            key_dir: key.extend(0.0).to_array(),
            fill_dir: fill.extend(0.0).to_array(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f32 matrix products on unit-sized values: a few ulps of 1.
    const EPS: f32 = 1e-5;

    fn bounds() -> Bounds {
        Bounds { min: Vec3::new(-0.1, 1.5, -0.1), max: Vec3::new(0.1, 1.8, 0.12) }
    }

    #[test]
    fn framing_looks_at_center_from_front() {
        let b = bounds();
        let cam = OrbitCamera::framing(&b, 16.0 / 9.0);
        assert!((cam.target - b.center()).length() < EPS);
        let eye = cam.eye();
        assert!(eye.z > b.max.z && (eye.x - cam.target.x).abs() < EPS);
        // The centre projects to the middle of the screen.
        let clip = Mat4::from_cols_array_2d(&cam.uniform(16.0 / 9.0).view_proj) * b.center().extend(1.0);
        assert!((clip.x / clip.w).abs() < EPS && (clip.y / clip.w).abs() < EPS);
        let z = clip.z / clip.w;
        assert!((0.0..1.0).contains(&z), "depth {z}");
    }

    #[test]
    fn framed_sphere_fits_in_a_portrait_viewport() {
        let b = bounds();
        let aspect = 0.5;
        let cam = OrbitCamera::framing(&b, aspect);
        let vp = Mat4::from_cols_array_2d(&cam.uniform(aspect).view_proj);
        // A point on the bounding sphere to the right of the centre stays inside x in [-1, 1].
        let right = cam.view().inverse().transform_vector3(Vec3::X);
        let p = vp * (b.center() + right * b.radius()).extend(1.0);
        assert!((p.x / p.w).abs() < 1.0, "ndc x {}", p.x / p.w);
    }

    #[test]
    fn orbit_keeps_distance_and_clamps_pitch() {
        let mut cam = OrbitCamera::framing(&bounds(), 1.0);
        let d = cam.distance;
        cam.orbit(1.0, 10.0);
        assert!((cam.pitch - OrbitCamera::MAX_PITCH).abs() < EPS);
        assert!(((cam.eye() - cam.target).length() - d).abs() < EPS * d.max(1.0));
        assert!(cam.view().is_finite());
    }

    #[test]
    fn zoom_clamps_and_ignores_nonsense() {
        let mut cam = OrbitCamera::default();
        cam.zoom(0.5, 0.1, 10.0);
        assert!((cam.distance - 0.5).abs() < EPS);
        cam.zoom(0.0, 0.1, 10.0);
        cam.zoom(f32::NAN, 0.1, 10.0);
        assert!((cam.distance - 0.5).abs() < EPS);
        cam.zoom(1e-6, 0.1, 10.0);
        assert!((cam.distance - 0.1).abs() < EPS);
    }

    #[test]
    fn pan_moves_target_in_view_plane() {
        let mut cam = OrbitCamera::default();
        let before = cam.target;
        cam.pan(100.0, 0.0, 800.0);
        let moved = cam.target - before;
        // Looking along −Z, dragging right moves the target towards −X, not in depth.
        assert!(moved.x < 0.0 && moved.y.abs() < EPS && moved.z.abs() < EPS, "{moved:?}");
        cam.pan(0.0, 0.0, 0.0);
    }

    #[test]
    fn lights_face_the_viewer() {
        let cam = OrbitCamera { yaw: 1.2, pitch: 0.3, ..OrbitCamera::default() };
        let u = cam.uniform(1.0);
        let to_eye = (cam.eye() - cam.target).normalize();
        let key = Vec3::new(u.key_dir[0], u.key_dir[1], u.key_dir[2]);
        assert!((key.length() - 1.0).abs() < EPS);
        assert!(key.dot(to_eye) > 0.5, "key light must come from the viewer's side");
    }

    #[test]
    fn bounds_reject_empty_and_nan() {
        assert!(Bounds::from_positions(&[]).is_none());
        assert!(Bounds::from_positions(&[[0.0, 0.0, 0.0], [0.0, f32::NAN, 0.0]]).is_none());
        let b = Bounds::from_positions(&[[1.0, 2.0, 3.0], [-1.0, 0.0, 5.0]]).expect("finite");
        assert_eq!(b.center(), Vec3::new(0.0, 1.0, 4.0));
    }

    #[test]
    fn a_z_up_head_looking_along_minus_y_is_framed_from_its_front_upright() {
        let b = bounds();
        let mut cam = OrbitCamera::framing(&b, 1.0);
        cam.basis = OrbitCamera::facing(Vec3::Z, Vec3::NEG_Y).expect("a basis");
        // The eye sits in front of the face (−Y of the target), level with it.
        let offset = cam.eye() - cam.target;
        assert!(offset.y < 0.0 && (offset.x.abs() + offset.z.abs()) < EPS * cam.distance);
        // The model's up (+Z) is the screen's up: a point above the centre projects higher.
        let m = Mat4::from_cols_array_2d(&cam.uniform(1.0).view_proj);
        let ndc = |p: Vec3| {
            let c = m * p.extend(1.0);
            c.truncate() / c.w
        };
        let (centre, above) = (ndc(cam.target), ndc(cam.target + Vec3::Z * 0.05));
        assert!(above.y > centre.y + 0.01 && (above.x - centre.x).abs() < EPS);
        // Orbiting turns about the model's up: the eye stays at the target's height in Z.
        cam.orbit(1.0, 0.0);
        assert!((cam.eye().z - cam.target.z).abs() < EPS);
        // Identity for the default face's convention; degenerate input gives none.
        assert_eq!(OrbitCamera::facing(Vec3::Y, Vec3::Z), Some(Mat3::IDENTITY));
        assert_eq!(OrbitCamera::facing(Vec3::Y, Vec3::Y * 2.0), None);
        assert_eq!(OrbitCamera::facing(Vec3::ZERO, Vec3::Z), None);
    }
}
