//! The open face: a rig read from a `.glb`, its [`Document`], and the render-vertex view of
//! the posed mesh the renderer draws. Independent of the DOM and the GPU, so tested natively.
//!
//! The rig works on welded vertices; the file's render vertices are split at UV seams.
//! `render_to_welded` maps one to the other, so a pose is drawn by copying each render
//! vertex's welded position.

use fatpad_editor::Document;
use fatpad_gltf::rig::{read_rig_glb, RigFileError};
use glam::{DVec3, Vec3};

/// A posed face ready to draw.
#[derive(Debug)]
pub struct OpenFace {
    /// The editor document (rig, pose, history).
    pub doc: Document,
    /// Triangles over render vertices.
    pub triangles: Vec<[u32; 3]>,
    /// Welded vertex of each render vertex.
    render_to_welded: Vec<u32>,
    /// Rest positions of the render vertices, flat `x, y, z`.
    rest: Vec<f32>,
    /// Posed positions of the render vertices, flat `x, y, z`.
    positions: Vec<f32>,
    /// Posed welded positions.
    welded: Vec<DVec3>,
    /// Render vertices of each pad.
    pad_render: Vec<Vec<u32>>,
    /// Rest normal at each handle's skin point (hides markers on the far side of the head).
    handle_normals: Vec<Vec3>,
}

impl OpenFace {
    /// Reads a rigged `.glb` (`fatpad bake`). Computes no geodesic and no Green coordinate:
    /// everything is baked into the file.
    pub fn from_glb(bytes: &[u8]) -> Result<Self, RigFileError> {
        let (face, rig) = read_rig_glb(bytes)?;
        let rest: Vec<f32> = face.positions.iter().flat_map(|p| p.as_vec3().to_array()).collect();
        let mut welded_to_render: Vec<Vec<u32>> = vec![Vec::new(); rig.rest.len()];
        for (r, &w) in face.render_to_welded.iter().enumerate() {
            if let Some(list) = welded_to_render.get_mut(w as usize) {
                list.push(r as u32);
            }
        }
        let pad_render = rig
            .pads
            .iter()
            .map(|pad| {
                let mut out: Vec<u32> =
                    pad.vertices.iter().flat_map(|&w| welded_to_render[w as usize].iter().copied()).collect();
                out.sort_unstable();
                out
            })
            .collect();
        let points: Vec<[f32; 3]> = face.positions.iter().map(|p| p.as_vec3().to_array()).collect();
        let normals = fatpad_render::smooth_normals(&points, &face.triangles);
        let handle_normals = rig
            .handles
            .iter()
            .map(|h| {
                welded_to_render[h.vertex as usize]
                    .first()
                    .map_or(Vec3::Z, |&r| Vec3::from_array(normals[r as usize]))
            })
            .collect();
        let welded = rig.rest.clone();
        Ok(Self {
            doc: Document::new(rig),
            triangles: face.triangles,
            render_to_welded: face.render_to_welded,
            positions: rest.clone(),
            rest,
            welded,
            pad_render,
            handle_normals,
        })
    }

    /// Re-deforms the mesh from the document's pose.
    pub fn refresh(&mut self) {
        self.welded = self.doc.deform();
        for (r, &w) in self.render_to_welded.iter().enumerate() {
            let p = self.welded[w as usize].as_vec3();
            self.positions[3 * r..3 * r + 3].copy_from_slice(&p.to_array());
        }
    }

    /// Posed render-vertex positions, flat `x, y, z` (what the renderer draws).
    pub fn positions(&self) -> &[f32] {
        &self.positions
    }

    /// Rest render-vertex positions, flat `x, y, z`.
    pub fn rest_positions(&self) -> &[f32] {
        &self.rest
    }

    /// Render positions as points, for bounds.
    pub fn points(&self) -> Vec<[f32; 3]> {
        self.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
    }

    /// Render vertices of handle `h`'s pad.
    pub fn pad_vertices(&self, h: usize) -> &[u32] {
        self.doc.rig().handles.get(h).map_or(&[], |handle| &self.pad_render[handle.pad as usize])
    }

    /// Where handle `h`'s skin point is drawn now (its welded vertex, posed).
    pub fn handle_point(&self, h: usize) -> Vec3 {
        let v = self.doc.rig().handles[h].vertex as usize;
        self.welded[v].as_vec3()
    }

    /// Whether handle `h`'s skin faces a camera at `eye` (its marker is shown).
    pub fn handle_faces(&self, h: usize, eye: Vec3) -> bool {
        self.handle_normals[h].dot(eye - self.handle_point(h)) > 0.0
    }

    /// Per render vertex, 1 in the pads of the held handles, else 0.
    pub fn tint(&self) -> Vec<f32> {
        let mut tint = vec![0.0; self.render_to_welded.len()];
        for h in self.doc.dragged() {
            for &r in self.pad_vertices(h) {
                tint[r as usize] = 1.0;
            }
        }
        tint
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face() -> OpenFace {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/rig.glb");
        OpenFace::from_glb(&std::fs::read(path).expect("public/rig.glb")).expect("a rig")
    }

    #[test]
    fn a_drag_changes_only_the_pads_render_vertices_and_undo_restores_them_exactly() {
        let mut face = face();
        let h = face.doc.rig().handle_index("brow.L.outer").expect("handle");
        let start = face.handle_point(h);
        face.doc.begin_drag(h).expect("handle");
        face.doc.drag_to(h, start.as_dvec3() + DVec3::new(0.0, 0.006, 0.0)).expect("finite");
        face.refresh();
        assert!((face.handle_point(h) - start - Vec3::new(0.0, 0.006, 0.0)).length() < 1e-5);
        let tint = face.tint();
        let pad = face.pad_vertices(h).to_vec();
        assert!(!pad.is_empty() && pad.iter().all(|&r| tint[r as usize] == 1.0));
        let moved: Vec<u32> = (0..face.rest.len() / 3)
            .filter(|&r| face.positions[3 * r..3 * r + 3] != face.rest[3 * r..3 * r + 3])
            .map(|r| r as u32)
            .collect();
        assert!(!moved.is_empty());
        assert!(moved.iter().all(|r| pad.binary_search(r).is_ok()), "a vertex outside the pad moved");
        face.doc.end_drag(h);
        assert!(face.tint().iter().all(|&t| t == 0.0));
        face.doc.undo();
        face.refresh();
        assert_eq!(face.positions(), face.rest_positions(), "undo gives back the rest mesh bit for bit");
    }

    #[test]
    fn a_plain_gltf_or_garbage_is_refused_with_a_message() {
        let e = OpenFace::from_glb(b"glTF garbage").expect_err("garbage");
        assert!(!e.to_string().is_empty());
        let plain =
            std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/face.glb")).expect("face");
        let e = OpenFace::from_glb(&plain).expect_err("no rig");
        assert!(matches!(e, RigFileError::NoRig), "{e}");
    }
}
