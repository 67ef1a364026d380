//! LDR-ꟻLIP, the perceptual image difference of Andersson et al. 2020,
//! "FLIP: A Difference Evaluator for Alternating Images" (HPG 2020).
//!
//! This is a re-implementation from the paper and NVIDIA's reference Python
//! code (`flip.py`, version 1.0): same colour spaces, constants, filters,
//! boundary handling (symmetric reflection, as `scipy.signal.convolve2d(...,
//! boundary='symm')`) and error redistribution. The only deviation is
//! arithmetic: the 2-D filters are applied as sums of separable passes, which
//! is the same convolution up to floating-point rounding (each filter is a
//! Gaussian or a sum of two Gaussians, or a Gaussian derivative, all products
//! of a function of x and a function of y; the reference's normalization of
//! positive/negative weights keeps that product form, see `feature_kernels`).
//!
//! Pipeline (per pixel, sRGB inputs in [0, 1]):
//! 1. sRGB → linear RGB → XYZ → YCxCz (opponent space, D65 white).
//! 2. Colour: filter Y, Cx, Cz with the contrast sensitivity functions
//!    (sums of Gaussians in visual degrees), back to linear RGB, clamp to
//!    [0, 1], → CIELAB → Hunt adjustment (a, b scaled by 0.01·L) → HyAB
//!    distance `|ΔL| + ‖(Δa, Δb)‖`, raised to `q_c = 0.7` and redistributed
//!    into [0, 1] with `p_c = 0.4`, `p_t = 0.95` against `c_max` (the
//!    distance between Hunt-adjusted green and blue).
//! 3. Features: on the unfiltered Y normalized to [0, 1] (`(Y + 16)/116`),
//!    edge (first Gaussian derivative) and point (second derivative) detectors
//!    with σ = ½·0.082·ppd; `ΔE_f = max(|‖e_r‖ − ‖e_t‖|, |‖p_r‖ − ‖p_t‖|)`,
//!    then `(ΔE_f/√2)^{q_f}` with `q_f = 0.5`.
//! 4. `FLIP = ΔE_c^{1 − ΔE_f}`.

/// Default viewing condition of the paper: a 0.7 m wide 3840-pixel monitor
/// seen from 0.7 m, i.e. `0.7·(3840/0.7)·π/180 ≈ 67.02` pixels per degree.
pub fn default_pixels_per_degree() -> f64 {
    0.7 * (3840.0 / 0.7) * std::f64::consts::PI / 180.0
}

/// An sRGB-encoded RGB image with channel values in `[0, 1]`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width * height` sRGB triples in `[0, 1]`.
    pub pixels: Vec<[f32; 3]>,
}

#[cfg(test)]
impl RgbImage {
    /// An image filled with one colour.
    pub fn filled(width: usize, height: usize, rgb: [f32; 3]) -> Self {
        RgbImage {
            width,
            height,
            pixels: vec![rgb; width * height],
        }
    }
}

/// Result of a FLIP evaluation: the per-pixel error map and its mean.
#[derive(Debug, Clone, PartialEq)]
pub struct FlipResult {
    /// Per-pixel FLIP in `[0, 1]`, row-major.
    pub map: Vec<f32>,
    /// Mean of `map` (the number FLIP's authors report for an image pair).
    pub mean: f64,
}

/// Why two images cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FlipError {
    /// The images differ in size.
    #[error("FLIP: image sizes differ ({0}x{1} vs {2}x{3})")]
    SizeMismatch(usize, usize, usize, usize),
    /// An image has no pixels or its pixel count does not match its size.
    #[error("FLIP: image is empty or its pixel buffer does not match {0}x{1}")]
    BadImage(usize, usize),
    /// The pixels-per-degree parameter is not a positive finite number.
    #[error("FLIP: pixels per degree must be positive and finite, got {0}")]
    BadPixelsPerDegree(f64),
}

