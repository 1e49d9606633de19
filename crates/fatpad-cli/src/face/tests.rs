use super::*;

const GLB_MAGIC: u32 = 0x4654_6C67; // "glTF"
const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

/// Two unit quads sharing an edge, with a UV seam along it (vertices 1 and 4
/// get two UVs each), plus an unused vertex 6 that the template leaves out.
const TWO_QUADS: &str = "\
v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 20 10 0\nv 20 0 0\nv 99 99 99\n\
vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0\nvt 0.5 1\n\
g body\nf 1/1 2/2 3/3 4/4\nf 2/5 6/2 5/3 3/6\n";

fn two_quad_template() -> HeadTemplate {
    HeadTemplate {
        source: "test".into(),
        base_obj_vertices: 7,
        base_obj_faces: 2,
        base_faces: vec![0, 1],
        base_vertices: vec![0, 1, 2, 3, 4, 5],
        boundary_loops: BTreeMap::from([("outer".to_string(), vec![0, 1, 5, 4, 2, 3])]),
    }
}

#[test]
fn target_parser_reads_sparse_offsets_and_skips_comments() {
    let t = parse_target("# a comment\n35 0 -.001 0\n\n119 -.001 -.004 1e-3\n").expect("valid target");
    assert_eq!(t.offsets, vec![(35, DVec3::new(0.0, -0.001, 0.0)), (119, DVec3::new(-0.001, -0.004, 0.001))]);
    assert!(parse_target("12 0 0\n").is_err(), "too few numbers");
    assert!(parse_target("-1 0 0 0\n").is_err(), "negative vertex");
    assert!(parse_target("3 0 nan 0\n").is_err(), "non-finite offset");
}

#[test]
fn gzipped_target_reads_like_plain() {
    use std::io::Write;
    let text = "1 0.5 0 0\n3 0 0 -2\n";
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    gz.write_all(text.as_bytes()).expect("in memory");
    let path = std::env::temp_dir().join(format!("fatpad-face-test-{}.target.gz", std::process::id()));
    std::fs::write(&path, gz.finish().expect("in memory")).expect("temp file");
    let read = read_target(&path);
    let _ = std::fs::remove_file(&path);
    assert_eq!(read.expect("gz target"), parse_target(text).expect("plain target"));
}

#[test]
fn target_arg_splits_at_last_equals() {
    assert_eq!(parse_target_arg("a=b.target=0.5"), Ok((PathBuf::from("a=b.target"), 0.5)));
    assert!(parse_target_arg("x.target").is_err());
    assert!(parse_target_arg("x.target=inf").is_err());
}

#[test]
fn face_keeps_base_order_splits_seams_and_applies_targets_in_metres() {
    let obj = parse_obj(TWO_QUADS).expect("valid obj");
    let target = parse_target("2 0 0 1\n6 5 5 5\n").expect("valid target");
    let face = assemble_face(&obj, &two_quad_template(), &[(target, 2.0)]).expect("face");
    // Welded order is the template's base order; the unused base vertex is cut.
    assert_eq!(face.welded.positions.len(), 6);
    assert_eq!(face.welded.positions[2], DVec3::new(1.0, 1.0, 0.2)); // (10,10,0)+2·(0,0,1) dm
                                                                     // Seam: vertices 1 and 2 appear with a second UV in the second quad.
    assert_eq!(face.render_to_welded, vec![0, 1, 2, 3, 4, 5, 1, 2]);
    assert_eq!(face.base_vertex(), vec![0, 1, 2, 3, 4, 5, 1, 2]);
    assert_eq!(face.uvs[6], [0.5, 0.0]);
    assert_eq!(face.triangles.len(), 4);
    assert_eq!(face.triangles[2], [6, 5, 4]);
    // Welding the render mesh by position gives back the welded mesh in order.
    let render = TriMesh::new(face.positions.clone(), face.triangles.clone());
    let w = fatpad_core::mesh::weld_by_position(&render);
    assert_eq!(w.mesh, face.welded);
    assert_eq!(face.boundary_loops["outer"], vec![0, 1, 5, 4, 2, 3]);
    // Normals are shared across the seam and unit length.
    assert_eq!(face.normals[6], face.normals[1]);
    assert!(face.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-12));
}

