//! Reading a rig file back ([`read_rig_glb`], [`read_rig`]): every index and count checked
//! against the file, a [`RigFileError`] naming the field, never a panic.

use super::*;

/// What an accessor referenced from the rig must hold.
#[derive(Clone, Copy)]
enum Kind {
    /// `SCALAR` of unsigned integers (u8, u16 or u32), not normalized.
    Indices,
    /// `SCALAR` float.
    Scalars,
    /// `VEC3` float.
    Vec3s,
    /// `SCALAR` normalized u16 (the steps of a [`Quantised`] array).
    Steps,
}

struct Reader<'b, 'a> {
    asset: &'b GltfAsset<'a>,
}

fn get<'v>(object: &'v Value, key: &str, path: &str) -> Result<&'v Value, RigFileError> {
    object.get(key).ok_or_else(|| field(join(path, key), "missing"))
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn as_u32(value: &Value, path: &str) -> Result<u32, RigFileError> {
    value
        .as_u64()
        .and_then(|v| u32::try_from(v).ok())
        .ok_or_else(|| field(path, format!("{value} is not an integer in 0..2^32")))
}

fn as_str<'v>(value: &'v Value, path: &str) -> Result<&'v str, RigFileError> {
    value.as_str().ok_or_else(|| field(path, "not a string"))
}

fn as_array<'v>(value: &'v Value, path: &str) -> Result<&'v [Value], RigFileError> {
    value.as_array().map(Vec::as_slice).ok_or_else(|| field(path, "not an array"))
}

impl Reader<'_, '_> {
    /// The values of the accessor `value` refers to (`[]`: none), checked against
    /// `kind` and, if given, its element count.
    fn accessor(
        &self,
        value: &Value,
        path: &str,
        kind: Kind,
        count: Option<usize>,
    ) -> Result<Vec<f64>, RigFileError> {
        if value.as_array().is_some_and(Vec::is_empty) {
            return match count {
                Some(c) if c > 0 => Err(field(path, format!("empty, but {c} elements are needed"))),
                _ => Ok(Vec::new()),
            };
        }
        let index = value
            .as_u64()
            .and_then(|v| usize::try_from(v).ok())
            .ok_or_else(|| field(path, format!("{value} is not an accessor index (or [] when empty)")))?;
        let err = |reason: String| RigFileError::Accessor { path: path.to_string(), accessor: index, reason };
        if let Some((ty, ct, normalized)) = self.asset.accessor_type(index) {
            let ok = match kind {
                Kind::Indices => {
                    ty == Type::Scalar
                        && matches!(ct, ComponentType::U8 | ComponentType::U16 | ComponentType::U32)
                        && !normalized
                }
                Kind::Scalars => ty == Type::Scalar && ct == ComponentType::F32,
                Kind::Vec3s => ty == Type::Vec3 && ct == ComponentType::F32,
                Kind::Steps => ty == Type::Scalar && ct == ComponentType::U16 && normalized,
            };
            if !ok {
                let want = match kind {
                    Kind::Indices => "SCALAR unsigned integers",
                    Kind::Scalars => "SCALAR FLOAT",
                    Kind::Vec3s => "VEC3 FLOAT",
                    Kind::Steps => "SCALAR UNSIGNED_SHORT normalized",
                };
                let norm = if normalized { " normalized" } else { "" };
                return Err(err(format!("must be {want}, not {} {ct:?}{norm}", type_name(ty))));
            }
        }
        let data = self.asset.read_accessor_from(index, path).map_err(|e| match e {
            ImportError::InvalidAccessor { reason, .. } => err(reason),
            other => err(other.to_string()),
        })?;
        if let Some(c) = count.filter(|&c| c != data.count) {
            return Err(err(format!("{} elements, {c} expected", data.count)));
        }
        if let Some(i) = data.values.iter().position(|v| !v.is_finite()) {
            return Err(err(format!("value {i} is not finite")));
        }
        Ok(data.values)
    }

