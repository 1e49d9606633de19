//! The fat pad template made from its anatomical rules: `fatpad template generate`
//! turns `public/templates/hm08/rules.json` (format and meaning in docs/template.md,
//! "Rules") into `fatpads.json`, with `fatpad-core`'s exact geodesics for every
//! distance. Pure given its inputs (the rest head, the mirror map, the face units'
//! magnitudes): same inputs, same bytes.
//!
//! Steps (docs/template.md): the face region (the `face` polygon, `neckClearanceCm`
//! of geodesic distance short of the neck cut); the upper/lower halves of the eye and
//! mouth openings (nearer half by geodesic distance); the nostril pit; each left-half
//! face vertex to the first pad whose polygon (and above/below rule) holds it; the
//! rest of the face to the geodesically nearest pad; each pad one connected patch;
//! overlap rings; movable borders; handles. Then the checks of [`check_generated`].

use std::collections::{BTreeMap, BTreeSet, HashMap};

use anyhow::{bail, ensure, Context, Result};
use fatpad_core::geodesic::GeodesicSolver;
use fatpad_core::{DVec3, TriMesh};
use serde::Deserialize;

use crate::template::{mirror_name, CageSide, HandleTemplate, PadTemplate, Side, Template};

mod text;
pub use text::{first_difference, to_json_text};

/// `source` of a generated template.
pub const GENERATED_SOURCE: &str =
    "fatpad template generate from public/templates/hm08/rules.json and anny 0.6.2 \
                                    (MakeHuman HM08, CC0)";
/// `indices` of a generated template.
pub const GENERATED_INDICES: &str =
    "0-based base.obj vertex indices (all 19158); welded face vertex i = head.json base_vertices[i]";

/// The rules of a template (`rules.json`).
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct Rules {
    pub schema: u32,
    pub topology: String,
    /// What the file is, in words (for people; the generator ignores it).
    #[serde(default)]
    #[allow(dead_code)]
    pub about: String,
    /// The chart's vertical axis sits this far behind the origin (cm).
    pub chart_axis_cm: f64,
    /// The face region's polygon (left half, chart cm): what the pads together cover.
    pub face: Vec<[f64; 2]>,
    /// Under the jaw, the face region stops this far (geodesic cm) short of the neck cut.
    pub neck_clearance_cm: f64,
    pub nostril_pit: NostrilPit,
    /// Edge rings every pad grows into its neighbours inside the face.
    pub overlap_rings: u32,
    /// Allowed vertex count of a pad (overlap included), inclusive.
    pub pad_size: [usize; 2],
    /// Left-half and midline pads, in priority order (the first polygon holding a vertex gets it).
    pub pads: Vec<PadRule>,
    /// The head cut (head.json).
    pub head: crate::head_rules::HeadRule,
    /// The named landmarks (landmarks.json).
    pub landmarks: crate::head_rules::LandmarkRules,
}

/// The closed nostril pit of HM08: its ceiling vertices (facing down) in a box of the chart.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct NostrilPit {
    pub u_min: f64,
    pub u_max: f64,
    pub y_min: f64,
    pub y_max: f64,
    /// A pit vertex's unit normal has y below this.
    pub normal_y_below: f64,
    /// The pad the pit itself belongs to.
    pub pad: String,
}

/// An opening of the mesh a pad can be restricted to one half of.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Hash)]
#[serde(rename_all = "lowercase")]
pub enum Hole {
    Eye,
    Mouth,
}

/// Which border of a pad moves freely.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Movable {
    /// Its vertices on the `eye.L` loop.
    Eye,
    /// Its vertices on the `mouth` loop.
    Mouth,
    /// Its vertices next to the nostril pit (the rim).
    Nostril,
}

