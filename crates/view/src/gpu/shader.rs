//! WGSL composition: a prelude of constants generated from the Rust values,
//! then the files in `shaders/` concatenated in a fixed order (each only where
//! the variant needs it) and passed through a tiny line preprocessor, so that
//! each variant compiles only the code (and declares only the bindings) its
//! scene needs.
//!
//! The library files (`surface`, `ray`, `march`, `march_linear`,
//! `march_relief`, `march_pom`, `march_zones`, `march_cone`, `shade`) prefix every name with
//! `sz_`/`Sz`/`SZ_`, take their configuration as arguments and read texels
//! only through hooks the host defines (`sz_height_texel`, `sz_dilation_texel`,
//! `sz_erosion_texel`, `sz_cone_texel`, `sz_normal_texel`; see `shaders/surface.wgsl`).
//! `prism.wgsl` is the viewer's host: bindings, hooks, entry points. Another
//! host composes the library with [`compose_library`] and appends its own code.
//!
//! Directives are WGSL line comments, so editors still highlight the files:
//! `//#if NAME`, `//#if !NAME`, `//#else`, `//#endif` (nestable). `NAME` must
//! be one of [`KNOWN_DEFINES`] (an unknown name is an error naming the file and
//! line, so a misspelt `//#if DILATON` cannot silently drop code), and the
//! nesting must be well formed. Nothing else is rewritten: the composed text is
//! the files' text minus the inactive lines, so naga error positions map back
//! by file (each file starts with a `// file:` line).

use super::uniforms::{HIT_FLAG_CAPPED, HIT_FLAG_HIT, HIT_FLAG_RAY, HIT_LEVEL_SHIFT};
use super::GpuError;
use crate::march::{
    Method, CONE_EPS, FAR, MAXMIP_BISECT, MAXMIP_EPS, MAX_MAXMIP_STEPS, MAX_REFINE, MAX_SKIPS,
    MAX_STEPS, ZONE_EPS,
};
use crate::ray::PRISM_FLOOR;
use crate::render::DebugView;
use crate::shade::{Shadows, MIN_ROUGHNESS};

/// When a source file is part of a variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Include {
    /// Every variant.
    Always,
    /// Variants whose method is one of these.
    Methods(&'static [Method]),
    /// Variants with the `LOD` define (level of detail).
    Lod,
}

/// The WGSL library, in composition order, with when each file is needed.
pub const LIBRARY: &[(&str, &str, Include)] = &[
    (
        "surface.wgsl",
        include_str!("../../shaders/surface.wgsl"),
        Include::Always,
    ),
    (
        "ray.wgsl",
        include_str!("../../shaders/ray.wgsl"),
        Include::Always,
    ),
    (
        "march.wgsl",
        include_str!("../../shaders/march.wgsl"),
        Include::Always,
    ),
    (
        "march_linear.wgsl",
        include_str!("../../shaders/march_linear.wgsl"),
        Include::Methods(&[
            Method::Linear,
            Method::Relief,
            Method::Pom,
            Method::Zones,
            Method::Cone,
        ]),
    ),
    (
        "march_relief.wgsl",
        include_str!("../../shaders/march_relief.wgsl"),
        Include::Methods(&[Method::Relief, Method::Cone]),
    ),
    (
        "march_pom.wgsl",
        include_str!("../../shaders/march_pom.wgsl"),
        Include::Methods(&[Method::Pom, Method::Zones]),
    ),
    (
        "march_zones.wgsl",
        include_str!("../../shaders/march_zones.wgsl"),
        Include::Methods(&[Method::Zones]),
    ),
    (
        "march_maxmip.wgsl",
        include_str!("../../shaders/march_maxmip.wgsl"),
        Include::Methods(&[Method::MaxMip]),
    ),
    (
        "march_cone.wgsl",
        include_str!("../../shaders/march_cone.wgsl"),
        Include::Methods(&[Method::Cone]),
    ),
    (
        "lod.wgsl",
        include_str!("../../shaders/lod.wgsl"),
        Include::Lod,
    ),
    (
        "shadow.wgsl",
        include_str!("../../shaders/shadow.wgsl"),
        Include::Always,
    ),
    (
        "shade.wgsl",
        include_str!("../../shaders/shade.wgsl"),
        Include::Always,
    ),
];

