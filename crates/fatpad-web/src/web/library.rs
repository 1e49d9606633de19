//! wasm-only: the pose library panel's side of `WebHandle` (it reaches the open face and the
//! renderer). The model is `fatpad_editor::Library` (saved
//! poses, apply, rename, delete, reorder, blend), the file `fatpad_gltf::library` (versioned,
//! with the rig's identity; `docs/library-format.md`); this module wires them to the page,
//! autosaves the library beside the pose and renders the strip's thumbnails.

use fatpad_editor::{Library, SavedPose};
use fatpad_gltf::library::{NamedPose, PoseLibrary as LibraryFile, RigMatch};
use fatpad_render::OrbitCamera;
use wasm_bindgen::prelude::*;

use super::app::{App, View};
use super::dom::js_object;
use super::page::finish;
use super::WebHandle;
use crate::face::OpenFace;
use crate::storage::AUTOSAVE_PREFIX;

/// localStorage key prefix of the autosaved library; the model's URL or file name follows
/// (the same as the pose's).
const LIBRARY_PREFIX: &str = "fatpad.library:";

/// The library's localStorage key for the pose autosave key `pose_key`.
fn library_key(pose_key: &str) -> String {
    format!("{LIBRARY_PREFIX}{}", pose_key.strip_prefix(AUTOSAVE_PREFIX).unwrap_or(pose_key))
}

/// The library as its file, with the face's identity.
pub(crate) fn to_file(face: &OpenFace) -> LibraryFile {
    let mut file = LibraryFile::new(face.doc.rig());
    file.poses = face
        .library
        .entries()
        .iter()
        .map(|e| NamedPose { name: e.name.clone(), pose: e.pose.clone() })
        .collect();
    file
}

/// The library of a library file already read, for `face` (see [`from_file`]).
pub(crate) fn for_face(file: LibraryFile, face: &OpenFace) -> Result<(Library, Option<String>), String> {
    let (file, how) = file.for_rig(face.doc.rig()).map_err(|e| e.to_string())?;
    let library = Library::from_entries(
        file.poses.into_iter().map(|p| SavedPose { name: p.name, pose: p.pose }).collect(),
    )
    .map_err(|e| format!("the pose library cannot be used: {e}"))?;
    let note = (how == RigMatch::ByHandleName).then(|| {
        "it was made on another version of this face; its expressions were applied by handle name".to_owned()
    });
    Ok((library, note))
}

/// Reads a library file for `face`: refused (with a readable message) when it is not one, is
/// corrupted, or was made for another face; remapped by handle name when only the handle
/// names match (the second value says so).
pub(crate) fn from_file(text: &str, face: &OpenFace) -> Result<(Library, Option<String>), String> {
    for_face(LibraryFile::from_json(text).map_err(|e| e.to_string())?, face)
}

/// Restores the autosaved library of the face opened under `pose_key`; without one, the
/// library stored in the file (a library `.glb`). An autosave that no longer fits the face is
/// left alone and the library starts empty.
pub(crate) fn restore(face: &mut OpenFace, pose_key: &str) {
    match crate::storage::read(&library_key(pose_key)) {
        Some(text) => {
            if let Ok((library, _)) = from_file(&text, face) {
                face.library = library;
            }
        }
        None => {
            if let Some(Ok(file)) = face.file_library() {
                if let Ok((library, _)) = for_face(file, face) {
                    face.library = library;
                }
            }
        }
    }
}

impl App {
    /// Writes the library to localStorage beside the pose.
    pub(crate) fn save_library(&self) {
        let Some(face) = &self.face else { return };
        // A full or refused storage leaves the library on screen intact.
        let _ = crate::storage::write(&library_key(&self.autosave.key), &to_file(face).to_json());
    }

