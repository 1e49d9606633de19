//! The rig inside glTF: a rig baked on a synthetic face is written as glb and read
//! back with the same pads, handles, cages and poses; broken files give typed errors
//! naming the field; no input makes the reader panic.
//!
//! Set `FATPAD_RIG_GLB_OUT=<dir>` to keep `rig.glb` and `rig-targets.glb` there,
//! for the Khronos validator (`scripts/face/validate-gltf.mjs`).

mod common;

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::OnceLock;

use fatpad_core::rig::{bake, BakeParams, HandleField, PadSpec, Pose, Rig, SkinPoint};
use fatpad_core::rng::SplitMix64;
use fatpad_core::{DVec3, TriMesh};
use fatpad_gltf::rig::stored_rig;
use fatpad_gltf::{
    assemble_glb, no_external, read_gltf, read_rig_glb, write_glb, write_rig_glb, write_rig_glb_quantised,
    write_rig_gltf_embedded, GlbMesh, GltfAsset, MeshSelector, RigFileError, RiggedFace, RIG_SCHEMA,
    RIG_SCHEMA_VERTEX_HANDLES,
};
use serde_json::{json, Value};

const N: usize = 41;
/// Grid column whose vertices carry two UVs (a seam): render vertices ≠ welded.
const SEAM: usize = 20;

/// The core's rig test fixture (a 41×41 dome with four pads).
fn dome() -> (TriMesh, Vec<PadSpec>) {
    fatpad_core::rig::dome_fixture(N)
}

/// The dome as a renderer draws it: column `SEAM` is split (its vertices appear
/// twice, with two UVs), normals of the ellipsoid, a base-vertex map.
fn render_face(face: &TriMesh) -> RiggedFace {
    let welded = face.positions.len();
    let mut positions = face.positions.clone();
    let mut render_to_welded: Vec<u32> = (0..welded as u32).collect();
    let mut uvs: Vec<[f64; 2]> =
        (0..welded).map(|v| [(v % N) as f64 / 40.0, (v / N) as f64 / 40.0]).collect();
    let mut duplicate = vec![u32::MAX; welded];
    for j in 0..N {
        let w = j * N + SEAM;
        duplicate[w] = positions.len() as u32;
        positions.push(face.positions[w]);
        render_to_welded.push(w as u32);
        uvs.push([0.75, j as f64 / 40.0]);
    }
    // Cells right of the seam use the duplicates (two triangles per cell, in cell order).
    let triangles = face
        .triangles
        .iter()
        .enumerate()
        .map(|(t, tri)| {
            if (t / 2) % (N - 1) >= SEAM {
                tri.map(|v| if duplicate[v as usize] != u32::MAX { duplicate[v as usize] } else { v })
            } else {
                *tri
            }
        })
        .collect();
    let normals =
        positions.iter().map(|p| DVec3::new(p.x / 0.04, p.y / 0.04, p.z / 0.01).normalize()).collect();
    RiggedFace {
        base_vertex: Some((0..positions.len() as u32).map(|r| 1000 + r).collect()),
        positions,
        normals: Some(normals),
        uvs: Some(uvs),
        triangles,
        render_to_welded,
        targets: Vec::new(),
        name: Some("dome".into()),
        facing: None,
        to_template: None,
    }
}

struct Fixture {
    rig: Rig,
    face: RiggedFace,
    glb: Vec<u8>,
}

fn fixture() -> &'static Fixture {
    static FIXTURE: OnceLock<Fixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let (mesh, pads) = dome();
        // The paper's handle field, so that ψ is stored and read back too.
        let params = BakeParams { field: HandleField::Green, ..BakeParams::default() };
        let rig = bake(&mesh, &pads, &params, &mut |_, _, _| {}).expect("the dome bakes");
        let face = render_face(&mesh);
        let glb = write_rig_glb(&face, &rig).expect("rig glb");
        Fixture { rig, face, glb }
    })
}

fn f32_exact(x: f64) -> f64 {
    f64::from(x as f32)
}

fn f32_vec(p: DVec3) -> DVec3 {
    DVec3::new(f32_exact(p.x), f32_exact(p.y), f32_exact(p.z))
}

fn random_pose(rig: &Rig, seed: u64) -> Pose {
    let mut rng = SplitMix64::new(seed);
    let offsets: BTreeMap<String, DVec3> = rig
        .handles
        .iter()
        .map(|h| {
            let d = DVec3::new(rng.range(-0.01, 0.01), rng.range(-0.01, 0.01), rng.range(-0.01, 0.01));
            (h.name.clone(), d)
        })
        .collect();
    Pose { offsets }
}

/// The glb's JSON document.
fn json_of(glb: &[u8]) -> Value {
    let len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    serde_json::from_slice(&glb[20..20 + len]).expect("json chunk")
}

/// The glb with its JSON replaced by `edit` of it (same BIN chunk).
fn edited(glb: &[u8], edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    let mut doc = json_of(glb);
    edit(&mut doc);
    let bin = &glb[20 + len + 8..];
    assemble_glb(doc.to_string().as_bytes(), Some(bin)).expect("glb")
}

