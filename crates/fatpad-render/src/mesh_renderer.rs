//! The lit mesh pass: one indexed triangle mesh, depth tested, optionally multisampled, with
//! the editor's overlays in the same pass: a ghost (a solid model) of a reference expression and the
//! cage wireframe.
//!
//! **Why this file is long** (~830 lines): the pass's pipelines (skin, colour modes, ghost,
//! wireframe) share one camera bind-group layout, one depth and MSAA target set and one render
//! pass, so they are built and recreated together.

use std::fmt;

use wgpu::util::DeviceExt;

use crate::camera::CameraUniform;
use crate::normals::SmoothNormals;

/// Depth format of the mesh pass: `Depth24Plus` is renderable and multisampleable on both
/// WebGPU and WebGL2.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth24Plus;

/// `@location(0) position` of `mesh.wgsl`, one tightly packed buffer.
const POSITION_ATTRIBUTE: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![0 => Float32x3];
/// `@location(1) normal` of `mesh.wgsl`, a second buffer so positions can be rewritten alone.
const NORMAL_ATTRIBUTE: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![1 => Float32x3];
/// `@location(2) tint` of `mesh.wgsl`: 0 plain skin, 1 the highlight colour (a held pad).
const TINT_ATTRIBUTE: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![2 => Float32];
/// `@location(3) color` of `mesh.wgsl`: linear RGB albedo of the colour mode.
const COLOR_ATTRIBUTE: [wgpu::VertexAttribute; 1] = wgpu::vertex_attr_array![3 => Float32x3];

/// Vertex colour of a new mesh until [`MeshRenderer::set_colors`]: a neutral mid grey, so the
/// colour mode without colours shows the shape and no misleading map.
const DEFAULT_VERTEX_COLOR: [f32; 3] = [0.35, 0.35, 0.35];

/// Opacity of the cage lines behind the skin: enough to follow the cage, faint enough not to be
/// mistaken for the front.
const HIDDEN_LINE_ALPHA: f64 = 0.25;

/// Why a mesh or a position update was refused. The GPU state is unchanged when this is returned.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RenderError {
    /// The mesh has no vertices or no triangles.
    EmptyMesh,
    /// A triangle references vertex `index` but there are only `vertex_count`.
    IndexOutOfRange {
        /// The offending index.
        index: u32,
        /// Number of vertices of the mesh.
        vertex_count: usize,
    },
    /// A position is NaN or infinite.
    NonFinitePosition {
        /// The vertex whose position is not finite.
        vertex: usize,
    },
    /// `set_tint` got a slice whose length is not `vertex_count`.
    TintCountMismatch {
        /// Floats expected.
        expected: usize,
        /// Floats given.
        actual: usize,
    },
    /// `update_positions` got a slice whose length is not `3 × vertex_count`.
    PositionCountMismatch {
        /// Floats expected.
        expected: usize,
        /// Floats given.
        actual: usize,
    },
    /// `set_colors` got a slice whose length is not `vertex_count`.
    ColorCountMismatch {
        /// Colours expected.
        expected: usize,
        /// Colours given.
        actual: usize,
    },
    /// A colour given to `set_colors` is NaN or infinite.
    NonFiniteColor {
        /// The vertex whose colour is not finite.
        vertex: usize,
    },
    /// A line segment references point `index` but `set_lines` got only `vertex_count` points.
    EdgeIndexOutOfRange {
        /// The offending index.
        index: u32,
        /// Number of line points.
        vertex_count: usize,
    },
    /// `update_line_positions` got a different number of points than the last `set_lines`.
    LinePositionCountMismatch {
        /// Points expected.
        expected: usize,
        /// Points given.
        actual: usize,
    },
    /// No mesh was set before a per-vertex call (`update_positions`, `set_tint`, `set_colors`,
    /// `set_ghost`).
    NoMesh,
    /// The mesh is larger than a buffer of this device may be.
    TooLarge {
        /// Bytes needed for the largest buffer.
        bytes: u64,
        /// The device's `max_buffer_size`.
        limit: u64,
    },
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::EmptyMesh => write!(f, "the mesh has no triangles"),
            Self::IndexOutOfRange { index, vertex_count } => {
                write!(f, "a triangle uses vertex {index} but the mesh has {vertex_count} vertices")
            }
            Self::NonFinitePosition { vertex } => write!(f, "vertex {vertex} has a non-finite position"),
            Self::PositionCountMismatch { expected, actual } => {
                write!(f, "expected {expected} position floats, got {actual}")
            }
            Self::TintCountMismatch { expected, actual } => {
                write!(f, "expected {expected} tint values, got {actual}")
            }
            Self::ColorCountMismatch { expected, actual } => {
                write!(f, "expected {expected} vertex colours, got {actual}")
            }
            Self::NonFiniteColor { vertex } => write!(f, "vertex {vertex} has a non-finite colour"),
            Self::EdgeIndexOutOfRange { index, vertex_count } => {
                write!(f, "a line uses point {index} but there are {vertex_count} points")
            }
            Self::LinePositionCountMismatch { expected, actual } => {
                write!(f, "expected {expected} line points, got {actual}")
            }
            Self::NoMesh => write!(f, "no mesh has been set"),
            Self::TooLarge { bytes, limit } => {
                write!(f, "the mesh needs a {bytes}-byte buffer, the device allows {limit}")
            }
        }
    }
}

