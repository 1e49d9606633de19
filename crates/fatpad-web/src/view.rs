//! Screen ↔ model geometry of the editor, independent of the DOM so it is tested natively:
//! projecting handles to CSS pixels, picking the handle under a finger, and turning a pointer
//! position into a drag target in the view plane through the handle's skin point.
//!
//! Screen coordinates are CSS pixels from the canvas' top-left corner, +y down.

use glam::{Mat4, Vec3, Vec4Swizzles};

/// Radius of a handle's hit area, CSS px: a 44 px touch target (Apple HIG, WCAG 2.5.5).
pub const HANDLE_HIT_RADIUS_PX: f32 = 22.0;

/// The canvas as a camera sees it: `view_proj` (model → clip), the eye and its size in CSS px.
#[derive(Clone, Copy, Debug)]
pub struct Viewport {
    /// Model → clip space (wgpu depth 0..1).
    pub view_proj: Mat4,
    /// Camera position, model space.
    pub eye: Vec3,
    /// Canvas width, CSS px.
    pub width: f32,
    /// Canvas height, CSS px.
    pub height: f32,
}

impl Viewport {
    /// Where `p` appears on the canvas, or `None` behind the camera.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        let clip = self.view_proj * p.extend(1.0);
        if clip.w <= 1e-9 {
            return None;
        }
        let ndc = clip.xyz() / clip.w;
        Some(((ndc.x + 1.0) * 0.5 * self.width, (1.0 - ndc.y) * 0.5 * self.height))
    }

    /// The point under canvas position `(x, y)` on the plane through `anchor` facing the
    /// camera (normal along the view direction): where a drag of `anchor` goes. `None` when the
    /// ray misses the plane (it cannot for a point in front of the camera).
    pub fn drag_target(&self, x: f32, y: f32, anchor: Vec3) -> Option<Vec3> {
        let inverse = self.view_proj.inverse();
        let ndc = (2.0 * x / self.width.max(1.0) - 1.0, 1.0 - 2.0 * y / self.height.max(1.0));
        let unproject = |z: f32| {
            let p = inverse * glam::Vec4::new(ndc.0, ndc.1, z, 1.0);
            p.xyz() / p.w
        };
        let (near, far) = (unproject(0.0), unproject(1.0));
        let dir = (far - near).normalize_or_zero();
        let normal = (anchor - self.eye).normalize_or_zero();
        let denom = dir.dot(normal);
        if denom.abs() < 1e-6 {
            return None;
        }
        let t = (anchor - near).dot(normal) / denom;
        let hit = near + dir * t;
        hit.is_finite().then_some(hit)
    }
}

/// The handle whose marker is nearest to `(x, y)` within `radius`, among those on screen
/// (`None` entries are hidden: behind the head or the camera).
pub fn pick_handle(markers: &[Option<(f32, f32)>], x: f32, y: f32, radius: f32) -> Option<usize> {
    markers
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.map(|(mx, my)| (i, (mx - x).powi(2) + (my - y).powi(2))))
        .filter(|&(_, d2)| d2 <= radius * radius)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// Marker spacing (CSS px, centre to nearest visible neighbour) at and above which a ring is
/// drawn at full size.
pub const MARKER_FULL_SPACING_PX: f32 = 18.0;

/// Smallest ring scale: a ring never shrinks below this fraction of its size.
pub const MARKER_MIN_SCALE: f32 = 0.5;

/// The scale of each marker's ring: 1 where its nearest visible neighbour is at least
/// [`MARKER_FULL_SPACING_PX`] away, shrinking in proportion below that (down to
/// [`MARKER_MIN_SCALE`]), so crowded rings (a phone, a zoomed-out head) stay apart instead of
/// merging into a blob. Hidden markers get 1. Quadratic in the marker count: 61 handles.
pub fn marker_sizes(markers: &[Option<(f32, f32)>]) -> Vec<f32> {
    markers
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let Some((x, y)) = *m else { return 1.0 };
            let nearest = markers
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .filter_map(|(_, n)| n.map(|(nx, ny)| ((nx - x).powi(2) + (ny - y).powi(2)).sqrt()))
                .fold(f32::INFINITY, f32::min);
            (nearest / MARKER_FULL_SPACING_PX).clamp(MARKER_MIN_SCALE, 1.0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use fatpad_render::{Bounds, OrbitCamera};

    fn viewport(yaw: f32) -> Viewport {
        let bounds = Bounds { min: Vec3::new(-0.09, 0.6, -0.04), max: Vec3::new(0.09, 0.85, 0.17) };
        let mut camera = OrbitCamera::framing(&bounds, 1.5);
        camera.orbit(yaw, 0.2);
        let view_proj = Mat4::from_cols_array_2d(&camera.uniform(1.5).view_proj);
        Viewport { view_proj, eye: camera.eye(), width: 900.0, height: 600.0 }
    }

    #[test]
    fn a_drag_target_projects_under_the_pointer_at_the_anchors_depth() {
        for yaw in [0.0, 0.7, -1.2] {
            let vp = viewport(yaw);
            let anchor = Vec3::new(0.03, 0.75, 0.12);
            let (ax, ay) = vp.project(anchor).expect("in front");
            // Pointer exactly on the anchor: the target is the anchor.
            let same = vp.drag_target(ax, ay, anchor).expect("hit");
            // f32 unprojection through a far plane at 100× the distance: ~0.02 mm, far below a pixel.
            assert!((same - anchor).length() < 1e-4, "{same} vs {anchor}");
            // Elsewhere: the target lies under the pointer, in the plane facing the camera.
            let target = vp.drag_target(ax + 40.0, ay - 25.0, anchor).expect("hit");
            let (tx, ty) = vp.project(target).expect("in front");
            assert!((tx - ax - 40.0).abs() < 0.05 && (ty - ay + 25.0).abs() < 0.05, "{tx} {ty}");
            let forward = (anchor - vp.eye).normalize();
            assert!((target - anchor).dot(forward).abs() < 1e-4);
        }
    }

    #[test]
    fn picking_takes_the_nearest_marker_within_the_touch_radius() {
        let markers = [Some((100.0, 100.0)), None, Some((120.0, 100.0)), Some((400.0, 50.0))];
        assert_eq!(pick_handle(&markers, 112.0, 100.0, HANDLE_HIT_RADIUS_PX), Some(2));
        assert_eq!(pick_handle(&markers, 100.0, 121.0, HANDLE_HIT_RADIUS_PX), Some(0));
        assert_eq!(pick_handle(&markers, 100.0, 123.0, HANDLE_HIT_RADIUS_PX), None);
        assert_eq!(pick_handle(&[None], 0.0, 0.0, HANDLE_HIT_RADIUS_PX), None);
    }

    #[test]
    fn crowded_rings_shrink_and_lonely_ones_keep_their_size() {
        let markers = [Some((0.0, 0.0)), Some((13.0, 0.0)), Some((200.0, 0.0)), None, Some((2.0, 0.0))];
        let sizes = marker_sizes(&markers);
        assert_eq!(sizes[2], 1.0);
        assert_eq!(sizes[3], 1.0);
        assert_eq!(sizes[0], MARKER_MIN_SCALE, "2 px from a neighbour: the smallest ring");
        assert!((sizes[1] - 11.0 / MARKER_FULL_SPACING_PX).abs() < 1e-6);
        assert_eq!(marker_sizes(&[Some((1.0, 1.0))]), vec![1.0]);
    }
}