    /// A scalar array: an f32 accessor (schemas 1, 2), or (schema 3) a quantised one,
    /// `{"accessor": normalized u16, "offset": f32, "scale": f32}` ([`Quantised`]).
    fn scalars(&self, value: &Value, path: &str, count: Option<usize>) -> Result<Vec<f64>, RigFileError> {
        let Some(object) = value.as_object() else {
            return self.accessor(value, path, Kind::Scalars, count);
        };
        let number = |key: &str| -> Result<f64, RigFileError> {
            let v = object.get(key).ok_or_else(|| field(join(path, key), "missing"))?;
            v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| field(join(path, key), "not a finite number"))
        };
        let (offset, scale) = (number("offset")?, number("scale")?);
        let accessor = object.get("accessor").ok_or_else(|| field(join(path, "accessor"), "missing"))?;
        let steps = self.accessor(accessor, path, Kind::Steps, count)?;
        Ok(steps.into_iter().map(|s| dequantise(offset, scale, s)).collect())
    }

    /// Unsigned integers (exact in f64).
    fn indices(&self, value: &Value, path: &str, count: Option<usize>) -> Result<Vec<u32>, RigFileError> {
        Ok(self.accessor(value, path, Kind::Indices, count)?.into_iter().map(|v| v as u32).collect())
    }
}

/// The primitives of a mesh the importer reads (triangles, strips, fans), in order.
fn triangle_primitives(mesh: &gltf::json::Mesh) -> Vec<&gltf::json::mesh::Primitive> {
    mesh.primitives
        .iter()
        .filter(|p| {
            matches!(p.mode, Checked::Valid(Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan))
        })
        .collect()
}

/// The values of vertex attribute `name` (an application attribute, `_NAME`) of
/// mesh `mesh`'s triangle primitives, concatenated in the importer's order, as exact
/// non-negative integers; `None` if no primitive has it.
fn index_attribute(
    asset: &GltfAsset<'_>,
    mesh: usize,
    name: &str,
    count: usize,
) -> Result<Option<Vec<u32>>, RigFileError> {
    let Some(m) = asset.root().meshes.get(mesh) else { return Ok(None) };
    let semantic = Checked::Valid(Semantic::Extras(name.trim_start_matches('_').to_string()));
    let kept = triangle_primitives(m);
    if kept.iter().all(|p| !p.attributes.contains_key(&semantic)) {
        return Ok(None);
    }
    let mut out = Vec::with_capacity(count);
    for (p, prim) in kept.iter().enumerate() {
        let Some(index) = prim.attributes.get(&semantic) else {
            return Err(field(name, format!("triangle primitive {p} lacks it")));
        };
        let index = index.value();
        let err = |reason: String| RigFileError::Accessor { path: name.to_string(), accessor: index, reason };
        let data = asset.read_accessor_from(index, name).map_err(|e| err(e.to_string()))?;
        if data.components != 1 {
            return Err(err(format!("{} components per vertex, expected 1", data.components)));
        }
        for (i, &v) in data.values.iter().enumerate() {
            if !(v >= 0.0 && v.fract() == 0.0 && v <= f64::from(F32_EXACT)) {
                return Err(err(format!("value {i} ({v}) is not a vertex index")));
            }
            out.push(v as u32);
        }
    }
    if out.len() != count {
        return Err(field(name, format!("{} values for {count} render vertices", out.len())));
    }
    Ok(Some(out))
}

/// The HM08 base-vertex map of a face or rig file's mesh `mesh`: the attribute
/// [`BASE_VERTEX_ATTRIBUTE`] (schema 2, and what survives an editor), else the
/// accessor `extras.fatpad.baseVertexAccessor` (`fatpad face`, schema 1 rigs);
/// `None` if it has neither. One value per render vertex.
pub fn read_base_vertex_map(
    asset: &GltfAsset<'_>,
    mesh: &ImportedMesh,
    index: usize,
) -> Result<Option<Vec<u32>>, RigFileError> {
    let count = mesh.render.file_vertex.len();
    if let Some(map) = index_attribute(asset, index, BASE_VERTEX_ATTRIBUTE, count)? {
        return Ok(Some(map));
    }
    match mesh.extras.as_ref().and_then(|e| e.pointer("/fatpad/baseVertexAccessor")) {
        Some(v) => Ok(Some(Reader { asset }.indices(v, "baseVertexAccessor", Some(count))?)),
        None => Ok(None),
    }
}