impl std::error::Error for RenderError {}

/// Vertex and index buffers of the current mesh, with the topology for normal recomputation.
struct GpuMesh {
    buffers: MeshBuffers,
    normal_solver: SmoothNormals,
    /// The normals last uploaded (what [`MeshRenderer::update_moved_positions`] brings up to date).
    normals: Vec<[f32; 3]>,
    /// The ghost shares this mesh's triangles, so it lives and dies with it.
    ghost: Option<GpuGhost>,
}

/// Every position finite.
fn check_finite(positions: &[[f32; 3]]) -> Result<(), RenderError> {
    match positions.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        Some(vertex) => Err(RenderError::NonFinitePosition { vertex }),
        None => Ok(()),
    }
}

/// What an upload of points and indices needs: finite points, every index naming one
/// (else `out_of_range(index, vertex count)`), each buffer within the device's limit.
fn check_upload(
    device: &wgpu::Device,
    positions: &[[f32; 3]],
    indices: &[u32],
    out_of_range: impl Fn(u32, usize) -> RenderError,
) -> Result<(), RenderError> {
    check_finite(positions)?;
    if let Some(&index) = indices.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(out_of_range(index, positions.len()));
    }
    let limit = device.limits().max_buffer_size;
    let bytes = (std::mem::size_of_val(positions) as u64).max(std::mem::size_of_val(indices) as u64);
    if bytes > limit {
        return Err(RenderError::TooLarge { bytes, limit });
    }
    Ok(())
}

/// Untouched vertices between two touched ones below which [`MeshRenderer::update_moved_positions`]
/// writes one span over both rather than two (3 KB of positions: cheaper than another write).
const WRITE_GAP: usize = 256;

/// The index ranges `lo..hi` covering the ascending `indices`, a new one where `gap` or more
/// indices lie between two.
fn runs(indices: &[u32], gap: usize) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for &i in indices {
        let i = i as usize;
        match out.last_mut() {
            Some((_, hi)) if i < *hi + gap => *hi = (i + 1).max(*hi),
            _ => out.push((i, i + 1)),
        }
    }
    out
}

/// Points of a mesh (borrowed from flat floats) and their smooth normals.
type PointsAndNormals<'a> = (&'a [[f32; 3]], Vec<[f32; 3]>);

impl GpuMesh {
    /// `positions` (flat `x, y, z`) as points of this mesh, checked (count, finite), and their
    /// smooth normals.
    fn checked_points<'a>(&self, positions: &'a [f32]) -> Result<PointsAndNormals<'a>, RenderError> {
        let expected = self.normal_solver.vertex_count() * 3;
        if positions.len() != expected {
            return Err(RenderError::PositionCountMismatch { expected, actual: positions.len() });
        }
        if let Some(i) = positions.iter().position(|c| !c.is_finite()) {
            return Err(RenderError::NonFinitePosition { vertex: i / 3 });
        }
        let points: &[[f32; 3]] = bytemuck::cast_slice(positions);
        Ok((points, self.normal_solver.compute(points)))
    }
}

/// The vertex buffers of `mesh.wgsl` (position, normal, tint, colour) and the indices of one
/// mesh: the face's, or a static mesh drawn with it (eyes, teeth, mouth: with the colour
/// pipeline, albedo its vertex colours, never deformed, tinted or mapped).
struct MeshBuffers {
    positions: wgpu::Buffer,
    normals: wgpu::Buffer,
    tint: wgpu::Buffer,
    colors: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

impl MeshBuffers {
    /// Uploads a mesh with no tint.
    fn new(
        device: &wgpu::Device,
        positions: &[[f32; 3]],
        normals: &[[f32; 3]],
        colors: &[[f32; 3]],
        triangles: &[[u32; 3]],
    ) -> Self {
        let buffer = |label, contents: &[u8], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let vertex = wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST;
        Self {
            positions: buffer("positions", bytemuck::cast_slice(positions), vertex),
            normals: buffer("normals", bytemuck::cast_slice(normals), vertex),
            tint: buffer("tint", bytemuck::cast_slice(&vec![0f32; positions.len()]), vertex),
            colors: buffer("colors", bytemuck::cast_slice(colors), vertex),
            indices: buffer("indices", bytemuck::cast_slice(triangles), wgpu::BufferUsages::INDEX),
            index_count: (triangles.len() * 3) as u32,
        }
    }

