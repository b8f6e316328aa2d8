//! Sliding-window extrema with a monotone deque: O(1) amortised per sample, any window.

use std::collections::VecDeque;
use std::marker::PhantomData;

use super::value::{Direction, Value};

/// The extremum of a sliding range of a stream, as a deque of (index, value) whose values are
/// strictly monotone from front to back: a sample that a later, at least as good sample
/// dominates can never be the answer again and is dropped when the later one arrives.
#[derive(Debug)]
pub(crate) struct MonoDeque<V, D> {
    items: VecDeque<(u64, V)>,
    _dir: PhantomData<D>,
}

impl<V: Value, D: Direction> MonoDeque<V, D> {
    pub(crate) fn new() -> Self {
        MonoDeque { items: VecDeque::new(), _dir: PhantomData }
    }

    /// Adds sample `index` (indices must increase).
    #[inline]
    pub(crate) fn push(&mut self, index: u64, value: V) {
        while let Some(&(_, back)) = self.items.back() {
            if D::dominated(back, value) {
                self.items.pop_back();
            } else {
                break;
            }
        }
        self.items.push_back((index, value));
    }

    /// Forgets every sample with an index below `index`.
    #[inline]
    pub(crate) fn evict_below(&mut self, index: u64) {
        while let Some(&(i, _)) = self.items.front() {
            if i < index {
                self.items.pop_front();
            } else {
                break;
            }
        }
    }

    /// The extremum of the samples still held, if any.
    #[inline]
    pub(crate) fn front(&self) -> Option<V> {
        self.items.front().map(|&(_, v)| v)
    }
}

/// `F[lo,hi]` (with `Max`) or `G[lo,hi]` (with `Min`) as a stream transformer: the output for
/// time `t` is emitted as soon as the input for `t + hi` has arrived; [`finish`](Self::finish)
/// emits the rest with windows cut at the last input (truncated semantics).
#[derive(Debug)]
pub(crate) struct SlidingWindow<V, D> {
    lo: u64,
    hi: u64,
    deque: MonoDeque<V, D>,
    received: u64,
    emitted: u64,
}

impl<V: Value, D: Direction> SlidingWindow<V, D> {
    pub(crate) fn new(lo: u64, hi: u64) -> Self {
        SlidingWindow { lo, hi, deque: MonoDeque::new(), received: 0, emitted: 0 }
    }

    /// Takes the next input sample; appends the output it completes, if any, to `out`.
    #[inline]
    pub(crate) fn push(&mut self, value: V, out: &mut Vec<V>) {
        let j = self.received;
        self.received += 1;
        self.deque.push(j, value);
        if j >= self.hi {
            self.emit(out);
        }
    }

    #[inline]
    fn emit(&mut self, out: &mut Vec<V>) {
        self.deque.evict_below(self.emitted + self.lo);
        out.push(self.deque.front().unwrap_or_else(D::empty));
        self.emitted += 1;
    }

    /// The input has ended: emits every remaining output over its truncated window.
    pub(crate) fn finish(&mut self, out: &mut Vec<V>) {
        while self.emitted < self.received {
            self.emit(out);
        }
    }
}

/// The window transform over a whole signal (truncated semantics).
pub(crate) fn window<V: Value, D: Direction>(input: &[V], lo: u64, hi: u64) -> Vec<V> {
    let mut out = Vec::with_capacity(input.len());
    let mut w = SlidingWindow::<V, D>::new(lo, hi);
    for &v in input {
        w.push(v, &mut out);
    }
    w.finish(&mut out);
    out
}
