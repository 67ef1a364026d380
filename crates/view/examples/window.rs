//! A windowed host, as an engine would embed the layer: winit window, an sRGB
//! swapchain, MSAA 4, a reverse-Z depth buffer with an infinite far plane, the
//! camera from the host's own view and projection matrices, and in one render
//! pass a displaced quad (zones), a displaced sphere (the mesh layer) and an
//! ordinary box of the host's own, partly sunk into the quad. Resizing
//! re-creates the multisampled and depth targets; the camera orbits a little
//! every frame.
//!
//! `cargo run --release -p safezone-view --example window [-- --frames N --screenshot FILE --size WxH]`
//!
//! With `--screenshot`, the last frame is resolved into a texture the host
//! can read as well as to the swapchain, and written as PNG (the sRGB bytes
//! the swapchain shows). `tests/view/window_example.rs` runs it under Xvfb
//! and compares the screenshot with the CPU reference of the quad.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{anyhow, Context};
use view::gpu::{ColorOutput, GpuMaps, MapEncodings, ParamsBuffer, Renderer, Targets};
use view::mesh::shapes::Shape;
use view::mesh::walk::WalkScene;
use view::mesh::MeshScene;
use view::{Camera, DebugScales, Light, MarchParams, Method, RenderConfig, Skips, Surface};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::window::{Window, WindowId};

/// Samples per pixel of the host's pass.
pub const SAMPLES: u32 = 4;
/// The host's depth format (reverse Z: cleared to 0, compare `Greater`).
pub const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The clear colour (linear; sRGB-encoded by the swapchain).
pub const CLEAR: wgpu::Color = wgpu::Color {
    r: 0.01,
    g: 0.015,
    b: 0.05,
    a: 1.0,
};
/// The near plane of the infinite reverse-Z projection.
pub const NEAR: f32 = 0.02;
/// Vertical field of view, degrees.
pub const FOV_DEG: f32 = 40.0;

/// What the example does.
#[derive(Debug, Clone)]
pub struct Options {
    /// Frames to draw before exiting (`None`: until the window is closed).
    pub frames: Option<u32>,
    /// Write the last frame here (PNG).
    pub screenshot: Option<PathBuf>,
    /// Initial window size.
    pub size: (u32, u32),
}

/// The host's scene: the quad's placement, the sphere's, the box.
pub struct Scene {
    /// The brick bundle.
    pub surface: Surface,
    /// Its encodings.
    pub encodings: MapEncodings,
    /// The sphere over the same bundle.
    pub sphere: MeshScene,
    /// Quad tile world → host world.
    pub quad_model: [[f32; 4]; 4],
    /// Sphere world → host world.
    pub sphere_model: [[f32; 4]; 4],
    /// The host's box (host world, axis-aligned): lower corner.
    pub box_min: [f32; 3],
    /// Upper corner.
    pub box_max: [f32; 3],
}

/// Column-major `translate(t)·scale(s)`.
fn placement(t: [f32; 3], s: f32) -> [[f32; 4]; 4] {
    [
        [s, 0.0, 0.0, 0.0],
        [0.0, s, 0.0, 0.0],
        [0.0, 0.0, s, 0.0],
        [t[0], t[1], t[2], 1.0],
    ]
}

/// The scene, its bundle built by mapgen from the brick sample under `dir`.
pub fn scene(dir: &Path) -> anyhow::Result<Scene> {
    let brick = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../testdata/brick.png"
    ));
    let out = dir.join("brick.bundle");
    let mut opts = mapgen::BuildOptions::default();
    opts.validate()?;
    mapgen::build(brick, &out, &opts, &|_| {})
        .with_context(|| format!("building {}", out.display()))?;
    let m = mapgen::read_manifest(&out)?;
    let surface = view::load_surface(&out, None)?;
    let sphere = MeshScene::new(Shape::Sphere.mesh(24), surface.depth as f64, 1.0);
    Ok(Scene {
        encodings: MapEncodings::from_manifest(&m),
        surface,
        sphere,
        quad_model: placement([-1.0, 0.5, 0.0], 1.0),
        sphere_model: placement([0.35, 0.5, 0.25], 0.6),
        box_min: [-0.35, -0.2, -0.05],
        box_max: [-0.15, 0.0, 0.12],
    })
}

