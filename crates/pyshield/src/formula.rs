//! The STL API: `parse`, `Formula` (offline robustness and satisfaction) and `OnlineMonitor`.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyMapping;

use crate::arrays::{expect_shape, f64_array, finite, str_items, values};
use crate::errors::{Failure, Result};

/// Parses an STL formula. With `sampling_period` (seconds per sample) interval bounds may be
/// times (`F[0.5s, 1.5s]`), and `unit` (`"s"`, `"ms"`, `"us"`, `"ns"`) gives the unit of bounds
/// written without one; `rtamt=True` reads `until`, `since` and `unless` with RTAMT's meaning.
#[pyfunction]
#[pyo3(signature = (text, *, sampling_period = None, unit = None, rtamt = false))]
pub(crate) fn parse(
    text: &str,
    sampling_period: Option<f64>,
    unit: Option<&str>,
    rtamt: bool,
) -> Result<Formula> {
    let unit = match unit {
        None => None,
        Some(u) => Some(stl::TimeUnit::from_name(u).ok_or_else(|| {
            Failure::Parameter(format!("unit: {u:?} is not one of \"s\", \"ms\", \"us\", \"ns\""))
        })?),
    };
    if unit.is_some() && sampling_period.is_none() {
        return Err(Failure::Parameter(
            "unit: bounds in a unit need sampling_period= to become steps".into(),
        ));
    }
    let options = stl::ParseOptions { sampling_period, unit, rtamt };
    Formula::parse_with(text, &options)
}

/// A parsed STL formula. Signals are read from a mapping of names to 1-D arrays, or from a 2-D
/// array of shape `(samples, len(names))` with `names=`.
#[pyclass(module = "pyshield._pyshield", frozen)]
pub(crate) struct Formula {
    pub(crate) inner: stl::Formula,
    text: String,
    /// The monitor of the last call and the signal names it was built for.
    monitor: std::sync::Mutex<Option<(Vec<String>, stl::Monitor)>>,
}

impl Formula {
    pub(crate) fn parse(text: &str) -> Result<Formula> {
        Formula::parse_with(text, &stl::ParseOptions::default())
    }

    fn parse_with(text: &str, options: &stl::ParseOptions) -> Result<Formula> {
        let inner = stl::parse_with(text, options)
            .map_err(|error| Failure::Syntax { error, source: text.to_owned() })?;
        Ok(Formula::from_inner(inner, text.to_owned()))
    }

    fn from_inner(inner: stl::Formula, text: String) -> Formula {
        Formula { inner, text, monitor: std::sync::Mutex::new(None) }
    }
}

fn mode(truncate: bool) -> stl::Mode {
    if truncate { stl::Mode::Truncated } else { stl::Mode::Strict }
}

/// The columns of the signals a caller passed: views of the caller's own arrays where they are
/// contiguous float64 (no copy), else columns copied out of a 2-D array.
enum Columns<'py> {
    Views(Vec<PyReadonlyArrayDyn<'py, f64>>),
    Owned(Vec<Vec<f64>>),
}

impl Columns<'_> {
    fn slices(&self) -> Result<Vec<&[f64]>> {
        match self {
            Columns::Views(arrays) => arrays
                .iter()
                .map(|a| {
                    a.as_slice().map_err(|_| {
                        Failure::State(
                            "a contiguous array gave no slice (a bug: please report it)".into(),
                        )
                    })
                })
                .collect(),
            Columns::Owned(columns) => Ok(columns.iter().map(Vec::as_slice).collect()),
        }
    }
}

