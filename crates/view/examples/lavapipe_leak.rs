//! Bisection of the GPU path's memory growth (README "Known defect") with a
//! minimal wgpu program: the offscreen host's pipeline state (back faces of 36
//! vertices, depth `Less` written, `Rgba8Unorm` + `Depth32Float` targets, one
//! bind group: uniform + height texture), one draw per submission, waited on,
//! with every suspect switchable. Prints the RSS growth per draw in kB.
//!
//! `cargo run --release -p safezone-view --example lavapipe_leak -- [key=value]...`
//!
//! * `shader=ours|trivial|depth|loop|loopdepth` — the prism shader of
//!   `method` (relief by default) composed by [`view::gpu::ShaderVariant`], or
//!   a trivial fragment shader (constant colour), the same writing
//!   `frag_depth`, a loop of `iters` `textureLoad`s, the loop writing `frag_depth`.
//! * `method=linear|relief|pom|zones` (with `shader=ours`).
//! * `iters=N` (loop shaders; 64).
//! * `vertices=36|0` — draw the prism's 36 vertices or record an empty draw.
//! * `bind=reuse|per-draw` — bind group made once or every draw.
//! * `pipeline=reuse|per-draw` — pipeline made once or every draw.
//! * `write=0|1` — `queue.write_buffer` of the uniforms every draw.
//! * `timestamps=0|1` — pass timestamps and their resolve + readback.
//! * `readback=0|1` — copy the colour target out and map it every draw.
//! * `size=N` — N×N targets (32).
//! * `draws=N` — number of draws (400).
//! * `bundle=DIR` — the bundle (`out/brick`).
//!
//! Findings on lavapipe (Mesa 22.3.6, LLVM 15; README "Known defect"): the
//! prism shader grows ≈ 1430 kB per draw (relief; linear 1250, zones 1990)
//! at any size and with every switch above but `shader` and `vertices=0`;
//! `shader=trivial|depth|loop|loopdepth|uloop`, `fs=fs_constant` and
//! `vertices=0` do not grow. Each pipeline bind makes lavapipe compile the
//! fragment shader anew with its uniforms inlined and keep it.

use std::collections::HashMap;

use view::gpu::pipeline::{layout_entries, Pipeline, DEPTH_FORMAT};
use view::gpu::uniforms::{Params, SzSurface};
use view::gpu::{GpuContext, ShaderVariant};
use view::{Camera, CameraSpec};
use view::{DebugScales, RenderConfig};
use view::{MarchParams, Method, Skips};

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

const TRIVIAL: &str = r#"
@group(0) @binding(0) var<uniform> u: vec4<f32>;
@group(0) @binding(1) var height: texture_2d<f32>;
struct Out { @location(0) c: vec4<f32>, //DEPTH
}
@vertex
fn vs_main(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    // 12 triangles covering the target (the last 10 degenerate), clockwise.
    let t = vi % 3u;
    var p = vec2<f32>(-1.0, -1.0);
    if vi < 3u {
        if t == 1u { p = vec2<f32>(-1.0, 3.0); }
        if t == 2u { p = vec2<f32>(3.0, -1.0); }
    }
    return vec4<f32>(p, 0.5, 1.0);
}
@fragment
fn fs_main(@builtin(position) frag: vec4<f32>) -> Out {
    var acc = vec4<f32>(0.0);
    //LOOP
    var o: Out;
    o.c = acc + vec4<f32>(0.2, 0.4, 0.6, 1.0) * (u.x * 0.0 + 1.0);
    //DEPTHW
    return o;
}
"#;

/// Entry points appended to the prism shader (`shader=ours vs=... fs=...`).
const EXTRA_ENTRIES: &str = r#"
@vertex
fn vs_fullscreen(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let t = vi % 3u;
    var p = vec2<f32>(-1.0, -1.0);
    if vi < 3u {
        if t == 1u { p = vec2<f32>(-1.0, 3.0); }
        if t == 2u { p = vec2<f32>(3.0, -1.0); }
    }
    return vec4<f32>(p, 0.5, 1.0);
}
struct TrivialOut { @location(0) c: vec4<f32>, @builtin(frag_depth) d: f32, }
@fragment
fn fs_constant(@builtin(position) frag: vec4<f32>) -> TrivialOut {
    var o: TrivialOut;
    o.c = vec4<f32>(0.2, 0.4, 0.6, 1.0) + params.view_proj[0] * 0.0;
    o.d = 0.5;
    return o;
}
"#;

