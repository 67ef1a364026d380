//! Running max/min filters (van Herk / Gil-Werman), 1-D and separable 2-D.
//!
//! For a window of `w = 2r + 1` positions the padded line (length `n + 2r`, padding
//! resolved by the border mode) is cut into blocks of `w`. Within each block a
//! forward prefix extremum `g` and a backward suffix extremum `s` are computed;
//! the window starting at padded position `i` covers the end of one block and the
//! start of the next (or exactly one block), so its extremum is `max(s[i], g[i+w−1])`.
//! That is three comparisons per position whatever the window size.
//!
//! Windows at least as wide as the line (wrap: `2r + 1 ≥ n`, clamp: `r ≥ n − 1`)
//! cover the whole line, so every output is the line's extremum (wrap then covers
//! several periods, clamp the whole row).
//!
//! Speed: every pass works on `LANES` independent lines at once, stored as
//! `[f32; LANES]` per position, so each comparison is a SIMD lane-wise max/min and
//! the dependency chains of the scans are spread over the lanes. The vertical pass
//! reads `VLANES` adjacent columns straight from the row-major image; the horizontal
//! pass transposes blocks of `LANES` rows into that layout first.
//!
//! Max and min are exact operations, so the result is bit-identical to a brute-force
//! window scan (tests below) and independent of the thread count.

use rayon::prelude::*;

use crate::Border;

/// Lines processed together (16 × f32 = one cache line).
pub const LANES: usize = 16;

/// Columns per strip of the vertical pass. Wider than `LANES` so each row visit
/// reads 128+ contiguous bytes: with 32 bytes per visit and an 8 KiB row stride every
/// load touched a new page and the pass stalled on TLB and cache misses.
pub const VLANES: usize = 64;

/// An element type the filters work on: totally ordered for the values that occur
/// (heights are finite and never -0, so `f32` qualifies; unorm samples are integers,
/// and decoding is monotone, so filtering stored integers equals filtering decoded values).
pub trait Lane: Copy + PartialOrd + Send + Sync + Default + 'static {}
impl Lane for u8 {}
impl Lane for u16 {}
impl Lane for f32 {}

/// Which extrema a pass computes (only what is asked for is computed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Which {
    /// Running maximum (dilation).
    pub max: bool,
    /// Running minimum (erosion).
    pub min: bool,
}

impl Which {
    /// Both extrema.
    pub const BOTH: Which = Which {
        max: true,
        min: true,
    };
}

#[inline(always)]
fn vmax<T: Lane, const B: usize>(a: [T; B], b: [T; B]) -> [T; B] {
    let mut o = a;
    for l in 0..B {
        o[l] = if b[l] > a[l] { b[l] } else { a[l] };
    }
    o
}

#[inline(always)]
fn vmin<T: Lane, const B: usize>(a: [T; B], b: [T; B]) -> [T; B] {
    let mut o = a;
    for l in 0..B {
        o[l] = if b[l] < a[l] { b[l] } else { a[l] };
    }
    o
}