    /// Draws it with the pipeline set.
    fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        pass.set_vertex_buffer(0, self.positions.slice(..));
        pass.set_vertex_buffer(1, self.normals.slice(..));
        pass.set_vertex_buffer(2, self.tint.slice(..));
        pass.set_vertex_buffer(3, self.colors.slice(..));
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.index_count, 0, 0..1);
    }
}

/// What [`MeshRenderer::set_props`] uploads of one static mesh.
#[derive(Clone, Copy, Debug)]
pub struct PropUpload<'a> {
    /// Vertex positions, in the face's frame.
    pub positions: &'a [[f32; 3]],
    /// Linear RGB albedo per vertex.
    pub colors: &'a [[f32; 3]],
    /// Triangles (either side is drawn and lit).
    pub triangles: &'a [[u32; 3]],
}

/// Vertex buffers of the ghost overlay: other positions and their normals, the mesh's indices.
struct GpuGhost {
    positions: wgpu::Buffer,
    normals: wgpu::Buffer,
}

/// The cage wireframe: its own points and segments, independent of the mesh.
struct GpuLines {
    positions: wgpu::Buffer,
    indices: wgpu::Buffer,
    vertex_count: usize,
    index_count: u32,
}

/// Size-dependent render targets: depth, and the multisampled colour target when MSAA is on.
struct Targets {
    size: (u32, u32),
    depth: wgpu::TextureView,
    msaa: Option<wgpu::TextureView>,
}

/// Draws one lit triangle mesh (the face) into a colour target, with optional overlays.
///
/// Create it once per device with the surface's view format; call [`MeshRenderer::resize`]
/// whenever the surface is (re)configured, [`MeshRenderer::set_mesh`] to upload a mesh,
/// [`MeshRenderer::update_positions`] every time the mesh deforms, and
/// [`MeshRenderer::render`] each frame.
///
/// Display options, all off until set: per-vertex colours ([`MeshRenderer::set_colors`],
/// [`MeshRenderer::set_color_mode`]) for the pad and heat maps, a solid ghost of another
/// pose of the same mesh ([`MeshRenderer::set_ghost`]) and a wireframe over everything
/// ([`MeshRenderer::set_lines`]), the cages. A frame draws skin, ghost, then lines.
pub struct MeshRenderer {
    /// Builds the pipelines: the skin's at once, the overlays' when first needed (on WebGL2
    /// each is a program link: building all five at startup made the first frame ~70 ms later
    /// in headless Chromium, `scripts/bench-web`).
    factory: PipelineFactory,
    /// The skin with its skin tone.
    pipeline: wgpu::RenderPipeline,
    /// The skin with the per-vertex colours as albedo (`COLOR_MODE` set).
    color_pipeline: Option<wgpu::RenderPipeline>,
    ghost_pipeline: Option<wgpu::RenderPipeline>,
    /// Lines behind the skin (depth Greater, faint), then in front of it (LessEqual, opaque).
    lines_pipelines: Option<[wgpu::RenderPipeline; 2]>,
    camera_buffer: wgpu::Buffer,
    camera_bind_group: wgpu::BindGroup,
    color_format: wgpu::TextureFormat,
    sample_count: u32,
    clear_color: wgpu::Color,
    color_mode: bool,
    lines_visible: bool,
    mesh: Option<GpuMesh>,
    props: Vec<MeshBuffers>,
    lines: Option<GpuLines>,
    targets: Option<Targets>,
}

