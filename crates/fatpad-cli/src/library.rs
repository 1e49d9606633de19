//! `fatpad library`: a pose library (JSON, `docs/library-format.md`) exported as one
//! `.glb` — the rig file with each expression a named morph target and a named
//! animation (`fatpad_gltf::write_library_glb`, the function the page calls too).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

/// Arguments of `fatpad library`.
#[derive(clap::Args, Debug, Clone)]
pub struct LibraryArgs {
    /// Rig file made by `fatpad bake`.
    pub rig: PathBuf,
    /// Pose library JSON (`{"fatpadLibrary": 1, "rig": {...}, "poses": [...]}`).
    #[arg(long, value_name = "L.json", required_unless_present = "poses")]
    pub library: Option<PathBuf>,
    /// An expression from a pose file, `NAME=POSE.json`, added after the library's; repeatable.
    #[arg(long = "pose", value_name = "NAME=POSE.json")]
    pub poses: Vec<String>,
    /// Output .glb.
    #[arg(short, long, value_name = "OUT.glb")]
    pub output: PathBuf,
    /// Also write the library (with the --pose expressions) as JSON.
    #[arg(long, value_name = "L.json")]
    pub save_library: Option<PathBuf>,
}

/// Runs `fatpad library`.
pub fn run(args: &LibraryArgs, out: &mut impl std::io::Write) -> Result<()> {
    let input = crate::output::read_rig_input(&args.rig)?;
    let mut library = match &args.library {
        Some(path) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            fatpad_gltf::PoseLibrary::from_json(&text).with_context(|| format!("in {}", path.display()))?
        }
        None => fatpad_gltf::PoseLibrary::new(&input.rig),
    };
    for arg in &args.poses {
        let Some((name, path)) = arg.split_once('=').filter(|(n, p)| !n.trim().is_empty() && !p.is_empty())
        else {
            bail!("--pose expects NAME=POSE.json, got {arg:?}");
        };
        if library.get(name).is_some() {
            bail!("two expressions are named {name:?}");
        }
        let pose = crate::read_pose(std::path::Path::new(path), &input.rig)?;
        library.poses.push(fatpad_gltf::NamedPose { name: name.to_string(), pose });
    }
    if let Some(path) = &args.save_library {
        std::fs::write(path, library.to_json())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let written =
        fatpad_gltf::library::write_library_document(&input.document, &input.face, &input.rig, &library)
            .with_context(|| format!("cannot export the library with {}", args.rig.display()))?;
    crate::output::warn_dropped(&written.dropped_extensions);
    std::fs::write(&args.output, &written.glb)
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    let how = match written.matched {
        fatpad_gltf::RigMatch::Same => "",
        fatpad_gltf::RigMatch::ByHandleName => {
            " (made on another face with the same handles: applied by handle name)"
        }
    };
    writeln!(
        out,
        "{}: {} expressions as morph targets and animations, {} bytes{how}",
        args.output.display(),
        library.poses.len(),
        written.glb.len()
    )?;
    Ok(())
}