/// The viewer's host shader (bindings, hooks, entry points).
pub const PRISM_HOST: (&str, &str) = ("prism.wgsl", include_str!("../../shaders/prism.wgsl"));

/// Every name a `//#if` may test.
pub const KNOWN_DEFINES: &[&str] = &[
    "METHOD_LINEAR",
    "METHOD_RELIEF",
    "METHOD_POM",
    "METHOD_ZONES",
    "METHOD_MAXMIP",
    "METHOD_CONE",
    "NEEDS_GRID_INDEX",
    "DILATION",
    "EROSION",
    "NORMAL_MAP",
    "BORDER_WRAP",
    "VIEW_SHADED",
    "VIEW_STEPS",
    "VIEW_DEPTH",
    "VIEW_NORMAL",
    "VIEW_HITS",
    "NEEDS_NORMAL",
    "HIT_BUFFER",
    "DEPTH_OUT",
    "CONSERVATIVE_DEPTH",
    "SHADOWS",
    "SHADOWS_SOFT",
    "ALBEDO",
    "ROUGHNESS_MAP",
    "LOD",
    "REVERSE_Z",
    "OUTPUT_LINEAR",
    "OUTPUT_HDR",
];

/// A WGSL `f32` literal that denotes exactly `x` (the f64 digits of the f32
/// value: parsing them as an abstract float and converting to f32 is exact).
pub(crate) fn f32_literal(x: f32) -> String {
    let s = format!("{:e}", x as f64);
    debug_assert_eq!(s.parse::<f64>().map(|v| v as f32), Ok(x));
    s
}

/// The constants shared with Rust, as WGSL `const` declarations written from
/// the Rust values (name, WGSL type, literal).
pub fn shared_constants() -> Vec<(&'static str, &'static str, String)> {
    let u = |v: u32| format!("{v}u");
    vec![
        ("SZ_MAX_STEPS", "u32", u(MAX_STEPS)),
        ("SZ_MAX_REFINE", "u32", u(MAX_REFINE)),
        ("SZ_MAX_SKIPS", "u32", u(MAX_SKIPS)),
        ("SZ_FAR", "f32", f32_literal(FAR)),
        ("SZ_ZONE_EPS", "f32", f32_literal(ZONE_EPS)),
        ("SZ_CONE_EPS", "f32", f32_literal(CONE_EPS)),
        ("SZ_PRISM_FLOOR", "f32", f32_literal(PRISM_FLOOR)),
        ("SZ_HIT_FLAG_RAY", "u32", u(HIT_FLAG_RAY)),
        ("SZ_HIT_FLAG_HIT", "u32", u(HIT_FLAG_HIT)),
        ("SZ_HIT_FLAG_CAPPED", "u32", u(HIT_FLAG_CAPPED)),
        ("SZ_MAX_MAXMIP_STEPS", "u32", u(MAX_MAXMIP_STEPS)),
        ("SZ_MAXMIP_BISECT", "u32", u(MAXMIP_BISECT)),
        ("SZ_MAXMIP_EPS", "f32", f32_literal(MAXMIP_EPS)),
        ("SZ_MIN_ROUGHNESS", "f32", f32_literal(MIN_ROUGHNESS)),
        ("SZ_HIT_LEVEL_SHIFT", "u32", u(HIT_LEVEL_SHIFT)),
        ("SZ_MAX_LOD_LEVELS", "u32", u(crate::lod::MAX_LOD_LEVELS)),
        (
            "SZ_UNIFORM_LAYOUT",
            "u32",
            u(super::uniforms::UNIFORM_LAYOUT),
        ),
    ]
}

fn constants_prelude() -> String {
    let mut out = String::from(
        "// file: constants (generated by view::gpu::shader from march::{MAX_STEPS, MAX_REFINE,\n\
         // MAX_SKIPS, FAR, ZONE_EPS, CONE_EPS}, ray::PRISM_FLOOR and gpu::uniforms::HIT_FLAG_*)\n",
    );
    for (name, ty, lit) in shared_constants() {
        out.push_str(&format!("const {name}: {ty} = {lit};\n"));
    }
    out
}