/// 1-D vHGW over positions `0..n` for `B` lanes at once.
///
/// `fetch(p)` gives the lanes at position `p ∈ [0, n)`; outputs hold `n` entries
/// each (they may be empty when that extremum is not computed).
#[inline(always)]
fn kernel<T: Lane, const B: usize, const MAX: bool, const MIN: bool>(
    n: usize,
    r: usize,
    border: Border,
    fetch: impl Fn(usize) -> [T; B],
    out_max: &mut [[T; B]],
    out_min: &mut [[T; B]],
) {
    let full = match border {
        Border::Wrap => 2 * r + 1 >= n,
        Border::Clamp => r + 1 >= n,
    };
    if full {
        let mut amax = fetch(0);
        let mut amin = amax;
        for p in 1..n {
            let v = fetch(p);
            if MAX {
                amax = vmax(amax, v);
            }
            if MIN {
                amin = vmin(amin, v);
            }
        }
        if MAX {
            out_max[..n].fill(amax);
        }
        if MIN {
            out_min[..n].fill(amin);
        }
        return;
    }
    let w = 2 * r + 1;
    let len = n + 2 * r;
    // Padded position k is source position k − r, resolved. Here r < n, so wrap needs
    // at most one period of correction.
    let ext = |k: usize| -> usize {
        let p = k as isize - r as isize;
        match border {
            Border::Wrap => {
                if p < 0 {
                    (p + n as isize) as usize
                } else if p >= n as isize {
                    (p - n as isize) as usize
                } else {
                    p as usize
                }
            }
            Border::Clamp => p.clamp(0, n as isize - 1) as usize,
        }
    };
    // Backward suffix extrema within each block, stored for k < n.
    let blocks: Vec<usize> = (0..len).step_by(w).collect();
    for &bs in blocks.iter().rev() {
        let be = (bs + w).min(len);
        let mut amax = fetch(ext(be - 1));
        let mut amin = amax;
        for k in (bs..be).rev() {
            if k != be - 1 {
                let v = fetch(ext(k));
                if MAX {
                    amax = vmax(amax, v);
                }
                if MIN {
                    amin = vmin(amin, v);
                }
            }
            if k < n {
                if MAX {
                    out_max[k] = amax;
                }
                if MIN {
                    out_min[k] = amin;
                }
            }
        }
    }
    // Forward prefix extrema; the window starting at i ends at k = i + w − 1.
    for &bs in blocks.iter() {
        let be = (bs + w).min(len);
        let mut amax = fetch(ext(bs));
        let mut amin = amax;
        for k in bs..be {
            if k != bs {
                let v = fetch(ext(k));
                if MAX {
                    amax = vmax(amax, v);
                }
                if MIN {
                    amin = vmin(amin, v);
                }
            }
            if k + 1 >= w {
                let i = k + 1 - w;
                if MAX {
                    out_max[i] = vmax(out_max[i], amax);
                }
                if MIN {
                    out_min[i] = vmin(out_min[i], amin);
                }
            }
        }
    }
}

/// Dispatches the runtime `Which` to the monomorphized kernel.
#[inline(always)]
fn kernel_dyn<T: Lane, const B: usize>(
    which: Which,
    n: usize,
    r: usize,
    border: Border,
    fetch: impl Fn(usize) -> [T; B],
    out_max: &mut [[T; B]],
    out_min: &mut [[T; B]],
) {
    match (which.max, which.min) {
        (true, true) => kernel::<T, B, true, true>(n, r, border, fetch, out_max, out_min),
        (true, false) => kernel::<T, B, true, false>(n, r, border, fetch, out_max, out_min),
        (false, true) => kernel::<T, B, false, true>(n, r, border, fetch, out_max, out_min),
        (false, false) => {}
    }
}

/// Running max and min of one line over windows `[i − r, i + r]`.
pub fn max_min_1d<T: Lane>(line: &[T], r: usize, border: Border) -> (Vec<T>, Vec<T>) {
    let n = line.len();
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    let mut mx = vec![[T::default(); 1]; n];
    let mut mn = vec![[T::default(); 1]; n];
    kernel::<T, 1, true, true>(n, r, border, |p| [line[p]], &mut mx, &mut mn);
    (
        mx.into_iter().map(|v| v[0]).collect(),
        mn.into_iter().map(|v| v[0]).collect(),
    )
}

