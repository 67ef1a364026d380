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
//! pass transposes blocks of `LANES` rows into that layout first. The multi-radius
//! path ([`filter_2d_multi`], the zone maps of a bundle) copies each line once into
//! a buffer padded as the border resolves it and scans it with [`kernel_padded`]
//! (plain slice zips: no index resolution or branches in the inner loops).
//!
//! Max and min are exact operations, so the result is bit-identical to a brute-force
//! window scan (tests below) and independent of the thread count.

use std::sync::Mutex;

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
    if full_window(n, r, border) {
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

/// Whether a window of radius `r` covers a whole line of `n` (every output is then
/// the line's extremum; [`kernel`] handles it, [`kernel_padded`] needs `!full`).
#[inline(always)]
fn full_window(n: usize, r: usize, border: Border) -> bool {
    match border {
        Border::Wrap => 2 * r + 1 >= n,
        Border::Clamp => r + 1 >= n,
    }
}

/// Fills the `p` padding positions on each side of `buf[p .. p + n]` (the line) as
/// `border` resolves them: `buf[q]` becomes source position `q − p` resolved.
/// Needs `p ≤ n` (a window that is not [`full_window`] has `r < n`).
#[inline(always)]
fn fill_pads<V: Copy>(buf: &mut [V], p: usize, n: usize, border: Border) {
    debug_assert!(p <= n && buf.len() >= n + 2 * p);
    match border {
        // Source q − p + n for q < p, q − p − n for q ≥ p + n: one period away.
        Border::Wrap => {
            buf.copy_within(n..n + p, 0);
            buf.copy_within(p..2 * p, p + n);
        }
        Border::Clamp => {
            let (first, last) = (buf[p], buf[p + n - 1]);
            buf[..p].fill(first);
            buf[p + n..n + 2 * p].fill(last);
        }
    }
}

/// One extremum (`MAX`: max, else min) of the 1-D vHGW on an explicitly padded line:
/// `x[k]` is source position `k − r` resolved (`x.len() ≥ n + 2r`, see [`fill_pads`]),
/// `out[i]` (`i < n`) gets the extremum of `x[i ..= i + 2r]`. Same values as
/// [`kernel`], but the inner loops are plain zips over sub-slices (no index
/// resolution, no branches, no bounds checks).
///
/// The blocks of `w = 2r + 1` positions start at `2r` (grid `m·w − 1`; the first
/// block is `[0, 2r)`): any window `[i, i + 2r]` still spans one block end and the
/// next block's start, `out[i] = op(suffix[i], prefix[i + 2r])`, and now the
/// forward scan covers exactly the window ends `[2r, n + 2r)` and the backward scan
/// the window starts `[0, n)` plus the rest of the last block, about `2n + w`
/// positions instead of `2(n + 2r)` (the wider the window, the more it saves).
#[inline(always)]
fn kernel_padded<T: Lane, const B: usize, const MAX: bool>(
    x: &[[T; B]],
    n: usize,
    r: usize,
    out: &mut [[T; B]],
) {
    let op = |a: [T; B], b: [T; B]| if MAX { vmax(a, b) } else { vmin(a, b) };
    let w = 2 * r + 1;
    let len = n + 2 * r;
    let x = &x[..len];
    let out = &mut out[..n];
    // Backward suffix extrema of the blocks holding window starts, stored for k < n.
    // `acc` starts at the block's last entry; max/min are idempotent, so folding it
    // in again is harmless.
    // The first block is [0, 2r) (for r = 0 it is empty, so take [0, 1)).
    let (mut bs, mut next) = (0, if r == 0 { w } else { 2 * r });
    while bs < n {
        let be = next.min(len);
        next = be + w;
        let e = be.min(n);
        let mut acc = x[be - 1];
        for v in &x[e..be] {
            acc = op(acc, *v);
        }
        for (o, v) in out[bs..e].iter_mut().zip(&x[bs..e]).rev() {
            acc = op(acc, *v);
            *o = acc;
        }
        bs = be;
    }
    // Forward prefix extrema from each block start; window i ends at k = i + 2r.
    let mut bs = 2 * r;
    while bs < len {
        let be = (bs + w).min(len);
        let mut acc = x[bs];
        for (o, v) in out[bs - 2 * r..be - 2 * r].iter_mut().zip(&x[bs..be]) {
            acc = op(acc, *v);
            *o = op(*o, acc);
        }
        bs = be;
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
#[cfg(test)]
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
            // A slice-to-array-reference cast (no per-element copy loop).
            let a: &[T; VLANES] = src[o..o + VLANES].try_into().unwrap();
            *a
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

/// Receives strip results of the multi path: `(radius index, max rows, min rows)`.
trait StripSink<T>: Fn(usize, &[[T; VLANES]], &[[T; VLANES]]) {}
impl<T, F: Fn(usize, &[[T; VLANES]], &[[T; VLANES]])> StripSink<T> for F {}

/// Padding a line of `n` needs for radius `r` in [`kernel_padded`] (0 for a window
/// covering the whole line, which [`kernel`] handles unpadded).
#[inline(always)]
fn pad_for(n: usize, r: usize, border: Border) -> usize {
    if full_window(n, r, border) {
        0
    } else {
        r
    }
}

/// Vertical pass of strip `s` for every radius of the multi path, handing each
/// radius's rows to `sink`. The strip's `VLANES` columns are copied once into `p`
/// as contiguous rows, padded by `pad` rows on each side (the largest radius that
/// needs padding), so the two scans per radius and extremum stream contiguous
/// memory: read from the image itself every row visit is 128 B at an 8 KiB stride
/// (a new page each, TLB misses), and it happened 2 × radii times per strip.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn mstrip_body<T: Lane, F: StripSink<T>>(
    s: usize,
    src: &[T],
    w: usize,
    h: usize,
    radii: &[(usize, usize)],
    border: Border,
    which: Which,
    pad: usize,
    p: &mut [[T; VLANES]],
    a: &mut [[T; VLANES]],
    b: &mut [[T; VLANES]],
    sink: &F,
) {
    let col0 = strip_col0(s, w);
    let rows = &mut p[pad..pad + h];
    if w >= VLANES {
        for (dst, row) in rows.iter_mut().zip(src.chunks_exact(w)) {
            // A slice-to-array-reference cast (no per-element copy loop).
            let v: &[T; VLANES] = row[col0..col0 + VLANES].try_into().unwrap();
            *dst = *v;
        }
    } else {
        // One strip; its extra lanes repeat column w − 1 (as `strip_body`).
        for (dst, row) in rows.iter_mut().zip(src.chunks_exact(w)) {
            for (c, v) in dst.iter_mut().enumerate() {
                *v = row[c.min(w - 1)];
            }
        }
    }
    fill_pads(p, pad, h, border);
    for (k, &(_, rt)) in radii.iter().enumerate() {
        if full_window(h, rt, border) {
            let line = &p[pad..pad + h];
            kernel_dyn::<T, VLANES>(which, h, rt, border, |q| line[q], a, b);
        } else {
            let x = &p[pad - rt..];
            if which.max {
                kernel_padded::<T, VLANES, true>(x, h, rt, a);
            }
            if which.min {
                kernel_padded::<T, VLANES, false>(x, h, rt, b);
            }
        }
        sink(k, a, b);
    }
}

multiversion!(mstrip, mstrip_avx2, mstrip_body, <T: Lane, F: StripSink<T>>,
    (s: usize, src: &[T], w: usize, h: usize, radii: &[(usize, usize)], border: Border, which: Which, pad: usize, p: &mut [[T; VLANES]], a: &mut [[T; VLANES]], b: &mut [[T; VLANES]], sink: &F));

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

/// Separable 2-D running max and min as row-major planes (see `filter_2d_rows`).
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

// ---------------------------------------------------------------------------
// Several radius pairs at once, interleaved output (the zone maps of a bundle).
// ---------------------------------------------------------------------------

/// Whether `T` is `u16` (the AVX2 transposes exist for u16 only: png16, tiff16 and
/// exr16 bundles all filter u16 samples).
#[inline(always)]
fn is_u16<T: 'static>() -> bool {
    std::any::TypeId::of::<T>() == std::any::TypeId::of::<u16>()
}

/// 16×16 transpose of u16: output row `l` (at `out + l·out_stride`) gets element `l`
/// of every input row `q` (at `rows[q]`), in `q` order. Two 128-bit lane swaps split
/// the matrix into 8×8 blocks, then three unpack rounds transpose each block in-lane.
///
/// # Safety
/// AVX2 present; every `rows[q]` valid for 16 reads, every output row for 16 writes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn transpose16_u16(rows: &[*const u16; 16], out: *mut u16, out_stride: usize) {
    use std::arch::x86_64::*;
    let mut r = [_mm256_setzero_si256(); 16];
    for q in 0..16 {
        r[q] = _mm256_loadu_si256(rows[q] as *const __m256i);
    }
    // x[i] = [A_i | C_i] (columns 0..8 of rows i and 8+i), y[i] = [B_i | D_i] (columns 8..16).
    let mut x = [_mm256_setzero_si256(); 8];
    let mut y = [_mm256_setzero_si256(); 8];
    for i in 0..8 {
        x[i] = _mm256_permute2x128_si256::<0x20>(r[i], r[8 + i]);
        y[i] = _mm256_permute2x128_si256::<0x31>(r[i], r[8 + i]);
    }
    // In-lane 8×8 transposes: out row c (c < 8) from x, 8 + c from y.
    #[inline(always)]
    unsafe fn tr8(e: &[__m256i; 8]) -> [__m256i; 8] {
        let t0 = _mm256_unpacklo_epi16(e[0], e[1]);
        let t1 = _mm256_unpackhi_epi16(e[0], e[1]);
        let t2 = _mm256_unpacklo_epi16(e[2], e[3]);
        let t3 = _mm256_unpackhi_epi16(e[2], e[3]);
        let t4 = _mm256_unpacklo_epi16(e[4], e[5]);
        let t5 = _mm256_unpackhi_epi16(e[4], e[5]);
        let t6 = _mm256_unpacklo_epi16(e[6], e[7]);
        let t7 = _mm256_unpackhi_epi16(e[6], e[7]);
        let u0 = _mm256_unpacklo_epi32(t0, t2);
        let u1 = _mm256_unpackhi_epi32(t0, t2);
        let u2 = _mm256_unpacklo_epi32(t1, t3);
        let u3 = _mm256_unpackhi_epi32(t1, t3);
        let u4 = _mm256_unpacklo_epi32(t4, t6);
        let u5 = _mm256_unpackhi_epi32(t4, t6);
        let u6 = _mm256_unpacklo_epi32(t5, t7);
        let u7 = _mm256_unpackhi_epi32(t5, t7);
        [
            _mm256_unpacklo_epi64(u0, u4),
            _mm256_unpackhi_epi64(u0, u4),
            _mm256_unpacklo_epi64(u1, u5),
            _mm256_unpackhi_epi64(u1, u5),
            _mm256_unpacklo_epi64(u2, u6),
            _mm256_unpackhi_epi64(u2, u6),
            _mm256_unpacklo_epi64(u3, u7),
            _mm256_unpackhi_epi64(u3, u7),
        ]
    }
    let a = tr8(&x);
    let b = tr8(&y);
    for c in 0..8 {
        _mm256_storeu_si256(out.add(c * out_stride) as *mut __m256i, a[c]);
        _mm256_storeu_si256(out.add((8 + c) * out_stride) as *mut __m256i, b[c]);
    }
}