/// Everything that selects compiled code and declared bindings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ShaderVariant {
    /// The marcher (one of [`Method::MARCHERS`]; `exact` has no shader).
    pub method: Method,
    /// The dilation map is bound (zones only).
    pub dilation: bool,
    /// The erosion map is bound (zones with backward skips below the surface).
    pub erosion: bool,
    /// The height texture carries a normal map in RGB (height in A); otherwise
    /// it is single-channel and shading takes normals from the height gradient.
    pub normal_map: bool,
    /// `wrap` border (else `clamp`).
    pub wrap: bool,
    /// What the colour target shows: `None` the shaded surface, else a debug
    /// view other than [`DebugView::Error`] (which needs the CPU's exact tracer).
    pub view: Option<DebugView>,
    /// The per-pixel hit buffer is bound and written.
    pub hit_buffer: bool,
    /// Depth output, shadows and the material map.
    pub shading: ShadingOptions,
}

/// The parts of a variant that only some scenes ask for: each compiles code
/// (and the material map declares a binding) only when set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ShadingOptions {
    /// The fragment writes the hit's depth (`@builtin(frag_depth)`, define
    /// `DEPTH_OUT`); the host has a depth target. Without it no depth is written.
    pub depth_out: bool,
    /// With `depth_out`: `@early_depth_test(less_equal)` (define
    /// `CONSERVATIVE_DEPTH`; needs `Features::SHADER_EARLY_DEPTH_TEST`). The
    /// hit lies on the ray in front of the rasterized back face, so the
    /// written depth never exceeds the rasterized one.
    pub conservative_depth: bool,
    /// Shadow rays (`SHADOWS`, and `SHADOWS_SOFT` for the soft rule); shaded view only.
    pub shadows: Shadows,
    /// The material map is bound (binding 7) and sampled for the albedo
    /// (`ALBEDO`); shaded view only.
    pub albedo: bool,
    /// The material map's A channel is a roughness map (`ROUGHNESS_MAP`).
    pub roughness_map: bool,
    /// Level of detail (`LOD`, design §12): the maps are bound with their mip
    /// chains, the fragment picks a level from its footprint and marches it
    /// (`shaders/lod.wgsl`). Without it no level code is compiled.
    pub lod: bool,
    /// The host's depth test is reverse Z (`REVERSE_Z`): with
    /// `conservative_depth` the promise is `greater_equal` (the hit is nearer
    /// than the rasterized back face, and nearer is larger).
    pub reverse_z: bool,
    /// The colour encoding (`OUTPUT_LINEAR`, and `OUTPUT_HDR` for the
    /// unclamped form).
    pub output: ColorOutput,
}

/// What the fragment writes to colour attachment 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum ColorOutput {
    /// Display-encoded (sRGB transfer) values in `[0, 1]`, as the CPU's 8-bit
    /// output: for a non-sRGB 8-bit target that is shown as is.
    #[default]
    Display,
    /// Linear values clamped to `[0, 1]`, for an `*Srgb` target (the hardware
    /// encodes on store; the stored bytes are then the CPU's within the
    /// encoder's rounding). Debug views' display colours are decoded to
    /// linear first, so they look as they do under `Display`.
    Linear,
    /// Linear, unclamped above (highlights may exceed 1), for an HDR target
    /// (`Rgba16Float`) that the host tone-maps.
    LinearHdr,
}

/// The views a shader can draw (`None`: shaded).
pub const GPU_VIEWS: [Option<DebugView>; 5] = [
    None,
    Some(DebugView::Steps),
    Some(DebugView::Depth),
    Some(DebugView::Normal),
    Some(DebugView::Hits),
];

