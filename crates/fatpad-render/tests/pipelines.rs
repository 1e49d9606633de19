//! `MeshRenderer` on wgpu's no-op backend: wgpu-core validates everything the renderer creates
//! and records (shaders against vertex layouts, override constants, blend and depth states, MSAA,
//! draw calls against bound buffers) exactly as on a GPU, but nothing is rasterised, so these tests
//! check the GPU-facing API and its error handling, not pixels. The no-op backend is a
//! dev-dependency feature (`Cargo.toml`), so an adapter is always there: without one the tests
//! fail rather than pass having checked nothing (issue 12: a test that skips must not pass).

use std::future::Future;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Waker};

use fatpad_render::{heat_color, pad_palette, MeshRenderer, OrbitCamera, PropUpload, RenderError};

/// Drives a future that wgpu-core resolves without waiting (every future of the no-op backend).
fn block_on<F: Future>(future: F) -> F::Output {
    let mut future = std::pin::pin!(future);
    let mut cx = Context::from_waker(Waker::noop());
    for _ in 0..1000 {
        if let Poll::Ready(out) = future.as_mut().poll(&mut cx) {
            return out;
        }
        std::thread::yield_now();
    }
    panic!("a wgpu future of the no-op backend did not resolve");
}

/// A validating device and its queue, with the validation errors it reported.
struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    errors: Arc<Mutex<Vec<String>>>,
}

/// A validating device of the WebGL2 limits, on the no-op adapter.
fn device() -> Gpu {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::NOOP;
    desc.backend_options.noop = wgpu::NoopBackendOptions::enabled();
    let instance = wgpu::Instance::new(desc);
    let adapter = block_on(instance.request_adapter(&Default::default()))
        .expect("wgpu's no-op adapter (the `noop` feature of the dev-dependency)");
    let (device, queue) = block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("test"),
        required_limits: fatpad_render::required_limits(&adapter.limits()),
        ..Default::default()
    }))
    .expect("the no-op adapter gives a device");
    // Every validation error lands here instead of panicking on another thread of the test.
    let errors = Arc::new(Mutex::new(Vec::new()));
    let sink = errors.clone();
    device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
        sink.lock().expect("error log").push(e.to_string());
    }));
    Gpu { device, queue, errors }
}

/// Points, triangles and edges of a test shape.
type Shape = (Vec<[f32; 3]>, Vec<[u32; 3]>, Vec<[u32; 2]>);

/// A closed box of 8 vertices and 12 CCW triangles, and its 12 edges.
fn cube() -> Shape {
    let p: Vec<[f32; 3]> = (0..8)
        .map(|i| [(i & 1) as f32 - 0.5, ((i >> 1) & 1) as f32 - 0.5, ((i >> 2) & 1) as f32 - 0.5])
        .collect();
    let t = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    let e =
        vec![[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]];
    (p, t, e)
}

fn draw_frame(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    renderer: &MeshRenderer,
    format: wgpu::TextureFormat,
) {
    let target = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("target"),
        size: wgpu::Extent3d { width: 64, height: 48, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
        view_formats: &[],
    });
    let view = target.create_view(&Default::default());
    let mut encoder = device.create_command_encoder(&Default::default());
    renderer.render(&mut encoder, &view);
    queue.submit([encoder.finish()]);
}

#[test]
fn every_overlay_validates_at_both_sample_counts_and_formats() {
    let Gpu { device, queue, errors } = device();
    let (p, t, e) = cube();
    let flat: Vec<f32> = p.iter().flatten().map(|c| c * 1.2).collect();
    for format in [wgpu::TextureFormat::Rgba8Unorm, wgpu::TextureFormat::Bgra8UnormSrgb] {
        for samples in [1, 4] {
            let mut r = MeshRenderer::new(&device, format, samples);
            r.resize(&device, 64, 48);
            let camera =
                OrbitCamera::framing(&fatpad_render::Bounds::from_positions(&p).expect("bounds"), 4.0 / 3.0);
            r.set_camera(&queue, &camera.uniform(4.0 / 3.0));
            // Lines alone, before any mesh.
            r.set_lines(&device, &p, &e).expect("lines");
            draw_frame(&device, &queue, &r, format);
            r.set_mesh(&device, &p, &t).expect("mesh");
            // A static mesh (an eyeball) drawn between the skin and the ghost, its own colours.
            let small: Vec<[f32; 3]> = p.iter().map(|v| v.map(|c| c * 0.3)).collect();
            let palette = pad_palette(8);
            let prop = PropUpload { positions: &small, colors: &palette, triangles: &t };
            r.set_props(&device, &[prop, prop]).expect("props");
            r.set_tint(&queue, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5]).expect("tint");
            draw_frame(&device, &queue, &r, format);
            r.set_colors(&queue, &pad_palette(8)).expect("colours");
            r.set_color_mode(true);
            r.set_ghost(&device, &queue, Some(&flat)).expect("ghost");
            r.update_line_positions(&queue, &p).expect("line update");
            draw_frame(&device, &queue, &r, format);
            // The per-frame paths reuse the buffers.
            r.set_ghost(&device, &queue, Some(&flat)).expect("ghost update");
            let heat: Vec<[f32; 3]> = (0..8).map(|i| heat_color(i as f32 / 7.0)).collect();
            r.set_colors(&queue, &heat).expect("heat");
            r.set_lines_visible(false);
            draw_frame(&device, &queue, &r, format);
            r.set_lines_visible(true);
            r.set_ghost(&device, &queue, None).expect("hide ghost");
            r.set_color_mode(false);
            draw_frame(&device, &queue, &r, format);
        }
    }
    device.poll(wgpu::PollType::wait_indefinitely()).expect("poll");
    let errors = errors.lock().expect("error log");
    assert!(errors.is_empty(), "wgpu validation errors: {errors:#?}");
}