impl MeshRenderer {
    /// Builds the pipeline for colour targets of `color_format` with `sample_count` MSAA
    /// samples (1 or 4; see [`crate::pick_sample_count`]). Any 8-bit format works: for a
    /// non-sRGB one the shader applies the sRGB encoding itself.
    pub fn new(device: &wgpu::Device, color_format: wgpu::TextureFormat, sample_count: u32) -> Self {
        let module = |label: &'static str, source: &'static str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            })
        };
        let mesh_shader = module("mesh.wgsl", crate::MESH_WGSL);
        let ghost_shader = module("ghost.wgsl", crate::GHOST_WGSL);
        let lines_shader = module("lines.wgsl", crate::LINES_WGSL);
        let camera_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<CameraUniform>() as u64),
                },
                count: None,
            }],
        });
        let camera_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera"),
            size: std::mem::size_of::<CameraUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let camera_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera"),
            layout: &camera_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: camera_buffer.as_entire_binding() }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mesh"),
            bind_group_layouts: &[Some(&camera_layout)],
            immediate_size: 0,
        });
        let factory = PipelineFactory {
            device: device.clone(),
            layout,
            mesh_shader,
            ghost_shader,
            lines_shader,
            color_format,
            sample_count,
        };
        Self {
            pipeline: factory.build(Kind::Skin),
            factory,
            color_pipeline: None,
            ghost_pipeline: None,
            lines_pipelines: None,
            camera_buffer,
            camera_bind_group,
            color_format,
            sample_count,
            // A dark blue-grey backdrop (linear), distinct from skin and from black.
            clear_color: wgpu::Color { r: 0.018, g: 0.022, b: 0.030, a: 1.0 },
            color_mode: false,
            lines_visible: true,
            mesh: None,
            props: Vec::new(),
            lines: None,
            targets: None,
        }
    }

    /// MSAA samples per pixel this renderer draws with.
    pub fn sample_count(&self) -> u32 {
        self.sample_count
    }

    /// Number of triangles of the current mesh (0 when none).
    pub fn triangle_count(&self) -> u32 {
        self.mesh.as_ref().map_or(0, |m| m.buffers.index_count / 3)
    }

    /// Number of vertices of the current mesh (0 when none).
    pub fn vertex_count(&self) -> usize {
        self.mesh.as_ref().map_or(0, |m| m.normal_solver.vertex_count())
    }

    /// Sets the background colour (linear RGB, like the shader's output).
    pub fn set_clear_color(&mut self, color: wgpu::Color) {
        self.clear_color = color;
    }

    /// Uploads a mesh, replacing the current one. Normals are computed here from the positions
    /// (smooth, welded across seams); the rest positions fix the weld map for later updates.
    /// Tint, vertex colours and the ghost belong to the old mesh and are reset (no tint, grey,
    /// no ghost); the colour mode and the wireframe stay.
    pub fn set_mesh(
        &mut self,
        device: &wgpu::Device,
        positions: &[[f32; 3]],
        triangles: &[[u32; 3]],
    ) -> Result<(), RenderError> {
        if positions.is_empty() || triangles.is_empty() {
            return Err(RenderError::EmptyMesh);
        }
        check_upload(device, positions, triangles.as_flattened(), |index, vertex_count| {
            RenderError::IndexOutOfRange { index, vertex_count }
        })?;
        let normal_solver = SmoothNormals::new(positions, triangles);
        let normals = normal_solver.compute(positions);
        self.mesh = Some(GpuMesh {
            buffers: MeshBuffers::new(
                device,
                positions,
                &normals,
                &vec![DEFAULT_VERTEX_COLOR; positions.len()],
                triangles,
            ),
            normal_solver,
            normals,
            ghost: None,
        });
        Ok(())
    }

    /// Replaces the static meshes drawn with the face (the eyeballs, teeth and mouth of the
    /// default face; empty: none). They keep their own colours in every colour mode and are
    /// never deformed: [`MeshRenderer::set_mesh`] leaves them as they are.
    pub fn set_props(&mut self, device: &wgpu::Device, props: &[PropUpload<'_>]) -> Result<(), RenderError> {
        let mut uploads = Vec::with_capacity(props.len());
        for prop in props {
            check_upload(device, prop.positions, prop.triangles.as_flattened(), |index, vertex_count| {
                RenderError::IndexOutOfRange { index, vertex_count }
            })?;
            if prop.colors.len() != prop.positions.len() {
                return Err(RenderError::ColorCountMismatch {
                    expected: prop.positions.len(),
                    actual: prop.colors.len(),
                });
            }
            if let Some(vertex) = prop.colors.iter().position(|c| !c.iter().all(|v| v.is_finite())) {
                return Err(RenderError::NonFiniteColor { vertex });
            }
            let normals = SmoothNormals::new(prop.positions, prop.triangles).compute(prop.positions);
            uploads.push(MeshBuffers::new(device, prop.positions, &normals, prop.colors, prop.triangles));
        }
        if !uploads.is_empty() && self.color_pipeline.is_none() {
            self.color_pipeline = Some(self.factory.build(Kind::Colors));
        }
        self.props = uploads;
        Ok(())
    }

    /// Replaces the vertex positions of the current mesh (flat `x, y, z` floats, same vertex
    /// order as [`MeshRenderer::set_mesh`]) and recomputes the normals. This is the per-frame
    /// path of deformation: no allocation on the GPU, two buffer writes.
    pub fn update_positions(&mut self, queue: &wgpu::Queue, positions: &[f32]) -> Result<(), RenderError> {
        let mesh = self.mesh.as_mut().ok_or(RenderError::NoMesh)?;
        let (points, normals) = mesh.checked_points(positions)?;
        queue.write_buffer(&mesh.buffers.positions, 0, bytemuck::cast_slice(points));
        queue.write_buffer(&mesh.buffers.normals, 0, bytemuck::cast_slice(&normals));
        mesh.normals = normals;
        Ok(())
    }

    /// [`MeshRenderer::update_positions`] after a local move: `positions` (all of them, as
    /// there) differ from the last ones uploaded at the vertices `moved` only. Checks those,
    /// recomputes the normals of the triangles around them (bit for bit what a whole update
    /// gives: [`SmoothNormals::update`]) and writes the span of the buffers they cover. The
    /// drag's path: work in the moved region, not the mesh.
    pub fn update_moved_positions(
        &mut self,
        queue: &wgpu::Queue,
        positions: &[f32],
        moved: &[u32],
    ) -> Result<(), RenderError> {
        let mesh = self.mesh.as_mut().ok_or(RenderError::NoMesh)?;
        let vertex_count = mesh.normal_solver.vertex_count();
        if positions.len() != vertex_count * 3 {
            return Err(RenderError::PositionCountMismatch {
                expected: vertex_count * 3,
                actual: positions.len(),
            });
        }
        let points: &[[f32; 3]] = bytemuck::cast_slice(positions);
        for &v in moved {
            match points.get(v as usize) {
                None => return Err(RenderError::IndexOutOfRange { index: v, vertex_count }),
                Some(p) if !p.iter().all(|c| c.is_finite()) => {
                    return Err(RenderError::NonFinitePosition { vertex: v as usize })
                }
                Some(_) => {}
            }
        }
        // The moved vertices are among the touched ones (a moved vertex's own normal is redone).
        let touched = mesh.normal_solver.update(points, moved, &mut mesh.normals);
        for (lo, hi) in runs(touched, WRITE_GAP) {
            let offset = (lo * std::mem::size_of::<[f32; 3]>()) as u64;
            queue.write_buffer(&mesh.buffers.positions, offset, bytemuck::cast_slice(&points[lo..hi]));
            queue.write_buffer(&mesh.buffers.normals, offset, bytemuck::cast_slice(&mesh.normals[lo..hi]));
        }
        Ok(())
    }

    /// Sets how much each vertex is tinted with the highlight colour (0 plain skin, 1 fully
    /// tinted; same vertex order as [`MeshRenderer::set_mesh`]). The editor tints a held pad.
    pub fn set_tint(&mut self, queue: &wgpu::Queue, tint: &[f32]) -> Result<(), RenderError> {
        let mesh = self.mesh.as_ref().ok_or(RenderError::NoMesh)?;
        let expected = mesh.normal_solver.vertex_count();
        if tint.len() != expected {
            return Err(RenderError::TintCountMismatch { expected, actual: tint.len() });
        }
        queue.write_buffer(&mesh.buffers.tint, 0, bytemuck::cast_slice(tint));
        Ok(())
    }

    /// Sets the per-vertex colours of the colour mode (linear RGB, one per vertex in the order
    /// of [`MeshRenderer::set_mesh`]; see [`crate::pad_palette`] and [`crate::heat_color`]).
    /// They are kept until the next `set_mesh`, which resets them to a neutral grey; they are
    /// shown only while [`MeshRenderer::set_color_mode`] is on. Components are clamped to
    /// `0..=1` in the shader.
    pub fn set_colors(&mut self, queue: &wgpu::Queue, colors: &[[f32; 3]]) -> Result<(), RenderError> {
        let mesh = self.mesh.as_ref().ok_or(RenderError::NoMesh)?;
        let expected = mesh.normal_solver.vertex_count();
        if colors.len() != expected {
            return Err(RenderError::ColorCountMismatch { expected, actual: colors.len() });
        }
        if let Some(vertex) = colors.iter().position(|c| !c.iter().all(|v| v.is_finite())) {
            return Err(RenderError::NonFiniteColor { vertex });
        }
        queue.write_buffer(&mesh.buffers.colors, 0, bytemuck::cast_slice(colors));
        Ok(())
    }

    /// Switches the colour mode: on, the lit albedo is the vertex colour of
    /// [`MeshRenderer::set_colors`] instead of the skin tone (the held-pad tint of
    /// [`MeshRenderer::set_tint`] still applies on top, so a held pad stays visible on a map);
    /// off, the skin is drawn exactly as without this feature. It persists across meshes.
    pub fn set_color_mode(&mut self, on: bool) {
        if on && self.color_pipeline.is_none() {
            self.color_pipeline = Some(self.factory.build(Kind::Colors));
        }
        self.color_mode = on;
    }

    /// Shows a ghost of the current mesh at other `positions` (flat `x, y, z` floats, same
    /// vertex count and order as [`MeshRenderer::set_mesh`]), drawn as a solid pale-teal model,
    /// depth tested with the skin; `None` hides it. Typically a reference expression, placed by
    /// the caller beside the face.
    ///
    /// Normals come from the mesh's own [`SmoothNormals`] (the ghost is the same mesh, deformed,
    /// so the seam welding holds). The first call allocates two buffers on `device`; later calls
    /// rewrite them through `queue`, so it may be called per frame. A new mesh drops the ghost.
    pub fn set_ghost(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        positions: Option<&[f32]>,
    ) -> Result<(), RenderError> {
        let Some(positions) = positions else {
            if let Some(mesh) = &mut self.mesh {
                mesh.ghost = None;
            }
            return Ok(());
        };
        let mesh = self.mesh.as_mut().ok_or(RenderError::NoMesh)?;
        let (points, normals) = mesh.checked_points(positions)?;
        if self.ghost_pipeline.is_none() {
            self.ghost_pipeline = Some(self.factory.build(Kind::Ghost));
        }
        match &mesh.ghost {
            Some(ghost) => {
                queue.write_buffer(&ghost.positions, 0, bytemuck::cast_slice(points));
                queue.write_buffer(&ghost.normals, 0, bytemuck::cast_slice(&normals));
            }
            None => {
                let buffer = |label, data: &[[f32; 3]]| {
                    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some(label),
                        contents: bytemuck::cast_slice(data),
                        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                    })
                };
                mesh.ghost = Some(GpuGhost {
                    positions: buffer("ghost positions", points),
                    normals: buffer("ghost normals", &normals),
                });
            }
        }
        Ok(())
    }

    /// Whether a ghost is shown (set by [`MeshRenderer::set_ghost`] and not dropped since).
    pub fn has_ghost(&self) -> bool {
        self.mesh.as_ref().is_some_and(|m| m.ghost.is_some())
    }

    /// Uploads a wireframe (the cages): `positions` are its points, `edges` its segments as
    /// pairs of indices into them. Replaces the previous wireframe; empty `positions` and `edges`
    /// remove it. Independent of the mesh: a new mesh keeps the lines, and lines draw without a
    /// mesh. Drawn unlit in saturated orange, 1 px wide, opaque in front of the skin and faint
    /// behind it. Allocates on `device`; move the points with
    /// [`MeshRenderer::update_line_positions`].
    pub fn set_lines(
        &mut self,
        device: &wgpu::Device,
        positions: &[[f32; 3]],
        edges: &[[u32; 2]],
    ) -> Result<(), RenderError> {
        check_upload(device, positions, edges.as_flattened(), |index, vertex_count| {
            RenderError::EdgeIndexOutOfRange { index, vertex_count }
        })?;
        if positions.is_empty() {
            self.lines = None;
            return Ok(());
        }
        if self.lines_pipelines.is_none() {
            self.lines_pipelines =
                Some([Kind::HiddenLines, Kind::VisibleLines].map(|k| self.factory.build(k)));
        }
        // Points without edges are kept (so updates of the same count stay valid) but draw nothing.
        let buffer = |label, contents, usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        self.lines = Some(GpuLines {
            positions: buffer(
                "line positions",
                bytemuck::cast_slice(positions),
                wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            ),
            indices: buffer("line indices", bytemuck::cast_slice(edges), wgpu::BufferUsages::INDEX),
            vertex_count: positions.len(),
            index_count: (edges.len() * 2) as u32,
        });
        Ok(())
    }

    /// Moves the wireframe's points (same count and order as the last
    /// [`MeshRenderer::set_lines`]; 0 when there are none) without reallocating: the per-frame
    /// path when the cages follow the pose.
    pub fn update_line_positions(
        &mut self,
        queue: &wgpu::Queue,
        positions: &[[f32; 3]],
    ) -> Result<(), RenderError> {
        let expected = self.lines.as_ref().map_or(0, |l| l.vertex_count);
        if positions.len() != expected {
            return Err(RenderError::LinePositionCountMismatch { expected, actual: positions.len() });
        }
        check_finite(positions)?;
        if let Some(lines) = &self.lines {
            queue.write_buffer(&lines.positions, 0, bytemuck::cast_slice(positions));
        }
        Ok(())
    }

    /// Shows or hides the wireframe without dropping it (shown by default).
    pub fn set_lines_visible(&mut self, on: bool) {
        self.lines_visible = on;
    }

    /// Writes the camera uniform for the next [`MeshRenderer::render`].
    pub fn set_camera(&self, queue: &wgpu::Queue, camera: &CameraUniform) {
        queue.write_buffer(&self.camera_buffer, 0, bytemuck::bytes_of(camera));
    }

    /// (Re)creates the depth and MSAA targets for a `width × height` colour target. Cheap when
    /// the size is unchanged.
    pub fn resize(&mut self, device: &wgpu::Device, width: u32, height: u32) {
        let size = (width.max(1), height.max(1));
        if self.targets.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let texture = |label, format| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d { width: size.0, height: size.1, depth_or_array_layers: 1 },
                    mip_level_count: 1,
                    sample_count: self.sample_count,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        };
        let depth = texture("depth", DEPTH_FORMAT);
        let msaa = (self.sample_count > 1).then(|| texture("msaa colour", self.color_format));
        self.targets = Some(Targets { size, depth, msaa });
    }

    /// Records the mesh pass into `encoder`, clearing and drawing into `target` (a view of
    /// the colour format given to [`MeshRenderer::new`], sized as given to
    /// [`MeshRenderer::resize`]): the skin, then the ghost, then the wireframe (its hidden part,
    /// then its visible part). Without a mesh it draws only the wireframe, if any.
    pub fn render(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        let Some(targets) = &self.targets else {
            return;
        };
        let (view, resolve_target) = match &targets.msaa {
            Some(msaa) => (msaa, Some(target)),
            None => (target, None),
        };
        // The clear colour is linear; a non-sRGB target stores what it is given, so encode here
        // as the shader does for the mesh.
        let clear = if self.color_format.is_srgb() {
            self.clear_color
        } else {
            let c = self.clear_color;
            wgpu::Color { r: linear_to_srgb(c.r), g: linear_to_srgb(c.g), b: linear_to_srgb(c.b), a: c.a }
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("mesh"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(clear),
                    // The multisampled buffer is resolved; keeping it would only cost bandwidth.
                    store: if resolve_target.is_some() {
                        wgpu::StoreOp::Discard
                    } else {
                        wgpu::StoreOp::Store
                    },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &targets.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.camera_bind_group, &[]);
        if let Some(mesh) = &self.mesh {
            let colored = self.color_pipeline.as_ref().filter(|_| self.color_mode);
            pass.set_pipeline(colored.unwrap_or(&self.pipeline));
            mesh.buffers.draw(&mut pass);
            if let (false, Some(pipeline)) = (self.props.is_empty(), &self.color_pipeline) {
                pass.set_pipeline(pipeline);
                for prop in &self.props {
                    prop.draw(&mut pass);
                }
            }
            if let (Some(ghost), Some(pipeline)) = (&mesh.ghost, &self.ghost_pipeline) {
                // After the skin, whose depth it is tested against; same index buffer.
                pass.set_pipeline(pipeline);
                pass.set_vertex_buffer(0, ghost.positions.slice(..));
                pass.set_vertex_buffer(1, ghost.normals.slice(..));
                pass.set_index_buffer(mesh.buffers.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.buffers.index_count, 0, 0..1);
            }
        }
        let lines = self.lines.as_ref().filter(|l| self.lines_visible && l.index_count > 0);
        if let (Some(lines), Some(pipelines)) = (lines, &self.lines_pipelines) {
            pass.set_vertex_buffer(0, lines.positions.slice(..));
            pass.set_index_buffer(lines.indices.slice(..), wgpu::IndexFormat::Uint32);
            // Hidden part first, then the visible part over it; neither writes depth.
            for pipeline in pipelines {
                pass.set_pipeline(pipeline);
                pass.draw_indexed(0..lines.index_count, 0, 0..1);
            }
        }
    }
}

