//! Smooth per-vertex normals recomputed from positions and triangles.
//!
//! Normals are area weighted: each triangle adds its unnormalised cross product to its three
//! corners, so large triangles count more and slivers barely count. glTF splits vertices at UV
//! seams; to keep the shading smooth across a seam, vertices at exactly the same rest position
//! share one normal (welded by bit pattern, `-0.0` equal to `0.0`).

use std::collections::HashMap;

/// The normal given to a vertex that no non-degenerate triangle touches. It is never seen on
/// screen (such a vertex is not drawn, or only by zero-area triangles) but it must be finite.
const FALLBACK_NORMAL: [f32; 3] = [0.0, 1.0, 0.0];

/// Area-weighted smooth normals, one per position, unit length.
///
/// Vertices with exactly equal positions share a normal (smooth across UV seams). Triangles that
/// reference a vertex out of range are ignored rather than panicking: validate meshes at the
/// boundary. For repeated calls on the same topology, build a [`SmoothNormals`] once.
pub fn smooth_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    SmoothNormals::new(positions, triangles).compute(positions)
}

/// Precomputed topology for recomputing smooth normals every frame while a mesh deforms.
///
/// The weld map (which render vertices share a position) is taken from the rest positions once;
/// a deformation moves welded duplicates together, so the map stays valid.
#[derive(Clone, Debug)]
pub struct SmoothNormals {
    /// The triangles as given, with out-of-range ones dropped.
    triangles: Vec<[u32; 3]>,
    /// For each render vertex, the index of its welded group.
    group_of: Vec<u32>,
    /// Number of welded groups.
    group_count: usize,
    /// The triangles around each group, ascending (one entry per corner in the group):
    /// `around[around_start[g]..around_start[g + 1]]`.
    around_start: Vec<u32>,
    around: Vec<u32>,
    /// The render vertices of each group: `members[members_start[g]..members_start[g + 1]]`.
    members_start: Vec<u32>,
    members: Vec<u32>,
    /// Scratch of [`SmoothNormals::update`] building a [`Patch`], all `false` / `u32::MAX`
    /// between calls (each build resets only what it set), so a drag step costs its region,
    /// not the mesh.
    seen: Vec<bool>,
    slot: Vec<u32>,
    /// What [`SmoothNormals::update`] redoes for the last moved set it was given: a drag's
    /// steps move the same vertices each event, so the region is found once per gesture.
    patch: Patch,
}

/// The region of the normals a set of moved vertices changes, as flat lists: the triangles
/// whose cross products are needed, and for each group around them the slots of its own
/// triangles in the order [`SmoothNormals::compute`] adds them.
#[derive(Clone, Debug, Default)]
struct Patch {
    /// The moved render vertices this is for (the key); `None` after a whole compute.
    moved: Option<Vec<u32>>,
    /// Triangles around the groups, each once.
    faces: Vec<u32>,
    /// The groups whose normal can change.
    groups: Vec<u32>,
    /// Per group, its triangles as indices into `faces`: `slots[slots_start[i]..slots_start[i + 1]]`.
    slots_start: Vec<u32>,
    slots: Vec<u32>,
    /// The render vertices of those groups, ascending.
    touched: Vec<u32>,
    /// The cross product of each of `faces` (scratch).
    crosses: Vec<[f64; 3]>,
}

/// Compressed rows: for each of `rows` keys, the values paired with it, in the pairs' order.
fn rows_of(rows: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; rows + 1];
    for (k, _) in pairs.clone() {
        start[k as usize + 1] += 1;
    }
    for k in 0..rows {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut values = vec![0u32; start[rows] as usize];
    for (k, v) in pairs {
        values[fill[k as usize] as usize] = v;
        fill[k as usize] += 1;
    }
    (start, values)
}

