//! A bounding-volume hierarchy over the prisms' boxes (each prism lies in the
//! box of its six corners, [`super::Prism::corners`]): median splits on the
//! longest axis, leaves of up to [`LEAF`] prisms, an explicit stack with a
//! cap for queries. Deterministic (no parallel build).

// `!(a > b)` is deliberate: it is true when either side is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::Prism;

/// Most prisms per leaf.
pub const LEAF: usize = 4;
/// Deepest query stack (the tree depth is about log2(n / LEAF) + 1).
const MAX_STACK: usize = 128;

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: `first..first + count` in `order`; inner: `count == 0`, children `first`, `first + 1`.
    first: u32,
    count: u32,
}

/// A node as [`Bvh::flat`] gives it: `(min, max, first, count)`.
pub type FlatNode = ([f64; 3], [f64; 3], u32, u32);

/// The hierarchy.
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

fn bounds(p: &Prism) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in p.corners() {
        for k in 0..3 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    (lo, hi)
}

impl Bvh {
    /// Builds the hierarchy over `prisms`.
    pub fn new(prisms: &[Prism]) -> Bvh {
        let boxes: Vec<([f64; 3], [f64; 3])> = prisms.iter().map(bounds).collect();
        let mut order: Vec<u32> = (0..prisms.len() as u32).collect();
        let mut nodes = vec![Node {
            lo: [0.0; 3],
            hi: [0.0; 3],
            first: 0,
            count: 0,
        }];
        // (node index, range start, range end)
        let mut work = vec![(0usize, 0usize, order.len())];
        while let Some((ni, a, b)) = work.pop() {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for &i in &order[a..b] {
                let (l, h) = boxes[i as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(l[k]);
                    hi[k] = hi[k].max(h[k]);
                }
            }
            nodes[ni].lo = lo;
            nodes[ni].hi = hi;
            if b - a <= LEAF {
                nodes[ni].first = a as u32;
                nodes[ni].count = (b - a) as u32;
                continue;
            }
            let axis = (0..3)
                .max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y])))
                .unwrap_or(0);
            let mid = (a + b) / 2;
            let key = |i: &u32| {
                let (l, h) = boxes[*i as usize];
                l[axis] + h[axis]
            };
            order[a..b]
                .select_nth_unstable_by(mid - a, |x, y| key(x).total_cmp(&key(y)).then(x.cmp(y)));
            let left = nodes.len();
            nodes.push(nodes[ni]);
            nodes.push(nodes[ni]);
            nodes[ni].first = left as u32;
            nodes[ni].count = 0;
            work.push((left, a, mid));
            work.push((left + 1, mid, b));
        }
        Bvh { nodes, order }
    }

    /// Calls `visit(prism index)` for every prism whose box the ray
    /// `o + α·w`, `α ∈ [0, α_max]`, meets. Returns `false` if the stack cap
    /// was reached (some boxes unvisited).
    pub fn visit(
        &self,
        o: [f64; 3],
        w: [f64; 3],
        alpha_max: f64,
        mut visit: impl FnMut(u32),
    ) -> bool {
        let inv = w.map(|x| 1.0 / x);
        let hits = |n: &Node| -> bool {
            let (mut t0, mut t1) = (0.0f64, alpha_max);
            for k in 0..3 {
                if w[k] == 0.0 {
                    if o[k] < n.lo[k] || o[k] > n.hi[k] {
                        return false;
                    }
                    continue;
                }
                let (mut a, mut b) = ((n.lo[k] - o[k]) * inv[k], (n.hi[k] - o[k]) * inv[k]);
                if a > b {
                    std::mem::swap(&mut a, &mut b);
                }
                t0 = t0.max(a);
                t1 = t1.min(b);
            }
            t0 <= t1 * (1.0 + 1e-12) + 1e-15
        };
        let mut stack = [0u32; MAX_STACK];
        let mut top = 0usize;
        if self.nodes.is_empty() || !hits(&self.nodes[0]) {
            return true;
        }
        stack[0] = 0;
        top += 1;
        while top > 0 {
            top -= 1;
            let n = self.nodes[stack[top] as usize];
            if n.count > 0 {
                for &i in &self.order[n.first as usize..(n.first + n.count) as usize] {
                    visit(i);
                }
                continue;
            }
            for c in [n.first, n.first + 1] {
                if hits(&self.nodes[c as usize]) {
                    if top == MAX_STACK {
                        return false;
                    }
                    stack[top] = c;
                    top += 1;
                }
            }
        }
        true
    }

    /// The nodes (root first) as `(min, max, first, count)` — leaf: prisms
    /// `order[first..first + count]`; inner (`count == 0`): children `first`
    /// and `first + 1` — and the prism order the leaves index. For flattening
    /// into GPU buffers (`super::walk`).
    pub fn flat(&self) -> (Vec<FlatNode>, &[u32]) {
        (
            self.nodes
                .iter()
                .map(|n| (n.lo, n.hi, n.first, n.count))
                .collect(),
            &self.order,
        )
    }
}
