//! Independent references for the exact tracer's tests: a global (floor-based)
//! bilinear `M` in f64, dense sampling with bisection, a piecewise-linear
//! exact solver for rays with one horizontal component zero, map and ray
//! generators. Nothing here calls into `view::low_level::exact`.
#![allow(dead_code)]

use view::{Border, PrismRay, Surface};

/// `M(s, t)` per docs/design.md §1, in f64 (global floor, indices by border).
pub fn m_ref(surf: &Surface, s: f64, t: f64) -> f64 {
    let x = s * surf.width as f64 - 0.5;
    let y = t * surf.height as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (i0, j0) = (x0 as i64, y0 as i64);
    let h = |i: i64, j: i64| f64::from(surf.texel(i, j));
    let top = h(i0, j0) + (h(i0 + 1, j0) - h(i0, j0)) * fx;
    let bottom = h(i0, j0 + 1) + (h(i0 + 1, j0 + 1) - h(i0, j0 + 1)) * fx;
    top + (bottom - top) * fy
}

/// The ray's f32 fields in f64.
pub fn ray64(r: &PrismRay) -> ([f64; 3], [f64; 3], f64) {
    (
        r.entry.map(f64::from),
        r.dir.map(f64::from),
        f64::from(r.alpha_exit),
    )
}

/// `f(α) = z(α) − M(s(α), t(α))`.
pub fn f_ref(surf: &Surface, r: &PrismRay, a: f64) -> f64 {
    let (e, d, _) = ray64(r);
    let p = [e[0] + a * d[0], e[1] + a * d[1], e[2] + a * d[2]];
    p[2] - m_ref(surf, p[0], p[1])
}

/// Dense sampling result.
pub struct Dense {
    /// `f(0) < 0`: the miss rule applies.
    pub enters_below: bool,
    /// Sample step.
    pub step: f64,
    /// First sample index with `f ≤ 0`, if any.
    pub first: Option<usize>,
    /// Bisection of the first sign change: a point with `f ≤ 0` within
    /// ~1e-15 of a crossing (equals the sample when `first == Some(0)`).
    pub bisected: Option<f64>,
}

