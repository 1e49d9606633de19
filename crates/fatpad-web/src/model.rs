//! Reads the triangle geometry of a `.glb` from bytes, without touching a file system.
//!
//! A stop-gap until `fatpad-gltf` offers the same from a byte slice: only what the viewer needs
//! (world-space positions and triangles of every triangle primitive in the default scene).

use std::fmt;

use glam::{Mat4, Vec3};

/// A triangle mesh in world space, ready for `fatpad_render::MeshRenderer::set_mesh`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshData {
    /// Vertex positions, metres.
    pub positions: Vec<[f32; 3]>,
    /// Counter-clockwise triangles indexing `positions`.
    pub triangles: Vec<[u32; 3]>,
}

/// Why a model could not be read. The messages are for people: they name the part of the file
/// that is wrong.
#[derive(Debug)]
pub enum ModelError {
    /// The bytes are not a valid glTF / glb document.
    Gltf(gltf::Error),
    /// A primitive's data lives outside the glb (an external or data URI buffer).
    ExternalBuffer {
        /// Index of the buffer.
        buffer: usize,
    },
    /// A triangle primitive has no `POSITION` attribute.
    MissingPositions {
        /// Index of the mesh.
        mesh: usize,
    },
    /// An index points past the vertices of its primitive.
    IndexOutOfRange {
        /// Index of the mesh.
        mesh: usize,
    },
    /// A vertex position is NaN or infinite after applying the node transforms.
    NonFinite {
        /// Index of the mesh.
        mesh: usize,
    },
    /// The scene contains no triangles.
    NoTriangles,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Gltf(e) => write!(f, "not a valid glTF binary (.glb): {e}"),
            Self::ExternalBuffer { buffer } => {
                write!(f, "buffer {buffer} is stored outside the file; only self-contained .glb files are supported")
            }
            Self::MissingPositions { mesh } => {
                write!(f, "mesh {mesh} has a triangle primitive without positions")
            }
            Self::IndexOutOfRange { mesh } => write!(f, "mesh {mesh} has an index past its vertices"),
            Self::NonFinite { mesh } => write!(f, "mesh {mesh} has a vertex that is not a finite number"),
            Self::NoTriangles => write!(f, "the file contains no triangle mesh"),
        }
    }
}

impl std::error::Error for ModelError {}

impl From<gltf::Error> for ModelError {
    fn from(e: gltf::Error) -> Self {
        Self::Gltf(e)
    }
}

