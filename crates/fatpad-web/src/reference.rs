//! Reference expressions for the editor's reference panel: the face's expression units
//! (morph targets) mixed by weight, the study's four combinations, a target loaded from a
//! file, and the distance of a posed face to the reference.
//!
//! Everything is in the rig's welded vertex order and matches the command line: a mix is
//! what `fatpad expression` writes, read back as `fatpad fit --target` reads it; a file
//! is accepted under the same rule as `fatpad fit --target`; the distance is the symmetric
//! RMS and maximum Hausdorff distance `fatpad fit` reports
//! ([`fatpad_core::hausdorff::hausdorff`]).

use fatpad_core::hausdorff::{one_way_distances, OneWayDistance, TriangleBvh};
use fatpad_core::rig::Rig;
use fatpad_core::{DVec3, MeshError, TriMesh};
use fatpad_gltf::rig::RiggedFace;
use fatpad_gltf::{no_external, read_gltf, read_obj, ImportError, MeshSelector};

/// The paper's two action units and its two study expressions as FACS combinations of
/// ARKit units: the one list, [`fatpad_core::combinations::COMBINATIONS`].
pub use fatpad_core::combinations::COMBINATIONS;

/// Why a reference cannot be made or measured.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// The rig file carries no expression units.
    #[error("this face has no expression units (bake a face made by `fatpad face`, which stores them)")]
    NoUnits,
    /// A mix names a unit the face does not have.
    #[error("no expression unit named `{name}`: this face has {count} ({examples}, …)")]
    UnknownUnit {
        /// The name asked for.
        name: String,
        /// How many units the face has.
        count: usize,
        /// A few of their names, comma-separated.
        examples: String,
    },
    /// A weight that is NaN or infinite.
    #[error("the weight of expression unit `{name}` is not a finite number")]
    NonFiniteWeight {
        /// The unit.
        name: String,
    },
    /// A unit whose offsets do not cover the face's render vertices.
    #[error("expression unit `{name}` has {offsets} offsets for {vertices} render vertices")]
    UnitSize {
        /// The unit.
        name: String,
        /// Offsets it has.
        offsets: usize,
        /// Render vertices of the face.
        vertices: usize,
    },
    /// A file that is neither OBJ nor glTF.
    #[error("{file}: not an .obj, .gltf or .glb file")]
    UnknownFormat {
        /// The file's name.
        file: String,
    },
    /// The file could not be read as a mesh.
    #[error("{file}: {source}")]
    Import {
        /// The file's name.
        file: String,
        /// The importer's error.
        source: ImportError,
    },
    /// The file's mesh is not this face's topology.
    #[error(
        "{file} has {file_vertices} vertices, the face has {render_vertices} ({welded_vertices} welded): \
         a reference must be this face in another expression"
    )]
    Topology {
        /// The file's name.
        file: String,
        /// Vertices of the file.
        file_vertices: usize,
        /// Render vertices of the face.
        render_vertices: usize,
        /// Welded vertices of the face (the rig's).
        welded_vertices: usize,
    },
    /// The rig file's render → welded map points past the rig's vertices.
    #[error("render vertex {render} maps to welded vertex {welded}, the rig has {count}")]
    BrokenWeldMap {
        /// Render vertex.
        render: usize,
        /// Its welded vertex.
        welded: u32,
        /// Welded vertices of the rig.
        count: usize,
    },
    /// Positions of the wrong count.
    #[error("{what} has {actual} vertices, the face has {expected}")]
    VertexCount {
        /// `the reference` or `the posed face`.
        what: &'static str,
        /// Vertices given.
        actual: usize,
        /// Welded vertices of the face.
        expected: usize,
    },
    /// A mesh the distance cannot use (a non-finite position, a triangle out of range).
    #[error("{what}: {source}")]
    Mesh {
        /// `the reference` or `the posed face`.
        what: &'static str,
        /// Why.
        source: MeshError,
    },
}

/// The names of the face's expression units (its morph targets), in file order.
pub fn unit_names(face: &RiggedFace) -> Vec<String> {
    face.targets.iter().map(|(name, _)| name.clone()).collect()
}