/// The host's view matrix (right-handed look-at, world → view, column-major).
pub fn look_at(eye: [f32; 3], target: [f32; 3]) -> [[f32; 4]; 4] {
    let sub = |a: [f32; 3], b: [f32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let norm = |a: [f32; 3]| {
        let l = dot(a, a).sqrt();
        [a[0] / l, a[1] / l, a[2] / l]
    };
    let cross = |a: [f32; 3], b: [f32; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let back = norm(sub(eye, target));
    let right = norm(cross([0.0, 0.0, 1.0], back));
    let up = cross(back, right);
    [
        [right[0], up[0], back[0], 0.0],
        [right[1], up[1], back[1], 0.0],
        [right[2], up[2], back[2], 0.0],
        [-dot(right, eye), -dot(up, eye), -dot(back, eye), 1.0],
    ]
}

/// An infinite reverse-Z perspective (wgpu clip space, column-major): depth
/// `near / −z_view`, 1 at the near plane, → 0 at infinity.
pub fn reverse_z_infinite(fov_deg: f32, aspect: f32, near: f32) -> [[f32; 4]; 4] {
    let f = 1.0 / (fov_deg.to_radians() * 0.5).tan();
    [
        [f / aspect, 0.0, 0.0, 0.0],
        [0.0, f, 0.0, 0.0],
        [0.0, 0.0, 0.0, -1.0],
        [0.0, 0.0, near, 0.0],
    ]
}

fn mul4(a: &[[f32; 4]; 4], b: &[[f32; 4]; 4]) -> [[f32; 4]; 4] {
    let mut m = [[0.0f32; 4]; 4];
    for (c, col) in m.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

/// The host's camera at frame `frame`: view and projection matrices.
pub fn host_matrices(frame: u32, w: u32, h: u32) -> ([[f32; 4]; 4], [[f32; 4]; 4]) {
    let phi = (-100.0 + 2.0 * frame as f32).to_radians();
    let eye = [1.9 * phi.cos(), 1.9 * phi.sin(), 1.25];
    let view = look_at(eye, [-0.1, 0.05, 0.0]);
    let proj = reverse_z_infinite(FOV_DEG, w as f32 / h as f32, NEAR);
    (view, proj)
}

/// The draws' configurations at frame `frame` (the same for the GPU draw and
/// a CPU reference): the quad's and the sphere's.
pub fn configs(scene: &Scene, frame: u32, w: u32, h: u32) -> anyhow::Result<[RenderConfig; 2]> {
    let (view, proj) = host_matrices(frame, w, h);
    let camera = Camera::from_matrices(&view, &proj, w, h)?;
    let light = Light::from_dir([0.4, -0.3, 0.85]).ok_or_else(|| anyhow!("zero light"))?;
    let cfg = |model: &[[f32; 4]; 4], method, params| -> anyhow::Result<RenderConfig> {
        Ok(RenderConfig {
            camera: camera.with_model(model)?,
            method,
            params,
            light,
            debug: None,
        })
    };
    Ok([
        cfg(
            &scene.quad_model,
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(2))?,
        )?,
        cfg(
            &scene.sphere_model,
            Method::Zones,
            MarchParams::new(75.0, 3, Skips::Count(2))?,
        )?,
    ])
}

const BOX_WGSL: &str = r#"
@group(0) @binding(0) var<uniform> view_proj: mat4x4<f32>;
struct V { @builtin(position) pos: vec4<f32>, @location(0) colour: vec3<f32> }
@vertex fn vs(@location(0) p: vec3<f32>, @location(1) c: vec3<f32>) -> V {
    return V(view_proj * vec4<f32>(p, 1.0), c);
}
@fragment fn fs(v: V) -> @location(0) vec4<f32> { return vec4<f32>(v.colour, 1.0); }
"#;

/// The box's colour (linear), one for every face.
pub const BOX_COLOUR: [f32; 3] = [0.8, 0.05, 0.05];

fn box_vertices(lo: [f32; 3], hi: [f32; 3]) -> Vec<[f32; 6]> {
    let faces: [[usize; 4]; 6] = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let corner = |i: usize| {
        [
            if i & 1 != 0 { hi[0] } else { lo[0] },
            if i & 2 != 0 { hi[1] } else { lo[1] },
            if i & 4 != 0 { hi[2] } else { lo[2] },
        ]
    };
    let c = BOX_COLOUR;
    let mut v = Vec::new();
    for q in faces {
        for k in [0, 1, 2, 0, 2, 3] {
            let p = corner(q[k]);
            v.push([p[0], p[1], p[2], c[0], c[1], c[2]]);
        }
    }
    v
}

/// The host's own pipeline for its box, in the same pass (same formats,
/// samples, reverse-Z compare).
struct BoxDraw {
    pipeline: wgpu::RenderPipeline,
    vertices: wgpu::Buffer,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

impl BoxDraw {
    fn new(device: &wgpu::Device, format: wgpu::TextureFormat, scene: &Scene) -> BoxDraw {
        use wgpu::util::DeviceExt;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("host box"),
            source: wgpu::ShaderSource::Wgsl(BOX_WGSL.into()),
        });
        let verts = box_vertices(scene.box_min, scene.box_max);
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("host box vertices"),
            contents: bytemuck::cast_slice(&verts),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("host box view_proj"),
            size: 64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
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
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            }],
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("host box"),
            layout: Some(&pl),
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
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(format.into())],
            }),
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Greater),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: SAMPLES,
                ..Default::default()
            },
            multiview_mask: None,
            cache: None,
        });
        BoxDraw {
            pipeline,
            vertices,
            uniforms,
            bind_group,
        }
    }
}

