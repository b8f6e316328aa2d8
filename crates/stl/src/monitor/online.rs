//! The online monitor: one sample at a time, memory bounded by the horizon.
//!
//! Every node is a stream transformer that emits its values in time order as soon as they are
//! decided. A predicate's value is decided by its own sample; `F[a,b]`/`G[a,b]` by the sample
//! `t + b`; `U[a,b]` at the latest by `t + b` and earlier once no later sample can change it.
//! [`OnlineMonitor::finish`] ends the trace and decides the rest over truncated windows, so a
//! whole trace pushed and finished gives exactly the offline truncated result.

use std::collections::VecDeque;

use super::plan::{Binder, Lin, Node};
use super::until::{SinceWindow, Until};
use super::value::{Direction, Dual, Max, Min, Value, vmax, vmin};
use super::window::{PastWindow, SlidingWindow};
use crate::ast::{Cmp, Formula};
use crate::error::{Error, Result};
use crate::span::Span;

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

/// A linear expression, with its common shapes unrolled: the same operations as
/// [`Lin::at`], so the same bits.
#[derive(Debug)]
enum Term {
    Const(f64),
    Affine(f64, f64, usize),
    General(Lin),
}

impl Term {
    fn new(l: &Lin) -> Term {
        match l.affine() {
            Some((c0, None)) => Term::Const(c0),
            Some((c0, Some((c1, k)))) => Term::Affine(c0, c1, k),
            None => Term::General(l.clone()),
        }
    }

    #[inline(always)]
    fn at(&self, s: &[f64]) -> f64 {
        match *self {
            Term::Const(c) => c,
            Term::Affine(c0, c1, k) => c0 + c1 * s[k],
            Term::General(ref l) => l.at(s),
        }
    }
}

/// A predicate `lhs cmp rhs` on one sample, as the difference that is its robustness:
/// `lhs - rhs` for `>=`/`>`, `rhs - lhs` for `<=`/`<` (the operations of
/// [`Value::compare`] for `f64`, so the same bits).
#[derive(Debug)]
struct Pred {
    sides: Sides,
    /// `<=`/`<`: the difference is `rhs - lhs`.
    flip: bool,
    /// `>=`/`<=`: a zero difference satisfies it.
    inclusive: bool,
    span: Span,
}

/// The two sides of a predicate, with the common shape (a column against a constant)
/// unrolled.
#[derive(Debug)]
enum Sides {
    /// `c0 + c1 * s[k]` against the constant `r`.
    ColumnConst {
        c0: f64,
        c1: f64,
        k: usize,
        r: f64,
    },
    General {
        lhs: Term,
        rhs: Term,
    },
}

impl Pred {
    fn new(lhs: &Lin, cmp: Cmp, rhs: &Lin, span: Span) -> Pred {
        let sides = match (Term::new(lhs), Term::new(rhs)) {
            (Term::Affine(c0, c1, k), Term::Const(r)) => Sides::ColumnConst { c0, c1, k, r },
            (lhs, rhs) => Sides::General { lhs, rhs },
        };
        Pred {
            sides,
            flip: matches!(cmp, Cmp::Le | Cmp::Lt),
            inclusive: matches!(cmp, Cmp::Ge | Cmp::Le),
            span,
        }
    }

    /// Its value, `None` if the arithmetic overflowed (a NaN robustness).
    #[inline(always)]
    fn value<V: Value>(&self, s: &[f64]) -> Option<V> {
        let (v, overflowed) = self.raw::<V>(s);
        if overflowed { None } else { Some(v) }
    }

    /// Its value, and whether the arithmetic overflowed: the difference of the sides is not a
    /// number (equal infinite sides), an error in both semantics, so that a Boolean verdict
    /// never stands where the robustness has none.
    #[inline(always)]
    fn raw<V: Value>(&self, s: &[f64]) -> (V, bool) {
        let (l, r) = match self.sides {
            Sides::ColumnConst { c0, c1, k, r } => (c0 + c1 * s[k], r),
            Sides::General { ref lhs, ref rhs } => (lhs.at(s), rhs.at(s)),
        };
        let rho = if self.flip { r - l } else { l - r };
        (V::difference(rho, self.inclusive), rho.is_nan())
    }
}

/// A subtree whose value at `t` depends on sample `t` alone (predicates, constants and their
/// Boolean combinations): evaluated on the spot, without the queues that align streams.
#[derive(Debug)]
enum Instant {
    Const(bool),
    Pred(Pred),
    Not(Box<Instant>),
    Fold {
        and: bool,
        children: Vec<Instant>,
    },
    /// A fold of predicates only: one loop, no recursion.
    Preds {
        and: bool,
        preds: Vec<Pred>,
    },
}

