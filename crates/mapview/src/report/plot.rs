//! Log–log scatter plots with each series' Pareto front, as SVG and PNG,
//! drawn with [`plotters`].
//!
//! One drawing routine lays a plot out on a plotters backend: the SVG backend
//! for `*.svg` (plus an invisible hover layer giving each point's setting as a
//! tooltip) and the bitmap backend, into an RGB buffer encoded with `png`, for
//! `*.png`, so both files show the same plot. Text is set in DejaVu Sans, read
//! at run time from [`FONT_PATH`] (Debian's `fonts-dejavu-core`) or from the
//! file named by the environment variable [`FONT_ENV`]; the SVG names the
//! family, with `sans-serif` as the fallback. The PNG's text is rasterized by
//! a small backend adapter (`PngText`) with `ab_glyph`, placed by the SVG
//! backend's rules, because plotters' own `ab_glyph` text drawing misplaces
//! glyphs.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One point of a series.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Cost (x), plotted on a log axis; non-positive values are drawn on the
    /// left edge (as a triangle), a point with a NaN or infinite coordinate is
    /// left out.
    pub x: f64,
    /// Error (y), plotted on a log axis; non-positive values are drawn on the
    /// bottom edge (as a triangle), a point with a NaN or infinite coordinate
    /// is left out.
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

/// The font file read when [`FONT_ENV`] is unset (package `fonts-dejavu-core`).
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Environment variable naming another TrueType/OpenType font file for the plots.
pub const FONT_ENV: &str = "MAPVIEW_PLOT_FONT";

/// The family name the font is registered under; the SVG files name it as is,
/// so a viewer without DejaVu Sans falls back to its sans-serif font.
const FAMILY: &str = "DejaVu Sans, sans-serif";

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The font file could not be read.
    #[error(
        "plot font {}: {source} (install fonts-dejavu-core, or set {FONT_ENV} to a TrueType font file)",
        path.display()
    )]
    FontMissing {
        /// The font file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The font file is not a font.
    #[error("plot font {}: not a TrueType/OpenType font", path.display())]
    FontInvalid {
        /// The font file.
        path: PathBuf,
    },
    /// plotters or the PNG encoder failed.
    #[error("plot: {0}")]
    Draw(String),
}

fn draw_err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// The font file the plots use: [`FONT_ENV`] if set and not empty, else [`FONT_PATH`].
pub fn font_path() -> PathBuf {
    std::env::var_os(FONT_ENV)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(FONT_PATH))
}

fn read_font(path: &Path) -> Result<Vec<u8>, PlotError> {
    std::fs::read(path).map_err(|source| PlotError::FontMissing {
        path: path.to_path_buf(),
        source,
    })
}

/// Loads the plot font ([`font_path`]) into plotters' font table, once per
/// process. Drawing calls it; the report calls it before its sweep so that a
/// missing font fails at once.
pub fn ensure_font() -> Result<(), PlotError> {
    font().map(|_| ())
}

/// The plot font, registered with plotters (see [`ensure_font`]).
fn font() -> Result<ab_glyph::FontRef<'static>, PlotError> {
    static FONT: Mutex<Option<ab_glyph::FontRef<'static>>> = Mutex::new(None);
    let mut font = FONT.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(f) = &*font {
        return Ok(f.clone());
    }
    let path = font_path();
    let bytes = read_font(&path)?;
    if ab_glyph::FontRef::try_from_slice(&bytes).is_err() {
        return Err(PlotError::FontInvalid { path });
    }
    // plotters keeps registered fonts for the life of the process.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    let invalid = || PlotError::FontInvalid { path: path.clone() };
    let f = ab_glyph::FontRef::try_from_slice(bytes).map_err(|_| invalid())?;
    plotters::style::register_font(FAMILY, FontStyle::Normal, bytes).map_err(|_| invalid())?;
    *font = Some(f.clone());
    Ok(f)
}

