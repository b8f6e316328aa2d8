//! Sliding-window extrema with a monotone deque: O(1) amortised per sample, any window.

use std::marker::PhantomData;

use super::value::{Direction, Value};

/// The extremum of a sliding range of a stream, as a deque of (index, value) whose values are
/// strictly monotone from front to back: a sample that a later, at least as good sample
/// dominates can never be the answer again and is dropped when the later one arrives.
///
/// The deque lives in a power-of-two ring indexed by wrapping counters: this is the innermost
/// loop of every monitor, and the ring keeps it to a mask and a compare per operation.
#[derive(Debug)]
pub(crate) struct MonoDeque<V, D> {
    indices: Vec<u64>,
    values: Vec<V>,
    /// Position of the front (wrapping counter; slot is `head & mask`).
    head: usize,
    /// One past the back.
    tail: usize,
    _dir: PhantomData<D>,
}

impl<V: Value, D: Direction> MonoDeque<V, D> {
    pub(crate) fn new() -> Self {
        MonoDeque {
            indices: vec![0; 16],
            values: vec![V::BOTTOM; 16],
            head: 0,
            tail: 0,
            _dir: PhantomData,
        }
    }

    #[inline]
    fn mask(&self) -> usize {
        self.values.len() - 1
    }

    /// Doubles the ring, keeping the items in order.
    #[cold]
    fn grow(&mut self) {
        let (cap, mask) = (self.values.len(), self.mask());
        let mut indices = vec![0; 2 * cap];
        let mut values = vec![V::BOTTOM; 2 * cap];
        for (k, pos) in (self.head..self.tail).enumerate() {
            indices[k] = self.indices[pos & mask];
            values[k] = self.values[pos & mask];
        }
        self.tail -= self.head;
        self.head = 0;
        self.indices = indices;
        self.values = values;
    }

    /// Adds sample `index` (indices must increase).
    #[inline]
    pub(crate) fn push(&mut self, index: u64, value: V) {
        let mask = self.mask();
        while self.tail != self.head && D::dominated(self.values[(self.tail - 1) & mask], value) {
            self.tail -= 1;
        }
        if self.tail - self.head == self.values.len() {
            self.grow();
        }
        let slot = self.tail & self.mask();
        self.indices[slot] = index;
        self.values[slot] = value;
        self.tail += 1;
    }

    /// Forgets every sample with an index below `index`.
    #[inline]
    pub(crate) fn evict_below(&mut self, index: u64) {
        let mask = self.mask();
        while self.tail != self.head && self.indices[self.head & mask] < index {
            self.head += 1;
        }
    }

    /// Forgets everything but the extremum (nothing will ever be evicted).
    #[inline]
    pub(crate) fn keep_front(&mut self) {
        if self.tail != self.head {
            self.tail = self.head + 1;
        }
    }

    /// The extremum of the samples still held, if any.
    #[inline]
    pub(crate) fn front(&self) -> Option<V> {
        (self.tail != self.head).then(|| self.values[self.head & self.mask()])
    }
}

/// `once[lo,hi]` (with `Max`) or `historically[lo,hi]` (with `Min`) as a stream transformer:
/// the output for `t` is the extremum of the inputs `t - hi ..= t - lo` (those that exist),
/// emitted as soon as the input for `t` arrives. Inputs wait `lo` samples in a delay line
/// before they enter the monotone deque; memory is bounded by `hi`.
#[derive(Debug)]
pub(crate) struct PastWindow<V, D> {
    lo: u64,
    hi: u64,
    delay: std::collections::VecDeque<V>,
    deque: MonoDeque<V, D>,
    received: u64,
}

impl<V: Value, D: Direction> PastWindow<V, D> {
    pub(crate) fn new(lo: u64, hi: u64) -> Self {
        PastWindow {
            lo,
            hi,
            delay: std::collections::VecDeque::new(),
            deque: MonoDeque::new(),
            received: 0,
        }
    }

    /// Takes the input for the next sample `t` and returns the output for `t`.
    #[inline]
    pub(crate) fn push(&mut self, value: V) -> V {
        let t = self.received;
        self.received += 1;
        self.delay.push_back(value);
        if self.delay.len() as u64 > self.lo {
            if let Some(v) = self.delay.pop_front() {
                self.deque.push(t - self.lo, v);
            }
        }
        if self.hi >= u64::from(crate::ast::Interval::UNBOUNDED) {
            // The whole past: only the running extremum can ever be the answer.
            self.deque.keep_front();
        } else if t >= self.hi {
            self.deque.evict_below(t - self.hi);
        }
        self.deque.front().unwrap_or_else(D::empty)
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

    /// The upper bound: an output comes `hi` inputs after its own.
    pub(crate) fn hi(&self) -> u64 {
        self.hi
    }

    /// Takes the next input sample; returns the output it completes, if any.
    #[inline]
    pub(crate) fn push(&mut self, value: V) -> Option<V> {
        let j = self.received;
        self.received += 1;
        self.deque.push(j, value);
        (j >= self.hi).then(|| self.emit())
    }

    #[inline]
    fn emit(&mut self) -> V {
        self.deque.evict_below(self.emitted + self.lo);
        self.emitted += 1;
        self.deque.front().unwrap_or_else(D::empty)
    }

    /// The input has ended: the next remaining output over its truncated window, if any.
    pub(crate) fn finish(&mut self) -> Option<V> {
        (self.emitted < self.received).then(|| self.emit())
    }
}
