//! A mesh as its file shows it: the default morph weights (`mesh.weights`) applied.
//! A reference face or fit target saved with an expression dialled in
//! (`fatpad pose --as-target`, a pose library export, any DCC tool) is read as that
//! expression, not as its rest face.

#[cfg(not(target_arch = "wasm32"))]
use std::path::Path;

use crate::rig::{read_targets, RigFileError};
use crate::{GltfAsset, ImportedMesh};

/// Adds `Σ w_i · target_i` to the file (= render) positions of `mesh`, mesh
/// `index` of `asset`, for its non-zero default weights, and updates the welded
/// positions (each welded vertex takes its first file vertex's). Returns how many
/// weights were applied. OBJ meshes and meshes without weights are unchanged.
pub fn apply_default_weights(
    asset: &GltfAsset<'_>,
    index: usize,
    mesh: &mut ImportedMesh,
) -> Result<usize, RigFileError> {
    let Some(weights) = asset.root().meshes.get(index).and_then(|m| m.weights.clone()) else { return Ok(0) };
    if weights.iter().all(|&w| w == 0.0) {
        return Ok(0);
    }
    let count = mesh.file_positions.len();
    let targets = read_targets(asset, index, mesh.extras.as_ref(), count)?;
    let mut applied = 0;
    for ((_, deltas), &w) in targets.iter().zip(&weights) {
        if w == 0.0 || !w.is_finite() {
            continue;
        }
        applied += 1;
        for (p, d) in mesh.file_positions.iter_mut().zip(deltas) {
            *p += *d * f64::from(w);
        }
    }
    let mut done = vec![false; mesh.welded.mesh.positions.len()];
    for (f, &w) in mesh.welded.original_to_welded.iter().enumerate() {
        if let Some(seen) = done.get_mut(w as usize) {
            if !*seen {
                *seen = true;
                mesh.welded.mesh.positions[w as usize] = mesh.file_positions[f];
            }
        }
    }
    Ok(applied)
}

/// [`crate::load_mesh`] with the first mesh's default morph weights applied
/// ([`apply_default_weights`]).
#[cfg(not(target_arch = "wasm32"))]
pub fn load_mesh_weighted(path: &Path) -> Result<ImportedMesh, RigFileError> {
    let mut mesh = crate::load_mesh(path)?;
    if mesh.format == crate::MeshFormat::Obj {
        return Ok(mesh);
    }
    let bytes =
        std::fs::read(path).map_err(|source| crate::ImportError::Io { path: path.to_owned(), source })?;
    let base = path.parent().map(Path::to_owned).unwrap_or_default();
    let resolve = |uri: &str| crate::file_resolver(&base, uri);
    let asset = GltfAsset::parse(&bytes, &resolve)?;
    apply_default_weights(&asset, 0, &mut mesh)?;
    Ok(mesh)
}