const QC: f64 = 0.7;
const QF: f64 = 0.5;
const PC: f64 = 0.4;
const PT: f64 = 0.95;
/// Peak-to-trough width (two standard deviations) of the human edge detector, degrees.
const FEATURE_W: f64 = 0.082;

/// D65 reference white in XYZ, as in the reference code.
const WHITE: [f64; 3] = [0.950428545, 1.0, 1.088900371];

/// linear sRGB → XYZ (D65), exact rationals of the reference code.
const RGB2XYZ: [[f64; 3]; 3] = [
    [
        10135552.0 / 24577794.0,
        8788810.0 / 24577794.0,
        4435075.0 / 24577794.0,
    ],
    [
        2613072.0 / 12288897.0,
        8788810.0 / 12288897.0,
        887015.0 / 12288897.0,
    ],
    [
        1425312.0 / 73733382.0,
        8788810.0 / 73733382.0,
        70074185.0 / 73733382.0,
    ],
];

/// LDR-FLIP of `test` against `reference` at the given pixels per degree
/// (the report reuses one [`FlipReference`] per view instead).
#[cfg(test)]
pub fn flip(
    reference: &RgbImage,
    test: &RgbImage,
    pixels_per_degree: f64,
) -> Result<FlipResult, FlipError> {
    FlipReference::new(reference, pixels_per_degree)?.compare(test)
}

fn check_image(img: &RgbImage) -> Result<(), FlipError> {
    if img.width == 0 || img.height == 0 || img.pixels.len() != img.width * img.height {
        return Err(FlipError::BadImage(img.width, img.height));
    }
    Ok(())
}

/// A reference image prepared once (filtered Lab and feature responses), to
/// compare many test images against it at the cost of one image each.
pub struct FlipReference {
    width: usize,
    height: usize,
    csf: CsfKernels,
    feat: FeatureKernels,
    prepared: Prepared,
}

impl FlipReference {
    /// Prepares `reference` for comparisons at `pixels_per_degree`.
    pub fn new(reference: &RgbImage, pixels_per_degree: f64) -> Result<Self, FlipError> {
        check_image(reference)?;
        if !(pixels_per_degree > 0.0 && pixels_per_degree.is_finite()) {
            return Err(FlipError::BadPixelsPerDegree(pixels_per_degree));
        }
        let csf = CsfKernels::new(pixels_per_degree);
        let feat = feature_kernels(pixels_per_degree);
        let prepared = Prepared::new(reference, &csf, &feat);
        Ok(FlipReference {
            width: reference.width,
            height: reference.height,
            csf,
            feat,
            prepared,
        })
    }

    /// LDR-FLIP of `test` against the prepared reference.
    pub fn compare(&self, test: &RgbImage) -> Result<FlipResult, FlipError> {
        check_image(test)?;
        let (w, h) = (self.width, self.height);
        if test.width != w || test.height != h {
            return Err(FlipError::SizeMismatch(w, h, test.width, test.height));
        }
        let prep_ref = &self.prepared;
        let prep_test = Prepared::new(test, &self.csf, &self.feat);

        let green = hunt(linrgb_to_lab([0.0, 1.0, 0.0]));
        let blue = hunt(linrgb_to_lab([0.0, 0.0, 1.0]));
        let cmax = hyab(green, blue).powf(QC);
        let pccmax = PC * cmax;

        let n = w * h;
        let mut map = Vec::with_capacity(n);
        let mut sum = 0.0f64;
        for k in 0..n {
            let de = hyab(prep_ref.lab[k], prep_test.lab[k]).powf(QC);
            // Redistribution: [0, p_c·c_max) → [0, p_t), the rest → [p_t, 1].
            let de_c = if de < pccmax {
                (PT / pccmax) * de
            } else {
                PT + ((de - pccmax) / (cmax - pccmax)) * (1.0 - PT)
            };
            let de_f_raw = (prep_ref.edge[k] - prep_test.edge[k])
                .abs()
                .max((prep_test.point[k] - prep_ref.point[k]).abs());
            let de_f = (de_f_raw / std::f64::consts::SQRT_2).powf(QF);
            let v = de_c.powf(1.0 - de_f);
            sum += v;
            map.push(v as f32);
        }
        Ok(FlipResult {
            map,
            mean: sum / n as f64,
        })
    }
}