impl SmoothNormals {
    /// Builds the weld map from the rest `positions` and keeps the valid `triangles`.
    pub fn new(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Self {
        let key = |p: &[f32; 3]| p.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() });
        let mut groups: HashMap<[u32; 3], u32> = HashMap::with_capacity(positions.len());
        let group_of: Vec<u32> = positions
            .iter()
            .map(|p| {
                let next = groups.len() as u32;
                *groups.entry(key(p)).or_insert(next)
            })
            .collect();
        let n = positions.len() as u64;
        let triangles: Vec<[u32; 3]> =
            triangles.iter().copied().filter(|t| t.iter().all(|&i| u64::from(i) < n)).collect();
        let group_count = groups.len();
        let corners = triangles.iter().zip(0u32..).flat_map(|(t, f)| t.map(|i| (group_of[i as usize], f)));
        let (around_start, around) = rows_of(group_count, corners);
        let (members_start, members) = rows_of(group_count, group_of.iter().copied().zip(0u32..));
        let (seen, slot) = (vec![false; group_count], vec![u32::MAX; triangles.len()]);
        Self {
            triangles,
            group_of,
            group_count,
            around_start,
            around,
            members_start,
            members,
            seen,
            slot,
            patch: Patch::default(),
        }
    }

    /// Number of render vertices this was built for.
    pub fn vertex_count(&self) -> usize {
        self.group_of.len()
    }

    /// Unit normals for `positions` (same length and order as at construction; extra positions
    /// get the fallback normal, missing ones are treated as absent).
    pub fn compute(&self, positions: &[[f32; 3]]) -> Vec<[f32; 3]> {
        let mut sums = vec![[0.0f64; 3]; self.group_count];
        for t in &self.triangles {
            let Some(n) = cross(positions, t) else { continue };
            for &i in t {
                let s = &mut sums[self.group_of[i as usize] as usize];
                s[0] += n[0];
                s[1] += n[1];
                s[2] += n[2];
            }
        }
        let unit: Vec<[f32; 3]> = sums.iter().map(unit).collect();
        (0..positions.len())
            .map(|i| self.group_of.get(i).map_or(FALLBACK_NORMAL, |&g| unit[g as usize]))
            .collect()
    }

    /// Brings `normals` (those of [`SmoothNormals::compute`] or of this for the previous
    /// positions) up to date after the render vertices `moved` (and no other) moved to their
    /// place in `positions`: only the groups of the triangles touching a moved vertex are
    /// summed again, each over its own triangles in the order `compute` adds them, so the
    /// result is bit for bit `compute(positions)`. Returns the render vertices whose normal
    /// was rewritten, ascending. Positions or normals not one per vertex: `compute` over all.
    ///
    /// The region is found again only when `moved` differs from the last call's: the steps of
    /// a drag then cost the cross products and sums of the region, nothing else.
    pub fn update(&mut self, positions: &[[f32; 3]], moved: &[u32], normals: &mut Vec<[f32; 3]>) -> &[u32] {
        let n = self.vertex_count();
        if positions.len() != n || normals.len() != n {
            *normals = self.compute(positions);
            self.patch = Patch { touched: (0..n as u32).collect(), ..Patch::default() };
            return &self.patch.touched;
        }
        if self.patch.moved.as_deref() != Some(moved) {
            self.patch = self.patch_of(moved);
        }
        let patch = &mut self.patch;
        for (c, &f) in patch.crosses.iter_mut().zip(&patch.faces) {
            // Every corner has a position (one per vertex, checked above).
            *c = cross(positions, &self.triangles[f as usize]).unwrap_or([0.0; 3]);
        }
        for (i, &g) in patch.groups.iter().enumerate() {
            let (a, b) = (patch.slots_start[i] as usize, patch.slots_start[i + 1] as usize);
            let mut s = [0.0f64; 3];
            for &slot in &patch.slots[a..b] {
                let c = patch.crosses[slot as usize];
                s[0] += c[0];
                s[1] += c[1];
                s[2] += c[2];
            }
            let normal = unit(&s);
            let (a, b) =
                (self.members_start[g as usize] as usize, self.members_start[g as usize + 1] as usize);
            for &v in &self.members[a..b] {
                normals[v as usize] = normal;
            }
        }
        &patch.touched
    }

    /// The region [`SmoothNormals::update`] redoes when the render vertices `moved` move.
    fn patch_of(&mut self, moved: &[u32]) -> Patch {
        let mut seen = std::mem::take(&mut self.seen);
        let mut slot = std::mem::take(&mut self.slot);
        let mut moved_groups = Vec::new();
        for &v in moved {
            if let Some(&g) = self.group_of.get(v as usize) {
                if !std::mem::replace(&mut seen[g as usize], true) {
                    moved_groups.push(g);
                }
            }
        }
        // The groups sharing a triangle with a moved group (the moved ones among them).
        let mut groups = moved_groups.clone();
        for g in moved_groups {
            for &f in self.around_of(g) {
                for i in self.triangles[f as usize] {
                    let h = self.group_of[i as usize];
                    if !std::mem::replace(&mut seen[h as usize], true) {
                        groups.push(h);
                    }
                }
            }
        }
        // Each triangle around those groups once (a triangle's three corners share it).
        let mut faces = Vec::new();
        let (mut slots_start, mut slots) = (vec![0u32], Vec::new());
        let mut touched = Vec::new();
        for &g in &groups {
            for &f in self.around_of(g) {
                if slot[f as usize] == u32::MAX {
                    slot[f as usize] = faces.len() as u32;
                    faces.push(f);
                }
                slots.push(slot[f as usize]);
            }
            slots_start.push(slots.len() as u32);
            let (a, b) =
                (self.members_start[g as usize] as usize, self.members_start[g as usize + 1] as usize);
            touched.extend_from_slice(&self.members[a..b]);
        }
        for &g in &groups {
            seen[g as usize] = false;
        }
        for &f in &faces {
            slot[f as usize] = u32::MAX;
        }
        (self.seen, self.slot) = (seen, slot);
        touched.sort_unstable();
        let crosses = vec![[0.0; 3]; faces.len()];
        Patch { moved: Some(moved.to_vec()), faces, groups, slots_start, slots, touched, crosses }
    }

    /// The triangles around group `g`, ascending, once per corner in the group.
    fn around_of(&self, g: u32) -> &[u32] {
        &self.around[self.around_start[g as usize] as usize..self.around_start[g as usize + 1] as usize]
    }
}

