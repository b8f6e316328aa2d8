//! Offline window operators by block decomposition (van Herk / Gil-Werman): O(N) whatever the
//! window, in a few branch-free passes.
//!
//! The online monitor runs the monotone-deque versions of the same operators (`window.rs`,
//! `until.rs`); the deque's data-dependent pops cost a branch misprediction per sample, which
//! made it 3-5x slower than these passes on whole arrays. Both are tested against the
//! definitions and against each other.
//!
//! With blocks of `W` samples aligned at 0, a window `[s, s + W - 1]` starting inside block `k`
//! is the suffix of block `k` from `s` joined with the prefix of block `k + 1` up to
//! `s + W - 1`; running extrema of every block, forwards and backwards, give both halves.

use super::value::{Direction, Min, Value, vmax, vmin};

/// The better of two values for `D` (max for `Max`, min for `Min`).
#[inline]
fn pick<V: Value, D: Direction>(a: V, b: V) -> V {
    D::pick(a, b)
}

/// Blocks scanned together: each running extremum is a chain of dependent operations, and
/// interleaving independent blocks keeps the pipeline full (about 3x faster than one chain).
const LANES: usize = 4;

/// Running extrema of every block of `w` samples: `suffix[i]` from `i` to the block end,
/// and `x[i]` (in place) from the block start to `i`.
fn scan<V: Value, D: Direction>(x: &mut [V], suffix: &mut [V], w: usize) {
    let n = x.len();
    let group = LANES * w;
    let full = n / group * group;
    for base in (0..full).step_by(group) {
        let mut m = [D::empty(); LANES];
        for i in (0..w).rev() {
            for (lane, m) in m.iter_mut().enumerate() {
                let at = base + lane * w + i;
                *m = pick::<V, D>(*m, x[at]);
                suffix[at] = *m;
            }
        }
        let mut m = [D::empty(); LANES];
        for i in 0..w {
            for (lane, m) in m.iter_mut().enumerate() {
                let at = base + lane * w + i;
                *m = pick::<V, D>(*m, x[at]);
                x[at] = *m;
            }
        }
    }
    for (xs, sufs) in x[full..].chunks_mut(w).zip(suffix[full..].chunks_mut(w)) {
        let mut m = D::empty();
        for (v, s) in xs.iter().zip(sufs.iter_mut()).rev() {
            m = pick::<V, D>(m, *v);
            *s = m;
        }
        let mut m = D::empty();
        for v in xs {
            m = pick::<V, D>(m, *v);
            *v = m;
        }
    }
}

/// `x[t] <- ext over x[t+lo ..= min(t+hi, n-1)]` (empty window: `D::empty()`), in place;
/// `suffix` is a work buffer.
pub(crate) fn window<V: Value, D: Direction>(x: &mut [V], lo: u64, hi: u64, suffix: &mut Vec<V>) {
    let n = x.len();
    let lo = usize::try_from(lo).unwrap_or(usize::MAX);
    // A window longer than the trace is the trace.
    let w = usize::try_from(hi.saturating_sub(lo as u64).saturating_add(1))
        .unwrap_or(usize::MAX)
        .min(n.max(1));
    suffix.clear();
    suffix.resize(n, D::empty());
    scan::<V, D>(x, suffix, w);
    // out[s - lo] reads prefix[s + w - 1] and suffix[s], both at or after s - lo: in place.
    for start in (lo.min(n) / w * w..n).step_by(w) {
        let end = start + w;
        for s in start.max(lo)..end.min(n) {
            let e = (s + (w - 1)).min(n - 1);
            x[s - lo] = if e < end { suffix[s] } else { pick::<V, D>(suffix[s], x[e]) };
        }
    }
    let defined = n.saturating_sub(lo);
    x[defined..].fill(D::empty());
}

/// `p <- p U[a,b] q` (paper semantics, truncated), in place; `q` is overwritten too.
///
/// `rho(p U[a,b] q, t) = min(rho(G[0,a] p, t), V(t + a))` with `V = p U[0,w] q`, `w = b - a`.
/// For `V`, a start `s` in block `k` (blocks of `w + 1`) has its window end `e` in block `k`
/// or `k + 1`; splitting the inner minimum of `p` at the block boundary,
/// `V(s) = max(SufU(s), min(SufMinP(s), PreU(e)))`, where within a block
/// `SufU(s) = min(p(s), max(q(s), SufU(s+1)))` is the until restricted to the block's suffix,
/// `SufMinP` the suffix minimum of `p`, and `PreU(e)` the until from the start of block `k + 1`
/// to `e`: a running maximum of `min(q(j), running min of p)`.
pub(crate) fn until<V: Value>(p: &mut [V], q: &mut [V], a: u64, b: u64, scratch: [&mut Vec<V>; 3]) {
    let n = p.len();
    let [suf_u, suf_p, pre_u] = scratch;
    let w = usize::try_from(b - a).unwrap_or(usize::MAX).min(n.max(1) - 1);
    let width = w + 1;
    for buf in [&mut *suf_u, &mut *suf_p, &mut *pre_u] {
        buf.clear();
        buf.resize(n, V::BOTTOM);
    }
    for start in (0..n).step_by(width) {
        let end = (start + width).min(n);
        let (mut u, mut m) = (V::BOTTOM, V::TOP);
        for i in (start..end).rev() {
            u = vmin(p[i], vmax(q[i], u));
            m = vmin(m, p[i]);
            suf_u[i] = u;
            suf_p[i] = m;
        }
        let (mut u, mut m) = (V::BOTTOM, V::TOP);
        for i in start..end {
            m = vmin(m, p[i]);
            u = vmax(u, vmin(q[i], m));
            pre_u[i] = u;
        }
    }
    for start in (0..n).step_by(width) {
        let end = start + width;
        for s in start..end.min(n) {
            let e = (s + w).min(n - 1);
            q[s] = if e < end { suf_u[s] } else { vmax(suf_u[s], vmin(suf_p[s], pre_u[e])) };
        }
    }
    window::<V, Min>(p, 0, a, suf_u);
    let a = usize::try_from(a).unwrap_or(usize::MAX);
    for (t, h) in p.iter_mut().enumerate() {
        *h = vmin(*h, q.get(t.saturating_add(a)).copied().unwrap_or(V::BOTTOM));
    }
}
