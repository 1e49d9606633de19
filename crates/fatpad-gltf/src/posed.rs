//! A posed face as glTF, through the lossless writer ([`crate::document`]): what
//! `fatpad pose`, `fatpad expression`, `fatpad fit -o` and the page's export write.

use fatpad_core::rig::Rig;
use fatpad_core::{DVec3, TriMesh};

use crate::document::{MeshEdit, SourceDocument, TargetEdit, Written};
use crate::rig::{write_rig_document, RigFileError, RiggedFace, WELDED_ATTRIBUTE};

/// How a pose goes into the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PosedAs {
    /// The posed vertices are the base mesh (normals of the posed surface); the
    /// source's morph targets (the expression units) stay on top. The file is a
    /// face, not a rig: the rig and the render → welded map are left out, the
    /// HM08 base-vertex map is kept (so the posed face can be baked again).
    Baked,
    /// The rest face stays the base and the rig stays in the file; the pose is
    /// added as a morph target of this name, with weight 1 in `mesh.weights`.
    Target(String),
}

/// The mesh name written where the source has none.
pub const DEFAULT_MESH_NAME: &str = "face";

/// Writes the face of `source` (a rig file, read as `face` and `rig`) posed at
/// `welded` (the rig's welded vertices, e.g. [`Rig::deform`]'s result), keeping
/// everything else of the source. `Target` names must not be taken by a target
/// of the source.
pub fn write_posed_glb(
    source: &SourceDocument,
    face: &RiggedFace,
    rig: &Rig,
    welded: &[DVec3],
    how: &PosedAs,
) -> Result<Written, RigFileError> {
    if welded.len() != rig.rest.len() {
        return Err(RigFileError::Field {
            path: "pose".into(),
            reason: format!("{} posed vertices for {} welded vertices", welded.len(), rig.rest.len()),
        });
    }
    let at = |w: u32| welded.get(w as usize).copied().unwrap_or(DVec3::ZERO);
    let mesh = source.rig_mesh();
    match how {
        PosedAs::Baked => {
            // Smooth normals on the welded surface, so seams stay invisible.
            let normals = TriMesh::new(welded.to_vec(), rig.triangles.clone()).vertex_normals();
            let edit = MeshEdit {
                mesh,
                positions: Some(face.render_to_welded.iter().map(|&w| at(w)).collect()),
                normals: Some(face.render_to_welded.iter().map(|&w| normals[w as usize]).collect()),
                remove_attributes: vec![WELDED_ATTRIBUTE.into()],
                default_name: Some(DEFAULT_MESH_NAME.into()),
                ..MeshEdit::default()
            };
            Ok(source.write_glb(&edit)?)
        }
        PosedAs::Target(name) => {
            if face.targets.iter().any(|(n, _)| n == name) {
                return Err(RigFileError::Target {
                    target: face.targets.iter().position(|(n, _)| n == name).unwrap_or(0),
                    reason: format!("the face already has a morph target named `{name}`"),
                });
            }
            let deltas: Vec<DVec3> =
                face.render_to_welded.iter().zip(&face.positions).map(|(&w, &p)| at(w) - p).collect();
            let edit = MeshEdit {
                mesh,
                targets: TargetEdit::Append(vec![(name.clone(), deltas, 1.0)]),
                default_name: Some(DEFAULT_MESH_NAME.into()),
                ..MeshEdit::default()
            };
            write_rig_document(source, &edit, face, rig)
        }
    }
}
