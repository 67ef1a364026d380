//! WGSL composition: the files in `shaders/` concatenated in a fixed order and
//! passed through a tiny line preprocessor, so that each variant compiles only
//! the code (and declares only the bindings) its scene needs.
//!
//! Directives are WGSL line comments, so editors still highlight the files:
//! `//#if NAME`, `//#if !NAME`, `//#else`, `//#endif` (nestable). `NAME` is one
//! of the defines a [`ShaderVariant`] produces. Nothing else is rewritten:
//! the composed text is the files' text minus the inactive lines, so naga
//! error positions map back by file (each file starts with a `// file:` line).

use super::GpuError;
use crate::gpu::uniforms::DebugView;

/// The WGSL sources, in composition order.
pub const SOURCES: &[(&str, &str)] = &[
    (
        "uniforms.wgsl",
        include_str!("../../../../shaders/uniforms.wgsl"),
    ),
    (
        "surface.wgsl",
        include_str!("../../../../shaders/surface.wgsl"),
    ),
    ("ray.wgsl", include_str!("../../../../shaders/ray.wgsl")),
    ("march.wgsl", include_str!("../../../../shaders/march.wgsl")),
    ("shade.wgsl", include_str!("../../../../shaders/shade.wgsl")),
    ("prism.wgsl", include_str!("../../../../shaders/prism.wgsl")),
];

/// A marching method as compiled into a shader variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GpuMethod {
    /// Uniform steps, first sample below the surface.
    Linear,
    /// Linear, then bisection.
    Relief,
    /// Linear, then one linear interpolation.
    Pom,
    /// Safety-zone skips, regular sampling, secant refinement.
    Zones,
}

impl GpuMethod {
    /// All methods, for tests that cover every variant.
    pub const ALL: [GpuMethod; 4] = [
        GpuMethod::Linear,
        GpuMethod::Relief,
        GpuMethod::Pom,
        GpuMethod::Zones,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            GpuMethod::Linear => "linear",
            GpuMethod::Relief => "relief",
            GpuMethod::Pom => "pom",
            GpuMethod::Zones => "zones",
        }
    }
}

/// Everything that selects compiled code and declared bindings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ShaderVariant {
    /// The marcher.
    pub method: GpuMethod,
    /// The dilation map is bound (zones only).
    pub dilation: bool,
    /// The erosion map is bound (zones with backward skips below the surface).
    pub erosion: bool,
    /// The height texture carries a normal map in RGB (height in A); otherwise
    /// it is single-channel and shading takes normals from the height gradient.
    pub normal_map: bool,
    /// `wrap` border (else `clamp`).
    pub wrap: bool,
    /// What the colour target shows.
    pub view: DebugView,
    /// The per-pixel hit buffer is bound and written.
    pub hit_buffer: bool,
}

impl ShaderVariant {
    /// The preprocessor defines of this variant.
    pub fn defines(&self) -> Vec<&'static str> {
        let mut d = vec![match self.method {
            GpuMethod::Linear => "METHOD_LINEAR",
            GpuMethod::Relief => "METHOD_RELIEF",
            GpuMethod::Pom => "METHOD_POM",
            GpuMethod::Zones => "METHOD_ZONES",
        }];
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
            DebugView::Shaded => "VIEW_SHADED",
            DebugView::Steps => "VIEW_STEPS",
            DebugView::Depth => "VIEW_DEPTH",
            DebugView::Normal => "VIEW_NORMAL",
            DebugView::Hits => "VIEW_HITS",
        });
        if matches!(self.view, DebugView::Shaded | DebugView::Normal) {
            d.push("NEEDS_NORMAL");
        }
        if self.hit_buffer {
            d.push("HIT_BUFFER");
        }
        d
    }

    /// Every variant the renderer can build (for validation tests).
    pub fn all() -> Vec<ShaderVariant> {
        let mut v = Vec::new();
        for method in GpuMethod::ALL {
            let zone_opts: &[(bool, bool)] = if method == GpuMethod::Zones {
                &[(true, false), (true, true)]
            } else {
                &[(false, false)]
            };
            for &(dilation, erosion) in zone_opts {
                for normal_map in [false, true] {
                    for wrap in [false, true] {
                        for view in DebugView::ALL {
                            for hit_buffer in [false, true] {
                                v.push(ShaderVariant {
                                    method,
                                    dilation,
                                    erosion,
                                    normal_map,
                                    wrap,
                                    view,
                                    hit_buffer,
                                });
                            }
                        }
                    }
                }
            }
        }
        v
    }

    /// The composed WGSL of this variant.
    pub fn source(&self) -> Result<String, GpuError> {
        compose(&self.defines())
    }
}

/// Concatenates [`SOURCES`] and keeps the lines active under `defines`.
pub fn compose(defines: &[&str]) -> Result<String, GpuError> {
    let mut out = String::new();
    for (name, text) in SOURCES {
        out.push_str("// file: ");
        out.push_str(name);
        out.push('\n');
        out.push_str(&preprocess(name, text, defines)?);
        out.push('\n');
    }
    Ok(out)
}

/// Applies the `//#if` directives of one file. Inactive lines become empty
/// lines so that line numbers within the file are preserved.
pub fn preprocess(file: &str, text: &str, defines: &[&str]) -> Result<String, GpuError> {
    // Stack of (this branch active, any enclosing inactive, else seen).
    let mut stack: Vec<(bool, bool)> = Vec::new();
    let mut out = String::with_capacity(text.len());
    let bad = |line: usize, why: &str| GpuError::Shader(format!("{file}:{}: {why}", line + 1));
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        let active = stack.iter().all(|&(a, _)| a);
        if let Some(rest) = trimmed.strip_prefix("//#") {
            let mut words = rest.split_whitespace();
            match (words.next(), words.next(), words.next()) {
                (Some("if"), Some(cond), None) => {
                    let (neg, name) = match cond.strip_prefix('!') {
                        Some(n) => (true, n),
                        None => (false, cond),
                    };
                    stack.push((defines.contains(&name) != neg, false));
                }
                (Some("else"), None, None) => match stack.last_mut() {
                    Some(top) if !top.1 => {
                        top.0 = !top.0;
                        top.1 = true;
                    }
                    _ => return Err(bad(n, "`//#else` without `//#if` (or a second `//#else`)")),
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
    if !stack.is_empty() {
        return Err(GpuError::Shader(format!(
            "{file}: {} unclosed `//#if`",
            stack.len()
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directives_nest_and_negate() {
        let src = "a\n//#if X\nb\n//#if !Y\nc\n//#else\nd\n//#endif\n//#else\ne\n//#endif\nf\n";
        let keep = |defs: &[&str]| -> Vec<String> {
            preprocess("t", src, defs)
                .unwrap()
                .lines()
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect()
        };
        assert_eq!(keep(&["X"]), ["a", "b", "c", "f"]);
        assert_eq!(keep(&["X", "Y"]), ["a", "b", "d", "f"]);
        assert_eq!(keep(&["Y"]), ["a", "e", "f"]);
        assert_eq!(
            preprocess("t", src, &[]).unwrap().lines().count(),
            src.lines().count()
        );
    }

    #[test]
    fn malformed_directives_are_errors() {
        assert!(preprocess("t", "//#if X\n", &[]).is_err());
        assert!(preprocess("t", "//#endif\n", &[]).is_err());
        assert!(preprocess("t", "//#if X\n//#else\n//#else\n//#endif\n", &[]).is_err());
        assert!(preprocess("t", "//#ifdef X\n", &[]).is_err());
    }
}