/// Reads every triangle primitive reachable from the default scene (or from all root nodes
/// when the file names no scene), node transforms applied, into one mesh.
pub fn load_glb(bytes: &[u8]) -> Result<MeshData, ModelError> {
    let gltf::Gltf { document, blob } = gltf::Gltf::from_slice(bytes)?;
    for buffer in document.buffers() {
        if !matches!(buffer.source(), gltf::buffer::Source::Bin) {
            return Err(ModelError::ExternalBuffer { buffer: buffer.index() });
        }
    }
    let roots: Vec<gltf::Node<'_>> = match document.default_scene().or_else(|| document.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            // No scene: every node that is nobody's child is a root.
            let children: std::collections::HashSet<usize> =
                document.nodes().flat_map(|n| n.children().map(|c| c.index()).collect::<Vec<_>>()).collect();
            document.nodes().filter(|n| !children.contains(&n.index())).collect()
        }
    };
    let mut out = MeshData::default();
    // Depth-first with an explicit stack; glTF forbids cycles but a bad file may have them, so
    // cap the work by the node count.
    let mut stack: Vec<(gltf::Node<'_>, Mat4)> =
        roots.into_iter().rev().map(|n| (n, Mat4::IDENTITY)).collect();
    let mut visits = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visits += 1;
        if visits > document.nodes().len() {
            break;
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            append_mesh(&mut out, &mesh, world, blob.as_deref())?;
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    if out.triangles.is_empty() {
        return Err(ModelError::NoTriangles);
    }
    Ok(out)
}

fn append_mesh(
    out: &mut MeshData,
    mesh: &gltf::Mesh<'_>,
    world: Mat4,
    blob: Option<&[u8]>,
) -> Result<(), ModelError> {
    // A mirroring transform turns counter-clockwise triangles clockwise: swap two corners back.
    let mirrored = world.determinant() < 0.0;
    for primitive in mesh.primitives() {
        if primitive.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        let reader = primitive.reader(|buffer| match buffer.source() {
            gltf::buffer::Source::Bin => blob,
            gltf::buffer::Source::Uri(_) => None,
        });
        let positions = reader.read_positions().ok_or(ModelError::MissingPositions { mesh: mesh.index() })?;
        let base = out.positions.len();
        for p in positions {
            let w = world.transform_point3(Vec3::from_array(p));
            if !w.is_finite() {
                return Err(ModelError::NonFinite { mesh: mesh.index() });
            }
            out.positions.push(w.to_array());
        }
        let count = out.positions.len() - base;
        let indices: Vec<u32> = match reader.read_indices() {
            Some(indices) => indices.into_u32().collect(),
            None => (0..count as u32).collect(),
        };
        if indices.iter().any(|&i| i as usize >= count) {
            return Err(ModelError::IndexOutOfRange { mesh: mesh.index() });
        }
        let offset = base as u32;
        for t in indices.chunks_exact(3) {
            let (a, b, c) = (t[0] + offset, t[1] + offset, t[2] + offset);
            out.triangles.push(if mirrored { [a, c, b] } else { [a, b, c] });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minimal glb: one node with `matrix`, one mesh, one indexed triangle primitive.
    fn glb(matrix: Option<[f32; 16]>, index_bump: u16) -> Vec<u8> {
        let positions: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let indices: [u16; 3] = [0, 1, 2 + index_bump];
        let mut bin: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
        bin.extend(indices.iter().flat_map(|i| i.to_le_bytes()));
        bin.resize(bin.len().next_multiple_of(4), 0);
        let node = match matrix {
            Some(m) => format!(r#"{{"mesh":0,"matrix":{m:?}}}"#),
            None => r#"{"mesh":0}"#.to_owned(),
        };
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{node}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
            "buffers":[{{"byteLength":{len}}}],
            "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                         {{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}]}}"#,
            len = bin.len()
        );
        let mut json = json.into_bytes();
        json.resize(json.len().next_multiple_of(4), b' ');
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend(b"glTF");
        out.extend(2u32.to_le_bytes());
        out.extend((total as u32).to_le_bytes());
        out.extend((json.len() as u32).to_le_bytes());
        out.extend(b"JSON");
        out.extend(json);
        out.extend((bin.len() as u32).to_le_bytes());
        out.extend(b"BIN\0");
        out.extend(bin);
        out
    }

    #[test]
    fn reads_positions_and_triangles() {
        let mesh = load_glb(&glb(None, 0)).expect("valid glb");
        assert_eq!(mesh.positions, vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
    }

    #[test]
    fn applies_node_transform_and_keeps_winding_under_mirror() {
        // Scale x by -2 (a mirror) and translate y by 3.
        let m = [-2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 3.0, 0.0, 1.0];
        let mesh = load_glb(&glb(Some(m), 0)).expect("valid glb");
        assert_eq!(mesh.positions[1], [-2.0, 3.0, 0.0]);
        assert_eq!(mesh.positions[2], [0.0, 4.0, 0.0]);
        assert_eq!(mesh.triangles, vec![[0, 2, 1]]);
    }

    #[test]
    fn rejects_garbage_and_bad_indices_with_a_message() {
        let e = load_glb(b"this is not a glb").expect_err("garbage");
        assert!(e.to_string().contains("glTF"), "{e}");
        let e = load_glb(&glb(None, 5)).expect_err("index 7 of 3 vertices");
        assert!(matches!(e, ModelError::IndexOutOfRange { mesh: 0 }), "{e}");
        let mut truncated = glb(None, 0);
        truncated.truncate(40);
        assert!(load_glb(&truncated).is_err());
    }
}
