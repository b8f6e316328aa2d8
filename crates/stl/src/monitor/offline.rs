//! Offline evaluation: one whole-array pass per node, in place, truncated semantics.
//!
//! Every node writes its result over the buffer of its first operand; work buffers come from
//! a pool that the buffers freed by `&`, `|` and `U` return to. Windows and until use the
//! block decompositions of `blocks.rs`.

use super::blocks;
use super::plan::{Lin, LinAtom, Node};
use super::pools::Pools;

/// An empty column, for constant sides of a predicate.
const ZEROS: [f64; 0] = [];
use super::value::{Direction, Max, Min, Value, vmax, vmin};
use crate::error::{Error, Result};

/// The value of `root` at every sample `0..n` of `columns` (windows cut at `n - 1`).
pub(crate) fn eval<V: Value>(
    root: &Node,
    columns: &[&[f64]],
    n: usize,
    pools: &mut Pools,
) -> Result<Vec<V>> {
    let mut ev = Evaluator { columns, n, pools };
    ev.eval(root)
}

/// The value of `root` at sample 0 of `columns` alone (windows cut at `n - 1`, `n >= 1`).
///
/// Windows, `&`, `|` and `!` at the top fold their operands' samples directly: a window at
/// the root needs its child's values, not a slide over every start.
pub(crate) fn eval_first<V: Value>(
    root: &Node,
    columns: &[&[f64]],
    n: usize,
    pools: &mut Pools,
) -> Result<V> {
    let mut ev = Evaluator { columns, n, pools };
    ev.first(root)
}

struct Evaluator<'c, 'p> {
    columns: &'c [&'c [f64]],
    n: usize,
    pools: &'p mut Pools,
}

impl Evaluator<'_, '_> {
    fn take<V: Value>(&mut self) -> Vec<V> {
        V::pool(self.pools).pop().unwrap_or_default()
    }

    fn give<V: Value>(&mut self, buffer: Vec<V>) {
        V::pool(self.pools).push(buffer);
    }

    /// A buffer of `n` values (contents unspecified).
    fn buffer<V: Value>(&mut self) -> Vec<V> {
        let mut b = self.take::<V>();
        b.resize(self.n, V::BOTTOM);
        b
    }

    /// `constant + sum(c * atom)` at every sample, in vector passes (the order of `Lin::at`).
    fn linear(&mut self, e: &Lin) -> Vec<f64> {
        let mut out = self.take::<f64>();
        out.clear();
        out.resize(self.n, e.constant);
        for (c, atom) in &e.terms {
            let c = *c;
            if let LinAtom::Column(k) = atom {
                let xs = &self.columns[*k][..self.n];
                out.iter_mut().zip(xs).for_each(|(o, &x)| *o += c * x);
            } else {
                let xs = self.atom(atom);
                out.iter_mut().zip(&xs).for_each(|(o, &x)| *o += c * x);
                self.give(xs);
            }
        }
        out
    }

    /// An atom other than a column at every sample (the operations of `LinAtom::at`).
    fn atom(&mut self, atom: &LinAtom) -> Vec<f64> {
        let unary = |ev: &mut Self, inner: &Lin, f: fn(f64) -> f64| {
            let mut v = ev.linear(inner);
            v.iter_mut().for_each(|x| *x = f(*x));
            v
        };
        let binary = |ev: &mut Self, a: &Lin, b: &Lin, f: fn(f64, f64) -> f64| {
            let mut v = ev.linear(a);
            let w = ev.linear(b);
            v.iter_mut().zip(&w).for_each(|(x, &y)| *x = f(*x, y));
            ev.give(w);
            v
        };
        match atom {
            LinAtom::Column(k) => {
                let mut v = self.take::<f64>();
                v.clear();
                v.extend_from_slice(&self.columns[*k][..self.n]);
                v
            }
            LinAtom::Abs(inner) => unary(self, inner, f64::abs),
            LinAtom::Sqrt(inner) => unary(self, inner, f64::sqrt),
            LinAtom::Exp(inner) => unary(self, inner, f64::exp),
            LinAtom::Mul(a, b) => binary(self, a, b, |x, y| x * y),
            LinAtom::Div(a, b) => binary(self, a, b, |x, y| x / y),
            LinAtom::Pow(a, b) => binary(self, a, b, f64::powf),
        }
    }

    /// `once` (`Max`) or `historically` (`Min`) over `[t - hi, t - lo]`.
    fn past<V: Value, D: Direction>(&mut self, child: &Node, lo: u64, hi: u64) -> Result<Vec<V>> {
        let mut v = self.eval::<V>(child)?;
        let mut scratch = self.take::<V>();
        v.reverse();
        blocks::window::<V, D>(&mut v, lo, hi, &mut scratch);
        v.reverse();
        self.give(scratch);
        Ok(v)
    }