/// The rest face plus `Σ weight × unit`, in the rig's welded order: what `fatpad expression`
/// writes (render vertices), welded as `fatpad fit --target` welds a render-order target
/// (the first render vertex of each welded vertex). An empty mix is the rest face.
pub fn mix_positions(
    face: &RiggedFace,
    rig: &Rig,
    mix: &[(String, f64)],
) -> Result<Vec<DVec3>, ReferenceError> {
    let mut positions = face.positions.clone();
    for (name, weight) in mix {
        if !weight.is_finite() {
            return Err(ReferenceError::NonFiniteWeight { name: name.clone() });
        }
        let Some((_, offsets)) = face.targets.iter().find(|(n, _)| n == name) else {
            if face.targets.is_empty() {
                return Err(ReferenceError::NoUnits);
            }
            let examples: Vec<&str> = face.targets.iter().take(6).map(|(n, _)| n.as_str()).collect();
            return Err(ReferenceError::UnknownUnit {
                name: name.clone(),
                count: face.targets.len(),
                examples: examples.join(", "),
            });
        };
        if offsets.len() != positions.len() {
            return Err(ReferenceError::UnitSize {
                name: name.clone(),
                offsets: offsets.len(),
                vertices: positions.len(),
            });
        }
        for (p, d) in positions.iter_mut().zip(offsets) {
            *p += *d * *weight;
        }
    }
    weld(face, rig, &positions)
}

/// Render-order positions (one per render vertex) in welded order: each welded vertex
/// takes its first render vertex's position, welded vertices without one keep the rest.
fn weld(face: &RiggedFace, rig: &Rig, render: &[DVec3]) -> Result<Vec<DVec3>, ReferenceError> {
    let mut welded = rig.rest.clone();
    let mut seen = vec![false; welded.len()];
    for (r, (&w, &p)) in face.render_to_welded.iter().zip(render).enumerate() {
        let Some(done) = seen.get_mut(w as usize) else {
            return Err(ReferenceError::BrokenWeldMap { render: r, welded: w, count: rig.rest.len() });
        };
        if !std::mem::replace(done, true) {
            welded[w as usize] = p;
        }
    }
    Ok(welded)
}

/// A reference read from a loaded file (`.obj`, `.glb` or `.gltf` with embedded buffers),
/// in the rig's welded order. As `fatpad fit --target`: the file's vertices are either the
/// face's render vertices in order (what `fatpad expression` and `fatpad pose` write) or its
/// welded vertices. The format is chosen by the name's extension, else by content (glb
/// magic or a JSON object).
pub fn reference_from_file(
    bytes: &[u8],
    file_name: &str,
    face: &RiggedFace,
    rig: &Rig,
) -> Result<Vec<DVec3>, ReferenceError> {
    let ext = file_name.rsplit_once('.').map(|(_, e)| e);
    let Some(is_gltf) = fatpad_gltf::is_gltf_file(bytes, ext) else {
        return Err(ReferenceError::UnknownFormat { file: file_name.to_string() });
    };
    let imported = if is_gltf {
        read_gltf(bytes, &no_external, MeshSelector::First)
    } else {
        read_obj(&String::from_utf8_lossy(bytes))
    }
    .map_err(|source| ReferenceError::Import { file: file_name.to_string(), source })?;
    let file = &imported.file_positions;
    if file.len() == face.render_to_welded.len() {
        weld(face, rig, file)
    } else if file.len() == rig.rest.len() {
        Ok(file.clone())
    } else {
        Err(ReferenceError::Topology {
            file: file_name.to_string(),
            file_vertices: file.len(),
            render_vertices: face.render_to_welded.len(),
            welded_vertices: rig.rest.len(),
        })
    }
}

/// The distance of posed faces to one reference: the reference's hierarchy is built once.
#[derive(Clone, Debug)]
pub struct ReferenceDistance {
    triangles: Vec<[u32; 3]>,
    reference: TriMesh,
    bvh: TriangleBvh,
}