/// Whether to run the AVX2 builds of the hot loops (the default x86-64 target has
/// only SSE2, which lacks unsigned 16-bit max/min). Results are identical either
/// way: max and min are exact.
#[inline]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Declares `$name` (portable) calling the inline-always `$body`, dispatching to an
/// AVX2-compiled copy when the CPU has it.
macro_rules! multiversion {
    ($name:ident, $avx:ident, $body:ident, <$($g:ident : $b:path),*>, ($($a:ident : $t:ty),*)) => {
        #[allow(clippy::too_many_arguments)]
        fn $name<$($g: $b),*>($($a: $t),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn $avx<$($g: $b),*>($($a: $t),*) {
                    $body($($a),*)
                }
                if has_avx2() {
                    // SAFETY: the CPU supports AVX2 (checked just above).
                    return unsafe { $avx($($a),*) };
                }
            }
            $body($($a),*)
        }
    };
}

/// First column of vertical strip `s`. The last strip is moved left so it stays
/// `VLANES` wide (it recomputes a few columns of its neighbour, same values); an
/// image narrower than `VLANES` has one strip whose extra lanes repeat column `w − 1`.
#[inline]
fn strip_col0(s: usize, w: usize) -> usize {
    (s * VLANES).min(w.saturating_sub(VLANES))
}

/// Vertical pass of strip `s` into its own output slices.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn strip_body<T: Lane>(
    s: usize,
    src: &[T],
    w: usize,
    h: usize,
    r: usize,
    border: Border,
    which: Which,
    bmax: &mut [[T; VLANES]],
    bmin: &mut [[T; VLANES]],
) {
    let col0 = strip_col0(s, w);
    if w >= VLANES {
        let fetch = |p: usize| -> [T; VLANES] {
            let o = p * w + col0;
            src[o..o + VLANES].try_into().unwrap()
        };
        kernel_dyn::<T, VLANES>(which, h, r, border, fetch, bmax, bmin);
    } else {
        let fetch = |p: usize| -> [T; VLANES] {
            let mut a = [T::default(); VLANES];
            for (c, v) in a.iter_mut().enumerate() {
                *v = src[p * w + c.min(w - 1)];
            }
            a
        };
        kernel_dyn::<T, VLANES>(which, h, r, border, fetch, bmax, bmin);
    }
}

multiversion!(strip, strip_avx2, strip_body, <T: Lane>, (s: usize, src: &[T], w: usize, h: usize, r: usize, border: Border, which: Which, bmax: &mut [[T; VLANES]], bmin: &mut [[T; VLANES]]));

/// Vertical pass: running extrema down every column with radius `r`.
///
/// Output is strip-major: entry `s * h + j` holds row `j` of the `VLANES` columns of
/// strip `s` (exactly the kernel's own layout, so nothing is scattered); the
/// horizontal pass reads it back by 16×16 tile transposes.
fn vertical_strips<T: Lane>(
    src: &[T],
    w: usize,
    h: usize,
    r: usize,
    border: Border,
    which: Which,
    scratch: &mut FilterScratch<T>,
) {
    let strips = w.div_ceil(VLANES);
    // Every entry is overwritten by the kernel, so stale contents do not matter.
    let size = |v: &mut Vec<[T; VLANES]>, on: bool| {
        v.resize(if on { strips * h } else { 0 }, [T::default(); VLANES])
    };
    size(&mut scratch.vmax, which.max);
    size(&mut scratch.vmin, which.min);
    let FilterScratch { vmax, vmin } = scratch;
    let run = |s: usize, bmax: &mut [[T; VLANES]], bmin: &mut [[T; VLANES]]| {
        strip(s, src, w, h, r, border, which, bmax, bmin)
    };
    match (which.max, which.min) {
        (true, true) => vmax
            .par_chunks_mut(h)
            .zip(vmin.par_chunks_mut(h))
            .enumerate()
            .for_each(|(s, (a, b))| run(s, a, b)),
        (true, false) => vmax
            .par_chunks_mut(h)
            .enumerate()
            .for_each(|(s, a)| run(s, a, &mut [])),
        (false, true) => vmin
            .par_chunks_mut(h)
            .enumerate()
            .for_each(|(s, b)| run(s, &mut [], b)),
        (false, false) => {}
    }
}

