//! Past-time form of a bounded-future formula, as RTAMT's `pastify()` builds it: a formula over
//! past operators whose value at `t` is the original's at `t - hrz`, so an online monitor can
//! emit it with the sample `t` itself (RTAMT's online discrete-time monitor runs the past
//! form; `pyshield.rtamt` does the same). docs/DESIGN.md §2.6, docs/rtamt.md.
//!
//! With `r` the delay still owed to a sub-formula (the horizon at the root):
//! `P(pred, r) = once[r,r] pred` (`pred` for `r = 0`), `P(F[a,b] phi, r) =
//! once[0,b-a] P(phi, r - b)`, `P(G[a,b] phi, r) = historically[0,b-a] P(phi, r - b)`,
//! connectives map their operands, and past operators shift their window by the delay left
//! over after their operands' own (`once[a,b] phi` with `d = r - hrz(phi)`:
//! `once[a+d,b+d] P(phi, hrz(phi))`). At `t < hrz` the past windows are cut at the first
//! sample (an empty `once` is `-inf`), which is what RTAMT's online monitor reports for the
//! first samples.

use std::cell::Cell;

use crate::ast::{Formula, FormulaKind, Interval, spliced};
use crate::error::{Error, Result};

impl Formula {
    /// The past-time form (see the module docs). Formulas without a finite horizon cannot be
    /// pastified, nor untils whose unrolled forms would pass 2^16 nodes together: errors naming the
    /// operator.
    ///
    /// ```
    /// let f = stl::parse("F[0,1] (a >= b)").unwrap();
    /// assert_eq!(f.pastify().unwrap().to_string(), "once[0,1] (a >= b)");
    /// let g = stl::parse("(x >= 1) & G[2,5] (y <= 0)").unwrap();
    /// assert_eq!(g.pastify().unwrap().to_string(), "once[5,5] (x >= 1) & historically[0,3] (y <= 0)");
    /// ```
    pub fn pastify(&self) -> Result<Formula> {
        if let Some(e) = crate::monitor::unbounded_error(
            self,
            "only a formula with a finite horizon has a past-time form; give the operator an \
             interval",
        ) {
            return Err(e);
        }
        past(self, self.horizon(), &Cell::new(0))
    }
}

fn interval(lo: u64, hi: u64, f: &Formula) -> Result<Interval> {
    // `Interval::UNBOUNDED` means "no upper bound": a delayed bound may not reach it.
    let bound = |x: u64| {
        u32::try_from(x).ok().filter(|&b| b < Interval::UNBOUNDED).ok_or(Error::Pastify {
            span: f.span,
            why: "the delay exceeds the largest interval bound (4294967294 steps)",
        })
    };
    Ok(Interval { lo: bound(lo)?, hi: bound(hi)? })
}