/// Signal names and columns from what the caller passed.
fn read_signals<'py>(
    signals: &Bound<'py, PyAny>,
    names: Option<Vec<String>>,
) -> Result<(Vec<String>, Columns<'py>)> {
    if let Ok(map) = signals.cast::<PyMapping>() {
        if names.is_some() {
            return Err(Failure::Input(
                "names=: only for a 2-D array; a mapping names its signals itself".into(),
            ));
        }
        let (mut names, mut views) = (Vec::new(), Vec::new());
        for (name, value) in str_items(map, "signals")? {
            let what = format!("signal '{name}'");
            let a = f64_array(&value, &what)?;
            expect_shape(&a, &[None], &what)?;
            names.push(name);
            views.push(a.try_readonly().map_err(|e| Failure::State(format!("{what}: {e}")))?);
        }
        return Ok((names, Columns::Views(views)));
    }
    let Some(names) = names else {
        return Err(Failure::Input(
            "signals: give a mapping of names to 1-D arrays, or a 2-D array with names=[...]"
                .into(),
        ));
    };
    let a = f64_array(signals, "signals")?;
    expect_shape(&a, &[None, Some(names.len())], "signals (samples x names)")?;
    let n = a.shape()[0];
    let flat = values(&a, "signals")?;
    let k = names.len();
    let columns = (0..k).map(|j| (0..n).map(|i| flat[i * k + j]).collect()).collect();
    Ok((names, Columns::Owned(columns)))
}

impl Formula {
    /// `f` of a monitor of this formula over signals named `names`: the one kept from the last
    /// call when the names are the same (its work buffers stay warm: a first touch of fresh
    /// memory costs more than the passes over it), else a new one. The monitor is taken out
    /// of the cache while `f` runs, so that a call in another thread, which may hold the GIL
    /// this one waits for, never waits for it.
    fn with_monitor<T>(
        &self,
        names: Vec<String>,
        f: impl FnOnce(&stl::Monitor) -> Result<T>,
    ) -> Result<T> {
        let cached = self.monitor.lock().unwrap_or_else(std::sync::PoisonError::into_inner).take();
        let monitor = match cached {
            Some((n, m)) if n == names => m,
            _ => stl::Monitor::new(&self.inner, &names)?,
        };
        let out = f(&monitor);
        *self.monitor.lock().unwrap_or_else(std::sync::PoisonError::into_inner) =
            Some((names, monitor));
        out
    }
}

