//! The work buffers a [`Monitor`](super::Monitor) keeps between evaluations, one pool per value
//! type ([`Value::pool`](super::value::Value::pool) picks its own).

/// Work buffers kept between evaluations: a first touch of fresh memory costs more than the
/// passes that use it (page faults), so a [`Monitor`](super::Monitor) keeps its buffers.
#[derive(Debug, Default)]
pub(crate) struct Pools {
    pub(crate) f64s: Vec<Vec<f64>>,
    pub(crate) bools: Vec<Vec<bool>>,
    pub(crate) duals: Vec<Vec<super::value::Dual>>,
}

impl Pools {
    /// Adds the buffers of `other`, keeping at most a few of each kind.
    pub(crate) fn merge(&mut self, other: Pools) {
        const KEEP: usize = 8;
        self.f64s.extend(other.f64s);
        self.f64s.truncate(KEEP);
        self.bools.extend(other.bools);
        self.bools.truncate(KEEP);
        self.duals.extend(other.duals);
        self.duals.truncate(KEEP);
    }
}
