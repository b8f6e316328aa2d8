//! Dense time: robustness over signals sampled at irregular times, each sample's value holding
//! until the next sample and the last for ever (piecewise-constant, right-continuous), as
//! RTAMT's dense-time monitor reads them. docs/DESIGN.md §2.7.
//!
//! A result is again piecewise constant: its values on the changes points it returns. Bounds
//! are times (the bound formula's steps times `unit` seconds). A window `F[a,b] phi` at `t` is
//! the maximum of `phi` over `[t+a, t+b]`: the segment `[s, e)` of `phi` counts where
//! `s <= t + b` and `t + a < e`, so the
//! segments that count at `t` are a contiguous run whose two ends only move forward as `t`
//! grows, and a monotone deque gives each value in O(1) amortised. Past windows mirror it
//! (`s <= t - a`, `t - b < e`), cut at the domain's start. Until and since follow RTAMT's
//! dense-time evaluation: the untimed until by a backward pass over the merged pieces, and
//! `p U[a,b] q` as `F[a,b] q & G[0,a] (p U q)`.

use super::window::MonoDeque;

use super::plan::Node;
use super::value::{Direction, Max, Min, Value, vmax, vmin};
use crate::error::{Error, Result};

/// A piecewise-constant signal: `values[k]` holds on `[times[k], times[k + 1])`, and the last
/// at the point `times[last]`, the end of the domain.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseSignal<V> {
    /// Change points, strictly increasing.
    pub times: Vec<f64>,
    /// The value from each change point on.
    pub values: Vec<V>,
}

/// Robustness over dense time of `root`, whose signals are `columns` (each sampled at its
/// own times; the last value holds for ever, as RTAMT reads it), from the latest first
/// sample on; `unit` is the length in seconds of one step of the bound formula's intervals.
pub(crate) fn eval(
    root: &Node,
    columns: &[DenseSignal<f64>],
    used: &[usize],
    unit: f64,
) -> Result<DenseSignal<f64>> {
    // The time span is that of the signals the formula reads, or of all of them for one that
    // reads none (a constant).
    let read: Vec<&DenseSignal<f64>> = if used.is_empty() {
        columns.iter().collect()
    } else {
        used.iter().map(|&k| &columns[k]).collect()
    };
    let grid = common_grid(&read)?;
    let sampled: Vec<Vec<f64>> = columns.iter().map(|c| resample(c, &grid)).collect();
    let ev = Dense { grid: &grid, columns: &sampled, unit };
    let out = ev.eval::<f64>(root)?;
    Ok(compress(out))
}

/// The change points of the columns the formula reads, from the latest first sample on.
fn common_grid(columns: &[&DenseSignal<f64>]) -> Result<Vec<f64>> {
    if columns.is_empty() || columns.iter().any(|c| c.times.is_empty()) {
        return Err(Error::Dense { why: "the signals have no common time span" });
    }
    // As RTAMT: from the latest first sample on, a signal that ends first holding its last
    // value to the end of the longest.
    let start =
        columns.iter().filter_map(|c| c.times.first().copied()).fold(f64::NEG_INFINITY, f64::max);
    let mut grid = Vec::new();
    let mut union = Vec::new();
    for c in columns {
        union.clear();
        union_sorted(
            grid.iter().copied(),
            c.times.iter().copied().filter(|&t| t >= start),
            &mut union,
        );
        std::mem::swap(&mut grid, &mut union);
    }
    Ok(grid)
}

/// The column's value at every grid time (the last sample at or before it).
/// Zeros for a signal without samples: one the formula does not read (those it reads have
/// samples, `common_grid`), so the zeros are never used.
fn resample(c: &DenseSignal<f64>, grid: &[f64]) -> Vec<f64> {
    if c.values.is_empty() {
        return vec![0.0; grid.len()];
    }
    let mut k = 0;
    grid.iter()
        .map(|&t| {
            while k + 1 < c.times.len() && c.times[k + 1] <= t {
                k += 1;
            }
            c.values[k]
        })
        .collect()
}

/// Drops change points whose value equals the one before.
fn compress<V: Value>(s: DenseSignal<V>) -> DenseSignal<V> {
    let mut out = DenseSignal { times: Vec::new(), values: Vec::new() };
    for (t, v) in s.times.into_iter().zip(s.values) {
        if out.values.last() != Some(&v) {
            out.times.push(t);
            out.values.push(v);
        }
    }
    out
}

