//! `fatpad expression`: a rig's face with a weighted mix of its reference
//! expressions (the morph targets `fatpad face` stores and `fatpad bake` carries).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use fatpad_core::DVec3;
use fatpad_gltf::rig::RiggedFace;

/// Arguments of `fatpad expression`.
#[derive(clap::Args, Debug, Clone)]
pub struct ExpressionArgs {
    /// Rig file made by `fatpad bake` (its face carries the expression units).
    pub rig: PathBuf,
    /// An expression unit and its weight, `NAME=WEIGHT` (e.g. `mouthSmileLeft=1`); repeatable, summed.
    #[arg(long = "unit", value_name = "NAME=WEIGHT", required = true, value_parser = parse_unit_arg)]
    pub units: Vec<(String, f64)>,
    /// Output (.glb, .gltf or .obj), in the rig face's file vertex order; glTF keeps all
    /// of the rig file (materials, names, the units as morph targets).
    #[arg(short, long, value_name = "TARGET.(obj|glb)")]
    pub output: PathBuf,
}

/// Parses `NAME=WEIGHT`.
pub fn parse_unit_arg(arg: &str) -> Result<(String, f64), String> {
    let (name, weight) = arg.rsplit_once('=').ok_or_else(|| format!("expected NAME=WEIGHT, got {arg:?}"))?;
    let weight: f64 = weight.parse().map_err(|e| format!("weight {weight:?} in {arg:?}: {e}"))?;
    if name.is_empty() || !weight.is_finite() {
        return Err(format!("expected NAME=WEIGHT with a finite weight, got {arg:?}"));
    }
    Ok((name.to_string(), weight))
}

/// The face's render positions with `Σ weight × unit` added.
pub fn mix(face: &RiggedFace, units: &[(String, f64)], rig_path: &Path) -> Result<Vec<DVec3>> {
    let mut positions = face.positions.clone();
    for (name, weight) in units {
        let Some((_, offsets)) = face.targets.iter().find(|(n, _)| n == name) else {
            if face.targets.is_empty() {
                bail!(
                    "{} has no expression units (bake a face made by `fatpad face`, which stores them)",
                    rig_path.display()
                );
            }
            let some: Vec<&str> = face.targets.iter().take(6).map(|(n, _)| n.as_str()).collect();
            bail!(
                "no expression unit named `{name}` in {}: it has {} ({}, …)",
                rig_path.display(),
                face.targets.len(),
                some.join(", ")
            );
        };
        for (p, d) in positions.iter_mut().zip(offsets) {
            *p += *d * *weight;
        }
    }
    Ok(positions)
}

/// Runs `fatpad expression`.
pub fn run(args: &ExpressionArgs) -> Result<()> {
    let input = crate::output::read_rig_input(&args.rig)?;
    let positions = mix(&input.face, &args.units, &args.rig)?;
    let mut welded = input.rig.rest.clone();
    for (r, &w) in input.face.render_to_welded.iter().enumerate() {
        welded[w as usize] = positions[r];
    }
    crate::output::write_posed(&args.output, &input, &welded, None)
}