/// One pad's rule (the left pad of a pair, or a midline pad).
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "camelCase", deny_unknown_fields)]
pub struct PadRule {
    pub name: String,
    /// `L` (mirrored to `R`) or `M`.
    pub side: Side,
    pub cage: CageSide,
    /// Only vertices nearer the upper half of this opening.
    #[serde(default)]
    pub above: Option<Hole>,
    /// Only vertices nearer the lower half of this opening.
    #[serde(default)]
    pub below: Option<Hole>,
    #[serde(default)]
    pub movable: Option<Movable>,
    /// Overlap rings on top of `overlapRings`.
    #[serde(default)]
    pub extra_overlap: u32,
    /// The pad's core in the chart (u, y) cm.
    pub poly: Vec<[f64; 2]>,
    pub handles: Vec<HandleRule>,
}

/// One handle's rule: `at` snaps to the nearest interior vertex, `peak` to where an
/// expression unit moves the pad most; `pair` makes an L/R pair on a midline pad.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandleRule {
    pub name: String,
    #[serde(default)]
    pub at: Option<[f64; 2]>,
    #[serde(default)]
    pub peak: Option<String>,
    #[serde(default)]
    pub pair: bool,
}

impl Rules {
    /// Parses and checks a rules file.
    pub fn from_json(text: &str) -> Result<Self> {
        let r: Rules = serde_json::from_str(text)?;
        ensure!(r.schema == 1, "unsupported rules schema {} (expected 1)", r.schema);
        ensure!(r.topology == "hm08", "rules for topology {:?}: only hm08 is known", r.topology);
        ensure!(r.face.len() >= 3, "the face polygon needs at least 3 corners");
        ensure!(r.chart_axis_cm > 0.0, "chartAxisCm must be positive");
        let mut names = BTreeSet::new();
        for p in &r.pads {
            ensure!(names.insert(p.name.as_str()), "two pad rules are named {}", p.name);
            ensure!(
                !p.name.contains('.'),
                "pad rule {}: the name has no side suffix (.L/.R are added)",
                p.name
            );
            ensure!(
                p.side != Side::R,
                "pad rule {}: write the left pad (side L) or a midline one (M)",
                p.name
            );
            ensure!(p.poly.len() >= 3, "pad rule {}: its polygon needs at least 3 corners", p.name);
            ensure!(!p.handles.is_empty(), "pad rule {} has no handle", p.name);
            for h in &p.handles {
                ensure!(
                    h.at.is_some() != h.peak.is_some(),
                    "handle rule {}.{}: give exactly one of `at` and `peak`",
                    p.name,
                    h.name
                );
                ensure!(
                    !h.pair || p.side == Side::M,
                    "handle rule {}.{}: `pair` is for midline pads",
                    p.name,
                    h.name
                );
            }
        }
        ensure!(
            names.contains(r.nostril_pit.pad.as_str()),
            "nostrilPit.pad {} is not a pad rule",
            r.nostril_pit.pad
        );
        Ok(r)
    }
}

/// The rest head the rules are applied to, in welded vertex order, centimetres.
pub struct Head {
    /// Welded vertex → base.obj vertex (ascending).
    pub base: Vec<u32>,
    pub pos: Vec<DVec3>,
    pub tris: Vec<[u32; 3]>,
    /// Neighbours of each vertex, ascending.
    pub nbr: Vec<Vec<u32>>,
    pub normal: Vec<DVec3>,
    /// Welded vertex → its mirror twin.
    pub mirror: Vec<u32>,
    /// Boundary loops by name (welded).
    pub loops: BTreeMap<String, Vec<u32>>,
    pub on_hole: Vec<bool>,
    /// The face chart (cm).
    pub u: Vec<f64>,
    pub y: Vec<f64>,
    solver: GeodesicSolver,
}

type Set = BTreeSet<u32>;