    fn eval<V: Value>(&mut self, node: &Node) -> Result<Vec<V>> {
        Ok(match node {
            Node::Const(b) => {
                let mut out = self.buffer::<V>();
                out.fill(V::constant(*b));
                out
            }
            Node::Pred { lhs, cmp, rhs, span } => {
                // Fused passes, with the per-sample arithmetic of the online monitor.
                let mut out = self.take::<V>();
                out.clear();
                let (columns, n, cmp) = (self.columns, self.n, *cmp);
                let affine = |e: &Lin| {
                    e.affine().map(|(c0, term)| match term {
                        Some((c1, k)) => (c0, c1, &columns[k][..n]),
                        None => (c0, 0.0, &ZEROS[..0]),
                    })
                };
                // Each branch computes `c0 + c1 * x` per side, as `Lin::at` does. Sides whose
                // difference is not a number (equal infinities of an overflow) are an error;
                // a robustness shows them as a NaN value, a Boolean verdict needs a scan. A
                // column against a constant needs none: constants are finite (the parser
                // refuses others), and an infinity minus a finite number is never NaN.
                let mut nan = None;
                match (affine(lhs), affine(rhs)) {
                    (Some((a0, a1, xs)), Some((b0, _, []))) if !xs.is_empty() => {
                        out.extend(xs.iter().map(|&x| V::compare(a0 + a1 * x, cmp, b0)));
                    }
                    (Some((a0, a1, xs)), Some((b0, b1, ys)))
                        if !xs.is_empty() && !ys.is_empty() =>
                    {
                        let sides = |(&x, &y)| (a0 + a1 * x, b0 + b1 * y);
                        out.extend(
                            xs.iter().zip(ys).map(sides).map(|(l, r)| V::compare(l, cmp, r)),
                        );
                        if !V::SHOWS_NAN {
                            nan = xs.iter().zip(ys).map(sides).position(|(l, r)| (l - r).is_nan());
                        }
                    }
                    _ => {
                        let (l, r) = (self.linear(lhs), self.linear(rhs));
                        out.extend(l.iter().zip(&r).map(|(&a, &b)| V::compare(a, cmp, b)));
                        // Sides that are not a number (`sqrt` of a negative, `0/0`) are an
                        // error in both semantics, as the robustness reports them: a Boolean
                        // comparison with NaN would be silently false.
                        let nan = l.iter().zip(&r).position(|(a, b)| (a - b).is_nan());
                        self.give(l);
                        self.give(r);
                        if let Some(t) = nan {
                            return Err(Error::Overflow { span: *span, t: t as u64 });
                        }
                    }
                }
                if let Some(t) = nan {
                    return Err(Error::Overflow { span: *span, t: t as u64 });
                }
                let invalid = out.iter().any(|v| v.is_invalid());
                if invalid {
                    let t = out.iter().position(|v| v.is_invalid()).unwrap_or(0);
                    return Err(Error::Overflow { span: *span, t: t as u64 });
                }
                out
            }
            Node::Not(a) => {
                let mut v = self.eval::<V>(a)?;
                v.iter_mut().for_each(|x| *x = x.negate());
                v
            }
            Node::And(cs) => self.fold::<V, Min>(cs)?,
            Node::Or(cs) => self.fold::<V, Max>(cs)?,
            Node::Always { lo, hi, child } => {
                let mut v = self.eval::<V>(child)?;
                let mut scratch = self.take::<V>();
                blocks::window::<V, Min>(&mut v, *lo, *hi, &mut scratch);
                self.give(scratch);
                v
            }
            Node::Eventually { lo, hi, child } => {
                let mut v = self.eval::<V>(child)?;
                let mut scratch = self.take::<V>();
                blocks::window::<V, Max>(&mut v, *lo, *hi, &mut scratch);
                self.give(scratch);
                v
            }
            // The past window at `t` is the future window at `n - 1 - t` of the reversed
            // operand, cut at the trace's end as the truncated semantics cuts it.
            Node::Once { lo, hi, child } => self.past::<V, Max>(child, *lo, *hi)?,
            Node::Historically { lo, hi, child } => self.past::<V, Min>(child, *lo, *hi)?,
            Node::Until { lo, hi, lhs, rhs } => self.until::<V>(lhs, rhs, *lo, *hi, false)?,
            // The since at `t` is the until at `n - 1 - t` of the reversed operands, cut at
            // the trace's end as the truncated semantics cuts it.
            Node::Since { lo, hi, lhs, rhs } => self.until::<V>(lhs, rhs, *lo, *hi, true)?,
        })
    }

