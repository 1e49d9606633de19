//! The default face's static parts: eyeballs, teeth, tongue and the inside of the mouth, each
//! its own mesh on its own node with its own material, from base.obj's helper geometry
//! (docs/default-face.md, "Eyes, teeth and mouth").
//!
//! - **Eyes** (`eye.L`, `eye.R`): spheres about the centre of base.obj's `helper-l-eye` /
//!   `helper-r-eye` (which is the centre of the joint cube `joint-l-eye` to 0.1 mm), looking
//!   towards `joint-l-eye-target`. The helper is a 72-vertex ball of radius 15 mm that the
//!   lid rims of the cut face sink into by up to 3 mm; the radius here is the largest that
//!   keeps every skin vertex near the eye [`EYE_CLEARANCE`] outside the ball at rest and under
//!   each of the 52 expression units at full weight (the blinks included), so the lids close
//!   over the eyeballs without passing through them. Sclera, iris and pupil are vertex
//!   colours on latitude rings placed at the iris and pupil edges.
//! - **Teeth and tongue** (`teeth.upper`, `teeth.lower`, `tongue`): the helpers as they are
//!   (quads split along their 0–2 diagonal), smooth normals.
//! - **Mouth** (`mouth`): the skin's mouth cavity that the head cut leaves out (the faces of
//!   group `body` reached from the mouth's boundary loop without crossing the kept head),
//!   a closed pocket from the inner lip line to the throat, at rest, dark red.
//!
//! All in the face's frame and units (metres). They are not part of the rig: `fatpad bake`
//! keeps them as they are, and viewers draw them rigid with the head.

use std::collections::{BTreeSet, HashMap, VecDeque};

use anyhow::{ensure, Context, Result};
use fatpad_core::{DVec3, TriMesh};

use super::{BaseObj, FaceMesh, HeadTemplate, Target, METRES_PER_BASE_UNIT};

/// How far every skin vertex near an eye stays outside its eyeball, metres.
pub const EYE_CLEARANCE: f64 = 0.25e-3;

/// A material of a prop: glTF `pbrMetallicRoughness` base colour (linear) and roughness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PropMaterial {
    /// The material's name.
    pub name: &'static str,
    /// Linear RGBA base colour (multiplies the vertex colours, if any).
    pub base_color: [f64; 4],
    /// Roughness (metallic is 0).
    pub roughness: f64,
}

/// A static mesh of the default face.
#[derive(Clone, Debug, PartialEq)]
pub struct Prop {
    /// Mesh and node name.
    pub name: String,
    /// The node's translation (the eyes: their centre; else zero), metres.
    pub translation: DVec3,
    /// Vertex positions relative to the node, metres.
    pub positions: Vec<DVec3>,
    /// Unit vertex normals.
    pub normals: Vec<DVec3>,
    /// Linear RGB vertex colours (`COLOR_0`), if any.
    pub colors: Option<Vec<[f32; 3]>>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Its material.
    pub material: PropMaterial,
}

const EYE: PropMaterial = PropMaterial { name: "eye", base_color: [1.0, 1.0, 1.0, 1.0], roughness: 0.2 };
const TEETH: PropMaterial =
    PropMaterial { name: "teeth", base_color: [0.78, 0.74, 0.62, 1.0], roughness: 0.3 };
const TONGUE: PropMaterial =
    PropMaterial { name: "tongue", base_color: [0.42, 0.09, 0.08, 1.0], roughness: 0.5 };
const MOUTH: PropMaterial =
    PropMaterial { name: "mouth", base_color: [0.16, 0.025, 0.025, 1.0], roughness: 0.7 };

/// Where an eyeball is and how big.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeFit {
    /// Centre, metres (the helper's centre).
    pub centre: DVec3,
    /// Radius, metres.
    pub radius: f64,
    /// The helper's radius, metres.
    pub helper_radius: f64,
    /// Unit direction of the gaze at rest (towards the eye-target joint).
    pub axis: DVec3,
}

/// The distinct vertices of the faces of `group`, ascending.
fn group_vertices(obj: &BaseObj, group: &str) -> Vec<u32> {
    let set: BTreeSet<u32> = obj
        .faces
        .iter()
        .zip(&obj.groups)
        .filter(|(_, g)| g.as_deref() == Some(group))
        .flat_map(|(f, _)| f.iter().map(|c| c.0))
        .collect();
    set.into_iter().collect()
}

/// The mean of `vertices` of `base` in metres.
fn centre_of(base: &[DVec3], vertices: &[u32]) -> Result<DVec3> {
    ensure!(!vertices.is_empty(), "empty group");
    let sum: DVec3 = vertices.iter().map(|&v| base[v as usize]).sum();
    Ok(sum / vertices.len() as f64 * METRES_PER_BASE_UNIT)
}