/// Where the vertical results live (no scratch planes): in the output buffer itself.
/// Row block `B` (rows `16B ..`, `rb` of them) owns exactly the `rb·w·c` elements of
/// its output rows, and holds there its vertical results, for each radius `k` and
/// strip `s`, as `rb` rows of the strip's `ws(s)` columns (64, or the columns the
/// last strip adds). Every block reads only its own region, copies it aside and
/// overwrites it with its horizontal results, so the block tasks stay independent.
#[derive(Clone, Copy)]
struct Regions {
    w: usize,
    h: usize,
    c: usize,
    strips: usize,
}

impl Regions {
    /// Columns strip `s` stores and the first lane of the strip kernel they are in
    /// (the last strip is moved left by [`strip_col0`], its new columns are at its end).
    #[inline(always)]
    fn cols(&self, s: usize) -> (usize, usize) {
        if s + 1 < self.strips {
            (VLANES, 0)
        } else {
            let ws = self.w - VLANES * (self.strips - 1);
            let col0 = strip_col0(s, self.w);
            (ws, VLANES * (self.strips - 1) - col0)
        }
    }

    /// Rows of block `b`.
    #[inline(always)]
    fn rows(&self, b: usize) -> usize {
        LANES.min(self.h - b * LANES)
    }

    /// Offset, inside a block region of `rb` rows, of strip `s`, radius `k`:
    /// radius-major (radius `k` fills `rb·w` consecutive elements, strip after
    /// strip), so the horizontal pass reads each radius as one sequential stream
    /// (with strip-major regions its reads hopped by `c·rb·64` elements every
    /// 2 KiB and stalled on memory).
    #[inline(always)]
    fn offset(&self, s: usize, k: usize, rb: usize) -> usize {
        rb * (k * self.w + s * VLANES)
    }
}