/// The unnormalised normal (edge cross product) of triangle `t`, in f64 (a vertex of a dense
/// face mesh sums a dozen tiny ones); `None` when a corner has no position.
fn cross(positions: &[[f32; 3]], t: &[u32; 3]) -> Option<[f64; 3]> {
    let (a, b, c) =
        (positions.get(t[0] as usize)?, positions.get(t[1] as usize)?, positions.get(t[2] as usize)?);
    let e1 = [f64::from(b[0] - a[0]), f64::from(b[1] - a[1]), f64::from(b[2] - a[2])];
    let e2 = [f64::from(c[0] - a[0]), f64::from(c[1] - a[1]), f64::from(c[2] - a[2])];
    Some([e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]])
}

/// The unit vector of a normal sum, or the fallback normal for a zero or non-finite one.
fn unit(s: &[f64; 3]) -> [f32; 3] {
    let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
    if len > 0.0 && len.is_finite() {
        [(s[0] / len) as f32, (s[1] / len) as f32, (s[2] / len) as f32]
    } else {
        FALLBACK_NORMAL
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tolerance for unit-vector comparisons: f32 rounding of a normalised f64 sum.
    const EPS: f32 = 1e-6;

    fn close(a: [f32; 3], b: [f32; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < EPS)
    }

    #[test]
    fn flat_quad_points_along_ccw_normal() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let t = [[0, 1, 2], [0, 2, 3]];
        for n in smooth_normals(&p, &t) {
            assert!(close(n, [0.0, 0.0, 1.0]), "{n:?}");
        }
        // Reversed winding flips the normal.
        for n in smooth_normals(&p, &[[0, 2, 1], [0, 3, 2]]) {
            assert!(close(n, [0.0, 0.0, -1.0]), "{n:?}");
        }
    }

    #[test]
    fn octahedron_normals_point_outward_radially() {
        let p = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let t = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        let n = smooth_normals(&p, &t);
        for (pi, ni) in p.iter().zip(&n) {
            assert!(close(*pi, *ni), "vertex {pi:?} normal {ni:?}");
        }
    }

    #[test]
    fn area_weighting_prefers_the_big_triangle() {
        // A shared vertex at the origin: a big triangle in z=0 and a small one in x=0.
        let p = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]];
        let n = smooth_normals(&p, &[[0, 1, 2], [0, 3, 4]]);
        // Cross products: (0,0,100) and (0.01,0,0): the normal is almost +Z.
        assert!(n[0][2] > 0.999 && n[0][0] > 0.0, "{:?}", n[0]);
    }

    #[test]
    fn seam_duplicates_share_one_normal() {
        // Two triangles folded at the x=0 edge, the edge vertices duplicated as at a UV seam.
        let p = [
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 1.0],
            [-0.0, 0.0, 0.0], // duplicate of 0, with a negative zero
            [0.0, 1.0, 0.0],  // duplicate of 1
            [1.0, 0.0, 1.0],
        ];
        let t = [[0, 2, 1], [3, 4, 5]];
        let n = smooth_normals(&p, &t);
        assert!(close(n[0], n[3]) && close(n[1], n[4]));
        // The fold is symmetric: the shared normal has no x component.
        assert!(n[0][0].abs() < EPS, "{:?}", n[0]);
    }

    #[test]
    fn degenerate_isolated_and_out_of_range_are_finite() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [5.0, 5.0, 5.0]];
        // A zero-area triangle, and one pointing past the end.
        let n = smooth_normals(&p, &[[0, 1, 2], [0, 1, 99]]);
        assert_eq!(n.len(), 4);
        for v in n {
            assert_eq!(v, FALLBACK_NORMAL);
        }
    }

    /// Property: after random moves of random vertex sets of a jittered grid with seam
    /// duplicates, `update` gives bit for bit what `compute` gives, and rewrites every normal
    /// that changed.
    #[test]
    fn update_after_a_local_move_equals_compute_bit_for_bit() {
        let k = 12usize;
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f32 / (1u64 << 53) as f32
        };
        let mut positions: Vec<[f32; 3]> =
            (0..k * k).map(|i| [(i % k) as f32 * 0.01, (i / k) as f32 * 0.01, 0.002 * next()]).collect();
        // A seam: the middle column duplicated, the right half's triangles on the copies.
        let seam: Vec<u32> = (0..k).map(|r| (r * k + k / 2) as u32).collect();
        let copy_of =
            |v: u32| (k * k) as u32 + seam.iter().position(|&s| s == v).expect("on the seam") as u32;
        let copies: Vec<[f32; 3]> = seam.iter().map(|&v| positions[v as usize]).collect();
        positions.extend(copies);
        let mut triangles = Vec::new();
        for r in 0..k - 1 {
            for c in 0..k - 1 {
                let v = |r: usize, cc: usize| {
                    let v = (r * k + cc) as u32;
                    if cc == k / 2 && c >= k / 2 {
                        copy_of(v)
                    } else {
                        v
                    }
                };
                triangles.push([v(r, c), v(r, c + 1), v(r + 1, c + 1)]);
                triangles.push([v(r, c), v(r + 1, c + 1), v(r + 1, c)]);
            }
        }
        let mut solver = SmoothNormals::new(&positions, &triangles);
        let mut normals = solver.compute(&positions);
        for _ in 0..50 {
            let count = 1 + (next() * 10.0) as usize;
            let mut moved: Vec<u32> =
                (0..count).map(|_| ((next() * (k * k) as f32) as u32).min((k * k - 1) as u32)).collect();
            // A moved seam vertex moves its copy too (the deform moves welded duplicates together).
            let copies: Vec<u32> = moved.iter().filter(|v| seam.contains(v)).map(|&v| copy_of(v)).collect();
            moved.extend(copies);
            // Several steps of the same moved set (a drag: the region is reused), then another set.
            for _ in 0..3 {
                let lift = 0.004 * (next() - 0.5);
                for &v in moved.iter().filter(|&&v| (v as usize) < k * k) {
                    positions[v as usize][2] += lift;
                    positions[v as usize][0] += 0.3 * lift;
                }
                for (i, &s) in seam.iter().enumerate() {
                    positions[k * k + i] = positions[s as usize];
                }
                let before = normals.clone();
                let touched = solver.update(&positions, &moved, &mut normals).to_vec();
                let full = solver.compute(&positions);
                let bits = |n: &[[f32; 3]]| n.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
                assert_eq!(bits(&normals), bits(&full), "update equals compute bit for bit");
                assert!(touched.windows(2).all(|w| w[0] < w[1]), "touched ascending, each once");
                for (v, (b, f)) in before.iter().zip(&full).enumerate() {
                    if b != f {
                        assert!(touched.binary_search(&(v as u32)).is_ok(), "normal {v} changed untouched");
                    }
                }
            }
        }
    }

    #[test]
    fn precomputed_topology_follows_deformation() {
        let rest = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let solver = SmoothNormals::new(&rest, &[[0, 1, 2]]);
        assert_eq!(solver.vertex_count(), 3);
        // Rotate the triangle into the y=0 plane: (x,y,z) -> (x,0,y) flips nothing but the axis.
        let moved = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        for n in solver.compute(&moved) {
            assert!(close(n, [0.0, -1.0, 0.0]), "{n:?}");
        }
    }
}