fn field_error(result: Result<(RiggedFace, Rig), RigFileError>) -> (String, String) {
    match result {
        Err(RigFileError::Field { path, reason }) => (path, reason),
        other => panic!("expected a field error, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn a_rig_round_trips_through_glb() {
    let Fixture { rig, face, glb } = fixture();
    let (face2, rig2) = read_rig_glb(glb).expect("reads back");

    // The face, up to f32 storage.
    assert_eq!(face2.positions, face.positions.iter().map(|&p| f32_vec(p)).collect::<Vec<_>>());
    assert_eq!(face2.triangles, face.triangles);
    assert_eq!(face2.render_to_welded, face.render_to_welded);
    assert_eq!(face2.base_vertex, face.base_vertex);
    assert_eq!(face2.name, face.name);
    assert_eq!(face2.uvs.as_ref().map(Vec::len), Some(face.positions.len()));
    assert!(face2.targets.is_empty());

    // The rig: indices exactly, values up to f32 rounding.
    assert_eq!(rig2.rest, rig.rest.iter().map(|&p| f32_vec(p)).collect::<Vec<_>>());
    assert_eq!(rig2.triangles, rig.triangles);
    assert_eq!(rig2.pads.len(), rig.pads.len());
    for (a, b) in rig2.pads.iter().zip(&rig.pads) {
        assert_eq!((&a.name, a.cage, &a.vertices), (&b.name, b.cage, &b.vertices));
        let movable: Vec<(u32, f64)> = b.movable.iter().map(|&(v, m)| (v, f32_exact(m))).collect();
        assert_eq!(a.movable, movable);
    }
    assert!(rig.pads.iter().any(|p| !p.movable.is_empty()), "the fixture has movable borders");
    assert_eq!(rig2.handles.len(), rig.handles.len());
    for (a, b) in rig2.handles.iter().zip(&rig.handles) {
        let mut b = b.clone();
        b.skin_factor = f32_exact(b.skin_factor);
        assert_eq!(*a, b);
    }
    for (a, b) in rig2.cages.iter().zip(&rig.cages) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.fixed, b.fixed);
        assert_eq!(a.cage.triangles(), b.cage.triangles());
        assert_eq!(a.cage.vertices(), b.cage.vertices().iter().map(|&p| f32_vec(p)).collect::<Vec<_>>());
    }
    assert_eq!(rig2.cages.len(), rig.cages.len());
    // Weights, φ and ψ quantised (u16 over each array's range): what `stored_rig` says,
    // within half a step of the baked values.
    let stored = stored_rig(rig).expect("storable");
    for ((a, b), s) in rig2.coordinates.iter().zip(&rig.coordinates).zip(&stored.coordinates) {
        assert_eq!((&a.vertices, &a.faces), (&b.vertices, &b.faces));
        let range = |v: &[f64]| {
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - v.iter().copied().fold(f64::INFINITY, f64::min)
        };
        for (x, y, z, range) in [
            (&a.weights, &b.weights, &s.weights, 1.0),
            (&a.phi, &b.phi, &s.phi, range(&b.phi)),
            (&a.psi, &b.psi, &s.psi, range(&b.psi)),
        ] {
            assert_eq!(*x, *z);
            let step = range / 65535.0;
            for (q, v) in x.iter().zip(y) {
                assert!((q - v).abs() <= 0.5 * step * (1.0 + 1e-6) + 1e-7 * v.abs(), "{q} vs {v}");
            }
        }
    }

    // The rest pose is the stored face exactly; a random pose within f32 storage error.
    assert_eq!(rig2.deform(&Pose::default()).expect("rest"), face2.positions[..rig.rest.len()].to_vec());
    for seed in [1, 2, 3] {
        let pose = random_pose(rig, seed);
        let (a, b) = (rig2.deform(&pose).expect("pose"), rig.deform(&pose).expect("pose"));
        let worst = a.iter().zip(&b).map(|(p, q)| (*p - *q).length()).fold(0.0, f64::max);
        // f32 rest positions (~4e-9 m at 10 cm) and quantised coordinates (1/131070 of
        // each array's range times a ≤ 2 cm displacement): far below the 1 µm a pose
        // must reproduce.
        assert!(worst < 1e-6, "pose {seed}: {worst:e} m");
        if seed == 1 {
            eprintln!("quantised: pose {seed} reproduced within {worst:e} m");
        }
        assert!(b.iter().zip(&rig.rest).any(|(p, q)| (*p - *q).length() > 1e-3), "the pose moves the face");
    }

    // An ordinary glTF reader sees the face.
    let plain = read_gltf(glb, &no_external, MeshSelector::First).expect("plain glTF");
    assert_eq!(plain.welded.mesh.positions.len(), rig.rest.len());
    assert_eq!(plain.render.triangles, face.triangles);

    // Writing what was read gives the same file.
    assert_eq!(write_rig_glb(&face2, &rig2).expect("rewrite"), *glb);

    if let Some(dir) = std::env::var_os("FATPAD_RIG_GLB_OUT") {
        std::fs::write(std::path::Path::new(&dir).join("rig.glb"), glb).expect("write rig.glb");
    }
}

#[test]
fn large_arrays_are_accessors_not_json_lists() {
    let doc = json_of(&fixture().glb);
    let fatpad = &doc["meshes"][0]["extras"]["fatpad"];
    // Every handle on a vertex: schema 3, as before point handles.
    assert_eq!(fatpad["schema"], json!(RIG_SCHEMA_VERTEX_HANDLES));
    assert_eq!(fatpad["units"], json!("metres"));
    // Schema 2: the vertex maps are vertex attributes (editors keep them), not extras.
    assert!(fatpad.get("renderToWelded").is_none() && fatpad.get("baseVertexAccessor").is_none());
    let attributes = &doc["meshes"][0]["primitives"][0]["attributes"];
    for name in ["_FATPAD_WELDED", "_FATPAD_BASE_VERTEX"] {
        let a = &doc["accessors"][attributes[name].as_u64().expect(name) as usize];
        assert_eq!((a["componentType"].clone(), a["type"].clone()), (json!(5126), json!("SCALAR")), "{name}");
    }
    for key in ["face", "data"] {
        assert!(fatpad["fingerprint"][key].as_str().is_some_and(|f| f.starts_with("fnv1a64:")), "{key}");
    }
    for key in ["vertices", "triangles", "fixed"] {
        assert!(fatpad["cages"][0][key].is_u64(), "cages[0].{key}");
    }
    assert!(fatpad["pads"][2]["movable"]["m"].is_u64());
    assert!(fatpad["pads"][0].get("movable").is_none(), "an empty movable border is left out");
    assert!(fatpad["coordinates"][0]["vertices"].is_u64(), "coordinates[0].vertices");
    // Schema 3: weights, φ and ψ quantised, normalized u16 with their range.
    for key in ["weights", "phi", "psi"] {
        let q = &fatpad["coordinates"][0][key];
        assert!(q["offset"].is_f64() && q["scale"].is_f64(), "coordinates[0].{key}: {q}");
        let a = &doc["accessors"][q["accessor"].as_u64().expect("accessor") as usize];
        assert_eq!(
            (a["componentType"].clone(), a["normalized"].clone()),
            (json!(5123), json!(true)),
            "{key}"
        );
    }
    // Vertex lists of a face under 65536 vertices are u16.
    let pad = &doc["accessors"][fatpad["pads"][0]["vertices"].as_u64().expect("index") as usize];
    assert_eq!(pad["componentType"], json!(5123));
    // The only JSON lists: cage faces around a handle (a handful).
    let faces = fatpad["coordinates"][0]["faces"].as_array().expect("faces");
    assert!(!faces.is_empty() && faces.len() < 20);
    // Extras accessors are plain SCALAR/VEC3 u8/u32/f32 over 4-aligned views.
    for v in doc["bufferViews"].as_array().expect("views") {
        assert_eq!(v["byteOffset"].as_u64().expect("offset") % 4, 0);
    }
    let fixed = &doc["accessors"][fatpad["cages"][0]["fixed"].as_u64().expect("index") as usize];
    assert_eq!(fixed["componentType"], json!(5121));
}