struct Dense<'a> {
    grid: &'a [f64],
    columns: &'a [Vec<f64>],
    unit: f64,
}

impl Dense<'_> {
    fn bound(&self, steps: u64) -> f64 {
        if steps >= u64::from(crate::ast::Interval::UNBOUNDED) {
            f64::INFINITY
        } else {
            steps as f64 * self.unit
        }
    }

    fn eval<V: Value>(&self, node: &Node) -> Result<DenseSignal<V>> {
        let pointwise = |values: Vec<V>| DenseSignal { times: self.grid.to_vec(), values };
        Ok(match node {
            Node::Const(b) => pointwise(vec![V::constant(*b); self.grid.len()]),
            Node::Pred { lhs, cmp, rhs, span } => {
                let mut values = Vec::with_capacity(self.grid.len());
                let mut row = vec![0.0; self.columns.len()];
                for k in 0..self.grid.len() {
                    for (r, c) in row.iter_mut().zip(self.columns) {
                        *r = c[k];
                    }
                    let (l, r) = (lhs.at(&row), rhs.at(&row));
                    if (l - r).is_nan() {
                        return Err(Error::DenseOverflow { span: *span, time: self.grid[k] });
                    }
                    values.push(V::compare(l, *cmp, r));
                }
                pointwise(values)
            }
            Node::Not(a) => {
                let mut s = self.eval::<V>(a)?;
                s.values.iter_mut().for_each(|v| *v = v.negate());
                s
            }
            Node::And(cs) | Node::Or(cs) => {
                let and = matches!(node, Node::And(_));
                let mut acc: Option<DenseSignal<V>> = None;
                for c in cs {
                    let s = self.eval::<V>(c)?;
                    acc = Some(match acc {
                        None => s,
                        Some(a) => merge(&a, &s, |x, y| if and { vmin(x, y) } else { vmax(x, y) }),
                    });
                }
                acc.unwrap_or_else(|| pointwise(vec![V::constant(and); self.grid.len()]))
            }
            Node::Always { lo, hi, child } => {
                self.window::<V, Min>(&self.eval(child)?, self.bound(*lo), self.bound(*hi), false)
            }
            Node::Eventually { lo, hi, child } => {
                self.window::<V, Max>(&self.eval(child)?, self.bound(*lo), self.bound(*hi), false)
            }
            Node::Once { lo, hi, child } => {
                self.window::<V, Max>(&self.eval(child)?, self.bound(*lo), self.bound(*hi), true)
            }
            Node::Historically { lo, hi, child } => {
                self.window::<V, Min>(&self.eval(child)?, self.bound(*lo), self.bound(*hi), true)
            }
            // RTAMT's dense until: the untimed until over the merged pieces, and for a window
            // `F[a,b] q & G[0,a] (p U q)` (the decomposition RTAMT evaluates); since mirrored.
            Node::Until { lo, hi, lhs, rhs } | Node::Since { lo, hi, lhs, rhs } => {
                let past = matches!(node, Node::Since { .. });
                let (p, q) = (self.eval::<V>(lhs)?, self.eval::<V>(rhs)?);
                let untimed = untimed(&p, &q, past);
                let (a, b) = (self.bound(*lo), self.bound(*hi));
                if *lo == 0 && b.is_infinite() {
                    untimed
                } else {
                    let reach = self.window::<V, Max>(&q, a, b, past);
                    let hold = if *lo > 0 {
                        self.window::<V, Min>(&untimed, 0.0, a, past)
                    } else {
                        untimed
                    };
                    merge(&reach, &hold, vmin)
                }
            }
        })
    }

    /// `F[a,b]`/`G[a,b]` (`past` false) or `once`/`historically` of `s`, on the domain of
    /// the grid (see the module docs).
    fn window<V: Value, D: Direction>(
        &self,
        s: &DenseSignal<V>,
        a: f64,
        b: f64,
        past: bool,
    ) -> DenseSignal<V> {
        let start = self.grid[0];
        let n = s.times.len();
        // Segment k is [times[k], next(k)); the last value holds for ever (RTAMT's reading).
        let next = |k: usize| if k + 1 < n { s.times[k + 1] } else { f64::INFINITY };
        // The times where the set of segments that count can change: where each segment
        // enters and where it leaves, two sequences that grow with `k`, merged.
        let (enter, leave): (f64, f64) = if past { (a, b) } else { (-b, -a) };
        let later = |t: &f64| t.is_finite() && *t > start;
        let mut points: Vec<f64> = Vec::with_capacity(2 * n + 1);
        points.push(start);
        union_sorted(
            s.times.iter().map(|&t| t + enter).filter(later),
            (0..n).map(|k| next(k) + leave).filter(later),
            &mut points,
        );
        // Whether segment k counts at `t`, tested in the form its change points were built in
        // (`times[k] - b`, `next(k) - a`; mirrored for the past), so that a segment enters and
        // leaves exactly at its points, without a rounding round trip.
        let counts = |k: usize, t: f64| -> bool {
            if past {
                s.times[k] + a <= t && t < next(k) + b
            } else {
                s.times[k] - b <= t && t < next(k) - a
            }
        };
        let mut deque = MonoDeque::<V, D>::new();
        let (mut lo, mut hi) = (0usize, 0usize); // segments lo..hi have entered
        let mut values = Vec::with_capacity(points.len());
        for &t in &points {
            // Enter every segment whose start is reached.
            while hi < n && (if past { s.times[hi] + a <= t } else { s.times[hi] - b <= t }) {
                deque.push(hi as u64, s.values[hi]);
                hi += 1;
            }
            // Leave the segments that no longer count (they leave in order).
            while lo < hi && !counts(lo, t) {
                lo += 1;
            }
            deque.evict_below(lo as u64);
            values.push(deque.front().unwrap_or_else(D::empty));
        }
        // Compressed, so that nested windows do not multiply their points level by level.
        compress(DenseSignal { times: points, values })
    }
}