/// The per-size targets: the multisampled colour and the depth buffer.
struct SizedTargets {
    msaa: wgpu::TextureView,
    depth: wgpu::TextureView,
}

fn sized_targets(
    device: &wgpu::Device,
    format: wgpu::TextureFormat,
    w: u32,
    h: u32,
) -> SizedTargets {
    let tex = |format, label| {
        device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: SAMPLES,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&Default::default())
    };
    SizedTargets {
        msaa: tex(format, "host msaa colour"),
        depth: tex(DEPTH, "host depth"),
    }
}

struct Gpu {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    device: wgpu::Device,
    queue: wgpu::Queue,
    quad: Renderer,
    sphere: Renderer,
    host_box: BoxDraw,
    sized: SizedTargets,
}

struct App {
    opts: Options,
    scene: Scene,
    gpu: Option<Gpu>,
    frame: u32,
    error: Option<anyhow::Error>,
}

impl App {
    fn init(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        let (w, h) = self.opts.size;
        let window = Arc::new(
            event_loop.create_window(
                Window::default_attributes()
                    .with_title("safezone: a host's window")
                    .with_inner_size(winit::dpi::PhysicalSize::new(w, h)),
            )?,
        );
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::PRIMARY;
        let instance = wgpu::Instance::new(desc.with_env());
        let surface = instance.create_surface(window.clone())?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: Some(&surface),
            apply_limit_buckets: false,
        }))?;
        let adapter_name = adapter.get_info().name;
        let (device, queue) =
            pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
                label: Some("window example"),
                required_features: adapter.features()
                    & (wgpu::Features::TEXTURE_FORMAT_16BIT_NORM
                        | wgpu::Features::SHADER_EARLY_DEPTH_TEST),
                required_limits: adapter.limits(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            }))?;
        let size = window.inner_size();
        let (w, h) = (size.width.max(1), size.height.max(1));
        let caps = surface.get_capabilities(&adapter);
        // An sRGB swapchain, as most hosts have: the layer writes linear
        // values and the hardware encodes them.
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .ok_or_else(|| anyhow!("the surface offers no sRGB format"))?;
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: w,
            height: h,
            desired_maximum_frame_latency: 2,
            present_mode: wgpu::PresentMode::AutoVsync,
            alpha_mode: wgpu::CompositeAlphaMode::Auto,
            view_formats: vec![],
        };
        surface.configure(&device, &config);
        let targets = Targets::new(format, Some(DEPTH))
            .with_depth_compare(wgpu::CompareFunction::Greater)
            .with_samples(SAMPLES)
            .with_output(ColorOutput::Linear)
            // A window binds its pipelines every frame: parameters in a
            // storage buffer, which lavapipe does not specialize on (its
            // per-bind recompiles are never freed; `ParamsBuffer::Storage`).
            .with_params(ParamsBuffer::Storage);
        let s = &self.scene;
        // The bundle goes to the GPU once; the quad and the sphere share it.
        let maps = GpuMaps::upload(&device, &queue, &adapter_name, &s.surface, &s.encodings)?;
        let quad = Renderer::with_maps(&device, &queue, targets, maps.clone());
        let sphere =
            Renderer::with_mesh(&device, &queue, targets, maps, &WalkScene::new(&s.sphere))?;
        let host_box = BoxDraw::new(&device, format, s);
        let sized = sized_targets(&device, format, w, h);
        self.opts.size = (w, h);
        self.gpu = Some(Gpu {
            window,
            surface,
            config,
            device,
            queue,
            quad,
            sphere,
            host_box,
            sized,
        });
        Ok(())
    }

    fn redraw(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<()> {
        let (w, h) = self.opts.size;
        let [quad_cfg, sphere_cfg] = configs(&self.scene, self.frame, w, h)?;
        let last = self.opts.frames.is_some_and(|n| self.frame + 1 >= n);
        let g = self
            .gpu
            .as_mut()
            .ok_or_else(|| anyhow!("not initialized"))?;
        let frame = match g.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                g.window.request_redraw();
                return Ok(());
            }
            _ => {
                g.surface.configure(&g.device, &g.config);
                g.window.request_redraw();
                return Ok(());
            }
        };
        let scales = DebugScales::default();
        g.quad.prepare(0, &quad_cfg, &scales, None)?;
        g.sphere.prepare(0, &sphere_cfg, &scales, None)?;
        let (view, proj) = host_matrices(self.frame, w, h);
        g.queue.write_buffer(
            &g.host_box.uniforms,
            0,
            bytemuck::cast_slice(&mul4(&proj, &view)),
        );
        // The screenshot: the last frame resolved into a readable texture.
        let shot = (last && self.opts.screenshot.is_some()).then(|| {
            g.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("screenshot"),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: g.config.format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        });
        let shot_view = shot.as_ref().map(|t| t.create_view(&Default::default()));
        let swap_view = frame.texture.create_view(&Default::default());
        let mut encoder = g.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("host pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &g.sized.msaa,
                    depth_slice: None,
                    resolve_target: Some(shot_view.as_ref().unwrap_or(&swap_view)),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(CLEAR),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &g.sized.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Store,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            // The host's own geometry and the two displaced draws, in any order.
            pass.set_pipeline(&g.host_box.pipeline);
            pass.set_bind_group(0, &g.host_box.bind_group, &[]);
            pass.set_vertex_buffer(0, g.host_box.vertices.slice(..));
            pass.draw(0..36, 0..1);
            g.quad.draw(&mut pass, 0)?;
            g.sphere.draw(&mut pass, 0)?;
        }
        let readback = shot.as_ref().map(|t| {
            let rb = view::gpu::readback::TextureReadback::new(&g.device, w, h);
            rb.copy(&mut encoder, t);
            rb
        });
        g.queue.submit([encoder.finish()]);
        g.queue.present(frame);
        self.frame += 1;
        if let (Some(rb), Some(path)) = (readback, &self.opts.screenshot) {
            let mut rgba = rb.read(&g.device)?;
            if matches!(g.config.format, wgpu::TextureFormat::Bgra8UnormSrgb) {
                for p in rgba.chunks_exact_mut(4) {
                    p.swap(0, 2);
                }
            }
            write_png(path, w, h, &rgba)?;
        }
        if last {
            event_loop.exit();
        } else {
            g.window.request_redraw();
        }
        Ok(())
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gpu.is_none() {
            if let Err(e) = self.init(event_loop) {
                self.error = Some(e);
                event_loop.exit();
                return;
            }
            if let Some(g) = &self.gpu {
                g.window.request_redraw();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) if size.width > 0 && size.height > 0 => {
                if let Some(g) = self.gpu.as_mut() {
                    g.config.width = size.width;
                    g.config.height = size.height;
                    g.surface.configure(&g.device, &g.config);
                    g.sized = sized_targets(&g.device, g.config.format, size.width, size.height);
                    self.opts.size = (size.width, size.height);
                    g.window.request_redraw();
                }
            }
            WindowEvent::RedrawRequested if self.gpu.is_some() => {
                if let Err(e) = self.redraw(event_loop) {
                    self.error = Some(e);
                    event_loop.exit();
                }
            }
            _ => {}
        }
    }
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