/// Fits the eyeball of `side` (`l` or `r`): see the module documentation.
pub fn fit_eye(
    obj: &BaseObj,
    base: &[DVec3],
    face: &FaceMesh,
    units: &[(String, Target)],
    side: &str,
) -> Result<EyeFit> {
    let helper = group_vertices(obj, &format!("helper-{side}-eye"));
    let centre = centre_of(base, &helper).with_context(|| format!("base.obj has no helper-{side}-eye"))?;
    let helper_radius = helper
        .iter()
        .map(|&v| (base[v as usize] * METRES_PER_BASE_UNIT - centre).length())
        .fold(0.0, f64::max);
    let joint = centre_of(base, &group_vertices(obj, &format!("joint-{side}-eye")));
    let target = centre_of(base, &group_vertices(obj, &format!("joint-{side}-eye-target")));
    let axis = match (joint, target) {
        (Ok(j), Ok(t)) => (t - j).normalize_or(DVec3::Z),
        _ => DVec3::Z,
    };
    // Skin vertices near the eye (within the helper's radius + 1 cm), at rest and under each unit.
    let near: Vec<usize> = (0..face.welded.positions.len())
        .filter(|&w| (face.welded.positions[w] - centre).length() < helper_radius + 0.01)
        .collect();
    ensure!(!near.is_empty(), "no skin vertex near the {side} eye");
    let mut closest = f64::INFINITY;
    let offsets_of: Vec<HashMap<u32, DVec3>> = units
        .iter()
        .map(|(_, t)| t.offsets.iter().map(|&(v, d)| (v, d * METRES_PER_BASE_UNIT)).collect())
        .collect();
    for &w in &near {
        let p = face.welded.positions[w];
        closest = closest.min((p - centre).length());
        let b = face.base_vertices[w];
        for offsets in &offsets_of {
            if let Some(d) = offsets.get(&b) {
                closest = closest.min((p + *d - centre).length());
            }
        }
    }
    let radius = closest - EYE_CLEARANCE;
    ensure!(radius > 0.25 * helper_radius, "the {side} eyeball would be {:.1} mm across", 2e3 * radius);
    Ok(EyeFit { centre, radius, helper_radius, axis })
}

/// Angles from the gaze axis (degrees) and linear colours of an eyeball's latitude rings.
fn eye_rings(radius: f64) -> Vec<(f64, [f32; 3])> {
    let pupil = (2.0e-3 / radius).asin().to_degrees();
    let iris = (5.8e-3 / radius).min(0.9).asin().to_degrees();
    let black = [0.006, 0.006, 0.008];
    let iris_inner = [0.20, 0.11, 0.045];
    let iris_mid = [0.12, 0.065, 0.028];
    let limbus = [0.035, 0.022, 0.012];
    let sclera = [0.82, 0.78, 0.74];
    let back = [0.62, 0.46, 0.42];
    let mut rings = vec![
        (0.0, black),
        (pupil - 1.0, black),
        (pupil + 0.6, iris_inner),
        (0.5 * (pupil + iris), iris_mid),
        (iris - 1.5, limbus),
        (iris + 1.0, sclera),
    ];
    let mut theta = iris + 10.0;
    while theta < 175.0 {
        let t = ((theta - iris) / (180.0 - iris)) as f32;
        rings.push((theta, std::array::from_fn(|k| sclera[k] + (back[k] - sclera[k]) * t * t)));
        theta += 12.0;
    }
    rings.push((180.0, back));
    rings
}

/// The eyeball mesh of `fit`: latitude rings about its gaze axis (poles single vertices),
/// relative to its centre.
pub fn eye_prop(name: &str, fit: &EyeFit) -> Prop {
    const SEGMENTS: u32 = 32;
    let a = fit.axis;
    let u = a.any_orthonormal_vector();
    let v = a.cross(u);
    let rings = eye_rings(fit.radius);
    let mut normals = Vec::new();
    let mut colors = Vec::new();
    let mut ring_start = Vec::new();
    for &(theta, color) in &rings {
        ring_start.push(normals.len() as u32);
        let (s, c) = theta.to_radians().sin_cos();
        let count = if theta == 0.0 || theta == 180.0 { 1 } else { SEGMENTS };
        for k in 0..count {
            let phi = std::f64::consts::TAU * f64::from(k) / f64::from(SEGMENTS);
            normals.push(a * c + (u * phi.cos() + v * phi.sin()) * s);
            colors.push(color);
        }
    }
    let mut triangles = Vec::new();
    let last = rings.len() - 1;
    for r in 0..last {
        let (p, q) = (ring_start[r], ring_start[r + 1]);
        for k in 0..SEGMENTS {
            let k1 = (k + 1) % SEGMENTS;
            if r == 0 {
                triangles.push([p, q + k, q + k1]);
            } else if r + 1 == last {
                triangles.push([p + k, q, p + k1]);
            } else {
                triangles.push([p + k, q + k, q + k1]);
                triangles.push([p + k, q + k1, p + k1]);
            }
        }
    }
    // Outward and counter-clockwise: the ring order runs from the front pole to the back.
    for t in &mut triangles {
        t.swap(1, 2);
    }
    Prop {
        name: name.to_string(),
        translation: fit.centre,
        positions: normals.iter().map(|n| *n * fit.radius).collect(),
        normals,
        colors: Some(colors),
        triangles,
        material: EYE,
    }
}