impl ShaderVariant {
    /// The preprocessor defines of this variant (`Err` for `exact` or the
    /// `error` view, which only the CPU has).
    pub fn defines(&self) -> Result<Vec<&'static str>, GpuError> {
        let mut d = vec![match self.method {
            Method::Linear => "METHOD_LINEAR",
            Method::Relief => "METHOD_RELIEF",
            Method::Pom => "METHOD_POM",
            Method::Zones => "METHOD_ZONES",
            Method::MaxMip => "METHOD_MAXMIP",
            Method::Cone => "METHOD_CONE",
            Method::Exact => return Err(exact_on_gpu()),
        }];
        if matches!(self.method, Method::Zones | Method::Cone) {
            d.push("NEEDS_GRID_INDEX");
        }
        if self.dilation {
            d.push("DILATION");
        }
        if self.erosion {
            d.push("EROSION");
        }
        if self.normal_map {
            d.push("NORMAL_MAP");
        }
        if self.wrap {
            d.push("BORDER_WRAP");
        }
        d.push(match self.view {
            None => "VIEW_SHADED",
            Some(DebugView::Steps) => "VIEW_STEPS",
            Some(DebugView::Depth) => "VIEW_DEPTH",
            Some(DebugView::Normal) => "VIEW_NORMAL",
            Some(DebugView::Hits) => "VIEW_HITS",
            Some(DebugView::Error) => return Err(error_view_on_gpu()),
        });
        if self.needs_normal() {
            d.push("NEEDS_NORMAL");
        }
        if self.hit_buffer {
            d.push("HIT_BUFFER");
        }
        let sh = &self.shading;
        if sh.depth_out {
            d.push("DEPTH_OUT");
            if sh.conservative_depth {
                d.push("CONSERVATIVE_DEPTH");
                if sh.reverse_z {
                    d.push("REVERSE_Z");
                }
            }
        }
        match sh.output {
            ColorOutput::Display => {}
            ColorOutput::Linear => d.push("OUTPUT_LINEAR"),
            ColorOutput::LinearHdr => {
                d.push("OUTPUT_LINEAR");
                d.push("OUTPUT_HDR");
            }
        }
        if sh.shadows != Shadows::Off {
            d.push("SHADOWS");
            if sh.shadows == Shadows::Soft {
                d.push("SHADOWS_SOFT");
            }
        }
        if sh.lod {
            d.push("LOD");
        }
        if sh.albedo {
            d.push("ALBEDO");
            if sh.roughness_map {
                d.push("ROUGHNESS_MAP");
            }
        }
        Ok(d)
    }

    /// Every variant the renderer can build (for validation tests): each
    /// method, zone-map, normal-map, border, view and hit-buffer combination
    /// with `depth_out` (as the offscreen host draws them), plus for each the
    /// shading options without the full product: no depth output, conservative
    /// depth, and in the shaded view shadows hard and soft and the material
    /// map with and without roughness.
    pub fn all() -> Vec<ShaderVariant> {
        let mut v = Vec::new();
        for method in Method::MARCHERS {
            let zone_opts: &[(bool, bool)] = if method == Method::Zones {
                &[(false, false), (true, false), (true, true)]
            } else {
                &[(false, false)]
            };
            for &(dilation, erosion) in zone_opts {
                for normal_map in [false, true] {
                    for wrap in [false, true] {
                        for view in GPU_VIEWS {
                            for hit_buffer in [false, true] {
                                let base = ShaderVariant {
                                    method,
                                    dilation,
                                    erosion,
                                    normal_map,
                                    wrap,
                                    view,
                                    hit_buffer,
                                    shading: ShadingOptions {
                                        depth_out: true,
                                        ..Default::default()
                                    },
                                };
                                v.push(base);
                                v.extend(shading_variants(base));
                            }
                        }
                    }
                }
            }
        }
        v
    }

    /// Whether the view needs the shading normal (the shaded and normal
    /// views; define `NEEDS_NORMAL`).
    pub fn needs_normal(&self) -> bool {
        matches!(self.view, None | Some(DebugView::Normal))
    }

    /// The composed WGSL of this variant: the library, the prism host and the
    /// variant's binding declarations ([`super::bindings`]).
    pub fn source(&self) -> Result<String, GpuError> {
        let defines = self.defines()?;
        let mut out = compose_library(self.method, &defines)?;
        push_file(&mut out, PRISM_HOST.0, PRISM_HOST.1, &defines)?;
        out.push_str(&super::bindings::declarations(
            self,
            super::bindings::Host::Prism,
        ));
        Ok(out)
    }
}