impl ReferenceDistance {
    /// Prepares the distance to `reference` (welded positions) over the rig's `triangles`.
    pub fn new(triangles: &[[u32; 3]], reference: Vec<DVec3>) -> Result<Self, ReferenceError> {
        let reference = TriMesh::new(reference, triangles.to_vec());
        let bvh = TriangleBvh::new(&reference)
            .map_err(|source| ReferenceError::Mesh { what: "the reference", source })?;
        Ok(Self { triangles: triangles.to_vec(), reference, bvh })
    }

    /// The reference's welded positions.
    pub fn reference(&self) -> &[DVec3] {
        &self.reference.positions
    }

    /// The symmetric RMS and maximum Hausdorff distances between the posed face (welded
    /// positions, the rig's order) and the reference, metres: exactly
    /// `fatpad_core::hausdorff::hausdorff(posed, reference)`'s `rms` and `max` (the larger
    /// of the two directions' vertex-sampled RMS, and of their maxima), which `fatpad fit`
    /// reports.
    pub fn measure(&self, posed: &[DVec3]) -> Result<(f64, f64), ReferenceError> {
        self.measure_with_map(posed).map(|(rms, max, _)| (rms, max))
    }

    /// [`ReferenceDistance::measure`], and the distance map: per posed vertex, its distance
    /// to the reference's surface (the pose → reference direction of the Hausdorff figures),
    /// metres.
    pub fn measure_with_map(&self, posed: &[DVec3]) -> Result<(f64, f64, Vec<f32>), ReferenceError> {
        let expected = self.reference.positions.len();
        if posed.len() != expected {
            return Err(ReferenceError::VertexCount {
                what: "the posed face",
                actual: posed.len(),
                expected,
            });
        }
        let posed = TriMesh::new(posed.to_vec(), self.triangles.clone());
        let bvh_posed = TriangleBvh::new(&posed)
            .map_err(|source| ReferenceError::Mesh { what: "the posed face", source })?;
        let map = one_way_distances(&posed, &self.bvh);
        let to_reference = OneWayDistance::from_distances(&posed, &map);
        let to_posed =
            OneWayDistance::from_distances(&self.reference, &one_way_distances(&self.reference, &bvh_posed));
        let map = map.iter().map(|&d| d as f32).collect();
        Ok((to_reference.rms.max(to_posed.rms), to_reference.max.max(to_posed.max), map))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fatpad_core::hausdorff::hausdorff;
    use fatpad_gltf::rig::read_rig_glb;

    fn default_rig() -> (RiggedFace, Rig) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/rig.glb");
        read_rig_glb(&std::fs::read(path).expect("public/rig.glb")).expect("a rig")
    }

    #[test]
    fn presets_resolve_and_a_unit_moves_the_face() {
        let (face, rig) = default_rig();
        let names = unit_names(&face);
        assert!(names.len() >= 50, "{} units", names.len());
        for preset in COMBINATIONS {
            for (name, _) in preset.mix {
                assert!(names.iter().any(|n| n == name), "{}: no unit {name}", preset.id);
            }
            let mixed = mix_positions(&face, &rig, &preset.units()).expect("preset");
            assert_eq!(mixed.len(), rig.rest.len());
            assert!(mixed.iter().zip(&rig.rest).any(|(a, b)| (*a - *b).length() > 1e-4), "{}", preset.id);
        }
        assert_eq!(
            COMBINATIONS.iter().map(|p| p.id).collect::<Vec<_>>(),
            ["au2", "au12", "sadness", "disgust"]
        );

        assert_eq!(
            mix_positions(&face, &rig, &[]).expect("rest"),
            weld(&face, &rig, &face.positions).expect("rest")
        );
        let brow = mix_positions(&face, &rig, &[("browOuterUpLeft".into(), 1.0)]).expect("unit");
        let moved = brow.iter().zip(&rig.rest).filter(|(a, b)| (**a - **b).length() > 1e-5).count();
        assert!(moved > 20, "{moved} vertices moved");
        let up: f64 = brow.iter().zip(&rig.rest).map(|(a, b)| a.y - b.y).sum();
        assert!(up > 0.0, "the outer brow goes up");

        match mix_positions(&face, &rig, &[("noSuchUnit".into(), 1.0)]) {
            Err(e @ ReferenceError::UnknownUnit { .. }) => {
                assert!(e.to_string().contains("noSuchUnit"), "{e}")
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            mix_positions(&face, &rig, &[("browOuterUpLeft".into(), f64::NAN)]),
            Err(ReferenceError::NonFiniteWeight { .. })
        ));
    }

