//! Offline evaluation: one whole-array pass per node, truncated semantics.

use super::plan::Node;
use super::until::until;
use super::value::{Max, Min, Value, vmax, vmin};
use super::window::window;
use crate::error::{Error, Result};

/// The value of `node` at every sample `0..n` of `columns` (windows cut at `n - 1`).
pub(crate) fn eval<V: Value>(node: &Node, columns: &[&[f64]], n: usize) -> Result<Vec<V>> {
    Ok(match node {
        Node::Const(b) => vec![V::constant(*b); n],
        Node::Pred { lhs, cmp, rhs, span } => {
            let mut l = vec![0.0; n];
            lhs.fill(columns, &mut l);
            let out: Vec<V> = if rhs.is_constant() {
                let r = rhs.constant;
                l.iter().map(|&a| V::compare(a, *cmp, r)).collect()
            } else {
                let mut r = vec![0.0; n];
                rhs.fill(columns, &mut r);
                l.iter().zip(&r).map(|(&a, &b)| V::compare(a, *cmp, b)).collect()
            };
            if let Some(t) = out.iter().position(|v| v.is_invalid()) {
                return Err(Error::Overflow { span: *span, t: t as u64 });
            }
            out
        }
        Node::Not(a) => {
            let mut v = eval::<V>(a, columns, n)?;
            v.iter_mut().for_each(|x| *x = x.negate());
            v
        }
        Node::And(cs) => fold(cs, columns, n, vmin, true)?,
        Node::Or(cs) => fold(cs, columns, n, vmax, false)?,
        Node::Always { lo, hi, child } => window::<V, Min>(&eval(child, columns, n)?, *lo, *hi),
        Node::Eventually { lo, hi, child } => window::<V, Max>(&eval(child, columns, n)?, *lo, *hi),
        Node::Until { lo, hi, lhs, rhs } => {
            until(&eval(lhs, columns, n)?, &eval(rhs, columns, n)?, *lo, *hi)
        }
    })
}

fn fold<V: Value>(
    children: &[Node],
    columns: &[&[f64]],
    n: usize,
    op: fn(V, V) -> V,
    identity: bool,
) -> Result<Vec<V>> {
    let mut iter = children.iter();
    let Some(first) = iter.next() else { return Ok(vec![V::constant(identity); n]) };
    let mut acc = eval::<V>(first, columns, n)?;
    for c in iter {
        let v = eval::<V>(c, columns, n)?;
        for (a, b) in acc.iter_mut().zip(v) {
            *a = op(*a, b);
        }
    }
    Ok(acc)
}
