//! Plans: the pending events of each task, and the search for the best sequence.

use crate::geometry::Vec2;
use crate::plan::{Engagement, Event, Lookahead, World, chain};
use crate::task::{Task, TaskKind};

/// How far a task has come in the current episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// A reach, until or keep-inside task: whether its visit happened.
    Visit {
        /// Done.
        done: bool,
    },
    /// A periodic task: the last counted visit, if any.
    Periodic {
        /// Time of the last counted visit.
        last: Option<i64>,
    },
    /// An invariant out of a region (never has events; staying in one is a held visit).
    Invariant,
}

impl Progress {
    /// The state of `task` at the start of an episode.
    pub fn start(task: &Task) -> Progress {
        match task.kind {
            TaskKind::Reach { .. }
            | TaskKind::Until { .. }
            | TaskKind::Invariant { inside: true, .. } => Progress::Visit { done: false },
            TaskKind::Periodic { .. } => Progress::Periodic { last: None },
            TaskKind::Invariant { inside: false, .. } => Progress::Invariant,
        }
    }
}

/// How many visits a periodic task `G[.., to] F[0,period]` still needs when its last counted
/// visit (or its start) is `f`: the visits due by `f + period`, `f + 2 period`, ... until one at
/// or after `to`.
pub fn visits_needed(f: i64, to: i64, period: i64) -> i64 {
    ((to - f) + period - 1).div_euclid(period).max(1)
}

/// The pending events of `task` (index `index`) given its progress, in the order they must
/// happen.
///
/// A periodic task `G[a,b] F[0,d] R` with `f = max(a, last counted visit)` plans its visits as
/// late as possible: visit `k` due by `f + k d`, until a visit at or after `b` ends the task.
/// (The next visit is due `d` steps after the last one, one step earlier than the semantics
/// require, which keeps the arithmetic of the design.) A visit counts only from `a` on, and
/// after the previous one.
pub fn task_events(task: &Task, index: usize, progress: Progress) -> Vec<Event> {
    let event = |regions: &Vec<usize>, release, deadline, hold, depart, periodic| Event {
        task: index,
        regions: regions.iter().copied().collect(),
        choice: 0,
        release,
        deadline,
        hold,
        depart_at_deadline: depart,
        periodic,
    };
    match (&task.kind, progress) {
        (_, Progress::Visit { done: true }) | (TaskKind::Invariant { inside: false, .. }, _) => {
            Vec::new()
        }
        // G[a,b] R is F[a,a] G[0,b-a] R: be inside at a, then hold until b.
        (TaskKind::Invariant { region, inside: true, from, to }, _) => {
            vec![event(&vec![*region], *from, *from, to - from, false, false)]
        }
        (TaskKind::Reach { regions, release, deadline, hold }, _) => {
            vec![event(regions, *release, *deadline, *hold, false, false)]
        }
        (TaskKind::Until { regions, release, deadline, .. }, _) => {
            vec![event(regions, *release, *deadline, 0, false, false)]
        }
        (TaskKind::Periodic { regions, from, to, period }, Progress::Periodic { last }) => {
            let counted = last.filter(|&v| v >= *from);
            let f = counted.unwrap_or(*from);
            if counted.is_some_and(|v| v >= *to) {
                return Vec::new();
            }
            let n = visits_needed(f, *to, *period);
            let mut release = if counted.is_some() { f + 1 } else { f };
            (1..=n)
                .map(|k| {
                    let deadline = f + k * period;
                    let r = if k == n { release.max(*to) } else { release };
                    release = deadline + 1;
                    event(regions, r, deadline, 0, k < n, true)
                })
                .collect()
        }
        (TaskKind::Periodic { .. }, _) => Vec::new(),
    }
}

/// A plan found by [`search`].
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The sequence.
    pub events: Vec<Event>,
    /// Its barrier at the state searched from.
    pub barrier: f64,
    /// How many periodic visits it plans.
    pub visits: usize,
}

impl Candidate {
    /// The ranking of plans: feasible ones first, then fewest periodic visits, then the largest
    /// barrier. `true` if `self` is better than `other`.
    pub fn better_than(&self, other: &Candidate) -> bool {
        let key = |c: &Candidate| (c.barrier >= 0.0, std::cmp::Reverse(c.visits));
        match key(self).cmp(&key(other)) {
            std::cmp::Ordering::Equal => self.barrier > other.barrier,
            o => o == std::cmp::Ordering::Greater,
        }
    }
}