fn main() {
    let mut opt: HashMap<String, String> = HashMap::new();
    for a in std::env::args().skip(1) {
        let (k, v) = a
            .split_once('=')
            .unwrap_or_else(|| panic!("argument `{a}`: expected key=value"));
        opt.insert(k.to_string(), v.to_string());
    }
    let get = |k: &str, d: &str| opt.get(k).cloned().unwrap_or_else(|| d.to_string());
    let shader = get("shader", "ours");
    let method: Method = match get("method", "relief").as_str() {
        "linear" => Method::Linear,
        "pom" => Method::Pom,
        "zones" => Method::Zones,
        _ => Method::Relief,
    };
    let iters: u32 = get("iters", "64").parse().unwrap();
    let vertices: u32 = get("vertices", "36").parse().unwrap();
    let bind_per_draw = get("bind", "reuse") == "per-draw";
    let pipe_per_draw = get("pipeline", "reuse") == "per-draw";
    let write = get("write", "1") == "1";
    let timestamps = get("timestamps", "0") == "1";
    let readback = get("readback", "0") == "1";
    let size: u32 = get("size", "32").parse().unwrap();
    let draws: usize = get("draws", "400").parse().unwrap();
    let bundle = get("bundle", "out/brick");
    let vs_entry = get("vs", "vs_main");
    let fs_entry = get("fs", "fs_main");

    let dir = std::path::Path::new(&bundle);
    let surface = view::load_surface(dir, None).expect("bundle loads");
    let manifest = mapgen::read_manifest(dir).expect("manifest reads");
    let ctx = GpuContext::headless().expect("a GPU adapter");
    let (dev, queue) = (&ctx.device, &ctx.queue);
    // The height texture exactly as the renderer uploads it (via a renderer).
    let targets = view::gpu::Targets::new(wgpu::TextureFormat::Rgba8Unorm, Some(DEPTH_FORMAT));
    let enc = view::gpu::MapEncodings::from_manifest(&manifest);
    let height_tex = {
        let r = view::gpu::Renderer::new(dev, queue, targets, &ctx.adapter_name, &surface, &enc)
            .expect("upload");
        let f = r.formats()[0].expect("height format");
        let t = dev.create_texture(&wgpu::TextureDescriptor {
            label: Some("height"),
            size: wgpu::Extent3d {
                width: surface.width as u32,
                height: surface.height as u32,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: f,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        drop(r);
        t
    };
    let height_view = height_tex.create_view(&Default::default());
    let variant = ShaderVariant {
        method,
        dilation: false,
        erosion: false,
        certificates: view::Certificates::Pyramid,
        cone: false,
        normal_map: surface.normals.is_some(),
        wrap: surface.border == view::Border::Wrap,
        view: None,
        hit_buffer: false,
        shading: Default::default(),
    };
    let cam = Camera::new(
        &CameraSpec::Orbit {
            angle_deg: 30.0,
            azimuth_deg: 30.0,
            distance: 1.6,
            fov_deg: 40.0,
        },
        surface.width,
        surface.height,
        surface.depth,
        size,
        size,
    )
    .unwrap();
    let cfg = RenderConfig {
        camera: cam,
        method,
        params: MarchParams::new(25.0, 2, Skips::Count(0)).unwrap(),
        light: Default::default(),
        debug: None,
    };
    let params = Params::new(&SzSurface::of(&surface), &cfg, &DebugScales::default()).unwrap();
    let uniforms = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("params"),
        size: std::mem::size_of::<Params>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    queue.write_buffer(&uniforms, 0, bytemuck::bytes_of(&params));

    let make_pipeline = || -> (wgpu::RenderPipeline, wgpu::BindGroupLayout) {
        if shader == "ours" && vs_entry == "vs_main" && fs_entry == "fs_main" {
            let p = Pipeline::new(dev, variant, view::gpu::bindings::Host::Prism, &targets)
                .expect("pipeline");
            return (p.pipeline, p.layout);
        }
        let depth = shader.ends_with("depth");
        let looped = shader.starts_with("loop") || shader.starts_with("uloop");
        // `uloop`: the loop's bound read from the uniform (lavapipe can inline it).
        let bound = if shader.starts_with("uloop") {
            format!("i32(u.y + {iters}.0)")
        } else {
            iters.to_string()
        };
        let mut src = if shader == "ours" {
            variant.source().expect("composes") + EXTRA_ENTRIES
        } else {
            TRIVIAL.to_string()
        };
        if depth {
            src = src.replace("//DEPTH\n", "@builtin(frag_depth) d: f32,\n");
            src = src.replace("//DEPTHW", "o.d = 0.5 + 0.25 * fract(frag.x * 0.01);");
        }
        if looped {
            src = src.replace(
                "//LOOP",
                &format!(
                    "let dims = vec2<i32>(textureDimensions(height));\n    \
                     for (var i = 0; i < {bound}; i++) {{\n        \
                     let q = (vec2<i32>(frag.xy) + vec2<i32>(i, i * 3)) % dims;\n        \
                     let h = textureLoad(height, q, 0);\n        \
                     if h.w > 2.0 {{ break; }}\n        \
                     acc += h * 0.001;\n    }}"
                ),
            );
        }
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("bisect"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &layout_entries(&variant),
        });
        let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let p = dev.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("bisect"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some(&vs_entry),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState {
                front_face: wgpu::FrontFace::Cw,
                cull_mode: Some(wgpu::Face::Front),
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(&fs_entry),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: targets.color,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        (p, layout)
    };
    let make_bind = |layout: &wgpu::BindGroupLayout| {
        dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniforms.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&height_view),
                },
            ],
        })
    };
    let ext = wgpu::Extent3d {
        width: size,
        height: size,
        depth_or_array_layers: 1,
    };
    let color = dev.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size: ext,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: targets.color,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let depth = dev.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size: ext,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: DEPTH_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
        view_formats: &[],
    });
    let color_view = color.create_view(&Default::default());
    let depth_view = depth.create_view(&Default::default());
    let rb = view::gpu::readback::TextureReadback::new(dev, size, size);
    let timer = if timestamps {
        Some(view::gpu::timing::PassTimer::new(dev, queue).expect("timestamp queries"))
    } else {
        None
    };

    let (mut pipe, mut layout) = make_pipeline();
    let mut bind = make_bind(&layout);
    let mut first = 0;
    let warm = 20;
    for i in 0..draws + warm {
        if i == warm {
            first = rss_kb();
        }
        if pipe_per_draw {
            (pipe, layout) = make_pipeline();
            bind = make_bind(&layout);
        } else if bind_per_draw {
            bind = make_bind(&layout);
        }
        if write {
            queue.write_buffer(&uniforms, 0, bytemuck::bytes_of(&params));
        }
        let mut encoder = dev.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: None,
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &color_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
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
                timestamp_writes: timer.as_ref().map(|t| t.writes()),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&pipe);
            pass.set_bind_group(0, &bind, &[]);
            pass.draw(0..vertices, 0..1);
        }
        if let Some(t) = &timer {
            t.resolve(&mut encoder);
        }
        if readback {
            rb.copy(&mut encoder, &color);
        }
        queue.submit([encoder.finish()]);
        ctx.wait_idle().unwrap();
        if let Some(t) = &timer {
            std::hint::black_box(t.read_ms(dev).unwrap());
        }
        if readback {
            std::hint::black_box(rb.read(dev).unwrap());
        }
    }
    let last = rss_kb();
    let args: Vec<String> = std::env::args().skip(1).collect();
    println!(
        "{:<60} rss {:>7} kB after {draws} draws: {:>8.1} kB/draw",
        args.join(" "),
        last,
        (last as f64 - first as f64) / draws as f64
    );
}
