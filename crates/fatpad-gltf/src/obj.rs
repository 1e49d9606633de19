//! Wavefront OBJ import (polygonal subset; see the crate documentation).

use std::borrow::Cow;
use std::collections::HashMap;
use std::ops::Range;

use fatpad_core::DVec3;

use crate::{finish, FileMesh, Group, ImportError, ImportWarning, ImportedMesh, MeshFormat, RenderVertices};

/// A face corner: 0-based `v`, `vt`, `vn` indices, resolved but not yet range-checked
/// (positive indices may refer forward).
#[derive(Clone, Copy)]
struct Corner {
    v: i64,
    vt: Option<i64>,
    vn: Option<i64>,
}

/// A face: its line and its corners in `corners`.
struct Polygon {
    line: usize,
    start: usize,
    len: usize,
}

/// Statements of free-form geometry, which this reader cannot turn into triangles.
const FREE_FORM: &[&str] = &[
    "cstype", "deg", "bmat", "step", "curv", "curv2", "surf", "parm", "trim", "hole", "scrv", "sp", "end",
    "con",
];

fn syntax(line: usize, message: impl Into<String>) -> ImportError {
    ImportError::ObjSyntax { line, message: message.into() }
}

/// Parses `n` required numbers (and ignores any after them).
fn numbers<'t>(
    line: usize,
    keyword: &str,
    tokens: &mut impl Iterator<Item = &'t str>,
    required: usize,
    optional: usize,
) -> Result<[f64; 3], ImportError> {
    let mut out = [0.0; 3];
    for (k, slot) in out.iter_mut().enumerate().take(required + optional) {
        match tokens.next() {
            Some(t) => {
                *slot = t
                    .parse::<f64>()
                    .map_err(|_| syntax(line, format!("`{keyword}`: \"{t}\" is not a number")))?
            }
            None if k < required => {
                return Err(syntax(line, format!("`{keyword}` needs {required} numbers, found {k}")))
            }
            None => break,
        }
    }
    Ok(out)
}

/// Resolves one OBJ index (1-based, or negative relative to `count` so far) to 0-based.
fn resolve(line: usize, kind: &'static str, text: &str, count: usize) -> Result<i64, ImportError> {
    let index: i64 =
        text.parse().map_err(|_| syntax(line, format!("face {kind} index \"{text}\" is not an integer")))?;
    match index {
        0 => Err(syntax(line, format!("face {kind} index 0 is invalid (OBJ indices start at 1)"))),
        i if i > 0 => Ok(i - 1),
        i => {
            let r = count as i64 + i;
            if r < 0 {
                Err(ImportError::ObjIndexOutOfRange { line, kind, index: i, count })
            } else {
                Ok(r)
            }
        }
    }
}

/// One face corner of an OBJ file: 0-based `v`, `vt` and `vn` indices, range-checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ObjCorner {
    /// Index into [`ObjPolygons::positions`].
    pub v: u32,
    /// Index into [`ObjPolygons::uvs`], if the corner names one.
    pub vt: Option<u32>,
    /// Index into [`ObjPolygons::normals`], if the corner names one.
    pub vn: Option<u32>,
}

/// One `f` (or `fo`) statement: its line and its corners, a range of [`ObjPolygons::corners`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObjFace {
    /// 1-based line number of the statement.
    pub line: usize,
    /// Its corners (at least three), as a range of [`ObjPolygons::corners`].
    pub corners: Range<usize>,
    /// The `g` / `o` statement in force ([`ObjPolygons::groups`] index), if any.
    pub group: Option<usize>,
}

/// An OBJ file at corner level, as written: `v`, `vt`, `vn` lists, every polygon
/// with its per-corner indices, the `g` / `o` statements. [`read_obj`] triangulates
/// it; tools that need the file's own corners (the default face's UV seams) read
/// this directly.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObjPolygons {
    /// `v` lines, in file order and units.
    pub positions: Vec<DVec3>,
    /// `vt` lines (u, v) as written (v up).
    pub uvs: Vec<[f64; 2]>,
    /// `vn` lines as written (not normalised).
    pub normals: Vec<DVec3>,
    /// Every face's corners, face after face.
    pub corners: Vec<ObjCorner>,
    /// `f` / `fo` statements in file order.
    pub faces: Vec<ObjFace>,
    /// `g` / `o` statements in file order: the name (`default` when empty) and the
    /// index of the first face after it.
    pub groups: Vec<(String, usize)>,
    /// The first non-empty `o` name.
    pub name: Option<String>,
}

impl ObjPolygons {
    /// The corners of face `f`.
    pub fn face_corners(&self, face: &ObjFace) -> &[ObjCorner] {
        self.corners.get(face.corners.clone()).unwrap_or(&[])
    }

