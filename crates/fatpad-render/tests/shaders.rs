//! Every WGSL shader of the crate parses and validates with naga, the compiler wgpu itself uses,
//! under the capabilities of the WebGL2 downlevel target, so a shader error fails `cargo test`
//! instead of a browser tab.

use naga::valid::{Capabilities, ValidationFlags, Validator};

#[test]
fn every_wgsl_shader_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/shaders");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .expect("src/shaders exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".wgsl") && name != "common.wgsl")
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = fatpad_render::SHADERS.iter().map(|(name, _)| (*name).to_owned()).collect();
    listed.sort();
    assert_eq!(on_disk, listed, "every .wgsl file must be listed in fatpad_render::SHADERS");

    for (name, source) in fatpad_render::SHADERS {
        let module = naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
        // No optional capabilities: what validates here is within WebGL2's reach.
        Validator::new(ValidationFlags::all(), Capabilities::empty())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
        assert!(!module.entry_points.is_empty(), "{name}: no entry points");
    }
}