/// Which pipeline: the skin, the skin in colour mode, the ghost, the hidden and the visible
/// part of the lines.
#[derive(Clone, Copy, Debug)]
enum Kind {
    Skin,
    Colors,
    Ghost,
    HiddenLines,
    VisibleLines,
}

/// What building a pipeline needs, kept so that the overlays' pipelines are built on first use.
struct PipelineFactory {
    device: wgpu::Device,
    layout: wgpu::PipelineLayout,
    mesh_shader: wgpu::ShaderModule,
    ghost_shader: wgpu::ShaderModule,
    lines_shader: wgpu::ShaderModule,
    color_format: wgpu::TextureFormat,
    sample_count: u32,
}

impl PipelineFactory {
    fn build(&self, kind: Kind) -> wgpu::RenderPipeline {
        let vec3_layout = |attributes| wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<[f32; 3]>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes,
        };
        let buffers = [
            Some(vec3_layout(&POSITION_ATTRIBUTE)),
            Some(vec3_layout(&NORMAL_ATTRIBUTE)),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<f32>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &TINT_ATTRIBUTE,
            }),
            Some(vec3_layout(&COLOR_ATTRIBUTE)),
        ];
        let ghost_buffers = [Some(vec3_layout(&POSITION_ATTRIBUTE)), Some(vec3_layout(&NORMAL_ATTRIBUTE))];
        let line_buffers = [Some(vec3_layout(&POSITION_ATTRIBUTE))];
        // Every pass encodes sRGB itself when the target cannot (see mesh.wgsl).
        let encode_srgb = if self.color_format.is_srgb() { 0.0 } else { 1.0 };
        // Everything that differs between the five pipelines; the rest is shared.
        struct Spec<'a> {
            label: &'static str,
            module: &'a wgpu::ShaderModule,
            buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
            primitive: wgpu::PrimitiveState,
            depth_write: bool,
            depth_compare: wgpu::CompareFunction,
            blend: Option<wgpu::BlendState>,
            constants: &'a [(&'a str, f64)],
        }
        let pipeline = |spec: Spec<'_>| {
            self.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(spec.label),
                layout: Some(&self.layout),
                vertex: wgpu::VertexState {
                    module: spec.module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: spec.buffers,
                },
                primitive: spec.primitive,
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(spec.depth_write),
                    depth_compare: Some(spec.depth_compare),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState { count: self.sample_count, ..Default::default() },
                fragment: Some(wgpu::FragmentState {
                    module: spec.module,
                    entry_point: Some("fs_main"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: spec.constants,
                        ..Default::default()
                    },
                    targets: &[Some(wgpu::ColorTargetState {
                        format: self.color_format,
                        blend: spec.blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let skin_constants = [("ENCODE_SRGB", encode_srgb)];
        let color_constants = [("ENCODE_SRGB", encode_srgb), ("COLOR_MODE", 1.0)];
        // Faces are open surfaces (eyes, mouth, neck): both sides are drawn and the shaders
        // light the back side. The skin and the ghost (a solid model beside it) alike.
        let solid = |label, module, buffers, constants| Spec {
            label,
            module,
            buffers,
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: None,
                ..Default::default()
            },
            depth_write: true,
            depth_compare: wgpu::CompareFunction::Less,
            blend: None,
            constants,
        };
        let hidden_line_constants = [("ENCODE_SRGB", encode_srgb), ("LINE_ALPHA", HIDDEN_LINE_ALPHA)];
        let lines = |label, depth_compare, blend, constants| Spec {
            label,
            module: &self.lines_shader,
            buffers: &line_buffers,
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::LineList,
                ..Default::default()
            },
            // Lines never write depth: the skin's depth alone splits them into hidden and visible.
            depth_write: false,
            depth_compare,
            blend,
            constants,
        };
        match kind {
            Kind::Skin => pipeline(solid("mesh", &self.mesh_shader, &buffers, &skin_constants)),
            Kind::Colors => pipeline(solid("mesh colours", &self.mesh_shader, &buffers, &color_constants)),
            Kind::Ghost => pipeline(solid("ghost", &self.ghost_shader, &ghost_buffers, &skin_constants)),
            Kind::HiddenLines => pipeline(lines(
                "hidden lines",
                wgpu::CompareFunction::Greater,
                Some(wgpu::BlendState::ALPHA_BLENDING),
                &hidden_line_constants,
            )),
            Kind::VisibleLines => {
                pipeline(lines("visible lines", wgpu::CompareFunction::LessEqual, None, &skin_constants))
            }
        }
    }
}

/// The sRGB transfer function (IEC 61966-2-1), as `linear_to_srgb` in `mesh.wgsl`.
fn linear_to_srgb(c: f64) -> f64 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.0031308 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

#[cfg(test)]
mod tests;
