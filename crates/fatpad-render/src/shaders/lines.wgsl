// Cage wireframe: unlit line segments of one colour over the mesh. Two pipelines of this module
// draw the same lines: first the parts hidden behind the skin (depth compare Greater, LINE_ALPHA
// about 0.25, blended), then the visible parts (LessEqual, opaque). Neither writes depth, so the
// whole cage reads and the skin's depth decides which part is which. Lines are 1 px wide: wgpu has
// no wide lines. Camera and output
// encoding: common.wgsl (prepended).
override LINE_ALPHA: f32 = 1.0;

@vertex
fn vs_main(@location(0) position: vec3<f32>) -> @builtin(position) vec4<f32> {
    return camera.view_proj * vec4<f32>(position, 1.0);
}

// Linear saturated orange-yellow, unlike skin, the ghost and the held-pad blue.
const LINE: vec3<f32> = vec3<f32>(1.0, 0.55, 0.05);

@fragment
fn fs_main() -> @location(0) vec4<f32> {
    return encode(LINE, LINE_ALPHA);
}
