//! `fatpad arkit`: the closest mix of a rig's expression units (its morph targets,
//! the 52 ARKit-style face units on the default face) to a pose, weights in [0, 1]
//! (`fatpad_core::arkit`), with the residual in millimetres.

use std::path::PathBuf;

use anyhow::{bail, Result};
use fatpad_core::arkit::{fit_units, UnitFitParams};
use fatpad_core::deformer::Deformer;
use fatpad_core::fit::{fit_pose, FitParams};
use fatpad_core::DVec3;

/// Arguments of `fatpad arkit`.
#[derive(clap::Args, Debug, Clone)]
pub struct ArkitArgs {
    /// Rig file made by `fatpad bake` (its morph targets are the units).
    pub rig: PathBuf,
    /// Pose JSON: `{"handles": {"NAME": [dx, dy, dz], ...}}`.
    #[arg(long)]
    pub pose: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// The basis the pose is mixed from: `rig` (default), each unit as the rig's handles
    /// reproduce it (`fatpad fit` of the unit, deformed), so a pose fitted to a mix of
    /// units gives back that mix; `raw`, the morph targets themselves.
    #[arg(long, value_enum, default_value_t = Basis::Rig)]
    pub basis: Basis,
}

/// `fatpad arkit --basis`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Basis {
    /// Each unit as the rig reproduces it.
    Rig,
    /// The morph targets as stored.
    Raw,
}

/// Runs `fatpad arkit`.
pub fn run(args: &ArkitArgs, out: &mut impl std::io::Write) -> Result<()> {
    let input = crate::output::read_rig_input(&args.rig)?;
    let (face, rig) = (&input.face, &input.rig);
    if face.targets.is_empty() {
        bail!("{} has no expression units (morph targets) to mix", args.rig.display());
    }
    let pose = crate::read_pose(&args.pose, rig)?;
    let posed = rig.deform(&pose)?;
    // Welded vertices, each once (seams do not count twice): its first render vertex.
    let mut first = vec![usize::MAX; rig.rest.len()];
    for (r, &w) in face.render_to_welded.iter().enumerate().rev() {
        first[w as usize] = r;
    }
    let mut units: Vec<Vec<DVec3>> =
        face.targets.iter().map(|(_, d)| first.iter().map(|&r| d[r]).collect()).collect();
    if args.basis == Basis::Rig {
        // A pose can only move what the handles reach: compare it with what the handles
        // make of each unit (the fit is linear in its target up to the cage's normal
        // terms, so the fit of a mix is the mix of the fits).
        for unit in &mut units {
            if unit.iter().all(|d| *d == DVec3::ZERO) {
                continue;
            }
            let target: Vec<DVec3> = rig.rest.iter().zip(unit.iter()).map(|(p, d)| *p + *d).collect();
            let fit = fit_pose(rig, &target, Deformer::FatPad, &FitParams::default())?;
            *unit = fit.positions.iter().zip(&rig.rest).map(|(p, q)| *p - *q).collect();
        }
    }
    let target: Vec<DVec3> = posed.iter().zip(&rig.rest).map(|(p, q)| *p - *q).collect();
    let fit = fit_units(&units, &target, &UnitFitParams::default())?;
    let mm = |m: f64| m * 1000.0;
    if args.json {
        let weights: serde_json::Map<String, serde_json::Value> = face
            .targets
            .iter()
            .zip(&fit.weights)
            .map(|((n, _), w)| (n.clone(), serde_json::json!(w)))
            .collect();
        let v = serde_json::json!({
            "weights": weights,
            "residual_rms_mm": mm(fit.residual_rms),
            "residual_max_mm": mm(fit.residual_max),
            "pose_rms_mm": mm(fit.target_rms),
            "basis": match args.basis { Basis::Rig => "rig", Basis::Raw => "raw" },
        });
        writeln!(out, "{v}")?;
    } else {
        for ((name, _), w) in face.targets.iter().zip(&fit.weights) {
            writeln!(out, "{name} {w}")?;
        }
        writeln!(
            out,
            "residual rms {} mm, max {} mm (the pose moves the face by {} mm rms)",
            mm(fit.residual_rms),
            mm(fit.residual_max),
            mm(fit.target_rms)
        )?;
    }
    Ok(())
}
