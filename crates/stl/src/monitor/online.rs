//! The online monitor: one sample at a time, memory bounded by the horizon.
//!
//! Every node is a stream transformer that emits its values in time order as soon as they are
//! decided. A predicate's value is decided by its own sample; `F[a,b]`/`G[a,b]` by the sample
//! `t + b`; `U[a,b]` at the latest by `t + b` and earlier once no later sample can change it.
//! [`OnlineMonitor::finish`] ends the trace and decides the rest over truncated windows, so a
//! whole trace pushed and finished gives exactly the offline truncated result.

use std::collections::VecDeque;

use super::plan::{Binder, Node};
use super::until::Until;
use super::value::{Direction, Max, Min, Value, vmax, vmin};
use super::window::SlidingWindow;
use crate::ast::Formula;
use crate::error::{Error, Result};

/// A decided value: robustness and satisfaction of the formula at time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The sample index the verdict is about.
    pub t: u64,
    /// Robustness at `t`.
    pub robustness: f64,
    /// Boolean satisfaction at `t` (exact, also where the robustness is 0).
    pub satisfied: bool,
}

#[derive(Debug)]
enum Stream<V> {
    Const(bool),
    Pred(Node),
    Not(Box<Stream<V>>),
    Fold { and: bool, children: Vec<(Stream<V>, VecDeque<V>)>, scratch: Vec<V> },
    Always { window: SlidingWindow<V, Min>, child: Box<Stream<V>>, scratch: Vec<V> },
    Eventually { window: SlidingWindow<V, Max>, child: Box<Stream<V>>, scratch: Vec<V> },
    Until { until: Box<Until<V>>, lhs: Box<Stream<V>>, rhs: Box<Stream<V>>, queues: Box<Pair<V>> },
}

#[derive(Debug, Default)]
struct Pair<V> {
    p: VecDeque<V>,
    q: VecDeque<V>,
    scratch: Vec<V>,
}

impl<V: Value> Stream<V> {
    fn new(node: &Node) -> Self {
        match node {
            Node::Const(b) => Stream::Const(*b),
            Node::Pred { .. } => Stream::Pred(node.clone()),
            Node::Not(a) => Stream::Not(Box::new(Stream::new(a))),
            Node::And(cs) | Node::Or(cs) => Stream::Fold {
                and: matches!(node, Node::And(_)),
                children: cs.iter().map(|c| (Stream::new(c), VecDeque::new())).collect(),
                scratch: Vec::new(),
            },
            Node::Always { lo, hi, child } => Stream::Always {
                window: SlidingWindow::new(*lo, *hi),
                child: Box::new(Stream::new(child)),
                scratch: Vec::new(),
            },
            Node::Eventually { lo, hi, child } => Stream::Eventually {
                window: SlidingWindow::new(*lo, *hi),
                child: Box::new(Stream::new(child)),
                scratch: Vec::new(),
            },
            Node::Until { lo, hi, lhs, rhs } => Stream::Until {
                until: Box::new(Until::new(*lo, *hi)),
                lhs: Box::new(Stream::new(lhs)),
                rhs: Box::new(Stream::new(rhs)),
                queues: Box::new(Pair {
                    p: VecDeque::new(),
                    q: VecDeque::new(),
                    scratch: Vec::new(),
                }),
            },
        }
    }

    /// Feeds one sample (`None`: the trace has ended); appends decided values to `out`.
    fn step(&mut self, sample: Option<&[f64]>, t: u64, out: &mut Vec<V>) -> Result<()> {
        match self {
            Stream::Const(b) => {
                if sample.is_some() {
                    out.push(V::constant(*b));
                }
            }
            Stream::Pred(Node::Pred { lhs, cmp, rhs, span }) => {
                if let Some(s) = sample {
                    let v = V::compare(lhs.at(s), *cmp, rhs.at(s));
                    if v.is_invalid() {
                        return Err(Error::Overflow { span: *span, t });
                    }
                    out.push(v);
                }
            }
            Stream::Pred(_) => {}
            Stream::Not(a) => {
                let from = out.len();
                a.step(sample, t, out)?;
                out[from..].iter_mut().for_each(|x| *x = x.negate());
            }
            Stream::Fold { and, children, scratch } => {
                for (child, queue) in children.iter_mut() {
                    scratch.clear();
                    child.step(sample, t, scratch)?;
                    queue.extend(scratch.drain(..));
                }
                let op: fn(V, V) -> V = if *and { vmin } else { vmax };
                while children.iter().all(|(_, q)| !q.is_empty()) {
                    let mut acc: Option<V> = None;
                    for (_, q) in children.iter_mut() {
                        if let Some(v) = q.pop_front() {
                            acc = Some(acc.map_or(v, |a| op(a, v)));
                        }
                    }
                    if let Some(v) = acc {
                        out.push(v);
                    }
                }
            }
            Stream::Always { window, child, scratch } => {
                slide(window, child, scratch, sample, t, out)?;
            }
            Stream::Eventually { window, child, scratch } => {
                slide(window, child, scratch, sample, t, out)?;
            }
            Stream::Until { until, lhs, rhs, queues } => {
                let Pair { p, q, scratch } = &mut **queues;
                scratch.clear();
                lhs.step(sample, t, scratch)?;
                p.extend(scratch.drain(..));
                rhs.step(sample, t, scratch)?;
                q.extend(scratch.drain(..));
                while let (Some(&pv), Some(&qv)) = (p.front(), q.front()) {
                    p.pop_front();
                    q.pop_front();
                    until.push(pv, qv, out);
                }
                if sample.is_none() {
                    until.finish(out);
                }
            }
        }
        Ok(())
    }
}

