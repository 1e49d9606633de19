// The ghost: a reference expression of the same mesh (same triangles, its own positions and
// smooth normals), drawn as a solid pale-teal "clay" model so it reads as the target and never as
// skin; the editor places it beside the face. Camera, lighting (as the skin's) and output
// encoding: common.wgsl (prepended).

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world_pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    var out: VertexOut;
    out.clip = camera.view_proj * vec4<f32>(in.position, 1.0);
    out.world_pos = in.position;
    out.normal = in.normal;
    return out;
}

// Linear pale green-teal: cool unlike the skin, light and unsaturated unlike the held-pad blue
// and the saturated heat-map hues.
const GHOST: vec3<f32> = vec3<f32>(0.42, 0.78, 0.68);

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return encode(lit(GHOST, in.normal, in.world_pos, front), 1.0);
}