    /// `lhs U[lo,hi] rhs`, or with `reversed` `lhs S[lo,hi] rhs` (the until of the reversed
    /// operands, reversed).
    fn until<V: Value>(
        &mut self,
        lhs: &Node,
        rhs: &Node,
        lo: u64,
        hi: u64,
        reversed: bool,
    ) -> Result<Vec<V>> {
        let mut p = self.eval::<V>(lhs)?;
        let mut q = self.eval::<V>(rhs)?;
        if reversed {
            p.reverse();
            q.reverse();
        }
        let mut s: [Vec<V>; 3] = std::array::from_fn(|_| self.take::<V>());
        let [s0, s1, s2] = &mut s;
        blocks::until(&mut p, &mut q, lo, hi, [s0, s1, s2]);
        s.into_iter().for_each(|b| self.give(b));
        self.give(q);
        if reversed {
            p.reverse();
        }
        Ok(p)
    }

    /// The value of `node` at sample 0 (see [`eval_first`]).
    fn first<V: Value>(&mut self, node: &Node) -> Result<V> {
        Ok(match node {
            Node::Not(a) => self.first::<V>(a)?.negate(),
            Node::And(cs) => self.first_fold::<V, Min>(cs)?,
            Node::Or(cs) => self.first_fold::<V, Max>(cs)?,
            Node::Always { lo, hi, child } => self.first_window::<V, Min>(child, *lo, *hi)?,
            Node::Eventually { lo, hi, child } => self.first_window::<V, Max>(child, *lo, *hi)?,
            Node::Until { lo, hi, lhs, rhs } => self.first_until::<V>(lhs, rhs, *lo, *hi)?,
            _ => {
                let v = self.eval::<V>(node)?;
                let first = v[0];
                self.give(v);
                first
            }
        })
    }

    /// The extremum `D` of the children's values at sample 0, in order (as
    /// [`fold`](Self::fold)).
    fn first_fold<V: Value, D: Direction>(&mut self, children: &[Node]) -> Result<V> {
        let mut iter = children.iter();
        let Some(first) = iter.next() else { return Ok(D::empty()) };
        let mut acc = self.first::<V>(first)?;
        for c in iter {
            acc = D::pick(acc, self.first::<V>(c)?);
        }
        Ok(acc)
    }

    /// The extremum `D` of `child` over samples `lo ..= min(hi, n - 1)`.
    fn first_window<V: Value, D: Direction>(
        &mut self,
        child: &Node,
        lo: u64,
        hi: u64,
    ) -> Result<V> {
        let v = self.eval::<V>(child)?;
        let last = usize::try_from(hi).unwrap_or(usize::MAX).min(v.len().saturating_sub(1));
        let lo = usize::try_from(lo).unwrap_or(usize::MAX);
        let out = v.get(lo..=last).unwrap_or(&[]).iter().fold(D::empty(), |m, &x| D::pick(m, x));
        self.give(v);
        Ok(out)
    }

    /// `lhs U[lo,hi] rhs` at sample 0, in one pass over its operands' samples up to `hi`:
    /// `min(G[0,lo] p, V(lo))` with `V(a) = max over s in [a, hi] of min(q(s), min of p over
    /// [a, s])`, windows cut at `n - 1`, and `V` the bottom value when `lo` is past the
    /// trace (the terms of [`blocks::until`] at its first start).
    fn first_until<V: Value>(&mut self, lhs: &Node, rhs: &Node, lo: u64, hi: u64) -> Result<V> {
        let p = self.eval::<V>(lhs)?;
        let q = self.eval::<V>(rhs)?;
        let last = p.len().saturating_sub(1);
        let a = usize::try_from(lo).unwrap_or(usize::MAX);
        let b = usize::try_from(hi).unwrap_or(usize::MAX).min(last);
        let hold = p.get(..=a.min(last)).unwrap_or(&[]).iter().fold(V::TOP, |m, &x| vmin(m, x));
        let mut reach = V::BOTTOM;
        if a <= last {
            let mut m = V::TOP;
            let (ps, qs) = (p.get(a..=b).unwrap_or(&[]), q.get(a..=b).unwrap_or(&[]));
            for (&ps, &qs) in ps.iter().zip(qs) {
                m = vmin(m, ps);
                reach = vmax(reach, vmin(qs, m));
            }
        }
        self.give(q);
        self.give(p);
        Ok(vmin(hold, reach))
    }

    /// The extremum `D` of the children, sample by sample (`&` keeps the minimum, `|` the
    /// maximum; no children give `D`'s empty value, `true` and `false`).
    fn fold<V: Value, D: Direction>(&mut self, children: &[Node]) -> Result<Vec<V>> {
        let mut iter = children.iter();
        let Some(first) = iter.next() else {
            let mut out = self.buffer::<V>();
            out.fill(D::empty());
            return Ok(out);
        };
        let mut acc = self.eval::<V>(first)?;
        for c in iter {
            let v = self.eval::<V>(c)?;
            acc.iter_mut().zip(&v).for_each(|(a, &b)| *a = D::pick(*a, b));
            self.give(v);
        }
        Ok(acc)
    }
}
