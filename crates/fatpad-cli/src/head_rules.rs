//! The head cut (`head.json`) and the named landmarks (`landmarks.json`) of the HM08
//! template, made by `fatpad template generate` from the `head` and `landmarks`
//! sections of `public/templates/hm08/rules.json` (docs/template.md, docs/landmarks.md).
//! Pure given its inputs (base.obj, the package's segmentation picture and palette, the
//! rest face): same inputs, same bytes.
//!
//! - **Head cut**: the faces of one OBJ group whose UV centroid falls on the keep colour of
//!   the segmentation picture (the nearest palette colour); the cut must be a manifold
//!   patch whose boundary is four loops, named by where they sit (neck lowest, mouth on the
//!   midline, eyes by side).
//! - **Landmarks**: each rule picks, among candidate vertices (a boundary loop, the front of
//!   the face, its midline, or all), the first vertex that maximises a linear score inside a
//!   box relative to a reference point; sided rules run once per side with x mirrored.
//!   Twins must be mirror images.

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

use anyhow::{bail, ensure, Context, Result};
use fatpad_core::DVec3;
use serde::Deserialize;

use crate::face::{BaseObj, FaceMesh, HeadTemplate};

/// The `head` section of rules.json: which faces of base.obj make the default face.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct HeadRule {
    /// head.json's `source`.
    pub source: String,
    /// head.json's `wheel_sha256`: the pinned anny wheel (scripts/face/fetch-anny.sh checks it).
    pub wheel_sha256: String,
    /// head.json's `units`.
    pub units: String,
    /// head.json's `rule`: this rule in words.
    pub rule: String,
    /// The OBJ group the cut starts from.
    pub group: String,
    /// The segmentation picture (PNG, RGB or RGBA, 8 bits), relative to the anny folder.
    pub segmentation: String,
    /// Its palette (`colors:` lines `name: [r, g, b]`), relative to the anny folder.
    pub palette: String,
    /// The palette colour to keep.
    pub keep: String,
}

/// `generator` of head.json.
pub const HEAD_GENERATOR: &str = "fatpad template generate (rules.json, head)";

/// A decoded picture: rows top to bottom, RGB.
struct Picture {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

fn read_picture(path: &Path) -> Result<Picture> {
    let file = std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().with_context(|| format!("decoding {}", path.display()))?;
    let mut buf = vec![0; reader.output_buffer_size().context("the picture is too large")?];
    let info = reader.next_frame(&mut buf).with_context(|| format!("decoding {}", path.display()))?;
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => bail!("{}: colour type {other:?}, expected RGB or RGBA", path.display()),
    };
    let (width, height) = (info.width as usize, info.height as usize);
    ensure!(width > 0 && height > 0, "{} is empty", path.display());
    let rgb = (0..height)
        .flat_map(|y| (0..width).map(move |x| (y, x)))
        .map(|(y, x)| {
            let at = y * info.line_size + x * channels;
            [buf[at], buf[at + 1], buf[at + 2]]
        })
        .collect();
    Ok(Picture { width, height, rgb })
}

/// The `colors:` map of the palette file, in file order (flat `name: [r, g, b]` lines).
fn read_palette(path: &Path) -> Result<Vec<(String, [i64; 3])>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut palette = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        let Some((name, value)) = line.split_once(':') else { continue };
        if !value.contains('[') {
            continue;
        }
        let rgb: Vec<i64> = value
            .trim()
            .trim_matches(|c| c == '[' || c == ']')
            .split(',')
            .map(|x| x.trim().parse())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{} line {}: {line:?}", path.display(), n + 1))?;
        ensure!(rgb.len() == 3, "{} line {}: expected [r, g, b]", path.display(), n + 1);
        palette.push((name.trim().to_string(), [rgb[0], rgb[1], rgb[2]]));
    }
    ensure!(!palette.is_empty(), "{} has no colours", path.display());
    Ok(palette)
}

