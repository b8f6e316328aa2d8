//! Bounded until in O(1) amortised per sample.
//!
//! With the paper's semantics,
//! `rho(p U[a,b] q, t) = max_{t' in [t+a, t+b]} min(q(t'), min_{t'' in [t, t']} p(t''))`.
//! Splitting the inner minimum at `t + a` gives
//! `rho(p U[a,b] q, t) = min(rho(G[0,a] p, t), V(t + a))` with the zero-based until
//! `V(s) = max_{t' in [s, s+w]} min(q(t'), min p[s..=t'])`, `w = b - a`.
//!
//! `V` is computed forwards. For a start `s` whose window is still open at time `T`, let
//! `P_s = min p[s..=T]` and `A_s` the partial maximum. Once `P_s <= A_s`, no later `t'` can
//! raise `A_s` (every new term is at most `P_s`): `s` is *settled*. While `s` is unsettled
//! every term so far was limited by `q`, so `A_s = Q_s = max q[s..=T]`. Since `P_s` grows and
//! `Q_s` shrinks with `s`, the unsettled starts are a suffix of the open ones, so starts settle
//! in order, each once, and two monotone deques (min of `p`, max of `q` from the oldest
//! unsettled start to `T`) give `P` and `Q` in O(1).

use std::collections::VecDeque;

use super::value::{Max, Min, Value, vmax, vmin};
use super::window::{MonoDeque, SlidingWindow};

/// `V(s) = p U[0,w] q` as a stream transformer. Each output is emitted as soon as it is
/// settled, at the latest when the input for `s + w` arrives.
#[derive(Debug)]
pub(crate) struct UntilWindow<V> {
    w: u64,
    next: u64,
    front: u64,
    min_p: MonoDeque<V, Min>,
    max_q: MonoDeque<V, Max>,
}

impl<V: Value> UntilWindow<V> {
    pub(crate) fn new(w: u64) -> Self {
        UntilWindow { w, next: 0, front: 0, min_p: MonoDeque::new(), max_q: MonoDeque::new() }
    }

    /// Takes `p(T)` and `q(T)` for the next time `T`; emits the outputs they settle, in order.
    #[inline]
    pub(crate) fn push(&mut self, p: V, q: V, emit: &mut impl FnMut(V)) {
        let t = self.next;
        self.next += 1;
        self.min_p.push(t, p);
        while self.front <= t {
            self.min_p.evict_below(self.front);
            self.max_q.evict_below(self.front);
            let p_min = self.min_p.front().unwrap_or(V::TOP);
            let q_before = self.max_q.front().unwrap_or(V::BOTTOM);
            let best = vmax(q_before, vmin(q, p_min));
            if p_min > best {
                break;
            }
            emit(best);
            self.front += 1;
        }
        self.max_q.push(t, q);
        // The oldest open start reaches the end of its window: its value is Q.
        if self.front <= t && self.front + self.w == t {
            self.max_q.evict_below(self.front);
            emit(self.max_q.front().unwrap_or(V::BOTTOM));
            self.front += 1;
        }
    }

    /// The input has ended: emits the open starts over their truncated windows.
    pub(crate) fn finish(&mut self, emit: &mut impl FnMut(V)) {
        while self.front < self.next {
            self.max_q.evict_below(self.front);
            emit(self.max_q.front().unwrap_or(V::BOTTOM));
            self.front += 1;
        }
    }
}

/// `p U[a,b] q` as a stream transformer over aligned `(p, q)` pairs.
#[derive(Debug)]
pub(crate) struct Until<V> {
    a: u64,
    hold: SlidingWindow<V, Min>,
    reach: UntilWindow<V>,
    /// Outputs of `G[0,a] p` waiting for their `V(t + a)`.
    held: VecDeque<V>,
    /// Outputs of `V` waiting for their `G[0,a] p`; the first `a` are never needed.
    reached: VecDeque<V>,
    skipped: u64,
}

impl<V: Value> Until<V> {
    pub(crate) fn new(a: u64, b: u64) -> Self {
        Until {
            a,
            hold: SlidingWindow::new(0, a),
            reach: UntilWindow::new(b - a),
            held: VecDeque::new(),
            reached: VecDeque::new(),
            skipped: 0,
        }
    }

    fn take(reached: &mut VecDeque<V>, skipped: &mut u64, a: u64, v: V) {
        if *skipped < a {
            *skipped += 1;
        } else {
            reached.push_back(v);
        }
    }

    #[inline]
    pub(crate) fn push(&mut self, p: V, q: V, out: &mut Vec<V>) {
        self.held.extend(self.hold.push(p));
        let (reached, skipped, a) = (&mut self.reached, &mut self.skipped, self.a);
        self.reach.push(p, q, &mut |v| Self::take(reached, skipped, a, v));
        self.pair(out);
    }

    #[inline]
    fn pair(&mut self, out: &mut Vec<V>) {
        while let (Some(&h), Some(&r)) = (self.held.front(), self.reached.front()) {
            self.held.pop_front();
            self.reached.pop_front();
            out.push(vmin(h, r));
        }
    }