/// Reads a rig file: `.glb` or `.gltf`, its buffers in the glb BIN chunk, data URIs
/// or external files that `external` loads by URI. The rig is in the first mesh
/// with `extras.fatpad.schema` (else the first mesh). Every index and count is
/// checked; only the cages' normals and areas are computed. A schema 2 rig whose
/// accessors or vertex maps an editor changed is [`RigFileError::Stale`], and so is
/// a file that kept fatpad's vertex attributes but lost the rig (its extras).
pub fn read_rig(bytes: &[u8], external: &External<'_>) -> Result<(RiggedFace, Rig), RigFileError> {
    let asset = GltfAsset::parse(bytes, external)?;
    let meshes = &asset.root().meshes;
    let index = meshes
        .iter()
        .position(|m| {
            m.extras.as_ref().is_some_and(|e| {
                serde_json::from_str::<Value>(e.get()).is_ok_and(|v| v.pointer("/fatpad/schema").is_some())
            })
        })
        .unwrap_or(0);
    let mesh = asset.import_mesh(&MeshSelector::Index(index))?;
    let count = mesh.render.file_vertex.len();
    let schema = mesh.extras.as_ref().and_then(|e| e.get("fatpad")).and_then(|f| f.get("schema"));
    let Some(schema) = schema else {
        // `fatpad face` writes extras.fatpad without a schema: a face, not yet a rig.
        // The vertex maps without the rig: an editor dropped the extras.
        if index_attribute(&asset, index, WELDED_ATTRIBUTE, count).ok().flatten().is_some() {
            return Err(RigFileError::Stale {
                reason: format!("the file keeps fatpad's vertex attribute {WELDED_ATTRIBUTE} but not the rig in mesh.extras.fatpad (an editor dropped the extras)"),
            });
        }
        return Err(RigFileError::NoRig);
    };
    let found =
        schema.as_u64().ok_or_else(|| field("schema", format!("{schema} is not a version number")))?;
    if found == 0 || found > u64::from(RIG_SCHEMA) {
        return Err(RigFileError::Schema { found, expected: RIG_SCHEMA });
    }
    let fatpad = mesh.extras.as_ref().and_then(|e| e.get("fatpad")).cloned().ok_or(RigFileError::NoRig)?;
    // Schema 2: an accessor that no longer holds what the extras expect means an
    // editor renumbered them.
    // A refusal of the resource policy (the decode budget) is the file's own fault, not
    // an editor's renumbering: it stays what it is.
    let stale = |e: RigFileError| match e {
        RigFileError::Accessor { ref reason, .. } if found >= 2 && !reason.contains("decode budget") => {
            RigFileError::Stale {
                reason: format!("{e}; an editor renumbered or dropped the rig's accessors"),
            }
        }
        other => other,
    };
    read_rig_mesh(&asset, index, mesh, found, fatpad).map_err(stale)
}