/// Per-image quantities: Hunt-adjusted Lab of the CSF-filtered image and the
/// magnitudes of the edge and point feature responses.
struct Prepared {
    lab: Vec<[f64; 3]>,
    edge: Vec<f64>,
    point: Vec<f64>,
}

impl Prepared {
    fn new(img: &RgbImage, csf: &CsfKernels, feat: &FeatureKernels) -> Self {
        let (w, h) = (img.width, img.height);
        let n = w * h;
        let mut y = vec![0.0; n];
        let mut cx = vec![0.0; n];
        let mut cz = vec![0.0; n];
        for (k, p) in img.pixels.iter().enumerate() {
            let lin = [
                srgb_to_lin(p[0] as f64),
                srgb_to_lin(p[1] as f64),
                srgb_to_lin(p[2] as f64),
            ];
            let o = xyz_to_ycxcz(mat3(&RGB2XYZ, lin));
            y[k] = o[0];
            cx[k] = o[1];
            cz[k] = o[2];
        }
        // Colour pipeline.
        let fy = convolve_sep_sum(&y, w, h, &csf.a);
        let fcx = convolve_sep_sum(&cx, w, h, &csf.rg);
        let fcz = convolve_sep_sum(&cz, w, h, &csf.by);
        let xyz2rgb = invert3(&RGB2XYZ);
        let lab = (0..n)
            .map(|k| {
                let rgb = mat3(&xyz2rgb, ycxcz_to_xyz([fy[k], fcx[k], fcz[k]]));
                let clamped = [
                    rgb[0].clamp(0.0, 1.0),
                    rgb[1].clamp(0.0, 1.0),
                    rgb[2].clamp(0.0, 1.0),
                ];
                hunt(linrgb_to_lab(clamped))
            })
            .collect();
        // Feature pipeline on the unfiltered, normalized achromatic channel.
        let yn: Vec<f64> = y.iter().map(|v| (v + 16.0) / 116.0).collect();
        let ex = convolve_sep(&yn, w, h, &feat.edge, &feat.gauss);
        let ey = convolve_sep(&yn, w, h, &feat.gauss, &feat.edge);
        let px = convolve_sep(&yn, w, h, &feat.point, &feat.gauss);
        let py = convolve_sep(&yn, w, h, &feat.gauss, &feat.point);
        let edge = (0..n).map(|k| ex[k].hypot(ey[k])).collect();
        let point = (0..n).map(|k| px[k].hypot(py[k])).collect();
        Prepared { lab, edge, point }
    }
}

/// A separable term of a 2-D filter: `kx(x)·ky(y)` with `kx = ky = k`.
type Separable = Vec<f64>;

/// The contrast sensitivity filters of the colour pipeline. Each is a sum of
/// separable isotropic terms (already scaled so the full 2-D filter sums to 1).
struct CsfKernels {
    a: Vec<Separable>,
    rg: Vec<Separable>,
    by: Vec<Separable>,
}