#[test]
fn face_rejects_mismatched_obj_and_out_of_range_targets() {
    let obj = parse_obj(TWO_QUADS).expect("valid obj");
    let mut head = two_quad_template();
    head.base_obj_vertices = 19158;
    assert!(assemble_face(&obj, &head, &[]).is_err());
    let far = parse_target("7 0 0 1\n").expect("valid target");
    assert!(assemble_face(&obj, &two_quad_template(), &[(far, 1.0)]).is_err());
    assert!(parse_obj("v 0 0 0\nf 1 1 1\n").is_err(), "faces need UVs");
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

#[test]
fn glb_layout_parses_back() {
    let obj = parse_obj(TWO_QUADS).expect("valid obj");
    let face = assemble_face(&obj, &two_quad_template(), &[]).expect("face");
    let glb = write_face_glb(&face).expect("glb");
    // Header: magic, version 2, total length.
    assert_eq!(u32_at(&glb, 0), GLB_MAGIC);
    assert_eq!(u32_at(&glb, 4), 2);
    assert_eq!(u32_at(&glb, 8) as usize, glb.len());
    // JSON chunk, padded to 4.
    let json_len = u32_at(&glb, 12) as usize;
    assert_eq!(u32_at(&glb, 16), CHUNK_JSON);
    assert_eq!(json_len % 4, 0);
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).expect("JSON chunk");
    // BIN chunk right after, padded to 4, filling the file.
    let bin_at = 20 + json_len;
    let bin_len = u32_at(&glb, bin_at) as usize;
    assert_eq!(u32_at(&glb, bin_at + 4), CHUNK_BIN);
    assert_eq!(bin_len % 4, 0);
    assert_eq!(bin_at + 8 + bin_len, glb.len());
    let bin = &glb[bin_at + 8..];
    assert_eq!(doc["asset"]["version"], "2.0");
    assert_eq!(doc["buffers"][0]["byteLength"].as_u64(), Some(bin_len as u64));

    let n = face.positions.len();
    let prim = &doc["meshes"][0]["primitives"][0];
    let accessor = |i: &serde_json::Value| &doc["accessors"][i.as_u64().expect("index") as usize];
    let view_of = |a: &serde_json::Value| {
        let v = &doc["bufferViews"][a["bufferView"].as_u64().expect("view") as usize];
        let at = v["byteOffset"].as_u64().expect("offset") as usize;
        let len = v["byteLength"].as_u64().expect("length") as usize;
        assert_eq!(at % 4, 0);
        &bin[at..at + len]
    };
    let pos = accessor(&prim["attributes"]["POSITION"]);
    assert_eq!(pos["count"].as_u64(), Some(n as u64));
    let pos_bytes = view_of(pos);
    assert_eq!(pos_bytes.len(), n * 12);
    let x2 = f32::from_le_bytes([pos_bytes[24], pos_bytes[25], pos_bytes[26], pos_bytes[27]]);
    assert_eq!(x2, 1.0); // vertex 2 at (10, 10, 0) dm
    assert_eq!(pos["max"][0].as_f64(), Some(2.0));
    assert_eq!(view_of(accessor(&prim["attributes"]["NORMAL"])).len(), n * 12);
    let uv = view_of(accessor(&prim["attributes"]["TEXCOORD_0"]));
    assert_eq!(f32::from_le_bytes([uv[20], uv[21], uv[22], uv[23]]), 0.0); // vertex 2: v = 1 − 1 (flipped)
    let idx = accessor(&prim["indices"]);
    assert_eq!(idx["componentType"].as_u64(), Some(UNSIGNED_INT as u64));
    let idx_bytes = view_of(idx);
    let indices: Vec<u32> = (0..idx_bytes.len() / 4).map(|i| u32_at(idx_bytes, 4 * i)).collect();
    assert_eq!(indices, face.triangles.iter().flatten().copied().collect::<Vec<_>>());
    let base = accessor(&doc["meshes"][0]["extras"]["fatpad"]["baseVertexAccessor"]);
    let base_bytes = view_of(base);
    let base: Vec<u32> = (0..n).map(|i| u32_at(base_bytes, 4 * i)).collect();
    assert_eq!(base, face.base_vertex());
}