    /// Draws the face posed as `welded` (the rig's vertices) from the front, skin only, into the
    /// canvas, and calls `draw()` while it is there (the page copies the canvas into a
    /// thumbnail in that call: a canvas' contents are only readable in the task that drew them).
    fn draw_posed(&mut self, welded: &[glam::DVec3], draw: &mut dyn FnMut()) {
        let Some(face) = &self.face else { return };
        let positions = face.to_render(welded);
        if self.stage.renderer.update_positions(&self.stage.gpu.queue, &positions).is_err() {
            return;
        }
        let camera = self.stage.camera;
        if let Some(bounds) = &self.stage.bounds {
            self.stage.camera = OrbitCamera::framing(bounds, self.stage.aspect());
            self.stage.camera.basis = self.stage.basis;
        }
        if !self.render() {
            draw();
        }
        self.stage.camera = camera;
    }
}

/// `{ names: [..], defaultName, blending }` of the library.
fn describe(library: &Library) -> JsValue {
    let (names, poses) = (js_sys::Array::new(), js_sys::Array::new());
    for e in library.entries() {
        names.push(&JsValue::from_str(&e.name));
        poses.push(&JsValue::from_str(&fatpad_editor::pose_to_json(&e.pose)));
    }
    js_object(&[
        ("names", names.into()),
        ("poses", poses.into()),
        ("defaultName", JsValue::from_str(&library.default_name())),
        ("blending", library.blending().map_or(JsValue::NULL, |(name, _)| JsValue::from_str(name))),
    ])
    .into()
}

#[wasm_bindgen]
impl WebHandle {
    /// The library: `{ names: [NAME, …] (strip order), poses: [pose file, …], defaultName,
    /// blending: NAME | null }`.
    pub fn library(&self) -> Result<JsValue, JsValue> {
        self.with_face(|app| Some(describe(&app.face.as_ref()?.library)))
    }

    /// Saves the current pose under `name` at the end of the strip; returns its position.
    pub fn library_save(&self, name: &str) -> Result<usize, JsValue> {
        self.library_edit(|face| {
            let pose = face.doc.pose().clone();
            face.library.save(name, pose).map_err(|e| format!("Could not save the expression: {e}"))
        })
    }

    /// Renames the expression at `index`.
    pub fn library_rename(&self, index: usize, name: &str) -> Result<(), JsValue> {
        self.library_edit(|face| {
            face.library.rename(index, name).map_err(|e| format!("Could not rename the expression: {e}"))
        })
    }

    /// Deletes the expression at `index`.
    pub fn library_delete(&self, index: usize) -> Result<(), JsValue> {
        self.library_edit(|face| {
            face.library.delete(index).map(drop).map_err(|e| format!("Could not delete the expression: {e}"))
        })
    }

    /// Moves the expression at `from` to position `to`.
    pub fn library_move(&self, from: usize, to: usize) -> Result<(), JsValue> {
        self.library_edit(|face| {
            face.library.move_to(from, to).map_err(|e| format!("Could not move the expression: {e}"))
        })
    }

