//! Log–log scatter plots with each series' Pareto front, as SVG and PNG.
//!
//! A plot is first laid out as a list of primitives (lines, circles, text) in
//! pixel coordinates; the SVG writer prints them and the PNG writer rasterizes
//! the same list (anti-aliased by distance coverage, text from the public-domain
//! 8×8 bitmap font of the `font8x8` crate), so both files show the same plot
//! and neither needs a system font.

use std::fmt::Write as _;

/// One point of a series.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Cost (x), plotted on a log axis; non-positive values are drawn on the left edge.
    pub x: f64,
    /// Error (y), plotted on a log axis; non-positive values are drawn on the bottom edge.
    pub y: f64,
    /// Short description (the SVG shows it as the point's tooltip).
    pub label: String,
}

/// A named set of points drawn in one colour, with its Pareto front.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// sRGB colour.
    pub color: [u8; 3],
    /// The points.
    pub points: Vec<Point>,
}

/// A log–log scatter plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Scatter {
    /// Title line.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
}

/// Indices of the Pareto-optimal points when both coordinates are minimized:
/// no other point is at most as large in both and smaller in one. Sorted by
/// increasing x (and so decreasing y). Points with a NaN coordinate are never
/// on the front. Duplicates of a front point are all kept.
///
/// Sweep: sort by (x, y); walking in that order a point is on the front iff
/// its y is below every y seen at a strictly smaller x, and no point at the
/// same x has a smaller y.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len())
        .filter(|&i| !points[i].0.is_nan() && !points[i].1.is_nan())
        .collect();
    idx.sort_by(|&a, &b| {
        points[a]
            .0
            .total_cmp(&points[b].0)
            .then(points[a].1.total_cmp(&points[b].1))
            .then(a.cmp(&b))
    });
    let mut front = Vec::new();
    let mut best_y = f64::INFINITY; // smallest y at x strictly below the current group
    let mut k = 0;
    while k < idx.len() {
        let x = points[idx[k]].0;
        let group_min = points[idx[k]].1; // sorted: first of the group has the smallest y
        let mut e = k;
        while e < idx.len() && points[idx[e]].0 == x {
            let (_, y) = points[idx[e]];
            if y == group_min && y < best_y {
                front.push(idx[e]);
            }
            e += 1;
        }
        best_y = best_y.min(group_min);
        k = e;
    }
    front
}

/// Text anchor of a label.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Anchor {
    Start,
    Middle,
    End,
}

/// Drawing primitives in pixel coordinates (y down).
#[derive(Debug, Clone, PartialEq)]
enum Prim {
    Line {
        a: (f64, f64),
        b: (f64, f64),
        color: [u8; 3],
        width: f64,
    },
    Circle {
        c: (f64, f64),
        r: f64,
        color: [u8; 3],
        filled: bool,
        tooltip: String,
    },
    Triangle {
        c: (f64, f64),
        r: f64,
        color: [u8; 3],
        tooltip: String,
    },
    Text {
        at: (f64, f64),
        text: String,
        scale: u32,
        anchor: Anchor,
        vertical: bool,
        color: [u8; 3],
    },
}

const W: f64 = 960.0;
const H: f64 = 600.0;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 230.0;
const TOP: f64 = 50.0;
const BOTTOM: f64 = 70.0;
const GRID: [u8; 3] = [225, 225, 225];
const INK: [u8; 3] = [30, 30, 30];

/// A log axis from `10^lo` to `10^hi`, both snapped outwards to 1, 2 or 5
/// times a power of ten.
struct LogAxis {
    lo: f64,
    hi: f64,
}

