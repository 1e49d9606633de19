//! A plain, unrigged head of another topology, for tests (the page's rig test,
//! tests/browser/rig-page.test.mjs): the default face's welded surface remeshed to about
//! N vertices (`fatpad_core::remesh`, isotropic: subdivided, collapsed, put back on the
//! surface; for N over twice the face's vertices the face is subdivided first), optionally
//! scaled into centimetres (`--cm`) and also turned Z-up (`--cm-z-up`),
//! written as a .glb with normals and nothing else (no rig, no vertex map, no morph targets).
//!
//! `--with-props`: a head as exporters write one, with more than its face. The face's data is
//! in centimetres and Z-up (as `--cm-z-up`) on a node named `face` whose transform brings it
//! into metres and Y-up at another place (scale 0.01, −90° about X, translated by
//! [`PROPS_OFFSET`]: the pattern of an FBX-born glTF), and the default face's other meshes
//! (eyeballs, teeth, tongue, mouth: `fatpad_gltf::read_props`) are meshes of their own on
//! nodes at the scene's root, their data in that world frame, with their colours. So
//! they sit in the face only when a viewer places them through both nodes' transforms.
//!
//! `cargo run --profile test -p fatpad-cli --example remesh -- FACE.glb N OUT.glb [--cm | --cm-z-up | --with-props]`

use fatpad_core::{DVec3, TriMesh};
use serde_json::{json, Value};

/// Where `--with-props` puts the head in the scene, metres.
const PROPS_OFFSET: [f64; 3] = [0.1, 0.2, -0.3];

/// The face in centimetres, Z-up: (x, y, z) m, Y-up → (x, −z, y) cm.
fn cm_z_up(p: DVec3) -> DVec3 {
    DVec3::new(p.x, -p.z, p.y) * 100.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, n, output, rest @ ..] = args.as_slice() else {
        return Err("usage: remesh FACE.glb N OUT.glb [--cm | --cm-z-up | --with-props]".into());
    };
    let n: usize = n.parse()?;
    let face = fatpad_gltf::load_mesh(std::path::Path::new(input))?;
    // The remesher evens out and coarsens; a head much denser than the face is subdivided
    // first (×4 vertices a step) until it has N vertices or more.
    let mut surface = face.welded.mesh.clone();
    if n > 2 * surface.positions.len() {
        while surface.positions.len() < n {
            surface = fatpad_core::remesh::subdivide(&surface);
        }
    }
    let m = fatpad_core::remesh::remesh(&surface, n)?;
    let flag = |f: &str| rest.iter().any(|a| a == f);
    let moved = if flag("--cm-z-up") || flag("--with-props") {
        m.positions.iter().map(|&p| cm_z_up(p)).collect()
    } else if flag("--cm") {
        m.positions.iter().map(|&p| p * 100.0).collect()
    } else {
        m.positions.clone()
    };
    let m = TriMesh::new(moved, m.triangles);
    let bytes = if flag("--with-props") {
        // The default face's mesh is its file's first (`fatpad face`); the rest are its props.
        let props = fatpad_gltf::read_props(&std::fs::read(input)?, 0)?;
        let bytes = with_props(&m, &props)?;
        println!("{output}: the face and {} other meshes", props.len());
        bytes
    } else {
        fatpad_gltf::write_glb(&fatpad_gltf::GlbMesh::with_normals(&m))?
    };
    std::fs::write(output, bytes)?;
    println!("{output}: {} vertices, {} triangles", m.positions.len(), m.triangles.len());
    Ok(())
}

/// A glTF being written: its binary buffer, views and accessors.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    fn accessor(
        &mut self,
        data: Vec<u8>,
        component: u32,
        count: usize,
        ty: &str,
        bounds: Option<Value>,
    ) -> usize {
        self.views.push(json!({"buffer": 0, "byteOffset": self.bytes.len(), "byteLength": data.len()}));
        self.bytes.extend_from_slice(&data);
        let mut a = json!({"bufferView": self.views.len() - 1, "componentType": component, "count": count, "type": ty});
        if let Some(b) = bounds {
            a["min"] = b[0].clone();
            a["max"] = b[1].clone();
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// Positions (with their bounds), optional normals or colours (`COLOR_0`), u32 indices: a
    /// primitive's attributes.
    fn primitive(
        &mut self,
        points: &[[f32; 3]],
        more: &[(&str, &[[f32; 3]])],
        triangles: &[[u32; 3]],
        material: usize,
    ) -> Value {
        let floats = |v: &[[f32; 3]]| v.iter().flatten().flat_map(|c| c.to_le_bytes()).collect::<Vec<u8>>();
        let lo: Vec<f32> =
            (0..3).map(|k| points.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min)).collect();
        let hi: Vec<f32> =
            (0..3).map(|k| points.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max)).collect();
        let position = self.accessor(floats(points), 5126, points.len(), "VEC3", Some(json!([lo, hi])));
        let mut attributes = json!({"POSITION": position});
        for (name, values) in more {
            attributes[*name] = json!(self.accessor(floats(values), 5126, values.len(), "VEC3", None));
        }
        let indices: Vec<u8> = triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
        let indices = self.accessor(indices, 5125, 3 * triangles.len(), "SCALAR", None);
        json!({"attributes": attributes, "indices": indices, "material": material})
    }
}

/// The `--with-props` file: mesh 0 the face on its transformed node, then one mesh, node and
/// material per prop, in the scene's (world) frame.
fn with_props(
    face: &TriMesh,
    props: &[fatpad_gltf::PropMesh],
) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let f32s = |v: &[DVec3]| v.iter().map(|p| p.as_vec3().to_array()).collect::<Vec<[f32; 3]>>();
    let mut bin = Bin::default();
    let face_prim = bin.primitive(
        &f32s(&face.positions),
        &[("NORMAL", &f32s(&face.vertex_normals()))],
        &face.triangles,
        0,
    );
    let mut meshes = vec![json!({"name": "face", "primitives": [face_prim]})];
    let half = std::f64::consts::FRAC_1_SQRT_2;
    let mut nodes = vec![json!({
        "name": "face", "mesh": 0,
        "translation": PROPS_OFFSET, "rotation": [-half, 0.0, 0.0, half], "scale": [0.01, 0.01, 0.01],
    })];
    let mut materials = vec![
        json!({"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.5, 1.0], "metallicFactor": 0.0}}),
    ];
    let offset = DVec3::from_array(PROPS_OFFSET).as_vec3();
    for (i, p) in props.iter().enumerate() {
        let name = p.name.clone().unwrap_or_else(|| format!("prop{i}"));
        let points: Vec<[f32; 3]> =
            p.positions.iter().map(|&q| (glam::Vec3::from_array(q) + offset).to_array()).collect();
        // Its colours per vertex (an eyeball's iris and pupil), the material white.
        materials.push(json!({"name": name, "pbrMetallicRoughness": {"metallicFactor": 0.0}}));
        let prim = bin.primitive(&points, &[("COLOR_0", &p.colors)], &p.triangles, materials.len() - 1);
        meshes.push(json!({"name": name, "primitives": [prim]}));
        nodes.push(json!({"name": name, "mesh": meshes.len() - 1}));
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": "fatpad crates/fatpad-cli/examples/remesh.rs --with-props"},
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "buffers": [{"byteLength": bin.bytes.len()}],
        "bufferViews": bin.views,
        "accessors": bin.accessors,
    });
    Ok(fatpad_gltf::assemble_glb(doc.to_string().as_bytes(), Some(&bin.bytes))?)
}
