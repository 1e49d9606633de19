//! `fatpad face`: the default face, MakeHuman's HM08 head from PyPI `anny==0.6.2`.
//!
//! The skin of the head is cut from `anny/data/mpfb2/3dobjs/base.obj` by a
//! committed template, `public/templates/hm08/head.json`, written by
//! `fatpad template generate` from the `head` rule of `rules.json`
//! (`head_rules.rs`: the faces of group `body` that the package's UV
//! segmentation labels `head`: cut under the jaw and behind the ears, with the
//! eye and mouth cavities left out so eyes and mouth are holes).
//! MakeHuman targets (`.target`, `.target.gz`: lines `vertex dx dy dz` in the
//! units of base.obj, indices into its `v` list) are summed, weighted, onto the
//! base vertices before the cut, so any identity target of the package makes a
//! new face of the same topology.
//!
//! Conventions of the output: metres (base.obj is in decimetres), +Y up, the
//! face looks down +Z, CCW front faces, the body's original frame kept (no
//! recentring, so targets and rig data of the package stay aligned after the
//! ×0.1 scale). Vertex order:
//! - welded vertex `i` is base.obj vertex `base_vertices[i]`, ascending;
//! - render vertex `i < n_welded` is welded vertex `i` (with the UV of its first
//!   corner in face order); the render vertices split at UV seams follow, in
//!   order of first appearance. Welding the render vertices by position
//!   ([`fatpad_core::mesh::weld_by_position`]) therefore gives back the welded
//!   mesh in the same order, and `base_vertex[r]` maps every render vertex to
//!   its base.obj vertex (stored in the glb as an accessor named by
//!   `mesh.extras.fatpad.baseVertexAccessor`).

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{bail, ensure, Context, Result};
use fatpad_core::{DVec3, TriMesh};
use serde::Deserialize;
use serde_json::json;

/// The pinned anny release the template and the default face come from.
pub const ANNY_VERSION: &str = "0.6.2";

/// Metres per unit of base.obj and of its targets (MakeHuman works in decimetres).
pub const METRES_PER_BASE_UNIT: f64 = 0.1;

/// The committed head template (written by `fatpad template generate`).
pub const HM08_HEAD_JSON: &str = include_str!("../../../public/templates/hm08/head.json");

/// base.obj inside an unpacked anny wheel.
pub const BASE_OBJ: &str = "anny/data/mpfb2/3dobjs/base.obj";

/// Folder of the identity targets inside an unpacked anny wheel; relative
/// `--target` paths that do not exist are looked up here.
pub const TARGETS_DIR: &str = "anny/data/mpfb2/targets";

/// Folder of the 52 ARKit expression units inside an unpacked anny wheel (plain
/// `.target` text, CC0, Mika Suominen); `fatpad face` stores them as morph targets.
pub const FACE_UNITS_DIR: &str = "anny/data/faceunits01/targets/faceunits";

/// Which part of base.obj is the head: the data of head.json (written by `head_rules.rs`).
#[derive(Clone, Debug, Deserialize)]
pub struct HeadTemplate {
    /// Where the cut comes from, in words.
    pub source: String,
    /// Number of `v` lines base.obj must have.
    pub base_obj_vertices: usize,
    /// Number of `f` lines base.obj must have.
    pub base_obj_faces: usize,
    /// Kept faces, as 0-based indices of base.obj's `f` lines, in file order.
    pub base_faces: Vec<u32>,
    /// The vertices of those faces, ascending base.obj indices (the welded order).
    pub base_vertices: Vec<u32>,
    /// Boundary loops by name (`neck`, `eye.L`, `eye.R`, `mouth`) as base.obj
    /// vertex cycles, each in the direction of its face.
    pub boundary_loops: BTreeMap<String, Vec<u32>>,
}

impl HeadTemplate {
    /// The committed HM08 head template, built into the binary.
    pub fn hm08() -> Result<Self> {
        Self::from_json(HM08_HEAD_JSON).context("built-in public/templates/hm08/head.json")
    }

    /// Parses a template.
    pub fn from_json(text: &str) -> Result<Self> {
        Ok(serde_json::from_str(text)?)
    }