/// The variants beside `base` (which has `depth_out` and nothing else) that
/// exercise the shading options without the full product: no depth output,
/// conservative depth; and in the shaded view shadows hard and soft, the
/// material map with and without roughness, alone and together.
fn shading_variants(base: ShaderVariant) -> Vec<ShaderVariant> {
    let with = |sh: ShadingOptions| ShaderVariant {
        shading: sh,
        ..base
    };
    let d = ShadingOptions {
        depth_out: true,
        ..Default::default()
    };
    let mut v = vec![
        with(ShadingOptions::default()),
        with(ShadingOptions {
            conservative_depth: true,
            ..d
        }),
        with(ShadingOptions {
            conservative_depth: true,
            reverse_z: true,
            ..d
        }),
        with(ShadingOptions {
            output: ColorOutput::Linear,
            ..d
        }),
        with(ShadingOptions {
            output: ColorOutput::LinearHdr,
            ..d
        }),
    ];
    if base.method.uses_lod() {
        v.push(with(ShadingOptions { lod: true, ..d }));
    }
    if base.view.is_none() && !base.hit_buffer && base.method.uses_lod() {
        v.push(with(ShadingOptions {
            lod: true,
            shadows: Shadows::Soft,
            albedo: true,
            conservative_depth: true,
            ..d
        }));
    }
    if base.view.is_none() && !base.hit_buffer {
        for shadows in [Shadows::Hard, Shadows::Soft] {
            v.push(with(ShadingOptions { shadows, ..d }));
        }
        for (albedo, roughness_map) in [(true, false), (true, true)] {
            v.push(with(ShadingOptions {
                albedo,
                roughness_map,
                ..d
            }));
            v.push(with(ShadingOptions {
                albedo,
                roughness_map,
                shadows: Shadows::Soft,
                conservative_depth: true,
                ..d
            }));
        }
    }
    v
}

/// `exact` asked of the GPU (the error the CLI reports).
pub fn exact_on_gpu() -> GpuError {
    GpuError::Params("method `exact` runs on the CPU only (--backend cpu)".into())
}

/// The `error` view asked of the GPU.
pub fn error_view_on_gpu() -> GpuError {
    GpuError::Params("debug view `error` needs the exact tracer, CPU only (--backend cpu)".into())
}

pub(crate) fn push_file(
    out: &mut String,
    name: &str,
    text: &str,
    defines: &[&str],
) -> Result<(), GpuError> {
    out.push_str("// file: ");
    out.push_str(name);
    out.push('\n');
    out.push_str(&preprocess(name, text, defines)?);
    out.push('\n');
    Ok(())
}

/// The generated constants and the library files `method` needs, preprocessed
/// under `defines`. A host appends its bindings, hooks and entry points.
pub fn compose_library(method: Method, defines: &[&str]) -> Result<String, GpuError> {
    let mut out = constants_prelude();
    for (name, text, include) in LIBRARY {
        let needed = match include {
            Include::Always => true,
            Include::Methods(ms) => ms.contains(&method),
            Include::Lod => defines.contains(&"LOD"),
        };
        if needed {
            push_file(&mut out, name, text, defines)?;
        }
    }
    Ok(out)
}