/// Change points of a piecewise-constant signal: times and values.
type Changes<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A time given from Python as a sample index: negative ones are refused by name (as a `u64`
/// argument they would be an `OverflowError` of the conversion).
fn sample_index(t: i64) -> Result<u64> {
    u64::try_from(t)
        .map_err(|_| Failure::Input(format!("t = {t}: a time is a sample index, at least 0")))
}

#[pymethods]
impl Formula {
    #[new]
    fn new(text: &str) -> Result<Formula> {
        Formula::parse(text)
    }

    /// Samples after `t` that the value at `t` depends on.
    #[getter]
    fn horizon(&self) -> u64 {
        self.inner.horizon()
    }

    /// Samples before `t` that the value at `t` depends on (the past-time operators' reach),
    /// `None` where an unbounded past operator reads back to the start.
    #[getter]
    fn past_horizon(&self) -> Option<u64> {
        let steps = self.inner.past_horizon();
        (steps < u64::from(stl::ast::Interval::UNBOUNDED)).then_some(steps)
    }

    /// The past-time form (RTAMT's `pastify`): past operators only, its value at `t` that of
    /// this formula at `t - horizon`, so an online monitor gives it with sample `t`.
    fn pastify(&self) -> Result<Formula> {
        let past = self.inner.pastify()?;
        let text = past.to_string();
        Ok(Formula::from_inner(past, text))
    }

    /// Robustness over dense time: `signals` maps each name to `(times, values)` (times
    /// strictly increasing; each value holds until the next sample), interval bounds are
    /// `unit` seconds per step. Returns `(times, values)`: the change points of the
    /// piecewise-constant robustness on the signals' common span.
    #[pyo3(signature = (signals, *, unit = 1.0))]
    fn dense_robustness<'py>(
        &self,
        py: Python<'py>,
        signals: &Bound<'py, PyMapping>,
        unit: f64,
    ) -> Result<Changes<'py>> {
        let mut names = Vec::new();
        let mut columns = Vec::new();
        for (name, value) in str_items(signals, "signals")? {
            let what = format!("signal '{name}'");
            let (times, values): (Vec<f64>, Vec<f64>) = value.extract().map_err(|_| {
                Failure::Input(format!("{what}: give (times, values), two sequences of numbers"))
            })?;
            names.push(name);
            columns.push(stl::DenseSignal { times, values });
        }
        let monitor = stl::Monitor::new(&self.inner, &names)?;
        let out = py.detach(|| monitor.dense_robustness(&columns, unit))?;
        Ok((PyArray1::from_vec(py, out.times), PyArray1::from_vec(py, out.values)))
    }

    /// Whether every future-time operator has an upper bound (a finite horizon).
    #[getter]
    fn bounded_future(&self) -> bool {
        self.inner.is_bounded_future()
    }

    /// Signal names the formula reads, in order of first use.
    #[getter]
    fn signals(&self) -> Vec<String> {
        self.inner.signals().into_iter().map(str::to_owned).collect()
    }

    /// The text it was parsed from.
    #[getter]
    fn text(&self) -> &str {
        &self.text
    }

    fn __str__(&self) -> String {
        self.inner.to_string()
    }

    fn __repr__(&self) -> String {
        format!("Formula({:?})", self.inner.to_string())
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Formula>().is_ok_and(|o| o.get().inner.to_string() == self.inner.to_string())
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.inner.to_string().hash(&mut h);
        h.finish()
    }

    /// Robustness at every time: `samples - horizon` values, or `samples` with
    /// `truncate=True` (windows cut at the last sample).
    #[pyo3(signature = (signals, *, names = None, truncate = false))]
    fn robustness<'py>(
        &self,
        py: Python<'py>,
        signals: &Bound<'py, PyAny>,
        names: Option<Vec<String>>,
        truncate: bool,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let (names, columns) = read_signals(signals, names)?;
        let cols = columns.slices()?;
        let out = self.with_monitor(names, |m| {
            py.detach(|| m.robustness(&cols, mode(truncate))).map_err(Failure::from)
        })?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// For `bench/python_stl.py`: the best of `repeats` timings (seconds) of the Rust
    /// monitor's `robustness` alone on these signals, the conversion from Python done once
    /// outside the timing, so that the overhead of a Python call is a ratio of one run.
    #[pyo3(signature = (signals, *, names = None, truncate = false, repeats = 30))]
    fn _time_robustness(
        &self,
        py: Python<'_>,
        signals: &Bound<'_, PyAny>,
        names: Option<Vec<String>>,
        truncate: bool,
        repeats: usize,
    ) -> Result<f64> {
        let (names, columns) = read_signals(signals, names)?;
        let cols = columns.slices()?;
        self.with_monitor(names, |m| {
            py.detach(|| {
                let mut best = f64::INFINITY;
                for _ in 0..repeats.max(1) {
                    let start = std::time::Instant::now();
                    let out = m.robustness(&cols, mode(truncate))?;
                    best = best.min(start.elapsed().as_secs_f64());
                    std::hint::black_box(out);
                }
                Ok::<f64, stl::Error>(best)
            })
            .map_err(Failure::from)
        })
    }

    /// Boolean satisfaction at every time (exact also where the robustness is 0).
    #[pyo3(signature = (signals, *, names = None, truncate = false))]
    fn satisfied<'py>(
        &self,
        py: Python<'py>,
        signals: &Bound<'py, PyAny>,
        names: Option<Vec<String>>,
        truncate: bool,
    ) -> Result<Bound<'py, PyArray1<bool>>> {
        let (names, columns) = read_signals(signals, names)?;
        let cols = columns.slices()?;
        let out = self.with_monitor(names, |m| {
            py.detach(|| m.satisfied(&cols, mode(truncate))).map_err(Failure::from)
        })?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Robustness at time `t` (reads samples `t..=t + horizon` only).
    #[pyo3(signature = (signals, t, *, names = None, truncate = false))]
    fn robustness_at(
        &self,
        signals: &Bound<'_, PyAny>,
        t: i64,
        names: Option<Vec<String>>,
        truncate: bool,
    ) -> Result<f64> {
        let t = sample_index(t)?;
        let (names, columns) = read_signals(signals, names)?;
        let cols = columns.slices()?;
        self.with_monitor(names, |m| Ok(m.robustness_at(&cols, t, mode(truncate))?))
    }

    /// Boolean satisfaction at time `t`.
    #[pyo3(signature = (signals, t, *, names = None, truncate = false))]
    fn satisfied_at(
        &self,
        signals: &Bound<'_, PyAny>,
        t: i64,
        names: Option<Vec<String>>,
        truncate: bool,
    ) -> Result<bool> {
        let t = sample_index(t)?;
        let (names, columns) = read_signals(signals, names)?;
        let cols = columns.slices()?;
        self.with_monitor(names, |m| Ok(m.satisfied_at(&cols, t, mode(truncate))?))
    }
}