#[test]
fn overlay_inputs_are_validated_and_ghost_follows_the_mesh() {
    let Gpu { device, queue, errors } = device();
    let (p, t, e) = cube();
    let mut r = MeshRenderer::new(&device, wgpu::TextureFormat::Rgba8Unorm, 1);
    let flat: Vec<f32> = p.iter().flatten().copied().collect();

    // Per-vertex calls need a mesh.
    assert_eq!(r.set_colors(&queue, &[[0.0; 3]; 8]), Err(RenderError::NoMesh));
    assert_eq!(r.set_ghost(&device, &queue, Some(&flat)), Err(RenderError::NoMesh));
    assert_eq!(r.set_ghost(&device, &queue, None), Ok(()));

    r.set_mesh(&device, &p, &t).expect("mesh");
    assert_eq!(
        r.set_colors(&queue, &[[0.5; 3]; 7]),
        Err(RenderError::ColorCountMismatch { expected: 8, actual: 7 })
    );
    let mut colors = vec![[0.5f32; 3]; 8];
    colors[5][1] = f32::NAN;
    assert_eq!(r.set_colors(&queue, &colors), Err(RenderError::NonFiniteColor { vertex: 5 }));
    assert_eq!(
        r.set_ghost(&device, &queue, Some(&flat[..21])),
        Err(RenderError::PositionCountMismatch { expected: 24, actual: 21 })
    );
    let mut bad = flat.clone();
    bad[13] = f32::INFINITY;
    assert_eq!(r.set_ghost(&device, &queue, Some(&bad)), Err(RenderError::NonFinitePosition { vertex: 4 }));
    assert!(!r.has_ghost(), "a refused ghost is not shown");
    r.set_ghost(&device, &queue, Some(&flat)).expect("ghost");
    assert!(r.has_ghost());

    // Static meshes: indices, colour count and finiteness checked.
    let grey = [[0.5f32; 3]; 8];
    let prop = |positions, colors, triangles| PropUpload { positions, colors, triangles };
    assert_eq!(
        r.set_props(&device, &[prop(&p, &grey, &[[0, 1, 8]])]),
        Err(RenderError::IndexOutOfRange { index: 8, vertex_count: 8 })
    );
    assert_eq!(
        r.set_props(&device, &[prop(&p, &grey[..7], &t)]),
        Err(RenderError::ColorCountMismatch { expected: 8, actual: 7 })
    );
    assert_eq!(
        r.set_props(&device, &[prop(&[[0.0, f32::NAN, 0.0]], &[[0.5; 3]], &[[0, 0, 0]])]),
        Err(RenderError::NonFinitePosition { vertex: 0 })
    );
    r.set_props(&device, &[prop(&p, &grey, &t)]).expect("props");
    r.set_props(&device, &[]).expect("no props");

    // Lines: indices and finiteness checked, updates keep the count.
    assert_eq!(
        r.set_lines(&device, &p, &[[0, 8]]),
        Err(RenderError::EdgeIndexOutOfRange { index: 8, vertex_count: 8 })
    );
    assert_eq!(
        r.set_lines(&device, &[[0.0, f32::NAN, 0.0]], &[]),
        Err(RenderError::NonFinitePosition { vertex: 0 })
    );
    assert_eq!(
        r.update_line_positions(&queue, &p),
        Err(RenderError::LinePositionCountMismatch { expected: 0, actual: 8 })
    );
    assert_eq!(r.update_line_positions(&queue, &[]), Ok(()));
    r.set_lines(&device, &p, &e).expect("lines");
    assert_eq!(
        r.update_line_positions(&queue, &p[..3]),
        Err(RenderError::LinePositionCountMismatch { expected: 8, actual: 3 })
    );
    r.update_line_positions(&queue, &p).expect("line update");

    // A new mesh drops the ghost (its triangles are gone) but keeps the lines.
    r.set_mesh(&device, &p[..4], &t[..2]).expect("smaller mesh");
    assert!(!r.has_ghost());
    r.update_line_positions(&queue, &p).expect("lines survive a new mesh");
    // Empty lines remove the wireframe.
    r.set_lines(&device, &[], &[]).expect("no lines");
    assert_eq!(r.update_line_positions(&queue, &[]), Ok(()));

    device.poll(wgpu::PollType::wait_indefinitely()).expect("poll");
    let errors = errors.lock().expect("error log");
    assert!(errors.is_empty(), "wgpu validation errors: {errors:#?}");
}
