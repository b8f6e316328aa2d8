//! Monitors: offline robustness and satisfaction over whole traces, and the online monitor.

mod blocks;
pub(crate) mod dense;
mod offline;
mod online;
mod plan;
mod pools;
mod until;
mod value;
mod window;

pub use online::{OnlineMonitor, Verdict};

use crate::ast::{Formula, FormulaKind};
use crate::error::{Error, Result};
use crate::trace::Trace;
pub use dense::DenseSignal;
use plan::{Binder, Node};
use pools::Pools;
use std::sync::Mutex;
use value::Value;

/// What happens at the end of a trace, where a window of the formula reaches past the last
/// sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Mode {
    /// Values exist only for `t` with `t + horizon <= N - 1`; asking for more is an error.
    /// The robustness signal has `N - horizon` values.
    #[default]
    Strict,
    /// Windows are cut at the last sample, as RTAMT's discrete-time offline monitor does: an
    /// `F` (or `U`) window with no sample left is `-inf`, a `G` window `+inf`. The robustness
    /// signal has `N` values, equal to the strict ones where those exist.
    Truncated,
}

/// A formula bound to the signal names of the traces it will read.
///
/// Binding resolves every name once (reporting unknown ones with a suggestion), so a monitor
/// can evaluate many traces. Columns are passed as slices in the order of the names.
///
/// ```
/// use stl::{Mode, Monitor};
/// let f = stl::parse("G[0,2] (x >= 0)").unwrap();
/// let m = Monitor::new(&f, &["x"]).unwrap();
/// let x = [3.0, 1.0, 2.0, 5.0];
/// assert_eq!(m.robustness(&[&x], Mode::Strict).unwrap(), vec![1.0, 1.0]);
/// assert_eq!(m.robustness(&[&x], Mode::Truncated).unwrap(), vec![1.0, 1.0, 2.0, 5.0]);
///
/// let err = Monitor::new(&stl::parse("F[0,1] chargr1").unwrap(), &["charger1"]).unwrap_err();
/// assert_eq!(err.to_string(), "unknown signal 'chargr1' (did you mean 'charger1'?)");
/// ```
#[derive(Debug)]
pub struct Monitor {
    root: Node,
    horizon: u64,
    /// How far before `t` the value at `t` reads (past-time operators).
    past: u64,
    names: Vec<String>,
    used: Vec<usize>,
    /// The first future-time operator without an upper bound (strict mode refuses it).
    unbounded: Option<Error>,
    /// Work buffers reused across evaluations (a few trace-length buffers at most).
    pools: Mutex<Pools>,
}

impl Clone for Monitor {
    fn clone(&self) -> Self {
        Monitor {
            root: self.root.clone(),
            horizon: self.horizon,
            past: self.past,
            names: self.names.clone(),
            used: self.used.clone(),
            unbounded: self.unbounded.clone(),
            pools: Mutex::default(),
        }
    }
}

/// [`Error::Unbounded`] at the first future-time operator of `formula` without an upper
/// bound, with `why`; `None` if there is none.
pub(crate) fn unbounded_error(formula: &Formula, why: &'static str) -> Option<Error> {
    let op = formula.unbounded_future()?;
    let operator = match op.kind {
        FormulaKind::Always(..) => "G",
        FormulaKind::Eventually(..) => "F",
        FormulaKind::Until(..) => "U",
        _ => "W",
    };
    Some(Error::Unbounded { operator: operator.to_owned(), span: op.span, why })
}

impl Monitor {
    /// Binds `formula` to traces whose columns are named `names`, in that order.
    pub fn new<S: AsRef<str>>(formula: &Formula, names: &[S]) -> Result<Self> {
        let root = Binder::new(names)?.bind(formula)?;
        let mut used = Vec::new();
        formula.visit_signals(&mut |name, _| {
            if let Some(k) = names.iter().position(|n| n.as_ref() == name) {
                if !used.contains(&k) {
                    used.push(k);
                }
            }
        });
        Ok(Monitor {
            root,
            horizon: formula.horizon(),
            past: formula.past_horizon(),
            names: names.iter().map(|n| n.as_ref().to_owned()).collect(),
            used,
            unbounded: unbounded_error(
                formula,
                "strict mode needs every window complete, and this one never is; use truncated \
                 mode (`--truncate`, `truncate=True`) or give the operator an interval",
            ),
            pools: Mutex::default(),
        })
    }

    /// The formula's horizon.
    pub fn horizon(&self) -> u64 {
        self.horizon
    }

    /// The column names the monitor was bound to.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Checks the columns and returns the trace length.
    fn check(&self, columns: &[&[f64]]) -> Result<usize> {
        if columns.len() != self.names.len() {
            return Err(Error::SampleWidth { got: columns.len(), expected: self.names.len() });
        }
        let n = columns.first().map_or(0, |c| c.len());
        for (name, c) in self.names.iter().zip(columns) {
            if c.len() != n {
                return Err(Error::LengthMismatch {
                    name: name.clone(),
                    len: c.len(),
                    expected: n,
                });
            }
        }
        for &k in &self.used {
            if all_finite(columns[k]) {
                continue;
            }
            if let Some(i) = columns[k].iter().position(|x| !x.is_finite()) {
                return Err(Error::NonFiniteSample {
                    signal: self.names[k].clone(),
                    index: i as u64,
                    value: columns[k][i],
                });
            }
        }
        Ok(n)
    }

