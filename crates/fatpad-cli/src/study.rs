//! `fatpad study`: the paper's user study replayed by a scripted person — grab the
//! handle farthest from its place on the reference, drag it there with the editor's
//! direct manipulation, undo if the face got farther away (`fatpad_core::study`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use fatpad_core::deformer::{Deformer, Mode};
use fatpad_core::rig::Pose;
use fatpad_core::study::{run_study, StudyParams};
use fatpad_core::{DVec3, TriMesh};

/// Arguments of `fatpad study`.
#[derive(clap::Args, Debug, Clone)]
pub struct StudyArgs {
    /// Rig file made by `fatpad bake`.
    pub rig: PathBuf,
    /// Reference face (.obj or .glb) of the rig face's topology, as for `fatpad fit`.
    #[arg(long, value_name = "TARGET.(obj|glb)")]
    pub target: PathBuf,
    /// `fatpad`: Fat Pad cages; `gc`: the paper's baseline, one plain Green-coordinate cage.
    #[arg(long, default_value = "fatpad", value_parser = crate::mode_arg())]
    pub mode: Mode,
    /// Drags at most (kept and undone together).
    #[arg(long, default_value_t = StudyParams::default().drags)]
    pub drags: usize,
    /// Candidate rig (docs/rig-candidates.md): every Fat Pad handle moves the cage
    /// vertices within this radius of its own (metres), by a smooth share of its offset
    /// (`Rig::with_reach`). 0, the default: the paper's one cage vertex per handle.
    /// Plain GC is unchanged. The printed pose is in that rig's offsets: `fatpad pose`
    /// (the rig as baked) gives another face for it.
    #[arg(long, value_name = "METRES", default_value_t = 0.0)]
    pub reach: f64,
    /// Candidate rig (docs/design.md, "The jaw"): give a rig that has no jaw one, built
    /// from the template's landmarks (`Rig::with_jaw`); the scripted person may grab it
    /// like a handle (its skin point is the chin). A rig that has a jaw keeps its own.
    #[arg(long)]
    pub jaw: bool,
    /// With --jaw: the band over which the jaw weight falls toward the upper-face pads
    /// (metres along the mesh; `JawSpec::band`).
    #[arg(long, value_name = "METRES", default_value_t = fatpad_core::rig::JawSpec::BAND)]
    pub jaw_band: f64,
    /// With --jaw: the band toward the vertices in no pad (throat, neck; `JawSpec::neck_band`).
    #[arg(long, value_name = "METRES", default_value_t = fatpad_core::rig::JawSpec::NECK_BAND)]
    pub jaw_neck_band: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also write the final face (.obj or .glb, the rig face's file vertex order).
    #[arg(short, long, value_name = "OUT.(obj|glb)")]
    pub output: Option<PathBuf>,
}

fn pose_json(pose: &Pose) -> serde_json::Value {
    let handles: serde_json::Map<String, serde_json::Value> =
        pose.offsets.iter().map(|(name, d)| (name.clone(), serde_json::json!(d.to_array()))).collect();
    serde_json::json!({ "handles": handles })
}

/// Runs `fatpad study`.
pub fn run(args: &StudyArgs, out: &mut impl std::io::Write) -> Result<()> {
    if args.drags > StudyParams::MAX_DRAGS {
        bail!("--drags {} is more than {}", args.drags, StudyParams::MAX_DRAGS);
    }
    let (face, rig) = crate::load_rig(&args.rig)?;
    let mut rig = rig.with_reach(&fatpad_core::rig::ReachParams { radius: args.reach })?;
    if args.jaw && rig.jaw.is_none() {
        let base =
            face.base_vertex.as_deref().context("the rig file has no base.obj vertex map for the jaw")?;
        let spec = fatpad_core::rig::JawSpec {
            band: args.jaw_band,
            neck_band: args.jaw_neck_band,
            ..crate::bake::jaw_spec(&rig, base, &face.render_to_welded)?
        };
        rig = rig.with_jaw(&spec)?;
    }
    let target = crate::fit::target_welded(&face, &rig, &args.target)?;
    let gc = crate::baseline(&rig, &face, args.mode)?;
    let deformer = Deformer::new(args.mode, gc.as_ref());
    let started = Instant::now();
    let params = StudyParams { drags: args.drags, ..StudyParams::default() };
    let study = run_study(&rig, &target, deformer, &params)?;
    let seconds = started.elapsed().as_secs_f64();
    let mode = args.mode.name();
    if let Some(output) = &args.output {
        let normals = TriMesh::new(study.positions.clone(), rig.triangles.clone()).vertex_normals();
        let positions: Vec<DVec3> =
            face.render_to_welded.iter().map(|&w| study.positions[w as usize]).collect();
        let normals = face.render_to_welded.iter().map(|&w| normals[w as usize]).collect();
        crate::write_mesh(output, &positions, &face.triangles, Some(normals), face.uvs.clone())?;
    }
    let kept = study.drags.iter().filter(|d| d.kept).count();
    if args.json {
        let curve: Vec<serde_json::Value> = study
            .drags
            .iter()
            .enumerate()
            .map(|(k, d)| {
                serde_json::json!({
                    "drag": k + 1,
                    "handle": rig.grab_name(d.handle),
                    "distance": d.distance,
                    "residual": d.residual,
                    "tried_rms_hausdorff": d.tried_rms,
                    "kept": d.kept,
                    "rms_hausdorff": d.rms,
                    "max_hausdorff": d.max,
                    "undos": d.undos,
                    "pose": pose_json(&d.pose),
                })
            })
            .collect();
        let v = serde_json::json!({
            "rig": args.rig.display().to_string(),
            "target": args.target.display().to_string(),
            "mode": mode,
            "drags_asked": args.drags,
            "reach": args.reach,
            "jaw": rig.jaw.is_some(),
            "rest_rms_hausdorff": study.rest.rms,
            "rest_max_hausdorff": study.rest.max,
            "curve": curve,
            "drags": study.drags.len(),
            "kept": kept,
            "undos": study.undos,
            "stopped_early": study.stopped_early,
            "rms_hausdorff": study.hausdorff.rms,
            "max_hausdorff": study.hausdorff.max,
            "seconds": seconds,
            "pose": pose_json(&study.pose),
        });
        writeln!(out, "{v}")?;
    } else {
        writeln!(out, "mode           {mode}")?;
        writeln!(out, "rest           rms {} max {} m", study.rest.rms, study.rest.max)?;
        for (k, d) in study.drags.iter().enumerate() {
            writeln!(
                out,
                "drag {:<4} {:<28} {:<5} rms {} max {} undos {}",
                k + 1,
                rig.grab_name(d.handle),
                if d.kept { "kept" } else { "undo" },
                d.rms,
                d.max,
                d.undos
            )?;
        }
        writeln!(out, "hausdorff      rms {} max {} m", study.hausdorff.rms, study.hausdorff.max)?;
        writeln!(
            out,
            "drags          {} ({kept} kept, {} undone){}",
            study.drags.len(),
            study.undos,
            if study.stopped_early { ", stopped early: nothing left worth a drag" } else { "" }
        )?;
        writeln!(out, "seconds        {seconds}")?;
        writeln!(out, "pose           {}", pose_json(&study.pose))?;
    }
    Ok(())
}