    /// The input has ended: times whose window starts past the end get `BOTTOM`.
    pub(crate) fn finish(&mut self, out: &mut Vec<V>) {
        while let Some(h) = self.hold.finish() {
            self.held.push_back(h);
        }
        let (reached, skipped, a) = (&mut self.reached, &mut self.skipped, self.a);
        self.reach.finish(&mut |v| Self::take(reached, skipped, a, v));
        self.pair(out);
        out.extend(self.held.drain(..).map(|h| vmin(h, V::BOTTOM)));
    }
}

/// `p S[a,b] q` online: the output for `t` is
/// `max over t' in [t - b, t - a] (t' >= 0) of min(q(t'), min p[t'..=t])`, emitted with the
/// input for `t`.
///
/// Bounded: a *candidate* `t'` enters when `t = t' + a`, valued `min(q(t'), min p[t'..=t])`
/// (`q` through a delay line of `a`, the minimum of `p` through a `historically[0,a]`
/// window); every later `p(t)` clamps every candidate, and a candidate older than `t - b` is
/// dropped. An older candidate whose value is at most a newer one's can never be the maximum
/// again (the clamps are common to both and it expires first), so the candidates kept have
/// increasing `t'` and strictly decreasing values: the clamp by `p(t)` cuts a prefix (the
/// values above `p(t)`), which collapses into its newest member valued `p(t)`, and the front is
/// the maximum. Each candidate enters and leaves once: O(1) amortised, memory bounded by
/// `b - a` candidates and the `a`-long delay line.
///
/// Unbounded (`b` = [`Interval::UNBOUNDED`](crate::ast::Interval::UNBOUNDED)): with
/// `S0(s) = min(p(s), max(q(s), S0(s - 1)))` the since of the whole past from `s`, the output
/// is `min(min p[t - a..=t], S0(t - a))`, so the state is `S0` and the delay lines.
#[derive(Debug)]
pub(crate) struct SinceWindow<V> {
    lo: u64,
    hi: u64,
    t: u64,
    /// `q` (and in the unbounded form `p`) delayed by `lo` samples.
    delay_q: VecDeque<V>,
    delay_p: VecDeque<V>,
    /// `historically[0, lo] p`.
    hold: super::window::PastWindow<V, Min>,
    /// Bounded: `(t', value)`, `t'` increasing, values strictly decreasing.
    candidates: VecDeque<(u64, V)>,
    /// Unbounded: `S0(t - lo - 1)`.
    whole: V,
}

impl<V: Value> SinceWindow<V> {
    pub(crate) fn new(lo: u64, hi: u64) -> Self {
        SinceWindow {
            lo,
            hi,
            t: 0,
            delay_q: VecDeque::new(),
            delay_p: VecDeque::new(),
            hold: super::window::PastWindow::new(0, lo),
            candidates: VecDeque::new(),
            whole: V::BOTTOM,
        }
    }

    fn unbounded(&self) -> bool {
        self.hi >= u64::from(crate::ast::Interval::UNBOUNDED)
    }

    /// Takes `p(t)` and `q(t)` for the next `t`; returns the output for `t`.
    #[inline]
    pub(crate) fn push(&mut self, p: V, q: V) -> V {
        let t = self.t;
        self.t += 1;
        let held = self.hold.push(p);
        self.delay_q.push_back(q);
        if self.unbounded() {
            self.delay_p.push_back(p);
            if (self.delay_q.len() as u64) <= self.lo {
                return V::BOTTOM;
            }
            let (Some(dp), Some(dq)) = (self.delay_p.pop_front(), self.delay_q.pop_front()) else {
                return V::BOTTOM;
            };
            self.whole = vmin(dp, vmax(dq, self.whole));
            return vmin(held, self.whole);
        }
        // Clamp by p(t): the prefix above it collapses into its newest member.
        let mut newest = None;
        while let Some(&(at, v)) = self.candidates.front() {
            if v > p {
                newest = Some(at);
                self.candidates.pop_front();
            } else {
                break;
            }
        }
        if let Some(at) = newest {
            if self.candidates.front().is_none_or(|&(_, v)| v < p) {
                self.candidates.push_front((at, p));
            }
        }
        // The candidate t' = t - lo, with p up to t already in its value.
        if (self.delay_q.len() as u64) > self.lo {
            if let Some(dq) = self.delay_q.pop_front() {
                let value = vmin(dq, held);
                while self.candidates.back().is_some_and(|&(_, v)| v <= value) {
                    self.candidates.pop_back();
                }
                self.candidates.push_back((t - self.lo, value));
            }
        }
        if t >= self.hi {
            let oldest = t - self.hi;
            while self.candidates.front().is_some_and(|&(at, _)| at < oldest) {
                self.candidates.pop_front();
            }
        }
        self.candidates.front().map_or(V::BOTTOM, |&(_, v)| v)
    }
}
