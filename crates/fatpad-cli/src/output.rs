//! Reading a rig file with its whole document, and writing faces posed from it
//! (`fatpad pose`, `expression`, `fit -o`): `.glb`/`.gltf` through fatpad-gltf's
//! lossless writer, `.obj` as bare render vertices.

use std::path::Path;

use anyhow::{bail, Context, Result};
use fatpad_core::rig::Rig;
use fatpad_core::DVec3;
use fatpad_gltf::rig::RiggedFace;
use fatpad_gltf::{PosedAs, SourceDocument};

/// A rig file: its document (kept in what is written from it), face and rig.
pub struct RigInput {
    /// The whole document.
    pub document: SourceDocument,
    /// The face as the rig reads it (render vertices, targets).
    pub face: RiggedFace,
    /// The rig.
    pub rig: Rig,
}

/// Reads a rig file (`fatpad bake`, `fatpad library`, a pose written `--as-target`).
pub fn read_rig_input(path: &Path) -> Result<RigInput> {
    let bytes = fatpad_gltf::read_model_file(path)?;
    // External buffers of a .gltf rig resolve inside its folder (the resource policy).
    let base = path.parent().map(Path::to_owned).unwrap_or_default();
    let resolve = |uri: &str| fatpad_gltf::file_resolver(&base, uri);
    let (face, rig) = fatpad_gltf::rig::read_rig(&bytes, &resolve)
        .with_context(|| format!("cannot read the rig of {}", path.display()))?;
    let document =
        SourceDocument::parse(&bytes, &resolve).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(RigInput { document, face, rig })
}

/// Says on stderr which extensions of the source were left out.
pub fn warn_dropped(dropped: &[String]) {
    if !dropped.is_empty() {
        eprintln!(
            "fatpad: note: left out extensions this version cannot keep safely: {}",
            dropped.join(", ")
        );
    }
}

/// Writes the face of `input` posed at `welded` (its welded vertices) to `output` by
/// extension: `.glb`, `.gltf` (buffer embedded) — the rig file's document with the
/// pose baked in, or added as the morph target `as_target` — or `.obj`.
pub fn write_posed(output: &Path, input: &RigInput, welded: &[DVec3], as_target: Option<&str>) -> Result<()> {
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let bytes = match ext.as_str() {
        "obj" => {
            if as_target.is_some() {
                bail!("--as-target needs a .glb or .gltf output (an OBJ has no morph targets)");
            }
            let positions: Vec<DVec3> = input
                .face
                .render_to_welded
                .iter()
                .map(|&w| welded.get(w as usize).copied().unwrap_or(DVec3::ZERO))
                .collect();
            fatpad_gltf::write_obj(&positions, &input.face.triangles).into_bytes()
        }
        "glb" | "gltf" => {
            let how = match as_target {
                Some(name) if name.trim().is_empty() => bail!("--as-target needs a non-empty name"),
                Some(name) => PosedAs::Target(name.to_string()),
                None => PosedAs::Baked,
            };
            let written =
                fatpad_gltf::write_posed_glb(&input.document, &input.face, &input.rig, welded, &how)?;
            warn_dropped(&written.dropped_extensions);
            if ext == "gltf" {
                fatpad_gltf::document::glb_to_embedded_gltf(&written.glb)?.into_bytes()
            } else {
                written.glb
            }
        }
        _ => bail!("output {} must end in .glb, .gltf or .obj", output.display()),
    };
    std::fs::write(output, bytes).with_context(|| format!("cannot write {}", output.display()))
}