impl Instant {
    fn new(node: &Node) -> Option<Instant> {
        Some(match node {
            Node::Const(b) => Instant::Const(*b),
            Node::Pred { lhs, cmp, rhs, span } => Instant::Pred(Pred::new(lhs, *cmp, rhs, *span)),
            Node::Not(a) => Instant::Not(Box::new(Instant::new(a)?)),
            Node::And(cs) | Node::Or(cs) => {
                let and = matches!(node, Node::And(_));
                let children: Vec<Instant> = cs.iter().map(Instant::new).collect::<Option<_>>()?;
                if !children.is_empty() && children.iter().all(|c| matches!(c, Instant::Pred(_))) {
                    let preds = children
                        .into_iter()
                        .filter_map(|c| if let Instant::Pred(p) = c { Some(p) } else { None })
                        .collect();
                    Instant::Preds { and, preds }
                } else {
                    Instant::Fold { and, children }
                }
            }
            Node::Always { .. }
            | Node::Eventually { .. }
            | Node::Once { .. }
            | Node::Historically { .. }
            | Node::Until { .. }
            | Node::Since { .. } => return None,
        })
    }

    /// The value on sample `s` at time `t`, with the operations of the queued streams in
    /// their order, so both give the same bits.
    #[inline]
    fn eval<V: Value>(&self, s: &[f64], t: u64) -> Result<V> {
        match self.value(s) {
            Some(v) => Ok(v),
            None => Err(Error::Overflow { span: self.overflowed::<V>(s), t }),
        }
    }

    /// The value on sample `s`; `None` if a predicate's arithmetic overflowed.
    fn value<V: Value>(&self, s: &[f64]) -> Option<V> {
        match self {
            Instant::Const(b) => Some(V::constant(*b)),
            Instant::Pred(p) => p.value(s),
            Instant::Not(a) => Some(a.value::<V>(s)?.negate()),
            Instant::Preds { and, preds } => {
                // Every predicate is evaluated and checked once at the end, without a branch
                // per predicate (an invalid value would vanish in the fold, hence the flag).
                let (first, rest) = preds.split_first()?;
                let (mut acc, mut bad) = first.raw::<V>(s);
                for p in rest {
                    let (v, overflowed) = p.raw::<V>(s);
                    bad |= overflowed;
                    acc = if *and { vmin(acc, v) } else { vmax(acc, v) };
                }
                if bad { None } else { Some(acc) }
            }
            Instant::Fold { and, children } => {
                let Some((first, rest)) = children.split_first() else {
                    return Some(V::constant(*and));
                };
                let mut acc = first.value::<V>(s)?;
                for c in rest {
                    let v = c.value(s)?;
                    acc = if *and { vmin(acc, v) } else { vmax(acc, v) };
                }
                Some(acc)
            }
        }
    }

    /// Where the arithmetic overflowed on `s` (the first such predicate): the rare path.
    #[cold]
    fn overflowed<V: Value>(&self, s: &[f64]) -> Span {
        let first = |ps: &mut dyn Iterator<Item = Span>| ps.next();
        match self {
            Instant::Const(_) => None,
            Instant::Pred(p) => Some(p.span),
            Instant::Not(a) => Some(a.overflowed::<V>(s)),
            Instant::Preds { preds, .. } => {
                first(&mut preds.iter().filter(|p| p.value::<V>(s).is_none()).map(|p| p.span))
            }
            Instant::Fold { children, .. } => first(
                &mut children
                    .iter()
                    .filter(|c| c.value::<V>(s).is_none())
                    .map(|c| c.overflowed::<V>(s)),
            ),
        }
        .unwrap_or_default()
    }
}