/// Boundary loops of a polygon patch, as vertex cycles in the direction of their faces,
/// started at their smallest vertex, in order of it.
fn boundary_loops(polygons: &[Vec<u32>]) -> Result<Vec<Vec<u32>>> {
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    let mut order = Vec::new();
    for p in polygons {
        for k in 0..p.len() {
            let e = (p[k], p[(k + 1) % p.len()]);
            *directed.entry(e).or_insert_with(|| {
                order.push(e);
                0
            }) += 1;
        }
    }
    let mut undirected: HashMap<(u32, u32), usize> = HashMap::new();
    for (&(a, b), &n) in &directed {
        *undirected.entry((a.min(b), a.max(b))).or_default() += n;
    }
    let bad: BTreeSet<_> = undirected.iter().filter(|(_, &n)| n > 2).map(|(e, _)| *e).collect();
    ensure!(bad.is_empty(), "non-manifold edges in the head: {:?}", bad.iter().take(5).collect::<Vec<_>>());
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    for &(a, b) in &order {
        if !directed.contains_key(&(b, a)) {
            next.entry(a).or_default().push(b);
        }
    }
    ensure!(next.values().all(|v| v.len() == 1), "a boundary vertex lies on two loops");
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    let mut seen = BTreeSet::new();
    let mut loops = Vec::new();
    for start in starts {
        if !seen.insert(start) {
            continue;
        }
        let mut cycle = vec![start];
        let mut at = next[&start][0];
        while at != start {
            ensure!(seen.insert(at), "boundary loop through {at} does not close");
            cycle.push(at);
            at = *next.get(&at).and_then(|v| v.first()).context("an open boundary")?;
        }
        loops.push(cycle);
    }
    Ok(loops)
}

fn centroid(loop_: &[u32], positions: &[DVec3]) -> DVec3 {
    let sum = loop_.iter().fold(DVec3::ZERO, |s, &v| s + positions[v as usize]);
    sum / loop_.len() as f64
}

/// The head cut of base.obj by `rule` (`anny_dir`: the unpacked wheel).
pub fn generate_head(obj: &BaseObj, anny_dir: &Path, rule: &HeadRule) -> Result<HeadTemplate> {
    let picture = read_picture(&anny_dir.join(&rule.segmentation))?;
    let palette = read_palette(&anny_dir.join(&rule.palette))?;
    ensure!(palette.iter().any(|(n, _)| *n == rule.keep), "the palette has no colour {:?}", rule.keep);
    let (w, h) = (picture.width as f64, picture.height as f64);
    let mut kept = Vec::new();
    for (f, corners) in obj.faces.iter().enumerate() {
        if obj.groups.get(f).and_then(Option::as_deref) != Some(rule.group.as_str()) {
            continue;
        }
        let uv = |k: usize| corners.iter().fold(0.0, |s, &(_, t)| s + obj.uvs[t as usize][k]);
        let (u, v) = (uv(0) / corners.len() as f64, uv(1) / corners.len() as f64);
        // Picture rows go down, v goes up; `as` truncates toward zero like the rule says.
        let x = ((u * w) as i64).clamp(0, picture.width as i64 - 1) as usize;
        let y = (((1.0 - v) * h) as i64).clamp(0, picture.height as i64 - 1) as usize;
        let rgb = picture.rgb[y * picture.width + x].map(i64::from);
        let distance = |c: &[i64; 3]| (0..3).map(|k| (c[k] - rgb[k]).pow(2)).sum::<i64>();
        let mut best = &palette[0];
        for entry in &palette[1..] {
            if distance(&entry.1) < distance(&best.1) {
                best = entry;
            }
        }
        if best.0 == rule.keep {
            kept.push(f as u32);
        }
    }
    ensure!(!kept.is_empty(), "no face of group {:?} is coloured {:?}", rule.group, rule.keep);
    let polygons: Vec<Vec<u32>> =
        kept.iter().map(|&f| obj.faces[f as usize].iter().map(|&(v, _)| v).collect()).collect();
    let base_vertices: Vec<u32> =
        polygons.iter().flatten().copied().collect::<BTreeSet<_>>().into_iter().collect();
    let loops = boundary_loops(&polygons)?;
    ensure!(loops.len() == 4, "expected 4 boundary loops (neck, two eyes, mouth), got {}", loops.len());
    // neck: lowest centroid; mouth: the other one nearest the midline; eye.L at +X.
    let c = |l: &Vec<u32>| centroid(l, &obj.positions);
    let mut by_height: Vec<&Vec<u32>> = loops.iter().collect();
    by_height.sort_by(|a, b| c(a).y.total_cmp(&c(b).y));
    let neck = by_height[0];
    let rest = &by_height[1..];
    let mut mouth = rest[0];
    for l in &rest[1..] {
        if c(l).x.abs() < c(mouth).x.abs() {
            mouth = l;
        }
    }
    let mut eyes: Vec<&Vec<u32>> = rest.iter().copied().filter(|l| !std::ptr::eq(*l, mouth)).collect();
    eyes.sort_by(|a, b| c(a).x.total_cmp(&c(b).x));
    let names = [("neck", neck), ("eye.L", eyes[1]), ("eye.R", eyes[0]), ("mouth", mouth)];
    Ok(HeadTemplate {
        source: rule.source.clone(),
        base_obj_vertices: obj.positions.len(),
        base_obj_faces: obj.faces.len(),
        base_faces: kept,
        base_vertices,
        boundary_loops: names.iter().map(|(n, l)| (n.to_string(), (*l).clone())).collect(),
    })
}

