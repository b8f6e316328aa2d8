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
    /// A predicate's value from the difference of its sides that is its robustness
    /// (`lhs - rhs` for `>=`, `rhs - lhs` for `<=`), `inclusive` for `>=`/`<=`. The same as
    /// [`compare`](Self::compare) for finite sides: a floating-point difference of finite
    /// numbers is zero exactly when they are equal and otherwise has their order's sign
    /// (gradual underflow; rounding never crosses zero). Equal infinite sides give a NaN
    /// difference, which the robustness refuses as an overflow; used where it does (online).
    fn difference(rho: f64, inclusive: bool) -> Self;
    /// The value of a Boolean constant.
    fn constant(b: bool) -> Self {
        if b { Self::TOP } else { Self::BOTTOM }
    }
    /// Whether the value is unusable (a NaN robustness).
    fn is_invalid(self) -> bool;
    /// Whether an overflowed predicate shows in the value itself ([`is_invalid`](Self::is_invalid)
    /// of a NaN robustness); a Boolean cannot show it, so its checks look at the sides.
    const SHOWS_NAN: bool;

    /// The offline work buffers of this type.
    fn pool(pools: &mut Pools) -> &mut Vec<Vec<Self>>;
}

impl Value for f64 {
    const SHOWS_NAN: bool = true;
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
    fn difference(rho: f64, _inclusive: bool) -> f64 {
        rho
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
    const SHOWS_NAN: bool = false;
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
    fn difference(rho: f64, inclusive: bool) -> bool {
        if inclusive { rho >= 0.0 } else { rho > 0.0 }
    }

    #[inline]
    fn is_invalid(self) -> bool {
        false
    }

    fn pool(pools: &mut Pools) -> &mut Vec<Vec<bool>> {
        &mut pools.bools
    }
}

/// Robustness and satisfaction in one value, ordered by robustness with ties broken by
/// satisfaction (`false < true`): think of `rho + e` for an infinitesimal `e` that is
/// positive where the formula holds and negative where it does not.
///
/// Every value the monitors build is *consistent*: `sat` is `true` where `rho > 0` and
/// `false` where `rho < 0` (predicates are, exactly: a floating-point difference of finite
/// numbers is zero only when they are equal; negation, minimum and maximum keep it, and every
/// operator is made of these). On consistent values both projections are monotone, so a
/// minimum or maximum in this order projects onto the minimum or maximum of the robustness and
/// onto the conjunction or disjunction of the satisfaction: one tree of `Dual`s gives what the
/// `f64` tree and the `bool` tree give (the robustness equal in value; where equal values
/// `0.0` and `-0.0` tie, the sign bit of the zero may differ). docs/DESIGN.md §2.5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Dual {
    pub(crate) rho: f64,
    pub(crate) sat: bool,
}

impl PartialOrd for Dual {
    #[inline]
    fn partial_cmp(&self, other: &Dual) -> Option<std::cmp::Ordering> {
        match self.rho.partial_cmp(&other.rho)? {
            std::cmp::Ordering::Equal => Some(self.sat.cmp(&other.sat)),
            order => Some(order),
        }
    }

    #[inline]
    fn lt(&self, other: &Dual) -> bool {
        // Bitwise, not short-circuit: no branch in the windows' innermost loop.
        (self.rho < other.rho) | ((self.rho == other.rho) & !self.sat & other.sat)
    }

    #[inline]
    fn gt(&self, other: &Dual) -> bool {
        other.lt(self)
    }

    #[inline]
    fn le(&self, other: &Dual) -> bool {
        !other.lt(self)
    }

    #[inline]
    fn ge(&self, other: &Dual) -> bool {
        !self.lt(other)
    }
}

impl Value for Dual {
    const SHOWS_NAN: bool = true;
    const BOTTOM: Dual = Dual { rho: f64::NEG_INFINITY, sat: false };
    const TOP: Dual = Dual { rho: f64::INFINITY, sat: true };

    #[inline]
    fn negate(self) -> Dual {
        Dual { rho: -self.rho, sat: !self.sat }
    }

    #[inline]
    fn compare(lhs: f64, cmp: Cmp, rhs: f64) -> Dual {
        Dual::difference(f64::compare(lhs, cmp, rhs), matches!(cmp, Cmp::Ge | Cmp::Le))
    }

    /// The satisfaction from the sign of the difference (see [`Value::difference`]).
    #[inline]
    fn difference(rho: f64, inclusive: bool) -> Dual {
        Dual { rho, sat: bool::difference(rho, inclusive) }
    }

    #[inline]
    fn is_invalid(self) -> bool {
        self.rho.is_nan()
    }

    fn pool(pools: &mut Pools) -> &mut Vec<Vec<Dual>> {
        &mut pools.duals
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