impl LogAxis {
    fn fit(values: impl Iterator<Item = f64>) -> Self {
        let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| *v > 0.0 && v.is_finite()) {
            mn = mn.min(v);
            mx = mx.max(v);
        }
        if !mn.is_finite() {
            return LogAxis { lo: 0.0, hi: 1.0 };
        }
        let snaps = |e: f64| [e, e + 2f64.log10(), e + 5f64.log10(), e + 1.0];
        let (lmn, lmx) = (mn.log10(), mx.log10());
        let lo = snaps(lmn.floor())
            .into_iter()
            .filter(|v| *v <= lmn + 1e-12)
            .fold(f64::NEG_INFINITY, f64::max);
        let hi = snaps(lmx.floor())
            .into_iter()
            .filter(|v| *v >= lmx - 1e-12)
            .fold(f64::INFINITY, f64::min);
        // At least a factor of two, so a single value still gets an axis.
        let hi = if hi - lo < 2f64.log10() {
            lo + 2f64.log10()
        } else {
            hi
        };
        LogAxis { lo, hi }
    }
    /// Position in [0, 1]; non-positive values map to 0 (the axis edge).
    fn frac(&self, v: f64) -> f64 {
        if v.is_nan() || v <= 0.0 {
            return 0.0;
        }
        ((v.log10() - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }
    /// Tick values `m·10^e` inside the axis, with whether each gets a label.
    fn ticks(&self) -> Vec<(i32, u32, bool)> {
        let minor_labels = self.hi - self.lo <= 2.0;
        let mut v = Vec::new();
        for e in self.lo.floor() as i32..=self.hi.ceil() as i32 {
            for m in 1..10u32 {
                let l = (m as f64).log10() + e as f64;
                if l >= self.lo - 1e-9 && l <= self.hi + 1e-9 {
                    v.push((e, m, m == 1 || (minor_labels && (m == 2 || m == 5))));
                }
            }
        }
        v
    }
}

fn tick_label(e: i32, m: u32) -> String {
    // m·10^e, printed plainly for moderate exponents.
    let v = m as f64 * 10f64.powi(e);
    if (-3..=4).contains(&e) {
        let decimals = if e < 0 { (-e) as usize } else { 0 };
        format!("{v:.decimals$}")
    } else {
        format!("{m}e{e}")
    }
}

impl Scatter {
    fn layout(&self) -> Vec<Prim> {
        let xs = LogAxis::fit(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.x)),
        );
        let ys = LogAxis::fit(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.y)),
        );
        let (x0, x1, y0, y1) = (LEFT, W - RIGHT, H - BOTTOM, TOP);
        let px = |v: f64| x0 + xs.frac(v) * (x1 - x0);
        let py = |v: f64| y0 + ys.frac(v) * (y1 - y0);
        let mut out = Vec::new();
        // Grid and ticks.
        for (e, m, labelled) in xs.ticks() {
            let x = px(m as f64 * 10f64.powi(e));
            out.push(Prim::Line {
                a: (x, y0),
                b: (x, y1),
                color: GRID,
                width: if m == 1 { 1.0 } else { 0.5 },
            });
            if labelled {
                out.push(Prim::Text {
                    at: (x, y0 + 8.0),
                    text: tick_label(e, m),
                    scale: 1,
                    anchor: Anchor::Middle,
                    vertical: false,
                    color: INK,
                });
            }
        }
        for (e, m, labelled) in ys.ticks() {
            let y = py(m as f64 * 10f64.powi(e));
            out.push(Prim::Line {
                a: (x0, y),
                b: (x1, y),
                color: GRID,
                width: if m == 1 { 1.0 } else { 0.5 },
            });
            if labelled {
                out.push(Prim::Text {
                    at: (x0 - 6.0, y - 4.0),
                    text: tick_label(e, m),
                    scale: 1,
                    anchor: Anchor::End,
                    vertical: false,
                    color: INK,
                });
            }
        }
        // Frame.
        for (a, b) in [
            ((x0, y0), (x1, y0)),
            ((x1, y0), (x1, y1)),
            ((x1, y1), (x0, y1)),
            ((x0, y1), (x0, y0)),
        ] {
            out.push(Prim::Line {
                a,
                b,
                color: INK,
                width: 1.0,
            });
        }
        // Series: points, then the front as a staircase (the front's attainable region).
        let mut any_zero = false;
        for s in &self.series {
            let pts: Vec<(f64, f64)> = s.points.iter().map(|p| (p.x, p.y)).collect();
            let front = pareto_front(&pts);
            let on_front: std::collections::HashSet<usize> = front.iter().copied().collect();
            for (i, p) in s.points.iter().enumerate() {
                let c = (px(p.x), py(p.y));
                let positive = |v: f64| v > 0.0;
                if !positive(p.y) || !positive(p.x) {
                    any_zero = true;
                    out.push(Prim::Triangle {
                        c,
                        r: 5.0,
                        color: s.color,
                        tooltip: format!("{}: {}", s.name, p.label),
                    });
                } else {
                    out.push(Prim::Circle {
                        c,
                        r: if on_front.contains(&i) { 4.0 } else { 3.0 },
                        color: s.color,
                        filled: on_front.contains(&i),
                        tooltip: format!("{}: {}", s.name, p.label),
                    });
                }
            }
            for w in front.windows(2) {
                let (a, b) = (&s.points[w[0]], &s.points[w[1]]);
                let (ax, ay, bx, by) = (px(a.x), py(a.y), px(b.x), py(b.y));
                out.push(Prim::Line {
                    a: (ax, ay),
                    b: (bx, ay),
                    color: s.color,
                    width: 2.0,
                });
                out.push(Prim::Line {
                    a: (bx, ay),
                    b: (bx, by),
                    color: s.color,
                    width: 2.0,
                });
            }
        }
        // Labels and legend.
        out.push(Prim::Text {
            at: (W / 2.0, 16.0),
            text: self.title.clone(),
            scale: 2,
            anchor: Anchor::Middle,
            vertical: false,
            color: INK,
        });
        // The x label on up to two lines of at most the plot width.
        let max_chars = ((x1 - x0) / 8.0) as usize;
        for (k, line) in wrap(&self.x_label, max_chars)
            .into_iter()
            .take(2)
            .enumerate()
        {
            out.push(Prim::Text {
                at: ((x0 + x1) / 2.0, H - 34.0 + 14.0 * k as f64),
                text: line,
                scale: 1,
                anchor: Anchor::Middle,
                vertical: false,
                color: INK,
            });
        }
        out.push(Prim::Text {
            at: (20.0, (y0 + y1) / 2.0),
            text: self.y_label.clone(),
            scale: 1,
            anchor: Anchor::Middle,
            vertical: true,
            color: INK,
        });
        let lx = x1 + 20.0;
        let mut ly = TOP + 10.0;
        for s in &self.series {
            out.push(Prim::Circle {
                c: (lx + 6.0, ly + 4.0),
                r: 4.0,
                color: s.color,
                filled: true,
                tooltip: String::new(),
            });
            out.push(Prim::Text {
                at: (lx + 18.0, ly),
                text: s.name.clone(),
                scale: 1,
                anchor: Anchor::Start,
                vertical: false,
                color: INK,
            });
            ly += 18.0;
        }
        ly += 8.0;
        for line in ["filled+line: Pareto front", "hollow: dominated"] {
            out.push(Prim::Text {
                at: (lx, ly),
                text: line.to_string(),
                scale: 1,
                anchor: Anchor::Start,
                vertical: false,
                color: INK,
            });
            ly += 14.0;
        }
        if any_zero {
            out.push(Prim::Text {
                at: (lx, ly),
                text: "triangle: 0 (on the axis)".to_string(),
                scale: 1,
                anchor: Anchor::Start,
                vertical: false,
                color: INK,
            });
        }
        out
    }

    /// The plot as an SVG document.
    pub fn to_svg(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}">"#
        );
        let _ = writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
        for p in self.layout() {
            match p {
                Prim::Line { a, b, color, width } => {
                    let _ = writeln!(
                        s,
                        r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{}" stroke-width="{width}"/>"#,
                        a.0,
                        a.1,
                        b.0,
                        b.1,
                        hex(color)
                    );
                }
                Prim::Circle {
                    c,
                    r,
                    color,
                    filled,
                    tooltip,
                } => {
                    let fill = if filled {
                        hex(color)
                    } else {
                        "white".to_string()
                    };
                    let _ = write!(
                        s,
                        r#"<circle cx="{:.2}" cy="{:.2}" r="{r}" fill="{fill}" stroke="{}" stroke-width="1.5">"#,
                        c.0,
                        c.1,
                        hex(color)
                    );
                    if !tooltip.is_empty() {
                        let _ = write!(s, "<title>{}</title>", esc(&tooltip));
                    }
                    let _ = writeln!(s, "</circle>");
                }
                Prim::Triangle {
                    c,
                    r,
                    color,
                    tooltip,
                } => {
                    let _ = writeln!(
                        s,
                        r#"<polygon points="{:.2},{:.2} {:.2},{:.2} {:.2},{:.2}" fill="{}"><title>{}</title></polygon>"#,
                        c.0,
                        c.1 - r,
                        c.0 - r,
                        c.1 + r * 0.8,
                        c.0 + r,
                        c.1 + r * 0.8,
                        hex(color),
                        esc(&tooltip)
                    );
                }
                Prim::Text {
                    at,
                    text,
                    scale,
                    anchor,
                    vertical,
                    color,
                } => {
                    let a = match anchor {
                        Anchor::Start => "start",
                        Anchor::Middle => "middle",
                        Anchor::End => "end",
                    };
                    let size = 10 * scale + 2;
                    // The PNG writer places the glyph box's top at `at.1`; SVG
                    // places the baseline, so shift by the font's ascent.
                    let base = at.1 + 0.8 * size as f64;
                    if vertical {
                        let _ = writeln!(
                            s,
                            r#"<text x="{:.2}" y="{:.2}" font-family="monospace" font-size="{size}" text-anchor="{a}" fill="{}" transform="rotate(-90 {:.2} {:.2})">{}</text>"#,
                            at.0,
                            at.1,
                            hex(color),
                            at.0,
                            at.1,
                            esc(&text)
                        );
                    } else {
                        let _ = writeln!(
                            s,
                            r#"<text x="{:.2}" y="{:.2}" font-family="monospace" font-size="{size}" text-anchor="{a}" fill="{}">{}</text>"#,
                            at.0,
                            base,
                            hex(color),
                            esc(&text)
                        );
                    }
                }
            }
        }
        s.push_str("</svg>\n");
        s
    }

    /// The plot rasterized to an RGB PNG file's bytes.
    pub fn to_png(&self) -> Vec<u8> {
        let mut c = Canvas::new(W as usize, H as usize);
        for p in self.layout() {
            match p {
                Prim::Line { a, b, color, width } => c.segment(a, b, width, color),
                Prim::Circle {
                    c: ctr,
                    r,
                    color,
                    filled,
                    ..
                } => {
                    c.disc(ctr, r + 0.75, color);
                    if !filled {
                        c.disc(ctr, r - 0.75, [255, 255, 255]);
                    }
                }
                Prim::Triangle {
                    c: ctr, r, color, ..
                } => c.triangle(ctr, r, color),
                Prim::Text {
                    at,
                    text,
                    scale,
                    anchor,
                    vertical,
                    color,
                } => c.text(at, &text, scale, anchor, vertical, color),
            }
        }
        c.encode()
    }
}