/// A JSON list broken into lines of 20 so diffs stay readable.
fn wrapped(values: &[u32], indent: &str) -> String {
    let rows: Vec<String> = values
        .chunks(20)
        .map(|row| format!("{indent}  {}", row.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")))
        .collect();
    format!("[\n{}\n{indent}]", rows.join(",\n"))
}

fn json_string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_default()
}

/// head.json's text (a fixed layout: one field a line, lists wrapped at 20).
pub fn head_json_text(head: &HeadTemplate, rule: &HeadRule) -> String {
    let loops = ["neck", "eye.L", "eye.R", "mouth"]
        .iter()
        .filter_map(|n| {
            head.boundary_loops.get(*n).map(|l| format!("    {}: {}", json_string(n), wrapped(l, "    ")))
        })
        .collect::<Vec<_>>()
        .join(",\n");
    let fields = [
        ("source", json_string(&head.source)),
        ("wheel_sha256", json_string(&rule.wheel_sha256)),
        ("units", json_string(&rule.units)),
        ("rule", json_string(&rule.rule)),
        ("generator", json_string(HEAD_GENERATOR)),
        ("base_obj_vertices", head.base_obj_vertices.to_string()),
        ("base_obj_faces", head.base_obj_faces.to_string()),
        ("base_faces", wrapped(&head.base_faces, "  ")),
        ("base_vertices", wrapped(&head.base_vertices, "  ")),
        ("boundary_loops", format!("{{\n{loops}\n  }}")),
    ];
    let body =
        fields.iter().map(|(k, v)| format!("  {}: {v}", json_string(k))).collect::<Vec<_>>().join(",\n");
    format!("{{\n{body}\n}}\n")
}

/// The `landmarks` section of rules.json.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct LandmarkRules {
    /// landmarks.json's `template`.
    pub template: String,
    /// landmarks.json's `format`.
    pub format: String,
    /// `front` candidates: vertices with z above this (m).
    pub front_z: f64,
    /// `midline` candidates: front vertices with |x| below this (m).
    pub midline_x: f64,
    /// Twins (`…Left` / `…Right`) must mirror each other to this (m, per coordinate).
    pub mirror_tolerance: f64,
    /// The rules, applied in order (a rule may refer to a landmark picked before it).
    pub rules: Vec<LandmarkRule>,
    /// The order of landmarks.json.
    pub order: Vec<String>,
}

/// Where a rule's candidates come from.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Candidates {
    /// The side's eye loop (`eye.L` for Left), in loop order.
    Eye,
    /// The mouth loop, in loop order.
    Mouth,
    /// Vertices with z > `frontZ`, ascending.
    Front,
    /// Front vertices with |x| < `midlineX`, ascending.
    Midline,
    /// Every vertex, ascending.
    All,
}