#[derive(Debug)]
enum Stream<V> {
    Instant(Instant),
    Const(bool),
    Pred(Node),
    Not(Box<Stream<V>>),
    Fold {
        and: bool,
        children: Vec<(Stream<V>, VecDeque<V>)>,
        scratch: Vec<V>,
        /// `Some(d)` when every child is one-value with the same delay `d`: they decide the
        /// same samples at the same time, so the fold needs no queues.
        lockstep: Option<u64>,
    },
    /// `fast`: the child is one-value ([`Stream::single`]), decided once at construction so
    /// that no sample walks the subtree to ask.
    Always {
        window: SlidingWindow<V, Min>,
        child: Box<Stream<V>>,
        scratch: Vec<V>,
        fast: bool,
    },
    Eventually {
        window: SlidingWindow<V, Max>,
        child: Box<Stream<V>>,
        scratch: Vec<V>,
        fast: bool,
    },
    Once {
        window: PastWindow<V, Max>,
        child: Box<Stream<V>>,
        scratch: Vec<V>,
    },
    Historically {
        window: PastWindow<V, Min>,
        child: Box<Stream<V>>,
        scratch: Vec<V>,
    },
    Until {
        until: Box<Until<V>>,
        lhs: Box<Stream<V>>,
        rhs: Box<Stream<V>>,
        queues: Box<Pair<V>>,
    },
    /// `lockstep`: both operands are one-value streams with the same delay.
    Since {
        since: Box<SinceWindow<V>>,
        lhs: Box<Stream<V>>,
        rhs: Box<Stream<V>>,
        queues: Box<Pair<V>>,
        lockstep: Option<u64>,
    },
}

#[derive(Debug, Default)]
struct Pair<V> {
    p: VecDeque<V>,
    q: VecDeque<V>,
    scratch: Vec<V>,
}

impl<V: Value> Pair<V> {
    /// Steps both operands, queues their values and hands every aligned pair to `f`, in
    /// time order.
    fn feed(
        &mut self,
        lhs: &mut Stream<V>,
        rhs: &mut Stream<V>,
        sample: Option<&[f64]>,
        t: u64,
        mut f: impl FnMut(V, V),
    ) -> Result<()> {
        let Pair { p, q, scratch } = self;
        scratch.clear();
        lhs.step(sample, t, scratch)?;
        p.extend(scratch.drain(..));
        rhs.step(sample, t, scratch)?;
        q.extend(scratch.drain(..));
        while let (Some(&pv), Some(&qv)) = (p.front(), q.front()) {
            p.pop_front();
            q.pop_front();
            f(pv, qv);
        }
        Ok(())
    }
}

impl<V: Value> Stream<V> {
    fn new(node: &Node) -> Self {
        if let Some(i) = Instant::new(node) {
            return Stream::Instant(i);
        }
        match node {
            Node::Const(b) => Stream::Const(*b),
            Node::Pred { .. } => Stream::Pred(node.clone()),
            Node::Not(a) => Stream::Not(Box::new(Stream::new(a))),
            Node::And(cs) | Node::Or(cs) => {
                let children: Vec<(Stream<V>, VecDeque<V>)> =
                    cs.iter().map(|c| (Stream::new(c), VecDeque::new())).collect();
                let delays: Vec<Option<u64>> = children.iter().map(|(c, _)| c.delay()).collect();
                let lockstep = match delays.first() {
                    Some(&Some(d)) if delays.iter().all(|&x| x == Some(d)) => Some(d),
                    _ => None,
                };
                Stream::Fold {
                    and: matches!(node, Node::And(_)),
                    children,
                    scratch: Vec::new(),
                    lockstep,
                }
            }
            Node::Always { lo, hi, child } => {
                let child = Box::new(Stream::new(child));
                let fast = child.single();
                Stream::Always {
                    window: SlidingWindow::new(*lo, *hi),
                    child,
                    scratch: Vec::new(),
                    fast,
                }
            }
            Node::Eventually { lo, hi, child } => {
                let child = Box::new(Stream::new(child));
                let fast = child.single();
                Stream::Eventually {
                    window: SlidingWindow::new(*lo, *hi),
                    child,
                    scratch: Vec::new(),
                    fast,
                }
            }
            Node::Once { lo, hi, child } => Stream::Once {
                window: PastWindow::new(*lo, *hi),
                child: Box::new(Stream::new(child)),
                scratch: Vec::new(),
            },
            Node::Historically { lo, hi, child } => Stream::Historically {
                window: PastWindow::new(*lo, *hi),
                child: Box::new(Stream::new(child)),
                scratch: Vec::new(),
            },
            Node::Since { lo, hi, lhs, rhs } => {
                let (lhs, rhs) = (Box::new(Stream::new(lhs)), Box::new(Stream::new(rhs)));
                let lockstep = match (lhs.delay(), rhs.delay()) {
                    (Some(a), Some(b)) if a == b => Some(a),
                    _ => None,
                };
                Stream::Since {
                    since: Box::new(SinceWindow::new(*lo, *hi)),
                    lhs,
                    rhs,
                    queues: Box::new(Pair {
                        p: VecDeque::new(),
                        q: VecDeque::new(),
                        scratch: Vec::new(),
                    }),
                    lockstep,
                }
            }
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
            Stream::Instant(i) => {
                if let Some(s) = sample {
                    out.push(i.eval(s, t)?);
                }
            }
            Stream::Const(b) => {
                if sample.is_some() {
                    out.push(V::constant(*b));
                }
            }
            Stream::Pred(Node::Pred { lhs, cmp, rhs, span }) => {
                if let Some(s) = sample {
                    let (l, r) = (lhs.at(s), rhs.at(s));
                    if (l - r).is_nan() {
                        return Err(Error::Overflow { span: *span, t });
                    }
                    out.push(V::compare(l, *cmp, r));
                }
            }
            Stream::Pred(_) => {}
            Stream::Not(a) => {
                let from = out.len();
                a.step(sample, t, out)?;
                out[from..].iter_mut().for_each(|x| *x = x.negate());
            }
            Stream::Fold { and, children, scratch, .. } => {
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
            Stream::Always { window, child, scratch, fast } => {
                slide(window, child, scratch, *fast, sample, t, out)?;
            }
            Stream::Eventually { window, child, scratch, fast } => {
                slide(window, child, scratch, *fast, sample, t, out)?;
            }
            Stream::Once { window, child, scratch } => {
                look_back(window, child, scratch, sample, t, out)?;
            }
            Stream::Historically { window, child, scratch } => {
                look_back(window, child, scratch, sample, t, out)?;
            }
            Stream::Until { until, lhs, rhs, queues } => {
                queues.feed(lhs, rhs, sample, t, |pv, qv| until.push(pv, qv, out))?;
                if sample.is_none() {
                    until.finish(out);
                }
            }
            Stream::Since { since, lhs, rhs, queues, .. } => {
                queues.feed(lhs, rhs, sample, t, |pv, qv| out.push(since.push(pv, qv)))?;
            }
        }
        Ok(())
    }
}

impl<V: Value> Stream<V> {
    /// Whether this stream gives at most one value per sample, in step with its input:
    /// predicates and their connectives, and windows and negations over such streams.
    fn single(&self) -> bool {
        self.delay().is_some()
    }

