// Lit skin: Lambert key + fill, hemispheric ambient and a slight rim, smooth vertex normals.
// Conventions: world space, +Y up; `camera.key_dir` / `fill_dir` point towards the lights.
// Lighting is computed in linear light. When the colour target is an sRGB format the hardware
// encodes on write; otherwise (the WebGPU canvas has no sRGB format) the pipeline sets
// ENCODE_SRGB and the shader encodes itself. sRGB *views* of the canvas are not used: with MSAA,
// resolving into one skipped the encoding on SwiftShader/Dawn.
override ENCODE_SRGB: bool = false;

struct Camera {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    key_dir: vec4<f32>,
    fill_dir: vec4<f32>,
};

@group(0) @binding(0) var<uniform> camera: Camera;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) tint: f32,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world_pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) tint: f32,
};

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = camera.view_proj * vec4<f32>(in.position, 1.0);
    out.world_pos = in.position;
    out.normal = in.normal;
    out.tint = in.tint;
    return out;
}

// Linear albedo of a light skin tone (sRGB about #e0ac94).
const SKIN: vec3<f32> = vec3<f32>(0.745, 0.415, 0.300);
// Linear albedo of the highlight (a held fat pad), a light blue as in the paper's figures.
const HIGHLIGHT: vec3<f32> = vec3<f32>(0.33, 0.58, 0.92);
const KEY: vec3<f32> = vec3<f32>(0.95, 0.92, 0.87);
const FILL: vec3<f32> = vec3<f32>(0.20, 0.23, 0.29);
const SKY: vec3<f32> = vec3<f32>(0.15, 0.16, 0.19);
const GROUND: vec3<f32> = vec3<f32>(0.06, 0.05, 0.045);
const RIM: vec3<f32> = vec3<f32>(0.35, 0.30, 0.28);

// The sRGB transfer function (IEC 61966-2-1), per channel.
fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    let curve = 1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(curve, x * 12.92, x <= vec3<f32>(0.0031308));
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    // Faces have holes (eyes, mouth, neck): light the back side as if it faced the viewer,
    // so looking into a hole shows dim skin instead of black or inverted lighting.
    var n = normalize(in.normal);
    if (!front) {
        n = -n;
    }
    let v = normalize(camera.eye.xyz - in.world_pos);
    let key = max(dot(n, camera.key_dir.xyz), 0.0);
    let fill = max(dot(n, camera.fill_dir.xyz), 0.0);
    let ambient = mix(GROUND, SKY, n.y * 0.5 + 0.5);
    let rim = pow(1.0 - clamp(dot(n, v), 0.0, 1.0), 3.0);
    let albedo = mix(SKIN, HIGHLIGHT, clamp(in.tint, 0.0, 1.0) * 0.7);
    let color = albedo * (KEY * key + FILL * fill + ambient) + RIM * rim * 0.35;
    if (ENCODE_SRGB) {
        return vec4<f32>(linear_to_srgb(color), 1.0);
    }
    return vec4<f32>(color, 1.0);
}