    /// Applies the expression at `index` as one undo step; returns whether the pose changed.
    pub fn library_apply(&self, index: usize) -> Result<bool, JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_mut()?;
            let library = std::mem::take(&mut face.library);
            let out = app.edit(|doc| library.apply(index, doc));
            if let Some(face) = app.face.as_mut() {
                face.library = library;
            }
            out.map(|r| r.map_err(|e| format!("Could not apply the expression: {e}")))
        })?;
        finish(result)
    }

    /// Presses the blend slider of the expression at `index` (over the pose as it is now).
    pub fn library_begin_blend(&self, index: usize) -> Result<(), JsValue> {
        self.blend_edit(|library, doc| library.begin_blend(index, doc))
    }

    /// Moves the blend slider: the pose is the one at the press plus the expression at
    /// `intensity` (0 to 1.5). Returns the intensity used.
    pub fn library_blend(&self, intensity: f64) -> Result<f64, JsValue> {
        self.blend_edit(|library, doc| library.blend_to(intensity, doc))
    }

    /// Lets go of the blend slider: one undo step. Returns whether the pose changed.
    pub fn library_end_blend(&self) -> Result<bool, JsValue> {
        self.blend_edit(|library, doc| Ok(library.end_blend(doc)))
    }

    /// The library file (`docs/library-format.md`): versioned, with the face's identity.
    pub fn library_json(&self) -> Result<String, JsValue> {
        self.with_face(|app| Some(to_file(app.face.as_ref()?).to_json()))
    }

    /// Imports a library file: its expressions are added after the ones in the strip (a name
    /// that is taken gets a number). A corrupted file or one for another face is refused with
    /// a message and nothing changes. Returns what the page tells the user.
    pub fn library_import(&self, text: &str) -> Result<String, JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_mut()?;
            let merged = from_file(text, face).and_then(|(imported, note)| {
                let mut library = face.library.clone();
                for entry in imported.entries() {
                    let name = (1..)
                        .map(|n| if n == 1 { entry.name.clone() } else { format!("{} {n}", entry.name) })
                        .find(|n| library.index_of(n).is_none())
                        .unwrap_or_default();
                    library.save(&name, entry.pose.clone()).map_err(|e| e.to_string())?;
                }
                let added = imported.len();
                let plural = if added == 1 { "" } else { "s" };
                let message = match note {
                    Some(note) => format!("Imported {added} expression{plural}: {note}."),
                    None => format!("Imported {added} expression{plural}."),
                };
                Ok((library, message))
            });
            Some(match merged {
                Ok((library, message)) => {
                    face.library = library;
                    app.save_library();
                    Ok(message)
                }
                Err(e) => Err(e),
            })
        })?;
        finish(result.map_err(|e| format!("Could not import the pose library: {e}")))
    }

    /// Draws the expressions at `indices` one by one from the front and calls
    /// `draw(index, canvas)` while each is on the canvas (the page copies it into a thumbnail),
    /// then draws the current pose again. Nothing of it is presented: the page shows the pose.
    pub fn library_thumbnails(&self, indices: &[u32], draw: &js_sys::Function) -> Result<(), JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_ref()?;
            let poses: Vec<(u32, Vec<glam::DVec3>)> = indices
                .iter()
                .filter_map(|&i| {
                    let entry = face.library.get(i as usize).ok()?;
                    // A pose naming an unknown handle cannot be drawn; its thumbnail stays blank.
                    Some((i, face.doc.rig().deform(&entry.pose).ok()?))
                })
                .collect();
            let canvas = app.stage.gpu.canvas.clone();
            let color_mode = !matches!(app.view, View::Skin);
            app.stage.renderer.set_color_mode(false);
            app.stage.renderer.set_lines_visible(false);
            let mut failed = None;
            for (i, welded) in &poses {
                app.draw_posed(welded, &mut || {
                    if let Err(e) = draw.call2(&JsValue::NULL, &JsValue::from(*i), &canvas) {
                        failed.get_or_insert(e);
                    }
                });
            }
            app.stage.renderer.set_color_mode(color_mode);
            app.stage.renderer.set_lines_visible(app.cage_visible);
            if let Some(face) = &app.face {
                let _ = app.stage.renderer.update_positions(&app.stage.gpu.queue, face.positions());
            }
            app.render();
            Some(failed)
        })?;
        result.map_or(Ok(()), Err)
    }
}

impl WebHandle {
    /// Runs a library edit of the open face and autosaves the library; a refused edit shows
    /// its message and changes nothing.
    fn library_edit<R>(&self, f: impl FnOnce(&mut OpenFace) -> Result<R, String>) -> Result<R, JsValue> {
        let result = self.with_face(|app| {
            let out = f(app.face.as_mut()?);
            if out.is_ok() {
                app.save_library();
            }
            Some(out)
        })?;
        finish(result)
    }

    /// Runs a blend-slider step on the open face's library and document, then redraws.
    fn blend_edit<R>(
        &self,
        f: impl FnOnce(&mut Library, &mut fatpad_editor::Document) -> Result<R, fatpad_editor::EditError>,
    ) -> Result<R, JsValue> {
        let result = self.with_face(|app| {
            let face = app.face.as_mut()?;
            let out = f(&mut face.library, &mut face.doc);
            app.pose_changed();
            Some(out.map_err(|e| format!("Could not blend the expression: {e}")))
        })?;
        finish(result)
    }
}