/// A raw pointer the vertical tasks share to write disjoint parts of one buffer.
#[derive(Clone, Copy)]
struct SharedOut<T>(*mut T);
// SAFETY: only used for writes to disjoint indices (see `vertical_into_regions`),
// completed before any other access to the buffer.
unsafe impl<T: Send> Send for SharedOut<T> {}
unsafe impl<T: Send> Sync for SharedOut<T> {}

/// Copies a strip's vertical results (`v[j]`, lanes of strip `s`) into the regions.
///
/// # Safety
/// `out` points at a buffer of `w·h·c` elements; no other access to the indices of
/// (`s`, `k`) happens meanwhile (each (strip, radius, row) has its own indices).
#[inline(always)]
unsafe fn store_strip<T: Lane>(
    out: SharedOut<T>,
    g: Regions,
    s: usize,
    k: usize,
    v: &[[T; VLANES]],
) {
    let (ws, lo) = g.cols(s);
    for (b, rows) in v.chunks(LANES).enumerate() {
        let rb = rows.len();
        let base = b * LANES * g.w * g.c + g.offset(s, k, rb);
        for (l, row) in rows.iter().enumerate() {
            let dst = out.0.add(base + l * ws);
            if ws == VLANES {
                // Fixed size: a few vector moves instead of a memmove call per row.
                (dst as *mut [T; VLANES]).write_unaligned(*row);
            } else {
                std::ptr::copy_nonoverlapping(row[lo..lo + ws].as_ptr(), dst, ws);
            }
        }
    }
}

