//! The other meshes of a face file, for viewers: everything the scene draws besides the rig's
//! mesh (the default face's eyeballs, teeth, tongue and mouth: docs/default-face.md), as
//! triangles in the scene's frame with their material's base colour (normals are the viewer's: smooth, from the positions). They are static: the rig
//! does not deform them.

use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;

use crate::import::{no_external, GltfAsset};
use crate::ImportError;

/// At most this many meshes are read (mesh nodes beyond are skipped), and nodes nest at most this deep.
pub const MAX_PROPS: usize = 64;
const MAX_DEPTH: usize = 32;
/// Nodes visited at most (a scene's node lists may name one node many times).
const MAX_NODES: usize = 4096;

/// A static mesh of the scene, in the frame of the rig's mesh (the one the viewer draws the
/// face in: its own coordinates, its node's transform left out), its nodes' transforms applied.
#[derive(Clone, Debug, PartialEq)]
pub struct PropMesh {
    /// The node's name, else the mesh's.
    pub name: Option<String>,
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Linear RGB albedo per vertex: the material's base colour times `COLOR_0`.
    pub colors: Vec<[f32; 3]>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
}

type Mat4 = glam::DMat4;

fn node_matrix(node: &gltf::json::Node) -> Mat4 {
    if let Some(m) = node.matrix {
        return Mat4::from_cols_array(&m.map(f64::from));
    }
    let t = node.translation.map_or(glam::DVec3::ZERO, |t| glam::DVec3::from_array(t.map(f64::from)));
    let r = node
        .rotation
        .map_or(glam::DQuat::IDENTITY, |q| glam::DQuat::from_array(q.0.map(f64::from)).normalize());
    let s = node.scale.map_or(glam::DVec3::ONE, |s| glam::DVec3::from_array(s.map(f64::from)));
    Mat4::from_scale_rotation_translation(s, r, t)
}

/// Every mesh of the default scene's nodes but `skip` (the rig's mesh), triangle primitives
/// only, with its node's world transform applied and the rig mesh's node's undone (the face is
/// drawn in its mesh's own coordinates, so a head node's transform moves its eyes with it).
pub fn read_props(bytes: &[u8], skip: usize) -> Result<Vec<PropMesh>, ImportError> {
    let asset = GltfAsset::parse(bytes, &no_external)?;
    let root = asset.root();
    let scene = root.scene.map(|s| s.value()).unwrap_or(0);
    let mut stack: Vec<(usize, Mat4, usize)> = match root.scenes.get(scene) {
        Some(s) => s.nodes.iter().rev().map(|n| (n.value(), Mat4::IDENTITY, 0)).collect(),
        None => return Ok(Vec::new()),
    };
    // The scene's mesh nodes with their world transforms, and the rig mesh's first node's.
    let (mut placed, mut face_world) = (Vec::new(), None);
    let mut visited = 0;
    while let Some((index, parent, depth)) = stack.pop() {
        let Some(node) = root.nodes.get(index) else { continue };
        visited += 1;
        if depth > MAX_DEPTH || visited > MAX_NODES {
            continue;
        }
        let world = parent * node_matrix(node);
        for child in node.children.iter().flatten().rev() {
            stack.push((child.value(), world, depth + 1));
        }
        match node.mesh.map(|m| m.value()) {
            Some(m) if m == skip => {
                face_world.get_or_insert(world);
            }
            Some(m) if placed.len() < MAX_PROPS => placed.push((index, m, world)),
            Some(_) => {}
            None => {}
        }
    }
    let to_face = face_world
        .filter(|w| w.is_finite() && w.determinant().abs() > f64::MIN_POSITIVE)
        .map_or(Mat4::IDENTITY, |w| w.inverse());
    let mut out = Vec::new();
    for (index, mesh_index, world) in placed {
        let node = &root.nodes[index];
        let Some(mesh) = root.meshes.get(mesh_index) else { continue };
        let world = to_face * world;
        if !world.is_finite() {
            continue;
        }
        let mut prop = PropMesh {
            name: node.name.clone().or_else(|| mesh.name.clone()),
            positions: Vec::new(),
            colors: Vec::new(),
            triangles: Vec::new(),
        };
        for prim in &mesh.primitives {
            if !matches!(prim.mode, Checked::Valid(Mode::Triangles)) {
                continue;
            }
            let attribute =
                |semantic: Semantic| prim.attributes.get(&Checked::Valid(semantic)).map(|i| i.value());
            let Some(position) = attribute(Semantic::Positions) else { continue };
            let points = asset.read_accessor(position)?;
            if points.components != 3 {
                continue;
            }
            let n = points.count;
            let base = prop.positions.len() as u32;
            prop.positions.extend(
                points
                    .elements()
                    .map(|p| world.transform_point3(glam::DVec3::new(p[0], p[1], p[2])).as_vec3().to_array()),
            );
            let material = prim.material.and_then(|m| root.materials.get(m.value()));
            let factor = material.map_or([1.0; 4], |m| m.pbr_metallic_roughness.base_color_factor.0);
            let colors = match attribute(Semantic::Colors(0)) {
                Some(i) => Some(asset.read_accessor(i)?).filter(|a| a.count == n && a.components >= 3),
                None => None,
            };
            match colors {
                Some(a) => prop.colors.extend(
                    a.elements().map(|c| std::array::from_fn(|k| (c[k] as f32 * factor[k]).clamp(0.0, 1.0))),
                ),
                None => prop.colors.extend(std::iter::repeat_n([factor[0], factor[1], factor[2]], n)),
            }
            let indices: Vec<u32> = match prim.indices {
                Some(i) => asset.read_accessor(i.value())?.values.iter().map(|&v| v as u32).collect(),
                None => (0..n as u32).collect(),
            };
            if indices.iter().any(|&i| i as usize >= n) {
                return Err(ImportError::InvalidAccessor {
                    accessor: prim.indices.map_or(position, |i| i.value()),
                    reason: format!("an index of mesh {mesh_index} is out of range"),
                });
            }
            prop.triangles.extend(indices.chunks_exact(3).map(|t| [t[0] + base, t[1] + base, t[2] + base]));
        }
        if !prop.triangles.is_empty() && prop.positions.iter().flatten().all(|c| c.is_finite()) {
            out.push(prop);
        }
    }
    Ok(out)
}
