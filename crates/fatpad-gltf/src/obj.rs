//! Wavefront OBJ import (polygonal subset; see the crate documentation).

use std::borrow::Cow;
use std::collections::HashMap;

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

/// Reads an OBJ file's polygonal geometry. `v` order is the file vertex order.
pub fn read_obj(text: &str) -> Result<ImportedMesh, ImportError> {
    let mut positions: Vec<DVec3> = Vec::new();
    let mut uvs: Vec<[f64; 2]> = Vec::new();
    let mut normals: Vec<DVec3> = Vec::new();
    let mut corners: Vec<Corner> = Vec::new();
    let mut polygons: Vec<Polygon> = Vec::new();
    let mut group_starts: Vec<(String, usize)> = Vec::new();
    let mut triangle_count = 0usize;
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
                triangle_count += len - 2;
            }
            "g" | "o" => {
                let group = tokens.collect::<Vec<_>>().join(" ");
                if keyword == "o" && name.is_none() && !group.is_empty() {
                    name = Some(group.clone());
                }
                group_starts.push((if group.is_empty() { "default".into() } else { group }, triangle_count));
            }
            k if FREE_FORM.contains(&k) => {
                return Err(syntax(line, format!("free-form geometry (`{k}`) is not supported")));
            }
            // usemtl, mtllib, s, l, p, vp, mg, lod, … carry nothing the mesh needs.
            _ => {}
        }
    }

    // Range checks (positive indices may point forward, so they wait until the end).
    let check = |line: usize, kind: &'static str, index: i64, count: usize| {
        if index < 0 || index as u64 >= count as u64 {
            Err(ImportError::ObjIndexOutOfRange { line, kind, index: index + 1, count })
        } else {
            Ok(())
        }
    };
    let too_large = || ImportError::TooLarge { what: "more than 2^32 OBJ vertices".into() };
    if positions.len() > u32::MAX as usize {
        return Err(too_large());
    }
    let mut missing_vt = None;
    let mut missing_vn = None;
    for p in &polygons {
        for c in corners.get(p.start..p.start + p.len).unwrap_or(&[]) {
            check(p.line, "v", c.v, positions.len())?;
            match c.vt {
                Some(t) => check(p.line, "vt", t, uvs.len())?,
                None => missing_vt = missing_vt.or(Some(p.line)),
            }
            match c.vn {
                Some(t) => check(p.line, "vn", t, normals.len())?,
                None => missing_vn = missing_vn.or(Some(p.line)),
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
    let mut triangles = Vec::with_capacity(triangle_count);
    let mut render_triangles = Vec::with_capacity(triangle_count);
    let mut render_index: HashMap<(i64, i64, i64), u32> = HashMap::new();
    let mut file_vertex = Vec::new();
    let mut render_uvs = Vec::new();
    let mut render_normals = Vec::new();
    let per_corner = keep_vt || keep_vn;
    let mut render_of = |c: &Corner| -> Result<u32, ImportError> {
        if !per_corner {
            return Ok(c.v as u32);
        }
        let key =
            (c.v, if keep_vt { c.vt.unwrap_or(0) } else { -1 }, if keep_vn { c.vn.unwrap_or(0) } else { -1 });
        if let Some(&r) = render_index.get(&key) {
            return Ok(r);
        }
        let r = u32::try_from(file_vertex.len()).map_err(|_| too_large())?;
        file_vertex.push(c.v as u32);
        if keep_vt {
            render_uvs.push(uvs.get(key.1 as usize).copied().unwrap_or_default());
        }
        if keep_vn {
            render_normals.push(normals.get(key.2 as usize).copied().unwrap_or_default());
        }
        render_index.insert(key, r);
        Ok(r)
    };
    for p in &polygons {
        let cs = corners.get(p.start..p.start + p.len).unwrap_or(&[]);
        let Some(first) = cs.first() else { continue };
        for pair in cs[1..].windows(2) {
            let tri = [first, &pair[0], &pair[1]];
            triangles.push(tri.map(|c| c.v as u32));
            render_triangles.push([render_of(tri[0])?, render_of(tri[1])?, render_of(tri[2])?]);
        }
    }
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
    for (k, (group, start)) in group_starts.iter().enumerate() {
        let end = group_starts.get(k + 1).map_or(triangles.len(), |(_, s)| *s);
        if end > *start {
            groups.push(Group { name: group.clone(), triangles: *start..end });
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