impl Head {
    /// `welded` in metres (the face `fatpad face` builds), `mirror_base[b]` the twin of
    /// base.obj vertex b (hm08.mirror).
    pub fn new(
        welded: &TriMesh,
        base: &[u32],
        loops: &BTreeMap<String, Vec<u32>>,
        mirror_base: &[u32],
        chart_axis_cm: f64,
    ) -> Result<Self> {
        let n = welded.positions.len();
        ensure!(base.len() == n, "the head has {n} vertices but {} base.obj indices", base.len());
        let pos: Vec<DVec3> = welded.positions.iter().map(|p| *p * 100.0).collect();
        let tris = welded.triangles.clone();
        let mesh = TriMesh::new(pos.clone(), tris.clone());
        let normal = mesh.vertex_normals();
        let mut nbr = vec![BTreeSet::new(); n];
        for t in &tris {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                nbr[a as usize].insert(b);
                nbr[b as usize].insert(a);
            }
        }
        let nbr: Vec<Vec<u32>> = nbr.into_iter().map(|s| s.into_iter().collect()).collect();
        let welded_of: HashMap<u32, u32> = base.iter().enumerate().map(|(w, &b)| (b, w as u32)).collect();
        let mirror = base
            .iter()
            .map(|&b| {
                let m = *mirror_base
                    .get(b as usize)
                    .with_context(|| format!("base vertex {b} has no mirror entry"))?;
                welded_of
                    .get(&m)
                    .copied()
                    .with_context(|| format!("mirror twin {m} of head vertex {b} is not on the head"))
            })
            .collect::<Result<Vec<u32>>>()?;
        let mut on_hole = vec![false; n];
        for v in loops.values().flatten() {
            on_hole[*v as usize] = true;
        }
        let centre = |name: &str| -> Result<DVec3> {
            let l = loops.get(name).with_context(|| format!("the head has no boundary loop {name}"))?;
            Ok(l.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / l.len() as f64)
        };
        for name in ["neck", "mouth"] {
            centre(name)?;
        }
        let origin = (centre("eye.L")? + centre("eye.R")?) / 2.0;
        let ax = chart_axis_cm;
        let u = pos.iter().map(|p| ax * (p.x - origin.x).atan2(p.z - origin.z + ax)).collect();
        let y = pos.iter().map(|p| p.y - origin.y).collect();
        let solver = GeodesicSolver::new(&mesh).context("the head mesh")?;
        Ok(Head {
            base: base.to_vec(),
            pos,
            tris,
            nbr,
            normal,
            mirror,
            loops: loops.clone(),
            on_hole,
            u,
            y,
            solver,
        })
    }

    fn len(&self) -> usize {
        self.pos.len()
    }

    /// On the left half (x ≥ 0, the midline included).
    fn left(&self, v: u32) -> bool {
        self.pos[v as usize].x >= -1e-9
    }

    fn loop_of(&self, name: &str) -> &[u32] {
        self.loops.get(name).map_or(&[], Vec::as_slice)
    }

    /// Exact geodesic distance (cm) of every vertex from the nearest of `sources`.
    fn distances(&self, sources: &Set) -> Result<Vec<f64>> {
        let s: Vec<u32> = sources.iter().copied().collect();
        Ok(self.solver.solve(&s, None)?.distances().to_vec())
    }

    /// Vertices of `pad` with a neighbour outside it, or on a hole of the mesh.
    pub fn pad_border(&self, pad: &Set) -> Set {
        pad.iter()
            .copied()
            .filter(|&v| self.on_hole[v as usize] || self.nbr[v as usize].iter().any(|w| !pad.contains(w)))
            .collect()
    }

    /// Connected pieces of `verts` through triangles with all three corners in it,
    /// ordered by their smallest vertex.
    pub fn components(&self, verts: &Set) -> Vec<Vec<u32>> {
        let mut adj: HashMap<u32, Vec<u32>> = verts.iter().map(|&v| (v, Vec::new())).collect();
        for t in &self.tris {
            if t.iter().all(|v| verts.contains(v)) {
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    adj.entry(a).or_default().push(b);
                    adj.entry(b).or_default().push(a);
                }
            }
        }
        let mut seen = BTreeSet::new();
        let mut comps = Vec::new();
        for &v in verts {
            if !seen.insert(v) {
                continue;
            }
            let (mut stack, mut comp) = (vec![v], Vec::new());
            while let Some(x) = stack.pop() {
                comp.push(x);
                for &w in &adj[&x] {
                    if seen.insert(w) {
                        stack.push(w);
                    }
                }
            }
            comp.sort_unstable();
            comps.push(comp);
        }
        comps
    }

    fn mirrored(&self, s: &Set) -> Set {
        s.iter().map(|&v| self.mirror[v as usize]).collect()
    }

    /// Upper and lower halves of an opening's loop, split at its extreme-x vertices
    /// (both halves hold them).
    fn loop_halves(&self, name: &str) -> Result<(Set, Set)> {
        let l = self.loop_of(name);
        ensure!(l.len() >= 4, "boundary loop {name} is too short");
        let x = |i: usize| self.pos[l[i] as usize].x;
        let i = (0..l.len()).fold(0, |b, k| if x(k) < x(b) { k } else { b });
        let j = (0..l.len()).fold(0, |b, k| if x(k) > x(b) { k } else { b });
        let (a, b) = (i.min(j), i.max(j));
        let mut one: Vec<u32> = l[a..=b].to_vec();
        let mut two: Vec<u32> = l[b..].iter().chain(&l[..=a]).copied().collect();
        let mean_y = |s: &[u32]| s.iter().map(|&v| self.pos[v as usize].y).sum::<f64>() / s.len() as f64;
        if mean_y(&one) < mean_y(&two) {
            std::mem::swap(&mut one, &mut two);
        }
        Ok((one.into_iter().collect(), two.into_iter().collect()))
    }
}