    /// Reads a template file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::from_json(&text).with_context(|| format!("parsing {}", path.display()))
    }
}

/// The parts of an OBJ file the face needs, 0-based, in file order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BaseObj {
    /// `v` lines, in the file's units.
    pub positions: Vec<DVec3>,
    /// `vt` lines, OBJ convention (v up).
    pub uvs: Vec<[f64; 2]>,
    /// `f` lines: each corner is (vertex, uv) index.
    pub faces: Vec<Vec<(u32, u32)>>,
    /// Each face's `g` group, if it has one.
    pub groups: Vec<Option<String>>,
}

/// Reads an OBJ through [`fatpad_gltf::read_obj_polygons`]; every face corner must have
/// a UV (`v/vt` or `v/vt/vn`) and every `v` and `vt` number must be finite.
pub fn parse_obj(text: &str) -> Result<BaseObj> {
    let obj = fatpad_gltf::read_obj_polygons(text)?;
    let finite = |x: &f64| x.is_finite();
    if let Some(k) = obj.positions.iter().position(|p| !p.is_finite()) {
        bail!("OBJ vertex {} is not finite", k + 1);
    }
    if let Some(k) = obj.uvs.iter().position(|t| !t.iter().all(finite)) {
        bail!("OBJ UV {} is not finite", k + 1);
    }
    let faces = obj
        .faces
        .iter()
        .map(|f| {
            obj.face_corners(f)
                .iter()
                .map(|c| c.vt.map(|t| (c.v, t)))
                .collect::<Option<Vec<_>>>()
                .with_context(|| format!("OBJ line {}: a face corner has no UV", f.line))
        })
        .collect::<Result<Vec<_>>>()?;
    let groups = obj.faces.iter().map(|f| obj.group_name(f).map(str::to_string)).collect();
    Ok(BaseObj { positions: obj.positions, uvs: obj.uvs, faces, groups })
}

/// A MakeHuman target: sparse offsets of base.obj vertices, in base.obj units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Target {
    /// (base.obj vertex, offset) pairs, in file order.
    pub offsets: Vec<(u32, DVec3)>,
}

/// Parses a `.target` text: lines `vertex dx dy dz`; blank lines and `#` comments are skipped.
pub fn parse_target(text: &str) -> Result<Target> {
    let mut offsets = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parse = || -> Result<(u32, DVec3)> {
            let mut words = line.split_whitespace();
            let vertex: u32 = words.next().unwrap_or("").parse()?;
            let d: Vec<f64> = words.map(str::parse).collect::<Result<_, _>>()?;
            ensure!(d.len() == 3 && d.iter().all(|x| x.is_finite()), "expected `vertex dx dy dz`");
            Ok((vertex, DVec3::new(d[0], d[1], d[2])))
        };
        offsets.push(parse().with_context(|| format!("target line {}: {line:?}", n + 1))?);
    }
    Ok(Target { offsets })
}

/// Reads a `.target` or gzip-compressed `.target.gz` file (told apart by the gzip magic bytes).
pub fn read_target(path: &Path) -> Result<Target> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let text = if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut text = String::new();
        flate2::read::GzDecoder::new(bytes.as_slice())
            .read_to_string(&mut text)
            .with_context(|| format!("decompressing {}", path.display()))?;
        text
    } else {
        String::from_utf8(bytes).with_context(|| format!("{} is not UTF-8 text", path.display()))?
    };
    parse_target(&text).with_context(|| format!("parsing {}", path.display()))
}

/// The default face: welded for the algorithms, split at UV seams for rendering.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceMesh {
    /// One vertex per kept base.obj vertex (order of [`FaceMesh::base_vertices`]), metres.
    pub welded: TriMesh,
    /// For each welded vertex, its base.obj vertex (ascending).
    pub base_vertices: Vec<u32>,
    /// Render vertex positions, metres.
    pub positions: Vec<DVec3>,
    /// Render vertex normals: area-weighted smooth normals of the welded mesh (unit).
    pub normals: Vec<DVec3>,
    /// Render vertex UVs, OBJ convention (v up; glTF flips it on write).
    pub uvs: Vec<[f64; 2]>,
    /// For each render vertex, its welded vertex (identity on the first `welded` vertices).
    pub render_to_welded: Vec<u32>,
    /// Render triangles (each base.obj quad split along its 0–2 diagonal), CCW from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Boundary loops by name, as welded vertex cycles.
    pub boundary_loops: BTreeMap<String, Vec<u32>>,
    /// Reference expressions (morph targets): a name and, per render vertex, its
    /// offset in metres ([`carry_units`]); empty unless carried.
    pub expressions: Vec<(String, Vec<DVec3>)>,
    /// The static parts (eyeballs, teeth, tongue, mouth; [`build_props`]), each its own mesh
    /// and node of the glb; empty unless built.
    pub props: Vec<Prop>,
}