/// Transposes radius `k`'s vertical results of a block region `reg` (`rb` rows) into
/// `t[i][l]` = row `min(l, rb − 1)` of the block, column `i`. `simd`: use the AVX2
/// u16 transpose where it applies (full 16-row blocks, full 64-column strips).
#[inline(always)]
fn gather_region<T: Lane>(
    reg: &[T],
    g: Regions,
    k: usize,
    rb: usize,
    t: &mut [[T; LANES]],
    simd: bool,
) {
    for s in 0..g.strips {
        let (ws, _) = g.cols(s);
        let off = g.offset(s, k, rb);
        let col0 = s * VLANES;
        #[cfg(target_arch = "x86_64")]
        if simd && rb == LANES && ws == VLANES && is_u16::<T>() {
            for cc in (0..VLANES).step_by(16) {
                let mut rows = [std::ptr::null::<u16>(); 16];
                for (l, r) in rows.iter_mut().enumerate() {
                    *r = reg[off + l * VLANES + cc..][..16].as_ptr() as *const u16;
                }
                let out = t[col0 + cc..col0 + cc + 16].as_mut_ptr() as *mut u16;
                // SAFETY: AVX2 checked by the caller (`simd`); T is u16; 16 input rows
                // of 16 u16 (bounds-checked slices), 16 output rows t[col0 + cc + q].
                unsafe { transpose16_u16(&rows, out, LANES) };
            }
            continue;
        }
        let _ = simd;
        for l in 0..LANES {
            let row = &reg[off + l.min(rb - 1) * ws..][..ws];
            for (dst, v) in t[col0..col0 + ws].iter_mut().zip(row) {
                dst[l] = *v;
            }
        }
    }
}

/// Writes the block's rows interleaved: `dst` holds rows `row0 + first ..` (each
/// `w·c` long) and gets `dst[r][i·c + k] = o[k][i][first + r]`.
#[inline(always)]
fn scatter_multi<T: Lane>(
    dst: &mut [T],
    o: &[Vec<[T; LANES]>],
    w: usize,
    first: usize,
    simd: bool,
) {
    let c = o.len();
    let nrows = dst.len() / (w * c);
    #[cfg(target_arch = "x86_64")]
    if simd && first == 0 && nrows == LANES && matches!(c, 1 | 2 | 4) && is_u16::<T>() {
        // One transpose writes 16/c columns × c channels of all 16 rows: input row
        // q = (column i0 + q / c, channel q % c) lands at output position i0·c + q.
        let g = 16 / c;
        let stride = w * c;
        let groups = w / g;
        let base = dst.as_mut_ptr() as *mut u16;
        for gi in 0..groups {
            let i0 = gi * g;
            let mut rows = [std::ptr::null::<u16>(); 16];
            for (q, r) in rows.iter_mut().enumerate() {
                *r = o[q % c][i0 + q / c].as_ptr() as *const u16;
            }
            // SAFETY: AVX2 checked by the caller; T is u16; inputs are 16 lanes each;
            // output row l covers dst[l·stride + i0·c ..][..16], inside row l since
            // (i0 + g)·c ≤ w·c.
            unsafe { transpose16_u16(&rows, base.add(i0 * c), stride) };
        }
        for (r, row) in dst.chunks_exact_mut(stride).enumerate() {
            for i in groups * g..w {
                for (k, ok) in o.iter().enumerate() {
                    row[i * c + k] = ok[i][r];
                }
            }
        }
        return;
    }
    let _ = simd;
    for (r, row) in dst.chunks_exact_mut(w * c).enumerate() {
        let l = first + r;
        for (k, ok) in o.iter().enumerate() {
            for (px, v) in row.chunks_exact_mut(c).zip(ok.iter()) {
                px[k] = v[l];
            }
        }
    }
}

/// Per-task buffers of a parallel loop, handed back to `pool` when rayon drops
/// them. `for_each_init` runs its init once per split of the work, which can be
/// once per item, and each fresh buffer of this size is a new zeroed mapping
/// (page faults); recycled, a call allocates about one set per thread. A reused
/// buffer keeps stale contents: every user overwrites what it reads.
struct Recycled<'a, B> {
    bufs: Option<B>,
    pool: &'a Mutex<Vec<B>>,
}

impl<'a, B> Recycled<'a, B> {
    fn take(pool: &'a Mutex<Vec<B>>, make: impl FnOnce() -> B) -> Self {
        let old = pool.lock().unwrap_or_else(|e| e.into_inner()).pop();
        Recycled {
            bufs: Some(old.unwrap_or_else(make)),
            pool,
        }
    }
}

impl<B> std::ops::Deref for Recycled<'_, B> {
    type Target = B;
    fn deref(&self) -> &B {
        self.bufs.as_ref().expect("present until dropped")
    }
}

impl<B> std::ops::DerefMut for Recycled<'_, B> {
    fn deref_mut(&mut self) -> &mut B {
        self.bufs.as_mut().expect("present until dropped")
    }
}

impl<B> Drop for Recycled<'_, B> {
    fn drop(&mut self) {
        if let Some(b) = self.bufs.take() {
            self.pool.lock().unwrap_or_else(|e| e.into_inner()).push(b);
        }
    }
}

/// One row block of the max and of the min output (each optional).
type OutPair<'a, T> = (Option<&'a mut [T]>, Option<&'a mut [T]>);