    /// The name of face `f`'s group, if it has one.
    pub fn group_name(&self, face: &ObjFace) -> Option<&str> {
        face.group.and_then(|g| self.groups.get(g)).map(|(name, _)| name.as_str())
    }
}

/// Reads an OBJ file's polygons at corner level (the syntax of [`read_obj`]; every
/// index resolved and range-checked, nothing triangulated or welded).
pub fn read_obj_polygons(text: &str) -> Result<ObjPolygons, ImportError> {
    let mut positions: Vec<DVec3> = Vec::new();
    let mut uvs: Vec<[f64; 2]> = Vec::new();
    let mut normals: Vec<DVec3> = Vec::new();
    let mut corners: Vec<Corner> = Vec::new();
    let mut polygons: Vec<Polygon> = Vec::new();
    let mut groups: Vec<(String, usize)> = Vec::new();
    let mut name = None;

    let trim_cr = |s: &'_ str| -> String { s.strip_suffix('\r').unwrap_or(s).to_string() };
    let mut physical = text.split('\n').enumerate();
    while let Some((i, raw)) = physical.next() {
        let line = i + 1;
        let mut logical: Cow<'_, str> = Cow::Borrowed(raw.strip_suffix('\r').unwrap_or(raw));
        while logical.ends_with('\\') {
            let mut joined = logical.into_owned();
            joined.pop();
            if let Some((_, next)) = physical.next() {
                joined.push(' ');
                joined.push_str(&trim_cr(next));
            }
            logical = Cow::Owned(joined);
        }
        let content = match logical.find('#') {
            Some(k) => &logical[..k],
            None => &logical[..],
        };
        let mut tokens = content.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else { continue };
        match keyword {
            "v" => {
                let [x, y, z] = numbers(line, "v", &mut tokens, 3, 0)?;
                positions.push(DVec3::new(x, y, z));
            }
            "vt" => {
                let [u, v, _] = numbers(line, "vt", &mut tokens, 1, 1)?;
                uvs.push([u, v]);
            }
            "vn" => {
                let [x, y, z] = numbers(line, "vn", &mut tokens, 3, 0)?;
                normals.push(DVec3::new(x, y, z));
            }
            "f" | "fo" => {
                let start = corners.len();
                for corner in tokens {
                    let mut parts = corner.split('/');
                    let v = parts.next().unwrap_or("");
                    let vt = parts.next().filter(|s| !s.is_empty());
                    let vn = parts.next().filter(|s| !s.is_empty());
                    if v.is_empty() || parts.next().is_some() {
                        return Err(syntax(
                            line,
                            format!("face corner \"{corner}\" is not v, v/vt, v//vn or v/vt/vn"),
                        ));
                    }
                    corners.push(Corner {
                        v: resolve(line, "v", v, positions.len())?,
                        vt: vt.map(|t| resolve(line, "vt", t, uvs.len())).transpose()?,
                        vn: vn.map(|t| resolve(line, "vn", t, normals.len())).transpose()?,
                    });
                }
                let len = corners.len() - start;
                if len < 3 {
                    return Err(syntax(line, format!("a face needs at least 3 corners, found {len}")));
                }
                polygons.push(Polygon { line, start, len });
            }
            "g" | "o" => {
                let group = tokens.collect::<Vec<_>>().join(" ");
                if keyword == "o" && name.is_none() && !group.is_empty() {
                    name = Some(group.clone());
                }
                groups.push((if group.is_empty() { "default".into() } else { group }, polygons.len()));
            }
            k if FREE_FORM.contains(&k) => {
                return Err(syntax(line, format!("free-form geometry (`{k}`) is not supported")));
            }
            // usemtl, mtllib, s, l, p, vp, mg, lod, … carry nothing the mesh needs.
            _ => {}
        }
    }

    // Range checks (positive indices may point forward, so they wait until the end).
    let too_large = || ImportError::TooLarge { what: "more than 2^32 OBJ vertices".into() };
    if [positions.len(), uvs.len(), normals.len()].iter().any(|&n| n > u32::MAX as usize) {
        return Err(too_large());
    }
    let check = |line: usize, kind: &'static str, index: i64, count: usize| {
        if index < 0 || index as u64 >= count as u64 {
            Err(ImportError::ObjIndexOutOfRange { line, kind, index: index + 1, count })
        } else {
            Ok(index as u32)
        }
    };
    let mut checked = Vec::with_capacity(corners.len());
    let mut faces = Vec::with_capacity(polygons.len());
    let (mut group, mut next_group) = (None, 0);
    for (f, p) in polygons.iter().enumerate() {
        while groups.get(next_group).is_some_and(|&(_, first)| first <= f) {
            group = Some(next_group);
            next_group += 1;
        }
        for c in corners.get(p.start..p.start + p.len).unwrap_or(&[]) {
            checked.push(ObjCorner {
                v: check(p.line, "v", c.v, positions.len())?,
                vt: c.vt.map(|t| check(p.line, "vt", t, uvs.len())).transpose()?,
                vn: c.vn.map(|t| check(p.line, "vn", t, normals.len())).transpose()?,
            });
        }
        faces.push(ObjFace { line: p.line, corners: p.start..p.start + p.len, group });
    }
    Ok(ObjPolygons { positions, uvs, normals, corners: checked, faces, groups, name })
}

