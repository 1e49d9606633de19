//! `fatpad template generate | check`: the HM08 fat pad template from its rules
//! ([`crate::template_rules`], [`crate::head_rules`], docs/template.md). `generate`
//! writes `head.json` (the cut), `fatpads.json` (the pads) and `landmarks.json`; `check`
//! regenerates them in memory and fails (exit 2, one line naming the first difference)
//! unless each committed file is exactly what the rules make.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Subcommand;

use crate::face::{self, FACE_UNITS_DIR};
use crate::head_rules::{
    first_line_difference, generate_head, generate_landmarks, head_json_text, landmarks_json_text,
};
use crate::template_rules::{check_generated, first_difference, generate, to_json_text, Head, Rules};

/// The folder of the HM08 template files (rules.json, head.json, fatpads.json, landmarks.json).
pub const HM08_DIR: &str = "public/templates/hm08";

/// hm08.mirror inside an unpacked anny wheel: `vertex twin side` per line.
pub const MIRROR_FILE: &str = "anny/data/mpfb2/mesh_metadata/hm08.mirror";

#[derive(Subcommand)]
pub enum TemplateCommand {
    /// Writes head.json, fatpads.json and landmarks.json from the rules (rules.json), with exact geodesics.
    Generate {
        /// The template folder: rules.json is read from it, head.json, fatpads.json and landmarks.json written to it.
        #[arg(short, long, value_name = "DIR", default_value = HM08_DIR)]
        output: PathBuf,
        /// The rules (default: DIR/rules.json).
        #[arg(long, value_name = "RULES.json")]
        rules: Option<PathBuf>,
        /// The unpacked anny wheel (default: $FATPAD_ANNY_DIR, else target/anny-0.6.2).
        #[arg(long, value_name = "DIR")]
        anny_dir: Option<PathBuf>,
    },
    /// Regenerates head.json, fatpads.json and landmarks.json in memory and compares them with the committed files.
    Check {
        /// The template folder (rules.json, head.json, fatpads.json, landmarks.json).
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

/// The three generated files of a template folder, with the check's summary.
pub struct Generated {
    /// head.json's text.
    pub head: String,
    /// fatpads.json's text and the template it holds.
    pub fatpads: (String, crate::template::Template),
    /// landmarks.json's text.
    pub landmarks: String,
    /// What the checks of the generated template found, in words.
    pub summary: String,
}

/// Generates head.json, fatpads.json and landmarks.json from `rules_path` and the anny wheel.
pub fn regenerate(rules_path: &Path, anny_dir: &Path) -> Result<Generated> {
    let rules_text =
        std::fs::read_to_string(rules_path).with_context(|| format!("reading {}", rules_path.display()))?;
    let rules = Rules::from_json(&rules_text).with_context(|| format!("parsing {}", rules_path.display()))?;
    let obj = face::read_base_obj(anny_dir)?;
    let head_template = generate_head(&obj, anny_dir, &rules.head)
        .with_context(|| format!("applying the head rule of {}", rules_path.display()))?;
    let rest = face::assemble_face(&obj, &head_template, &[])?;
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
    let landmarks = generate_landmarks(&rest, &rules.landmarks)
        .with_context(|| format!("applying the landmark rules of {}", rules_path.display()))?;
    Ok(Generated {
        head: head_json_text(&head_template, &rules.head),
        fatpads: (to_json_text(&made.template), made.template),
        landmarks: landmarks_json_text(&landmarks, &rules.landmarks),
        summary,
    })
}

pub fn run(cmd: &TemplateCommand) -> Result<()> {
    let start = Instant::now();
    match cmd {
        TemplateCommand::Generate { output, rules, anny_dir } => {
            let rules = rules.clone().unwrap_or_else(|| output.join("rules.json"));
            let anny = face::default_anny_dir(anny_dir.as_deref());
            let made = regenerate(&rules, &anny)?;
            for (file, text) in [
                ("head.json", &made.head),
                ("fatpads.json", &made.fatpads.0),
                ("landmarks.json", &made.landmarks),
            ] {
                let path = output.join(file);
                std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            }
            println!(
                "wrote head.json, fatpads.json, landmarks.json in {}: {} ({:.1} s)",
                output.display(),
                made.summary,
                start.elapsed().as_secs_f64()
            );
        }
        TemplateCommand::Check { dir, anny_dir } => {
            let anny = face::default_anny_dir(anny_dir.as_deref());
            let rules = dir.join("rules.json");
            let made = regenerate(&rules, &anny)?;
            let (text, template) = &made.fatpads;
            for (file, generated) in
                [("head.json", &made.head), ("fatpads.json", text), ("landmarks.json", &made.landmarks)]
            {
                let path = dir.join(file);
                let committed =
                    std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
                // The pads' file is told apart pad by pad; the others line by line.
                let differs = if file == "fatpads.json" {
                    first_difference(&committed, template, text)
                } else {
                    first_line_difference(&committed, generated)
                };
                if let Some(diff) = differs {
                    anyhow::bail!(
                        "{} is not what {} generates: {diff} (run `fatpad template generate`)",
                        path.display(),
                        rules.display()
                    );
                }
            }
            println!(
                "ok: head.json, fatpads.json, landmarks.json in {} are what {} generates: {} ({:.1} s)",
                dir.display(),
                rules.display(),
                made.summary,
                start.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}