/// `n + 1` uniform samples on `[0, α_X]`, then 80 bisections of the first
/// sign change.
pub fn dense(surf: &Surface, r: &PrismRay, n: usize) -> Dense {
    let (_, _, ax) = ray64(r);
    let step = ax / n as f64;
    let alpha = |k: usize| if k == n { ax } else { k as f64 * step };
    let f0 = f_ref(surf, r, 0.0);
    if f0 < 0.0 {
        return Dense {
            enters_below: true,
            step,
            first: None,
            bisected: None,
        };
    }
    let first = (0..=n).find(|&k| f_ref(surf, r, alpha(k)) <= 0.0);
    let bisected = first.map(|k| {
        if k == 0 {
            return 0.0;
        }
        let (mut lo, mut hi) = (alpha(k - 1), alpha(k));
        for _ in 0..80 {
            let mid = lo + 0.5 * (hi - lo);
            if mid <= lo || mid >= hi {
                break;
            }
            if f_ref(surf, r, mid) <= 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    });
    Dense {
        enters_below: false,
        step,
        first,
        bisected,
    }
}

/// Exact first hit for rays with `d_t = 0` or `d_s = 0` (or both): along such a
/// ray `M` is piecewise linear in α between the crossings of texel-centre
/// lines, so `f` is linear on each piece; the first piece whose end has
/// `f ≤ 0` holds the hit, found by linear interpolation. `None`: miss
/// (including `f(0) < 0`).
pub fn piecewise_linear_hit(surf: &Surface, r: &PrismRay) -> Option<f64> {
    let (e, d, ax) = ray64(r);
    assert!(
        d[0] == 0.0 || d[1] == 0.0,
        "one horizontal component must be zero"
    );
    let f0 = f_ref(surf, r, 0.0);
    if f0 < 0.0 {
        return None;
    }
    if f0 == 0.0 {
        return Some(0.0);
    }
    // Knots: α where x = s·W − 0.5 (or y) crosses an integer.
    let (pos, rate) = if d[0] != 0.0 {
        (e[0] * surf.width as f64 - 0.5, d[0] * surf.width as f64)
    } else {
        (e[1] * surf.height as f64 - 0.5, d[1] * surf.height as f64)
    };
    let mut knots = vec![0.0];
    if rate != 0.0 {
        let (k0, k1) = if rate > 0.0 {
            (pos.floor() + 1.0, pos + rate * ax)
        } else {
            (pos.ceil() - 1.0, pos + rate * ax)
        };
        let mut k = k0;
        while (rate > 0.0 && k < k1) || (rate < 0.0 && k > k1) {
            knots.push((k - pos) / rate);
            k += rate.signum();
        }
    }
    knots.push(ax);
    let mut prev = (0.0, f0);
    for &a in &knots[1..] {
        let fa = f_ref(surf, r, a);
        if fa <= 0.0 {
            let (a0, f0) = prev;
            // Linear on [a0, a]: f0 > 0 ≥ fa.
            return Some(a0 + (a - a0) * (f0 / (f0 - fa)));
        }
        prev = (a, fa);
    }
    None
}

/// SplitMix64: a tiny deterministic generator for map contents.
pub struct Rng(pub u64);
impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Number of map kinds [`make_map`] knows.
pub const MAP_KINDS: usize = 10;

/// A `w × h` test map of kind `kind` (noise, spikes, ridges, cliffs, flat,
/// checkerboard, constant 0, constant 1, smooth, 8-bit-quantized noise).
pub fn make_map(kind: usize, w: usize, h: usize, border: Border, seed: u64) -> Surface {
    let mut rng = Rng(seed);
    let n = w * h;
    let heights: Vec<f32> = match kind % MAP_KINDS {
        0 => (0..n).map(|_| rng.unit() as f32).collect(),
        1 => {
            let base = rng.unit() as f32 * 0.3;
            (0..n)
                .map(|_| if rng.unit() < 0.15 { 1.0 } else { base })
                .collect()
        }
        2 => {
            let col = (rng.next_u64() % w as u64) as usize;
            let row = (rng.next_u64() % h as u64) as usize;
            let horiz = rng.unit() < 0.5;
            (0..n)
                .map(|k| {
                    if (horiz && k / w == row) || (!horiz && k % w == col) {
                        0.9
                    } else {
                        0.1
                    }
                })
                .collect()
        }
        3 => {
            let cut = (rng.next_u64() % w as u64) as usize;
            let (lo, hi) = (rng.unit() as f32 * 0.2, 0.8 + rng.unit() as f32 * 0.2);
            (0..n).map(|k| if k % w >= cut { hi } else { lo }).collect()
        }
        4 => vec![rng.unit() as f32; n],
        5 => (0..n)
            .map(|k| if (k % w + k / w) & 1 == 0 { 1.0 } else { 0.0 })
            .collect(),
        6 => vec![0.0; n],
        7 => vec![1.0; n],
        8 => {
            let (a, b) = (rng.unit() * 6.0, rng.unit() * 6.0);
            (0..n)
                .map(|k| {
                    let (i, j) = ((k % w) as f64, (k / w) as f64);
                    (0.5 + 0.45 * (a * i / w as f64).sin() * (b * j / h as f64).cos()) as f32
                })
                .collect()
        }
        _ => (0..n)
            .map(|_| (rng.next_u64() % 256) as f32 / 255.0)
            .collect(),
    };
    Surface::from_heights(w, h, border, heights, 0.1)
}

/// Number of ray kinds [`make_ray`] knows.
pub const RAY_KINDS: usize = 9;

/// A ray of kind `kind` from parameters `p ∈ [0,1)^8`: views from above, rays
/// from anywhere, rays starting inside, grazing rays, vertical rays, rays
/// along texel-centre lines or texel edges, diagonals, nearly vertical rays. `None` when the ray
/// misses the prism.
pub fn make_ray(kind: usize, p: [f64; 8], w: usize, h: usize) -> Option<PrismRay> {
    let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
    // Snap a coordinate to a texel centre, a texel edge, or leave it.
    let snap = |v: f64, n: usize, mode: f64| -> f64 {
        let n = n as f64;
        if mode < 0.3 {
            ((v * n).floor() + 0.5) / n
        } else if mode < 0.6 {
            (v * n).round() / n
        } else {
            v
        }
    };
    let target = [p[0], p[1], p[2]];
    let (origin, dir): ([f64; 3], [f64; 3]) = match kind % RAY_KINDS {
        // From above, looking at a point of the prism.
        0 => {
            let o = [
                lerp(-1.0, 2.0, p[3]),
                lerp(-1.0, 2.0, p[4]),
                lerp(1.0, 3.0, p[5]),
            ];
            (o, [target[0] - o[0], target[1] - o[1], target[2] - o[2]])
        }
        // From anywhere.
        1 => {
            let o = [
                lerp(-1.0, 2.0, p[3]),
                lerp(-1.0, 2.0, p[4]),
                lerp(-1.0, 2.0, p[5]),
            ];
            (o, [target[0] - o[0], target[1] - o[1], target[2] - o[2]])
        }
        // Starting inside the prism, any direction.
        2 => (target, [p[3] - 0.5, p[4] - 0.5, p[5] - 0.5]),
        // Grazing: d_z ≈ −1e−4..−1e−2 relative to the horizontal.
        3 => {
            let ang = p[3] * std::f64::consts::TAU;
            let dz = -(10f64).powf(lerp(-4.0, -2.0, p[4]));
            (target, [ang.cos(), ang.sin(), dz])
        }
        // Vertical, on texel centres / texel edges / anywhere.
        4 => (
            [snap(p[0], w, p[6]), snap(p[1], h, p[7]), 2.0],
            [0.0, 0.0, -1.0],
        ),
        // Along an s-line (d_t = 0) on a texel-centre row / texel edge / anywhere.
        5 => {
            let t = snap(p[1], h, p[6]);
            let s0 = if p[3] < 0.5 { -0.5 } else { 1.5 };
            (
                [s0, t, lerp(0.2, 1.5, p[4])],
                [0.5 - s0, 0.0, lerp(-1.0, 0.2, p[5])],
            )
        }
        // Along a t-line (d_s = 0).
        6 => {
            let s = snap(p[0], w, p[6]);
            let t0 = if p[3] < 0.5 { -0.5 } else { 1.5 };
            (
                [s, t0, lerp(0.2, 1.5, p[4])],
                [0.0, 0.5 - t0, lerp(-1.0, 0.2, p[5])],
            )
        }
        // Diagonal through texel centres (cell corners) from a snapped start.
        7 => {
            let o = [snap(p[0], w, 0.0), snap(p[1], h, 0.0), lerp(0.5, 1.0, p[4])];
            let sx = if p[3] < 0.5 { 1.0 } else { -1.0 };
            let sy = if p[5] < 0.5 { 1.0 } else { -1.0 };
            (
                o,
                [
                    sx / w as f64,
                    sy / h as f64,
                    -lerp(0.0, 2.0, p[7]) / w.max(h) as f64,
                ],
            )
        }
        // Nearly vertical: horizontal components 0, ±1e−7 or ±1e−4.
        _ => {
            let tiny = |q: f64| [0.0, 1e-7, -1e-7, 1e-4, -1e-4][(q * 5.0) as usize % 5];
            (
                [snap(p[0], w, p[6]), snap(p[1], h, p[7]), 2.0],
                [tiny(p[3]), tiny(p[4]), -1.0],
            )
        }
    };
    PrismRay::clip(origin.map(|v| v as f32), dir.map(|v| v as f32))
}