fn read_rig_mesh(
    asset: &GltfAsset<'_>,
    index: usize,
    mesh: ImportedMesh,
    schema: u64,
    fatpad: Value,
) -> Result<(RiggedFace, Rig), RigFileError> {
    let fatpad = &fatpad;
    let units = as_str(get(fatpad, "units", "")?, "units")?;
    if units != RIG_UNITS {
        return Err(field("units", format!("\"{units}\", expected \"{RIG_UNITS}\"")));
    }
    let r = Reader { asset };
    let positions = mesh.render_positions();
    let count = positions.len();

    // Welded vertices: each at the position of its render vertices, which agree.
    let n = as_u32(get(fatpad, "weldedVertexCount", "")?, "weldedVertexCount")? as usize;
    if n == 0 || n > count {
        return Err(field("weldedVertexCount", format!("{n}, but there are {count} render vertices")));
    }
    let (render_to_welded, base_vertex) = if schema == 1 {
        let map = r.indices(get(fatpad, "renderToWelded", "")?, "renderToWelded", Some(count))?;
        let base = match fatpad.get("baseVertexAccessor") {
            Some(v) => Some(r.indices(v, "baseVertexAccessor", Some(count))?),
            None => None,
        };
        (map, base)
    } else {
        let map =
            index_attribute(asset, index, WELDED_ATTRIBUTE, count)?.ok_or_else(|| RigFileError::Stale {
                reason: format!("the vertex attribute {WELDED_ATTRIBUTE} is missing (an editor dropped it)"),
            })?;
        (map, index_attribute(asset, index, BASE_VERTEX_ATTRIBUTE, count)?)
    };
    let path = if schema == 1 { "renderToWelded" } else { WELDED_ATTRIBUTE };
    let mut rest: Vec<Option<DVec3>> = vec![None; n];
    for (i, &w) in render_to_welded.iter().enumerate() {
        in_range(|| format!("{path}[{i}]"), w, n, "welded vertices")?;
        match rest[w as usize] {
            None => rest[w as usize] = Some(positions[i]),
            Some(p) if p == positions[i] => {}
            Some(p) => {
                return Err(field(
                    format!("{path}[{i}]"),
                    format!(
                        "render vertex {i} at {} and an earlier one at {p} map to welded vertex {w}",
                        positions[i]
                    ),
                ))
            }
        }
    }
    let rest = rest
        .into_iter()
        .enumerate()
        .map(|(w, p)| p.ok_or_else(|| field(path, format!("no render vertex maps to welded vertex {w}"))))
        .collect::<Result<Vec<_>, _>>()?;

    let mut pads = Vec::new();
    for (p, v) in as_array(get(fatpad, "pads", "")?, "pads")?.iter().enumerate() {
        let at = format!("pads[{p}]");
        let mut movable = Vec::new();
        if let Some(m) = v.get("movable") {
            let at = join(&at, "movable");
            let vertices = r.indices(get(m, "vertices", &at)?, &join(&at, "vertices"), None)?;
            let values =
                r.accessor(get(m, "m", &at)?, &join(&at, "m"), Kind::Scalars, Some(vertices.len()))?;
            movable = vertices.into_iter().zip(values).collect();
        }
        pads.push(Pad {
            name: as_str(get(v, "name", &at)?, &join(&at, "name"))?.to_string(),
            cage: as_u32(get(v, "cage", &at)?, &join(&at, "cage"))?,
            vertices: r.indices(get(v, "vertices", &at)?, &join(&at, "vertices"), None)?,
            movable,
        });
    }

    let mut handles = Vec::new();
    for (h, v) in as_array(get(fatpad, "handles", "")?, "handles")?.iter().enumerate() {
        let at = format!("handles[{h}]");
        let u = |key: &str| as_u32(get(v, key, &at)?, &join(&at, key));
        let twin = match v.get("twin") {
            None | Some(Value::Null) => None,
            Some(t) => Some(as_u32(t, &join(&at, "twin"))?),
        };
        let skin = get(v, "skinFactor", &at)?;
        let skin_factor = skin.as_f64().ok_or_else(|| field(join(&at, "skinFactor"), "not a number"))?;
        let vertex = u("vertex")?;
        let point = match v.get("point") {
            None | Some(Value::Null) => SkinPoint::vertex(vertex),
            Some(_) if schema < 4 => {
                return Err(field(join(&at, "point"), format!("a point handle in a schema {schema} rig")))
            }
            Some(p) => {
                let at = join(&at, "point");
                let vertices = as_array(get(p, "vertices", &at)?, &join(&at, "vertices"))?;
                let weights = as_array(get(p, "weights", &at)?, &join(&at, "weights"))?;
                if vertices.len() != 3 || weights.len() != 3 {
                    return Err(field(at, "three vertices and three weights expected"));
                }
                let mut point = SkinPoint { corners: [0; 3], weights: [0.0; 3] };
                for (k, (v, w)) in vertices.iter().zip(weights).enumerate() {
                    point.corners[k] = as_u32(v, &format!("{at}.vertices[{k}]"))?;
                    point.weights[k] =
                        w.as_f64().ok_or_else(|| field(format!("{at}.weights[{k}]"), "not a number"))?;
                }
                if point.nearest_vertex() != vertex {
                    return Err(field(
                        at,
                        format!("its corner of the largest weight is not `vertex` {vertex}"),
                    ));
                }
                point
            }
        };
        handles.push(Handle {
            name: as_str(get(v, "name", &at)?, &join(&at, "name"))?.to_string(),
            point,
            twin,
            pad: u("pad")?,
            cage: u("cage")?,
            cage_vertex: u("cageVertex")?,
            skin_factor: f64::from(skin_factor as f32),
        });
    }

    let mut raw_cages = Vec::new();
    for (c, v) in as_array(get(fatpad, "cages", "")?, "cages")?.iter().enumerate() {
        let at = format!("cages[{c}]");
        let name = as_str(get(v, "name", &at)?, &join(&at, "name"))?.to_string();
        let vertices = r.accessor(get(v, "vertices", &at)?, &join(&at, "vertices"), Kind::Vec3s, None)?;
        let vertices: Vec<DVec3> = vertices.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])).collect();
        let corners = r.indices(get(v, "triangles", &at)?, &join(&at, "triangles"), None)?;
        if corners.len() % 3 != 0 {
            return Err(field(
                join(&at, "triangles"),
                format!("{} indices is not a multiple of 3", corners.len()),
            ));
        }
        let triangles: Vec<[u32; 3]> = corners.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let fixed = r.indices(get(v, "fixed", &at)?, &join(&at, "fixed"), Some(vertices.len()))?;
        let fixed = fixed
            .iter()
            .enumerate()
            .map(|(i, &f)| match f {
                0 => Ok(false),
                1 => Ok(true),
                _ => Err(field(format!("{at}.fixed[{i}]"), format!("{f} is not 0 or 1"))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        raw_cages.push((name, vertices, triangles, fixed));
    }

    let mut coordinates = Vec::new();
    for (h, v) in as_array(get(fatpad, "coordinates", "")?, "coordinates")?.iter().enumerate() {
        let at = format!("coordinates[{h}]");
        let key = |k: &str| join(&at, k);
        let vertices = r.indices(get(v, "vertices", &at)?, &key("vertices"), None)?;
        let k = vertices.len();
        let faces = as_array(get(v, "faces", &at)?, &key("faces"))?
            .iter()
            .enumerate()
            .map(|(i, f)| as_u32(f, &format!("{at}.faces[{i}]")))
            .collect::<Result<Vec<_>, _>>()?;
        let psi_count = k.checked_mul(faces.len()).ok_or_else(|| field(key("psi"), "too many values"))?;
        coordinates.push(HandleCoordinates {
            weights: r.scalars(get(v, "weights", &at)?, &key("weights"), Some(k))?,
            phi: r.scalars(get(v, "phi", &at)?, &key("phi"), Some(k))?,
            psi: r.scalars(get(v, "psi", &at)?, &key("psi"), Some(psi_count))?,
            vertices,
            faces,
            moved: Vec::new(),
        });
    }

    let face = RiggedFace {
        targets: read_targets(asset, index, mesh.extras.as_ref(), count)?,
        positions,
        normals: mesh.render.normals,
        uvs: mesh.render.uvs,
        triangles: mesh.render.triangles,
        render_to_welded,
        base_vertex,
        facing: Facing::from_extras(mesh.extras.as_ref()),
        to_template: stored_to_template(mesh.extras.as_ref()),
        name: mesh.name,
    };
    let triangles = face.welded_triangles();
    // The fingerprints, before anything is built from the arrays: a renumbered
    // accessor is reported as such, not as the odd cage it happens to make.
    if let Some(fp) = fatpad.get("fingerprint") {
        let stored = |key: &str| fp.get(key).and_then(Value::as_str);
        if stored("face").is_some_and(|f| f != face_fingerprint(&rest, &triangles)) {
            return Err(RigFileError::Stale {
                reason: "the face's vertices or triangles changed after rigging".into(),
            });
        }
        let arrays: Vec<CageArrays<'_>> = raw_cages
            .iter()
            .map(|(_, vertices, triangles, fixed)| CageArrays { vertices, triangles, fixed })
            .collect();
        if stored("data").is_some_and(|f| f != data_fingerprint(&pads, &arrays, &coordinates)) {
            return Err(RigFileError::Stale {
                reason: "the rig's accessors no longer hold the arrays written for it (an editor renumbered or changed them)".into(),
            });
        }
    }
    let mut cages = Vec::with_capacity(raw_cages.len());
    for (name, vertices, triangles, fixed) in raw_cages {
        let cage = Cage::new(TriMesh::new(vertices, triangles))
            .map_err(|source| RigFileError::Green { cage: name.clone(), source })?;
        cages.push(RigCage { name, cage, fixed });
    }
    let jaw = match fatpad.get("jaw") {
        None | Some(Value::Null) => None,
        Some(v) => Some(read_jaw(&r, v)?),
    };
    let rig = Rig { triangles, rest, pads, handles, cages, coordinates, jaw };
    check_rig(&rig)?;
    Ok((face, rig))
}

/// The jaw (`mesh.extras.fatpad.jaw`, docs/rig-format.md): pivot, axes, chin, weighted
/// vertices; [`check_rig`] then checks it against the face.
fn read_jaw(r: &Reader<'_, '_>, v: &Value) -> Result<Jaw, RigFileError> {
    let vec3 = |value: &Value, path: &str| -> Result<DVec3, RigFileError> {
        let a = as_array(value, path)?;
        let x: Vec<f64> = a.iter().filter_map(|c| c.as_f64().filter(|x| x.is_finite())).collect();
        match x[..] {
            [x, y, z] if a.len() == 3 => Ok(DVec3::new(x, y, z)),
            _ => Err(field(path, "not three finite numbers")),
        }
    };
    let pivot = vec3(get(v, "pivot", "jaw")?, "jaw.pivot")?;
    let axes = as_array(get(v, "axes", "jaw")?, "jaw.axes")?;
    if axes.len() != 3 {
        return Err(field("jaw.axes", format!("{} axes, 3 expected", axes.len())));
    }
    let axes =
        [vec3(&axes[0], "jaw.axes[0]")?, vec3(&axes[1], "jaw.axes[1]")?, vec3(&axes[2], "jaw.axes[2]")?];
    let chin = as_u32(get(v, "chin", "jaw")?, "jaw.chin")?;
    let vertices = r.indices(get(v, "vertices", "jaw")?, "jaw.vertices", None)?;
    let weights = r.scalars(get(v, "weights", "jaw")?, "jaw.weights", Some(vertices.len()))?;
    Ok(Jaw { pivot, axes, chin, vertices, weights })
}

/// [`read_rig`] for a self-contained file (`.glb`, or `.gltf` with data URIs).
pub fn read_rig_glb(bytes: &[u8]) -> Result<(RiggedFace, Rig), RigFileError> {
    read_rig(bytes, &no_external)
}

/// Mesh `mesh`'s morph targets, concatenated over its triangle primitives in
/// the importer's order; names from `mesh.extras.targetNames` (else `target <i>`).
/// A target without `POSITION` offsets nothing.
pub fn read_targets(
    asset: &GltfAsset<'_>,
    mesh: usize,
    extras: Option<&Value>,
    count: usize,
) -> Result<Vec<(String, Vec<DVec3>)>, RigFileError> {
    let Some(mesh) = asset.root().meshes.get(mesh) else { return Ok(Vec::new()) };
    let kept = triangle_primitives(mesh);
    let per_primitive: Vec<usize> = kept.iter().map(|p| p.targets.as_ref().map_or(0, Vec::len)).collect();
    let Some(&targets) = per_primitive.first() else { return Ok(Vec::new()) };
    if let Some(i) = per_primitive.iter().position(|&t| t != targets) {
        return Err(RigFileError::Target {
            target: 0,
            reason: format!(
                "triangle primitive {i} has {} targets, the first has {targets}",
                per_primitive[i]
            ),
        });
    }
    let names = extras.and_then(|e| e.get("targetNames")).and_then(Value::as_array);
    let mut out = Vec::with_capacity(targets.min(1024));
    for t in 0..targets {
        let err = |reason: String| RigFileError::Target { target: t, reason };
        // Targets sharing one accessor decode it once but each assembles its offsets.
        asset.charge(count as u64 * 24, || format!("morph target {t}: {count} offsets"))?;
        let mut deltas = Vec::with_capacity(count);
        for prim in &kept {
            let vertices = prim
                .attributes
                .get(&Checked::Valid(gltf::json::mesh::Semantic::Positions))
                .and_then(|a| asset.root().accessors.get(a.value()))
                .map_or(0, |a| a.count.0 as usize);
            let target = prim.targets.as_ref().and_then(|ts| ts.get(t));
            match target.and_then(|target| target.positions) {
                None => deltas.extend(std::iter::repeat_n(DVec3::ZERO, vertices.min(count))),
                Some(index) => {
                    let index = index.value();
                    match asset.accessor_type(index) {
                        // KHR_mesh_quantization's morph target types besides FLOAT.
                        Some((
                            Type::Vec3,
                            ComponentType::F32 | ComponentType::I8 | ComponentType::I16,
                            _,
                        ))
                        | None => {}
                        Some((ty, ct, _)) => {
                            return Err(err(format!(
                                "POSITION accessor {index} is {} {ct:?}, not VEC3 FLOAT, BYTE or SHORT",
                                type_name(ty)
                            )))
                        }
                    }
                    let data = asset
                        .read_accessor_from(index, &format!("morph target {t} POSITION"))
                        .map_err(|e| err(e.to_string()))?;
                    if data.count != vertices {
                        return Err(err(format!("{} offsets for {vertices} vertices", data.count)));
                    }
                    deltas.extend(data.values.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])));
                }
            }
            if deltas.len() > count {
                break;
            }
        }
        if deltas.len() != count {
            return Err(err(format!("{} offsets for {count} render vertices", deltas.len())));
        }
        if deltas.iter().any(|d| !d.is_finite()) {
            return Err(err("an offset is not finite".into()));
        }
        let name = names
            .and_then(|n| n.get(t))
            .and_then(Value::as_str)
            .map_or_else(|| format!("target {t}"), str::to_string);
        out.push((name, deltas));
    }
    Ok(out)
}
