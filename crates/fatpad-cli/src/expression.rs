//! `fatpad expression`: a rig's face with a weighted mix of its reference
//! expressions (the morph targets `fatpad face` stores and `fatpad bake` carries).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use fatpad_core::combinations::{Combination, COMBINATIONS};
use fatpad_core::DVec3;
use fatpad_gltf::rig::RiggedFace;

/// Arguments of `fatpad expression`.
#[derive(clap::Args, Debug, Clone)]
pub struct ExpressionArgs {
    /// Rig file made by `fatpad bake` (its face carries the expression units).
    pub rig: PathBuf,
    /// An expression unit and its weight, `NAME=WEIGHT` (e.g. `mouthSmileLeft=1`); repeatable, summed.
    #[arg(long = "unit", value_name = "NAME=WEIGHT", required_unless_present = "combination", value_parser = parse_unit_arg)]
    pub units: Vec<(String, f64)>,
    /// One of the evaluation's FACS combinations by id (`fatpad combinations` lists them),
    /// added to the `--unit` mix.
    #[arg(long, value_name = "ID")]
    pub combination: Option<String>,
    /// Output (.glb, .gltf or .obj), in the rig face's file vertex order; glTF keeps all
    /// of the rig file (materials, names, the units as morph targets).
    #[arg(short, long, value_name = "TARGET.(obj|glb)")]
    pub output: PathBuf,
}

/// Parses `NAME=WEIGHT`.
pub fn parse_unit_arg(arg: &str) -> Result<(String, f64), String> {
    crate::face::parse_weighted(arg, "NAME").map(|(name, weight)| (name.to_string(), weight))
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
    let mut units = args.units.clone();
    if let Some(id) = &args.combination {
        let Some(c) = Combination::find(id) else {
            let ids: Vec<&str> = COMBINATIONS.iter().map(|c| c.id).collect();
            bail!("no combination `{id}`: there are {}", ids.join(", "));
        };
        units.extend(c.units());
    }
    let input = crate::output::read_rig_input(&args.rig)?;
    let positions = mix(&input.face, &units, &args.rig)?;
    let mut welded = input.rig.rest.clone();
    for (r, &w) in input.face.render_to_welded.iter().enumerate() {
        welded[w as usize] = positions[r];
    }
    crate::output::write_posed(&args.output, &input, &welded, None)
}

/// `fatpad combinations`: the evaluation's FACS combinations, one line each
/// (`id<TAB>label<TAB>unit=weight ...`), or one JSON array of `{id, label, mix: [[unit, weight], ...]}`.
pub fn list_combinations(json: bool, out: &mut impl std::io::Write) -> Result<()> {
    if json {
        let list: Vec<serde_json::Value> = COMBINATIONS
            .iter()
            .map(|c| {
                let mix: Vec<serde_json::Value> =
                    c.mix.iter().map(|&(n, w)| serde_json::json!([n, w])).collect();
                serde_json::json!({"id": c.id, "label": c.label, "mix": mix})
            })
            .collect();
        writeln!(out, "{}", serde_json::Value::Array(list))?;
    } else {
        for c in COMBINATIONS {
            let mix: Vec<String> = c.mix.iter().map(|(n, w)| format!("{n}={w}")).collect();
            writeln!(out, "{}\t{}\t{}", c.id, c.label, mix.join(" "))?;
        }
    }
    Ok(())
}