/// Greedy word wrap to lines of at most `n` characters (a longer word is cut).
fn wrap(text: &str, n: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        if !cur.is_empty() && cur.chars().count() + 1 + word.chars().count() > n {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    lines.push(cur);
    lines
        .into_iter()
        .map(|l| l.chars().take(n.max(1)).collect())
        .collect()
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A white RGB raster with coverage-blended drawing.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[f64; 3]>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Canvas {
            w,
            h,
            px: vec![[255.0; 3]; w * h],
        }
    }

    fn blend(&mut self, x: i64, y: i64, color: [u8; 3], cov: f64) {
        if cov <= 0.0 || x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
            return;
        }
        let p = &mut self.px[y as usize * self.w + x as usize];
        let a = cov.min(1.0);
        for k in 0..3 {
            p[k] = p[k] * (1.0 - a) + color[k] as f64 * a;
        }
    }

    /// Segment of the given width: pixel coverage from the distance of the
    /// pixel centre to the segment (a one-pixel linear ramp at the edge).
    fn segment(&mut self, a: (f64, f64), b: (f64, f64), width: f64, color: [u8; 3]) {
        let hw = width / 2.0;
        let (minx, maxx) = (a.0.min(b.0) - hw - 1.0, a.0.max(b.0) + hw + 1.0);
        let (miny, maxy) = (a.1.min(b.1) - hw - 1.0, a.1.max(b.1) + hw + 1.0);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = dx * dx + dy * dy;
        for y in miny.floor() as i64..=maxy.ceil() as i64 {
            for x in minx.floor() as i64..=maxx.ceil() as i64 {
                let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                let t = if len2 > 0.0 {
                    (((cx - a.0) * dx + (cy - a.1) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d = (cx - a.0 - t * dx).hypot(cy - a.1 - t * dy);
                self.blend(x, y, color, (hw + 0.5 - d).clamp(0.0, 1.0));
            }
        }
    }

    fn disc(&mut self, c: (f64, f64), r: f64, color: [u8; 3]) {
        for y in (c.1 - r - 1.0).floor() as i64..=(c.1 + r + 1.0).ceil() as i64 {
            for x in (c.0 - r - 1.0).floor() as i64..=(c.0 + r + 1.0).ceil() as i64 {
                let d = (x as f64 + 0.5 - c.0).hypot(y as f64 + 0.5 - c.1);
                self.blend(x, y, color, (r + 0.5 - d).clamp(0.0, 1.0));
            }
        }
    }

    fn triangle(&mut self, c: (f64, f64), r: f64, color: [u8; 3]) {
        // Upward triangle: apex (c.x, c.y − r), base at c.y + 0.8r, half-width r.
        let (top, base) = (c.1 - r, c.1 + 0.8 * r);
        for y in top.floor() as i64..=base.ceil() as i64 {
            let cy = y as f64 + 0.5;
            if cy < top || cy > base {
                continue;
            }
            let half = r * (cy - top) / (base - top);
            for x in (c.0 - r - 1.0).floor() as i64..=(c.0 + r + 1.0).ceil() as i64 {
                let cx = x as f64 + 0.5;
                self.blend(x, y, color, (half + 0.5 - (cx - c.0).abs()).clamp(0.0, 1.0));
            }
        }
    }

    fn text(
        &mut self,
        at: (f64, f64),
        text: &str,
        scale: u32,
        anchor: Anchor,
        vertical: bool,
        color: [u8; 3],
    ) {
        let glyph = 8 * scale as i64;
        let width = glyph * text.chars().count() as i64;
        let shift = match anchor {
            Anchor::Start => 0,
            Anchor::Middle => width / 2,
            Anchor::End => width,
        };
        let (ox, oy) = (at.0.round() as i64, at.1.round() as i64);
        for (n, ch) in text.chars().enumerate() {
            let code = ch as usize;
            let rows = if code < 128 {
                font8x8::legacy::BASIC_LEGACY[code]
            } else {
                font8x8::legacy::BASIC_LEGACY[b'?' as usize]
            };
            for (ry, bits) in rows.iter().enumerate() {
                for rx in 0..8 {
                    if bits & (1 << rx) == 0 {
                        continue;
                    }
                    for sy in 0..scale as i64 {
                        for sx in 0..scale as i64 {
                            // Glyph-local coordinates along the text (u) and down (v).
                            let u = n as i64 * glyph + rx * scale as i64 + sx - shift;
                            let v = ry as i64 * scale as i64 + sy;
                            let (x, y) = if vertical {
                                (ox + v - glyph / 2, oy - u)
                            } else {
                                (ox + u, oy + v)
                            };
                            self.blend(x, y, color, 1.0);
                        }
                    }
                }
            }
        }
    }

    fn encode(&self) -> Vec<u8> {
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, self.w as u32, self.h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().expect("PNG header to memory");
            let data: Vec<u8> = self
                .px
                .iter()
                .flat_map(|p| p.map(|v| v.round().clamp(0.0, 255.0) as u8))
                .collect();
            wr.write_image_data(&data).expect("PNG data to memory");
        }
        bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_front(p: &[(f64, f64)]) -> Vec<usize> {
        let mut f: Vec<usize> = (0..p.len())
            .filter(|&i| {
                !p[i].0.is_nan()
                    && !p[i].1.is_nan()
                    && !(0..p.len()).any(|j| {
                        j != i
                            && p[j].0 <= p[i].0
                            && p[j].1 <= p[i].1
                            && (p[j].0 < p[i].0 || p[j].1 < p[i].1)
                    })
            })
            .collect();
        f.sort_by(|&a, &b| {
            p[a].0
                .total_cmp(&p[b].0)
                .then(p[a].1.total_cmp(&p[b].1))
                .then(a.cmp(&b))
        });
        f
    }

    proptest! {
        #[test]
        fn front_matches_brute_force(raw in proptest::collection::vec((0u8..12, 0u8..12), 0..60)) {
            // Small integer grids make ties (equal x, equal y, duplicates) common.
            let p: Vec<(f64, f64)> = raw.iter().map(|(a, b)| (*a as f64, *b as f64)).collect();
            prop_assert_eq!(pareto_front(&p), brute_front(&p));
        }

        #[test]
        fn front_matches_brute_force_reals(p in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0), 0..80)) {
            prop_assert_eq!(pareto_front(&p), brute_front(&p));
        }
    }

    #[test]
    fn front_skips_nan_and_keeps_duplicates() {
        let p = [
            (1.0, 5.0),
            (f64::NAN, 0.0),
            (2.0, 1.0),
            (2.0, 1.0),
            (3.0, 3.0),
        ];
        assert_eq!(pareto_front(&p), vec![0, 2, 3]);
    }

    fn sample() -> Scatter {
        Scatter {
            title: "error vs time".into(),
            x_label: "ms per frame".into(),
            y_label: "mean FLIP".into(),
            series: vec![
                Series {
                    name: "relief".into(),
                    color: [31, 119, 180],
                    points: vec![
                        Point {
                            x: 1.0,
                            y: 0.1,
                            label: "a<b".into(),
                        },
                        Point {
                            x: 10.0,
                            y: 0.01,
                            label: "b".into(),
                        },
                        Point {
                            x: 20.0,
                            y: 0.05,
                            label: "c".into(),
                        },
                    ],
                },
                Series {
                    name: "zones".into(),
                    color: [44, 160, 44],
                    points: vec![Point {
                        x: 0.5,
                        y: 0.0,
                        label: "z".into(),
                    }],
                },
            ],
        }
    }

    #[test]
    fn svg_is_well_formed_and_escaped() {
        let s = sample().to_svg();
        assert!(s.starts_with("<svg"));
        assert!(s.trim_end().ends_with("</svg>"));
        assert!(s.contains("a&lt;b"));
        assert_eq!(s.matches("<circle").count(), s.matches("</circle>").count());
        // Two dominated/front circles + one legend circle per series, one triangle for y = 0.
        assert_eq!(s.matches("<polygon").count(), 1);
    }

    #[test]
    fn png_decodes_and_has_ink() {
        let bytes = sample().to_png();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (W as u32, H as u32));
        // Some pixel carries the relief colour (a front point), and the image is mostly white.
        let px: Vec<&[u8]> = buf.chunks(3).collect();
        assert!(px.iter().any(|p| *p == [31, 119, 180]));
        let white = px.iter().filter(|p| **p == [255, 255, 255]).count();
        assert!(white > px.len() / 2);
    }

    #[test]
    fn axis_snaps_to_1_2_5_and_wraps_labels() {
        let a = LogAxis::fit([0.013, 0.13].into_iter());
        assert!((10f64.powf(a.lo) - 0.01).abs() < 1e-12 && (10f64.powf(a.hi) - 0.2).abs() < 1e-12);
        let t = a.ticks();
        assert_eq!(t.first(), Some(&(-2, 1, true)));
        assert_eq!(t.last(), Some(&(-1, 2, true)));
        let one = LogAxis::fit([3.0].into_iter());
        assert!(one.hi > one.lo);
        assert_eq!(wrap("aa bb cc", 5), vec!["aa bb", "cc"]);
        assert_eq!(wrap("abcdefgh", 3), vec!["abc"]);
    }

    #[test]
    fn same_plot_same_bytes() {
        assert_eq!(sample().to_png(), sample().to_png());
        assert_eq!(sample().to_svg(), sample().to_svg());
    }
}