/// The untimed `p U q` (or with `past` `p S q`) over the pieces of both: on each piece,
/// `max(min(p, q), min(p, next))` with `next` the value on the following piece (the previous
/// one for since; `-inf` past the last, or before the first).
fn untimed<V: Value>(p: &DenseSignal<V>, q: &DenseSignal<V>, past: bool) -> DenseSignal<V> {
    let both = merge(p, q, |x, y| (x, y));
    let mut values = vec![V::BOTTOM; both.times.len()];
    let mut carry = V::BOTTOM;
    let order: Box<dyn Iterator<Item = usize>> =
        if past { Box::new(0..both.times.len()) } else { Box::new((0..both.times.len()).rev()) };
    for k in order {
        let (pv, qv) = both.values[k];
        carry = vmax(vmin(pv, qv), vmin(pv, carry));
        values[k] = carry;
    }
    DenseSignal { times: both.times, values }
}

/// `f` of two piecewise-constant signals on the union of their change points.
fn merge<V: Copy, W: Copy, X>(
    a: &DenseSignal<V>,
    b: &DenseSignal<W>,
    f: impl Fn(V, W) -> X,
) -> DenseSignal<X> {
    let mut times = Vec::with_capacity(a.times.len() + b.times.len());
    union_sorted(a.times.iter().copied(), b.times.iter().copied(), &mut times);
    let (mut i, mut j) = (0, 0);
    let values = times
        .iter()
        .map(|&t| {
            while i + 1 < a.times.len() && a.times[i + 1] <= t {
                i += 1;
            }
            while j + 1 < b.times.len() && b.times[j + 1] <= t {
                j += 1;
            }
            f(a.values[i], b.values[j])
        })
        .collect();
    DenseSignal { times, values }
}

/// Appends to `out` the union of two sequences sorted by `total_cmp`, in that order and
/// without a value equal to the one before (what sorting the two together and dropping
/// repeats would give, in one linear pass). `out` may already end with a value of its own.
fn union_sorted(a: impl Iterator<Item = f64>, b: impl Iterator<Item = f64>, out: &mut Vec<f64>) {
    let (mut a, mut b) = (a.peekable(), b.peekable());
    loop {
        let next = match (a.peek(), b.peek()) {
            (Some(x), Some(y)) => {
                if x.total_cmp(y).is_le() {
                    a.next()
                } else {
                    b.next()
                }
            }
            (Some(_), None) => a.next(),
            (None, _) => b.next(),
        };
        let Some(t) = next else { break };
        if out.last() != Some(&t) {
            out.push(t);
        }
    }
}