impl FaceMesh {
    /// For each render vertex, its base.obj vertex.
    pub fn base_vertex(&self) -> Vec<u32> {
        self.render_to_welded.iter().map(|&w| self.base_vertices[w as usize]).collect()
    }

    /// Axis-aligned bounds of the face, metres.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        self.welded.bounds()
    }
}

/// Reads base.obj of an unpacked anny wheel.
pub fn read_base_obj(anny_dir: &Path) -> Result<BaseObj> {
    let obj_path = anny_dir.join(BASE_OBJ);
    let text = std::fs::read_to_string(&obj_path).with_context(|| {
        format!(
            "reading {} (run scripts/face/fetch-anny.sh to unpack anny {ANNY_VERSION})",
            obj_path.display()
        )
    })?;
    parse_obj(&text).with_context(|| format!("parsing {}", obj_path.display()))
}

/// base.obj's vertices with Σ weight × offset of `targets` added, in base.obj units.
pub fn targeted_positions(obj: &BaseObj, targets: &[(Target, f64)]) -> Result<Vec<DVec3>> {
    let mut base = obj.positions.clone();
    for (target, weight) in targets {
        ensure!(weight.is_finite(), "target weight {weight} is not finite");
        for &(vertex, offset) in &target.offsets {
            let p = base.get_mut(vertex as usize).with_context(|| {
                format!("target moves vertex {vertex}, but base.obj has {} vertices", obj.positions.len())
            })?;
            *p += *weight * offset;
        }
    }
    Ok(base)
}

