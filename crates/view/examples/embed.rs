//! Embedding the GPU layer in a plain wgpu program: the program owns the
//! instance, adapter, device, queue, a headless colour and depth target and
//! its own geometry; `view::gpu::Renderer` draws displaced tiles into the
//! program's render pass.
//!
//! One render pass, one depth buffer: two tiles with different bundles (the
//! brick sample and a generated bump field, both built by the mapgen library),
//! different methods (zones with skips, relief) and different model
//! transforms, the brick drawn a second time (another uniform slot of the
//! same renderer: another placement, `pom`), plus an ordinary indexed mesh (a
//! coloured box, its own trivial pipeline) standing in the second tile, partly
//! sunk below its displaced surface. Writes a PNG.
//!
//! `cargo run --release -p safezone-view --example embed -- out.png`
//!
//! The core ([`scene`], [`open_device`], [`render`]) is also the test
//! `tests/view/embed_example.rs`, which compares each tile with the CPU
//! reference (`view::cpu::render_cpu`) of that tile.
//!
//! Placement: a tile's model transform maps its own world space (the quad
//! `x ∈ [0, 1]`, `y ∈ [−H/W, 0]`, heights `z·depth`) into the program's world.
//! The tile is drawn with the camera it sees, `camera.with_model(model)`:
//! `inv_view_proj' = model⁻¹·inv_view_proj` (see `Camera::with_model`), so the
//! CPU reference of the tile is `render_cpu` with that same camera.

use std::path::Path;

use anyhow::Context;
use view::gpu::{MapEncodings, Renderer, Targets};
use view::{
    Camera, CameraSpec, DebugScales, Light, MarchParams, Method, RenderConfig, Skips, Surface,
};

/// Colour target format of the program.
pub const COLOR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Depth format of the program.
pub const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The clear colour (RGBA8).
pub const CLEAR: [u8; 4] = [20, 30, 70, 255];

/// One bundle of the scene (one [`Renderer`]).
pub struct Tile {
    /// The loaded bundle.
    pub surface: Surface,
    /// Its map encodings (from the manifest).
    pub encodings: MapEncodings,
}

/// One draw of a tile (one uniform slot of its renderer).
pub struct Draw {
    /// Index into [`Scene::tiles`].
    pub tile: usize,
    /// Tile world → program world, column-major.
    pub model: [[f32; 4]; 4],
    /// Marching method.
    pub method: Method,
    /// Marcher parameters.
    pub params: MarchParams,
}

/// What the program draws.
pub struct Scene {
    /// The program's camera (its world; width and height are the image size).
    pub camera: Camera,
    /// The bundles.
    pub tiles: Vec<Tile>,
    /// The displaced tiles drawn, in order.
    pub draws: Vec<Draw>,
    /// The box's lower and upper corners (program world, axis-aligned).
    pub box_min: [f32; 3],
    /// Upper corner.
    pub box_max: [f32; 3],
    /// Light and material of the tiles.
    pub light: Light,
}

impl Scene {
    /// The render configuration of draw `k`: the camera the tile sees (the
    /// program's camera with the draw's model transform folded in), its method
    /// and parameters. The same for the GPU draw and the CPU reference.
    pub fn draw_config(&self, k: usize) -> anyhow::Result<RenderConfig> {
        let t = &self.draws[k];
        Ok(RenderConfig {
            camera: self.camera.with_model(&t.model)?,
            method: t.method,
            params: t.params,
            light: self.light,
            debug: None,
        })
    }
}

/// Column-major `translate(t)·rotate_z(deg)·scale(s)`.
pub fn placement(t: [f32; 3], deg: f32, s: f32) -> [[f32; 4]; 4] {
    let (sn, cs) = deg.to_radians().sin_cos();
    [
        [s * cs, s * sn, 0.0, 0.0],
        [-s * sn, s * cs, 0.0, 0.0],
        [0.0, 0.0, s, 0.0],
        [t[0], t[1], t[2], 1.0],
    ]
}

/// A smooth bump field, `w × h` 8-bit grey levels.
fn bumps(w: u32, h: u32) -> Vec<u8> {
    let mut v = Vec::with_capacity((w * h) as usize);
    for j in 0..h {
        for i in 0..w {
            let (x, y) = (i as f64 / w as f64, j as f64 / h as f64);
            let z = 0.5
                + 0.3
                    * (x * 6.0 * std::f64::consts::PI).sin()
                    * (y * 4.0 * std::f64::consts::PI).cos()
                + 0.2 * ((x - 0.5).powi(2) + (y - 0.5).powi(2)).sqrt();
            v.push((z.clamp(0.0, 1.0) * 255.0).round() as u8);
        }
    }
    v
}

fn write_grey_png(path: &Path, w: u32, h: u32, data: &[u8]) -> anyhow::Result<()> {
    let f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Grayscale);
    e.set_depth(png::BitDepth::Eight);
    e.write_header()?.write_image_data(data)?;
    Ok(())
}