/// Even-odd point in polygon.
pub fn inside(poly: &[[f64; 2]], u: f64, y: f64) -> bool {
    let mut c = false;
    for i in 0..poly.len() {
        let ([u1, y1], [u2, y2]) = (poly[i], poly[(i + 1) % poly.len()]);
        if (y1 > y) != (y2 > y) && u < u1 + (y - y1) * (u2 - u1) / (y2 - y1) {
            c = !c;
        }
    }
    c
}

/// What [`generate`] makes.
pub struct Generated {
    /// The template, base.obj indices.
    pub template: Template,
    /// The face region (welded vertices).
    pub face: Set,
}

/// Applies the rules to the head. `unit_magnitude(name)` gives, per welded vertex, how
/// far that expression unit moves it (any unit of length).
pub fn generate(
    head: &Head,
    rules: &Rules,
    unit_magnitude: &dyn Fn(&str) -> Result<Vec<f64>>,
) -> Result<Generated> {
    let n = head.len() as u32;
    let all: Vec<u32> = (0..n).collect();
    // the face region
    let neck = head.distances(&head.loop_of("neck").iter().copied().collect())?;
    let face: Set = all
        .iter()
        .copied()
        .filter(|&v| {
            let i = v as usize;
            inside(&rules.face, head.u[i].abs(), head.y[i]) && neck[i] >= rules.neck_clearance_cm
        })
        .collect();
    // halves of the openings: above = nearer the upper half
    let mut above = HashMap::new();
    for (hole, name) in [(Hole::Eye, "eye.L"), (Hole::Mouth, "mouth")] {
        let (up, low) = head.loop_halves(name)?;
        let du = head.distances(&up.difference(&low).copied().collect())?;
        let dl = head.distances(&low.difference(&up).copied().collect())?;
        above.insert(hole, du.iter().zip(&dl).map(|(a, b)| a <= b).collect::<Vec<bool>>());
    }
    // the nostril pit (left)
    let np = &rules.nostril_pit;
    let pit: Set = all
        .iter()
        .copied()
        .filter(|&v| {
            let i = v as usize;
            head.left(v)
                && (np.u_min..=np.u_max).contains(&head.u[i])
                && (np.y_min..=np.y_max).contains(&head.y[i])
                && head.normal[i].y < np.normal_y_below
        })
        .collect();
    let pit: Set = head
        .components(&pit)
        .into_iter()
        .fold(Vec::new(), |best, c| if c.len() > best.len() { c } else { best })
        .into_iter()
        .collect();
    ensure!(!pit.is_empty(), "no nostril pit found: check nostrilPit in the rules");
    let pit_pad = rules.pads.iter().position(|p| p.name == np.pad).context("nostrilPit.pad")?;

    // primary labels on the left half of the face
    let lface: Vec<u32> = face.iter().copied().filter(|&v| head.left(v)).collect();
    let mut label: Vec<Option<usize>> = vec![None; n as usize];
    for &v in &lface {
        let i = v as usize;
        label[i] = rules.pads.iter().position(|p| {
            !(p.movable == Some(Movable::Nostril) && pit.contains(&v))
                && p.above.is_none_or(|h| above[&h][i])
                && p.below.is_none_or(|h| !above[&h][i])
                && inside(&p.poly, head.u[i], head.y[i])
        });
    }
    for &v in &pit {
        label[v as usize] = Some(pit_pad);
    }
    // the rest of the face to the geodesically nearest pad
    let fill = |label: &mut Vec<Option<usize>>| -> Result<()> {
        let mut best: Vec<(f64, Option<usize>)> = vec![(f64::INFINITY, None); n as usize];
        for k in 0..rules.pads.len() {
            let cell: Set = (0..n).filter(|&v| label[v as usize] == Some(k)).collect();
            if cell.is_empty() {
                continue;
            }
            let d = head.distances(&cell)?;
            for &v in &lface {
                let i = v as usize;
                if label[i].is_none() && d[i] < best[i].0 {
                    best[i] = (d[i], Some(k));
                }
            }
        }
        for &v in &lface {
            let i = v as usize;
            if label[i].is_none() {
                label[i] = best[i].1;
            }
        }
        Ok(())
    };
    fill(&mut label)?;
    // one connected cell per pad: keep the largest piece, refill the rest
    for _ in 0..4 {
        let mut changed = false;
        for (k, p) in rules.pads.iter().enumerate() {
            let cell: Set = (0..n).filter(|&v| label[v as usize] == Some(k)).collect();
            ensure!(!cell.is_empty(), "pad {}: its polygon holds no vertex", p.name);
            let whole = if p.side == Side::M {
                cell.union(&head.mirrored(&cell)).copied().collect()
            } else {
                cell.clone()
            };
            let comps = head.components(&whole);
            if comps.len() > 1 {
                let keep: Set = comps
                    .into_iter()
                    .fold(Vec::new(), |best, c| if c.len() > best.len() { c } else { best })
                    .into_iter()
                    .collect();
                for v in cell.difference(&keep) {
                    label[*v as usize] = None;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
        fill(&mut label)?;
    }
    // pads: cells grown by the overlap rings, midline pads made whole
    let mut pads: Vec<Set> = Vec::new();
    for (k, p) in rules.pads.iter().enumerate() {
        let mut s: Set = (0..n).filter(|&v| label[v as usize] == Some(k)).collect();
        if p.side == Side::M {
            s = s.union(&head.mirrored(&s)).copied().collect();
        }
        let blocked = p.movable == Some(Movable::Nostril);
        for _ in 0..rules.overlap_rings + p.extra_overlap {
            let ring: Vec<u32> = s
                .iter()
                .flat_map(|&v| head.nbr[v as usize].iter().copied())
                .filter(|w| face.contains(w) && !(blocked && pit.contains(w)))
                .collect();
            s.extend(ring);
        }
        if p.side == Side::M {
            s = s.union(&head.mirrored(&s)).copied().collect();
        }
        pads.push(s);
    }
    // movable borders and handles
    let mut out = Vec::new();
    for (p, s) in rules.pads.iter().zip(&pads) {
        let movable: Set = match p.movable {
            Some(Movable::Eye) => s.iter().copied().filter(|v| head.loop_of("eye.L").contains(v)).collect(),
            Some(Movable::Mouth) => s.iter().copied().filter(|v| head.loop_of("mouth").contains(v)).collect(),
            Some(Movable::Nostril) => {
                s.iter().copied().filter(|&v| head.nbr[v as usize].iter().any(|w| pit.contains(w))).collect()
            }
            None => Set::new(),
        };
        let border = head.pad_border(s);
        let interior: Vec<u32> = s
            .difference(&border)
            .copied()
            .filter(|&v| head.left(v) && head.normal[v as usize].z > -0.2)
            .collect();
        let mut handles = Vec::new();
        for h in &p.handles {
            let v = if let Some(unit) = &h.peak {
                let m = unit_magnitude(unit)?;
                // largest motion, the smallest vertex on a tie
                let v = interior
                    .iter()
                    .copied()
                    .fold(None, |b: Option<u32>, v| match b {
                        Some(b) if m[b as usize] >= m[v as usize] => Some(b),
                        _ => Some(v),
                    })
                    .with_context(|| format!("pad {}: no interior vertex for handle {}", p.name, h.name))?;
                ensure!(
                    m[v as usize] > 0.0,
                    "pad {}: face unit {unit} does not move the pad's interior",
                    p.name
                );
                v
            } else {
                let [hu, hy] = h.at.context("handle rule without `at` or `peak`")?;
                let want_off_midline = hu > 0.0 || h.pair;
                let d2 = |v: u32| (head.u[v as usize] - hu).powi(2) + (head.y[v as usize] - hy).powi(2);
                interior
                    .iter()
                    .copied()
                    .filter(|&v| p.side != Side::M || (head.mirror[v as usize] != v) == want_off_midline)
                    .fold(None, |b: Option<u32>, v| match b {
                        Some(b) if d2(b) <= d2(v) => Some(b),
                        _ => Some(v),
                    })
                    .with_context(|| format!("{}.{}: no interior vertex to snap to", p.name, h.name))?
            };
            handles.push((h.name.as_str(), v, h.pair));
        }
        let base = |s: &Set| -> Vec<u32> {
            let mut v: Vec<u32> = s.iter().map(|&w| head.base[w as usize]).collect();
            v.sort_unstable();
            v
        };
        let hb = |v: u32| head.base[v as usize];
        let hm = |v: u32| head.base[head.mirror[v as usize] as usize];
        if p.side == Side::M {
            let mut hl = Vec::new();
            for &(hn, v, pair) in &handles {
                if pair {
                    let (l, r) = (format!("{}.L.{hn}", p.name), format!("{}.R.{hn}", p.name));
                    hl.push(HandleTemplate { name: l.clone(), vertex: hb(v), twin: r.clone() });
                    hl.push(HandleTemplate { name: r, vertex: hm(v), twin: l });
                } else {
                    let name = format!("{}.{hn}", p.name);
                    hl.push(HandleTemplate { name: name.clone(), vertex: hb(v), twin: name });
                }
            }
            out.push(PadTemplate {
                name: p.name.clone(),
                side: Side::M,
                cage: p.cage,
                vertices: base(s),
                movable_border: base(&movable),
                handles: hl,
            });
        } else {
            for side in [Side::L, Side::R] {
                let tag = if side == Side::L { "L" } else { "R" };
                let name = format!("{}.{tag}", p.name);
                let m = |s: &Set| if side == Side::L { s.clone() } else { head.mirrored(s) };
                let hl = handles
                    .iter()
                    .map(|&(hn, v, _)| {
                        let hname = format!("{name}.{hn}");
                        let vertex = if side == Side::L { hb(v) } else { hm(v) };
                        HandleTemplate { twin: mirror_name(&hname), name: hname, vertex }
                    })
                    .collect();
                out.push(PadTemplate {
                    name,
                    side,
                    cage: p.cage,
                    vertices: base(&m(s)),
                    movable_border: base(&m(&movable)),
                    handles: hl,
                });
            }
        }
    }
    let template = Template {
        schema: 1,
        topology: "hm08".into(),
        source: GENERATED_SOURCE.into(),
        indices: GENERATED_INDICES.into(),
        pads: out,
    };
    Ok(Generated { template, face })
}

/// The checks of a template of this head beyond [`Template::validate`] (which it also
/// runs) and [`Template::check_mirror`]: the topology's own. Fails naming the first
/// problem; on success a one-line summary.
pub fn check_generated(head: &Head, rules: &Rules, t: &Template, face: &Set) -> Result<String> {
    t.validate(crate::template::HM08_BASE_VERTICES)?;
    let mirror_base: Vec<u32> = {
        let mut m: Vec<u32> = (0..crate::template::HM08_BASE_VERTICES).collect();
        for (w, &b) in head.base.iter().enumerate() {
            m[b as usize] = head.base[head.mirror[w] as usize];
        }
        m
    };
    t.check_mirror(&mirror_base)?;
    let welded_of: HashMap<u32, u32> = head.base.iter().enumerate().map(|(w, &b)| (b, w as u32)).collect();
    let t = t.to_face(&welded_of)?;
    let sets: Vec<Set> = t.pads.iter().map(|p| p.vertices.iter().copied().collect()).collect();
    let [lo, hi] = rules.pad_size;
    let mut fixed = Vec::new();
    for (p, s) in t.pads.iter().zip(&sets) {
        ensure!((lo..=hi).contains(&s.len()), "{}: {} vertices, outside {lo}..={hi}", p.name, s.len());
        let comps = head.components(s);
        ensure!(
            comps.len() == 1,
            "{}: {} pieces (sizes {:?}), must be one patch",
            p.name,
            comps.len(),
            comps.iter().map(Vec::len).collect::<Vec<_>>()
        );
        let border = head.pad_border(s);
        if let Some(v) = p.movable_border.iter().find(|v| !border.contains(v)) {
            bail!("{}: movable border vertex {} is not on its border", p.name, head.base[*v as usize]);
        }
        let base_name = p.name.split('.').next().unwrap_or_default();
        if base_name.contains("Lip") {
            ensure!(p.handles.len() >= 2, "{}: a lip pad needs at least two handles", p.name);
        }
        if ["upperLip", "lowerLip", "upperEyelid", "lowerEyelid", "nostril"].contains(&base_name) {
            ensure!(!p.movable_border.is_empty(), "{} needs a movable border", p.name);
        }
        if ["lowerLip", "chin", "jowl"].contains(&base_name) {
            ensure!(p.cage == CageSide::Lower, "{} must be in the lower cage", p.name);
        }
        for h in &p.handles {
            ensure!(!border.contains(&h.vertex), "handle {} lies on the border of {}", h.name, p.name);
            ensure!(head.normal[h.vertex as usize].z >= -0.2, "handle {} faces backwards", h.name);
        }
        let mov: Set = p.movable_border.iter().copied().collect();
        fixed.push(border.difference(&mov).copied().collect::<Set>());
    }
    let covered: Set = sets.iter().flatten().copied().collect();
    if let Some(v) = face.difference(&covered).next() {
        bail!(
            "{} vertices of the front of the face are in no pad, e.g. {}",
            face.difference(&covered).count(),
            head.base[*v as usize]
        );
    }
    if let Some(v) = covered.difference(face).next() {
        bail!(
            "{} pad vertices outside the face region (back of the head, ears and neck are static), e.g. {}",
            covered.difference(face).count(),
            head.base[*v as usize]
        );
    }
    // no static seams: a fixed border vertex inside the face is inside another pad, off its fixed border
    let edge = |v: u32| head.on_hole[v as usize] || head.nbr[v as usize].iter().any(|w| !face.contains(w));
    for (i, p) in t.pads.iter().enumerate() {
        for &v in &fixed[i] {
            if edge(v) {
                continue;
            }
            let moved = (0..t.pads.len()).any(|j| j != i && sets[j].contains(&v) && !fixed[j].contains(&v));
            ensure!(
                moved,
                "{}: fixed border vertex {} inside the face is moved by no other pad (a static seam)",
                p.name,
                head.base[v as usize]
            );
        }
    }
    let multi = covered.iter().filter(|v| sets.iter().filter(|s| s.contains(v)).count() > 1).count();
    let handles: usize = t.pads.iter().map(|p| p.handles.len()).sum();
    Ok(format!(
        "{} pads, {handles} handles, {} pad vertices ({multi} in two or more pads), face region {} vertices all \
         covered, mirror-symmetric, no static seam",
        t.pads.len(),
        covered.len(),
        face.len()
    ))
}

#[cfg(test)]
mod tests;