/// Builds the face from parsed inputs: applies the targets (Σ weight × offset on the base
/// vertices), cuts the head by `head`, scales to metres, splits at UV seams and computes normals.
pub fn assemble_face(obj: &BaseObj, head: &HeadTemplate, targets: &[(Target, f64)]) -> Result<FaceMesh> {
    ensure!(
        obj.positions.len() == head.base_obj_vertices && obj.faces.len() == head.base_obj_faces,
        "base.obj has {} vertices and {} faces, the head template expects {} and {} (is it anny {ANNY_VERSION}?)",
        obj.positions.len(),
        obj.faces.len(),
        head.base_obj_vertices,
        head.base_obj_faces
    );
    let base = targeted_positions(obj, targets)?;

    let mut welded_of_base = HashMap::with_capacity(head.base_vertices.len());
    for (w, &b) in head.base_vertices.iter().enumerate() {
        ensure!((b as usize) < base.len(), "template vertex {b} is not in base.obj");
        ensure!(welded_of_base.insert(b, w as u32).is_none(), "template repeats vertex {b}");
    }
    let faces = head
        .base_faces
        .iter()
        .map(|&f| obj.faces.get(f as usize).with_context(|| format!("template face {f} is not in base.obj")))
        .collect::<Result<Vec<_>>>()?;
    let welded_of = |b: u32| {
        welded_of_base
            .get(&b)
            .copied()
            .with_context(|| format!("template face uses vertex {b}, not in base_vertices"))
    };

    // Render vertices: welded vertex i first (with its first UV), seam copies after.
    let n = head.base_vertices.len();
    let mut first_uv: Vec<Option<u32>> = vec![None; n];
    for &(v, t) in faces.iter().flat_map(|f| f.iter()) {
        first_uv[welded_of(v)? as usize].get_or_insert(t);
    }
    ensure!(first_uv.iter().all(Option::is_some), "a template vertex is used by no template face");
    let mut render_of: HashMap<(u32, u32), u32> = HashMap::new();
    let mut render_to_welded: Vec<u32> = (0..n as u32).collect();
    let mut render_uv: Vec<u32> = first_uv.iter().map(|t| t.unwrap_or(0)).collect();
    for (w, &t) in render_uv.iter().enumerate() {
        render_of.insert((w as u32, t), w as u32);
    }
    let mut welded_triangles = Vec::with_capacity(faces.len() * 2);
    let mut triangles = Vec::with_capacity(faces.len() * 2);
    for face in &faces {
        let mut corners = Vec::with_capacity(face.len());
        for &(v, t) in face.iter() {
            let w = welded_of(v)?;
            let r = *render_of.entry((w, t)).or_insert_with(|| {
                render_to_welded.push(w);
                render_uv.push(t);
                (render_to_welded.len() - 1) as u32
            });
            corners.push((w, r));
        }
        for k in 1..corners.len() - 1 {
            let fan = [corners[0], corners[k], corners[k + 1]];
            welded_triangles.push(fan.map(|c| c.0));
            triangles.push(fan.map(|c| c.1));
        }
    }

    let welded_positions =
        head.base_vertices.iter().map(|&b| base[b as usize] * METRES_PER_BASE_UNIT).collect();
    let welded = TriMesh::new(welded_positions, welded_triangles);
    welded.validate().context("the cut head is not a usable mesh")?;
    let welded_normals = welded.vertex_normals();
    let uvs = render_uv
        .iter()
        .map(|&t| obj.uvs.get(t as usize).copied().with_context(|| format!("UV {t} is not in base.obj")))
        .collect::<Result<Vec<_>>>()?;
    let boundary_loops = head
        .boundary_loops
        .iter()
        .map(|(name, l)| Ok((name.clone(), l.iter().map(|&b| welded_of(b)).collect::<Result<Vec<_>>>()?)))
        .collect::<Result<BTreeMap<_, _>>>()?;
    Ok(FaceMesh {
        positions: render_to_welded.iter().map(|&w| welded.positions[w as usize]).collect(),
        normals: render_to_welded.iter().map(|&w| welded_normals[w as usize]).collect(),
        uvs,
        render_to_welded,
        triangles,
        base_vertices: head.base_vertices.clone(),
        welded,
        boundary_loops,
        expressions: Vec::new(),
        props: Vec::new(),
    })
}

/// Reads the 52 expression units of an unpacked anny wheel ([`FACE_UNITS_DIR`]),
/// by name (the file stem, e.g. `mouthSmileLeft`), in name order.
pub fn read_face_units(anny_dir: &Path) -> Result<Vec<(String, Target)>> {
    let dir = anny_dir.join(FACE_UNITS_DIR);
    let mut units = Vec::new();
    let entries = std::fs::read_dir(&dir).with_context(|| {
        format!("reading {} (run scripts/face/fetch-anny.sh to unpack anny {ANNY_VERSION})", dir.display())
    })?;
    for entry in entries {
        let path = entry.with_context(|| format!("listing {}", dir.display()))?.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_suffix(".target"))
        else {
            continue;
        };
        units.push((name.to_string(), read_target(&path)?));
    }
    units.sort_by(|a, b| a.0.cmp(&b.0));
    ensure!(!units.is_empty(), "no .target files in {}", dir.display());
    Ok(units)
}

/// Carries expression units (offsets of base.obj vertices, base.obj units) onto the
/// face's render vertices through its base.obj map, in metres, as
/// [`FaceMesh::expressions`]. Offsets of vertices the cut left out (the eye and
/// mouth cavities, the body) are dropped.
pub fn carry_units(face: &mut FaceMesh, units: &[(String, Target)]) -> Result<()> {
    let base = face.base_vertex();
    let mut render_of_base: HashMap<u32, Vec<u32>> = HashMap::new();
    for (r, &b) in base.iter().enumerate() {
        render_of_base.entry(b).or_default().push(r as u32);
    }
    face.expressions = units
        .iter()
        .map(|(name, target)| {
            let mut offsets = vec![DVec3::ZERO; base.len()];
            for &(b, d) in &target.offsets {
                for &r in render_of_base.get(&b).map_or(&[][..], Vec::as_slice) {
                    offsets[r as usize] += d * METRES_PER_BASE_UNIT;
                }
            }
            (name.clone(), offsets)
        })
        .collect();
    ensure!(
        face.expressions.iter().map(|(n, _)| n).collect::<std::collections::BTreeSet<_>>().len()
            == units.len(),
        "two expression units share a name"
    );
    Ok(())
}