    /// For a [`single`](Self::single) stream, how many samples after its own the value for
    /// `t` comes (`None` for the others).
    fn delay(&self) -> Option<u64> {
        match self {
            Stream::Instant(_) => Some(0),
            // Built only inside `Instant`s; not taken through the one-value path.
            Stream::Const(_) | Stream::Pred(_) | Stream::Until { .. } => None,
            Stream::Not(a) => a.delay(),
            Stream::Always { window, child, .. } => Some(child.delay()? + window.hi()),
            Stream::Eventually { window, child, .. } => Some(child.delay()? + window.hi()),
            Stream::Once { child, .. } | Stream::Historically { child, .. } => child.delay(),
            Stream::Fold { lockstep, .. } | Stream::Since { lockstep, .. } => *lockstep,
        }
    }

    /// One sample through a [`single`](Self::single) stream: the value it decides, if any,
    /// without a buffer. On another stream, the values go through `step` (never the case: the
    /// callers ask `single` first).
    #[inline]
    fn step_one(&mut self, s: &[f64], t: u64) -> Result<Option<V>> {
        let mut fault = None;
        let v = self.next_one(s, t, &mut fault);
        match fault {
            None => Ok(v),
            Some(e) => Err(e.into_error(t)),
        }
    }

    /// [`step_one`](Self::step_one) with the error written aside (`None` returned with it),
    /// so that the value returns in registers and the common path tests one flag per level.
    fn next_one(&mut self, s: &[f64], t: u64, fault: &mut Option<Fault>) -> Option<V> {
        match self {
            Stream::Instant(i) => {
                let v = i.value(s);
                if v.is_none() {
                    *fault = Some(Fault::Overflow(i.overflowed::<V>(s)));
                }
                v
            }
            // A one-value stream's operands are one-value streams; a child that failed
            // returns `None`, so no window takes a value after a fault.
            Stream::Not(a) => a.next_one(s, t, fault).map(V::negate),
            Stream::Always { window, child, .. } => {
                child.next_one(s, t, fault).and_then(|v| window.push(v))
            }
            Stream::Eventually { window, child, .. } => {
                child.next_one(s, t, fault).and_then(|v| window.push(v))
            }
            Stream::Once { window, child, .. } => {
                child.next_one(s, t, fault).map(|v| window.push(v))
            }
            Stream::Historically { window, child, .. } => {
                child.next_one(s, t, fault).map(|v| window.push(v))
            }
            Stream::Since { since, lhs, rhs, lockstep: Some(_), .. } => {
                let p = lhs.next_one(s, t, fault);
                if fault.is_some() {
                    return None;
                }
                let q = rhs.next_one(s, t, fault);
                match (p, q) {
                    (Some(p), Some(q)) => Some(since.push(p, q)),
                    _ => None,
                }
            }
            Stream::Fold { and, children, lockstep: Some(_), .. } => {
                // In child order, as the queued fold does; the children decide together.
                let mut acc: Option<V> = None;
                let mut missing = false;
                for (c, _) in children.iter_mut() {
                    match c.next_one(s, t, fault) {
                        Some(v) => {
                            acc = Some(match acc {
                                None => v,
                                Some(a) if *and => vmin(a, v),
                                Some(a) => vmax(a, v),
                            })
                        }
                        None if fault.is_some() => return None,
                        None => missing = true,
                    }
                }
                if missing { None } else { acc }
            }
            _ => {
                let mut out = Vec::new();
                match self.step(Some(s), t, &mut out) {
                    Ok(()) => out.pop(),
                    Err(e) => {
                        *fault = Some(Fault::Other(Box::new(e)));
                        None
                    }
                }
            }
        }
    }
}

/// Why [`Stream::next_one`] failed: an overflow (the common error, small), or another.
#[derive(Debug)]
enum Fault {
    Overflow(Span),
    Other(Box<Error>),
}

impl Fault {
    #[cold]
    fn into_error(self, t: u64) -> Error {
        match self {
            Fault::Overflow(span) => Error::Overflow { span, t },
            Fault::Other(e) => *e,
        }
    }
}

/// Feeds a past window: each new output of the child gives one output.
fn look_back<V: Value, D: Direction>(
    window: &mut PastWindow<V, D>,
    child: &mut Stream<V>,
    scratch: &mut Vec<V>,
    sample: Option<&[f64]>,
    t: u64,
    out: &mut Vec<V>,
) -> Result<()> {
    scratch.clear();
    child.step(sample, t, scratch)?;
    out.extend(scratch.iter().map(|&v| window.push(v)));
    Ok(())
}

/// Feeds a window node: the child's new outputs go through the window.
fn slide<V: Value, D: Direction>(
    window: &mut SlidingWindow<V, D>,
    child: &mut Stream<V>,
    scratch: &mut Vec<V>,
    fast: bool,
    sample: Option<&[f64]>,
    t: u64,
    out: &mut Vec<V>,
) -> Result<()> {
    match sample {
        // The common case, a window over predicates or over such windows: no buffer between
        // the two.
        Some(s) if fast => {
            if let Some(v) = child.step_one(s, t)? {
                out.extend(window.push(v));
            }
        }
        _ => {
            scratch.clear();
            child.step(sample, t, scratch)?;
            out.extend(scratch.iter().filter_map(|&v| window.push(v)));
        }
    }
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
    /// Robustness and satisfaction in one tree ([`Dual`]: the satisfaction breaks the
    /// robustness's ties), so each sample walks the formula once.
    tree: Stream<Dual>,
    scratch: Vec<Dual>,
    next_verdict: u64,
    samples: u64,
    finished: bool,
    verdicts: Vec<Verdict>,
    /// The tree is [`Stream::single`]: a sample goes through without buffers.
    single: bool,
}

impl OnlineMonitor {
    /// A monitor for `formula` over samples whose values come in the order of `names`.
    pub fn new<S: AsRef<str>>(formula: &Formula, names: &[S]) -> Result<Self> {
        if let Some(e) = super::unbounded_error(
            formula,
            "an online verdict must come a bounded number of samples later, and this one would \
             wait for the end of the trace; give the operator an interval or evaluate offline",
        ) {
            return Err(e);
        }
        let node = Binder::new(names)?.bind(formula)?;
        Ok(OnlineMonitor {
            names: names.iter().map(|n| n.as_ref().to_owned()).collect(),
            single: Stream::<Dual>::new(&node).single(),
            tree: Stream::new(&node),
            scratch: Vec::new(),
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
        if let (Some(s), true) = (sample, self.single) {
            if let Some(v) = self.tree.step_one(s, t)? {
                let v = self.verdict(v);
                self.verdicts.push(v);
            }
            return Ok(());
        }
        self.scratch.clear();
        self.tree.step(sample, t, &mut self.scratch)?;
        for k in 0..self.scratch.len() {
            let v = self.verdict(self.scratch[k]);
            self.verdicts.push(v);
        }
        Ok(())
    }

    /// The verdict for the next time from its value.
    #[inline]
    fn verdict(&mut self, v: Dual) -> Verdict {
        let t = self.next_verdict;
        self.next_verdict += 1;
        Verdict { t, robustness: v.rho, satisfied: v.sat }
    }
}