/// The row callback of [`filter_2d_rows`] (an alias so macros can name the bound).
pub trait RowSink<T, R>: Fn(usize, Option<&[T]>, Option<&[T]>, &mut R) + Sync {}
impl<T, R, F: Fn(usize, Option<&[T]>, Option<&[T]>, &mut R) + Sync> RowSink<T, R> for F {}

/// Transposes the strips' 16×64 tiles of rows `lane_row(0..LANES)` into
/// position-major lanes: `t[i][l]` = row `lane_row(l)`, column `i`.
#[inline(always)]
fn gather<T: Lane>(plane: &[[T; VLANES]], w: usize, h: usize, row0: usize, t: &mut [[T; LANES]]) {
    let strips = w.div_ceil(VLANES);
    let cols = VLANES.min(w);
    for s in 0..strips {
        let col0 = strip_col0(s, w);
        let tile = &mut t[col0..col0 + cols];
        for l in 0..LANES {
            // Lanes are rows row0 .. row0 + LANES (repeating row h − 1 when h < LANES).
            let v = &plane[s * h + (row0 + l).min(h - 1)];
            for (c, dst) in tile.iter_mut().enumerate() {
                dst[l] = v[c];
            }
        }
    }
}

/// Per-thread buffers of the horizontal pass (reused across row blocks: allocating
/// them per block costs more in page faults than the filtering itself).
pub struct BlockBufs<T> {
    t: Vec<[T; LANES]>,
    omax: Vec<[T; LANES]>,
    omin: Vec<[T; LANES]>,
    rmax: Vec<T>,
    rmin: Vec<T>,
}

impl<T: Lane> BlockBufs<T> {
    fn new(w: usize, which: Which) -> Self {
        let z = [T::default(); LANES];
        BlockBufs {
            t: vec![z; w],
            omax: vec![z; if which.max { w } else { 0 }],
            omin: vec![z; if which.min { w } else { 0 }],
            rmax: vec![T::default(); if which.max { w } else { 0 }],
            rmin: vec![T::default(); if which.min { w } else { 0 }],
        }
    }
}

/// Horizontal pass of row block `b` (rows `b·LANES ..`), handing each row to `sink`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn block_body<T: Lane, R: Send, F: RowSink<T, R>>(
    b: usize,
    chunk: &mut [R],
    bufs: &mut BlockBufs<T>,
    vmax: &[[T; VLANES]],
    vmin: &[[T; VLANES]],
    w: usize,
    h: usize,
    rs: usize,
    border: Border,
    which: Which,
    sink: &F,
) {
    let row0 = (b * LANES).min(h.saturating_sub(LANES));
    let BlockBufs {
        t,
        omax,
        omin,
        rmax,
        rmin,
    } = bufs;
    if which.max {
        gather(vmax, w, h, row0, t);
        let t = &*t;
        kernel::<T, LANES, true, false>(w, rs, border, |p| t[p], omax, &mut []);
    }
    if which.min {
        gather(vmin, w, h, row0, t);
        let t = &*t;
        kernel::<T, LANES, false, true>(w, rs, border, |p| t[p], &mut [], omin);
    }
    for (k, out) in chunk.iter_mut().enumerate() {
        let j = b * LANES + k;
        let l = j - row0;
        for (d, o) in rmax.iter_mut().zip(omax.iter()) {
            *d = o[l];
        }
        for (d, o) in rmin.iter_mut().zip(omin.iter()) {
            *d = o[l];
        }
        sink(
            j,
            which.max.then_some(&rmax[..]),
            which.min.then_some(&rmin[..]),
            out,
        );
    }
}

multiversion!(block, block_avx2, block_body, <T: Lane, R: Send, F: RowSink<T, R>>,
    (b: usize, chunk: &mut [R], bufs: &mut BlockBufs<T>, vmax: &[[T; VLANES]], vmin: &[[T; VLANES]], w: usize, h: usize, rs: usize, border: Border, which: Which, sink: &F));

