//! Interactive viewer (cargo feature `window`): a winit 0.30 window presenting
//! the same frames the headless path renders.
//!
//! Mouse: drag to orbit (angle from the normal and azimuth), wheel to zoom.
//! Keys: `M` method, `+`/`-` sample rate, `R`/`F` refinements up/down, `K`
//! skips (0, 1, 2, until no progress), `V` debug view, `Esc` quit. The title
//! shows the settings and the median frame time of the last 30 frames.
//! `screenshot` + `frames`: render that many frames, save the last one (read
//! back from the presented surface texture), exit.

use std::path::PathBuf;
use std::sync::Arc;

use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use view::gpu::headless::{padded_bytes_per_row, read_buffer, unpad_rows, GpuCamera, MapEncodings};
use view::gpu::pipeline::DEPTH_FORMAT;
use view::gpu::timing::median;
use view::gpu::{DebugView, GpuContext, GpuError, GpuMethod, GpuRenderer, GpuSettings};
use view::march::{MarchParams, Skips, MAX_REFINE};
use view::Surface;

/// Orbit camera state the window edits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    /// Angle from the surface normal, degrees (0 = looking straight down).
    pub theta_deg: f32,
    /// Azimuth, degrees.
    pub phi_deg: f32,
    /// Distance from the look-at point (world units).
    pub distance: f32,
}

/// Builds the GPU camera of an orbit for an image of `width × height`.
pub type CameraFn = dyn Fn(&Orbit, u32, u32) -> GpuCamera;

/// What the window shows and how it ends.
pub struct WindowOptions {
    /// Initial camera.
    pub orbit: Orbit,
    /// Initial settings (`width`/`height` give the window's inner size).
    pub settings: GpuSettings,
    /// Save the last frame here and exit after `frames` frames.
    pub screenshot: Option<PathBuf>,
    /// Frames to render before saving and exiting (with `screenshot`).
    pub frames: Option<usize>,
}

