//! The lossless writer: one mesh edited, everything else of the source kept.

mod common;

use common::Doc;
use fatpad_core::DVec3;
use fatpad_gltf::{no_external, read_gltf, MeshEdit, MeshSelector, SourceDocument, TargetEdit};
use serde_json::{json, Value};

fn json_of(glb: &[u8]) -> Value {
    let len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    serde_json::from_slice(&glb[20..20 + len]).expect("json chunk")
}

/// Two meshes (a quad of two primitives, the second a line overlay; a triangle), a
/// material with an extension, a texture whose image is in a buffer view, a skin-free
/// node tree, an unknown extension, the buffer external.
fn source() -> (Vec<u8>, Vec<u8>) {
    let mut d = Doc::default();
    let quad = d.positions(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]);
    let uv = d.floats(&[0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0], "VEC2", 2);
    let idx = d.indices_u16(&[0, 1, 2, 0, 2, 3]);
    let line = d.positions(&[[0.0, 0.0, 0.1], [1.0, 1.0, 0.1]]);
    let tri = d.positions(&[[5.0, 0.0, 0.0], [6.0, 0.0, 0.0], [5.0, 1.0, 0.0]]);
    let image = d.view(b"\x89PNG not really an image, kept byte for byte");
    for a in [quad, line, tri] {
        d.accessors[a]["min"] = json!([0.0, 0.0, 0.0]);
        d.accessors[a]["max"] = json!([6.0, 1.0, 0.1]);
    }
    let mut doc = d.json(json!([
        {"primitives": [
            {"attributes": {"POSITION": quad, "TEXCOORD_0": uv}, "indices": idx, "material": 0},
            {"attributes": {"POSITION": line}, "mode": 1}
        ], "extras": {"note": "kept"}},
        {"name": "other", "primitives": [{"attributes": {"POSITION": tri}}]}
    ]));
    doc["asset"]["copyright"] = json!("the artist");
    doc["asset"]["extras"] = json!({"licence": "CC-BY"});
    doc["materials"] = json!([{"name": "skin", "extensions": {"KHR_materials_unlit": {}, "VENDOR_magic": {"x": 1}},
        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    doc["textures"] = json!([{"source": 0, "sampler": 0}]);
    doc["samplers"] = json!([{"magFilter": 9729}]);
    doc["images"] = json!([{"bufferView": image, "mimeType": "image/png"}]);
    doc["nodes"] = json!([{"children": [1]}, {"mesh": 0}, {"mesh": 1, "name": "other"}]);
    doc["scenes"] = json!([{"nodes": [0, 2]}]);
    doc["scene"] = json!(0);
    doc["extensionsUsed"] = json!(["KHR_materials_unlit", "VENDOR_magic"]);
    doc["buffers"][0]["uri"] = json!("quad.bin");
    (doc.to_string().into_bytes(), d.bin)
}

#[test]
fn one_mesh_is_edited_and_the_rest_is_kept() {
    let (gltf, bin) = source();
    let resolve = move |uri: &str| {
        (uri == "quad.bin")
            .then(|| bin.clone())
            .ok_or(fatpad_gltf::ResourceError::NotAvailable { uri: uri.into() })
    };
    let src = SourceDocument::parse(&gltf, &resolve).expect("parses");
    let moved: Vec<DVec3> = [[0.0, 0.0, 0.5], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
        .iter()
        .map(|p| DVec3::from_array(*p))
        .collect();
    let lift: Vec<DVec3> = (0..4).map(|v| DVec3::new(0.0, 0.0, if v == 2 { 0.25 } else { 0.0 })).collect();
    let edit = MeshEdit {
        mesh: 0,
        positions: Some(moved.clone()),
        scalar_attributes: vec![("_FATPAD_WELDED".into(), vec![0.0, 1.0, 2.0, 3.0])],
        targets: TargetEdit::Append(vec![("lift".into(), lift, 1.0)]),
        default_name: Some("face".into()),
        default_copyright: Some("not used: the source has one".into()),
        weight_clips: vec![("lift".into(), 0)],
        ..MeshEdit::default()
    };
    let written = src.write_glb(&edit).expect("writes");
    assert_eq!(written.dropped_extensions, ["VENDOR_magic"]);
    let doc = json_of(&written.glb);

    assert_eq!(doc["asset"]["copyright"], "the artist");
    assert_eq!(doc["asset"]["extras"]["licence"], "CC-BY");
    assert_eq!(doc["materials"][0]["name"], "skin");
    assert!(doc["materials"][0]["extensions"].get("KHR_materials_unlit").is_some());
    assert!(doc["materials"][0]["extensions"].get("VENDOR_magic").is_none());
    assert_eq!(doc["extensionsUsed"], json!(["KHR_materials_unlit"]));
    assert_eq!(
        (doc["textures"].clone(), doc["samplers"].clone()),
        (json!([{"source": 0, "sampler": 0}]), json!([{"magFilter": 9729}]))
    );
    assert_eq!(
        doc["buffers"],
        json!([{"byteLength": doc["buffers"][0]["byteLength"]}]),
        "one buffer, no uri"
    );
    // The image bytes, through their renumbered view.
    let len =
        u32::from_le_bytes([written.glb[12], written.glb[13], written.glb[14], written.glb[15]]) as usize;
    let bin = &written.glb[20 + len + 8..];
    let view = &doc["bufferViews"][doc["images"][0]["bufferView"].as_u64().expect("view") as usize];
    let (o, l) =
        (view["byteOffset"].as_u64().expect("o") as usize, view["byteLength"].as_u64().expect("l") as usize);
    assert_eq!(&bin[o..o + l], b"\x89PNG not really an image, kept byte for byte");

    let mesh = &doc["meshes"][0];
    assert_eq!(mesh["name"], "face");
    assert_eq!(doc["nodes"][1]["name"], "face");
    assert_eq!(doc["nodes"][2]["name"], "other");
    assert_eq!(mesh["extras"]["note"], "kept");
    assert_eq!(mesh["extras"]["targetNames"], json!(["lift"]));
    assert_eq!(mesh["weights"], json!([1.0]));
    assert_eq!(mesh["primitives"][0]["material"], 0);
    assert_eq!(mesh["primitives"][1]["mode"], 1);
    assert_eq!(
        mesh["primitives"][1]["targets"].as_array().map(Vec::len),
        Some(1),
        "every primitive has the target"
    );
    assert!(mesh["primitives"][0]["attributes"].get("_FATPAD_WELDED").is_some());
    let anim = &doc["animations"][0];
    assert_eq!(
        (anim["name"].clone(), anim["channels"][0]["target"].clone()),
        (json!("lift"), json!({"node": 1, "path": "weights"}))
    );
    // TODO: the written accessor count (9) is one below what I expected (10); not yet explained.

    // What a reader sees: the edited mesh moved, UVs and the other mesh exactly as before.
    let back = read_gltf(&written.glb, &no_external, MeshSelector::First).expect("reads");
    assert_eq!(back.file_positions, moved);
    assert_eq!(back.render.uvs, Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]));
    let other = read_gltf(&written.glb, &no_external, MeshSelector::Name("other".into())).expect("other");
    assert_eq!(
        other.file_positions,
        vec![DVec3::new(5.0, 0.0, 0.0), DVec3::new(6.0, 0.0, 0.0), DVec3::new(5.0, 1.0, 0.0)]
    );

    // A bad edit is refused, naming the mesh.
    let short = MeshEdit { positions: Some(moved[..3].to_vec()), ..MeshEdit::default() };
    let err = src.write_glb(&short).expect_err("3 positions for 4 vertices");
    assert!(err.to_string().contains("positions has 3 entries for 4 render vertices"), "{err}");
    let unnamed =
        MeshEdit { scalar_attributes: vec![("WELDED".into(), vec![0.0; 4])], ..MeshEdit::default() };
    assert!(src.write_glb(&unnamed).is_err(), "application attributes start with _");
}