/// `P(f, r)`; `unrolled` counts the nodes the untils' unrolled forms have built so far.
fn past(f: &Formula, r: u64, unrolled: &Cell<usize>) -> Result<Formula> {
    let node = |kind| Formula::new(kind, f.span);
    let boxed = |g: &Formula, r: u64| past(g, r, unrolled).map(Box::new);
    let delayed = |g: Formula, d: u64| -> Result<Formula> {
        if d == 0 {
            return Ok(g);
        }
        Ok(node(FormulaKind::Once(interval(d, d, f)?, Box::new(g))))
    };
    Ok(match &f.kind {
        FormulaKind::True | FormulaKind::False => f.clone(),
        FormulaKind::Region(_) | FormulaKind::Predicate(_) => delayed(f.clone(), r)?,
        FormulaKind::Not(a) => node(FormulaKind::Not(boxed(a, r)?)),
        FormulaKind::And(fs) => {
            let fs: Vec<Formula> =
                fs.iter().map(|g| past(g, r, unrolled)).collect::<Result<_>>()?;
            node(FormulaKind::And(spliced(fs, true)))
        }
        FormulaKind::Or(fs) => {
            let fs: Vec<Formula> =
                fs.iter().map(|g| past(g, r, unrolled)).collect::<Result<_>>()?;
            node(FormulaKind::Or(spliced(fs, false)))
        }
        FormulaKind::Implies(a, b) => node(FormulaKind::Implies(boxed(a, r)?, boxed(b, r)?)),
        FormulaKind::Iff(a, b) => node(FormulaKind::Iff(boxed(a, r)?, boxed(b, r)?)),
        FormulaKind::Xor(a, b) => node(FormulaKind::Xor(boxed(a, r)?, boxed(b, r)?)),
        FormulaKind::Always(i, a) | FormulaKind::Eventually(i, a) => {
            let rest = r - u64::from(i.hi);
            let inner = past(a, rest, unrolled)?;
            if i.hi == i.lo {
                inner
            } else {
                let w = interval(0, u64::from(i.hi - i.lo), f)?;
                node(match f.kind {
                    FormulaKind::Always(..) => FormulaKind::Historically(w, Box::new(inner)),
                    _ => FormulaKind::Once(w, Box::new(inner)),
                })
            }
        }
        FormulaKind::Once(i, a) | FormulaKind::Historically(i, a) => {
            let own = a.horizon();
            let d = r - own;
            let inner = boxed(a, own)?;
            let w = if i.is_unbounded() {
                let lo = interval(u64::from(i.lo) + d, 0, f)?.lo;
                Interval { lo, hi: Interval::UNBOUNDED }
            } else {
                interval(u64::from(i.lo) + d, u64::from(i.hi) + d, f)?
            };
            node(match f.kind {
                FormulaKind::Once(..) => FormulaKind::Once(w, inner),
                _ => FormulaKind::Historically(w, inner),
            })
        }
        FormulaKind::Since(i, a, b) => {
            let own = a.horizon().max(b.horizon());
            let since = node(FormulaKind::Since(*i, boxed(a, own)?, boxed(b, own)?));
            delayed(since, r - own)?
        }
        FormulaKind::Until(i, p, q) => until(f, *i, p, q, r, unrolled)?,
        // G[0,b] p | p U[a,b] q
        FormulaKind::Unless(i, p, q) => {
            let keep = Interval { lo: 0, hi: i.hi };
            let always = node(FormulaKind::Always(keep, p.clone()));
            let always = past(&always, r, unrolled)?;
            node(FormulaKind::Or(spliced(vec![always, until(f, *i, p, q, r, unrolled)?], false)))
        }
    })
}

/// The most nodes the past forms of a formula's untils may have together: each is unrolled
/// over its window, and the online monitor of the result keeps a delay line per term
/// (memory quadratic in the window).
const MAX_UNROLLED: usize = 1 << 16;

/// `P(p U[a,b] q, r)`: with `P(.)` the operands' past forms at delay `r - b`, the value at
/// `t` is `max over k in [0, b-a] of min(P(q)(t - k), min of P(p) over [t - b, t - k])`,
/// unrolled as `|_k (once[k,k] P(q) & historically[k,b] P(p))` (RTAMT's "precedes", with
/// `p` asked at the witness as this crate's until does). The windows cut at the first sample
/// as RTAMT's buffers do (`q` false, `p` true before it).
fn until(
    f: &Formula,
    i: Interval,
    p: &Formula,
    q: &Formula,
    r: u64,
    unrolled: &Cell<usize>,
) -> Result<Formula> {
    let node = |kind| Formula::new(kind, f.span);
    let rest = r - u64::from(i.hi);
    let (pp, pq) = (past(p, rest, unrolled)?, past(q, rest, unrolled)?);
    let w = u64::from(i.hi - i.lo);
    let per_term = (pp.size() + pq.size() + 3) as u64;
    let total = (w + 1).saturating_mul(per_term).saturating_add(unrolled.get() as u64);
    if total > MAX_UNROLLED as u64 {
        return Err(Error::Pastify {
            span: f.span,
            why: "the past forms of the untils, unrolled over their windows, would exceed 2^16 \
                  nodes; evaluate the formula offline, or online with the future-time monitor",
        });
    }
    unrolled.set(total as usize);
    let mut terms = Vec::new();
    for k in 0..=w {
        let witness = if k == 0 {
            pq.clone()
        } else {
            node(FormulaKind::Once(interval(k, k, f)?, Box::new(pq.clone())))
        };
        let hold =
            node(FormulaKind::Historically(interval(k, u64::from(i.hi), f)?, Box::new(pp.clone())));
        terms.push(node(FormulaKind::And(spliced(vec![witness, hold], true))));
    }
    Ok(if terms.len() == 1 {
        terms.remove(0)
    } else {
        node(FormulaKind::Or(spliced(terms, false)))
    })
}