/// A region an until keeps until its visit. While that visit is not made, every visit before
/// it (and the visit itself) must be to a region surely inside the kept one
/// ([`inside_keep`](crate::guarantee::inside_keep)): reaching it never asks the agent to leave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepWindow {
    /// The until task.
    pub task: usize,
    /// The region it keeps.
    pub region: usize,
    /// That region's clearance `d_max + v_max + margin`.
    pub rho: f64,
    /// The until's deadline: the keep lasts until the visit, at the latest then.
    pub until: i64,
}

/// How many prefixes the search may evaluate before it settles for the best found.
pub const MAX_NODES: usize = 200_000;

struct Dfs<'a> {
    groups: &'a [Vec<Event>],
    keeps: &'a [KeepWindow],
    /// The first leg's distance to each region from `x`, once computed (a route around the
    /// regions to avoid is worth computing once per search, not once per prefix).
    first_leg: Vec<Option<f64>>,
    world: &'a World<'a>,
    x: Vec2,
    t: i64,
    heads: Vec<usize>,
    current: Vec<Event>,
    best: Option<(f64, Vec<Event>)>,
    nodes: usize,
}

impl Dfs<'_> {
    /// The earliest deadline among events not yet placed.
    fn later_deadline(&self) -> Option<i64> {
        self.groups
            .iter()
            .zip(&self.heads)
            .flat_map(|(g, &h)| g[h..].iter().map(|e| e.deadline))
            .min()
    }

    /// Whether `e` may come next: inside every region an until still keeps at this point.
    fn allowed(&self, e: &Event) -> bool {
        self.keeps.iter().all(|w| {
            let open = e.task == w.task || !self.current.iter().any(|c| c.task == w.task);
            !open || crate::guarantee::inside_keep(self.world, e.region(), w, self.t)
        })
    }

    fn run(&mut self) {
        let total: usize = self.groups.iter().map(Vec::len).sum();
        if self.current.len() == total {
            let b = self.value(None);
            if self.best.as_ref().is_none_or(|(best, _)| b > *best) {
                self.best = Some((b, self.current.clone()));
            }
            return;
        }
        for g in 0..self.groups.len() {
            let h = self.heads[g];
            if h == self.groups[g].len() {
                continue;
            }
            let event = &self.groups[g][h];
            for choice in 0..event.regions.len() {
                if self.nodes >= MAX_NODES {
                    return;
                }
                self.nodes += 1;
                let mut e = event.clone();
                e.choice = choice;
                if !self.allowed(&e) {
                    continue;
                }
                self.current.push(e);
                self.heads[g] += 1;
                let later = self.later_deadline();
                let bound = self.value(later);
                // Adding events only lowers the barrier: prune what cannot beat the best.
                if self.best.as_ref().is_none_or(|(best, _)| bound > *best) {
                    self.run();
                }
                self.heads[g] -= 1;
                self.current.pop();
            }
        }
    }

    fn value(&mut self, later: Option<i64>) -> f64 {
        let look = Lookahead { inflate: false, later_deadline: later };
        let c = chain(&self.current, self.world, self.t, Engagement::Approach, look);
        let first = self.current[0].region();
        let d = match self.first_leg[first] {
            Some(d) => d,
            None => {
                let d = self.world.first_leg(first, self.x);
                self.first_leg[first] = Some(d);
                d
            }
        };
        c.barrier(d, self.world.closing)
    }
}

/// The best sequence of the events in `groups` (each group in its own order), by the largest
/// barrier at `(x, t)`: orders consistent with every group's order, one alternative per
/// event, visits inside the regions untils keep ([`KeepWindow`]), branch and bound on the
/// barrier of the prefix. `None` when there is nothing to plan. When no order keeps inside
/// those regions (a best-effort run), the best order ignoring them.
pub fn search(
    groups: &[Vec<Event>],
    world: &World<'_>,
    x: Vec2,
    t: i64,
    keeps: &[KeepWindow],
) -> Option<Candidate> {
    let groups: Vec<Vec<Event>> = groups.iter().filter(|g| !g.is_empty()).cloned().collect();
    if groups.is_empty() {
        return None;
    }
    let found = run_search(&groups, world, x, t, keeps);
    if found.is_none() && !keeps.is_empty() {
        return run_search(&groups, world, x, t, &[]);
    }
    found
}

fn run_search(
    groups: &[Vec<Event>],
    world: &World<'_>,
    x: Vec2,
    t: i64,
    keeps: &[KeepWindow],
) -> Option<Candidate> {
    let mut dfs = Dfs {
        groups,
        keeps,
        first_leg: vec![None; world.regions.len()],
        world,
        x,
        t,
        heads: vec![0; groups.len()],
        current: Vec::new(),
        best: None,
        nodes: 0,
    };
    dfs.run();
    dfs.best.map(|(barrier, events)| {
        let visits = events.iter().filter(|e| e.periodic).count();
        Candidate { events, barrier, visits }
    })
}