    /// How many leading values `mode` defines on a trace of `n` samples.
    fn defined(&self, n: usize, mode: Mode) -> Result<usize> {
        match mode {
            Mode::Truncated => Ok(n),
            Mode::Strict => {
                if let Some(e) = &self.unbounded {
                    return Err(e.clone());
                }
                let count = (n as u64).checked_sub(self.horizon).filter(|&c| c > 0);
                count.map(|c| c as usize).ok_or(Error::TraceTooShort {
                    t: 0,
                    horizon: self.horizon,
                    needed_last: self.horizon,
                    len: n,
                })
            }
        }
    }

    fn signal<V: Value>(&self, columns: &[&[f64]], mode: Mode) -> Result<Vec<V>> {
        let n = self.check(columns)?;
        let keep = self.defined(n, mode)?;
        let mut out = self.with_pools(|pools| offline::eval::<V>(&self.root, columns, n, pools))?;
        out.truncate(keep);
        Ok(out)
    }

    /// Runs `f` with the monitor's work buffers, taken out of the lock for the evaluation so
    /// that concurrent calls never wait.
    fn with_pools<T>(&self, f: impl FnOnce(&mut Pools) -> T) -> T {
        let mut pools = std::mem::take(&mut *self.pools.lock().unwrap_or_else(|e| e.into_inner()));
        let out = f(&mut pools);
        self.pools.lock().unwrap_or_else(|e| e.into_inner()).merge(pools);
        out
    }

    fn value_at<V: Value>(&self, columns: &[&[f64]], t: u64, mode: Mode) -> Result<V> {
        let n = self.check(columns)?;
        if t >= n as u64 {
            return Err(Error::TimeOutOfRange { t, len: n });
        }
        let last = t.saturating_add(self.horizon);
        if let (Mode::Strict, Some(e)) = (mode, &self.unbounded) {
            return Err(e.clone());
        }
        if mode == Mode::Strict && last >= n as u64 {
            return Err(Error::TraceTooShort {
                t,
                horizon: self.horizon,
                needed_last: last,
                len: n,
            });
        }
        // Only samples t - past ..= t + horizon can matter: evaluate on that slice alone.
        let (from, to) =
            (t.saturating_sub(self.past) as usize, (last.min(n as u64 - 1) + 1) as usize);
        let window: Vec<&[f64]> = columns.iter().map(|c| &c[from..to]).collect();
        // An overflow's sample is numbered in the slice: renumber it in the trace.
        let in_trace = |e: Error| match e {
            Error::Overflow { span, t } => Error::Overflow { span, t: t + from as u64 },
            e => e,
        };
        if from == t as usize {
            return self
                .with_pools(|pools| offline::eval_first::<V>(&self.root, &window, to - from, pools))
                .map_err(in_trace);
        }
        let values = self
            .with_pools(|pools| offline::eval::<V>(&self.root, &window, to - from, pools))
            .map_err(in_trace)?;
        Ok(values[t as usize - from])
    }

    /// Robustness over dense time (docs/DESIGN.md §2.7): each column is sampled at its own,
    /// strictly increasing times and holds each value until its next sample (the last for
    /// ever, as RTAMT reads it); the result is piecewise constant from the latest first sample
    /// on, given by its change points. Interval
    /// bounds are `unit` seconds per step of the formula's intervals. Until and since are
    /// RTAMT's dense ones: the untimed operator over the pieces, and `F[a,b] q & G[0,a] (p U q)`
    /// with an interval.
    ///
    /// ```
    /// use stl::DenseSignal;
    /// let f = stl::parse("F[0,2] (x >= 3)").unwrap();
    /// let m = stl::Monitor::new(&f, &["x"]).unwrap();
    /// let x = DenseSignal { times: vec![0.0, 3.0, 5.0, 11.0], values: vec![0.0, 6.0, 0.0, 0.0] };
    /// let rho = m.dense_robustness(&[x], 1.0).unwrap();
    /// assert_eq!((rho.times, rho.values), (vec![0.0, 1.0, 5.0], vec![-3.0, 3.0, -3.0]));
    /// ```
    pub fn dense_robustness(
        &self,
        columns: &[DenseSignal<f64>],
        unit: f64,
    ) -> Result<DenseSignal<f64>> {
        if columns.len() != self.names.len() {
            return Err(Error::SampleWidth { got: columns.len(), expected: self.names.len() });
        }
        if !(unit.is_finite() && unit > 0.0) {
            return Err(Error::Dense { why: "the time unit must be a positive number" });
        }
        for (name, c) in self.names.iter().zip(columns) {
            if c.times.len() != c.values.len() {
                return Err(Error::LengthMismatch {
                    name: name.clone(),
                    len: c.values.len(),
                    expected: c.times.len(),
                });
            }
            if let Some(i) = c.values.iter().position(|x| !x.is_finite()) {
                return Err(Error::NonFiniteSample {
                    signal: name.clone(),
                    index: i as u64,
                    value: c.values[i],
                });
            }
            let increasing = c.times.windows(2).all(|w| w[0] < w[1]);
            if !increasing || c.times.iter().any(|t| !t.is_finite()) {
                return Err(Error::Dense {
                    why: "every signal's times must be finite and strictly increasing",
                });
            }
        }
        dense::eval(&self.root, columns, &self.used, unit)
    }

