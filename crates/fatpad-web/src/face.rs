//! The open face: a rig read from a `.glb`, its [`Document`], and the render-vertex view of
//! the posed mesh the renderer draws. Independent of the DOM and the GPU, so tested natively.
//!
//! The rig works on welded vertices; the file's render vertices are split at UV seams.
//! `render_to_welded` maps one to the other, so a pose is drawn by copying each render
//! vertex's welded position.
//!
//! During a drag under Fat Pad cages the face is posed incrementally ([`MovingDeform`]: the
//! still handles summed once, the held ones and their twins added at each step over their
//! pads), and only their pads' render vertices are copied ([`OpenFace::moved`]); the first
//! refresh outside a gesture is the whole [`fatpad_core::rig::Rig::deform`] again, bit for bit.

use fatpad_core::deformer::Mode;
use fatpad_core::rig::MovingDeform;
use fatpad_editor::Document;
use fatpad_gltf::rig::{read_rig_glb, RigFileError, RiggedFace};
use fatpad_gltf::{PosedAs, SourceDocument};
use glam::{DVec3, Vec3};

/// A posed face ready to draw.
#[derive(Debug)]
pub struct OpenFace {
    /// The editor document (rig, pose, history, the deformation in use).
    pub doc: Document,
    /// Triangles over render vertices.
    pub triangles: Vec<[u32; 3]>,
    /// Welded vertex of each render vertex.
    render_to_welded: Vec<u32>,
    /// Render vertices of each welded vertex.
    welded_to_render: Vec<Vec<u32>>,
    /// The drag under way: its incremental deform and the render vertices it can move.
    gesture: Option<(MovingDeform, Vec<u32>)>,
    /// Whether the last refresh changed only the gesture's render vertices.
    moved_only: bool,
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
    /// The file's face (render vertices, UVs, name, expression morph targets).
    pub source: RiggedFace,
    /// The saved expressions of this face (the library panel), restored from its autosave.
    pub library: fatpad_editor::Library,
    /// While the reference panel's Replay animates the scripted person's drags: the pose before
    /// it, where the one undo step of the whole replay goes back to.
    pub replay_before: Option<fatpad_core::rig::Pose>,
    /// The whole rig file, which exports keep (material, names, expression units).
    document: SourceDocument,
    /// The file's other meshes (the default face's eyeballs, teeth, tongue, mouth), drawn rigid
    /// with the head: not deformed, not handles, not in the pad or heat maps.
    pub props: Vec<fatpad_gltf::PropMesh>,
}

impl OpenFace {
    /// Reads a rigged `.glb` (`fatpad bake`). Computes no geodesic and no Green coordinate:
    /// everything is baked into the file.
    pub fn from_glb(bytes: &[u8]) -> Result<Self, RigFileError> {
        let (mut face, rig) = read_rig_glb(bytes)?;
        let document = SourceDocument::parse(bytes, &fatpad_gltf::no_external)?;
        let props = fatpad_gltf::read_props(bytes, document.rig_mesh())?;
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
        let handle_normals = (0..rig.grab_count())
            .filter_map(|k| rig.grab_point(k))
            .map(|point| {
                // The corners' normals mixed by the skin point's weights.
                let at = |v: u32| {
                    welded_to_render[v as usize]
                        .first()
                        .map_or(Vec3::Z, |&r| Vec3::from_array(normals[r as usize]))
                };
                match point.as_vertex() {
                    Some(v) => at(v),
                    None => (0..3)
                        .map(|k| at(point.corners[k]) * point.weights[k] as f32)
                        .sum::<Vec3>()
                        .normalize_or(Vec3::Z),
                }
            })
            .collect();
        let welded = rig.rest.clone();
        let triangles = std::mem::take(&mut face.triangles);
        let render_to_welded = face.render_to_welded.clone();
        Ok(Self {
            doc: Document::new(rig),
            triangles,
            render_to_welded,
            welded_to_render,
            gesture: None,
            moved_only: false,
            positions: rest.clone(),
            rest,
            welded,
            pad_render,
            handle_normals,
            source: face,
            library: fatpad_editor::Library::default(),
            replay_before: None,
            document,
            props,
        })
    }

    /// The pose library stored in the file (the mesh's `extras.fatpadLibrary` of a library
    /// `.glb` from the editor or `fatpad library`), if it has one.
    pub fn file_library(&self) -> Option<Result<fatpad_gltf::PoseLibrary, fatpad_gltf::LibraryError>> {
        let mesh = self.document.json().get("meshes")?.get(self.document.rig_mesh())?;
        let value = mesh.get("extras")?.get("fatpadLibrary")?;
        Some(fatpad_gltf::PoseLibrary::from_value(value))
    }