/// Per-thread buffers of the multi-radius horizontal pass.
struct MultiBufs<T> {
    /// Transposed vertical results, one per radius, padded for [`kernel_padded`].
    t: Vec<Vec<[T; LANES]>>,
    /// Horizontal results, one per radius.
    o: Vec<Vec<[T; LANES]>>,
}

/// Horizontal pass of row block `b` for every radius: reads the block's vertical
/// results from its region and overwrites the region with the interleaved output.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn mblock_body<T: Lane>(
    b: usize,
    dmax: Option<&mut [T]>,
    dmin: Option<&mut [T]>,
    bufs: &mut MultiBufs<T>,
    g: Regions,
    radii: &[(usize, usize)],
    border: Border,
    simd: bool,
) {
    let rb = g.rows(b);
    let MultiBufs { t, o } = bufs;
    for (d, max) in [(dmax, true), (dmin, false)] {
        let Some(d) = d else { continue };
        // Read the whole region (every radius) before overwriting it.
        for (k, (tk, &(rs, _))) in t.iter_mut().zip(radii).enumerate() {
            // The line sits at tk[pk .. pk + w], padded on both sides for kernel_padded.
            let pk = pad_for(g.w, rs, border);
            gather_region(d, g, k, rb, &mut tk[pk..pk + g.w], simd);
            fill_pads(tk, pk, g.w, border);
        }
        for (k, &(rs, _)) in radii.iter().enumerate() {
            let tk = &t[k][..];
            match (full_window(g.w, rs, border), max) {
                (true, true) => {
                    kernel::<T, LANES, true, false>(g.w, rs, border, |p| tk[p], &mut o[k], &mut [])
                }
                (true, false) => {
                    kernel::<T, LANES, false, true>(g.w, rs, border, |p| tk[p], &mut [], &mut o[k])
                }
                (false, true) => kernel_padded::<T, LANES, true>(tk, g.w, rs, &mut o[k]),
                (false, false) => kernel_padded::<T, LANES, false>(tk, g.w, rs, &mut o[k]),
            }
        }
        scatter_multi(d, o, g.w, 0, simd);
    }
}

multiversion!(mblock, mblock_avx2, mblock_body, <T: Lane>,
    (b: usize, dmax: Option<&mut [T]>, dmin: Option<&mut [T]>, bufs: &mut MultiBufs<T>, g: Regions, radii: &[(usize, usize)], border: Border, simd: bool));

/// Separable 2-D running extrema for several radius pairs `radii[k] = (rs, rt)` at
/// once, written interleaved: `out[(j·w + i)·c + k]` (c = `radii.len()`) is the
/// extremum over `[i − rs, i + rs] × [j − rt, j + rt]` for `radii[k]`. Only the
/// outputs given are computed. Same values as [`filter_2d_rows`] per radius pair
/// (tests), whatever the thread count.
///
/// Why not c calls of [`filter_2d_rows`]: each would read the source again and
/// write its channel at stride c over the whole output (c read-modify-write
/// passes over memory), and each needs scratch planes as large as the output
/// (fresh pages: page faults). Here one task runs the vertical pass of a strip for
/// every radius while the strip is in cache, into per-thread buffers, and stores
/// the results in the output buffer itself ([`Regions`]); then one horizontal task
/// per row block turns its own region into its interleaved output rows.
pub fn filter_2d_multi<T: Lane>(
    src: &[T],
    w: usize,
    h: usize,
    radii: &[(usize, usize)],
    border: Border,
    out_max: Option<&mut [T]>,
    out_min: Option<&mut [T]>,
) {
    filter_2d_multi_impl(src, w, h, radii, border, out_max, out_min, has_avx2())
}