fn build(
    input: &Path,
    out: &Path,
    opts: &mapgen::BuildOptions,
) -> anyhow::Result<(Surface, MapEncodings)> {
    let mut opts = opts.clone();
    opts.validate()?;
    mapgen::build(input, out, &opts, &|_| {})
        .with_context(|| format!("building {}", out.display()))?;
    let m = mapgen::read_manifest(out)?;
    Ok((
        view::load_surface(out, None)?,
        MapEncodings::from_manifest(&m),
    ))
}

/// The scene at `width × height`, its bundles built by mapgen under `dir`:
/// tile 0 the brick sample (all maps, wrap), drawn with `zones` (2 skips each
/// way) and again, behind it, rotated and half size, with `pom`; tile 1 a
/// generated 96×64 bump field (normal map only, clamp) with `relief`, rotated
/// 20°, scaled 0.9; the box stands in tile 1.
pub fn scene(dir: &Path, width: u32, height: u32) -> anyhow::Result<Scene> {
    let brick = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/brick.png"
    ));
    let (s0, e0) = build(
        brick,
        &dir.join("brick.bundle"),
        &mapgen::BuildOptions::default(),
    )?;
    let bumps_png = dir.join("bumps.png");
    write_grey_png(&bumps_png, 96, 64, &bumps(96, 64))?;
    let mut opts = mapgen::BuildOptions::default();
    opts.maps = vec![mapgen::manifest::MapKind::HeightNormal];
    opts.border = mapgen::Border::Clamp;
    opts.depth = 0.12;
    let (s1, e1) = build(&bumps_png, &dir.join("bumps.bundle"), &opts)?;
    let camera = Camera::new(
        &CameraSpec::LookAt {
            eye: [0.0, -2.0, 1.3],
            target: [0.0, -0.35, 0.0],
            fov_deg: 45.0,
        },
        1,
        1,
        0.1,
        width,
        height,
    )?;
    Ok(Scene {
        camera,
        tiles: vec![
            Tile {
                surface: s0,
                encodings: e0,
            },
            Tile {
                surface: s1,
                encodings: e1,
            },
        ],
        draws: vec![
            Draw {
                tile: 0,
                model: placement([-1.05, 0.0, 0.0], 0.0, 1.0),
                method: Method::Zones,
                params: MarchParams::new(75.0, 3, Skips::Count(2))?,
            },
            Draw {
                tile: 1,
                model: placement([0.15, 0.05, 0.0], 20.0, 0.9),
                method: Method::Relief,
                params: MarchParams::new(60.0, 4, Skips::Count(0))?,
            },
            Draw {
                tile: 0,
                model: placement([-0.75, 0.75, 0.0], -15.0, 0.5),
                method: Method::Pom,
                params: MarchParams::new(40.0, 0, Skips::Count(0))?,
            },
        ],
        box_min: [0.45, -0.42, 0.0],
        box_max: [0.68, -0.22, 0.16],
        light: Light::default(),
    })
}

/// A device on the default adapter, asking for the features the layer uses
/// when the adapter has them (exact 16-bit textures) and the adapter's limits.
pub fn open_device() -> anyhow::Result<(wgpu::Adapter, wgpu::Device, wgpu::Queue)> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::PRIMARY;
    let instance = wgpu::Instance::new(desc.with_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    }))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("embed"),
        required_features: adapter.features()
            & (wgpu::Features::TEXTURE_FORMAT_16BIT_NORM | wgpu::Features::SHADER_EARLY_DEPTH_TEST),
        required_limits: adapter.limits(),
        experimental_features: wgpu::ExperimentalFeatures::disabled(),
        memory_hints: wgpu::MemoryHints::Performance,
        trace: wgpu::Trace::Off,
    }))?;
    Ok((adapter, device, queue))
}

/// The box mesh: position and colour per vertex, one colour per face.
fn box_mesh(lo: [f32; 3], hi: [f32; 3]) -> (Vec<[f32; 6]>, Vec<u16>) {
    let faces: [([usize; 4], [f32; 3]); 6] = [
        ([0, 2, 3, 1], [0.9, 0.2, 0.2]), // z = lo (bottom)
        ([4, 5, 7, 6], [0.2, 0.9, 0.2]), // z = hi (top)
        ([0, 1, 5, 4], [0.2, 0.3, 0.9]), // y = lo
        ([2, 6, 7, 3], [0.9, 0.9, 0.2]), // y = hi
        ([0, 4, 6, 2], [0.9, 0.2, 0.9]), // x = lo
        ([1, 3, 7, 5], [0.2, 0.9, 0.9]), // x = hi
    ];
    let corner = |i: usize| {
        [
            if i & 1 != 0 { hi[0] } else { lo[0] },
            if i & 2 != 0 { hi[1] } else { lo[1] },
            if i & 4 != 0 { hi[2] } else { lo[2] },
        ]
    };
    let (mut v, mut idx) = (Vec::new(), Vec::new());
    for (quad, c) in faces {
        let base = v.len() as u16;
        for i in quad {
            let p = corner(i);
            v.push([p[0], p[1], p[2], c[0], c[1], c[2]]);
        }
        idx.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    (v, idx)
}

const MESH_WGSL: &str = r#"
@group(0) @binding(0) var<uniform> view_proj: mat4x4<f32>;
struct V { @builtin(position) pos: vec4<f32>, @location(0) colour: vec3<f32> }
@vertex fn vs(@location(0) p: vec3<f32>, @location(1) c: vec3<f32>) -> V {
    return V(view_proj * vec4<f32>(p, 1.0), c);
}
@fragment fn fs(v: V) -> @location(0) vec4<f32> { return vec4<f32>(v.colour, 1.0); }
"#;

/// What [`render`] draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layers {
    /// The displaced tiles.
    pub tiles: bool,
    /// The box.
    pub mesh: bool,
}