/// One verdict of the online monitor: robustness and satisfaction at sample `t`.
#[pyclass(module = "pyshield._pyshield", frozen, get_all)]
#[derive(Clone, Copy)]
pub(crate) struct Verdict {
    t: u64,
    robustness: f64,
    satisfied: bool,
}

#[pymethods]
impl Verdict {
    fn __repr__(&self) -> String {
        format!(
            "Verdict(t={}, robustness={}, satisfied={})",
            self.t,
            self.robustness,
            if self.satisfied { "True" } else { "False" }
        )
    }
}

fn verdicts(v: &[stl::Verdict]) -> Vec<Verdict> {
    v.iter().map(|v| Verdict { t: v.t, robustness: v.robustness, satisfied: v.satisfied }).collect()
}

/// Monitors a formula sample by sample with bounded memory: a verdict for time `t` is given as
/// soon as sample `t + horizon` has arrived; `finish()` gives the rest, truncated at the last
/// sample.
#[pyclass(module = "pyshield._pyshield")]
pub(crate) struct OnlineMonitor {
    inner: stl::OnlineMonitor,
    width: usize,
}

#[pymethods]
impl OnlineMonitor {
    #[new]
    fn new(formula: &Bound<'_, PyAny>, names: Vec<String>) -> Result<OnlineMonitor> {
        let parsed;
        let f = match formula.cast::<Formula>() {
            Ok(f) => &f.get().inner,
            Err(_) => {
                let text: String = formula.extract().map_err(|_| {
                    Failure::Input("formula: give a Formula or a formula text".into())
                })?;
                parsed = Formula::parse(&text)?;
                &parsed.inner
            }
        };
        Ok(OnlineMonitor { inner: stl::OnlineMonitor::new(f, &names)?, width: names.len() })
    }

    /// Samples pushed so far.
    #[getter]
    fn samples(&self) -> u64 {
        self.inner.samples()
    }

    /// Feeds one sample (one value per name, in the order of `names`); returns the verdicts
    /// that became final.
    fn push(&mut self, sample: &Bound<'_, PyAny>) -> Result<Vec<Verdict>> {
        let a = f64_array(sample, "sample")?;
        expect_shape(&a, &[Some(self.width)], "sample")?;
        let v = values(&a, "sample")?;
        finite(&v, 1, "sample")?;
        Ok(verdicts(self.inner.push(&v)?))
    }

    /// Ends the trace: the verdicts of the last `horizon` samples, with windows cut at the
    /// last sample.
    fn finish(&mut self) -> Vec<Verdict> {
        verdicts(self.inner.finish())
    }
}