/// [`filter_2d_multi`]; `simd = false` forces the portable transposes (tests
/// compare both).
#[allow(clippy::too_many_arguments)]
fn filter_2d_multi_impl<T: Lane>(
    src: &[T],
    w: usize,
    h: usize,
    radii: &[(usize, usize)],
    border: Border,
    mut out_max: Option<&mut [T]>,
    mut out_min: Option<&mut [T]>,
    simd: bool,
) {
    let c = radii.len();
    assert_eq!(src.len(), w * h, "src must hold w*h values");
    for o in [&out_max, &out_min].into_iter().flatten() {
        assert_eq!(o.len(), w * h * c, "outputs must hold w*h*c values");
    }
    let which = Which {
        max: out_max.is_some(),
        min: out_min.is_some(),
    };
    if w == 0 || h == 0 || c == 0 || !(which.max || which.min) {
        return;
    }
    let g = Regions {
        w,
        h,
        c,
        strips: w.div_ceil(VLANES),
    };
    // Vertical pass: one task per strip, all radii, through per-thread buffers.
    let pmax = out_max.as_mut().map(|o| SharedOut(o.as_mut_ptr()));
    let pmin = out_min.as_mut().map(|o| SharedOut(o.as_mut_ptr()));
    let z = [T::default(); VLANES];
    let pad = radii
        .iter()
        .map(|&(_, rt)| pad_for(h, rt, border))
        .max()
        .unwrap_or(0);
    let strip_pool = Mutex::new(Vec::new());
    (0..g.strips).into_par_iter().for_each_init(
        || {
            Recycled::take(&strip_pool, || {
                (
                    vec![z; h + 2 * pad],
                    vec![z; if which.max { h } else { 0 }],
                    vec![z; if which.min { h } else { 0 }],
                )
            })
        },
        |bufs, s| {
            let (p, a, b) = &mut **bufs;
            let store = |k: usize, a: &[[T; VLANES]], b: &[[T; VLANES]]| {
                // SAFETY: the buffers hold w·h·c elements (asserted above); (s, k)
                // indices are disjoint from every other task's; the buffers are not
                // otherwise accessed until this parallel loop has finished.
                unsafe {
                    if let Some(p) = pmax {
                        store_strip(p, g, s, k, a);
                    }
                    if let Some(p) = pmin {
                        store_strip(p, g, s, k, b);
                    }
                }
            };
            mstrip(s, src, w, h, radii, border, which, pad, p, a, b, &store);
        },
    );
    // Horizontal pass, one task per block of LANES rows, in place.
    let blocks = h.div_ceil(LANES);
    let chunk = LANES * w * c;
    let mut mi = out_max.map(|o| o.chunks_mut(chunk));
    let mut ni = out_min.map(|o| o.chunks_mut(chunk));
    let tasks: Vec<OutPair<'_, T>> = (0..blocks)
        .map(|_| {
            (
                mi.as_mut().map(|it| it.next().unwrap()),
                ni.as_mut().map(|it| it.next().unwrap()),
            )
        })
        .collect();
    let zl = [T::default(); LANES];
    let block_pool = Mutex::new(Vec::new());
    tasks.into_par_iter().enumerate().for_each_init(
        || {
            Recycled::take(&block_pool, || MultiBufs {
                t: radii
                    .iter()
                    .map(|&(rs, _)| vec![zl; w + 2 * pad_for(w, rs, border)])
                    .collect(),
                o: (0..c).map(|_| vec![zl; w]).collect(),
            })
        },
        |bufs, (b, (dmax, dmin))| mblock(b, dmax, dmin, &mut **bufs, g, radii, border, simd),
    );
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

    /// Interleaves per-radius `max_min_2d` results (the brute-force-tested path) the
    /// way [`filter_2d_multi`] lays them out.
    fn multi_reference<T: Lane>(
        src: &[T],
        w: usize,
        h: usize,
        radii: &[(usize, usize)],
        b: Border,
    ) -> (Vec<T>, Vec<T>) {
        let c = radii.len();
        let mut mx = vec![T::default(); w * h * c];
        let mut mn = vec![T::default(); w * h * c];
        for (k, &(rs, rt)) in radii.iter().enumerate() {
            let (a, bb) = max_min_2d(src, w, h, rs, rt, b);
            for p in 0..w * h {
                mx[p * c + k] = a[p];
                mn[p * c + k] = bb[p];
            }
        }
        (mx, mn)
    }

    /// Runs the multi path with and without the AVX2 transposes, for each subset of
    /// outputs, and checks every result equals the reference.
    fn check_multi<T: Lane + std::fmt::Debug + PartialEq>(
        src: &[T],
        w: usize,
        h: usize,
        radii: &[(usize, usize)],
        b: Border,
    ) {
        let c = radii.len();
        let (rmx, rmn) = multi_reference(src, w, h, radii, b);
        for simd in [false, true] {
            for (want_max, want_min) in [(true, true), (true, false), (false, true)] {
                let mut mx = vec![T::default(); if want_max { w * h * c } else { 0 }];
                let mut mn = vec![T::default(); if want_min { w * h * c } else { 0 }];
                filter_2d_multi_impl(
                    src,
                    w,
                    h,
                    radii,
                    b,
                    want_max.then_some(&mut mx[..]),
                    want_min.then_some(&mut mn[..]),
                    simd,
                );
                if want_max {
                    assert_eq!(mx, rmx, "max {w}x{h} {radii:?} {b:?} simd={simd}");
                }
                if want_min {
                    assert_eq!(mn, rmn, "min {w}x{h} {radii:?} {b:?} simd={simd}");
                }
            }
        }
    }

    #[test]
    fn transpose16_matches_scalar() {
        if !has_avx2() {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        for seed in 1..20u64 {
            let v: Vec<u16> = values(16 * 40, seed, 65536)
                .iter()
                .map(|x| (x * 65535.0) as u16)
                .collect();
            // Input rows at irregular offsets, output with a stride wider than 16.
            let rows: [*const u16; 16] = std::array::from_fn(|q| v[(q * 37) % 500..].as_ptr());
            let stride = 21;
            let mut out = vec![0u16; 16 * stride];
            // SAFETY: AVX2 checked; every input row has 16+ elements; output 16 rows of `stride`.
            unsafe { transpose16_u16(&rows, out.as_mut_ptr(), stride) };
            for l in 0..16 {
                for q in 0..16 {
                    assert_eq!(out[l * stride + q], v[(q * 37) % 500 + l]);
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Sizes from tiny to several strips and row blocks (odd ones included), 1–4
        /// radius pairs up to wider than the image, both borders, u16/u8/f32.
        #[test]
        fn multi_matches_per_radius(w in 1usize..200, h in 1usize..70, radii in proptest::collection::vec((0usize..220, 0usize..90), 1..=4),
                                    seed in any::<u64>(), wrap in any::<bool>(), levels in 2u64..70000) {
            let b = if wrap { Border::Wrap } else { Border::Clamp };
            let f = values(w * h, seed, levels);
            let u16s: Vec<u16> = f.iter().map(|x| (x * 65535.0) as u16).collect();
            check_multi(&u16s, w, h, &radii, b);
            let u8s: Vec<u8> = f.iter().map(|x| (x * 255.0) as u8).collect();
            check_multi(&u8s, w, h, &radii[..1], b);
            check_multi(&f, w, h, &radii[..1], b);
        }
    }

    #[test]
    fn multi_fixed_large_cases() {
        for &(w, h) in &[(64, 16), (129, 33), (300, 48), (65, 17)] {
            for b in [Border::Wrap, Border::Clamp] {
                let src: Vec<u16> = values(w * h, (w * 7 + h) as u64, 65536)
                    .iter()
                    .map(|x| (x * 65535.0) as u16)
                    .collect();
                check_multi(&src, w, h, &[(1, 1), (5, 2), (40, 9), (w + 3, h + 2)], b);
                check_multi(&src, w, h, &[(3, 4), (w, 1)], b);
                check_multi(&src, w, h, &[(2, 7)], b);
                check_multi(&src, w, h, &[(0, 0), (9, 9), (17, 3)], b);
            }
        }
    }

    /// A bundle-sized case with partial strips and row blocks (1000 = 15·64 + 40 =
    /// 62·16 + 8) and the default δ radii; `multi_equals_reference_4096` (ignored,
    /// run with `--ignored`) checks the benchmark's 4096² size.
    fn check_large(w: usize, h: usize) {
        let src: Vec<u16> = values(w * h, 12345, 65536)
            .iter()
            .map(|x| (x * 65535.0) as u16)
            .collect();
        let radii: Vec<(usize, usize)> = [32usize, 16, 8, 4]
            .iter()
            .map(|d| (w / d + 1, h / d + 1))
            .collect();
        let c = radii.len();
        let (rmx, rmn) = multi_reference(&src, w, h, &radii, Border::Wrap);
        let mut mx = vec![0u16; w * h * c];
        let mut mn = vec![0u16; w * h * c];
        filter_2d_multi(
            &src,
            w,
            h,
            &radii,
            Border::Wrap,
            Some(&mut mx),
            Some(&mut mn),
        );
        assert!(mx == rmx && mn == rmn, "{w}x{h}");
    }

    #[test]
    fn multi_equals_reference_1000() {
        check_large(1000, 1000);
    }

    #[test]
    #[ignore]
    fn multi_equals_reference_4096() {
        check_large(4096, 4096);
    }

    /// Brute-force reference for the multi path on any lane type, interleaved like
    /// [`filter_2d_multi`]: every window position resolved one by one through
    /// [`Border::resolve`], rows first, then columns (max and min are separable).
    fn brute_multi<T: Lane>(
        src: &[T],
        w: usize,
        h: usize,
        radii: &[(usize, usize)],
        b: Border,
    ) -> (Vec<T>, Vec<T>) {
        let c = radii.len();
        let mut mx = vec![T::default(); w * h * c];
        let mut mn = vec![T::default(); w * h * c];
        let pick = |a: T, v: T, max: bool| if (v > a) == max && v != a { v } else { a };
        for (k, &(rs, rt)) in radii.iter().enumerate() {
            for max in [true, false] {
                let mut rows = vec![T::default(); w * h];
                for j in 0..h {
                    for i in 0..w {
                        let mut a = src[j * w + i];
                        for di in -(rs as i64)..=rs as i64 {
                            a = pick(a, src[j * w + b.resolve(i as i64 + di, w)], max);
                        }
                        rows[j * w + i] = a;
                    }
                }
                let out = if max { &mut mx } else { &mut mn };
                for j in 0..h {
                    for i in 0..w {
                        let mut a = rows[j * w + i];
                        for dj in -(rt as i64)..=rt as i64 {
                            a = pick(a, rows[b.resolve(j as i64 + dj, h) * w + i], max);
                        }
                        out[(j * w + i) * c + k] = a;
                    }
                }
            }
        }
        (mx, mn)
    }

    /// Inputs for [`multi_matches_brute_force`]: random with few or many levels,
    /// constant, one spike up or down on a constant map, extremes at the corners.
    fn adversarial(kind: u8, w: usize, h: usize, seed: u64) -> Vec<u16> {
        let n = w * h;
        let spot = (seed as usize) % n;
        match kind % 6 {
            0 => values(n, seed, 65536)
                .iter()
                .map(|x| (x * 65535.0) as u16)
                .collect(),
            1 => values(n, seed, 3)
                .iter()
                .map(|x| (x * 2.0) as u16)
                .collect(),
            2 => vec![(seed % 65536) as u16; n],
            3 => (0..n).map(|p| if p == spot { 65535 } else { 7 }).collect(),
            4 => (0..n).map(|p| if p == spot { 0 } else { 40000 }).collect(),
            _ => (0..n)
                .map(|p| match p {
                    0 => 65535,
                    p if p == n - 1 => 0,
                    p if p == w - 1 => 1,
                    _ => 30000 + (p % 5) as u16,
                })
                .collect(),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(160))]
        /// The multi path (padded kernels, radius-major regions; AVX2 and portable
        /// transposes, each subset of outputs) against the brute-force reference:
        /// 1×1, 1×N, N×1, odd and multi-strip sizes, radii from 0 to well past the
        /// image (every radius at once or alone), both borders, adversarial inputs;
        /// u16 everywhere, u8 and f32 on the same cases.
        #[test]
        fn multi_matches_brute_force(
            shape in prop_oneof![
                Just((1usize, 1usize)),
                (1usize..150).prop_map(|n| (1, n)),
                (1usize..150).prop_map(|n| (n, 1)),
                (1usize..140, 1usize..40),
            ],
            radii in proptest::collection::vec((0usize..160, 0usize..160), 1..=4),
            kind in 0u8..6, seed in any::<u64>(), wrap in any::<bool>(),
        ) {
            let (w, h) = shape;
            let b = if wrap { Border::Wrap } else { Border::Clamp };
            let src = adversarial(kind, w, h, seed);
            let (rmx, rmn) = brute_multi(&src, w, h, &radii, b);
            let c = radii.len();
            for simd in [false, true] {
                for (want_max, want_min) in [(true, true), (true, false), (false, true)] {
                    let mut mx = vec![0u16; if want_max { w * h * c } else { 0 }];
                    let mut mn = vec![0u16; if want_min { w * h * c } else { 0 }];
                    filter_2d_multi_impl(&src, w, h, &radii, b, want_max.then_some(&mut mx[..]), want_min.then_some(&mut mn[..]), simd);
                    if want_max {
                        prop_assert_eq!(&mx, &rmx, "max {}x{} {:?} {:?} simd={}", w, h, radii, b, simd);
                    }
                    if want_min {
                        prop_assert_eq!(&mn, &rmn, "min {}x{} {:?} {:?} simd={}", w, h, radii, b, simd);
                    }
                }
            }
            let u8s: Vec<u8> = src.iter().map(|v| (v >> 8) as u8).collect();
            let f32s: Vec<f32> = src.iter().map(|&v| v as f32 / 65535.0).collect();
            let (bx, bn) = brute_multi(&u8s, w, h, &radii, b);
            let (mut x, mut n) = (vec![0u8; w * h * c], vec![0u8; w * h * c]);
            filter_2d_multi(&u8s, w, h, &radii, b, Some(&mut x), Some(&mut n));
            prop_assert!(x == bx && n == bn, "u8 {}x{} {:?} {:?}", w, h, radii, b);
            let (bx, bn) = brute_multi(&f32s, w, h, &radii, b);
            let (mut x, mut n) = (vec![0f32; w * h * c], vec![0f32; w * h * c]);
            filter_2d_multi(&f32s, w, h, &radii, b, Some(&mut x), Some(&mut n));
            prop_assert_eq!(bits(&x), bits(&bx), "f32 max {}x{} {:?} {:?}", w, h, radii, b);
            prop_assert_eq!(bits(&n), bits(&bn), "f32 min {}x{} {:?} {:?}", w, h, radii, b);
        }
    }

    /// The padded kernel against the fetch kernel (which the brute-force tests
    /// cover) on single lines, every radius that needs padding, both borders.
    #[test]
    fn padded_kernel_matches_fetch_kernel() {
        for n in 1..70usize {
            let line = values(n, n as u64 * 3 + 1, 50);
            for b in [Border::Wrap, Border::Clamp] {
                for r in (0..n).filter(|&r| !full_window(n, r, b)) {
                    let mut x = vec![[0f32; 1]; n + 2 * r];
                    for (d, v) in x[r..r + n].iter_mut().zip(&line) {
                        *d = [*v];
                    }
                    fill_pads(&mut x, r, n, b);
                    let (mut a, mut m) = (vec![[0f32; 1]; n], vec![[0f32; 1]; n]);
                    kernel_padded::<f32, 1, true>(&x, n, r, &mut a);
                    kernel_padded::<f32, 1, false>(&x, n, r, &mut m);
                    let (rx, rn) = max_min_1d(&line, r, b);
                    let a: Vec<f32> = a.iter().map(|v| v[0]).collect();
                    let m: Vec<f32> = m.iter().map(|v| v[0]).collect();
                    assert_eq!(bits(&a), bits(&rx), "max n={n} r={r} {b:?}");
                    assert_eq!(bits(&m), bits(&rn), "min n={n} r={r} {b:?}");
                }
            }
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