/// Why the window failed.
#[derive(Debug, thiserror::Error)]
pub enum WindowError {
    /// The renderer failed.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// No display, or the event loop or window could not be created.
    #[error("window system: {0}")]
    System(String),
    /// The screenshot could not be written.
    #[error("cannot write screenshot {path}: {reason}")]
    Screenshot {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}

/// Opens the window and runs until it is closed (or the screenshot is saved).
/// `camera` builds the GPU camera of the current orbit for the window size.
pub fn run_window(
    surface: &Surface,
    encodings: &MapEncodings,
    opts: WindowOptions,
    camera: Box<CameraFn>,
) -> Result<(), WindowError> {
    let event_loop = EventLoop::new().map_err(|e| WindowError::System(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut app = App {
        surface: surface.clone(),
        encodings: *encodings,
        opts,
        camera,
        state: None,
        error: None,
        frames_done: 0,
        times: Vec::new(),
        drag: None,
        cursor: (0.0, 0.0),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| WindowError::System(e.to_string()))?;
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

struct State {
    window: Arc<Window>,
    wsurface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    renderer: GpuRenderer,
    depth_view: wgpu::TextureView,
    can_copy: bool,
}

struct App {
    surface: Surface,
    encodings: MapEncodings,
    opts: WindowOptions,
    camera: Box<CameraFn>,
    state: Option<State>,
    error: Option<WindowError>,
    frames_done: usize,
    times: Vec<f64>,
    drag: Option<(f64, f64)>,
    cursor: (f64, f64),
}

fn depth_view(ctx: &GpuContext, w: u32, h: u32) -> wgpu::TextureView {
    ctx.device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("window depth"),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

impl App {
    fn fail(&mut self, event_loop: &ActiveEventLoop, e: WindowError) {
        self.error = Some(e);
        event_loop.exit();
    }

    fn init(&mut self, event_loop: &ActiveEventLoop) -> Result<(), WindowError> {
        let s = &self.opts.settings;
        let attrs = Window::default_attributes()
            .with_title("mapview")
            .with_inner_size(winit::dpi::PhysicalSize::new(s.width, s.height));
        let window = Arc::new(
            event_loop
                .create_window(attrs)
                .map_err(|e| WindowError::System(e.to_string()))?,
        );
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::PRIMARY;
        let instance = wgpu::Instance::new(desc.with_env());
        let wsurface = instance
            .create_surface(window.clone())
            .map_err(|e| WindowError::System(format!("surface: {e}")))?;
        let ctx = GpuContext::new(instance, Some(&wsurface))?;
        let size = window.inner_size();
        let (w, h) = (size.width.max(1), size.height.max(1));
        let caps = wsurface.get_capabilities(&ctx.adapter);
        // A non-sRGB format writes the shader's values as they are, like the
        // headless Rgba8Unorm target (so screenshots match headless renders).
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| {
                WindowError::System("the surface supports no format on this adapter".into())
            })?;
        let can_copy = caps.usages.contains(wgpu::TextureUsages::COPY_SRC);
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        if can_copy {
            usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: w,
            height: h,
            desired_maximum_frame_latency: 2,
            present_mode: wgpu::PresentMode::AutoNoVsync,
            alpha_mode: wgpu::CompositeAlphaMode::Auto,
            view_formats: vec![],
        };
        wsurface.configure(&ctx.device, &config);
        let depth_view = depth_view(&ctx, w, h);
        let renderer = GpuRenderer::with_context(ctx, &self.surface, &self.encodings)?;
        self.opts.settings.width = w;
        self.opts.settings.height = h;
        self.state = Some(State {
            window,
            wsurface,
            config,
            renderer,
            depth_view,
            can_copy,
        });
        Ok(())
    }

    fn title(&self, st: &State) -> String {
        let s = &self.opts.settings;
        let skips = match s.params.skips {
            Skips::Count(n) => n.to_string(),
            Skips::UntilNoProgress => "max".into(),
        };
        let ms = median(&self.times);
        format!(
            "mapview — {} {} spp, refine {}, skips {}, {} — {:.2} ms median ({}, {})",
            s.method.name(),
            s.params.samples,
            s.params.refine,
            skips,
            s.view.name(),
            ms,
            if st.renderer.ctx.has_timestamps() {
                "GPU timestamps"
            } else {
                "wall clock"
            },
            st.renderer.adapter_name()
        )
    }

    fn redraw(&mut self, event_loop: &ActiveEventLoop) -> Result<(), WindowError> {
        let camera = (self.camera)(
            &self.opts.orbit,
            self.opts.settings.width,
            self.opts.settings.height,
        );
        let settings = self.opts.settings;
        let last =
            self.opts.screenshot.is_some() && self.frames_done + 1 >= self.opts.frames.unwrap_or(1);
        let st = self.state.as_mut().expect("initialized");
        let frame = match st.wsurface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                st.window.request_redraw();
                return Ok(());
            }
            _ => {
                st.wsurface.configure(&st.renderer.ctx.device, &st.config);
                st.window.request_redraw();
                return Ok(());
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let mut encoder = st
            .renderer
            .ctx
            .device
            .create_command_encoder(&Default::default());
        let timed = st.renderer.ctx.has_timestamps();
        st.renderer.encode(
            &mut encoder,
            &view,
            st.config.format,
            &st.depth_view,
            &camera,
            &settings,
            None,
            timed,
        )?;
        let (w, h) = (st.config.width, st.config.height);
        let readback = (last && st.can_copy).then(|| {
            let row = padded_bytes_per_row(w * 4);
            let buf = st
                .renderer
                .ctx
                .device
                .create_buffer(&wgpu::BufferDescriptor {
                    label: Some("screenshot"),
                    size: row as u64 * h as u64,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
            encoder.copy_texture_to_buffer(
                frame.texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(h),
                    },
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
            (buf, row)
        });
        let start = std::time::Instant::now();
        st.renderer.ctx.queue.submit([encoder.finish()]);
        st.renderer.ctx.queue.present(frame);
        st.renderer.ctx.wait_idle()?;
        let ms = match st.renderer.last_pass_ms()? {
            Some(ms) => ms,
            None => start.elapsed().as_secs_f64() * 1e3,
        };
        self.times.push(ms);
        if self.times.len() > 30 {
            self.times.remove(0);
        }
        self.frames_done += 1;
        let st = self.state.as_ref().expect("initialized");
        st.window.set_title(&self.title(st));
        if last {
            let path = self.opts.screenshot.clone().expect("screenshot asked for");
            let rgba = match readback {
                Some((buf, row)) => {
                    let bytes = read_buffer(&st.renderer.ctx, &buf)?;
                    let mut px = unpad_rows(&bytes, row as usize, w as usize * 4, h as usize);
                    if matches!(
                        st.config.format,
                        wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
                    ) {
                        for p in px.chunks_exact_mut(4) {
                            p.swap(0, 2);
                        }
                    }
                    px
                }
                None => {
                    // The surface cannot be copied from: render the same frame offscreen.
                    let st = self.state.as_mut().expect("initialized");
                    st.renderer.render(&camera, &settings)?.rgba
                }
            };
            write_png(&path, w, h, &rgba).map_err(|reason| WindowError::Screenshot {
                path: path.clone(),
                reason,
            })?;
            event_loop.exit();
            return Ok(());
        }
        self.state
            .as_ref()
            .expect("initialized")
            .window
            .request_redraw();
        Ok(())
    }

    fn key(&mut self, key: &Key) {
        let s = &mut self.opts.settings;
        match key.as_ref() {
            Key::Character("m") | Key::Character("M") => {
                let i = GpuMethod::ALL
                    .iter()
                    .position(|&m| m == s.method)
                    .unwrap_or(0);
                s.method = GpuMethod::ALL[(i + 1) % GpuMethod::ALL.len()];
            }
            Key::Character("+") | Key::Character("=") => {
                s.params = MarchParams::new(
                    (s.params.samples * 1.25).min(4096.0),
                    s.params.refine,
                    s.params.skips,
                )
                .unwrap_or(s.params);
            }
            Key::Character("-") => {
                s.params = MarchParams::new(
                    (s.params.samples / 1.25).max(1.0),
                    s.params.refine,
                    s.params.skips,
                )
                .unwrap_or(s.params);
            }
            Key::Character("r") | Key::Character("R") => {
                s.params.refine = (s.params.refine + 1).min(MAX_REFINE)
            }
            Key::Character("f") | Key::Character("F") => {
                s.params.refine = s.params.refine.saturating_sub(1)
            }
            Key::Character("k") | Key::Character("K") => {
                s.params.skips = match s.params.skips {
                    Skips::Count(0) => Skips::Count(1),
                    Skips::Count(1) => Skips::Count(2),
                    Skips::Count(_) => Skips::UntilNoProgress,
                    Skips::UntilNoProgress => Skips::Count(0),
                }
            }
            Key::Character("v") | Key::Character("V") => {
                let i = DebugView::ALL
                    .iter()
                    .position(|&v| v == s.view)
                    .unwrap_or(0);
                s.view = DebugView::ALL[(i + 1) % DebugView::ALL.len()];
            }
            _ => {}
        }
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.state.is_none() {
            if let Err(e) = self.init(event_loop) {
                self.fail(event_loop, e);
                return;
            }
            self.state
                .as_ref()
                .expect("initialized")
                .window
                .request_redraw();
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if let Some(st) = self.state.as_mut() {
                    if size.width > 0 && size.height > 0 {
                        st.config.width = size.width;
                        st.config.height = size.height;
                        st.wsurface.configure(&st.renderer.ctx.device, &st.config);
                        st.depth_view = depth_view(&st.renderer.ctx, size.width, size.height);
                        self.opts.settings.width = size.width;
                        self.opts.settings.height = size.height;
                        st.window.request_redraw();
                    }
                }
            }
            WindowEvent::RedrawRequested if self.state.is_some() => {
                if let Err(e) = self.redraw(event_loop) {
                    self.fail(event_loop, e);
                }
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                if event.logical_key == Key::Named(NamedKey::Escape) {
                    event_loop.exit();
                } else {
                    self.key(&event.logical_key);
                }
            }
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Left,
                ..
            } => {
                self.drag = (state == ElementState::Pressed).then_some(self.cursor);
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.cursor = (position.x, position.y);
                if let Some((x0, y0)) = self.drag {
                    let o = &mut self.opts.orbit;
                    o.phi_deg -= (position.x - x0) as f32 * 0.3;
                    o.theta_deg = (o.theta_deg + (position.y - y0) as f32 * 0.3).clamp(0.0, 89.0);
                    self.drag = Some(self.cursor);
                }
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                let o = &mut self.opts.orbit;
                o.distance = (o.distance * 0.9f32.powf(lines)).clamp(0.05, 100.0);
            }
            _ => {}
        }
    }
}

fn write_png(path: &std::path::Path, w: u32, h: u32, rgba: &[u8]) -> Result<(), String> {
    let f = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut e = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    e.set_color(png::ColorType::Rgba);
    e.set_depth(png::BitDepth::Eight);
    e.write_header()
        .and_then(|mut wr| wr.write_image_data(rgba))
        .map_err(|e| e.to_string())
}