/// Reusable memory of [`filter_2d_rows_with`]: the vertical pass's strip planes.
#[derive(Default)]
pub struct FilterScratch<T> {
    vmax: Vec<[T; VLANES]>,
    vmin: Vec<[T; VLANES]>,
}

/// Separable 2-D running extrema over the window `[i − rs, i + rs] × [j − rt, j + rt]`
/// (column index i, row index j), indices beyond the edge resolved by `border`.
///
/// Results are handed out row by row: `sink(j, max_row, min_row, &mut rows[j])`, each
/// row exactly once, rows in parallel (`max_row`/`min_row` are `None` when not asked).
/// `rows` has one element per image row (e.g. the output row slices).
#[allow(clippy::too_many_arguments)]
pub fn filter_2d_rows<T: Lane, R: Send>(
    src: &[T],
    w: usize,
    h: usize,
    rs: usize,
    rt: usize,
    border: Border,
    which: Which,
    rows: &mut [R],
    sink: impl Fn(usize, Option<&[T]>, Option<&[T]>, &mut R) + Sync,
) {
    let mut scratch = FilterScratch {
        vmax: Vec::new(),
        vmin: Vec::new(),
    };
    filter_2d_rows_with(&mut scratch, src, w, h, rs, rt, border, which, rows, sink)
}

/// [`filter_2d_rows`] reusing `scratch` between calls (same results).
#[allow(clippy::too_many_arguments)]
pub fn filter_2d_rows_with<T: Lane, R: Send>(
    scratch: &mut FilterScratch<T>,
    src: &[T],
    w: usize,
    h: usize,
    rs: usize,
    rt: usize,
    border: Border,
    which: Which,
    rows: &mut [R],
    sink: impl Fn(usize, Option<&[T]>, Option<&[T]>, &mut R) + Sync,
) {
    assert_eq!(src.len(), w * h, "src must hold w*h values");
    assert_eq!(rows.len(), h, "one sink row per image row");
    if w == 0 || h == 0 || !(which.max || which.min) {
        return;
    }
    vertical_strips(src, w, h, rt, border, which, scratch);
    let (vmax, vmin) = (&scratch.vmax[..], &scratch.vmin[..]);
    let sink = &sink;
    rows.par_chunks_mut(LANES).enumerate().for_each_init(
        || BlockBufs::new(w, which),
        |bufs, (b, chunk)| block(b, chunk, bufs, vmax, vmin, w, h, rs, border, which, sink),
    );
}