impl CsfKernels {
    fn new(ppd: f64) -> Self {
        // (a1, b1, a2, b2) of the reference code; a2 = 0 terms are dropped
        // (they contribute exactly zero weight).
        const A: (f64, f64, f64, f64) = (1.0, 0.0047, 0.0, 1e-5);
        const RG: (f64, f64, f64, f64) = (1.0, 0.0053, 0.0, 1e-5);
        const BY: (f64, f64, f64, f64) = (34.1, 0.04, 13.5, 0.025);
        let max_b = [A.1, A.3, RG.1, RG.3, BY.1, BY.3]
            .into_iter()
            .fold(0.0, f64::max);
        let r = (3.0 * (max_b / (2.0 * std::f64::consts::PI.powi(2))).sqrt() * ppd).ceil() as i64;
        let dx = 1.0 / ppd;
        let build = |(a1, b1, a2, b2): (f64, f64, f64, f64)| -> Vec<Separable> {
            // g(x, y) = Σ a_i·√(π/b_i)·exp(−π²(x² + y²)/b_i), x, y in degrees.
            // Each term = a_i·√(π/b_i) · e_i(x)·e_i(y); the 2-D sum of the whole
            // filter is Σ a_i·√(π/b_i)·(Σ_x e_i(x))², the normalizer.
            let terms: Vec<(f64, Vec<f64>)> = [(a1, b1), (a2, b2)]
                .into_iter()
                .filter(|(a, _)| *a != 0.0)
                .map(|(a, b)| {
                    let e: Vec<f64> = (-r..=r)
                        .map(|i| {
                            let x = i as f64 * dx;
                            (-std::f64::consts::PI.powi(2) * x * x / b).exp()
                        })
                        .collect();
                    (a * (std::f64::consts::PI / b).sqrt(), e)
                })
                .collect();
            let total: f64 = terms
                .iter()
                .map(|(c, e)| c * e.iter().sum::<f64>().powi(2))
                .sum();
            terms
                .into_iter()
                .map(|(c, e)| {
                    // Split the scalar c/total evenly between the two passes.
                    let s = (c / total).sqrt();
                    e.into_iter().map(|v| v * s).collect()
                })
                .collect()
        };
        CsfKernels {
            a: build(A),
            rg: build(RG),
            by: build(BY),
        }
    }
}

/// 1-D factors of the feature detectors: the reference's 2-D edge filter is
/// `Gx(x, y) = −x·g(x)·g(y)` and point filter `(x²/σ² − 1)·g(x)·g(y)` with
/// `g(u) = exp(−u²/2σ²)`, positive weights then scaled to sum to 1 and
/// negative ones to −1. Since `g(y) > 0`, the sign of an entry depends on x
/// only, so the normalized filter is `u(x)·g(y)/Σg` with `u` normalized in 1-D
/// by `(Σ_{u>0} u)·1` and `(Σ_{u<0} |u|)·1` — the same product form.
struct FeatureKernels {
    edge: Vec<f64>,
    point: Vec<f64>,
    gauss: Vec<f64>,
}

fn feature_kernels(ppd: f64) -> FeatureKernels {
    let sd = 0.5 * FEATURE_W * ppd;
    let r = (3.0 * sd).ceil() as i64;
    let g: Vec<f64> = (-r..=r)
        .map(|i| (-((i * i) as f64) / (2.0 * sd * sd)).exp())
        .collect();
    let gsum: f64 = g.iter().sum();
    let gauss: Vec<f64> = g.iter().map(|v| v / gsum).collect();
    let normalize = |u: Vec<f64>| -> Vec<f64> {
        let pos: f64 = u.iter().filter(|v| **v > 0.0).sum();
        let neg: f64 = -u.iter().filter(|v| **v < 0.0).sum::<f64>();
        u.into_iter()
            .map(|v| if v < 0.0 { v / neg } else { v / pos })
            .collect()
    };
    let edge = normalize((-r..=r).zip(&g).map(|(i, gv)| -(i as f64) * gv).collect());
    let point = normalize(
        (-r..=r)
            .zip(&g)
            .map(|(i, gv)| ((i * i) as f64 / (sd * sd) - 1.0) * gv)
            .collect(),
    );
    FeatureKernels { edge, point, gauss }
}

/// Index into `[0, n)` by symmetric reflection with the edge sample repeated
/// (`… c b a | a b c … x y z | z y x …`), period `2n`, as scipy's `symm`.
#[inline]
fn reflect(i: i64, n: usize) -> usize {
    let n = n as i64;
    let k = i.rem_euclid(2 * n);
    (if k >= n { 2 * n - 1 - k } else { k }) as usize
}

