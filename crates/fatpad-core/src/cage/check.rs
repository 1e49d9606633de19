//! Checking a built cage ([`check_cage`], [`CageReport`]): closed, outward, every handle a
//! movable vertex inside it, clear of the skin, no self-intersection, its smallest angles;
//! with the exact-enough triangle predicates the builder also uses (`topology_check`,
//! `self_intersections`, `triangle_crosses_mesh`).

use super::*;

/// What [`check_cage`] found: the properties docs/design.md says matter.
#[derive(Clone, Debug, PartialEq)]
pub struct CageReport {
    /// Every edge has exactly two triangles.
    pub closed: bool,
    /// Closed, every edge in two triangles, every vertex's triangles form one fan,
    /// no repeated or out-of-range index.
    pub manifold: bool,
    /// Consistent orientation (each edge traversed once each way) and positive
    /// signed volume: the normals point outward.
    pub outward: bool,
    /// Every handle has its own movable cage vertex, used by a triangle.
    pub handles_present: bool,
    /// Every handle's skin point is inside the cage (winding number ≈ 1).
    pub handles_inside: bool,
    /// Cage triangles intersected by a skin triangle, or (front-sheet triangles: all
    /// three vertices movable) with a skin vertex in front of them within their
    /// footprint in the view plane. 0 without a skin.
    pub skin_crossings: usize,
    /// Skin vertices outside the cage (winding number < 1/2). 0 without a skin.
    pub skin_outside: usize,
    /// Pairs of cage triangles without a common vertex that intersect.
    pub self_intersections: usize,
    /// The smallest interior angle of any cage triangle, degrees.
    pub min_angle_deg: f64,
    /// The smallest interior angle of the front sheet (triangles whose three vertices
    /// move), degrees: slivers there make a handle's influence lopsided.
    pub min_front_angle_deg: f64,
}

/// Checks a cage against what docs/design.md says matters: closed, 2-manifold,
/// consistently outward, every handle present and inside, no cage triangle crossing
/// the skin. Works on any [`BuiltCage`] (also one read back from a rig).
pub fn check_cage(cage: &BuiltCage, handles: &[CageHandle], skin: Option<&TriMesh>) -> CageReport {
    let in_range = cage.triangles.iter().flatten().all(|&i| (i as usize) < cage.vertices.len());
    if !in_range || cage.fixed.len() != cage.vertices.len() {
        return CageReport {
            closed: false,
            manifold: false,
            outward: false,
            handles_present: false,
            handles_inside: false,
            skin_crossings: 0,
            skin_outside: 0,
            self_intersections: 0,
            min_angle_deg: 0.0,
            min_front_angle_deg: 0.0,
        };
    }
    let topo = topology_check(&cage.vertices, &cage.triangles);
    let outward = topo.closed && topo.consistent && cage.signed_volume() > 0.0;

    let mut used = vec![false; cage.vertices.len()];
    for &i in cage.triangles.iter().flatten() {
        used[i as usize] = true;
    }
    let mut seen = vec![false; cage.vertices.len()];
    let handles_present = cage.handle_vertex.len() == handles.len()
        && cage.handle_vertex.iter().all(|&v| {
            let v = v as usize;
            let ok = v < cage.vertices.len() && used[v] && !cage.fixed[v] && !seen[v];
            if ok {
                seen[v] = true;
            }
            ok
        });
    // Winding numbers are integers up to rounding (~1e-12 here); 1/2 separates them.
    let inside = |p: DVec3| winding_number(&cage.vertices, &cage.triangles, p) > 0.5;
    let handles_inside = handles.iter().all(|h| inside(h.position));

    let (skin_crossings, skin_outside) = match skin {
        Some(skin) if skin.validate().is_ok() => {
            let boxes = triangle_boxes(skin);
            let in_front = sheet_violations(cage, &[], Some(skin), 0.0);
            let crossings = cage
                .triangles
                .iter()
                .enumerate()
                .filter(|&(t, tri)| {
                    in_front.get(t).is_some_and(|need| *need > 0.0)
                        || triangle_crosses_mesh(&cage.vertices, tri, skin, &boxes)
                })
                .count();
            let outside = skin.positions.iter().filter(|&&p| !inside(p)).count();
            (crossings, outside)
        }
        _ => (0, 0),
    };
    let smallest = |front_only: bool| {
        cage.triangles
            .iter()
            .filter(|t| !front_only || t.iter().all(|&i| !cage.fixed[i as usize]))
            .map(|t| min_angle(t.map(|i| cage.vertices[i as usize])))
            .fold(f64::INFINITY, f64::min)
            .to_degrees()
    };
    let (min_angle_deg, min_front_angle_deg) = (smallest(false), smallest(true));
    CageReport {
        closed: topo.closed,
        manifold: topo.closed && topo.manifold,
        outward,
        handles_present,
        handles_inside,
        skin_crossings,
        skin_outside,
        self_intersections: self_intersections(&cage.vertices, &cage.triangles),
        min_angle_deg,
        min_front_angle_deg,
    }
}