    /// Re-deforms the mesh from the document's pose, with the deformation in use
    /// (`Document::deform_shown`: when plain GC cannot deform the pose, the document goes back
    /// to Fat Pad cages, the face is drawn with them, and the error says why).
    ///
    /// Inside a gesture under Fat Pad cages, the held handles' (and with symmetry their twins')
    /// terms alone are summed again, over their pads: within rounding (≤ 10⁻¹² m) of the whole
    /// deform, which the first refresh after the gesture gives bit for bit.
    pub fn refresh(&mut self) -> Result<(), String> {
        if self.refresh_moving() {
            return Ok(());
        }
        self.gesture = None;
        self.moved_only = false;
        let (welded, failed) = self.doc.deform_shown();
        self.welded = welded;
        self.copy_to_render();
        failed.map_or(Ok(()), |e| Err(e.to_string()))
    }

    /// Every render vertex's position from its welded vertex.
    fn copy_to_render(&mut self) {
        for (r, &w) in self.render_to_welded.iter().enumerate() {
            let p = self.welded[w as usize].as_vec3();
            self.positions[3 * r..3 * r + 3].copy_from_slice(&p.to_array());
        }
    }

    /// The incremental refresh of a gesture; `false` (nothing done) outside one, under plain
    /// GC, or when the held set changed (the whole face is deformed and uploaded then, and the
    /// gesture's sum of the still handles made for the next steps).
    fn refresh_moving(&mut self) -> bool {
        let rig = self.doc.rig();
        let mut moving: Vec<usize> = self.doc.dragged().collect();
        if self.doc.mode() != Mode::FatPad || moving.is_empty() {
            return false;
        }
        if self.doc.symmetry() {
            let twins: Vec<usize> =
                moving.iter().filter_map(|&h| rig.handles.get(h)?.twin).map(|t| t as usize).collect();
            moving.extend(twins);
        }
        moving.sort_unstable();
        moving.dedup();
        let pose = self.doc.pose();
        let stepped = match &mut self.gesture {
            Some((deform, _)) if deform.moving() == moving => deform.update(rig, pose).unwrap_or(false),
            _ => false,
        };
        if !stepped {
            let Ok(deform) = MovingDeform::new(rig, pose, &moving) else { return false };
            let mut render: Vec<u32> = deform
                .support()
                .iter()
                .flat_map(|&w| self.welded_to_render[w as usize].iter().copied())
                .collect();
            render.sort_unstable();
            self.welded.copy_from_slice(deform.posed());
            self.copy_to_render();
            self.gesture = Some((deform, render));
            self.moved_only = false;
            return true;
        }
        let Some((deform, render)) = &self.gesture else { return false };
        let posed = deform.posed();
        for &w in deform.support() {
            self.welded[w as usize] = posed[w as usize];
        }
        for &r in render {
            let p = self.welded[self.render_to_welded[r as usize] as usize].as_vec3();
            self.positions[3 * r as usize..3 * r as usize + 3].copy_from_slice(&p.to_array());
        }
        self.moved_only = true;
        true
    }

    /// The render vertices the last refresh moved when it moved only those (a step of a
    /// drag: the renderer updates them and the normals around them); `None` when it may have
    /// changed any.
    pub fn moved(&self) -> Option<&[u32]> {
        match &self.gesture {
            Some((_, render)) if self.moved_only => Some(render),
            _ => None,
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

    /// Posed welded positions (the rig's vertices).
    pub fn welded(&self) -> &[DVec3] {
        &self.welded
    }

    /// Welded positions of render-order flat `x, y, z` values (a reference given per render
    /// vertex, the ghost), the first render vertex of each welded one winning.
    pub fn to_render(&self, welded: &[DVec3]) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.render_to_welded.len() * 3);
        for &w in &self.render_to_welded {
            let p = welded.get(w as usize).copied().unwrap_or(DVec3::ZERO).as_vec3();
            out.extend_from_slice(&p.to_array());
        }
        out
    }

