// Lit skin with smooth vertex normals. Camera, lighting and output encoding: common.wgsl
// (prepended).
// The colour mode (pad map, heat map): the albedo is the per-vertex colour instead of the skin
// tone. A second pipeline of the same module sets it, so with it off this is the plain skin.
override COLOR_MODE: bool = false;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) tint: f32,
    // Linear RGB, used only in the colour mode.
    @location(3) color: vec3<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world_pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) tint: f32,
    @location(3) color: vec3<f32>,
};

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = camera.view_proj * vec4<f32>(in.position, 1.0);
    out.world_pos = in.position;
    out.normal = in.normal;
    out.tint = in.tint;
    out.color = in.color;
    return out;
}

// Linear albedo of a light skin tone (sRGB about #e0ac94).
const SKIN: vec3<f32> = vec3<f32>(0.745, 0.415, 0.300);
// Linear albedo of the highlight (a held fat pad), a light blue as in the paper's figures.
const HIGHLIGHT: vec3<f32> = vec3<f32>(0.33, 0.58, 0.92);

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    var base = SKIN;
    if (COLOR_MODE) {
        base = clamp(in.color, vec3<f32>(0.0), vec3<f32>(1.0));
    }
    // The held-pad highlight applies on top of either, so a held pad stays visible on a map.
    let albedo = mix(base, HIGHLIGHT, clamp(in.tint, 0.0, 1.0) * 0.7);
    return encode(lit(albedo, in.normal, in.world_pos, front), 1.0);
}