/// Correlation with the separable filter `kx(x)·ky(y)` (both odd length,
/// centred). Kernels here are either symmetric or antisymmetric, and only
/// magnitudes of antisymmetric responses are used, so correlation and
/// convolution give the same FLIP.
fn convolve_sep(img: &[f64], w: usize, h: usize, kx: &[f64], ky: &[f64]) -> Vec<f64> {
    use rayon::prelude::*;
    let rx = (kx.len() / 2) as i64;
    let ry = (ky.len() / 2) as i64;
    // Rows in parallel; every output value is the same sum in the same order
    // whatever the thread count.
    let mut tmp = vec![0.0; w * h];
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, dst)| {
        let row = &img[y * w..(y + 1) * w];
        for (x, d) in dst.iter_mut().enumerate() {
            let mut acc = 0.0;
            for (k, kv) in kx.iter().enumerate() {
                acc += kv * row[reflect(x as i64 + k as i64 - rx, w)];
            }
            *d = acc;
        }
    });
    let mut out = vec![0.0; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, dst)| {
        for (k, kv) in ky.iter().enumerate() {
            let sy = reflect(y as i64 + k as i64 - ry, h);
            let src = &tmp[sy * w..(sy + 1) * w];
            for x in 0..w {
                dst[x] += kv * src[x];
            }
        }
    });
    out
}

/// Sum of isotropic separable terms `Σ_i k_i(x)·k_i(y)`.
fn convolve_sep_sum(img: &[f64], w: usize, h: usize, terms: &[Separable]) -> Vec<f64> {
    let mut out = vec![0.0; w * h];
    for k in terms {
        for (o, v) in out.iter_mut().zip(convolve_sep(img, w, h, k, k)) {
            *o += v;
        }
    }
    out
}

fn srgb_to_lin(c: f64) -> f64 {
    if c > 0.04045 {
        ((c + 0.055) / 1.055).powf(2.4)
    } else {
        c / 12.92
    }
}

fn mat3(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

fn invert3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let c = |a: usize, b: usize, c: usize, d: usize| m[a][b] * m[c][d];
    [
        [
            (c(1, 1, 2, 2) - c(1, 2, 2, 1)) / det,
            (c(0, 2, 2, 1) - c(0, 1, 2, 2)) / det,
            (c(0, 1, 1, 2) - c(0, 2, 1, 1)) / det,
        ],
        [
            (c(1, 2, 2, 0) - c(1, 0, 2, 2)) / det,
            (c(0, 0, 2, 2) - c(0, 2, 2, 0)) / det,
            (c(0, 2, 1, 0) - c(0, 0, 1, 2)) / det,
        ],
        [
            (c(1, 0, 2, 1) - c(1, 1, 2, 0)) / det,
            (c(0, 1, 2, 0) - c(0, 0, 2, 1)) / det,
            (c(0, 0, 1, 1) - c(0, 1, 1, 0)) / det,
        ],
    ]
}