    /// Per render vertex, the colour of its pad in `palette` (indexed by pad; the first pad
    /// listing a vertex wins), `none` off every pad.
    pub fn pad_colors(&self, palette: &[[f32; 3]], none: [f32; 3]) -> Vec<[f32; 3]> {
        let mut out = vec![none; self.render_to_welded.len()];
        let mut set = vec![false; out.len()];
        for (p, render) in self.pad_render.iter().enumerate() {
            let Some(&color) = palette.get(p % palette.len().max(1)) else { continue };
            for &r in render {
                if !std::mem::replace(&mut set[r as usize], true) {
                    out[r as usize] = color;
                }
            }
        }
        out
    }

    /// Per render vertex, how far it is from where it rests, metres.
    pub fn displacement(&self) -> Vec<f32> {
        self.positions
            .chunks_exact(3)
            .zip(self.rest.chunks_exact(3))
            .map(|(p, r)| Vec3::from_slice(p).distance(Vec3::from_slice(r)))
            .collect()
    }

    /// Per render vertex, its welded vertex's value of `welded` (one per welded vertex, e.g.
    /// the worker's point-to-surface distances to the reference,
    /// `ReferenceDistance::measure_with_map`); `None` when the count is not the rig's.
    pub fn per_render_vertex(&self, welded: &[f32]) -> Option<Vec<f32>> {
        (welded.len() == self.welded.len()).then(|| {
            self.render_to_welded.iter().map(|&w| welded.get(w as usize).copied().unwrap_or(0.0)).collect()
        })
    }

    /// The cages of the deformation in use (`Document::posed_cages`: the rig's upper and lower
    /// face for Fat Pad, the one baseline cage for plain GC), posed, one after the other: the
    /// points of [`OpenFace::cage_edges`]. Per drag event.
    pub fn cage_positions(&self) -> Vec<[f32; 3]> {
        self.doc
            .posed_cages()
            .iter()
            .flat_map(|(_, posed)| posed.iter().map(|p| p.as_vec3().to_array()))
            .collect()
    }

