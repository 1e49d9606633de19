//! A plain, unrigged head of another topology, for tests (the page's rig test,
//! tests/browser/rig-page.test.mjs): the default face's welded surface remeshed to about
//! N vertices (`fatpad_core::remesh`, isotropic: subdivided, collapsed, put back on the
//! surface; for N over twice the face's vertices the face is subdivided first), optionally scaled into centimetres (`--cm`) and also turned Z-up (`--cm-z-up`),
//! written as a .glb with normals and nothing else (no rig, no vertex map, no morph targets).
//!
//! `cargo run --profile test -p fatpad-cli --example remesh -- FACE.glb N OUT.glb [--cm | --cm-z-up]`

use fatpad_core::{DVec3, TriMesh};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, n, output, rest @ ..] = args.as_slice() else {
        return Err("usage: remesh FACE.glb N OUT.glb [--cm | --cm-z-up]".into());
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
    let moved = if rest.iter().any(|a| a == "--cm-z-up") {
        m.positions.iter().map(|&p| DVec3::new(p.x, -p.z, p.y) * 100.0).collect()
    } else if rest.iter().any(|a| a == "--cm") {
        m.positions.iter().map(|&p| p * 100.0).collect()
    } else {
        m.positions.clone()
    };
    let m = TriMesh::new(moved, m.triangles);
    let bytes = fatpad_gltf::write_glb(&fatpad_gltf::GlbMesh::with_normals(&m))?;
    std::fs::write(output, bytes)?;
    println!("{output}: {} vertices, {} triangles", m.positions.len(), m.triangles.len());
    Ok(())
}