const W: u32 = 960;
const H: u32 = 600;
/// Width of the legend column right of the plot.
const LEGEND_W: u32 = 230;
/// Margins of the chart (left of the y label, right of the plot) and the
/// width of the y axis' label area.
const MARGIN_LEFT: u32 = 6;
const MARGIN_RIGHT: u32 = 16;
const Y_LABEL_AREA: u32 = 72;
/// The plot's width in pixels: what the x label is wrapped to.
const PLOT_W: u32 = W - LEGEND_W - MARGIN_LEFT - MARGIN_RIGHT - Y_LABEL_AREA;
const GRID_BOLD: RGBColor = RGBColor(215, 215, 215);
const GRID_LIGHT: RGBColor = RGBColor(238, 238, 238);
const INK: RGBColor = RGBColor(30, 30, 30);

fn text_style(size: f64) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&INK)
}

/// A log axis from `10^lo` to `10^hi`, both snapped outwards to 1, 2 or 5
/// times a power of ten.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LogAxis {
    lo: f64,
    hi: f64,
}

impl LogAxis {
    /// The axis over the positive finite values (1 to 10 when there are none).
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

    /// The axis' value range.
    fn range(&self) -> std::ops::Range<f64> {
        10f64.powf(self.lo)..10f64.powf(self.hi)
    }

    /// Tick values `m·10^e` inside the axis, with whether each gets a label:
    /// every decade, and 2 and 5 times one when the axis spans at most two decades.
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