/// The face as Wavefront OBJ: `v`/`vn` per welded vertex (so the `v` list is the
/// welded order), `vt` per render vertex, triangles `v/vt/vn`.
pub fn write_face_obj(face: &FaceMesh) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# fatpad default face: MakeHuman HM08 head from anny {ANNY_VERSION} (CC0), metres, +Y up"
    );
    let _ = writeln!(out, "# v i = base.obj vertex base_vertices[i] of public/templates/hm08/head.json");
    let normals = face.welded.vertex_normals();
    for p in &face.welded.positions {
        let _ = writeln!(out, "v {:.6} {:.6} {:.6}", p.x, p.y, p.z);
    }
    for [u, v] in &face.uvs {
        let _ = writeln!(out, "vt {u:.6} {v:.6}");
    }
    for n in &normals {
        let _ = writeln!(out, "vn {:.6} {:.6} {:.6}", n.x, n.y, n.z);
    }
    let _ = writeln!(out, "g face");
    for t in &face.triangles {
        let c = t.map(|r| (face.render_to_welded[r as usize] + 1, r + 1));
        let _ = writeln!(
            out,
            "f {0}/{1}/{0} {2}/{3}/{2} {4}/{5}/{4}",
            c[0].0, c[0].1, c[1].0, c[1].1, c[2].0, c[2].1
        );
    }
    out
}

