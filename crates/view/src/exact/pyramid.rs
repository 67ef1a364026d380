//! Maximum mip pyramid over bilinear cells (the maximum-mipmap idea of
//! Tevs, Ihrke & Seidel 2008).
//!
//! Level 0 holds, per cell, the maximum of its four corner texels: inside a
//! cell the bilinear patch is a convex combination of its corners, so it never
//! exceeds that maximum. Level `l` holds the maximum over the `2^l × 2^l`
//! block of level-0 cells `[bx·2^l, (bx+1)·2^l) × [by·2^l, (by+1)·2^l)`
//! (clipped to the grid), built from its `2 × 2` children. The top level is a
//! single block covering every cell.
//!
//! Only maxima are kept: the first hit of a ray that starts above the surface
//! is found by skipping blocks the ray passes *above*; a minimum pyramid would
//! only tell that a block is entirely below the ray, which for a first hit
//! means the entry point itself (handled by the `f(0)` test), so it would be
//! built and never read.

/// One level of the pyramid: `nx × ny` block maxima, row-major.
#[derive(Debug, Clone)]
struct Level {
    nx: usize,
    ny: usize,
    max: Vec<f32>,
}

/// Block maxima of the cell grid at every level, level 0 = single cells.
#[derive(Debug, Clone)]
pub(crate) struct MaxPyramid {
    levels: Vec<Level>,
}

impl MaxPyramid {
    /// Builds the pyramid over an `nx × ny` cell grid (both ≥ 1) whose level-0
    /// values are `cell_max` (row-major, `nx * ny` values).
    pub(crate) fn build(nx: usize, ny: usize, cell_max: Vec<f32>) -> Self {
        assert!(nx > 0 && ny > 0 && cell_max.len() == nx * ny);
        let mut levels = vec![Level {
            nx,
            ny,
            max: cell_max,
        }];
        // Each level at least halves the larger side, so this ends after
        // ceil(log2(max(nx, ny))) levels.
        while {
            let l = levels.last().expect("level 0 exists");
            l.nx > 1 || l.ny > 1
        } {
            let prev = levels.last().expect("level 0 exists");
            let nx2 = prev.nx.div_ceil(2);
            let ny2 = prev.ny.div_ceil(2);
            let mut max = Vec::with_capacity(nx2 * ny2);
            for by in 0..ny2 {
                let y0 = 2 * by;
                let y1 = (y0 + 1).min(prev.ny - 1);
                for bx in 0..nx2 {
                    let x0 = 2 * bx;
                    let x1 = (x0 + 1).min(prev.nx - 1);
                    let m = prev.max[y0 * prev.nx + x0]
                        .max(prev.max[y0 * prev.nx + x1])
                        .max(prev.max[y1 * prev.nx + x0])
                        .max(prev.max[y1 * prev.nx + x1]);
                    max.push(m);
                }
            }
            levels.push(Level {
                nx: nx2,
                ny: ny2,
                max,
            });
        }
        MaxPyramid { levels }
    }

    /// Index of the top level (a single block).
    #[inline]
    pub(crate) fn top(&self) -> usize {
        self.levels.len() - 1
    }

    /// Maximum over block `(bx, by)` of `level` (indices within that level).
    #[inline]
    pub(crate) fn max(&self, level: usize, bx: usize, by: usize) -> f32 {
        let l = &self.levels[level];
        l.max[by * l.nx + bx]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every block value equals the brute-force maximum over its cells.
    #[test]
    fn blocks_are_maxima_of_their_cells() {
        for (nx, ny) in [(1, 1), (1, 7), (5, 1), (3, 5), (8, 8), (9, 4)] {
            let cells: Vec<f32> = (0..nx * ny)
                .map(|k| ((k * 7919) % 101) as f32 / 100.0)
                .collect();
            let p = MaxPyramid::build(nx, ny, cells.clone());
            assert_eq!(p.levels[p.top()].nx, 1);
            assert_eq!(p.levels[p.top()].ny, 1);
            for level in 0..=p.top() {
                let l = &p.levels[level];
                for by in 0..l.ny {
                    for bx in 0..l.nx {
                        let mut want = f32::NEG_INFINITY;
                        for cy in (by << level)..((by + 1) << level).min(ny) {
                            for cx in (bx << level)..((bx + 1) << level).min(nx) {
                                want = want.max(cells[cy * nx + cx]);
                            }
                        }
                        assert_eq!(
                            p.max(level, bx, by),
                            want,
                            "level {level} block ({bx},{by}) of {nx}x{ny}"
                        );
                    }
                }
            }
        }
    }
}