/// Renders `scene` on `device` into one `Rgba8Unorm` image (one render pass,
/// one depth buffer) and reads it back: RGBA8, row-major, tightly packed.
pub fn render(
    adapter: &wgpu::Adapter,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    scene: &Scene,
    layers: Layers,
) -> anyhow::Result<Vec<u8>> {
    use wgpu::util::DeviceExt;
    let (w, h) = (scene.camera.width, scene.camera.height);
    let name = adapter.get_info().name;
    // The layer: one renderer per surface, one uniform slot per draw of it.
    let targets = Targets::new(COLOR, Some(DEPTH));
    let mut renderers = Vec::new();
    for t in &scene.tiles {
        renderers.push(Renderer::new(
            device,
            queue,
            targets,
            &name,
            &t.surface,
            &t.encodings,
        )?);
    }
    let mut slots = vec![0usize; scene.tiles.len()];
    let mut recorded = Vec::new();
    for (k, d) in scene.draws.iter().enumerate() {
        let slot = slots[d.tile];
        slots[d.tile] += 1;
        renderers[d.tile].prepare(slot, &scene.draw_config(k)?, &DebugScales::default(), None)?;
        recorded.push((d.tile, slot));
    }
    // The program's own mesh and pipeline.
    let (verts, idx) = box_mesh(scene.box_min, scene.box_max);
    let vbuf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("box vertices"),
        contents: bytemuck::cast_slice(&verts),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let ibuf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("box indices"),
        contents: bytemuck::cast_slice(&idx),
        usage: wgpu::BufferUsages::INDEX,
    });
    let vp = scene.camera.view_proj()?;
    let ubuf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("box view_proj"),
        contents: bytemuck::cast_slice(&vp),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("box"),
        source: wgpu::ShaderSource::Wgsl(MESH_WGSL.into()),
    });
    let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("box"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("box"),
        layout: &bgl,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: ubuf.as_entire_binding(),
        }],
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("box"),
        bind_group_layouts: &[Some(&bgl)],
        immediate_size: 0,
    });
    let mesh = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("box"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: 24,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
            })],
        },
        // No culling: the box is closed and the depth test sorts its faces.
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(COLOR.into())],
        }),
        multiview_mask: None,
        cache: None,
    });
    // Targets.
    let size = wgpu::Extent3d {
        width: w,
        height: h,
        depth_or_array_layers: 1,
    };
    let target = |format, usage, label| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let color = target(
        COLOR,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        "colour",
    );
    let depth = target(DEPTH, wgpu::TextureUsages::RENDER_ATTACHMENT, "depth");
    let (color_view, depth_view) = (
        color.create_view(&Default::default()),
        depth.create_view(&Default::default()),
    );
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let c = |v: u8| v as f64 / 255.0;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("the program's one pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: c(CLEAR[0]),
                        g: c(CLEAR[1]),
                        b: c(CLEAR[2]),
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if layers.mesh {
            pass.set_pipeline(&mesh);
            pass.set_bind_group(0, &bind, &[]);
            pass.set_vertex_buffer(0, vbuf.slice(..));
            pass.set_index_buffer(ibuf.slice(..), wgpu::IndexFormat::Uint16);
            pass.draw_indexed(0..idx.len() as u32, 0, 0..1);
        }
        if layers.tiles {
            for &(tile, slot) in &recorded {
                renderers[tile].draw(&mut pass, slot)?;
            }
        }
    }
    let readback = view::gpu::readback::TextureReadback::new(device, w, h);
    readback.copy(&mut encoder, &color);
    queue.submit([encoder.finish()]);
    Ok(readback.read(device)?)
}

/// Writes RGBA8 pixels as a PNG.
pub fn write_png(path: &Path, w: u32, h: u32, rgba: &[u8]) -> anyhow::Result<()> {
    let f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Rgba);
    e.set_depth(png::BitDepth::Eight);
    e.write_header()?.write_image_data(rgba)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "embed.png".into());
    let dir = tempfile::tempdir()?;
    let scene = scene(dir.path(), 640, 400)?;
    let (adapter, device, queue) = open_device()?;
    let all = Layers {
        tiles: true,
        mesh: true,
    };
    let rgba = render(&adapter, &device, &queue, &scene, all)?;
    write_png(Path::new(&out), 640, 400, &rgba)?;
    println!("wrote {out} ({})", adapter.get_info().name);
    Ok(())
}
