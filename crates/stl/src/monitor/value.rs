//! The two semantics share every algorithm: robustness over `f64` and Boolean satisfaction
//! over `bool`, both totally ordered lattices (`false < true`).

use super::pools::Pools;
use crate::ast::Cmp;

/// A value domain of the monitors.
pub(crate) trait Value: Copy + PartialOrd + std::fmt::Debug + 'static {
    /// Result of `F` over an empty window; the value of `false`.
    const BOTTOM: Self;
    /// Result of `G` over an empty window; the value of `true`.
    const TOP: Self;
    /// `!`
    fn negate(self) -> Self;
    /// The predicate `lhs cmp rhs` on one sample.
    fn compare(lhs: f64, cmp: Cmp, rhs: f64) -> Self;
    /// The value of a Boolean constant.
    fn constant(b: bool) -> Self {
        if b { Self::TOP } else { Self::BOTTOM }
    }
    /// Whether the value is unusable (a NaN robustness).
    fn is_invalid(self) -> bool;

    /// The offline work buffers of this type.
    fn pool(pools: &mut Pools) -> &mut Vec<Vec<Self>>;
}

impl Value for f64 {
    const BOTTOM: f64 = f64::NEG_INFINITY;
    const TOP: f64 = f64::INFINITY;

    #[inline]
    fn negate(self) -> f64 {
        -self
    }

    #[inline]
    fn compare(lhs: f64, cmp: Cmp, rhs: f64) -> f64 {
        match cmp {
            Cmp::Ge | Cmp::Gt => lhs - rhs,
            Cmp::Le | Cmp::Lt => rhs - lhs,
        }
    }

    #[inline]
    fn is_invalid(self) -> bool {
        self.is_nan()
    }

    fn pool(pools: &mut Pools) -> &mut Vec<Vec<f64>> {
        &mut pools.f64s
    }
}

impl Value for bool {
    const BOTTOM: bool = false;
    const TOP: bool = true;

    #[inline]
    fn negate(self) -> bool {
        !self
    }

    #[inline]
    fn compare(lhs: f64, cmp: Cmp, rhs: f64) -> bool {
        match cmp {
            Cmp::Ge => lhs >= rhs,
            Cmp::Gt => lhs > rhs,
            Cmp::Le => lhs <= rhs,
            Cmp::Lt => lhs < rhs,
        }
    }

    #[inline]
    fn is_invalid(self) -> bool {
        false
    }

    fn pool(pools: &mut Pools) -> &mut Vec<Vec<bool>> {
        &mut pools.bools
    }
}

/// The smaller of two values (the first on ties).
#[inline]
pub(crate) fn vmin<V: Value>(a: V, b: V) -> V {
    if b < a { b } else { a }
}

/// The larger of two values (the first on ties).
#[inline]
pub(crate) fn vmax<V: Value>(a: V, b: V) -> V {
    if b > a { b } else { a }
}

/// Which extremum a window keeps: `Max` for `F`, `Min` for `G`.
pub(crate) trait Direction: 'static {
    /// Whether `old` can never again be the extremum once `new` (a later sample) is in.
    fn dominated<V: Value>(old: V, new: V) -> bool;
    /// The extremum of an empty window.
    fn empty<V: Value>() -> V;
    /// The better of two values.
    fn pick<V: Value>(a: V, b: V) -> V;
}

/// Keeps the maximum (`F`, `|`).
#[derive(Debug)]
pub(crate) struct Max;
/// Keeps the minimum (`G`, `&`).
#[derive(Debug)]
pub(crate) struct Min;

impl Direction for Max {
    #[inline]
    fn dominated<V: Value>(old: V, new: V) -> bool {
        old <= new
    }
    #[inline]
    fn empty<V: Value>() -> V {
        V::BOTTOM
    }
    #[inline]
    fn pick<V: Value>(a: V, b: V) -> V {
        vmax(a, b)
    }
}

impl Direction for Min {
    #[inline]
    fn dominated<V: Value>(old: V, new: V) -> bool {
        old >= new
    }
    #[inline]
    fn empty<V: Value>() -> V {
        V::TOP
    }
    #[inline]
    fn pick<V: Value>(a: V, b: V) -> V {
        vmin(a, b)
    }
}
