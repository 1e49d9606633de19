//! `fatpad rig` on a head that comes with more than its face (issue 9: "the user's
//! topology, vertex order, UVs, normals, materials, textures and other meshes/nodes are
//! kept"): a glTF built here from the project's own remesh of the default face (UVs,
//! normals, a skin material) with two eyeballs on their own translated nodes (a textured
//! material whose PNG is inside the file). The rig file must hold the same meshes, nodes,
//! materials, textures, samplers and image bytes, the eyes' data value for value, the
//! face's material, UVs and rest positions, and read back as a rig; the Khronos
//! validator reports no error and no warning. Also: `--mesh NAME` when the largest mesh
//! is not the face, and a `.gltf` with its buffer and image beside it written as one
//! self-contained `.glb`. Nothing here is committed: every file is generated.

use std::path::Path;

use fatpad_core::remesh::decimate;
use fatpad_core::{DVec3, TriMesh};
use fatpad_gltf::{no_external, read_gltf, MeshSelector};
use serde_json::{json, Value};

mod common;
use common::*;

/// A glTF document being built: its JSON arrays and one binary buffer.
#[derive(Default)]
struct Doc {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Doc {
    fn view(&mut self, data: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.views.push(json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": data.len()}));
        self.bin.extend_from_slice(data);
        self.views.len() - 1
    }

    fn floats(&mut self, values: &[f32], ty: &str, per: usize, bounds: bool) -> usize {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&data);
        let mut a =
            json!({"bufferView": view, "componentType": 5126, "count": values.len() / per, "type": ty});
        if bounds {
            let lo: Vec<f32> = (0..per)
                .map(|k| values.iter().skip(k).step_by(per).copied().fold(f32::INFINITY, f32::min))
                .collect();
            let hi: Vec<f32> = (0..per)
                .map(|k| values.iter().skip(k).step_by(per).copied().fold(f32::NEG_INFINITY, f32::max))
                .collect();
            a["min"] = json!(lo);
            a["max"] = json!(hi);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    fn indices(&mut self, triangles: &[[u32; 3]]) -> usize {
        let data: Vec<u8> = triangles.iter().flatten().flat_map(|&i| (i as u16).to_le_bytes()).collect();
        let view = self.view(&data);
        self.accessors.push(
            json!({"bufferView": view, "componentType": 5123, "count": triangles.len() * 3, "type": "SCALAR"}),
        );
        self.accessors.len() - 1
    }

    /// A primitive of `m`: positions, normals, optional UVs, indices.
    fn primitive(&mut self, m: &TriMesh, uvs: Option<&[[f32; 2]]>, material: usize) -> Value {
        let flat =
            |v: &[DVec3]| v.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect::<Vec<f32>>();
        let position = self.floats(&flat(&m.positions), "VEC3", 3, true);
        let normal = self.floats(&flat(&m.vertex_normals()), "VEC3", 3, false);
        let mut attributes = json!({"POSITION": position, "NORMAL": normal});
        if let Some(uvs) = uvs {
            let flat: Vec<f32> = uvs.iter().flatten().copied().collect();
            attributes["TEXCOORD_0"] = json!(self.floats(&flat, "VEC2", 2, false));
        }
        json!({"attributes": attributes, "indices": self.indices(&m.triangles), "material": material})
    }
}

/// A 4 × 4 RGBA PNG (an iris-blue checker), encoded by the `png` crate.
fn png_image() -> Vec<u8> {
    let mut out = Vec::new();
    let mut e = png::Encoder::new(&mut out, 4, 4);
    e.set_color(png::ColorType::Rgba);
    e.set_depth(png::BitDepth::Eight);
    let pixels: Vec<u8> = (0..16)
        .flat_map(|i| if (i + i / 4) % 2 == 0 { [40, 90, 200, 255] } else { [230, 230, 225, 255] })
        .collect();
    e.write_header().expect("png header").write_image_data(&pixels).expect("png data");
    out
}

/// The default face's surface decimated to 2000 vertices (`fatpad_core::remesh`), metres.
fn face_surface() -> TriMesh {
    let face = fatpad_gltf::load_mesh(&repo().join("public/face.glb")).expect("default face");
    decimate(&face.welded.mesh, 2000)
}

/// The head: mesh 0 `face` (material 1 `skin`, UVs from a front projection), meshes 1
/// and 2 the eyeballs (material 0 `eye`, its base colour a PNG inside the file) at the
/// eyes on nodes of their own, all under a `head` node; `extra` meshes are added after
/// (each on a node of its own, material 1). Returns the JSON and the binary buffer.
fn head_document(extra: &[(&str, TriMesh)]) -> (Value, Vec<u8>) {
    let face = face_surface();
    let mut d = Doc::default();
    let uvs: Vec<[f32; 2]> =
        face.positions.iter().map(|p| [(p.x * 5.0 + 0.5) as f32, (0.5 - p.y * 5.0) as f32]).collect();
    let face_prim = d.primitive(&face, Some(&uvs), 1);
    let eye_l = fatpad_core::shapes::icosphere(2, 0.012);
    let eye_r = fatpad_core::shapes::icosphere(1, 0.012);
    let eye_uvs = |m: &TriMesh| -> Vec<[f32; 2]> {
        m.positions.iter().map(|p| [(p.x / 0.024 + 0.5) as f32, (0.5 - p.y / 0.024) as f32]).collect()
    };
    let (uv_l, uv_r) = (eye_uvs(&eye_l), eye_uvs(&eye_r));
    let l = d.primitive(&eye_l, Some(&uv_l), 0);
    let r = d.primitive(&eye_r, Some(&uv_r), 0);
    let mut meshes = vec![
        json!({"name": "face", "primitives": [face_prim]}),
        json!({"name": "eye.L", "primitives": [l]}),
        json!({"name": "eye.R", "primitives": [r]}),
    ];
    let mut nodes = vec![
        json!({"name": "head", "children": [1, 2, 3], "translation": [0.0, 1.6, 0.0]}),
        json!({"name": "face", "mesh": 0}),
        json!({"name": "eye.L", "mesh": 1, "translation": [0.032, 0.035, 0.06]}),
        json!({"name": "eye.R", "mesh": 2, "translation": [-0.032, 0.035, 0.06]}),
    ];
    for (name, m) in extra {
        let p = d.primitive(m, None, 1);
        meshes.push(json!({"name": name, "primitives": [p]}));
        nodes.push(json!({"name": name, "mesh": meshes.len() - 1}));
        let child = nodes.len() - 1;
        nodes[0]["children"].as_array_mut().expect("children").push(json!(child));
    }
    let image = d.view(&png_image());
    let doc = json!({
        "asset": {"version": "2.0", "generator": "fatpad tests/rig_keep.rs", "copyright": "the artist"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [
            {"name": "eye", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0}},
            {"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.5, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.7}}
        ],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}],
        "images": [{"name": "iris", "bufferView": image, "mimeType": "image/png"}],
        "accessors": d.accessors,
        "bufferViews": d.views,
        "buffers": [{"byteLength": d.bin.len()}],
    });
    (doc, d.bin)
}

fn glb_of(doc: &Value, bin: &[u8]) -> Vec<u8> {
    fatpad_gltf::assemble_glb(doc.to_string().as_bytes(), Some(bin)).expect("glb")
}

/// The bytes of image `i` of a `.glb` (in a buffer view).
fn image_bytes(glb: &[u8], i: usize) -> Vec<u8> {
    let (doc, bin) = glb_chunks(glb);
    let view =
        &doc["bufferViews"][doc["images"][i]["bufferView"].as_u64().expect("image in a view") as usize];
    let at = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    bin[at..at + view["byteLength"].as_u64().expect("length") as usize].to_vec()
}

/// Mesh `i` of a file as the importer reads it.
fn mesh_of(glb: &[u8], i: usize) -> fatpad_gltf::ImportedMesh {
    read_gltf(glb, &no_external, MeshSelector::Index(i)).expect("mesh")
}

/// Everything of the input besides the face's vertex data, targets and rig is in the
/// rig file as it was.
fn assert_kept(input: &[u8], output: &[u8], face: usize) {
    let (a, _) = glb_chunks(input);
    let (b, _) = glb_chunks(output);
    for key in ["nodes", "scenes", "scene", "materials", "textures", "samplers"] {
        assert_eq!(a[key], b[key], "{key} kept");
    }
    assert_eq!(a["asset"]["copyright"], b["asset"]["copyright"]);
    let meshes = a["meshes"].as_array().expect("meshes").len();
    assert_eq!(b["meshes"].as_array().map(Vec::len), Some(meshes), "every mesh");
    for i in 0..meshes {
        assert_eq!(a["meshes"][i]["name"], b["meshes"][i]["name"]);
        // Each primitive's material, mode and attribute set (the face gains the rig's
        // vertex maps and morph targets).
        let (pa, pb) = (&a["meshes"][i]["primitives"][0], &b["meshes"][i]["primitives"][0]);
        assert_eq!(pa["material"], pb["material"], "mesh {i}: material");
        assert_eq!(pa["mode"], pb["mode"]);
        for attribute in pa["attributes"].as_object().expect("attributes").keys() {
            assert!(pb["attributes"].get(attribute).is_some(), "mesh {i}: {attribute} kept");
        }
        let (ma, mb) = (mesh_of(input, i), mesh_of(output, i));
        assert_eq!(ma.file_positions, mb.file_positions, "mesh {i}: positions value for value");
        assert_eq!(ma.file_triangles, mb.file_triangles, "mesh {i}: triangles, vertex order");
        assert_eq!(ma.render.normals, mb.render.normals, "mesh {i}: normals");
        assert_eq!(ma.render.uvs, mb.render.uvs, "mesh {i}: UVs");
        if i != face {
            let keys = |p: &Value| p["attributes"].as_object().map(|o| o.keys().cloned().collect::<Vec<_>>());
            assert_eq!(keys(pa), keys(pb), "mesh {i}: no attribute added");
            assert!(
                b["meshes"][i].get("extras").is_none() && pb.get("targets").is_none(),
                "mesh {i}: untouched"
            );
        }
    }
    let images = a["images"].as_array().expect("images").len();
    assert_eq!(b["images"].as_array().map(Vec::len), Some(images));
    for i in 0..images {
        assert_eq!(image_bytes(input, i), image_bytes(output, i), "image {i}: the same bytes");
        assert_eq!(a["images"][i]["mimeType"], b["images"][i]["mimeType"]);
        assert_eq!(a["images"][i]["name"], b["images"][i]["name"]);
    }
    assert_eq!(b["buffers"].as_array().map(Vec::len), Some(1), "one buffer: the BIN chunk");
    assert!(b["buffers"][0].get("uri").is_none() && b["images"][0].get("uri").is_none(), "self-contained");
}

/// The rig reads back (`fatpad inspect`: its cages pass, all 61 handles), on the face
/// mesh, with its rest the face's file positions bit for bit and the 52 units.
fn assert_rig_on_face(rig: &Path, input: &[u8], face: usize) {
    let inspect = inspect_with_valid_cages(rig, "multi-mesh head");
    assert_eq!(inspect["rig"]["handles"].as_array().map(Vec::len), Some(61), "{inspect}");
    let bytes = std::fs::read(rig).expect("rig");
    let (read, r) = fatpad_gltf::read_rig_glb(&bytes).expect("the rig reads back");
    let head = mesh_of(input, face);
    assert!(r.rest == head.welded.mesh.positions, "the rest pose, bit for bit");
    assert_eq!(read.name.as_deref(), head.name.as_deref());
    assert_eq!(read.targets.len(), 52, "every unit");
    let (doc, _) = glb_chunks(&bytes);
    assert!(doc["meshes"][face]["extras"]["fatpad"]["schema"].is_u64(), "the rig is on the face mesh");
    assert!(doc["meshes"][face]["extras"]["fatpadTransfer"]["frame"].is_object());
    assert_eq!(doc["extensionsRequired"], json!(["KHR_mesh_quantization"]), "units quantised");
}

#[test]
fn a_head_with_eyes_and_textures_keeps_them_in_its_rig_file() {
    let dir = scratch("multi");
    let (doc, bin) = head_document(&[]);
    let input = glb_of(&doc, &bin);
    let head = dir.join("head.glb");
    std::fs::write(&head, &input).expect("write");
    let rig = dir.join("rig.glb");
    let report = rig_report(&head, &rig, "multi-mesh head");
    assert_eq!(report["mesh"], "face", "the face is the largest mesh");
    let output = std::fs::read(&rig).expect("rig");
    assert_kept(&input, &output, 0);
    assert_rig_on_face(&rig, &input, 0);
    validate(&rig);
}

#[test]
fn a_gltf_with_its_buffer_and_image_beside_it_becomes_one_glb() {
    let dir = scratch("external");
    let (mut doc, bin) = head_document(&[]);
    let input = glb_of(&doc, &bin);
    // The same head as .gltf: the buffer and the PNG as files beside it (the image's
    // buffer view left unused by anything else).
    std::fs::write(dir.join("head data.bin"), &bin).expect("bin");
    std::fs::write(dir.join("iris.png"), png_image()).expect("png");
    doc["buffers"][0]["uri"] = json!("head%20data.bin");
    doc["images"][0] = json!({"name": "iris", "uri": "iris.png"});
    let gltf = dir.join("head.gltf");
    std::fs::write(&gltf, doc.to_string()).expect("gltf");
    let rig = dir.join("rig.glb");
    rig_report(&gltf, &rig, "external head");
    let output = std::fs::read(&rig).expect("rig");
    assert_kept(&input, &output, 0);
    assert_eq!(glb_chunks(&output).0["images"][0]["mimeType"], "image/png", "its type from its signature");
    assert_rig_on_face(&rig, &input, 0);
    validate(&rig);

    // An image outside the folder (the resource policy) is refused, nothing written.
    doc["images"][0] = json!({"uri": "../iris.png"});
    std::fs::write(&gltf, doc.to_string()).expect("gltf");
    let refused = dir.join("refused.glb");
    let o = fatpad(&["rig", &s(&gltf), "-o", &s(&refused)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("image 0") && err.contains("self-contained"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!refused.exists());
}

/// The face mesh is the one with the most triangles unless `--mesh` names it
/// (docs/transfer.md): with a body larger than the face, the default rigs the body and
/// fails (a sphere is no head) with a message naming `--mesh` and the meshes; `--mesh
/// face` rigs the face and keeps the body.
#[test]
fn mesh_names_the_face_when_a_larger_mesh_is_not_it() {
    let dir = scratch("mesh-flag");
    let body = fatpad_core::shapes::icosphere(4, 0.25);
    let (doc, bin) = head_document(&[("body", body)]);
    let input = glb_of(&doc, &bin);
    let head = dir.join("head.glb");
    std::fs::write(&head, &input).expect("write");
    let rig = dir.join("rig.glb");
    let o = fatpad(&["rig", &s(&head), "-o", &s(&rig)]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(err.contains("--mesh") && err.contains("`body`") && err.contains("face"), "{err}");
    assert!(!rig.exists(), "nothing written");

    let report: Value = serde_json::from_str(
        ok(&fatpad(&["rig", &s(&head), "--mesh", "face", "-o", &s(&rig), "--json"])).trim(),
    )
    .expect("JSON");
    assert_eq!(report["mesh"], "face");
    let output = std::fs::read(&rig).expect("rig");
    assert_kept(&input, &output, 0);
    assert_rig_on_face(&rig, &input, 0);
}

/// What the page's rig worker runs (`crates/fatpad-rig-web`'s `Rigger`: `load_head` of the
/// dropped file's bytes with no external files, the template from `public/`, `rig_head`,
/// `report_json`, `rig_glb`), whose `.glb` the page opens and `File → Save rigged model`
/// downloads as it is (`model_bytes`): the eyes, materials and texture are in it. A `.gltf`
/// naming files beside it cannot be read there (the page fetches nothing a file names).
#[test]
fn the_page_workers_rig_keeps_the_other_meshes() {
    let (mut doc, bin) = head_document(&[]);
    let input = glb_of(&doc, &bin);
    let label = "“head.glb”";
    let head = fatpad_rig::load_head(&input, Some("glb"), &no_external, None, label).expect("a head");
    let read = |p: &str| std::fs::read_to_string(repo().join(p)).expect("public/ file");
    let fatpads =
        fatpad_rig::Template::from_json(&read("public/templates/hm08/fatpads.json")).expect("template");
    let face_glb = std::fs::read(repo().join("public/face.glb")).expect("face.glb");
    let template = fatpad_rig::TemplateRig::new(
        &face_glb,
        "the default face",
        &fatpads,
        &read("public/templates/hm08/landmarks.json"),
    )
    .expect("template rig");
    let r =
        fatpad_rig::rig_head(&template, &head.mesh, None, &mut |_| fatpad_rig::Flow::Continue).expect("rigs");
    let report = fatpad_rig::report_json(&head.file, &head.name, "", &head.mesh, &r, 0.0);
    let saved = fatpad_rig::rig_glb(&head, &r, &report).expect("rig file").glb;
    assert_kept(&input, &saved, 0);
    let dir = scratch("worker");
    let file = dir.join("head.rig.glb");
    std::fs::write(&file, &saved).expect("write");
    assert_rig_on_face(&file, &input, 0);

    doc["buffers"][0]["uri"] = json!("head.bin");
    let gltf = doc.to_string();
    let e = fatpad_rig::load_head(gltf.as_bytes(), Some("gltf"), &no_external, None, "“head.gltf”")
        .err()
        .expect("refused");
    assert!(e.to_string().contains("head.bin"), "{e}");
}

/// The page's mesh choice (`crates/fatpad-rig-web`'s `Rigger::meshes` and its `mesh` index):
/// `load_head_mesh` lists every mesh of the file with its triangles, picks the one with the
/// most by default (as `fatpad rig` does) or the one at an index, and refuses an index out of
/// range, or any other index for an OBJ, with a typed error.
#[test]
fn the_page_picks_the_face_mesh_by_index_and_lists_the_meshes() {
    use fatpad_rig::{load_head_mesh, HeadMesh, MeshChoice, RigError};
    let (doc, bin) = head_document(&[]);
    let input = glb_of(&doc, &bin);
    let triangles = |i: usize| mesh_of(&input, i).welded.mesh.triangles.len();
    let expected: Vec<MeshChoice> = ["face", "eye.L", "eye.R"]
        .iter()
        .enumerate()
        .map(|(index, name)| MeshChoice { index, name: (*name).into(), triangles: triangles(index) })
        .collect();
    assert!(expected[0].triangles > expected[1].triangles.max(expected[2].triangles));
    let load = |pick| load_head_mesh(&input, Some("glb"), &no_external, pick, "“head.glb”");
    let largest = load(HeadMesh::Largest).expect("the largest");
    assert_eq!(largest.meshes, expected);
    assert_eq!((largest.name.as_str(), largest.document.as_ref().map(|d| d.1)), ("face", Some(0)));
    let eye = load(HeadMesh::Index(2)).expect("mesh 2");
    assert_eq!(eye.meshes, expected, "the same list whichever is picked");
    assert_eq!((eye.name.as_str(), eye.document.as_ref().map(|d| d.1)), ("eye.R", Some(2)));
    assert_eq!(eye.mesh.welded.mesh.triangles.len(), expected[2].triangles);
    let named = load(HeadMesh::Name("eye.L")).expect("by name");
    assert_eq!(named.document.as_ref().map(|d| d.1), Some(1));
    let e = load(HeadMesh::Index(3)).err().expect("out of range");
    assert!(matches!(e, RigError::Mesh { .. }), "{e}");

    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let one = load_head_mesh(obj.as_bytes(), Some("obj"), &no_external, HeadMesh::Index(0), "o")
        .expect("an OBJ's one mesh");
    assert_eq!(one.meshes, vec![MeshChoice { index: 0, name: "obj".into(), triangles: 1 }]);
    let e = load_head_mesh(obj.as_bytes(), Some("obj"), &no_external, HeadMesh::Index(1), "o").err();
    assert!(matches!(e, Some(RigError::MeshNameOnObj { .. })));
}