/// Feeds a window node: the child's new outputs go through the window.
fn slide<V: Value, D: Direction>(
    window: &mut SlidingWindow<V, D>,
    child: &mut Stream<V>,
    scratch: &mut Vec<V>,
    sample: Option<&[f64]>,
    t: u64,
    out: &mut Vec<V>,
) -> Result<()> {
    scratch.clear();
    child.step(sample, t, scratch)?;
    out.extend(scratch.iter().filter_map(|&v| window.push(v)));
    if sample.is_none() {
        out.extend(std::iter::from_fn(|| window.finish()));
    }
    Ok(())
}

/// Monitors a formula one sample at a time.
///
/// [`push`](Self::push) returns the verdicts the new sample decides, in time order: the verdict
/// for `t` comes at the latest with sample `t + horizon`, earlier where the formula allows it.
/// Memory stays bounded by the horizon, whatever the length of the trace.
/// [`finish`](Self::finish) ends the trace and returns the remaining verdicts with windows cut
/// at the last sample (the truncated semantics of [`Mode::Truncated`](crate::Mode)).
///
/// ```
/// let f = stl::parse("F[0,2] x >= 1").unwrap();
/// let mut m = stl::OnlineMonitor::new(&f, &["x"]).unwrap();
/// assert!(m.push(&[0.0]).unwrap().is_empty());
/// assert!(m.push(&[3.0]).unwrap().is_empty());
/// let v = m.push(&[0.5]).unwrap();
/// assert_eq!((v[0].t, v[0].robustness, v[0].satisfied), (0, 2.0, true));
/// assert_eq!(m.finish().len(), 2);
/// ```
#[derive(Debug)]
pub struct OnlineMonitor {
    names: Vec<String>,
    robustness: Stream<f64>,
    satisfaction: Stream<bool>,
    rho: VecDeque<f64>,
    sat: VecDeque<bool>,
    rho_scratch: Vec<f64>,
    sat_scratch: Vec<bool>,
    next_verdict: u64,
    samples: u64,
    finished: bool,
    verdicts: Vec<Verdict>,
}

impl OnlineMonitor {
    /// A monitor for `formula` over samples whose values come in the order of `names`.
    pub fn new<S: AsRef<str>>(formula: &Formula, names: &[S]) -> Result<Self> {
        let node = Binder::new(names)?.bind(formula)?;
        Ok(OnlineMonitor {
            names: names.iter().map(|n| n.as_ref().to_owned()).collect(),
            robustness: Stream::new(&node),
            satisfaction: Stream::new(&node),
            rho: VecDeque::new(),
            sat: VecDeque::new(),
            rho_scratch: Vec::new(),
            sat_scratch: Vec::new(),
            next_verdict: 0,
            samples: 0,
            finished: false,
            verdicts: Vec::new(),
        })
    }

    /// How many samples have been pushed.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Takes the next sample (one value per signal, in the order given to [`new`](Self::new))
    /// and returns the verdicts it decides.
    ///
    /// A sample of the wrong width or with a non-finite value is refused and changes nothing.
    /// An arithmetic overflow inside a predicate ends the trace: later pushes are refused.
    pub fn push(&mut self, sample: &[f64]) -> Result<&[Verdict]> {
        if self.finished {
            return Err(Error::Finished);
        }
        if sample.len() != self.names.len() {
            return Err(Error::SampleWidth { got: sample.len(), expected: self.names.len() });
        }
        if let Some(k) = sample.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFiniteSample {
                signal: self.names[k].clone(),
                index: self.samples,
                value: sample[k],
            });
        }
        let t = self.samples;
        if let Err(e) = self.step(Some(sample), t) {
            self.finished = true;
            return Err(e);
        }
        self.samples += 1;
        Ok(&self.verdicts)
    }

    /// Ends the trace and returns every verdict not yet given, over truncated windows.
    /// Calling it again returns nothing.
    pub fn finish(&mut self) -> &[Verdict] {
        if self.finished {
            self.verdicts.clear();
            return &self.verdicts;
        }
        self.finished = true;
        // Without a sample no predicate is evaluated, so no arithmetic can fail here.
        let _ = self.step(None, self.samples);
        &self.verdicts
    }

    fn step(&mut self, sample: Option<&[f64]>, t: u64) -> Result<()> {
        self.verdicts.clear();
        self.rho_scratch.clear();
        self.sat_scratch.clear();
        self.robustness.step(sample, t, &mut self.rho_scratch)?;
        self.satisfaction.step(sample, t, &mut self.sat_scratch)?;
        self.rho.extend(self.rho_scratch.drain(..));
        self.sat.extend(self.sat_scratch.drain(..));
        while let (Some(&r), Some(&s)) = (self.rho.front(), self.sat.front()) {
            self.rho.pop_front();
            self.sat.pop_front();
            self.verdicts.push(Verdict { t: self.next_verdict, robustness: r, satisfied: s });
            self.next_verdict += 1;
        }
        Ok(())
    }
}