/// A prop from faces of base.obj (by index), at the `base` positions, in metres, with
/// area-weighted smooth normals; vertices renumbered in order of first use.
fn faces_prop(name: &str, base: &[DVec3], faces: &[&[(u32, u32)]], material: PropMaterial) -> Result<Prop> {
    let mut index: HashMap<u32, u32> = HashMap::new();
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for face in faces {
        let mut corners = Vec::with_capacity(face.len());
        for &(b, _) in face.iter() {
            let p =
                *base.get(b as usize).with_context(|| format!("{name}: vertex {b} is not in base.obj"))?;
            corners.push(*index.entry(b).or_insert_with(|| {
                positions.push(p * METRES_PER_BASE_UNIT);
                (positions.len() - 1) as u32
            }));
        }
        for k in 1..corners.len().saturating_sub(1) {
            triangles.push([corners[0], corners[k], corners[k + 1]]);
        }
    }
    ensure!(!triangles.is_empty(), "base.obj has no faces for {name}");
    let mesh = TriMesh::new(positions, triangles);
    let normals = mesh.vertex_normals().iter().map(|n| n.normalize_or(DVec3::Y)).collect();
    Ok(Prop {
        name: name.to_string(),
        translation: DVec3::ZERO,
        positions: mesh.positions,
        normals,
        colors: None,
        triangles: mesh.triangles,
        material,
    })
}

/// The faces of group `body` reached from the boundary loop `loop_name` of the head without
/// crossing a kept face: a cavity the cut leaves out.
fn cavity_faces<'a>(obj: &'a BaseObj, head: &HeadTemplate, loop_name: &str) -> Result<Vec<&'a [(u32, u32)]>> {
    let kept: BTreeSet<u32> = head.base_faces.iter().copied().collect();
    let edge = |a: u32, b: u32| (a.min(b), a.max(b));
    let mut faces_of_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (i, f) in obj.faces.iter().enumerate() {
        if obj.groups[i].as_deref() != Some("body") || kept.contains(&(i as u32)) {
            continue;
        }
        for k in 0..f.len() {
            faces_of_edge.entry(edge(f[k].0, f[(k + 1) % f.len()].0)).or_default().push(i);
        }
    }
    let rim = head.boundary_loops.get(loop_name).with_context(|| format!("head has no loop {loop_name}"))?;
    let mut seen = BTreeSet::new();
    let mut queue = VecDeque::new();
    for k in 0..rim.len() {
        for &f in faces_of_edge.get(&edge(rim[k], rim[(k + 1) % rim.len()])).map_or(&[][..], Vec::as_slice) {
            if seen.insert(f) {
                queue.push_back(f);
            }
        }
    }
    while let Some(f) = queue.pop_front() {
        let face = &obj.faces[f];
        for k in 0..face.len() {
            for &g in faces_of_edge
                .get(&edge(face[k].0, face[(k + 1) % face.len()].0))
                .map_or(&[][..], Vec::as_slice)
            {
                if seen.insert(g) {
                    queue.push_back(g);
                }
            }
        }
        // A pocket is a few hundred faces; more means the loop opens onto the body.
        ensure!(seen.len() <= 2000, "the {loop_name} cavity is not a closed pocket");
    }
    Ok(seen.into_iter().map(|f| obj.faces[f].as_slice()).collect())
}

/// The static parts of the default face (see the module documentation), from base.obj with
/// the identity targets applied (`base`, base.obj units) and the expression units (for the
/// eyeballs' size).
pub fn build_props(
    obj: &BaseObj,
    base: &[DVec3],
    head: &HeadTemplate,
    face: &FaceMesh,
    units: &[(String, Target)],
) -> Result<Vec<Prop>> {
    let group = |name: &str| -> Vec<&[(u32, u32)]> {
        obj.faces
            .iter()
            .zip(&obj.groups)
            .filter(|(_, g)| g.as_deref() == Some(name))
            .map(|(f, _)| f.as_slice())
            .collect()
    };
    Ok(vec![
        eye_prop("eye.L", &fit_eye(obj, base, face, units, "l")?),
        eye_prop("eye.R", &fit_eye(obj, base, face, units, "r")?),
        faces_prop("teeth.upper", base, &group("helper-upper-teeth"), TEETH)?,
        faces_prop("teeth.lower", base, &group("helper-lower-teeth"), TEETH)?,
        faces_prop("tongue", base, &group("helper-tongue"), TONGUE)?,
        faces_prop("mouth", base, &cavity_faces(obj, head, "mouth")?, MOUTH)?,
    ])
}