pub(super) struct TopologyFacts {
    pub(super) closed: bool,
    pub(super) manifold: bool,
    pub(super) consistent: bool,
    pub(super) open_edges: usize,
    pub(super) non_manifold_edges: usize,
}

pub(super) fn topology_check(vertices: &[DVec3], triangles: &[[u32; 3]]) -> TopologyFacts {
    use std::collections::HashMap;
    let mut edges: HashMap<(u32, u32), (usize, i32)> = HashMap::new();
    let mut repeated = false;
    for t in triangles {
        repeated |= t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
        for k in 0..3 {
            let (u, v) = (t[k], t[(k + 1) % 3]);
            let e = edges.entry((u.min(v), u.max(v))).or_insert((0, 0));
            e.0 += 1;
            e.1 += if u < v { 1 } else { -1 };
        }
    }
    let open_edges = edges.values().filter(|(c, _)| *c < 2).count();
    let mut non_manifold_edges = edges.values().filter(|(c, _)| *c > 2).count();
    let consistent = edges.values().all(|(c, d)| *c != 2 || *d == 0);
    // Vertex manifoldness: the triangles around each vertex form a single fan.
    let mut around: Vec<Vec<(u32, u32)>> = vec![Vec::new(); vertices.len()];
    for t in triangles {
        for k in 0..3 {
            if let Some(list) = around.get_mut(t[k] as usize) {
                list.push((t[(k + 1) % 3], t[(k + 2) % 3]));
            }
        }
    }
    for fan in around.iter().filter(|f| !f.is_empty()) {
        // Walk the link from the first edge; a single cycle visits every edge.
        let mut at = fan[0].1;
        let mut steps = 1;
        while at != fan[0].0 && steps <= fan.len() {
            match fan.iter().find(|(a, _)| *a == at) {
                Some(&(_, b)) => at = b,
                None => break,
            }
            steps += 1;
        }
        if at != fan[0].0 || steps != fan.len() {
            non_manifold_edges += 1;
        }
    }
    let closed = open_edges == 0 && !triangles.is_empty();
    TopologyFacts {
        closed,
        manifold: closed && non_manifold_edges == 0 && !repeated,
        consistent,
        open_edges,
        non_manifold_edges,
    }
}

pub(super) type Aabb = (DVec3, DVec3);

pub(super) fn triangle_boxes(mesh: &TriMesh) -> Vec<Aabb> {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            (a.min(b).min(c), a.max(b).max(c))
        })
        .collect()
}