/// Reads an OBJ file's polygonal geometry. `v` order is the file vertex order.
pub fn read_obj(text: &str) -> Result<ImportedMesh, ImportError> {
    let ObjPolygons { positions, uvs, normals, corners, faces, groups: statements, name } =
        read_obj_polygons(text)?;
    let too_large = || ImportError::TooLarge { what: "more than 2^32 OBJ vertices".into() };
    let mut missing_vt = None;
    let mut missing_vn = None;
    for f in &faces {
        for c in corners.get(f.corners.clone()).unwrap_or(&[]) {
            if c.vt.is_none() {
                missing_vt = missing_vt.or(Some(f.line));
            }
            if c.vn.is_none() {
                missing_vn = missing_vn.or(Some(f.line));
            }
        }
    }
    let mut warnings = Vec::new();
    let mut keep = |missing: Option<usize>, present: bool, attribute: &'static str| match missing {
        None => true,
        Some(line) => {
            if present {
                warnings.push(ImportWarning::DroppedAttribute {
                    attribute,
                    reason: format!("line {line} has a face corner without it"),
                });
            }
            false
        }
    };
    let keep_vt = keep(missing_vt, corners.iter().any(|c| c.vt.is_some()), "vt");
    let keep_vn = keep(missing_vn, corners.iter().any(|c| c.vn.is_some()), "vn");

    // Fan triangulation from the first corner; render vertices are distinct
    // (v, vt, vn) triples when UVs or normals are kept.
    let triangle_count = faces.iter().map(|f| f.corners.len() - 2).sum();
    let mut triangles = Vec::with_capacity(triangle_count);
    let mut render_triangles = Vec::with_capacity(triangle_count);
    let mut render_index: HashMap<(u32, Option<u32>, Option<u32>), u32> = HashMap::new();
    let mut file_vertex = Vec::new();
    let mut render_uvs = Vec::new();
    let mut render_normals = Vec::new();
    let per_corner = keep_vt || keep_vn;
    let mut render_of = |c: &ObjCorner| -> Result<u32, ImportError> {
        if !per_corner {
            return Ok(c.v);
        }
        let key = (c.v, c.vt.filter(|_| keep_vt), c.vn.filter(|_| keep_vn));
        if let Some(&r) = render_index.get(&key) {
            return Ok(r);
        }
        let r = u32::try_from(file_vertex.len()).map_err(|_| too_large())?;
        file_vertex.push(c.v);
        if let Some(t) = key.1 {
            render_uvs.push(uvs.get(t as usize).copied().unwrap_or_default());
        }
        if let Some(t) = key.2 {
            render_normals.push(normals.get(t as usize).copied().unwrap_or_default());
        }
        render_index.insert(key, r);
        Ok(r)
    };
    // The first triangle of each face, for the groups' ranges.
    let mut first_triangle = Vec::with_capacity(faces.len() + 1);
    for f in &faces {
        first_triangle.push(triangles.len());
        let cs = corners.get(f.corners.clone()).unwrap_or(&[]);
        let Some(first) = cs.first() else { continue };
        for pair in cs[1..].windows(2) {
            let tri = [first, &pair[0], &pair[1]];
            triangles.push(tri.map(|c| c.v));
            render_triangles.push([render_of(tri[0])?, render_of(tri[1])?, render_of(tri[2])?]);
        }
    }
    first_triangle.push(triangles.len());
    let render = if per_corner {
        RenderVertices {
            file_vertex,
            normals: keep_vn.then_some(render_normals),
            uvs: keep_vt.then_some(render_uvs),
            triangles: render_triangles,
        }
    } else {
        RenderVertices {
            file_vertex: (0..positions.len() as u32).collect(),
            normals: None,
            uvs: None,
            triangles: render_triangles,
        }
    };

    let mut groups = Vec::new();
    let triangle_at = |face: usize| first_triangle.get(face).copied().unwrap_or(triangles.len());
    for (k, (group, first_face)) in statements.iter().enumerate() {
        let start = triangle_at(*first_face);
        let end = statements.get(k + 1).map_or(triangles.len(), |(_, f)| triangle_at(*f));
        if end > start {
            groups.push(Group { name: group.clone(), triangles: start..end });
        }
    }

    finish(FileMesh {
        format: MeshFormat::Obj,
        name,
        positions,
        triangles,
        render,
        groups,
        warnings,
        extras: None,
    })
}
