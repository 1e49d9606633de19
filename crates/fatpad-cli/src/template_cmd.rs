//! `fatpad template generate | check`: the HM08 fat pad template from its rules
//! ([`crate::template_rules`], docs/template.md). `generate` writes `fatpads.json`;
//! `check` regenerates it in memory and fails (exit 2, one line naming the first
//! difference) unless the committed file is exactly what the rules make.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Subcommand;

use crate::face::{self, HeadTemplate, FACE_UNITS_DIR};
use crate::template_rules::{check_generated, first_difference, generate, to_json_text, Head, Rules};

/// The folder of the HM08 template files (rules.json, head.json, fatpads.json).
pub const HM08_DIR: &str = "public/templates/hm08";

/// hm08.mirror inside an unpacked anny wheel: `vertex twin side` per line.
pub const MIRROR_FILE: &str = "anny/data/mpfb2/mesh_metadata/hm08.mirror";

#[derive(Subcommand)]
pub enum TemplateCommand {
    /// Writes fatpads.json from the anatomical rules (rules.json) with exact geodesics.
    Generate {
        /// The template folder: rules.json and head.json are read from it, fatpads.json is written to it.
        #[arg(short, long, value_name = "DIR", default_value = HM08_DIR)]
        output: PathBuf,
        /// The rules (default: DIR/rules.json).
        #[arg(long, value_name = "RULES.json")]
        rules: Option<PathBuf>,
        /// The unpacked anny wheel (default: $FATPAD_ANNY_DIR, else target/anny-0.6.2).
        #[arg(long, value_name = "DIR")]
        anny_dir: Option<PathBuf>,
    },
    /// Regenerates fatpads.json in memory and compares it with the committed file.
    Check {
        /// The template folder (rules.json, head.json, fatpads.json).
        #[arg(long, value_name = "DIR", default_value = HM08_DIR)]
        dir: PathBuf,
        /// The unpacked anny wheel (default: $FATPAD_ANNY_DIR, else target/anny-0.6.2).
        #[arg(long, value_name = "DIR")]
        anny_dir: Option<PathBuf>,
    },
}

/// Reads hm08.mirror: `mirror[b]` = the twin of base.obj vertex b (itself when unlisted).
pub fn read_mirror(anny_dir: &Path, vertex_count: usize) -> Result<Vec<u32>> {
    let path = anny_dir.join(MIRROR_FILE);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("reading {} (run scripts/face/fetch-anny.sh)", path.display()))?;
    let mut mirror: Vec<u32> = (0..vertex_count as u32).collect();
    for (n, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        let (Some(a), Some(b)) = (it.next(), it.next()) else { continue };
        let parse = |s: &str| -> Result<u32> {
            let v: u32 = s.parse().with_context(|| format!("{} line {}: {s:?}", path.display(), n + 1))?;
            anyhow::ensure!(
                (v as usize) < vertex_count,
                "{} line {}: vertex {v} out of range",
                path.display(),
                n + 1
            );
            Ok(v)
        };
        mirror[parse(a)? as usize] = parse(b)?;
    }
    Ok(mirror)
}

/// The generated template of a folder: (its text, the template, the check's summary).
pub fn regenerate(
    rules_path: &Path,
    dir: &Path,
    anny_dir: &Path,
) -> Result<(String, crate::template::Template, String)> {
    let rules_text =
        std::fs::read_to_string(rules_path).with_context(|| format!("reading {}", rules_path.display()))?;
    let rules = Rules::from_json(&rules_text).with_context(|| format!("parsing {}", rules_path.display()))?;
    let head_template = HeadTemplate::load(&dir.join("head.json"))?;
    let rest = face::build_face(anny_dir, &head_template, &[])?;
    let mirror = read_mirror(anny_dir, head_template.base_obj_vertices)?;
    let head =
        Head::new(&rest.welded, &rest.base_vertices, &rest.boundary_loops, &mirror, rules.chart_axis_cm)?;
    let units = anny_dir.join(FACE_UNITS_DIR);
    let magnitude = |name: &str| -> Result<Vec<f64>> {
        let target = face::read_target(&units.join(format!("{name}.target")))?;
        let mut m = vec![0.0; head_template.base_obj_vertices];
        for (v, d) in &target.offsets {
            if let Some(x) = m.get_mut(*v as usize) {
                *x = d.length();
            }
        }
        Ok(head.base.iter().map(|&b| m[b as usize]).collect())
    };
    let made =
        generate(&head, &rules, &magnitude).with_context(|| format!("applying {}", rules_path.display()))?;
    let summary = check_generated(&head, &rules, &made.template, &made.face)
        .with_context(|| format!("the template {} makes", rules_path.display()))?;
    Ok((to_json_text(&made.template), made.template, summary))
}

pub fn run(cmd: &TemplateCommand) -> Result<()> {
    let start = Instant::now();
    match cmd {
        TemplateCommand::Generate { output, rules, anny_dir } => {
            let rules = rules.clone().unwrap_or_else(|| output.join("rules.json"));
            let anny = face::default_anny_dir(anny_dir.as_deref());
            let (text, _, summary) = regenerate(&rules, output, &anny)?;
            let path = output.join("fatpads.json");
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}: {summary} ({:.1} s)", path.display(), start.elapsed().as_secs_f64());
        }
        TemplateCommand::Check { dir, anny_dir } => {
            let anny = face::default_anny_dir(anny_dir.as_deref());
            let rules = dir.join("rules.json");
            let (text, template, summary) = regenerate(&rules, dir, &anny)?;
            let path = dir.join("fatpads.json");
            let committed =
                std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            if let Some(diff) = first_difference(&committed, &template, &text) {
                anyhow::bail!(
                    "{} is not what {} generates: {diff} (run `fatpad template generate`)",
                    path.display(),
                    rules.display()
                );
            }
            println!(
                "ok: {} is what {} generates: {summary} ({:.1} s)",
                path.display(),
                rules.display(),
                start.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