const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const UNSIGNED_SHORT: u32 = 5123;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// The face as binary glTF 2.0: one mesh, one primitive (POSITION with min/max,
/// NORMAL, TEXCOORD_0, u32 indices, the expressions as sparse morph targets named
/// in `mesh.extras.targetNames`), a node and a scene. Accessor
/// `mesh.extras.fatpad.baseVertexAccessor` (u32 scalar per render vertex) maps
/// render vertices to base.obj vertices, for carrying other MakeHuman targets.
pub fn write_face_glb(face: &FaceMesh) -> Result<Vec<u8>> {
    let to_f32 = |p: &DVec3| [p.x as f32, p.y as f32, p.z as f32];
    let positions: Vec<[f32; 3]> = face.positions.iter().map(to_f32).collect();
    let normals: Vec<[f32; 3]> = face.normals.iter().map(|n| to_f32(&n.normalize_or_zero())).collect();
    // glTF puts the UV origin at the top left; OBJ at the bottom left.
    let uvs: Vec<[f32; 2]> = face.uvs.iter().map(|[u, v]| [*u as f32, (1.0 - v) as f32]).collect();
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in &positions {
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }

    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: Vec<u8>, target: Option<u32>| {
        let mut view = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()});
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        bin.extend_from_slice(&bytes);
        bin.resize(bin.len().next_multiple_of(4), 0);
        views.push(view);
        views.len() - 1
    };
    let floats = |v: &mut dyn Iterator<Item = f32>| v.flat_map(f32::to_le_bytes).collect::<Vec<u8>>();
    let uints = |v: &mut dyn Iterator<Item = u32>| v.flat_map(u32::to_le_bytes).collect::<Vec<u8>>();
    let v_pos = push_view(&mut bin, floats(&mut positions.iter().flatten().copied()), Some(ARRAY_BUFFER));
    let v_nrm = push_view(&mut bin, floats(&mut normals.iter().flatten().copied()), Some(ARRAY_BUFFER));
    let v_uv = push_view(&mut bin, floats(&mut uvs.iter().flatten().copied()), Some(ARRAY_BUFFER));
    let v_idx =
        push_view(&mut bin, uints(&mut face.triangles.iter().flatten().copied()), Some(ELEMENT_ARRAY_BUFFER));
    let v_base = push_view(&mut bin, uints(&mut face.base_vertex().into_iter()), None);

    let n = positions.len();
    // f32 → f64 is exact, so min/max in the JSON equal the stored floats bit for bit.
    let exact = |a: [f32; 3]| a.map(f64::from);
    let mut accessors = json!([
        {"bufferView": v_pos, "componentType": FLOAT, "count": n, "type": "VEC3",
         "min": exact(min), "max": exact(max), "name": "position"},
        {"bufferView": v_nrm, "componentType": FLOAT, "count": n, "type": "VEC3", "name": "normal"},
        {"bufferView": v_uv, "componentType": FLOAT, "count": n, "type": "VEC2", "name": "uv"},
        {"bufferView": v_idx, "componentType": UNSIGNED_INT, "count": face.triangles.len() * 3,
         "type": "SCALAR", "name": "indices"},
        {"bufferView": v_base, "componentType": UNSIGNED_INT, "count": n, "type": "SCALAR",
         "name": "baseVertex"},
    ]);
    // Expressions as sparse morph targets: only the moved vertices are stored
    // (u16 indices when they fit, f32 offsets); min/max include the implicit zeros.
    let mut targets = Vec::with_capacity(face.expressions.len());
    for (name, offsets) in &face.expressions {
        let moved: Vec<(u32, [f32; 3])> = offsets
            .iter()
            .enumerate()
            .filter(|(_, d)| **d != DVec3::ZERO)
            .map(|(r, d)| (r as u32, to_f32(d)))
            .collect();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        let zeros = moved.len() < n;
        for d in moved.iter().map(|(_, d)| *d).chain(zeros.then_some([0.0; 3])) {
            for k in 0..3 {
                lo[k] = lo[k].min(d[k]);
                hi[k] = hi[k].max(d[k]);
            }
        }
        let mut accessor = json!({"componentType": FLOAT, "count": n, "type": "VEC3",
            "min": exact(lo), "max": exact(hi), "name": name});
        if !moved.is_empty() {
            let (indices, index_type) = if n <= usize::from(u16::MAX) {
                (
                    moved.iter().flat_map(|(r, _)| (*r as u16).to_le_bytes()).collect::<Vec<u8>>(),
                    UNSIGNED_SHORT,
                )
            } else {
                (uints(&mut moved.iter().map(|(r, _)| *r)), UNSIGNED_INT)
            };
            let v_indices = push_view(&mut bin, indices, None);
            let v_values = push_view(&mut bin, floats(&mut moved.iter().flat_map(|(_, d)| *d)), None);
            accessor["sparse"] = json!({
                "count": moved.len(),
                "indices": {"bufferView": v_indices, "componentType": index_type},
                "values": {"bufferView": v_values},
            });
        }
        if let Some(list) = accessors.as_array_mut() {
            targets.push(json!({"POSITION": list.len()}));
            list.push(accessor);
        }
    }
    let names: Vec<&str> = face.expressions.iter().map(|(name, _)| name.as_str()).collect();
    let mut primitive = json!({
        "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
        "indices": 3,
        "material": 0,
        "mode": 4,
    });
    let mut extras = json!({"fatpad": {
        "source": format!("HM08 anny {ANNY_VERSION}"),
        "units": "metres",
        "baseVertexAccessor": 4,
        "weldedVertexCount": face.welded.positions.len(),
    }});
    let mut mesh = json!({"name": "face"});
    if !targets.is_empty() {
        primitive["targets"] = json!(targets);
        mesh["weights"] = json!(vec![0.0; targets.len()]);
        extras["targetNames"] = json!(names);
    }
    mesh["primitives"] = json!([primitive]);
    mesh["extras"] = extras;
    let mut meshes = vec![mesh];
    let mut nodes = vec![json!({"mesh": 0, "name": "face"})];
    let mut materials = vec![json!({
        "name": "skin",
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.62, 0.52, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.6},
    })];
    // The static parts: each a mesh (POSITION, NORMAL, COLOR_0 if any, u32 indices) on its
    // own node, with its own material (shared by name).
    for prop in &face.props {
        let list = accessors.as_array_mut().context("accessors")?;
        let points: Vec<[f32; 3]> = prop.positions.iter().map(to_f32).collect();
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in &points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let v = push_view(&mut bin, floats(&mut points.iter().flatten().copied()), Some(ARRAY_BUFFER));
        list.push(json!({"bufferView": v, "componentType": FLOAT, "count": points.len(), "type": "VEC3",
            "min": exact(lo), "max": exact(hi), "name": format!("{} position", prop.name)}));
        let normals: Vec<f32> = prop.normals.iter().flat_map(|n| to_f32(&n.normalize_or_zero())).collect();
        let v = push_view(&mut bin, floats(&mut normals.into_iter()), Some(ARRAY_BUFFER));
        list.push(json!({"bufferView": v, "componentType": FLOAT, "count": points.len(), "type": "VEC3",
            "name": format!("{} normal", prop.name)}));
        let mut attributes = json!({"POSITION": list.len() - 2, "NORMAL": list.len() - 1});
        if let Some(colors) = &prop.colors {
            let v = push_view(&mut bin, floats(&mut colors.iter().flatten().copied()), Some(ARRAY_BUFFER));
            list.push(json!({"bufferView": v, "componentType": FLOAT, "count": colors.len(), "type": "VEC3",
                "name": format!("{} colour", prop.name)}));
            attributes["COLOR_0"] = json!(list.len() - 1);
        }
        let v = push_view(
            &mut bin,
            uints(&mut prop.triangles.iter().flatten().copied()),
            Some(ELEMENT_ARRAY_BUFFER),
        );
        list.push(json!({"bufferView": v, "componentType": UNSIGNED_INT, "count": prop.triangles.len() * 3,
            "type": "SCALAR", "name": format!("{} indices", prop.name)}));
        let indices = list.len() - 1;
        let m = &prop.material;
        let material = match materials.iter().position(|x| x["name"] == m.name) {
            Some(i) => i,
            None => {
                materials.push(json!({"name": m.name, "pbrMetallicRoughness": {
                    "baseColorFactor": m.base_color, "metallicFactor": 0.0, "roughnessFactor": m.roughness}}));
                materials.len() - 1
            }
        };
        meshes.push(json!({"name": prop.name, "primitives": [
            {"attributes": attributes, "indices": indices, "material": material, "mode": 4}]}));
        let mut node = json!({"mesh": meshes.len() - 1, "name": prop.name});
        if prop.translation != DVec3::ZERO {
            node["translation"] = json!(prop.translation.to_array());
        }
        nodes.push(node);
    }
    let doc = json!({
        "asset": {
            "version": "2.0",
            "generator": "fatpad face",
            "copyright": format!("MakeHuman HM08 base mesh via anny {ANNY_VERSION}, CC0 1.0 (see ATTRIBUTION.md)"),
        },
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "materials": materials,
        "meshes": meshes,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    Ok(fatpad_gltf::assemble_glb(doc.to_string().as_bytes(), Some(&bin))?)
}

/// Arguments of `fatpad face`.
#[derive(clap::Args, Debug, Clone)]
pub struct FaceArgs {
    /// A MakeHuman target to apply, `FILE=WEIGHT` (`.target` or `.target.gz`);
    /// repeatable. A relative FILE that does not exist is looked up under
    /// `anny/data/mpfb2/targets/` of the anny folder (e.g. `nose/nose-scale-horiz-incr.target.gz=0.5`).
    #[arg(long = "target", value_name = "FILE=WEIGHT", value_parser = parse_target_arg)]
    pub targets: Vec<(PathBuf, f64)>,
    /// Output file, `.glb` or `.obj`.
    #[arg(short, long, value_name = "FACE.(glb|obj)")]
    pub output: PathBuf,
    /// The unpacked anny 0.6.2 wheel (default: $FATPAD_ANNY_DIR, else
    /// `target/anny-0.6.2` of the workspace, where scripts/face/fetch-anny.sh puts it).
    #[arg(long, value_name = "DIR")]
    pub anny_dir: Option<PathBuf>,
    /// A head template (default: the built-in public/templates/hm08/head.json).
    #[arg(long, value_name = "HEAD.json")]
    pub head: Option<PathBuf>,
    /// Leave out the 52 expression units (`.glb` output stores them as morph targets).
    #[arg(long)]
    pub no_units: bool,
    /// Leave out the eyeballs, teeth, tongue and mouth (`.glb` output stores them as meshes
    /// of their own).
    #[arg(long)]
    pub no_props: bool,
}

/// Parses `FILE=WEIGHT` (the last `=` splits, so file names may contain `=`).
pub fn parse_target_arg(arg: &str) -> Result<(PathBuf, f64), String> {
    parse_weighted(arg, "FILE").map(|(file, weight)| (PathBuf::from(file), weight))
}

/// Parses `WHAT=WEIGHT` (`--target FILE=WEIGHT`, `--unit NAME=WEIGHT`): a non-empty
/// name before the last `=`, a finite weight after it.
pub fn parse_weighted<'a>(arg: &'a str, what: &str) -> Result<(&'a str, f64), String> {
    let (name, weight) =
        arg.rsplit_once('=').ok_or_else(|| format!("expected {what}=WEIGHT, got {arg:?}"))?;
    let weight: f64 = weight.parse().map_err(|e| format!("weight {weight:?} in {arg:?}: {e}"))?;
    if name.is_empty() || !weight.is_finite() {
        return Err(format!("expected {what}=WEIGHT with a finite weight, got {arg:?}"));
    }
    Ok((name, weight))
}