/// One landmark rule: among `from`, inside `within` (relative to `ref`), the first vertex
/// with the highest `maximise` score. On a sided rule x is mirrored (×−1 on the Right).
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct LandmarkRule {
    /// The landmark's name (sided: `Left` / `Right` appended).
    pub name: String,
    /// One landmark per side.
    #[serde(default)]
    pub sided: bool,
    pub from: Candidates,
    /// The reference point: `eye` (the side's eye loop centre), `eye.L`, `eye.R`, `mouth`
    /// (a loop's centre) or a landmark picked before; none: the origin.
    #[serde(default, rename = "ref")]
    pub reference: Option<String>,
    #[serde(default)]
    pub within: Within,
    pub maximise: Score,
}

/// Open bounds on (mirrored x, y, z) as `reference + bound`, and on |x − reference x|.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Within {
    #[serde(default)]
    pub x: [Option<f64>; 2],
    #[serde(default)]
    pub y: [Option<f64>; 2],
    #[serde(default)]
    pub z: [Option<f64>; 2],
    /// |x − reference x| below this.
    #[serde(default)]
    pub dx: Option<f64>,
}

/// A linear score: x (mirrored) · x + y · y + z · z + dx · |x − reference x|.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Score {
    #[serde(default)]
    pub x: f64,
    #[serde(default)]
    pub y: f64,
    #[serde(default)]
    pub z: f64,
    #[serde(default)]
    pub dx: f64,
}

/// One picked landmark.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    pub name: String,
    /// Welded vertex of the default face.
    pub vertex: u32,
    /// Its base.obj vertex.
    pub base_vertex: u32,
    /// Its rest position as the default face stores it (f32), metres.
    pub position: DVec3,
}

/// The landmarks of the rest face by `rules`, in `rules.order`.
pub fn generate_landmarks(face: &FaceMesh, rules: &LandmarkRules) -> Result<Vec<Landmark>> {
    // The positions face.glb stores (f32), which the landmarks are defined on.
    let p: Vec<DVec3> = face.welded.positions.iter().map(|q| q.as_vec3().as_dvec3()).collect();
    let n = p.len() as u32;
    let front: Vec<u32> = (0..n).filter(|&v| p[v as usize].z > rules.front_z).collect();
    let midline: Vec<u32> =
        front.iter().copied().filter(|&v| p[v as usize].x.abs() < rules.midline_x).collect();
    let all: Vec<u32> = (0..n).collect();
    let loop_of =
        |name: &str| face.boundary_loops.get(name).with_context(|| format!("the face has no {name} loop"));
    let mut picked: HashMap<String, u32> = HashMap::new();
    for rule in &rules.rules {
        let sides: &[(&str, f64)] = if rule.sided { &[("Left", 1.0), ("Right", -1.0)] } else { &[("", 1.0)] };
        for &(side, sx) in sides {
            let name = format!("{}{side}", rule.name);
            let eye = if sx > 0.0 { "eye.L" } else { "eye.R" };
            let candidates: &[u32] = match rule.from {
                Candidates::Eye => loop_of(eye)?,
                Candidates::Mouth => loop_of("mouth")?,
                Candidates::Front => &front,
                Candidates::Midline => &midline,
                Candidates::All => &all,
            };
            let reference = match rule.reference.as_deref() {
                None => DVec3::ZERO,
                Some("eye") => centroid(loop_of(eye)?, &p),
                Some(l @ ("eye.L" | "eye.R" | "mouth")) => centroid(loop_of(l)?, &p),
                Some(other) => {
                    let v = picked
                        .get(other)
                        .with_context(|| format!("{name}: {other} is not picked before it"))?;
                    p[*v as usize]
                }
            };
            let mirrored = |q: DVec3| DVec3::new(sx * q.x, q.y, q.z);
            let (q0, w) = (mirrored(reference), &rule.within);
            let inside = |q: DVec3| {
                let m = mirrored(q);
                [(m.x, q0.x, w.x), (m.y, q0.y, w.y), (m.z, q0.z, w.z)]
                    .iter()
                    .all(|&(c, r, [lo, hi])| lo.is_none_or(|lo| r + lo < c) && hi.is_none_or(|hi| c < r + hi))
                    && w.dx.is_none_or(|d| (q.x - reference.x).abs() < d)
            };
            let s = &rule.maximise;
            let score = |q: DVec3| {
                let m = mirrored(q);
                let mut total = 0.0;
                for (k, c) in [(s.x, m.x), (s.y, m.y), (s.z, m.z), (s.dx, (q.x - reference.x).abs())] {
                    if k != 0.0 {
                        total += k * c;
                    }
                }
                total
            };
            let mut best: Option<(u32, f64)> = None;
            for &v in candidates.iter().filter(|&&v| inside(p[v as usize])) {
                let sc = score(p[v as usize]);
                if best.is_none_or(|(_, b)| sc > b) {
                    best = Some((v, sc));
                }
            }
            let (v, _) = best.with_context(|| format!("no candidate vertex for landmark {name}"))?;
            picked.insert(name, v);
        }
    }
    let landmarks = rules
        .order
        .iter()
        .map(|name| {
            let v = *picked.get(name).with_context(|| format!("no rule picks landmark {name}"))?;
            Ok(Landmark {
                name: name.clone(),
                vertex: v,
                base_vertex: face.base_vertices[v as usize],
                position: p[v as usize],
            })
        })
        .collect::<Result<Vec<_>>>()?;
    ensure!(
        picked.len() == landmarks.len(),
        "rules pick {} landmarks, `order` lists {}",
        picked.len(),
        landmarks.len()
    );
    for a in landmarks.iter().filter(|l| l.name.ends_with("Left")) {
        let twin = format!("{}Right", a.name.trim_end_matches("Left"));
        let b = landmarks
            .iter()
            .find(|l| l.name == twin)
            .with_context(|| format!("{} has no twin {twin}", a.name))?;
        let (pa, pb) = (a.position, b.position);
        let t = rules.mirror_tolerance;
        if (pa.x + pb.x).abs() > t || (pa.y - pb.y).abs() > t || (pa.z - pb.z).abs() > t {
            bail!("{} and its twin are not mirror images: {pa} {pb}", a.name);
        }
    }
    Ok(landmarks)
}

