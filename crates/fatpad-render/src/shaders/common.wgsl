// Shared by every shader of the crate: prepended to each (`concat!` in lib.rs), as WGSL has no
// include. The camera uniform (world space, +Y up; `key_dir` / `fill_dir` point towards the
// lights) and the output encoding: lighting is linear; when the colour target is an sRGB format
// the hardware encodes on write, otherwise (the WebGPU canvas has no sRGB format) the pipeline
// sets ENCODE_SRGB and `encode` applies the transfer function. sRGB *views* of the canvas are
// not used: with MSAA, resolving into one skipped the encoding on SwiftShader/Dawn.
override ENCODE_SRGB: bool = false;

struct Camera {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    key_dir: vec4<f32>,
    fill_dir: vec4<f32>,
};

@group(0) @binding(0) var<uniform> camera: Camera;

// The sRGB transfer function (IEC 61966-2-1), per channel.
fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    let curve = 1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(curve, x * 12.92, x <= vec3<f32>(0.0031308));
}

// A linear colour as the target wants it (alpha straight, not premultiplied).
fn encode(color: vec3<f32>, alpha: f32) -> vec4<f32> {
    if (ENCODE_SRGB) {
        return vec4<f32>(linear_to_srgb(color), alpha);
    }
    return vec4<f32>(color, alpha);
}

// Lighting of the solid surfaces (skin, ghost), linear: Lambert key + fill, hemispheric
// ambient and a slight rim. Faces have holes (eyes, mouth, neck): the back side is lit as if
// it faced the viewer, so looking into a hole shows a dim surface, not black or inverted light.
const KEY: vec3<f32> = vec3<f32>(0.95, 0.92, 0.87);
const FILL: vec3<f32> = vec3<f32>(0.20, 0.23, 0.29);
const SKY: vec3<f32> = vec3<f32>(0.15, 0.16, 0.19);
const GROUND: vec3<f32> = vec3<f32>(0.06, 0.05, 0.045);
const RIM: vec3<f32> = vec3<f32>(0.35, 0.30, 0.28);

fn lit(albedo: vec3<f32>, normal: vec3<f32>, world_pos: vec3<f32>, front: bool) -> vec3<f32> {
    var n = normalize(normal);
    if (!front) {
        n = -n;
    }
    let v = normalize(camera.eye.xyz - world_pos);
    let key = max(dot(n, camera.key_dir.xyz), 0.0);
    let fill = max(dot(n, camera.fill_dir.xyz), 0.0);
    let ambient = mix(GROUND, SKY, n.y * 0.5 + 0.5);
    let rim = pow(1.0 - clamp(dot(n, v), 0.0, 1.0), 3.0);
    return albedo * (KEY * key + FILL * fill + ambient) + RIM * rim * 0.35;
}