/// Applies the `//#if` directives of one file. Inactive lines become empty
/// lines so that line numbers within the file are preserved. Unknown names
/// (not in [`KNOWN_DEFINES`]), unknown directives and malformed nesting are
/// errors naming `file` and the line.
pub fn preprocess(file: &str, text: &str, defines: &[&str]) -> Result<String, GpuError> {
    // Stack of (this branch active, `//#else` seen, line of the `//#if`).
    let mut stack: Vec<(bool, bool, usize)> = Vec::new();
    let mut out = String::with_capacity(text.len());
    let bad = |line: usize, why: &str| GpuError::Shader(format!("{file}:{}: {why}", line + 1));
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        let active = stack.iter().all(|&(a, _, _)| a);
        if let Some(rest) = trimmed.strip_prefix("//#") {
            let mut words = rest.split_whitespace();
            match (words.next(), words.next(), words.next()) {
                (Some("if"), Some(cond), None) => {
                    let (neg, name) = match cond.strip_prefix('!') {
                        Some(n) => (true, n),
                        None => (false, cond),
                    };
                    if !KNOWN_DEFINES.contains(&name) {
                        return Err(bad(
                            n,
                            &format!(
                                "unknown name `{name}` in `//#if` (known: {})",
                                KNOWN_DEFINES.join(", ")
                            ),
                        ));
                    }
                    stack.push((defines.contains(&name) != neg, false, n));
                }
                (Some("else"), None, None) => match stack.last_mut() {
                    Some(top) if !top.1 => {
                        top.0 = !top.0;
                        top.1 = true;
                    }
                    Some(_) => return Err(bad(n, "a second `//#else` for one `//#if`")),
                    None => return Err(bad(n, "`//#else` without `//#if`")),
                },
                (Some("endif"), None, None) => {
                    if stack.pop().is_none() {
                        return Err(bad(n, "`//#endif` without `//#if`"));
                    }
                }
                _ => return Err(bad(n, "unknown directive (expected `//#if NAME`, `//#if !NAME`, `//#else`, `//#endif`)")),
            }
            out.push('\n');
            continue;
        }
        if active {
            out.push_str(line);
        }
        out.push('\n');
    }
    if let Some(&(_, _, line)) = stack.last() {
        return Err(bad(
            line,
            &format!("`//#if` not closed by `//#endif` ({} open)", stack.len()),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        preprocess("t.wgsl", text, &[]).unwrap_err().to_string()
    }

    #[test]
    fn directives_nest_and_negate() {
        let src = "a\n//#if DILATION\nb\n//#if !EROSION\nc\n//#else\nd\n//#endif\n//#else\ne\n//#endif\nf\n";
        let keep = |defs: &[&str]| -> Vec<String> {
            preprocess("t", src, defs)
                .unwrap()
                .lines()
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect()
        };
        assert_eq!(keep(&["DILATION"]), ["a", "b", "c", "f"]);
        assert_eq!(keep(&["DILATION", "EROSION"]), ["a", "b", "d", "f"]);
        assert_eq!(keep(&["EROSION"]), ["a", "e", "f"]);
        assert_eq!(
            preprocess("t", src, &[]).unwrap().lines().count(),
            src.lines().count()
        );
    }

    #[test]
    fn unknown_names_are_errors_naming_file_and_line() {
        let e = err("x\n//#if DILATON\ny\n//#endif\n");
        assert!(e.contains("t.wgsl:2:"), "{e}");
        assert!(e.contains("unknown name `DILATON`"), "{e}");
        let e = err("//#if !HIT_BUFER\n//#endif\n");
        assert!(e.contains("t.wgsl:1:") && e.contains("`HIT_BUFER`"), "{e}");
        // Even inside an inactive branch.
        let e = err("//#if DILATION\n//#if NORMALMAP\n//#endif\n//#endif\n");
        assert!(e.contains("t.wgsl:2:") && e.contains("`NORMALMAP`"), "{e}");
    }

    #[test]
    fn malformed_nesting_is_an_error_naming_file_and_line() {
        let e = err("a\n//#if DILATION\nb\n");
        assert!(e.contains("t.wgsl:2:") && e.contains("not closed"), "{e}");
        let e = err("a\n//#endif\n");
        assert!(
            e.contains("t.wgsl:2:") && e.contains("`//#endif` without"),
            "{e}"
        );
        let e = err("//#else\n");
        assert!(
            e.contains("t.wgsl:1:") && e.contains("`//#else` without"),
            "{e}"
        );
        let e = err("//#if DILATION\n//#else\n//#else\n//#endif\n");
        assert!(
            e.contains("t.wgsl:3:") && e.contains("second `//#else`"),
            "{e}"
        );
        let e = err("//#ifdef DILATION\n");
        assert!(
            e.contains("t.wgsl:1:") && e.contains("unknown directive"),
            "{e}"
        );
    }

    #[test]
    fn every_file_uses_only_known_names() {
        for (name, text, _) in
            LIBRARY
                .iter()
                .chain([&(PRISM_HOST.0, PRISM_HOST.1, Include::Always)])
        {
            preprocess(name, text, &[]).unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn constants_are_written_exactly() {
        for x in [ZONE_EPS, PRISM_FLOOR, FAR, 0.1f32, -3.0e-39] {
            let lit = f32_literal(x);
            assert_eq!(lit.parse::<f64>().unwrap() as f32, x, "{lit}");
        }
        let p = constants_prelude();
        assert!(
            p.contains(&format!("const SZ_MAX_STEPS: u32 = {MAX_STEPS}u;")),
            "{p}"
        );
    }

    #[test]
    fn gpu_only_refuses_exact_and_the_error_view() {
        let v = ShaderVariant {
            method: Method::Exact,
            dilation: false,
            erosion: false,
            normal_map: false,
            wrap: false,
            view: None,
            hit_buffer: false,
            shading: ShadingOptions::default(),
        };
        assert!(v.defines().is_err());
        let v = ShaderVariant {
            method: Method::Linear,
            view: Some(DebugView::Error),
            ..v
        };
        assert!(v.defines().is_err());
    }
}