/// A coordinate rounded to 6 decimals, written the shortest way that reads back to it.
fn coordinate(x: f64) -> String {
    let rounded: f64 = format!("{x:.6}").parse().unwrap_or(x);
    if rounded != 0.0 && rounded.abs() < 1e-4 {
        // Below 1e-4 the file has always had a two-digit exponent (`1e-05`).
        let text = format!("{rounded:e}");
        if let Some((mantissa, exponent)) = text.split_once("e-") {
            return format!("{mantissa}e-{exponent:0>2}");
        }
    }
    format!("{rounded:?}")
}

/// landmarks.json's text (one landmark a line).
pub fn landmarks_json_text(landmarks: &[Landmark], rules: &LandmarkRules) -> String {
    let lines: Vec<String> = landmarks
        .iter()
        .map(|l| {
            format!(
                "  {{\"name\": {}, \"vertex\": {}, \"baseVertex\": {}, \"position\": [{}, {}, {}]}}",
                json_string(&l.name),
                l.vertex,
                l.base_vertex,
                coordinate(l.position.x),
                coordinate(l.position.y),
                coordinate(l.position.z)
            )
        })
        .collect();
    format!(
        "{{\n \"template\": {},\n \"format\": {},\n \"landmarks\": [\n{}\n ]\n}}\n",
        json_string(&rules.template),
        json_string(&rules.format),
        lines.join(",\n")
    )
}

/// The first line where `committed` and `generated` differ, for a one-line message.
pub fn first_line_difference(committed: &str, generated: &str) -> Option<String> {
    if committed == generated {
        return None;
    }
    let (a, b): (Vec<&str>, Vec<&str>) = (committed.lines().collect(), generated.lines().collect());
    let line = (0..a.len().max(b.len())).find(|&i| a.get(i) != b.get(i)).unwrap_or(0);
    let cut = |s: Option<&&str>| s.map_or("(end of file)".to_string(), |s| s.chars().take(80).collect());
    Some(format!(
        "line {}: {:?} in the file, {:?} from the rules",
        line + 1,
        cut(a.get(line)),
        cut(b.get(line))
    ))
}
