//! Exact sums of `f64` values, so that a rollout split into shards sums to the same bits as
//! the rollout in one piece (docs/DESIGN.md §5.6).
//!
//! The running sum is kept exactly as a list of non-overlapping partials (Shewchuk's
//! algorithm, as Python's `math.fsum`): adding values in any order, or adding two sums,
//! gives the same exact value, and [`ExactSum::value`] rounds it once, to nearest-even. A sum
//! travels between processes as its [`canonical`](ExactSum::canonical) expansion: the
//! rounded value, then the rounded remainder, and so on, which depends on the exact value
//! only.

/// An exact sum of finite `f64` values (non-finite ones are summed apart, in order, and then
/// decide the value).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExactSum {
    /// Non-overlapping, increasing in magnitude; their exact sum is the sum.
    partials: Vec<f64>,
    /// The sum of the non-finite values added (0 if none).
    special: f64,
}

impl ExactSum {
    /// The empty sum.
    pub fn new() -> ExactSum {
        ExactSum::default()
    }

    /// Adds `x` exactly.
    pub fn add(&mut self, x: f64) {
        if !x.is_finite() {
            self.special += x;
            return;
        }
        let mut x = x;
        let mut kept = 0;
        for j in 0..self.partials.len() {
            let mut y = self.partials[j];
            if x.abs() < y.abs() {
                std::mem::swap(&mut x, &mut y);
            }
            let hi = x + y;
            if !hi.is_finite() {
                // Beyond f64's range: no partial can hold it; count it as what it rounds to.
                self.special += hi;
                self.partials.clear();
                return;
            }
            let lo = y - (hi - x);
            if lo != 0.0 {
                self.partials[kept] = lo;
                kept += 1;
            }
            x = hi;
        }
        self.partials.truncate(kept);
        self.partials.push(x);
    }

    /// Adds another sum exactly.
    pub fn merge(&mut self, other: &ExactSum) {
        for &p in &other.partials {
            self.add(p);
        }
        if other.special != 0.0 || other.special.is_nan() {
            self.special += other.special;
        }
    }

    /// The sum rounded once to the nearest `f64` (ties to even).
    pub fn value(&self) -> f64 {
        if self.special != 0.0 || self.special.is_nan() {
            return self.special;
        }
        let p = &self.partials;
        let Some(&top) = p.last() else { return 0.0 };
        let mut n = p.len() - 1;
        let (mut hi, mut lo) = (top, 0.0);
        while n > 0 {
            n -= 1;
            let (x, y) = (hi, p[n]);
            hi = x + y;
            lo = y - (hi - x);
            if lo != 0.0 {
                break;
            }
        }
        // `hi + lo` is exact; if what lies below `lo` has its sign, the exact value is past the
        // halfway point that rounding `hi + lo` to even may have settled on: round away.
        if n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0)) {
            let y = lo * 2.0;
            let x = hi + y;
            if x - hi == y {
                hi = x;
            }
        }
        hi
    }

    /// The expansion `[v0, v1, ...]` with `v0` the rounded sum, `v1` the rounded remainder
    /// `sum - v0`, and so on until nothing remains: the same list for the same exact value,
    /// however it was summed. Empty for 0.
    pub fn canonical(&self) -> Vec<f64> {
        if self.special != 0.0 || self.special.is_nan() {
            return vec![self.special];
        }
        let mut rest = self.clone();
        let mut out = Vec::new();
        // 2,100 bits of range over 53 bits a term: never more than about 40 terms.
        for _ in 0..64 {
            let v = rest.value();
            if v == 0.0 {
                break;
            }
            out.push(v);
            rest.add(-v);
        }
        out
    }

    /// The sum of an expansion (or of any values).
    pub fn of(values: &[f64]) -> ExactSum {
        let mut s = ExactSum::new();
        for &v in values {
            s.add(v);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_that_naive_addition_gets_wrong() {
        assert_eq!(ExactSum::of(&[1e100, 1.0, -1e100]).value(), 1.0);
        assert_eq!(ExactSum::of(&[0.1; 10]).value(), 1.0);
        // Halfway: 1 + 2^-53 rounds to 1 (even), with a tiny positive rest it rounds up.
        let e = f64::EPSILON / 2.0;
        assert_eq!(ExactSum::of(&[1.0, e]).value(), 1.0);
        assert_eq!(ExactSum::of(&[1.0, e, e * 1e-10]).value(), 1.0 + f64::EPSILON);
        assert_eq!(ExactSum::new().value(), 0.0);
        assert!(ExactSum::of(&[1.0, f64::NAN]).value().is_nan());
        assert_eq!(ExactSum::of(&[1.0, f64::INFINITY]).value(), f64::INFINITY);
    }

    #[test]
    fn any_split_and_order_gives_the_same_sum_and_expansion() {
        let mut s = 12_345u64;
        let mut next = || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            let m = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            m * 10f64.powi(((s >> 3) % 24) as i32 - 12)
        };
        let xs: Vec<f64> = (0..5000).map(|_| next()).collect();
        let whole = ExactSum::of(&xs);
        let mut rev = xs.clone();
        rev.reverse();
        assert_eq!(ExactSum::of(&rev).value(), whole.value());
        for cut in [1, 17, 2500, 4999] {
            let (a, b) = xs.split_at(cut);
            let mut m = ExactSum::of(&ExactSum::of(a).canonical());
            m.merge(&ExactSum::of(&ExactSum::of(b).canonical()));
            assert_eq!(m.value().to_bits(), whole.value().to_bits());
            assert_eq!(m.canonical(), whole.canonical());
        }
        // And against a sum in 128-bit integers of values on a 2^-40 grid.
        let grid: Vec<f64> =
            xs.iter().map(|x| (x * 2f64.powi(40)).round() / 2f64.powi(40)).collect();
        let exact: i128 = grid.iter().map(|x| (x * 2f64.powi(40)) as i128).sum();
        assert_eq!(ExactSum::of(&grid).value(), exact as f64 / 2f64.powi(40));
    }
}