#[test]
fn morph_targets_and_embedded_gltf_round_trip() {
    let Fixture { rig, face, .. } = fixture();
    let mut face = face.clone();
    let n = face.positions.len();
    face.targets = vec![
        ("jawOpen".into(), (0..n).map(|r| DVec3::new(0.0, -0.001 * (r % 7) as f64, 0.0)).collect()),
        ("mouthSmile_L".into(), (0..n).map(|r| DVec3::new(0.0005 * (r % 3) as f64, 0.0, 0.0)).collect()),
    ];
    let glb = write_rig_glb(&face, rig).expect("glb");
    let doc = json_of(&glb);
    assert_eq!(doc["meshes"][0]["weights"], json!([0.0, 0.0]));
    assert_eq!(doc["meshes"][0]["extras"]["targetNames"], json!(["jawOpen", "mouthSmile_L"]));
    let target = &doc["accessors"]
        [doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"].as_u64().expect("a") as usize];
    assert!(target["min"].is_array() && target["max"].is_array());
    let (read, _) = read_rig_glb(&glb).expect("reads");
    assert_eq!(read.targets.len(), 2);
    for ((name, d), (name2, d2)) in read.targets.iter().zip(&face.targets) {
        assert_eq!(name, name2);
        assert_eq!(*d, d2.iter().map(|&p| f32_vec(p)).collect::<Vec<_>>());
    }
    if let Some(dir) = std::env::var_os("FATPAD_RIG_GLB_OUT") {
        std::fs::write(std::path::Path::new(&dir).join("rig-targets.glb"), &glb).expect("write");
    }

    let gltf = write_rig_gltf_embedded(&face, rig).expect("gltf");
    let (face3, rig3) = read_rig_glb(gltf.as_bytes()).expect("embedded reads");
    assert_eq!(face3, read);
    assert_eq!(rig3.handles.len(), rig.handles.len());

    // Morph targets on a plain mesh too.
    let mut mesh = common::split_cube();
    mesh.targets = vec![("bulge".into(), mesh.positions.iter().map(|p| *p * 0.1).collect())];
    let cube = write_glb(&mesh).expect("cube");
    assert_eq!(json_of(&cube)["meshes"][0]["extras"]["targetNames"], json!(["bulge"]));
    mesh.extras = Some(json!(3));
    assert!(write_glb(&mesh).is_err(), "targetNames need object extras");
}

#[test]
fn quantised_morph_targets_read_back_within_a_step_and_the_rest_pose_is_exact() {
    let Fixture { rig, face, .. } = fixture();
    let mut face = face.clone();
    let n = face.positions.len();
    let wave = |r: usize| (r as f64 * 0.37).sin();
    face.targets = vec![
        // Sparse (a tenth of the vertices move), offsets up to 8 mm: quantised.
        (
            "jawOpen".into(),
            (0..n)
                .map(|r| if r % 10 == 0 { DVec3::new(0.0, -0.008 * wave(r), 0.001) } else { DVec3::ZERO })
                .collect(),
        ),
        // Dense (every vertex moves): quantised, stored with an 8-byte stride.
        (
            "cheekPuff".into(),
            (0..n).map(|r| DVec3::new(0.003 * wave(r), 0.0005, -0.002 * wave(r + 1))).collect(),
        ),
        // An offset over one unit: stays f32.
        ("far".into(), (0..n).map(|r| DVec3::new(if r == 3 { 1.5 } else { 0.0 }, 0.0, 0.0)).collect()),
    ];
    let plain = write_rig_glb(&face, rig).expect("f32 targets");
    let glb = write_rig_glb_quantised(&face, rig).expect("quantised targets");
    assert!(glb.len() < plain.len(), "{} < {}", glb.len(), plain.len());
    let doc = json_of(&glb);
    assert_eq!(doc["extensionsRequired"], json!(["KHR_mesh_quantization"]));
    assert_eq!(doc["extensionsUsed"], json!(["KHR_mesh_quantization"]));
    let targets = &doc["meshes"][0]["primitives"][0]["targets"];
    let accessor = |t: usize| &doc["accessors"][targets[t]["POSITION"].as_u64().expect("a") as usize];
    for t in 0..2 {
        assert_eq!(accessor(t)["componentType"], json!(5122), "SHORT");
        assert_eq!(accessor(t)["normalized"], json!(true));
    }
    assert!(accessor(0)["sparse"].is_object() && accessor(1)["sparse"].is_null());
    assert_eq!(accessor(2)["componentType"], json!(5126), "FLOAT");

    let (read, read_rig) = read_rig_glb(&glb).expect("reads");
    let (plain_face, plain_rig) = read_rig_glb(&plain).expect("reads");
    assert_eq!(read.positions, plain_face.positions, "the rest pose, bit for bit");
    assert_eq!(read_rig.rest, plain_rig.rest);
    assert_eq!(read.normals, plain_face.normals);
    let step = 1.0 / 65534.0 + 1e-9;
    for ((name, d), (_, d2)) in read.targets.iter().zip(&face.targets) {
        let worst = d.iter().zip(d2).map(|(a, b)| (*a - *b).abs().max_element()).fold(0.0, f64::max);
        assert!(worst <= step, "{name}: {worst}");
        // An offset that is zero stays exactly zero (the sparse accessor's base).
        assert!(d.iter().zip(d2).all(|(a, b)| *b != DVec3::ZERO || *a == DVec3::ZERO), "{name}");
    }
    if let Some(dir) = std::env::var_os("FATPAD_RIG_GLB_OUT") {
        std::fs::write(std::path::Path::new(&dir).join("rig-quantised.glb"), &glb).expect("write");
    }
}

#[test]
fn plain_gltf_and_faces_have_no_rig() {
    let cube = write_glb(&common::split_cube()).expect("cube");
    let err = read_rig_glb(&cube).map(|_| ()).expect_err("no rig");
    assert!(matches!(err, RigFileError::NoRig));
    assert_eq!(err.to_string(), "this glTF has no fatpad rig (mesh.extras.fatpad missing)");
    // What `fatpad face` writes: extras.fatpad without a schema.
    let face = edited(&fixture().glb, |d| {
        d["meshes"][0]["extras"] = json!({"fatpad": {"units": "metres", "baseVertexAccessor": 4}});
        let a = d["meshes"][0]["primitives"][0]["attributes"].as_object_mut().expect("attributes");
        a.remove("_FATPAD_WELDED");
    });
    assert!(matches!(read_rig_glb(&face), Err(RigFileError::NoRig)));
    let newer =
        edited(&fixture().glb, |d| d["meshes"][0]["extras"]["fatpad"]["schema"] = json!(RIG_SCHEMA + 1));
    assert!(matches!(read_rig_glb(&newer), Err(RigFileError::Schema { found: 5, expected: 4 })));
    // Not glTF at all.
    assert!(matches!(read_rig_glb(b"hello"), Err(RigFileError::Import(_))));
}

#[test]
fn broken_references_name_the_field() {
    let glb = &fixture().glb;
    // Reads the fixture with `edit` applied to its `mesh.extras.fatpad`.
    let case = |edit: &dyn Fn(&mut Value)| {
        read_rig_glb(&edited(glb, |d| edit(&mut d["meshes"][0]["extras"]["fatpad"])))
    };
    let (path, reason) = field_error(case(&|f| f["handles"][3]["pad"] = json!(40)));
    assert_eq!((path.as_str(), reason.as_str()), ("handles[3].pad", "40 out of range (4 pads)"));
    let (path, _) = field_error(case(&|f| f["handles"][1]["cage"] = json!(1)));
    assert_eq!(path, "handles[1].cage", "a handle on another cage than its pad");
    let (path, reason) = field_error(case(&|f| f["handles"][0]["twin"] = json!(8)));
    assert_eq!((path.as_str(), reason.as_str()), ("handles[0].twin", "8 out of range (8 handles)"));
    let (path, _) = field_error(case(&|f| f["handles"][2]["cageVertex"] = json!(100_000)));
    assert_eq!(path, "handles[2].cageVertex");
    let (path, _) = field_error(case(&|f| f["handles"][5]["name"] = json!("u.L.a")));
    assert_eq!(path, "handles[5].name", "duplicate handle names");
    let (path, _) = field_error(case(&|f| f["pads"][1]["cage"] = json!(2)));
    assert_eq!(path, "pads[1].cage");
    let (path, _) = field_error(case(&|f| f["coordinates"][4]["faces"][0] = json!(100_000)));
    assert_eq!(path, "coordinates[4].faces[0]");
    let short = case(&|f| f["coordinates"][4]["faces"] = json!([0]));
    assert!(
        matches!(&short, Err(RigFileError::Stale { reason }) if reason.contains("coordinates[4].psi")),
        "ψ no longer has vertices × faces values: {:?}",
        short.map(|_| ())
    );
    // One coordinates entry fewer: the stored arrays are no longer those written.
    let dropped = case(&|f| {
        let last = f["coordinates"].as_array_mut().expect("array").pop();
        assert!(last.is_some());
    });
    assert!(matches!(dropped, Err(RigFileError::Stale { .. })), "{:?}", dropped.map(|_| ()));
    let (path, _) = field_error(case(&|f| f["weldedVertexCount"] = json!(5)));
    assert_eq!(path, "_FATPAD_WELDED[5]");
    let (path, _) = field_error(case(&|f| f["weldedVertexCount"] = json!(1_000_000_000)));
    assert_eq!(path, "weldedVertexCount");
    let (path, reason) = field_error(case(&|f| {
        f.as_object_mut().expect("object").remove("pads");
    }));
    assert_eq!((path.as_str(), reason.as_str()), ("pads", "missing"));
    let (path, _) = field_error(case(&|f| f["units"] = json!("cm")));
    assert_eq!(path, "units");
    // Accessor references that no longer hold what was written (an editor renumbered
    // them): the rig is stale, whatever the array happens to look like.
    let stale = |r: Result<(RiggedFace, Rig), RigFileError>| match r {
        Err(RigFileError::Stale { reason }) => reason,
        other => panic!("expected a stale rig, got {:?}", other.map(|_| ())),
    };
    let reason = stale(case(&|f| f["pads"][2]["vertices"] = f["pads"][0]["vertices"].clone()));
    assert!(reason.contains("renumbered"), "{reason}");
    let reason = stale(case(&|f| f["pads"][0]["vertices"] = json!(99_999)));
    assert!(reason.contains("pads[0].vertices"), "{reason}");
    let reason = stale(case(&|f| f["coordinates"][0]["phi"] = f["coordinates"][0]["vertices"].clone()));
    assert!(reason.contains("coordinates[0].phi") && reason.contains("SCALAR FLOAT"), "{reason}");
    let err = case(&|f| f["cages"][0]["vertices"] = f["cages"][1]["vertices"].clone())
        .map(|_| ())
        .expect_err("stale");
    assert!(err.to_string().starts_with("the rig is stale: re-rig with `fatpad rig`"), "{err}");
    // The vertex map attribute dropped, or the face edited after rigging.
    let reason = stale(read_rig_glb(&edited(glb, |d| {
        d["meshes"][0]["primitives"][0]["attributes"].as_object_mut().expect("a").remove("_FATPAD_WELDED");
    })));
    assert!(reason.contains("_FATPAD_WELDED"), "{reason}");
    let reason = stale(read_rig_glb(&edited(glb, |d| {
        d["meshes"][0]["extras"].as_object_mut().expect("extras").remove("fatpad");
    })));
    assert!(reason.contains("dropped the extras"), "{reason}");
    let reason = stale(read_rig_glb(&edited(glb, |d| {
        let t = d["meshes"][0]["primitives"][0]["indices"].as_u64().expect("indices") as usize;
        let count = d["accessors"][t]["count"].as_u64().expect("count");
        d["accessors"][t]["count"] = json!(count - 3);
    })));
    assert!(reason.contains("vertices or triangles changed"), "{reason}");

    // Without fingerprints (a hand-made file), the same damage names the field.
    let unprinted = |edit: &dyn Fn(&mut Value)| {
        read_rig_glb(&edited(glb, |d| {
            let f = &mut d["meshes"][0]["extras"]["fatpad"];
            f.as_object_mut().expect("object").remove("fingerprint");
            edit(d);
        }))
    };
    let accessor = |r: Result<(RiggedFace, Rig), RigFileError>| match r {
        Err(RigFileError::Accessor { path, accessor, reason }) => (path, accessor, reason),
        Err(RigFileError::Stale { reason }) => (String::from("stale"), 0, reason),
        other => panic!("expected an accessor error, got {:?}", other.map(|_| ())),
    };
    let (_, _, reason) =
        accessor(unprinted(&|d| d["meshes"][0]["extras"]["fatpad"]["pads"][0]["vertices"] = json!(99_999)));
    assert!(reason.contains("99999"), "{reason}");
    let (path, _) = field_error(unprinted(&|d| {
        let last = d["meshes"][0]["extras"]["fatpad"]["coordinates"].as_array_mut().expect("array").pop();
        assert!(last.is_some());
    }));
    assert_eq!(path, "coordinates");
    let (path, reason) = field_error(unprinted(&|d| {
        let f = &mut d["meshes"][0]["extras"]["fatpad"];
        f["pads"][2]["vertices"] = f["pads"][0]["vertices"].clone();
    }));
    assert!(
        path.starts_with("pads[2].movable.vertices") || path.starts_with("coordinates[4].vertices"),
        "{path}: {reason}"
    );
    // A cage that is not closed: its triangles cut short.
    let cut = unprinted(&|d| {
        let i = d["meshes"][0]["extras"]["fatpad"]["cages"][1]["triangles"].as_u64().expect("index") as usize;
        let count = d["accessors"][i]["count"].as_u64().expect("count");
        d["accessors"][i]["count"] = json!(count - 3);
    });
    assert!(matches!(cut, Err(RigFileError::Green { cage, .. }) if cage == "lower"));
}

#[test]
fn the_writer_refuses_what_would_not_read_back() {
    let Fixture { rig, face, .. } = fixture();
    let write = |face: &RiggedFace, rig: &Rig| write_rig_glb(face, rig).map(|_| ());
    let field = |r: Result<(), RigFileError>| match r {
        Err(RigFileError::Field { path, .. }) => path,
        other => panic!("expected a field error, got {other:?}"),
    };
    let mut bad = rig.clone();
    bad.coordinates[0].weights[3] = 1.5;
    assert_eq!(field(write(face, &bad)), "coordinates[0].weights[3]");
    let mut bad = rig.clone();
    bad.coordinates[6].vertices[0] = 0;
    assert_eq!(field(write(face, &bad)), "coordinates[6].vertices[0]");
    let mut bad = rig.clone();
    bad.handles[3].pad = 40;
    assert_eq!(field(write(face, &bad)), "handles[3].pad");
    let mut bad = rig.clone();
    bad.coordinates[2].psi[0] = 1e300;
    assert_eq!(field(write(face, &bad)), "coordinates[2].psi[0]", "overflows f32");
    // Handles that move a neighbourhood of cage vertices (a candidate rig) are not in schema 3.
    let broad = rig.with_reach(&fatpad_core::rig::ReachParams { radius: 0.05 }).expect("reach");
    assert!(field(write(face, &broad)).ends_with(".moved"));
    let mut moved = face.clone();
    moved.positions[7].x += 1e-3;
    assert_eq!(field(write(&moved, rig)), "renderToWelded[7]");
    let mut lost = face.clone();
    lost.render_to_welded[3] = 4;
    assert_eq!(field(write(&lost, rig)), "renderToWelded[3]");
    let mut flipped = face.clone();
    flipped.triangles.swap(0, 1);
    assert_eq!(field(write(&flipped, rig)), "triangles");
    let mut short = face.clone();
    short.base_vertex = Some(vec![0; 3]);
    assert_eq!(field(write(&short, rig)), "_FATPAD_BASE_VERTEX");
    let mut targets = face.clone();
    targets.targets = vec![("t".into(), vec![DVec3::ZERO; 3])];
    assert!(matches!(write(&targets, rig), Err(RigFileError::Export(_))));
}

#[test]
fn from_imported_maps_render_to_welded_vertices() {
    let face = &fixture().face;
    let glb = write_glb(&GlbMesh {
        positions: face.positions.clone(),
        triangles: face.triangles.clone(),
        uvs: face.uvs.clone(),
        ..GlbMesh::default()
    })
    .expect("glb");
    let mesh = read_gltf(&glb, &no_external, MeshSelector::First).expect("reads");
    let imported = RiggedFace::from_imported(&mesh, None);
    assert_eq!(imported.render_to_welded, face.render_to_welded);
    assert_eq!(imported.welded_triangles(), mesh.welded.mesh.triangles);
    assert_eq!(imported.positions.len(), face.positions.len());
}

// ---------------------------------------------------------------------------
// No input makes the reader panic.

/// Reads `bytes` as a rig and, if that works, poses it: both must return, not panic.
fn survives(bytes: &[u8], what: &str) -> bool {
    let r = catch_unwind(AssertUnwindSafe(|| match read_rig_glb(bytes) {
        Ok((_, rig)) => {
            let pose = random_pose(&rig, 7);
            let _ = rig.deform(&pose);
            if !rig.handles.is_empty() {
                let _ = rig.skin_point(&pose, 0);
            }
            true
        }
        Err(_) => false,
    }));
    r.unwrap_or_else(|_| panic!("rig reader panicked on {what}"))
}

#[test]
fn truncated_rig_files_never_panic() {
    let glb = &fixture().glb;
    let json_end = 20 + u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    // Every prefix through the JSON chunk's header and end, then a stride through the rest.
    let prefixes = (0..64).chain(json_end - 64..json_end + 64).chain((0..glb.len()).step_by(997));
    for n in prefixes {
        assert!(!survives(&glb[..n.min(glb.len())], &format!("prefix of {n} bytes")) || n >= glb.len());
    }
}

#[test]
fn byte_flipped_rig_files_never_panic() {
    let glb = &fixture().glb;
    let json_end = 20 + u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    let mut rng = SplitMix64::new(0x0F1A_7BAD);
    let mut ok = 0;
    for round in 0..1500 {
        let mut bytes = glb.clone();
        for _ in 0..1 + rng.below(3) {
            // Half the flips in the JSON, where the references are; half anywhere.
            let at = if rng.below(2) == 0 { rng.below(json_end as u64) } else { rng.below(glb.len() as u64) };
            bytes[at as usize] ^= 1 << rng.below(8);
        }
        ok += usize::from(survives(&bytes, &format!("flip round {round}")));
    }
    // Flips in vertex data or coordinates still read: the deep paths are reached.
    eprintln!("{ok} of 1500 flipped files read");
    assert!((100..1450).contains(&ok), "{ok} of 1500 flipped files read");
}

#[test]
fn edited_rig_numbers_never_panic() {
    let glb = &fixture().glb;
    let doc = json_of(glb);
    let text = doc.to_string();
    let start = text.find("\"fatpad\"").expect("rig");
    let digits: Vec<usize> = (start..text.len()).filter(|&i| text.as_bytes()[i].is_ascii_digit()).collect();
    let mut rng = SplitMix64::new(99);
    let mut ok = 0;
    for round in 0..1500 {
        let mut edited_text = text.clone().into_bytes();
        let at = digits[rng.below(digits.len() as u64) as usize];
        edited_text[at] = b"0123456789"[rng.below(10) as usize];
        if rng.below(4) == 0 {
            edited_text.insert(at, b'9');
        }
        let len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
        let bytes = assemble_glb(&edited_text, Some(&glb[20 + len + 8..])).expect("glb");
        ok += usize::from(survives(&bytes, &format!("digit edit round {round}")));
    }
    eprintln!("{ok} of 1500 edited files read");
    assert!((50..1450).contains(&ok), "{ok} of 1500 edited files read");
    // The asset machinery itself still parses the original.
    assert!(GltfAsset::parse(glb, &no_external).is_ok());
}

/// The fixture as a schema 1 file: the vertex maps as u32 accessors named from the
/// extras (`renderToWelded`, `baseVertexAccessor`), no attributes, no fingerprint.
fn schema_1(glb: &[u8]) -> Vec<u8> {
    let Fixture { face, .. } = fixture();
    let len = u32::from_le_bytes([glb[12], glb[13], glb[14], glb[15]]) as usize;
    let mut doc = json_of(glb);
    let declared = doc["buffers"][0]["byteLength"].as_u64().expect("length") as usize;
    let mut bin = glb[20 + len + 8..20 + len + 8 + declared].to_vec();
    let mut push = |doc: &mut Value, values: &[u32]| {
        bin.resize(bin.len().next_multiple_of(4), 0);
        let view = doc["bufferViews"].as_array().expect("views").len();
        doc["bufferViews"]
            .as_array_mut()
            .expect("views")
            .push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": 4 * values.len()}));
        bin.extend(values.iter().flat_map(|v| v.to_le_bytes()));
        let accessors = doc["accessors"].as_array_mut().expect("accessors");
        accessors.push(
            json!({"bufferView": view, "componentType": 5125, "count": values.len(), "type": "SCALAR"}),
        );
        accessors.len() - 1
    };
    let welded = push(&mut doc, &face.render_to_welded);
    let base = push(&mut doc, face.base_vertex.as_ref().expect("base"));
    let f = &mut doc["meshes"][0]["extras"]["fatpad"];
    f["schema"] = json!(1);
    f["renderToWelded"] = json!(welded);
    f["baseVertexAccessor"] = json!(base);
    f.as_object_mut().expect("object").remove("fingerprint");
    let a = doc["meshes"][0]["primitives"][0]["attributes"].as_object_mut().expect("attributes");
    a.remove("_FATPAD_WELDED");
    a.remove("_FATPAD_BASE_VERTEX");
    doc["buffers"][0]["byteLength"] = json!(bin.len());
    assemble_glb(doc.to_string().as_bytes(), Some(&bin)).expect("glb")
}

#[test]
fn schema_1_files_still_read() {
    let glb = &fixture().glb;
    let old = schema_1(glb);
    let (face1, rig1) = read_rig_glb(&old).expect("a schema 1 rig reads");
    let (face2, rig2) = read_rig_glb(glb).expect("schema 2");
    assert_eq!(face1, face2);
    assert_eq!(rig1.rest, rig2.rest);
    assert_eq!(rig1.coordinates, rig2.coordinates);
    assert_eq!(json_of(&old)["meshes"][0]["extras"]["fatpad"]["schema"], json!(1));
    // Writing it again gives schema 2, the same file as the fixture.
    assert_eq!(write_rig_glb(&face1, &rig1).expect("rewrite"), *glb);
}

#[test]
fn duplicate_names_broken_twins_and_shared_cage_vertices_are_refused() {
    let glb = &fixture().glb;
    let case = |edit: &dyn Fn(&mut Value)| {
        read_rig_glb(&edited(glb, |d| edit(&mut d["meshes"][0]["extras"]["fatpad"])))
    };
    // Two pads of one name.
    let (path, reason) = field_error(case(&|f| {
        let name = f["pads"][0]["name"].clone();
        f["pads"][1]["name"] = name;
    }));
    assert_eq!(path, "pads[1].name");
    assert!(reason.contains("earlier pad"), "{reason}");
    // Two handles of one name.
    let (path, _) = field_error(case(&|f| {
        let name = f["handles"][0]["name"].clone();
        f["handles"][2]["name"] = name;
    }));
    assert_eq!(path, "handles[2].name");
    // A twin that does not name its twin back.
    let rig = &fixture().rig;
    let (a, b) = rig
        .handles
        .iter()
        .enumerate()
        .find_map(|(i, h)| h.twin.filter(|&t| t as usize != i).map(|t| (i, t as usize)))
        .expect("the fixture has a twin pair");
    let other = (0..rig.handles.len()).find(|&k| k != a && k != b).expect("a third handle");
    let (path, reason) = field_error(case(&|f| f["handles"][a]["twin"] = json!(other)));
    assert!(path == format!("handles[{a}].twin") || path == format!("handles[{other}].twin"), "{path}");
    assert!(reason.contains("twin"), "{reason}");
    // Two handles on one cage vertex (same cage).
    let (h0, h1) = (0..rig.handles.len())
        .flat_map(|i| (i + 1..rig.handles.len()).map(move |j| (i, j)))
        .find(|&(i, j)| rig.handles[i].cage == rig.handles[j].cage)
        .expect("two handles on one cage");
    let (path, reason) = field_error(case(&|f| {
        let v = f["handles"][h0]["cageVertex"].clone();
        f["handles"][h1]["cageVertex"] = v;
    }));
    assert_eq!(path, format!("handles[{h1}].cageVertex"));
    assert!(reason.contains("already moves"), "{reason}");
}

#[test]
fn rig_fields_pointing_at_huge_zero_filled_accessors_hit_the_decode_budget() {
    let glb = &fixture().glb;
    // pads[0].vertices → a new accessor of 2^24 zero-filled scalars, no buffer view.
    let bad = edited(glb, |d| {
        let accessors = d["accessors"].as_array_mut().expect("accessors");
        accessors.push(json!({"componentType": 5125, "count": 1u64 << 24, "type": "SCALAR"}));
        let index = accessors.len() - 1;
        d["meshes"][0]["extras"]["fatpad"]["pads"][0]["vertices"] = json!(index);
    });
    match read_rig_glb(&bad) {
        Err(RigFileError::Accessor { path, reason, .. }) => {
            assert_eq!(path, "pads[0].vertices");
            assert!(reason.contains("decode budget"), "{reason}");
        }
        other => panic!("expected the budget to refuse it, got {:?}", other.map(|_| ())),
    }
}

/// The dome with two handles moved off their vertices into a triangle at them.
fn point_handle_rig() -> (TriMesh, Rig) {
    let (mesh, mut pads) = dome();
    for (name, w) in [("u.L.a", [0.5, 0.3, 0.2]), ("l.R.b", [0.2, 0.7, 0.1])] {
        let h = pads.iter_mut().flat_map(|p| p.handles.iter_mut()).find(|h| h.name == name).expect("handle");
        let v = h.point.as_vertex().expect("a vertex");
        let t = *mesh.triangles.iter().find(|t| t[0] == v).expect("a triangle");
        h.point = SkinPoint { corners: t, weights: w };
    }
    let rig = bake(&mesh, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("bakes");
    (mesh, rig)
}

#[test]
fn a_rig_without_the_normal_term_stores_no_psi_and_poses_the_same_after_reading() {
    // HandleField::Vertex, the default bake: every handle's `faces` and `psi` are empty
    // lists, and the rig read back poses bit for bit as its quantised self.
    let (mesh, pads) = dome();
    let rig = bake(&mesh, &pads, &BakeParams::default(), &mut |_, _, _| {}).expect("bakes");
    assert!(rig.coordinates.iter().all(|c| c.faces.is_empty() && c.psi.is_empty()));
    let face = render_face(&mesh);
    let glb = write_rig_glb(&face, &rig).expect("rig glb");
    let doc = json_of(&glb);
    let coords = &doc["meshes"][0]["extras"]["fatpad"]["coordinates"];
    for c in coords.as_array().expect("coordinates") {
        assert_eq!((&c["faces"], &c["psi"]), (&json!([]), &json!([])));
    }
    let (_, back) = read_rig_glb(&glb).expect("reads back");
    let stored = stored_rig(&rig).expect("quantised");
    let name = &rig.handles[0].name;
    let pose = Pose { offsets: [(name.clone(), DVec3::new(0.003, -0.002, 0.004))].into() };
    let (a, b) = (back.deform(&pose).expect("pose"), stored.deform(&pose).expect("pose"));
    let mut moved = 0;
    for v in 0..a.len() {
        let (da, db) = (a[v] - back.rest[v], b[v] - stored.rest[v]);
        assert!((da - db).length() < 1e-9, "vertex {v}: {da} against {db}");
        moved += usize::from(da.length() > 1e-6);
    }
    assert!(moved > 10, "the pose moves the face ({moved} vertices)");
}

#[test]
fn point_handles_round_trip_as_welded_vertices_and_weights_and_survive_renumbering() {
    let (mesh, rig) = point_handle_rig();
    let face = render_face(&mesh);
    let glb = write_rig_glb(&face, &rig).expect("rig glb");
    let doc = json_of(&glb);
    let fatpad = &doc["meshes"][0]["extras"]["fatpad"];
    assert_eq!(fatpad["schema"], json!(RIG_SCHEMA), "point handles are schema 4");
    let h = rig.handle_index("u.L.a").expect("handle");
    let stored = &fatpad["handles"][h];
    assert_eq!(stored["point"]["vertices"], json!(rig.handles[h].point.corners));
    assert_eq!(stored["vertex"], json!(rig.handles[h].point.nearest_vertex()));
    let (face2, rig2) = read_rig_glb(&glb).expect("reads back");
    for (a, b) in rig2.handles.iter().zip(&rig.handles) {
        assert_eq!(a.point, b.point, "{}: the point exactly", a.name);
    }
    assert_eq!(write_rig_glb(&face2, &rig2).expect("rewrite"), glb, "what was read writes the same file");
    // The skin point of a read rig follows a drag like the baked one.
    let target = rig.skin_point(&Pose::default(), h).expect("rest") + DVec3::new(0.0, 0.003, 0.001);
    let (offset, miss) = rig2.solve_handle(&Pose::default(), h, target).expect("solve");
    assert!(miss < 1e-9, "{miss}");
    let pose = Pose { offsets: [(rig.handles[h].name.clone(), offset)].into() };
    assert!((rig2.handles[h].point.at(&rig2.deform(&pose).expect("pose")) - target).length() < 1e-6);

    // Render vertices renumbered (what an editor does): reversed, triangles and the
    // welded map with them. The welded vertices, and so the points, are the same.
    let n = face.positions.len();
    let back = |r: u32| (n as u32 - 1) - r;
    let mut shuffled = face.clone();
    shuffled.positions.reverse();
    if let Some(v) = shuffled.normals.as_mut() {
        v.reverse();
    }
    if let Some(v) = shuffled.uvs.as_mut() {
        v.reverse();
    }
    shuffled.render_to_welded.reverse();
    if let Some(v) = shuffled.base_vertex.as_mut() {
        v.reverse();
    }
    shuffled.triangles = face.triangles.iter().map(|t| t.map(back)).collect();
    let glb3 = write_rig_glb(&shuffled, &rig).expect("renumbered rig glb");
    let (_, rig3) = read_rig_glb(&glb3).expect("reads back");
    for (a, b) in rig3.handles.iter().zip(&rig.handles) {
        assert_eq!(a.point, b.point, "{}", a.name);
    }

    // Hostile points: typed errors naming the field.
    for (what, edit) in [
        ("a corner out of range", json!({"vertices": [0, 1, 999_999], "weights": [0.5, 0.3, 0.2]})),
        (
            "weights not summing to 1",
            json!({"vertices": stored["point"]["vertices"], "weights": [0.5, 0.5, 0.5]}),
        ),
        ("a negative weight", json!({"vertices": stored["point"]["vertices"], "weights": [1.2, -0.1, -0.1]})),
        ("two vertices", json!({"vertices": [0, 1], "weights": [0.5, 0.5]})),
        ("a string", json!("here")),
    ] {
        let bad = edited(&glb, |d| d["meshes"][0]["extras"]["fatpad"]["handles"][h]["point"] = edit);
        let (path, _) = field_error(read_rig_glb(&bad));
        assert!(path.starts_with(&format!("handles[{h}]")), "{what}: {path}");
    }
    // A point in a schema 3 file is refused (a schema 3 reader would take `vertex` alone).
    let old = edited(&glb, |d| d["meshes"][0]["extras"]["fatpad"]["schema"] = json!(3));
    let (path, _) = field_error(read_rig_glb(&old));
    assert!(path.starts_with("handles["), "{path}");
}

#[test]
fn a_jaw_round_trips_and_old_rigs_read_without_one() {
    let Fixture { rig, face, glb } = fixture();
    // A rig file without a jaw (every file before the jaw) reads with none.
    assert!(read_rig_glb(glb).expect("reads").1.jaw.is_none());
    assert!(json_of(glb).pointer("/meshes/0/extras/fatpad/jaw").is_none(), "no jaw written for none");
    let chin = (8 * N + 20) as u32;
    let spec = fatpad_core::rig::JawSpec {
        pivot: DVec3::new(0.0, 0.01, -0.06),
        chin,
        band: fatpad_core::rig::JawSpec::BAND,
        neck_band: 0.01,
    };
    let jawed = rig.with_jaw(&spec).expect("jaw");
    let bytes = write_rig_glb(face, &jawed).expect("glb with a jaw");
    let (_, back) = read_rig_glb(&bytes).expect("reads back");
    let (a, b) = (jawed.jaw.as_ref().expect("jaw"), back.jaw.as_ref().expect("the jaw comes back"));
    assert_eq!((a.pivot, a.axes, a.chin, &a.vertices), (b.pivot, b.axes, b.chin, &b.vertices));
    assert_eq!(b.weights, a.weights.iter().map(|&w| f32_exact(w)).collect::<Vec<_>>(), "weights as f32");
    // The read rig poses the jaw; at rest it is the rest mesh bit for bit.
    let open =
        Pose { offsets: [(fatpad_core::rig::JAW_HANDLE.to_owned(), DVec3::new(0.3, 0.0, 0.0))].into() };
    let moved = back.deform(&open).expect("pose");
    assert!((moved[chin as usize] - back.rest[chin as usize]).length() > 0.01, "the chin opens");
    assert_eq!(back.deform(&Pose::default()).expect("rest"), back.rest);
    // A damaged jaw is a field error, never a panic.
    for (what, edit) in [
        ("pivot", json!([0.0, "x", 0.0])),
        ("axes", json!([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])),
        ("chin", json!(1u64 << 40)),
    ] {
        let broken = edited(&bytes, |doc| doc["meshes"][0]["extras"]["fatpad"]["jaw"][what] = edit);
        let (path, _) = field_error(read_rig_glb(&broken));
        assert!(path.starts_with("jaw"), "{what}: {path}");
    }
    let broken = edited(&bytes, |doc| doc["meshes"][0]["extras"]["fatpad"]["jaw"]["chin"] = json!(N * N));
    let (path, reason) = field_error(read_rig_glb(&broken));
    assert!(path == "jaw" && reason.contains("chin"), "{path}: {reason}");
}

/// The default face's eyes and teeth stay where they are on the face when the face's node is
/// moved: props come in the rig mesh's frame, which is the one the face is drawn in.
#[test]
fn props_are_placed_relative_to_the_face_node() {
    let glb = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../public/rig.glb")).expect("rig.glb");
    let before = fatpad_gltf::read_props(&glb, 0).expect("props");
    assert!(before.len() >= 2, "the default face has eyes");
    let moved = edited(&glb, |d| d["nodes"][0]["translation"] = json!([1.0, 0.0, 0.0]));
    let after = fatpad_gltf::read_props(&moved, 0).expect("props");
    assert_eq!(after.len(), before.len());
    for (a, b) in after.iter().zip(&before) {
        for (p, q) in a.positions.iter().zip(&b.positions) {
            assert!(
                (p[0] - (q[0] - 1.0)).abs() < 1e-5 && p[1] == q[1] && p[2] == q[2],
                "{:?}: {p:?} vs {q:?}",
                a.name
            );
        }
    }
}