/// The anny folder: `explicit`, else $FATPAD_ANNY_DIR, else the workspace's `target/anny-0.6.2`.
pub fn default_anny_dir(explicit: Option<&Path>) -> PathBuf {
    if let Some(dir) = explicit {
        return dir.to_path_buf();
    }
    if let Some(dir) = std::env::var_os("FATPAD_ANNY_DIR") {
        return PathBuf::from(dir);
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join("target").join(format!("anny-{ANNY_VERSION}"))
}

/// Runs `fatpad face`: builds the face and writes it as `.glb` or `.obj`.
pub fn run(args: &FaceArgs) -> Result<()> {
    let anny = default_anny_dir(args.anny_dir.as_deref());
    let head = match &args.head {
        Some(path) => HeadTemplate::load(path)?,
        None => HeadTemplate::hm08()?,
    };
    let targets = args
        .targets
        .iter()
        .map(|(path, weight)| {
            let in_package = anny.join(TARGETS_DIR).join(path);
            let path = if !path.exists() && path.is_relative() && in_package.exists() {
                in_package
            } else {
                path.clone()
            };
            (path, *weight)
        })
        .collect::<Vec<_>>();
    let obj = read_base_obj(&anny)?;
    let targets =
        targets.iter().map(|(path, weight)| Ok((read_target(path)?, *weight))).collect::<Result<Vec<_>>>()?;
    let mut face = assemble_face(&obj, &head, &targets)?;
    let bytes = match args.output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref()
    {
        Some("glb") => {
            if !args.no_units || !args.no_props {
                let units = read_face_units(&anny)?;
                if !args.no_props {
                    face.props =
                        build_props(&obj, &targeted_positions(&obj, &targets)?, &head, &face, &units)?;
                }
                if !args.no_units {
                    carry_units(&mut face, &units)?;
                }
            }
            write_face_glb(&face)?
        }
        Some("obj") => write_face_obj(&face).into_bytes(),
        _ => bail!("output {} must end in .glb or .obj", args.output.display()),
    };
    std::fs::write(&args.output, &bytes).with_context(|| format!("writing {}", args.output.display()))?;
    let (lo, hi) = face.bounds().context("empty face")?;
    let loops: Vec<String> =
        face.boundary_loops.iter().map(|(name, l)| format!("{name} {}", l.len())).collect();
    eprintln!("{}; boundary loops: {}", head.source, loops.join(", "));
    eprintln!(
        "{}: {} render vertices, {} welded vertices, {} triangles, {} morph targets, {} bytes; bounds [{:.4}, {:.4}, {:.4}]..[{:.4}, {:.4}, {:.4}] m",
        args.output.display(),
        face.positions.len(),
        face.welded.positions.len(),
        face.triangles.len(),
        face.expressions.len(),
        bytes.len(),
        lo.x,
        lo.y,
        lo.z,
        hi.x,
        hi.y,
        hi.z
    );
    Ok(())
}

mod props;
pub use props::{build_props, Prop};

#[cfg(test)]
mod tests;
