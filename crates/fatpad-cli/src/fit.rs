//! `fatpad fit`: the handle offsets whose deformed face is closest to a target
//! expression of the same topology, with Fat Pad cages or with one plain GC cage
//! (the objective side of the paper's evaluation; the algorithm is
//! `fatpad_core::fit`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use fatpad_core::deformer::{Deformer, Mode};
use fatpad_core::fit::{fit_pose, FitParams};
use fatpad_core::rig::Rig;
use fatpad_core::DVec3;
use fatpad_gltf::rig::RiggedFace;

/// Arguments of `fatpad fit`.
#[derive(clap::Args, Debug, Clone)]
pub struct FitArgs {
    /// Rig file made by `fatpad bake`.
    pub rig: PathBuf,
    /// Target face (.obj or .glb) of the rig face's topology: its file vertices in
    /// the rig face's file vertex order (as `fatpad expression` and `fatpad pose` write),
    /// or its welded vertices in the rig's order.
    #[arg(long, value_name = "TARGET.(obj|glb)")]
    pub target: PathBuf,
    /// `fatpad`: Fat Pad cages; `gc`: the paper's baseline, one plain Green-coordinate cage.
    #[arg(long, default_value = "fatpad", value_parser = crate::mode_arg())]
    pub mode: Mode,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also write the fitted face (.glb, .gltf or .obj, the rig face's file vertex order).
    #[arg(short, long, value_name = "FIT.(obj|glb)")]
    pub output: Option<PathBuf>,
    /// Tikhonov weight on the offsets (larger keeps cage moves small; see `FitParams`).
    #[arg(long, default_value_t = FitParams::default().tikhonov)]
    pub tikhonov: f64,
}

/// The target's vertices in the rig's welded order.
pub(crate) fn target_welded(face: &RiggedFace, rig: &Rig, path: &Path) -> Result<Vec<DVec3>> {
    let target =
        fatpad_gltf::load_mesh_weighted(path).with_context(|| format!("cannot read {}", path.display()))?;
    let file = &target.file_positions;
    if file.len() == face.render_to_welded.len() {
        let mut welded = rig.rest.clone();
        let mut seen = vec![false; welded.len()];
        for (r, &w) in face.render_to_welded.iter().enumerate() {
            if !std::mem::replace(&mut seen[w as usize], true) {
                welded[w as usize] = file[r];
            }
        }
        Ok(welded)
    } else if file.len() == rig.rest.len() {
        Ok(file.clone())
    } else {
        bail!(
            "target has {} vertices, the rig's face has {} ({} welded)",
            file.len(),
            face.render_to_welded.len(),
            rig.rest.len()
        )
    }
}

/// Runs `fatpad fit`.
pub fn run(args: &FitArgs, out: &mut impl std::io::Write) -> Result<()> {
    let input = crate::output::read_rig_input(&args.rig)?;
    let (face, rig) = (&input.face, &input.rig);
    let target = target_welded(face, rig, &args.target)?;
    let setup = Instant::now();
    let gc = crate::baseline(rig, face, args.mode)?;
    let setup_seconds = setup.elapsed().as_secs_f64();
    let deformer = Deformer::new(args.mode, gc.as_ref());
    let started = Instant::now();
    if !(args.tikhonov.is_finite() && args.tikhonov >= 0.0) {
        anyhow::bail!("--tikhonov must be a non-negative number, got {}", args.tikhonov);
    }
    let params = FitParams { tikhonov: args.tikhonov, ..FitParams::default() };
    let fit = fit_pose(rig, &target, deformer, &params)?;
    let seconds = started.elapsed().as_secs_f64();
    let mode = args.mode.name();
    if let Some(output) = &args.output {
        crate::output::write_posed(output, &input, &fit.positions, None)?;
    }
    let handles: serde_json::Map<String, serde_json::Value> =
        fit.pose.offsets.iter().map(|(name, d)| (name.clone(), serde_json::json!(d.to_array()))).collect();
    if args.json {
        let v = serde_json::json!({
            "rig": args.rig.display().to_string(),
            "target": args.target.display().to_string(),
            "mode": mode,
            "rms_hausdorff": fit.hausdorff.rms,
            "max_hausdorff": fit.hausdorff.max,
            "vertex_rms": fit.vertex_rms,
            "rest_rms_hausdorff": fit.rest_hausdorff.rms,
            "rest_max_hausdorff": fit.rest_hausdorff.max,
            "rest_vertex_rms": fit.rest_vertex_rms,
            "unreachable_vertex_rms": fit.unreachable_vertex_rms,
            "active_handles": fit.active.iter().map(|&h| rig.handles[h].name.as_str()).collect::<Vec<_>>(),
            "iterations": fit.iterations,
            "seconds": seconds,
            "setup_seconds": setup_seconds,
            "pose": {"handles": handles},
        });
        writeln!(out, "{v}")?;
    } else {
        writeln!(out, "mode           {mode}")?;
        writeln!(
            out,
            "hausdorff      rms {} max {} m (rest face: rms {} max {})",
            fit.hausdorff.rms, fit.hausdorff.max, fit.rest_hausdorff.rms, fit.rest_hausdorff.max
        )?;
        writeln!(
            out,
            "vertex rms     {} m (rest face: {}; out of the fitted handles' reach: {})",
            fit.vertex_rms, fit.rest_vertex_rms, fit.unreachable_vertex_rms
        )?;
        writeln!(out, "handles        {} fitted, {} moved", fit.active.len(), fit.pose.offsets.len())?;
        writeln!(out, "iterations     {}", fit.iterations)?;
        writeln!(out, "seconds        {seconds} (setup {setup_seconds})")?;
        writeln!(out, "pose           {}", serde_json::json!({"handles": handles}))?;
    }
    Ok(())
}
