//! glTF 2.0 import: seams, primitives, modes, accessor types, and every error.

mod common;

use common::{split_cube, temp_dir, Doc};
use fatpad_core::{DVec3, MeshWarning};
use fatpad_gltf::{
    no_external, read_gltf, write_glb, write_gltf_embedded, write_gltf_external, ExportError, GlbMesh,
    GltfAsset, ImportError, ImportWarning, MeshFormat, MeshSelector,
};
use serde_json::{json, Value};

fn read(bytes: &[u8]) -> Result<fatpad_gltf::ImportedMesh, ImportError> {
    read_gltf(bytes, &no_external, MeshSelector::First)
}

fn err(bytes: &[u8]) -> ImportError {
    match read(bytes) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e,
    }
}

/// The cube as embedded .gltf JSON, to be edited by a test.
fn cube_json() -> Value {
    serde_json::from_str(&write_gltf_embedded(&split_cube()).expect("cube")).expect("json")
}

fn bytes(v: &Value) -> Vec<u8> {
    v.to_string().into_bytes()
}

#[test]
fn seam_split_cube_welds_24_file_vertices_to_8() {
    let mut cube = split_cube();
    cube.name = Some("cube".into());
    cube.extras = Some(json!({"fatpad": {"schema": 1, "units": "m"}, "targetNames": ["a"]}));
    let m = read(&write_glb(&cube).expect("glb")).expect("valid");
    assert_eq!(m.format, MeshFormat::Glb);
    assert_eq!(m.name.as_deref(), Some("cube"));
    assert_eq!(m.file_positions.len(), 24);
    assert_eq!(m.file_triangles.len(), 12);
    assert_eq!(m.welded.mesh.positions.len(), 8);
    assert_eq!(m.welded.mesh.triangles.len(), 12);
    assert_eq!(m.welded.original_to_welded.len(), 24);
    for (f, &w) in m.welded.original_to_welded.iter().enumerate() {
        assert_eq!(m.file_positions[f], m.welded.mesh.positions[w as usize]);
    }
    // Closed, consistently oriented: nothing to warn about.
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    assert!(fatpad_core::Topology::new(m.mesh()).boundary_loops(m.mesh()).is_empty());
    // Render vertices are the file vertices, with their attributes.
    assert_eq!(m.render.file_vertex, (0..24).collect::<Vec<u32>>());
    assert_eq!(m.render.normals.as_ref().map(Vec::len), Some(24));
    assert_eq!(m.render.normals.as_ref().expect("normals")[0], DVec3::X);
    assert_eq!(m.render.uvs.as_ref().expect("uvs")[2], [1.0, 1.0]);
    // The `extras` feature of the gltf crates really keeps mesh extras.
    assert_eq!(m.extras, cube.extras);
    assert_eq!(m.groups.len(), 1);
    assert_eq!(m.groups[0].triangles, 0..12);
}

#[test]
fn embedded_gltf_reads_like_glb() {
    let cube = split_cube();
    let a = read(write_gltf_embedded(&cube).expect("gltf").as_bytes()).expect("valid");
    let b = read(&write_glb(&cube).expect("glb")).expect("valid");
    assert_eq!(a.format, MeshFormat::Gltf);
    assert_eq!(a.file_positions, b.file_positions);
    assert_eq!(a.file_triangles, b.file_triangles);
    assert_eq!(a.welded, b.welded);
}