    /// Robustness at every time `mode` defines (`N - horizon` values in strict mode, `N` in
    /// truncated mode), in one O(N) pass per operator.
    pub fn robustness(&self, columns: &[&[f64]], mode: Mode) -> Result<Vec<f64>> {
        self.signal(columns, mode)
    }

    /// Robustness at time `t`; reads only samples `t - past ..= t + horizon`, with `past` the
    /// reach of the past-time operators (0 without them).
    pub fn robustness_at(&self, columns: &[&[f64]], t: u64, mode: Mode) -> Result<f64> {
        self.value_at(columns, t, mode)
    }

    /// Boolean satisfaction at every time `mode` defines.
    ///
    /// Computed with the Boolean semantics itself, so it agrees with the sign of the
    /// robustness wherever that is not zero, and decides `rho == 0` exactly: `x >= 0` holds
    /// at `x = 0`, `x > 0` does not.
    pub fn satisfied(&self, columns: &[&[f64]], mode: Mode) -> Result<Vec<bool>> {
        self.signal(columns, mode)
    }

    /// Boolean satisfaction at time `t`.
    pub fn satisfied_at(&self, columns: &[&[f64]], t: u64, mode: Mode) -> Result<bool> {
        self.value_at(columns, t, mode)
    }

    /// Robustness and Boolean satisfaction at time `t`, with one evaluation where possible.
    ///
    /// The sign of the robustness decides satisfaction exactly wherever it is not zero
    /// (every operator is a `min`, a `max`, a negation or a comparison `lhs - rhs`, and
    /// `lhs - rhs > 0` holds exactly when `lhs > rhs` in IEEE arithmetic). Only a zero or
    /// NaN robustness runs the Boolean semantics as well, so the answer is always that of
    /// [`Monitor::satisfied_at`].
    pub fn judge_at(&self, columns: &[&[f64]], t: u64, mode: Mode) -> Result<(f64, bool)> {
        let rho: f64 = self.value_at(columns, t, mode)?;
        let sat = if rho > 0.0 {
            true
        } else if rho < 0.0 {
            false
        } else {
            self.value_at(columns, t, mode)?
        };
        Ok((rho, sat))
    }
}

impl Formula {
    /// Robustness of the formula over `trace` (see [`Monitor::robustness`]).
    pub fn robustness(&self, trace: &Trace, mode: Mode) -> Result<Vec<f64>> {
        Monitor::new(self, trace.names())?.robustness(&trace.columns(), mode)
    }

    /// Robustness at time `t` (see [`Monitor::robustness_at`]).
    pub fn robustness_at(&self, trace: &Trace, t: u64, mode: Mode) -> Result<f64> {
        Monitor::new(self, trace.names())?.robustness_at(&trace.columns(), t, mode)
    }

    /// Satisfaction at every time (see [`Monitor::satisfied`]).
    pub fn satisfied(&self, trace: &Trace, mode: Mode) -> Result<Vec<bool>> {
        Monitor::new(self, trace.names())?.satisfied(&trace.columns(), mode)
    }

    /// Satisfaction at time `t` (see [`Monitor::satisfied_at`]).
    pub fn satisfied_at(&self, trace: &Trace, t: u64, mode: Mode) -> Result<bool> {
        Monitor::new(self, trace.names())?.satisfied_at(&trace.columns(), t, mode)
    }
}

/// Whether every value is finite, in a pass without branches: `x * 0.0` is a zero for a finite
/// `x` and NaN for an infinity or a NaN, and four running sums of such products stay zero
/// exactly when every value is finite (independent sums, so the pass runs in vector lanes).
#[inline]
fn all_finite(xs: &[f64]) -> bool {
    let mut sums = [0.0f64; 4];
    let chunks = xs.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for (s, &x) in sums.iter_mut().zip(c) {
            *s += x * 0.0;
        }
    }
    for (s, &x) in sums.iter_mut().zip(rest) {
        *s += x * 0.0;
    }
    sums.iter().all(|&s| s == 0.0)
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn all_finite_finds_every_non_finite_value_wherever_it_is() {
        let finite = [0.0, -0.0, 1e308, -1e308, f64::MIN_POSITIVE, 5e-324, 3.5, -2.0, 7.0];
        for n in 0..=finite.len() {
            assert!(all_finite(&finite[..n]), "{n}");
            for at in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut xs = finite[..n].to_vec();
                    xs[at] = bad;
                    assert!(!all_finite(&xs), "{bad} at {at} of {n}");
                }
            }
        }
    }
}