/// Whether the cage triangle `tri` intersects any skin triangle (brute force with a
/// bounding-box prefilter: ~100 cage triangles against ~10⁴ skin triangles).
pub(super) fn triangle_crosses_mesh(
    vertices: &[DVec3],
    tri: &[u32; 3],
    skin: &TriMesh,
    boxes: &[Aabb],
) -> bool {
    let t = tri.map(|i| vertices[i as usize]);
    let (lo, hi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
    skin.triangles.iter().zip(boxes).any(|(s, (slo, shi))| {
        if slo.cmpgt(hi).any() || shi.cmplt(lo).any() {
            return false;
        }
        triangles_intersect(t, s.map(|i| skin.positions[i as usize]))
    })
}

/// Pairs of cage triangles that share no vertex and intersect.
pub(super) fn self_intersections(vertices: &[DVec3], triangles: &[[u32; 3]]) -> usize {
    let tris: Vec<[DVec3; 3]> = triangles
        .iter()
        .filter(|t| t.iter().all(|&i| (i as usize) < vertices.len()))
        .map(|t| t.map(|i| vertices[i as usize]))
        .collect();
    let mut pairs = 0;
    for i in 0..triangles.len().min(tris.len()) {
        for j in i + 1..tris.len() {
            if triangles[i].iter().any(|v| triangles[j].contains(v)) {
                continue;
            }
            if triangles_intersect(tris[i], tris[j]) {
                pairs += 1;
            }
        }
    }
    pairs
}

fn orient3d(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> f64 {
    (b - a).cross(c - a).dot(d - a)
}

/// Whether segment `pq` meets triangle `abc` (touching counts). Coplanar segments
/// are left to the coplanar test of [`triangles_intersect`].
fn segment_meets_triangle(p: DVec3, q: DVec3, [a, b, c]: [DVec3; 3]) -> bool {
    let (dp, dq) = (orient3d(a, b, c, p), orient3d(a, b, c, q));
    if (dp > 0.0 && dq > 0.0) || (dp < 0.0 && dq < 0.0) || (dp == 0.0 && dq == 0.0) {
        return false;
    }
    let s = [orient3d(p, q, a, b), orient3d(p, q, b, c), orient3d(p, q, c, a)];
    s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
}

/// Triangle–triangle intersection (touching counts). Two non-coplanar triangles meet
/// iff an edge of one meets the other: their intersection is a segment whose ends lie
/// on edges. Coplanar triangles are tested in 2D in the plane's dominant projection.
pub(super) fn triangles_intersect(t: [DVec3; 3], u: [DVec3; 3]) -> bool {
    let n = (t[1] - t[0]).cross(t[2] - t[0]);
    let scale = (t[1] - t[0]).length_squared().max((t[2] - t[0]).length_squared());
    let coplanar = u.iter().all(|&p| {
        let d = n.dot(p - t[0]);
        d.abs() <= 1e-12 * n.length() * scale.sqrt()
    });
    if coplanar && n.length_squared() > 0.0 {
        return coplanar_triangles_intersect(t, u, n);
    }
    (0..3).any(|k| segment_meets_triangle(t[k], t[(k + 1) % 3], u))
        || (0..3).any(|k| segment_meets_triangle(u[k], u[(k + 1) % 3], t))
}

fn coplanar_triangles_intersect(t: [DVec3; 3], u: [DVec3; 3], n: DVec3) -> bool {
    let a = n.abs();
    let project = |p: DVec3| {
        if a.x >= a.y && a.x >= a.z {
            DVec2::new(p.y, p.z)
        } else if a.y >= a.z {
            DVec2::new(p.z, p.x)
        } else {
            DVec2::new(p.x, p.y)
        }
    };
    let (t2, u2) = (t.map(project), u.map(project));
    let cross = |o: DVec2, p: DVec2, q: DVec2| (p - o).perp_dot(q - o);
    let segments_meet = |p1: DVec2, p2: DVec2, q1: DVec2, q2: DVec2| {
        let (d1, d2) = (cross(q1, q2, p1), cross(q1, q2, p2));
        let (d3, d4) = (cross(p1, p2, q1), cross(p1, p2, q2));
        // The box test rules out disjoint collinear segments, where all four are 0.
        let boxes = p1.min(p2).cmple(q1.max(q2)).all() && q1.min(q2).cmple(p1.max(p2)).all();
        boxes && d1 * d2 <= 0.0 && d3 * d4 <= 0.0
    };
    let inside = |p: DVec2, tri: [DVec2; 3]| {
        let s = [cross(tri[0], tri[1], p), cross(tri[1], tri[2], p), cross(tri[2], tri[0], p)];
        s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
    };
    (0..3).any(|i| (0..3).any(|j| segments_meet(t2[i], t2[(i + 1) % 3], u2[j], u2[(j + 1) % 3])))
        || inside(t2[0], u2)
        || inside(u2[0], t2)
}

pub(super) fn min_angle([a, b, c]: [DVec3; 3]) -> f64 {
    let angle = |p: DVec3, q: DVec3, r: DVec3| (q - p).angle_between(r - p);
    angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
}