    /// The tick values, the labelled ones only or all of them.
    fn tick_values(&self, labelled_only: bool) -> Vec<f64> {
        self.ticks()
            .into_iter()
            .filter(|t| t.2 || !labelled_only)
            .map(|(e, m, _)| m as f64 * 10f64.powi(e))
            .collect()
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

/// The label of a tick value `m·10^e` (as made by [`LogAxis::tick_values`]).
fn tick_text(v: f64) -> String {
    let e = (v.log10() + 1e-9).floor() as i32;
    let m = (v / 10f64.powi(e)).round() as u32;
    tick_label(e, m)
}

/// Greedy word wrap into lines at most `width` pixels wide as `measure`s them
/// (a longer word stays on a line of its own).
fn wrap(text: &str, width: u32, measure: impl Fn(&str) -> u32) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        if !cur.is_empty() && measure(&format!("{cur} {word}")) > width {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    lines.push(cur);
    lines
}

/// A point's position and tooltip in pixels, for the SVG hover layer.
struct Hover {
    at: (i32, i32),
    text: String,
}

impl Scatter {
    /// Draws the plot on `root` (`W`×`H`); returns where the points went.
    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> Result<Vec<Hover>, PlotError> {
        ensure_font()?;
        // Points with a NaN or infinite coordinate are left out everywhere.
        let series: Vec<(&Series, Vec<&Point>)> = self
            .series
            .iter()
            .map(|s| {
                let finite = s
                    .points
                    .iter()
                    .filter(|p| p.x.is_finite() && p.y.is_finite())
                    .collect();
                (s, finite)
            })
            .collect();
        let all = || series.iter().flat_map(|(_, p)| p.iter());
        let xs = LogAxis::fit(all().map(|p| p.x));
        let ys = LogAxis::fit(all().map(|p| p.y));
        let (xr, yr) = (xs.range(), ys.range());

        root.fill(&WHITE).map_err(draw_err)?;
        let body = root
            .titled(&self.title, text_style(22.0))
            .map_err(draw_err)?;
        let (plot_area, legend_area) = body.split_horizontally(W - LEGEND_W);

        // The x label, wrapped to the plot's width, is drawn below the tick labels.
        let label_style = text_style(14.0);
        let measure = |t: &str| {
            root.estimate_text_size(t, &label_style)
                .map(|(w, _)| w)
                .unwrap_or(u32::MAX)
        };
        let x_lines = wrap(&self.x_label, PLOT_W, measure);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin_top(8)
            .margin_left(MARGIN_LEFT)
            .margin_right(MARGIN_RIGHT)
            .x_label_area_size(28 + 18 * x_lines.len() as u32)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(
                xr.clone()
                    .log_scale()
                    .with_key_points(xs.tick_values(true))
                    .with_light_points(xs.tick_values(false)),
                yr.clone()
                    .log_scale()
                    .with_key_points(ys.tick_values(true))
                    .with_light_points(ys.tick_values(false)),
            )
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_label_formatter(&|v| tick_text(*v))
            .y_label_formatter(&|v| tick_text(*v))
            .label_style(text_style(13.0))
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .axis_style(INK)
            .y_desc(self.y_label.as_str())
            .axis_desc_style(label_style.clone())
            .draw()
            .map_err(draw_err)?;
        chart
            .plotting_area()
            .draw(&Rectangle::new(
                [(xr.start, yr.start), (xr.end, yr.end)],
                INK.stroke_width(1),
            ))
            .map_err(draw_err)?;
        let (px, py) = chart.plotting_area().get_pixel_range();
        debug_assert_eq!(px.len() as u32, PLOT_W);
        for (k, line) in x_lines.iter().enumerate() {
            root.draw(&Text::new(
                line.as_str(),
                ((px.start + px.end) / 2, py.end + 26 + 18 * k as i32),
                label_style.pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(draw_err)?;
        }

        // Series: each front as a staircase (its attainable region), then the
        // points: filled on the front, hollow when dominated, a triangle on the
        // axis edge for a zero (or negative) coordinate.
        let on_axis = |p: &Point| {
            (
                if p.x > 0.0 { p.x } else { xr.start },
                if p.y > 0.0 { p.y } else { yr.start },
            )
        };
        let mut hovers = Vec::new();
        let mut any_edge = false;
        for (s, points) in &series {
            let color = RGBColor(s.color[0], s.color[1], s.color[2]);
            let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.x, p.y)).collect();
            let front = pareto_front(&xy);
            let mut stair = Vec::new();
            for (k, &i) in front.iter().enumerate() {
                let (x, y) = on_axis(points[i]);
                if k > 0 {
                    let (_, prev_y) = on_axis(points[front[k - 1]]);
                    stair.push((x, prev_y));
                }
                stair.push((x, y));
            }
            chart
                .draw_series(LineSeries::new(stair, color.stroke_width(2)))
                .map_err(draw_err)?;
            let on_front: HashSet<usize> = front.iter().copied().collect();
            let area = chart.plotting_area();
            for (i, p) in points.iter().enumerate() {
                let c = on_axis(p);
                if p.x <= 0.0 || p.y <= 0.0 {
                    any_edge = true;
                    area.draw(&TriangleMarker::new(c, 6, color.filled()))
                } else if on_front.contains(&i) {
                    area.draw(&Circle::new(c, 5, color.filled()))
                } else {
                    area.draw(
                        &(EmptyElement::at(c)
                            + Circle::new((0, 0), 4, WHITE.filled())
                            + Circle::new((0, 0), 4, color.stroke_width(2))),
                    )
                }
                .map_err(draw_err)?;
                hovers.push(Hover {
                    at: chart.backend_coord(&c),
                    text: format!("{}: {}", s.name, p.label),
                });
            }
        }

        // Legend: one entry per series, then what the marks mean.
        let mut entries: Vec<(Mark, &str)> = series
            .iter()
            .map(|(s, _)| {
                (
                    Mark::Dot(RGBColor(s.color[0], s.color[1], s.color[2])),
                    s.name.as_str(),
                )
            })
            .collect();
        entries.push((Mark::Front, "Pareto front"));
        entries.push((Mark::Hollow, "dominated"));
        if any_edge {
            entries.push((Mark::Triangle, "0 (drawn on the axis)"));
        }
        let mut y = 24;
        for (k, (mark, text)) in entries.into_iter().enumerate() {
            if k == series.len() {
                y += 12;
            }
            legend_entry(&legend_area, y, mark, text).map_err(draw_err)?;
            y += 22;
        }
        root.present().map_err(draw_err)?;
        Ok(hovers)
    }

    /// The plot as an SVG document; each point carries its setting as a tooltip.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        let mut svg = String::new();
        let hovers = self.draw(SVGBackend::with_string(&mut svg, (W, H)).into_drawing_area())?;
        // An invisible circle over each point, after everything drawn, so that
        // pointing at a point shows what it is.
        let mut layer = String::from("<g fill=\"#000\" fill-opacity=\"0\">\n");
        for h in &hovers {
            let _ = writeln!(
                layer,
                r#"<circle cx="{}" cy="{}" r="6"><title>{}</title></circle>"#,
                h.at.0,
                h.at.1,
                esc(&h.text)
            );
        }
        layer.push_str("</g>\n");
        let end = svg
            .rfind("</svg>")
            .ok_or_else(|| PlotError::Draw("SVG backend wrote no </svg>".into()))?;
        svg.insert_str(end, &layer);
        Ok(svg)
    }

    /// The plot rasterized to an RGB PNG file's bytes.
    pub fn to_png(&self) -> Result<Vec<u8>, PlotError> {
        let mut rgb = vec![0u8; W as usize * H as usize * 3];
        let backend = PngText {
            inner: BitMapBackend::with_buffer(&mut rgb, (W, H)),
            font: font()?,
        };
        self.draw(backend.into_drawing_area())?;
        let mut bytes = Vec::new();
        let mut enc = png::Encoder::new(&mut bytes, W, H);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(draw_err)?;
        wr.write_image_data(&rgb).map_err(draw_err)?;
        wr.finish().map_err(draw_err)?;
        Ok(bytes)
    }
}

/// A legend entry's mark.
#[derive(Debug, Clone, Copy)]
enum Mark {
    /// A series: a filled dot in its colour.
    Dot(RGBColor),
    /// A front: a line through a filled dot.
    Front,
    /// A dominated point: a hollow circle.
    Hollow,
    /// A point with a zero coordinate: a triangle.
    Triangle,
}

/// Draws one legend line, its mark centred at (16, `y`) of `area`.
fn legend_entry<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    y: i32,
    mark: Mark,
    text: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let c = (16, y);
    match mark {
        Mark::Dot(color) => area.draw(&Circle::new(c, 4, color.filled()))?,
        Mark::Front => {
            area.draw(&PathElement::new(
                vec![(6, y), (26, y)],
                INK.stroke_width(2),
            ))?;
            area.draw(&Circle::new(c, 5, INK.filled()))?;
        }
        Mark::Hollow => {
            area.draw(&Circle::new(c, 4, WHITE.filled()))?;
            area.draw(&Circle::new(c, 4, INK.stroke_width(2)))?;
        }
        Mark::Triangle => area.draw(&TriangleMarker::new(c, 6, INK.filled()))?,
    }
    area.draw(&Text::new(
        text,
        (34, y),
        text_style(14.0).pos(Pos::new(HPos::Left, VPos::Center)),
    ))
}