/// Separable 2-D running max and min as row-major planes (see [`filter_2d_rows`]).
pub fn max_min_2d<T: Lane>(
    src: &[T],
    w: usize,
    h: usize,
    rs: usize,
    rt: usize,
    border: Border,
) -> (Vec<T>, Vec<T>) {
    let mut rows: Vec<(Vec<T>, Vec<T>)> = vec![(Vec::new(), Vec::new()); h];
    filter_2d_rows(
        src,
        w,
        h,
        rs,
        rt,
        border,
        Which::BOTH,
        &mut rows,
        |_, mx, mn, out| {
            *out = (mx.unwrap().to_vec(), mn.unwrap().to_vec());
        },
    );
    let mut mx = Vec::with_capacity(w * h);
    let mut mn = Vec::with_capacity(w * h);
    for (a, b) in rows {
        mx.extend(a);
        mn.extend(b);
    }
    (mx, mn)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Deliberately naive reference: scan every window texel, indices resolved one by one.
    fn brute_2d(
        src: &[f32],
        w: usize,
        h: usize,
        rs: usize,
        rt: usize,
        b: Border,
    ) -> (Vec<f32>, Vec<f32>) {
        let mut mx = vec![f32::NEG_INFINITY; w * h];
        let mut mn = vec![f32::INFINITY; w * h];
        for j in 0..h {
            for i in 0..w {
                for dj in -(rt as i64)..=rt as i64 {
                    for di in -(rs as i64)..=rs as i64 {
                        let x = b.resolve(i as i64 + di, w);
                        let y = b.resolve(j as i64 + dj, h);
                        let v = src[y * w + x];
                        let k = j * w + i;
                        if v > mx[k] {
                            mx[k] = v;
                        }
                        if v < mn[k] {
                            mn[k] = v;
                        }
                    }
                }
            }
        }
        (mx, mn)
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    fn values(len: usize, seed: u64, levels: u64) -> Vec<f32> {
        let mut s = seed | 1;
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % levels) as f32 / (levels - 1) as f32
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn one_d_matches_brute_force(n in 1usize..80, r in 0usize..100, seed in any::<u64>(), wrap in any::<bool>(), levels in 2u64..1000) {
            let b = if wrap { Border::Wrap } else { Border::Clamp };
            let line = values(n, seed, levels);
            let (mx, mn) = max_min_1d(&line, r, b);
            let (bmx, bmn) = brute_2d(&line, n, 1, r, 0, b);
            prop_assert_eq!(bits(&mx), bits(&bmx));
            prop_assert_eq!(bits(&mn), bits(&bmn));
        }

        #[test]
        fn two_d_matches_brute_force(w in 1usize..150, h in 1usize..40, rs in 0usize..30, rt in 0usize..45,
                                     seed in any::<u64>(), wrap in any::<bool>(), levels in 2u64..70000) {
            let b = if wrap { Border::Wrap } else { Border::Clamp };
            let src = values(w * h, seed, levels);
            let (mx, mn) = max_min_2d(&src, w, h, rs, rt, b);
            let (bmx, bmn) = brute_2d(&src, w, h, rs, rt, b);
            prop_assert_eq!(bits(&mx), bits(&bmx));
            prop_assert_eq!(bits(&mn), bits(&bmn));
        }

        #[test]
        fn single_extremum_matches_both(w in 1usize..40, h in 1usize..40, rs in 0usize..20, rt in 0usize..20, seed in any::<u64>()) {
            let src = values(w * h, seed, 256);
            let (mx, mn) = max_min_2d(&src, w, h, rs, rt, Border::Wrap);
            let mut only_max = vec![Vec::new(); h];
            filter_2d_rows(&src, w, h, rs, rt, Border::Wrap, Which { max: true, min: false }, &mut only_max, |_, a, b, o| {
                assert!(b.is_none());
                *o = a.unwrap().to_vec();
            });
            let mut only_min = vec![Vec::new(); h];
            filter_2d_rows(&src, w, h, rs, rt, Border::Wrap, Which { max: false, min: true }, &mut only_min, |_, a, b, o| {
                assert!(a.is_none());
                *o = b.unwrap().to_vec();
            });
            prop_assert_eq!(only_max.concat(), mx);
            prop_assert_eq!(only_min.concat(), mn);
        }
    }

    /// Larger than the LANES paths' thresholds in both axes, odd sizes, one fixed case
    /// with radius wider than the image.
    #[test]
    fn wide_and_tall_cases() {
        for &(w, h, rs, rt) in &[
            (67, 35, 3, 40),
            (35, 67, 70, 1),
            (100, 100, 17, 17),
            (48, 32, 0, 0),
        ] {
            for b in [Border::Wrap, Border::Clamp] {
                let src = values(w * h, (w * 31 + h) as u64, 65536);
                let (mx, mn) = max_min_2d(&src, w, h, rs, rt, b);
                let (bmx, bmn) = brute_2d(&src, w, h, rs, rt, b);
                assert_eq!(bits(&mx), bits(&bmx), "{w}x{h} r=({rs},{rt}) {b:?}");
                assert_eq!(bits(&mn), bits(&bmn), "{w}x{h} r=({rs},{rt}) {b:?}");
            }
        }
    }
}