    #[test]
    fn the_distance_is_the_fit_reports_and_zero_to_itself() {
        let (face, rig) = default_rig();
        let rest = ReferenceDistance::new(&rig.triangles, rig.rest.clone()).expect("reference");
        assert_eq!(rest.measure(&rig.rest).expect("measure"), (0.0, 0.0));

        let smile = mix_positions(&face, &rig, &COMBINATIONS[1].units()).expect("preset");
        let d = ReferenceDistance::new(&rig.triangles, smile.clone()).expect("reference");
        let (rms, max) = d.measure(&rig.rest).expect("measure");
        let report = hausdorff(
            &TriMesh::new(rig.rest.clone(), rig.triangles.clone()),
            &TriMesh::new(smile, rig.triangles.clone()),
        )
        .expect("meshes");
        assert!(rms > 1e-4 && max >= rms, "rms {rms} max {max}");
        // The same computation: bit for bit, well inside the 1e-12 asked for.
        assert_eq!((rms, max), (report.rms, report.max));

        assert!(matches!(d.measure(&rig.rest[1..]), Err(ReferenceError::VertexCount { .. })));
        let mut bad = rig.rest.clone();
        bad[7].z = f64::NAN;
        assert!(matches!(d.measure(&bad), Err(ReferenceError::Mesh { .. })));
    }

    #[test]
    fn files_of_the_faces_topology_are_read_and_others_refused() {
        let (face, rig) = default_rig();
        let smile = mix_positions(&face, &rig, &COMBINATIONS[1].units()).expect("preset");
        // As `fatpad expression` writes it: render vertices, full precision.
        let render: Vec<DVec3> = face.render_to_welded.iter().map(|&w| smile[w as usize]).collect();
        let obj = fatpad_gltf::write_obj(&render, &face.triangles);
        let read = reference_from_file(obj.as_bytes(), "smile.obj", &face, &rig).expect("obj");
        assert_eq!(read, smile);
        // Welded order, as a glb.
        let glb = fatpad_gltf::write_glb(&fatpad_gltf::GlbMesh {
            positions: smile.clone(),
            triangles: rig.triangles.clone(),
            ..Default::default()
        })
        .expect("glb");
        let read = reference_from_file(&glb, "smile.glb", &face, &rig).expect("glb");
        for (a, b) in read.iter().zip(&smile) {
            assert!((*a - *b).length() < 1e-6, "f32 in glb");
        }
        // By content, without an extension.
        assert!(reference_from_file(&glb, "smile", &face, &rig).is_ok());

        let small = fatpad_gltf::write_obj(&render[..100], &[[0, 1, 2]]);
        let err = reference_from_file(small.as_bytes(), "small.obj", &face, &rig).expect_err("wrong size");
        let message = err.to_string();
        assert!(matches!(err, ReferenceError::Topology { file_vertices: 100, .. }), "{err:?}");
        for n in [100, face.render_to_welded.len(), rig.rest.len()] {
            assert!(message.contains(&n.to_string()), "{message}");
        }
        assert!(matches!(
            reference_from_file(b"v 1 2\nf 1 2 3\n", "bad.obj", &face, &rig),
            Err(ReferenceError::Import { .. })
        ));
        assert!(matches!(
            reference_from_file(b"glTF\x02\0\0\0\x05", "bad.glb", &face, &rig),
            Err(ReferenceError::Import { .. })
        ));
        assert!(matches!(
            reference_from_file(b"hello", "notes.txt", &face, &rig),
            Err(ReferenceError::UnknownFormat { .. })
        ));
    }
}