#[test]
fn units_become_sparse_morph_targets_on_every_render_copy() {
    let obj = parse_obj(TWO_QUADS).expect("valid obj");
    let mut face = assemble_face(&obj, &two_quad_template(), &[]).expect("face");
    // Base vertex 2 has two render copies (a UV seam); 6 is cut away.
    let smile = parse_target("2 0 1 0\n6 9 9 9\n").expect("valid target");
    let none = parse_target("6 1 0 0\n").expect("valid target");
    carry_units(&mut face, &[("a".into(), smile), ("b".into(), none)]).expect("carry");
    let (_, a) = &face.expressions[0];
    assert_eq!(a[2], DVec3::new(0.0, 0.1, 0.0), "decimetres to metres");
    assert_eq!(a[7], a[2], "the seam copy moves too");
    assert_eq!(a.iter().filter(|d| **d != DVec3::ZERO).count(), 2);
    let glb = write_face_glb(&face).expect("glb");
    let json_len = u32_at(&glb, 12) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).expect("JSON chunk");
    let mesh = &doc["meshes"][0];
    assert_eq!(mesh["extras"]["targetNames"], json!(["a", "b"]));
    assert_eq!(mesh["weights"], json!([0.0, 0.0]));
    assert_eq!(mesh["extras"]["fatpad"]["baseVertexAccessor"], 4);
    let targets = mesh["primitives"][0]["targets"].as_array().expect("targets");
    let acc = |t: &serde_json::Value| &doc["accessors"][t["POSITION"].as_u64().expect("index") as usize];
    let a = acc(&targets[0]);
    assert_eq!(a["sparse"]["count"], 2);
    assert_eq!(a["sparse"]["indices"]["componentType"], UNSIGNED_SHORT);
    assert!(a.get("bufferView").is_none());
    assert_eq!(a["max"][1].as_f64(), Some(f64::from(0.1f32)));
    assert_eq!(a["min"], json!([0.0, 0.0, 0.0]), "the implicit zeros count");
    assert!(acc(&targets[1]).get("sparse").is_none(), "a unit that moves nothing is all zeros");
    // Without units the file is as before: no targets.
    face.expressions.clear();
    let glb = write_face_glb(&face).expect("glb");
    let json_len = u32_at(&glb, 12) as usize;
    let doc: serde_json::Value = serde_json::from_slice(&glb[20..20 + json_len]).expect("JSON chunk");
    assert!(doc["meshes"][0]["primitives"][0].get("targets").is_none());
}

#[test]
fn obj_output_lists_welded_vertices_in_order() {
    let obj = parse_obj(TWO_QUADS).expect("valid obj");
    let face = assemble_face(&obj, &two_quad_template(), &[]).expect("face");
    let back = parse_obj(&write_face_obj(&face)).expect("our OBJ parses");
    assert_eq!(back.positions.len(), 6);
    assert!((back.positions[5] - DVec3::new(2.0, 0.0, 0.0)).length() < 1e-6);
    assert_eq!(back.faces.len(), 4);
    assert_eq!(back.faces[2], vec![(1, 6), (5, 5), (4, 4)]);
}

#[test]
fn built_in_template_is_the_hm08_head() {
    let head = HeadTemplate::hm08().expect("committed template parses");
    assert_eq!((head.base_obj_vertices, head.base_obj_faces), (19158, 18486));
    assert!(head.base_vertices.windows(2).all(|w| w[0] < w[1]), "ascending base order");
    let names: Vec<&str> = head.boundary_loops.keys().map(String::as_str).collect();
    assert_eq!(names, ["eye.L", "eye.R", "mouth", "neck"]);
}