#[test]
fn external_buffer_relative_to_base_dir() {
    let dir = temp_dir("external");
    let cube = split_cube();
    let (json, bin) = write_gltf_external(&cube, "cube%20data.bin").expect("gltf");
    std::fs::write(dir.join("cube.gltf"), &json).expect("write");
    std::fs::write(dir.join("cube data.bin"), &bin).expect("write");
    let m = fatpad_gltf::load_mesh(&dir.join("cube.gltf")).expect("valid");
    assert_eq!(m.format, MeshFormat::Gltf);
    assert_eq!(m.welded.mesh.positions.len(), 8);

    // The in-memory resolver gets the URI as written.
    let resolve = |uri: &str| {
        (uri == "cube%20data.bin")
            .then(|| bin.clone())
            .ok_or(fatpad_gltf::ResourceError::NotAvailable { uri: uri.to_string() })
    };
    assert!(read_gltf(json.as_bytes(), &resolve, MeshSelector::First).is_ok());

    std::fs::remove_file(dir.join("cube data.bin")).expect("remove");
    let e = fatpad_gltf::load_mesh(&dir.join("cube.gltf")).expect_err("missing");
    assert!(matches!(&e, ImportError::Resource { buffer: 0, .. }), "{e}");
    assert!(e.to_string().starts_with("buffer 0: \"cube%20data.bin\": "), "{e}");

    std::fs::write(dir.join("cube data.bin"), &bin[..bin.len() - 4]).expect("write");
    let e = fatpad_gltf::load_mesh(&dir.join("cube.gltf")).expect_err("short");
    assert!(matches!(e, ImportError::BufferTooShort { buffer: 0, .. }), "{e}");

    let e = fatpad_gltf::load_mesh(&dir.join("nothing.glb")).expect_err("no file");
    assert!(matches!(e, ImportError::Io { .. }));
    assert!(e.to_string().contains("nothing.glb"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two triangles of a unit square, as positions.
const SQUARE: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];

#[test]
fn two_primitives_indexed_and_non_indexed_are_concatenated() {
    let mut d = Doc::default();
    let p0 = d.positions(&SQUARE);
    let i0 = d.indices_u16(&[0, 1, 2, 0, 2, 3]);
    // Second primitive: non-indexed, the next square to the right (sharing an edge).
    let p1 = d.positions(&[
        [1.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [2.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
        [2.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
    ]);
    let meshes = json!([{"name": "sq", "primitives": [
        {"attributes": {"POSITION": p0}, "indices": i0},
        {"attributes": {"POSITION": p1}}
    ]}]);
    for file in [d.gltf(meshes.clone()), d.glb(meshes.clone())] {
        let m = read(&file).expect("valid");
        assert_eq!(m.file_positions.len(), 10);
        assert_eq!(m.file_triangles, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [7, 8, 9]]);
        assert_eq!(
            m.groups.iter().map(|g| (g.name.as_str(), g.triangles.clone())).collect::<Vec<_>>(),
            vec![("primitive 0", 0..2), ("primitive 1", 2..4)]
        );
        assert_eq!(m.welded.mesh.positions.len(), 6);
        assert_eq!(m.welded.original_to_welded, vec![0, 1, 2, 3, 1, 4, 5, 1, 5, 2]);
        assert!(m.warnings.is_empty(), "{:?}", m.warnings);
        assert_eq!(m.render.normals, None);
    }
    // Selection by name and index; errors name what exists.
    let file = d.gltf(meshes);
    assert!(read_gltf(&file, &no_external, MeshSelector::Name("sq".into())).is_ok());
    assert!(read_gltf(&file, &no_external, MeshSelector::Index(0)).is_ok());
    let e = read_gltf(&file, &no_external, MeshSelector::Name("head".into())).expect_err("none");
    assert_eq!(e.to_string(), "no mesh named \"head\" (meshes: sq)");
    let e = read_gltf(&file, &no_external, MeshSelector::Index(3)).expect_err("none");
    assert!(matches!(e, ImportError::MeshIndexOutOfRange { index: 3, count: 1 }));
    assert!(matches!(err(&d.gltf(json!([]))), ImportError::NoMesh));
}

#[test]
fn second_mesh_by_name() {
    let mut d = Doc::default();
    let p = d.positions(&SQUARE);
    let i = d.indices_u32(&[0, 1, 2]);
    let j = d.indices_u32(&[0, 2, 3]);
    let file = d.gltf(json!([
        {"name": "a", "primitives": [{"attributes": {"POSITION": p}, "indices": i}]},
        {"name": "b", "primitives": [{"attributes": {"POSITION": p}, "indices": j}], "extras": {"k": 2}}
    ]));
    let m = read_gltf(&file, &no_external, MeshSelector::Name("b".into())).expect("valid");
    assert_eq!(m.file_triangles, vec![[0, 2, 3]]);
    assert_eq!(m.extras, Some(json!({"k": 2})));
    assert_eq!(m.name.as_deref(), Some("b"));
}

#[test]
fn strips_and_fans_follow_the_spec() {
    let mut d = Doc::default();
    let p = d.positions(&SQUARE);
    // Strip 0 1 3 2 = triangles (0,1,3), (1,2,3) after the odd-triangle swap.
    let strip = d.indices_u32(&[0, 1, 3, 2]);
    let fan = d.indices_u32(&[0, 1, 2, 3]);
    let m = read(&d.gltf(json!([{"primitives": [
        {"attributes": {"POSITION": p}, "indices": strip, "mode": 5},
    ]}])))
    .expect("valid");
    assert_eq!(m.file_triangles, vec![[0, 1, 3], [1, 2, 3]]);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    let m = read(&d.gltf(json!([{"primitives": [
        {"attributes": {"POSITION": p}, "indices": fan, "mode": 6},
    ]}])))
    .expect("valid");
    assert_eq!(m.file_triangles, vec![[1, 2, 0], [2, 3, 0]]);
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
}

#[test]
fn points_and_lines_are_skipped_with_a_warning() {
    let mut d = Doc::default();
    let p = d.positions(&SQUARE);
    let i = d.indices_u32(&[0, 1, 2, 0, 2, 3]);
    let m = read(&d.gltf(json!([{"primitives": [
        {"attributes": {"POSITION": p}, "mode": 1},
        {"attributes": {"POSITION": p}, "indices": i},
    ]}])))
    .expect("valid");
    assert_eq!(m.warnings, vec![ImportWarning::SkippedPrimitive { primitive: 0, mode: "LINES" }]);
    assert_eq!(m.file_positions.len(), 4);
    assert_eq!(m.groups[0].name, "primitive 1");
    let e = err(&d.gltf(json!([{"primitives": [{"attributes": {"POSITION": p}, "mode": 0}]}])));
    assert!(matches!(e, ImportError::EmptyMesh { vertices: 0 }), "{e}");
}

#[test]
fn integer_and_normalized_accessors_and_u8_indices() {
    let mut d = Doc::default();
    // Quantized positions: u16 normalized (KHR_mesh_quantization style).
    let q: Vec<u8> = [0u16, 0, 0, 65535, 0, 0, 65535, 65535, 0, 0, 65535, 0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let view = d.view(&q);
    let p = d.accessor(
        json!({"bufferView": view, "componentType": 5123, "normalized": true, "count": 4, "type": "VEC3"}),
    );
    // Normals as normalized i8: (0, 0, 127) is +Z.
    let view = d.view(&[0, 0, 127, 0, 0, 0, 127, 0, 0, 0, 127, 0, 0, 0, 127, 0]);
    d.views[view]["byteStride"] = json!(4);
    let n = d.accessor(
        json!({"bufferView": view, "componentType": 5120, "normalized": true, "count": 4, "type": "VEC3"}),
    );
    let view = d.view(&[0, 1, 2, 0, 2, 3]);
    let i = d.accessor(json!({"bufferView": view, "componentType": 5121, "count": 6, "type": "SCALAR"}));
    let m =
        read(&d.gltf(json!([{"primitives": [{"attributes": {"POSITION": p, "NORMAL": n}, "indices": i}]}])))
            .expect("valid");
    let expected: Vec<DVec3> =
        SQUARE.iter().map(|p| DVec3::new(p[0].into(), p[1].into(), p[2].into())).collect();
    assert_eq!(m.file_positions, expected);
    assert_eq!(m.render.normals, Some(vec![DVec3::Z; 4]));
    assert_eq!(m.file_triangles, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn sparse_accessor_overrides_base_values() {
    let mut d = Doc::default();
    let p = d.positions(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [9.0, 9.0, 9.0], [0.0, 1.0, 0.0]]);
    let idx = d.view(&2u32.to_le_bytes());
    let val = d.view(&[1.0f32, 1.0, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>());
    d.accessors[p]["sparse"] = json!({"count": 1, "indices": {"bufferView": idx, "componentType": 5125}, "values": {"bufferView": val}});
    let i = d.indices_u32(&[0, 1, 2, 0, 2, 3]);
    let m = read(&d.gltf(json!([{"primitives": [{"attributes": {"POSITION": p}, "indices": i}]}])))
        .expect("valid");
    assert_eq!(m.file_positions[2], DVec3::new(1.0, 1.0, 0.0));
    // And the asset API reads the same accessor directly (as the rig reader will).
    let file = d.gltf(json!([]));
    let asset = GltfAsset::parse(&file, &no_external).expect("valid");
    let a = asset.read_accessor(p).expect("valid");
    assert_eq!((a.count, a.components), (4, 3));
    assert_eq!(&a.values[6..9], &[1.0, 1.0, 0.0]);
    // A sparse index past the count is an error naming the accessor.
    let bad_idx = d.view(&7u32.to_le_bytes());
    d.accessors[p]["sparse"]["indices"]["bufferView"] = json!(bad_idx);
    let e = err(&d.gltf(json!([{"primitives": [{"attributes": {"POSITION": p}, "indices": i}]}])));
    assert!(matches!(&e, ImportError::InvalidAccessor { accessor, .. } if *accessor == p), "{e}");
    assert!(e.to_string().contains("sparse index 7"), "{e}");
}

#[test]
fn index_out_of_range_names_primitive_triangle_and_index() {
    let mut d = Doc::default();
    let p = d.positions(&SQUARE);
    let good = d.indices_u32(&[0, 1, 2]);
    let bad = d.indices_u32(&[0, 1, 2, 0, 2, 4]);
    let e = err(&d.gltf(json!([{"primitives": [
        {"attributes": {"POSITION": p}, "indices": good},
        {"attributes": {"POSITION": p}, "indices": bad},
    ]}])));
    assert!(
        matches!(e, ImportError::IndexOutOfRange { primitive: 1, triangle: 1, index: 4, vertex_count: 4 }),
        "{e}"
    );
    assert_eq!(e.to_string(), "primitive 1, triangle 1: vertex index 4 is out of range (4 vertices)");
}

#[test]
fn non_finite_position_names_the_vertex() {
    let mut cube = split_cube();
    cube.positions[0] = DVec3::new(f64::NAN, 0.0, 0.0);
    assert!(matches!(write_glb(&cube), Err(ExportError::NonFinite { attribute: "position", vertex: 0 })));
    let mut d = Doc::default();
    let p = d.positions(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, f32::INFINITY, 0.0]]);
    let e = err(&d.gltf(json!([{"primitives": [{"attributes": {"POSITION": p}}]}])));
    assert!(matches!(e, ImportError::NonFinitePosition { vertex: 2, .. }), "{e}");
    assert!(e.to_string().starts_with("file vertex 2 "), "{e}");
}

#[test]
fn attribute_count_mismatch() {
    let mut doc = cube_json();
    // NORMAL accessor claims 23 of the 24 elements.
    let normal = doc["meshes"][0]["primitives"][0]["attributes"]["NORMAL"].as_u64().expect("normal") as usize;
    doc["accessors"][normal]["count"] = json!(23);
    let e = err(&bytes(&doc));
    assert!(
        matches!(
            e,
            ImportError::AttributeCountMismatch {
                primitive: 0,
                attribute: "NORMAL",
                count: 23,
                expected: 24
            }
        ),
        "{e}"
    );
    assert_eq!(e.to_string(), "primitive 0: NORMAL has 23 elements but POSITION has 24");
}

#[test]
fn index_count_not_a_multiple_of_three() {
    let mut doc = cube_json();
    let indices = doc["meshes"][0]["primitives"][0]["indices"].as_u64().expect("indices") as usize;
    doc["accessors"][indices]["count"] = json!(35);
    let e = err(&bytes(&doc));
    assert!(
        matches!(e, ImportError::IndexCountNotMultipleOf3 { primitive: 0, count: 35, what: "indices" }),
        "{e}"
    );
    let mut d = Doc::default();
    let p = d.positions(&SQUARE);
    let e = err(&d.gltf(json!([{"primitives": [{"attributes": {"POSITION": p}}]}])));
    assert_eq!(e.to_string(), "primitive 0: 4 vertices is not a multiple of 3 (mode TRIANGLES)");
}

#[test]
fn accessor_past_its_buffer_view_and_wrong_types() {
    let mut doc = cube_json();
    doc["accessors"][0]["count"] = json!(25);
    let e = err(&bytes(&doc));
    assert!(matches!(e, ImportError::InvalidAccessor { accessor: 0, .. }), "{e}");
    assert!(e.to_string().contains("buffer view 0"), "{e}");

    let mut doc = cube_json();
    doc["accessors"][0]["type"] = json!("VEC2");
    let e = err(&bytes(&doc));
    assert!(e.to_string().contains("POSITION must be VEC3, not VEC2"), "{e}");

    let mut doc = cube_json();
    doc["bufferViews"][0]["byteLength"] = json!(1_000_000);
    let e = err(&bytes(&doc));
    assert!(e.to_string().contains("runs past the end of buffer 0"), "{e}");

    let mut doc = cube_json();
    doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99);
    let e = err(&bytes(&doc));
    assert_eq!(
        e.to_string(),
        "primitive 0 POSITION refers to accessor 99, which does not exist (4 in the file)"
    );

    let mut doc = cube_json();
    doc["meshes"][0]["primitives"][0]["attributes"].as_object_mut().expect("obj").remove("POSITION");
    assert!(matches!(
        err(&bytes(&doc)),
        ImportError::MissingAttribute { primitive: 0, attribute: "POSITION" }
    ));
}

#[test]
fn truncated_glb_and_chunk_past_end() {
    let glb = write_glb(&split_cube()).expect("glb");
    let e = err(&glb[..glb.len() - 10]);
    assert!(
        matches!(e, ImportError::TruncatedGlb { declared, actual } if declared as usize == glb.len() && actual == glb.len() - 10),
        "{e}"
    );
    assert!(matches!(err(&glb[..7]), ImportError::TruncatedGlb { declared: 12, actual: 7 }));

    // BIN chunk length past the end (header length kept consistent with the data).
    let json_len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    let bin_header = 20 + json_len;
    let mut bad = glb.clone();
    bad[bin_header..bin_header + 4].copy_from_slice(&100_000u32.to_le_bytes());
    let e = err(&bad);
    assert!(matches!(e, ImportError::GlbChunkPastEnd { chunk: 1, length: 100_000, .. }), "{e}");
    assert!(
        e.to_string().starts_with(&format!("glb chunk 1 at byte {bin_header} declares 100000 bytes")),
        "{e}"
    );

    // No BIN chunk: buffer 0 has neither uri nor data.
    let mut short = glb[..bin_header].to_vec();
    short[8..12].copy_from_slice(&(bin_header as u32).to_le_bytes());
    let e = err(&short);
    assert!(matches!(e, ImportError::MissingBuffer { buffer: 0, uri: None }), "{e}");

    let mut v1 = glb.clone();
    v1[4] = 1;
    assert!(matches!(err(&v1), ImportError::InvalidGlb { .. }));
}

#[test]
fn buffer_shorter_than_declared_and_bad_data_uri() {
    let mut doc = cube_json();
    let len = doc["buffers"][0]["byteLength"].as_u64().expect("len");
    doc["buffers"][0]["byteLength"] = json!(len + 8);
    let e = err(&bytes(&doc));
    assert!(
        matches!(e, ImportError::BufferTooShort { buffer: 0, declared, actual } if declared == len + 8 && actual as u64 == len),
        "{e}"
    );

    let mut doc = cube_json();
    doc["buffers"][0]["uri"] = json!("data:application/octet-stream;base64,@@@@");
    assert!(matches!(err(&bytes(&doc)), ImportError::InvalidBufferUri { buffer: 0, .. }));
}

#[test]
fn invalid_json_and_unsupported() {
    let e = err(b"{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [");
    assert!(matches!(e, ImportError::InvalidJson { .. }));
    assert!(e.to_string().starts_with("invalid glTF JSON: "), "{e}");
    assert!(matches!(err(b"not json at all"), ImportError::InvalidJson { .. }));
    let mut doc = cube_json();
    doc["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    doc["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    assert_eq!(err(&bytes(&doc)).to_string(), "unsupported: required extension KHR_draco_mesh_compression (compressed geometry: decompress it first with `npx @gltf-transform/cli copy IN.glb OUT.glb`)");
    let mut doc = cube_json();
    doc["asset"]["version"] = json!("1.0");
    assert!(matches!(err(&bytes(&doc)), ImportError::Unsupported { .. }));
}

#[test]
fn requires_meshopt_reads_extensions_required_only() {
    let mut doc = cube_json();
    assert!(!fatpad_gltf::requires_meshopt(&bytes(&doc)));
    doc["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
    assert!(!fatpad_gltf::requires_meshopt(&bytes(&doc)), "used, not required: a fallback is there");
    doc["extensionsRequired"] = json!(["EXT_meshopt_compression"]);
    assert!(fatpad_gltf::requires_meshopt(&bytes(&doc)));
    assert!(!fatpad_gltf::requires_meshopt(b"glTF\x02\x00\x00\x00"), "a cut glb is not");
    assert!(!fatpad_gltf::requires_meshopt(b"{not json"));
}

#[test]
fn degenerate_non_manifold_and_collapsed_triangles_are_warnings() {
    let mut d = Doc::default();
    let p = d.positions(&[
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [2.0, 0.0, 0.0], // collinear with 0 and 1
        [1.0, 0.0, 0.0], // same position as 1
    ]);
    // Three triangles on edge 0-1, one degenerate (0,1,5), one collapsed (0,1,6).
    let i = d.indices_u32(&[0, 1, 2, 1, 0, 3, 0, 1, 4, 0, 1, 5, 0, 1, 6]);
    let m = read(&d.gltf(json!([{"primitives": [{"attributes": {"POSITION": p}, "indices": i}]}])))
        .expect("valid");
    let w = &m.warnings;
    assert!(w.contains(&ImportWarning::CollapsedTriangle { triangle: 4 }), "{w:?}");
    assert!(
        w.iter()
            .any(|w| matches!(w, ImportWarning::Mesh(MeshWarning::DegenerateTriangle { triangle: 3, .. }))),
        "{w:?}"
    );
    assert!(
        w.iter().any(|w| matches!(
            w,
            ImportWarning::Mesh(MeshWarning::NonManifoldEdge { a: 0, b: 1, triangles: 4 })
        )),
        "{w:?}"
    );
    assert_eq!(m.welded_triangle_to_file, vec![0, 1, 2, 3]);
    assert_eq!(m.file_triangles.len(), 5);
    for w in w {
        assert!(!w.to_string().is_empty());
    }
}

#[test]
fn attribute_on_some_primitives_only_is_dropped() {
    let mut d = Doc::default();
    let p = d.positions(&SQUARE);
    let n = d.floats(&[0.0, 0.0, 1.0].repeat(4), "VEC3", 3);
    let i = d.indices_u32(&[0, 1, 2]);
    let j = d.indices_u32(&[0, 2, 3]);
    let m = read(&d.gltf(json!([{"primitives": [
        {"attributes": {"POSITION": p, "NORMAL": n}, "indices": i},
        {"attributes": {"POSITION": p}, "indices": j},
    ]}])))
    .expect("valid");
    assert_eq!(m.render.normals, None);
    assert!(m.warnings.contains(&ImportWarning::DroppedAttribute {
        attribute: "NORMAL",
        reason: "primitive 1 has none".into()
    }));
}

#[test]
fn writer_rejects_bad_meshes() {
    assert!(matches!(write_glb(&GlbMesh::default()), Err(ExportError::Empty { .. })));
    let mut cube = split_cube();
    cube.triangles[3][2] = 24;
    assert!(matches!(write_glb(&cube), Err(ExportError::IndexOutOfRange { triangle: 3, index: 24, .. })));
    let mut cube = split_cube();
    cube.uvs.as_mut().expect("uvs").pop();
    assert!(matches!(
        write_glb(&cube),
        Err(ExportError::AttributeCount { attribute: "uvs", count: 23, expected: 24 })
    ));
}

#[test]
fn written_glb_is_well_formed() {
    let glb = write_glb(&split_cube()).expect("glb");
    assert_eq!(&glb[0..4], b"glTF");
    assert_eq!(u32::from_le_bytes([glb[4], glb[5], glb[6], glb[7]]), 2);
    assert_eq!(u32::from_le_bytes([glb[8], glb[9], glb[10], glb[11]]) as usize, glb.len());
    assert_eq!(glb.len() % 4, 0);
    let json_len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    assert_eq!(json_len % 4, 0);
    let doc: Value = serde_json::from_slice(&glb[20..20 + json_len]).expect("json");
    assert_eq!(doc["asset"]["version"], "2.0");
    assert_eq!(doc["scenes"][0]["nodes"], json!([0]));
    assert_eq!(doc["nodes"][0]["mesh"], 0);
    assert_eq!(doc["accessors"][0]["min"], json!([0.0, 0.0, 0.0]));
    assert_eq!(doc["accessors"][0]["max"], json!([1.0, 1.0, 1.0]));
    // The gltf crate's own validating loader accepts it too.
    let g = gltf::Gltf::from_slice(&glb).expect("gltf crate accepts");
    assert_eq!(g.meshes().count(), 1);
}