/// The PNG writer's backend adapter (its own module: `plotters_backend`'s
/// style traits clash with plotters' `Color` methods).
mod png_text {
    use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
    use plotters::prelude::DrawingBackend;
    use plotters_backend::text_anchor::{HPos, VPos};
    use plotters_backend::{
        BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
    };

    /// A bitmap backend whose text is set with `ab_glyph` by the SVG backend's
    /// rules, so that the PNG shows its text where the SVG does.
    ///
    /// plotters' own `ab_glyph` text drawing places each glyph's bounding box
    /// at the pen position (dropping its left side bearing, which spreads
    /// "ll" and "0.6" apart), scales fonts by their height rather than the em
    /// the SVG backend writes (`font-size` = size / 1.24), and puts the
    /// baseline half a size below the anchor. Here a text of size `s` is set at
    /// em = s / 1.24 with the pen advancing by advance widths and kerning, and
    /// the baseline 0.76 em below a top anchor, 0.5 ex below a centred one and
    /// 0.5 ex above a bottom one, as in the SVG. Text layout (label areas, the
    /// title's height, wrapping) still uses plotters' estimates for both
    /// files. Everything but text is passed through.
    pub(super) struct PngText<DB> {
        pub(super) inner: DB,
        pub(super) font: FontRef<'static>,
    }

    impl<DB: DrawingBackend> DrawingBackend for PngText<DB> {
        type ErrorType = DB::ErrorType;