/// Runs the window until it is closed or `opts.frames` are drawn. Any
/// thread (the test runs it off the main thread).
pub fn run(scene: Scene, opts: Options) -> anyhow::Result<()> {
    let mut builder = EventLoop::builder();
    #[cfg(all(unix, not(target_os = "macos")))]
    {
        use winit::platform::wayland::EventLoopBuilderExtWayland;
        use winit::platform::x11::EventLoopBuilderExtX11;
        EventLoopBuilderExtX11::with_any_thread(&mut builder, true);
        EventLoopBuilderExtWayland::with_any_thread(&mut builder, true);
    }
    let event_loop = builder.build()?;
    let mut app = App {
        opts,
        scene,
        gpu: None,
        frame: 0,
        error: None,
    };
    event_loop.run_app(&mut app)?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

fn parse_args() -> anyhow::Result<Options> {
    let mut opts = Options {
        frames: None,
        screenshot: None,
        size: (960, 600),
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or_else(|| anyhow!("{a} needs a value"));
        match a.as_str() {
            "--frames" => opts.frames = Some(value()?.parse()?),
            "--screenshot" => opts.screenshot = Some(value()?.into()),
            "--size" => {
                let v = value()?;
                let (w, h) = v
                    .split_once('x')
                    .ok_or_else(|| anyhow!("--size {v}: expected WxH"))?;
                opts.size = (w.parse()?, h.parse()?);
            }
            _ => return Err(anyhow!("unknown argument {a}")),
        }
    }
    if opts.screenshot.is_some() && opts.frames.is_none() {
        opts.frames = Some(3);
    }
    Ok(opts)
}

fn main() -> anyhow::Result<()> {
    let opts = parse_args()?;
    let dir = tempfile::tempdir()?;
    run(scene(dir.path())?, opts)
}