    /// The shown cages' unique edges, indexing [`OpenFace::cage_positions`]. Changes only with
    /// the mode (or the face).
    pub fn cage_edges(&self) -> Vec<[u32; 2]> {
        let mut edges = Vec::new();
        let mut base = 0u32;
        for cage in self.doc.deformer().cages(self.doc.rig()) {
            let mut unique: Vec<[u32; 2]> = cage
                .triangles()
                .iter()
                .flat_map(|t| [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]])
                .map(|[a, b]| [a.min(b) + base, a.max(b) + base])
                .collect();
            unique.sort_unstable();
            unique.dedup();
            edges.extend(unique);
            base += cage.vertex_count() as u32;
        }
        edges
    }

    /// The posed face as `.glb`: the rig file's document (material, names, the expression
    /// units as morph targets) with the pose baked into the base mesh; not a rig.
    pub fn export_glb(&self) -> Result<Vec<u8>, RigFileError> {
        self.export_glb_as(&PosedAs::Baked)
    }

    /// The posed face as `.glb`, baked or as a morph target named by `how` (rest base, the
    /// rig kept, the pose a target of weight 1).
    pub fn export_glb_as(&self, how: &PosedAs) -> Result<Vec<u8>, RigFileError> {
        let face = RiggedFace { triangles: self.triangles.clone(), ..self.source.clone() };
        Ok(fatpad_gltf::write_posed_glb(&self.document, &face, self.doc.rig(), &self.welded, how)?.glb)
    }

    /// A pose library as one `.glb` (`fatpad_gltf::write_library_glb`): this face with each
    /// expression a named morph target and a named animation.
    pub fn export_library_glb(
        &self,
        library: &fatpad_gltf::PoseLibrary,
    ) -> Result<Vec<u8>, fatpad_gltf::LibraryError> {
        let face = RiggedFace { triangles: self.triangles.clone(), ..self.source.clone() };
        Ok(fatpad_gltf::library::write_library_document(&self.document, &face, self.doc.rig(), library)?.glb)
    }

    /// The posed face as OBJ text (render vertices in file order: `fatpad fit --target` reads it).
    pub fn export_obj(&self) -> String {
        let points: Vec<DVec3> = self.points().iter().map(|p| Vec3::from_array(*p).as_dvec3()).collect();
        fatpad_gltf::write_obj(&points, &self.triangles)
    }

    /// Render positions as points, for bounds.
    pub fn points(&self) -> Vec<[f32; 3]> {
        self.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
    }

    /// Uploads the face (the skin at the posed `points`) and its static meshes to `renderer`.
    pub fn upload(
        &self,
        renderer: &mut fatpad_render::MeshRenderer,
        device: &wgpu::Device,
        points: &[[f32; 3]],
    ) -> Result<(), fatpad_render::RenderError> {
        renderer.set_mesh(device, points, &self.triangles)?;
        let props: Vec<fatpad_render::PropUpload<'_>> = self
            .props
            .iter()
            .map(|p| fatpad_render::PropUpload {
                positions: &p.positions,
                colors: &p.colors,
                triangles: &p.triangles,
            })
            .collect();
        renderer.set_props(device, &props)
    }

    /// Render vertices of handle `h`'s pad.
    pub fn pad_vertices(&self, h: usize) -> &[u32] {
        self.doc.rig().handles.get(h).map_or(&[], |handle| &self.pad_render[handle.pad as usize])
    }

    /// Where handle `h`'s skin point (the chin for the jaw) is drawn now (its vertex, or
    /// the point of its triangle, on the posed face).
    pub fn handle_point(&self, h: usize) -> Vec3 {
        self.doc.rig().grab_point(h).map_or(Vec3::ZERO, |p| p.at(&self.welded).as_vec3())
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
    use fatpad_core::rig::GcBaseline;

    fn face() -> OpenFace {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/rig.glb");
        OpenFace::from_glb(&std::fs::read(path).expect("public/rig.glb")).expect("a rig")
    }

    /// Drags handle `name` by `offset` from its skin point, as one gesture.
    fn drag(face: &mut OpenFace, name: &str, offset: DVec3) {
        let h = face.doc.rig().handle_index(name).expect("handle");
        let start = face.handle_point(h).as_dvec3();
        face.doc.begin_drag(h).expect("handle");
        face.doc.drag_to(h, start + offset).expect("finite");
        face.doc.end_drag(h);
    }

    #[test]
    fn a_drag_changes_only_the_pads_render_vertices_and_undo_restores_them_exactly() {
        let mut face = face();
        let h = face.doc.rig().handle_index("brow.L.outer").expect("handle");
        let start = face.handle_point(h);
        face.doc.begin_drag(h).expect("handle");
        face.doc.drag_to(h, start.as_dvec3() + DVec3::new(0.0, 0.006, 0.0)).expect("finite");
        face.refresh().expect("deforms");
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
        face.refresh().expect("deforms");
        assert_eq!(face.positions(), face.rest_positions(), "undo gives back the rest mesh bit for bit");
    }

    /// A symmetric two-handle gesture on the default face after an earlier pose: every step
    /// is the whole deform within 10⁻¹² m, moves render vertices listed by `moved` only, and
    /// the refresh after the gesture is the whole deform bit for bit.
    #[test]
    fn the_steps_of_a_drag_follow_the_whole_deform_and_its_end_is_exact() {
        let mut face = face();
        drag(&mut face, "brow.L.inner", DVec3::new(0.0, 0.004, 0.002));
        face.refresh().expect("deforms");
        face.doc.set_symmetry(true);
        let rig = face.doc.rig();
        let held = [rig.handle_index("upperLip.L.corner").expect("handle"), rig.grab_count() - 1];
        let starts: Vec<DVec3> = held.iter().map(|&h| face.handle_point(h).as_dvec3()).collect();
        for &h in &held {
            face.doc.begin_drag(h).expect("handle");
        }
        for step in 1..=6 {
            let before = face.positions.clone();
            for (&h, &start) in held.iter().zip(&starts) {
                let by = DVec3::new(0.001, -0.002, 0.0005) * f64::from(step);
                face.doc.drag_to(h, start + by).expect("finite");
            }
            face.refresh().expect("deforms");
            let full = face.doc.deform();
            let diff =
                face.welded.iter().zip(&full).map(|(a, b)| (*a - *b).abs().max_element()).fold(0.0, f64::max);
            assert!(diff <= 1e-12, "step {step}: {diff} m from the whole deform");
            if step > 1 {
                let moved = face.moved().expect("a step moves the held pads only").to_vec();
                for r in (0..before.len() / 3)
                    .filter(|&r| before[3 * r..3 * r + 3] != face.positions[3 * r..3 * r + 3])
                {
                    assert!(
                        moved.binary_search(&(r as u32)).is_ok(),
                        "step {step}: render vertex {r} moved unlisted"
                    );
                }
            }
        }
        for &h in &held {
            face.doc.end_drag(h);
        }
        face.refresh().expect("deforms");
        assert!(face.moved().is_none());
        assert_eq!(face.welded, face.doc.deform(), "after the gesture: the whole deform bit for bit");
        let render: Vec<f32> = face.to_render(&face.doc.deform());
        assert_eq!(face.positions, render);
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

    #[test]
    fn pad_map_colours_every_pad_vertex_and_leaves_the_rest_neutral() {
        let face = face();
        let palette = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let none = [0.5, 0.5, 0.5];
        let colors = face.pad_colors(&palette, none);
        assert_eq!(colors.len(), face.rest.len() / 3);
        let in_some_pad: std::collections::BTreeSet<u32> =
            face.pad_render.iter().flatten().copied().collect();
        for (r, c) in colors.iter().enumerate() {
            assert_eq!(*c == none, !in_some_pad.contains(&(r as u32)), "render vertex {r}");
        }
    }

    #[test]
    fn the_cages_follow_the_pose_and_gc_mode_needs_its_baseline() {
        let mut face = face();
        let (rest, edges) = (face.cage_positions(), face.cage_edges());
        assert!(!edges.is_empty());
        assert!(edges.iter().flatten().all(|&i| (i as usize) < rest.len()));
        drag(&mut face, "brow.L.outer", DVec3::new(0.0, 0.004, 0.0));
        let (posed, posed_edges) = (face.cage_positions(), face.cage_edges());
        assert_eq!(posed_edges, edges);
        let moved = rest.iter().zip(&posed).filter(|(a, b)| a != b).count();
        assert_eq!(moved, 1, "exactly the handle's cage vertex moves");
        assert!(face.doc.set_mode(Mode::Gc).is_err());
        assert_eq!(face.doc.mode(), Mode::FatPad);
    }

    #[test]
    fn the_exported_obj_has_the_posed_render_vertices_in_file_order() {
        let mut face = face();
        drag(&mut face, "upperLip.L.corner", DVec3::new(0.003, 0.003, 0.0));
        face.refresh().expect("deforms");
        let obj = fatpad_gltf::read_obj(&face.export_obj()).expect("our OBJ reads back");
        assert_eq!(obj.file_positions.len(), face.positions.len() / 3);
        for (r, p) in obj.file_positions.iter().enumerate() {
            let q = Vec3::from_slice(&face.positions[3 * r..3 * r + 3]).as_dvec3();
            assert!((*p - q).length() < 1e-6, "vertex {r}");
        }
        let glb = face.export_glb().expect("glb");
        assert!(OpenFace::from_glb(&glb).is_err(), "a posed export is a plain mesh, not a rig");
        assert!(face.displacement().iter().any(|&d| d > 1e-4));
    }

    #[test]
    fn the_distance_map_is_zero_at_the_reference_and_grows_where_the_pose_leaves_it() {
        let mut face = face();
        let rig = face.doc.rig();
        let reference =
            crate::reference::ReferenceDistance::new(&rig.triangles, rig.rest.clone()).expect("valid face");
        let map = |face: &OpenFace| {
            let (_, _, welded) = reference.measure_with_map(face.welded()).expect("same topology");
            assert!(face.per_render_vertex(&welded[1..]).is_none(), "a map of another count is refused");
            face.per_render_vertex(&welded).expect("one value per welded vertex")
        };
        assert!(map(&face).iter().all(|&d| d < 1e-6));
        drag(&mut face, "chin.center", DVec3::new(0.0, 0.0, 0.004));
        face.refresh().expect("deforms");
        let far = map(&face).iter().fold(0.0f32, |a, &d| a.max(d));
        assert!(far > 0.002, "pulling the chin 4 mm out leaves the rest surface by {far} m");
    }

    #[test]
    fn plain_gc_that_cannot_deform_a_pose_says_so_and_falls_back_to_fat_pad() {
        let mut face = face();
        let rig = face.doc.rig();
        let gc = GcBaseline::new(rig, &fatpad_core::rig::BakeParams::default()).expect("baseline");
        // A baseline whose first row of coordinates overflows (as a damaged hand-over from the
        // worker would): every deformation of vertex 0 is infinite.
        let broken = gc.with_overflowing_vertex(rig).expect("finite parts");
        face.doc.set_baseline(broken);
        face.doc.set_mode(Mode::Gc).expect("has gc");
        let error = face.refresh().expect_err("plain GC overflows");
        assert!(error.contains("Plain GC could not deform this pose"), "{error}");
        assert_eq!(face.doc.mode(), Mode::FatPad, "the mode says what is drawn");
        assert_eq!(face.welded(), face.doc.deform().as_slice());
        assert!(face.welded().iter().all(|p| p.is_finite()));
    }
}