        fn get_size(&self) -> (u32, u32) {
            self.inner.get_size()
        }
        fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.ensure_prepared()
        }
        fn present(&mut self) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.present()
        }
        fn draw_pixel(
            &mut self,
            point: BackendCoord,
            color: BackendColor,
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.draw_pixel(point, color)
        }
        fn draw_line<S: BackendStyle>(
            &mut self,
            from: BackendCoord,
            to: BackendCoord,
            style: &S,
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.draw_line(from, to, style)
        }
        fn draw_rect<S: BackendStyle>(
            &mut self,
            upper_left: BackendCoord,
            bottom_right: BackendCoord,
            style: &S,
            fill: bool,
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.draw_rect(upper_left, bottom_right, style, fill)
        }
        fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
            &mut self,
            path: I,
            style: &S,
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.draw_path(path, style)
        }
        fn draw_circle<S: BackendStyle>(
            &mut self,
            center: BackendCoord,
            radius: u32,
            style: &S,
            fill: bool,
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.draw_circle(center, radius, style, fill)
        }
        fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
            &mut self,
            vert: I,
            style: &S,
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.fill_polygon(vert, style)
        }
        fn draw_text<S: BackendTextStyle>(
            &mut self,
            text: &str,
            style: &S,
            pos: BackendCoord,
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            let color = style.color();
            if color.alpha == 0.0 {
                return Ok(());
            }
            let em = (style.size() / 1.24) as f32;
            let upem = self.font.units_per_em().unwrap_or(2048.0);
            let scale = PxScale::from(em * self.font.height_unscaled() / upem);
            let sf = self.font.as_scaled(scale);
            // Pen positions along the baseline, from the text's start.
            let mut glyphs = Vec::new();
            let mut x = 0f32;
            let mut prev = None;
            for ch in text.chars() {
                let id = sf.glyph_id(ch);
                if let Some(p) = prev {
                    x += sf.kern(p, id);
                }
                glyphs.push(id.with_scale_and_position(scale, point(x, 0.0)));
                x += sf.h_advance(id);
                prev = Some(id);
            }
            let ex = sf
                .outline_glyph(sf.scaled_glyph('x'))
                .map_or(0.5 * em, |g| -g.px_bounds().min.y);
            let dx = match style.anchor().h_pos {
                HPos::Left => 0.0,
                HPos::Center => -x / 2.0,
                HPos::Right => -x,
            };
            let dy = match style.anchor().v_pos {
                VPos::Top => 0.76 * em,
                VPos::Center => 0.5 * ex,
                VPos::Bottom => -0.5 * ex,
            };
            let (dx, dy) = (dx.round() as i32, dy.round() as i32);
            let trans = style.transform();
            let (w, h) = self.inner.get_size();
            for g in glyphs {
                let Some(outline) = self.font.outline_glyph(g) else {
                    continue; // a space
                };
                let min = outline.px_bounds().min;
                let (gx, gy) = (min.x as i32 + dx, min.y as i32 + dy);
                let mut result = Ok(());
                outline.draw(|px, py, coverage| {
                    if result.is_err() || coverage <= 0.0 {
                        return;
                    }
                    let (tx, ty) = trans.transform(gx + px as i32, gy + py as i32);
                    let (x, y) = (pos.0 + tx, pos.1 + ty);
                    if x >= 0 && y >= 0 && x < w as i32 && y < h as i32 {
                        result = self.inner.draw_pixel(
                            (x, y),
                            BackendColor {
                                alpha: color.alpha * f64::from(coverage.min(1.0)),
                                rgb: color.rgb,
                            },
                        );
                    }
                });
                result?;
            }
            Ok(())
        }
        fn estimate_text_size<S: BackendTextStyle>(
            &self,
            text: &str,
            style: &S,
        ) -> Result<(u32, u32), DrawingErrorKind<DB::ErrorType>> {
            self.inner.estimate_text_size(text, style)
        }
        fn blit_bitmap(
            &mut self,
            pos: BackendCoord,
            size: (u32, u32),
            src: &[u8],
        ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
            self.inner.blit_bitmap(pos, size, src)
        }
    }
}
use png_text::PngText;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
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

    fn pt(x: f64, y: f64, label: &str) -> Point {
        Point {
            x,
            y,
            label: label.into(),
        }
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
                        pt(1.0, 0.1, "a<b"),
                        pt(10.0, 0.01, "b"),
                        pt(20.0, 0.05, "c"),
                    ],
                },
                Series {
                    name: "zones".into(),
                    color: [44, 160, 44],
                    points: vec![pt(0.5, 0.0, "z")],
                },
            ],
        }
    }

    /// Decoded RGB pixels of a PNG, with its size.
    fn decode(bytes: &[u8]) -> ((u32, u32), Vec<[u8; 3]>) {
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        let px = buf[..info.buffer_size()]
            .chunks(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        ((info.width, info.height), px)
    }

    /// The contents of the SVG's `<text>` elements.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .map(|t| {
                let body = &t[t.find('>').unwrap() + 1..];
                body[..body.find("</text>").unwrap()].trim().to_string()
            })
            .collect()
    }

    #[test]
    fn svg_shows_title_axis_labels_ticks_legend_and_tooltips() {
        let s = sample().to_svg().unwrap();
        assert!(s.starts_with("<svg"), "{}", &s[..60]);
        assert!(s.trim_end().ends_with("</svg>"));
        assert!(s.contains("DejaVu Sans"));
        let t = texts(&s);
        for want in [
            "error vs time",
            "ms per frame",
            "mean FLIP",
            "relief",
            "zones",
            "Pareto front",
            "dominated",
            "0 (drawn on the axis)",
        ] {
            assert!(t.iter().any(|x| x == want), "no text {want:?} in {t:?}");
        }
        // Both axes span under two decades: 1-2-5 ticks are labelled.
        for tick in [
            "0.5", "1", "2", "5", "10", "20", "0.01", "0.02", "0.05", "0.1",
        ] {
            assert!(t.iter().any(|x| x == tick), "no tick {tick:?} in {t:?}");
        }
        // One tooltip per point, escaped.
        assert_eq!(s.matches("<title>").count(), 4);
        assert!(s.contains("<title>relief: a&lt;b</title>"));
        assert!(s.contains("<title>zones: z</title>"));
    }

    #[test]
    fn long_x_label_wraps_inside_the_plot_width() {
        let mut sc = sample();
        sc.x_label = (0..30)
            .map(|k| format!("word{k:02}"))
            .collect::<Vec<_>>()
            .join(" ");
        let t = texts(&sc.to_svg().unwrap());
        let lines: Vec<&String> = t.iter().filter(|x| x.starts_with("word")).collect();
        assert!(lines.len() >= 2, "{lines:?}");
        assert_eq!(
            lines
                .iter()
                .map(|l| l.as_str())
                .collect::<Vec<_>>()
                .join(" "),
            sc.x_label
        );
        let font = (FAMILY, 14.0).into_font();
        for l in lines {
            assert!(
                font.box_size(l).unwrap().0 <= PLOT_W,
                "{l} wider than {PLOT_W}"
            );
        }
    }

    #[test]
    fn png_has_the_size_the_colours_and_text() {
        let ((w, h), px) = decode(&sample().to_png().unwrap());
        assert_eq!((w, h), (W, H));
        // Filled front points carry the exact series colours.
        assert!(px.contains(&[31, 119, 180]));
        assert!(px.contains(&[44, 160, 44]));
        let white = px.iter().filter(|p| **p == [255, 255, 255]).count();
        assert!(white > px.len() / 2, "{white} white of {}", px.len());
        // The title is drawn, centred: dark pixels in the top band.
        let dark = |i: usize| px[i].iter().all(|&c| c < 120);
        let title: Vec<usize> = (0..30 * w as usize).filter(|&i| dark(i)).collect();
        assert!(
            title.len() > 50,
            "{} dark pixels in the title band",
            title.len()
        );
        let (l, r) = title.iter().fold((u32::MAX, 0), |(l, r), &i| {
            (l.min(i as u32 % w), r.max(i as u32 % w))
        });
        assert!((l + r).abs_diff(W) <= 4, "title spans x {l}..{r}");
        // No text (nor anything else) touches the image's border.
        let (wu, hu) = (w as usize, h as usize);
        for (i, p) in px.iter().enumerate() {
            let (x, y) = (i % wu, i / wu);
            if x < 2 || y < 2 || x >= wu - 2 || y >= hu - 2 {
                assert_eq!(*p, [255, 255, 255], "ink at the border ({x}, {y})");
            }
        }
    }

    #[test]
    fn empty_and_single_point_plots_are_drawn() {
        let mut none = sample();
        none.series.clear();
        let mut empty = sample();
        empty.series.truncate(1);
        empty.series[0].points.clear();
        let mut one = sample();
        one.series.truncate(1);
        one.series[0].points.truncate(1);
        for sc in [&none, &empty, &one] {
            let s = sc.to_svg().unwrap();
            assert!(texts(&s).iter().any(|x| x == "error vs time"));
            let ((w, h), _) = decode(&sc.to_png().unwrap());
            assert_eq!((w, h), (W, H));
        }
        assert_eq!(one.to_svg().unwrap().matches("<title>").count(), 1);
        assert_eq!(none.to_svg().unwrap().matches("<title>").count(), 0);
    }

    #[test]
    fn non_finite_points_are_left_out() {
        let mut sc = sample();
        sc.series[0].points.extend([
            pt(f64::NAN, 0.03, "nan x"),
            pt(3.0, f64::NAN, "nan y"),
            pt(f64::INFINITY, 0.03, "inf x"),
            pt(3.0, f64::NEG_INFINITY, "-inf y"),
            pt(1e30, 1e-30, "huge"),
        ]);
        // The finite outlier stretches the axes; the others change nothing.
        sc.series[0].points.pop();
        assert_eq!(sc.to_svg().unwrap(), sample().to_svg().unwrap());
        assert_eq!(sc.to_png().unwrap(), sample().to_png().unwrap());
        sc.series[0].points.push(pt(1e30, 1e-30, "huge"));
        assert_ne!(sc.to_svg().unwrap(), sample().to_svg().unwrap());
    }

    #[test]
    fn zero_coordinates_are_triangles_on_the_axis() {
        let with = sample().to_svg().unwrap();
        let mut sc = sample();
        sc.series[1].points[0].y = 0.02;
        let without = sc.to_svg().unwrap();
        // The point's triangle and the legend's.
        assert_eq!(with.matches("<polygon").count(), 2);
        assert_eq!(without.matches("<polygon").count(), 0);
        assert!(!texts(&without).iter().any(|x| x == "0 (drawn on the axis)"));
    }

    #[test]
    fn axis_snaps_to_1_2_5_and_labels_ticks() {
        let a = LogAxis::fit([0.013, 0.13].into_iter());
        assert!((10f64.powf(a.lo) - 0.01).abs() < 1e-12 && (10f64.powf(a.hi) - 0.2).abs() < 1e-12);
        let t = a.ticks();
        assert_eq!(t.first(), Some(&(-2, 1, true)));
        assert_eq!(t.last(), Some(&(-1, 2, true)));
        assert_eq!(
            a.tick_values(true)
                .into_iter()
                .map(tick_text)
                .collect::<Vec<_>>(),
            ["0.01", "0.02", "0.05", "0.1", "0.2"]
        );
        // Wide axes label the decades only.
        let wide = LogAxis::fit([0.5, 3e6].into_iter());
        assert_eq!(
            wide.tick_values(true)
                .into_iter()
                .map(tick_text)
                .collect::<Vec<_>>(),
            ["1", "10", "100", "1000", "10000", "1e5", "1e6"]
        );
        assert_eq!(wide.tick_values(false).len(), 5 + 6 * 9 + 5);
        let one = LogAxis::fit([3.0].into_iter());
        assert!(one.hi > one.lo);
        assert_eq!(
            LogAxis::fit(std::iter::empty()),
            LogAxis { lo: 0.0, hi: 1.0 }
        );
        let len = |t: &str| t.len() as u32;
        assert_eq!(wrap("aa bb cc", 5, len), vec!["aa bb", "cc"]);
        assert_eq!(wrap("abcdefgh ij", 3, len), vec!["abcdefgh", "ij"]);
    }

    #[test]
    fn same_plot_same_bytes() {
        if let Some(d) = std::env::var_os("PLOT_DEBUG_DIR") {
            let d = std::path::PathBuf::from(d);
            std::fs::write(d.join("sample.png"), sample().to_png().unwrap()).unwrap();
            std::fs::write(d.join("sample.svg"), sample().to_svg().unwrap()).unwrap();
        }
        assert_eq!(sample().to_png().unwrap(), sample().to_png().unwrap());
        assert_eq!(sample().to_svg().unwrap(), sample().to_svg().unwrap());
    }

    #[test]
    fn a_missing_font_is_named_with_the_fix() {
        let e = read_font(Path::new("/nonexistent/NoSuchFont.ttf")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("/nonexistent/NoSuchFont.ttf"), "{msg}");
        assert!(
            msg.contains("fonts-dejavu-core") && msg.contains(FONT_ENV),
            "{msg}"
        );
        assert!(matches!(e, PlotError::FontMissing { .. }));
    }
}