fn xyz_to_ycxcz(xyz: [f64; 3]) -> [f64; 3] {
    let (x, y, z) = (xyz[0] / WHITE[0], xyz[1] / WHITE[1], xyz[2] / WHITE[2]);
    [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
}

fn ycxcz_to_xyz(o: [f64; 3]) -> [f64; 3] {
    let y = (o[0] + 16.0) / 116.0;
    let x = y + o[1] / 500.0;
    let z = y - o[2] / 200.0;
    [x * WHITE[0], y * WHITE[1], z * WHITE[2]]
}

fn linrgb_to_lab(rgb: [f64; 3]) -> [f64; 3] {
    let xyz = mat3(&RGB2XYZ, rgb);
    let delta: f64 = 6.0 / 29.0;
    let f = |v: f64| {
        if v > delta.powi(3) {
            v.cbrt()
        } else {
            v / (3.0 * delta * delta) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (
        f(xyz[0] / WHITE[0]),
        f(xyz[1] / WHITE[1]),
        f(xyz[2] / WHITE[2]),
    );
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

fn hunt(lab: [f64; 3]) -> [f64; 3] {
    let s = 0.01 * lab[0];
    [lab[0], s * lab[1], s * lab[2]]
}

fn hyab(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).abs() + (a[1] - b[1]).hypot(a[2] - b[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(w: usize, h: usize, seed: u32) -> RgbImage {
        // Deterministic pseudo-random image (xorshift) with some structure.
        let mut s = seed.max(1);
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s % 1000) as f32 / 999.0
        };
        let pixels = (0..w * h)
            .map(|k| {
                let x = (k % w) as f32 / w as f32;
                [
                    0.5 * x + 0.5 * next(),
                    next(),
                    if (k / w) % 4 < 2 { 0.2 } else { 0.8 },
                ]
            })
            .collect();
        RgbImage {
            width: w,
            height: h,
            pixels,
        }
    }

    #[test]
    fn identical_images_give_zero() {
        let a = pattern(40, 30, 7);
        let r = flip(&a, &a, default_pixels_per_degree()).unwrap();
        assert_eq!(r.mean, 0.0);
        assert!(r.map.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn symmetric() {
        let a = pattern(33, 21, 3);
        let b = pattern(33, 21, 11);
        let ab = flip(&a, &b, default_pixels_per_degree()).unwrap();
        let ba = flip(&b, &a, default_pixels_per_degree()).unwrap();
        assert_eq!(ab.map, ba.map);
        assert!(ab.mean > 0.0);
    }

    #[test]
    fn monotone_in_a_growing_offset() {
        let a = pattern(32, 32, 5);
        let mut last = 0.0;
        for step in 1..=6 {
            let k = step as f32 * 0.05;
            let b = RgbImage {
                pixels: a
                    .pixels
                    .iter()
                    .map(|p| {
                        [
                            (p[0] + k).min(1.0),
                            (p[1] + k).min(1.0),
                            (p[2] + k).min(1.0),
                        ]
                    })
                    .collect(),
                ..a.clone()
            };
            let m = flip(&a, &b, default_pixels_per_degree()).unwrap().mean;
            assert!(m > last, "offset {k}: {m} <= {last}");
            last = m;
        }
    }

    #[test]
    fn green_against_blue_is_the_maximum() {
        // Uniform images: no features, the filter (sum 1) keeps the colour, so
        // ΔE = c_max exactly and redistribution maps it to 1.
        let g = RgbImage::filled(16, 16, [0.0, 1.0, 0.0]);
        let b = RgbImage::filled(16, 16, [0.0, 0.0, 1.0]);
        let r = flip(&g, &b, default_pixels_per_degree()).unwrap();
        for v in &r.map {
            assert!((v - 1.0).abs() < 1e-5, "{v}");
        }
    }

    #[test]
    fn black_against_white_by_hand() {
        // By hand: L* black 0, white 100, a* = b* = 0 → HyAB 100, 100^0.7.
        // c_max from Lab(green) = (87.7350, −86.1827, 83.1793) and
        // Lab(blue) = (32.3026, 79.1952, −107.8601), Hunt-scaled.
        let black = RgbImage::filled(12, 12, [0.0; 3]);
        let white = RgbImage::filled(12, 12, [1.0; 3]);
        let r = flip(&black, &white, default_pixels_per_degree()).unwrap();
        let g: [f64; 3] = [87.7350, -86.1827 * 0.877350, 83.1793 * 0.877350];
        let b: [f64; 3] = [32.3026, 79.1952 * 0.323026, -107.8601 * 0.323026];
        let cmax = ((g[0] - b[0]).abs() + (g[1] - b[1]).hypot(g[2] - b[2])).powf(0.7);
        let de = 100f64.powf(0.7);
        let expect = 0.95 + (de - 0.4 * cmax) / (cmax - 0.4 * cmax) * 0.05;
        assert!((r.mean - expect).abs() < 1e-3, "{} vs {expect}", r.mean);
    }

    #[test]
    fn separable_edge_filter_matches_direct_2d() {
        // The reference normalizes the 2-D filter; compare our product form.
        let ppd = default_pixels_per_degree();
        let f = feature_kernels(ppd);
        let sd = 0.5 * FEATURE_W * ppd;
        let r = (3.0 * sd).ceil() as i64;
        let mut k2 = Vec::new();
        for y in -r..=r {
            for x in -r..=r {
                let g = (-((x * x + y * y) as f64) / (2.0 * sd * sd)).exp();
                k2.push(-(x as f64) * g);
            }
        }
        let pos: f64 = k2.iter().filter(|v| **v > 0.0).sum();
        let neg: f64 = -k2.iter().filter(|v| **v < 0.0).sum::<f64>();
        let n = (2 * r + 1) as usize;
        for (idx, v) in k2.iter().enumerate() {
            let want = if *v < 0.0 { v / neg } else { v / pos };
            let got = f.edge[idx % n] * f.gauss[idx / n];
            assert!((want - got).abs() < 1e-12, "{want} vs {got}");
        }
    }

    /// Cross-check against NVIDIA's own implementation: the PyPI package
    /// `flip-evaluator` 1.7, `flip_evaluator.evaluate(ref, test, "LDR")` on
    /// the same 64×48 float images (built in numpy with the formulas below),
    /// gave mean FLIP 0.0802328 (block), 0.0833987 (edge), 0.00140692 (point).
    /// This implementation follows the paper's v1.0 Python code, which differs
    /// from 1.7 in details of the spatial filter and the image border; the
    /// means agree to 0.05% here (and to 1.3% on white noise, where the
    /// border weighs most).
    #[test]
    fn matches_nvidia_flip_evaluator() {
        let (w, h) = (64usize, 48usize);
        let img = |f: &dyn Fn(usize, usize) -> [f64; 3]| RgbImage {
            width: w,
            height: h,
            pixels: (0..w * h)
                .map(|k| f(k % w, k / w).map(|v| v as f32))
                .collect(),
        };
        let base = |x: usize, y: usize| {
            [
                x as f64 / w as f64,
                y as f64 / h as f64,
                0.5 + 0.5 * (x as f64 / 5.0).sin(),
            ]
        };
        let block_a = img(&base);
        let block_b = img(&|x, y| {
            if (10..20).contains(&y) && (10..30).contains(&x) {
                [0.9, 0.1, 0.2]
            } else {
                base(x, y)
            }
        });
        let edge_a = img(&|x, _| if x >= w / 2 { [1.0; 3] } else { [0.0; 3] });
        let edge_b = img(&|x, _| if x >= w / 2 + 2 { [1.0; 3] } else { [0.0; 3] });
        let point_a = img(&|_, _| [0.5; 3]);
        let point_b = img(&|x, y| {
            if (x, y) == (32, 24) {
                [1.0; 3]
            } else {
                [0.5; 3]
            }
        });
        for (name, a, b, nvidia) in [
            ("block", &block_a, &block_b, 0.080_232_78),
            ("edge", &edge_a, &edge_b, 0.083_398_67),
            ("point", &point_a, &point_b, 0.001_406_921),
        ] {
            let m = flip(a, b, default_pixels_per_degree()).unwrap().mean;
            assert!(
                ((m - nvidia) / nvidia).abs() < 2e-3,
                "{name}: {m} vs flip-evaluator {nvidia}"
            );
        }
    }

    #[test]
    fn reflect_matches_scipy_symm() {
        let got: Vec<usize> = (-4..8).map(|i| reflect(i, 3)).collect();
        assert_eq!(got, vec![2, 2, 1, 0, 0, 1, 2, 2, 1, 0, 0, 1]);
    }

    #[test]
    fn errors_are_reported() {
        let a = RgbImage::filled(4, 4, [0.5; 3]);
        let b = RgbImage::filled(4, 5, [0.5; 3]);
        assert_eq!(flip(&a, &b, 67.0), Err(FlipError::SizeMismatch(4, 4, 4, 5)));
        assert_eq!(flip(&a, &a, 0.0), Err(FlipError::BadPixelsPerDegree(0.0)));
    }
}
