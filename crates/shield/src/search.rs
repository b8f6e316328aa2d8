//! Plans: the pending events of each task, and the search for the best sequence.

use smallvec::SmallVec;

use crate::geometry::Vec2;
use crate::plan::{Chain, Engagement, Event, Lookahead, Run, World, chain};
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
    /// The sequence `events` with its barrier.
    fn new(events: Vec<Event>, barrier: f64) -> Candidate {
        let visits = events.iter().filter(|e| e.periodic).count();
        Candidate { events, barrier, visits }
    }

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
    /// How far outside its envelope a region's centre may be given (the margin).
    pub tol: f64,
}

/// How many prefixes the search may evaluate before it settles for the best found.
pub const MAX_NODES: usize = 200_000;

/// The longest plan the search orders and chooses exhaustively (within `MAX_NODES`). Of a
/// longer one it takes the events due first, at most `FULL` of them and no more than
/// [`CHOICES`] combinations of alternatives; the later ones follow in the order of their
/// deadlines, each at the alternative nearest the one before (`search_from`).
pub const FULL: usize = 8;

/// The most combinations of alternatives a long plan's searched events may hold.
pub const CHOICES: usize = 16;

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
    /// For a long plan, the earliest deadline of each group from each of its events on
    /// (`i64::MAX` past the last); empty for a short one, whose unplaced events are few enough
    /// to look at.
    due: Vec<Vec<i64>>,
    current: Vec<Event>,
    /// The chain's recursion after each event of `current`: a prefix one event longer costs
    /// one step of it.
    runs: SmallVec<[Run; 8]>,
    /// The earliest deadline of the events that follow the ones searched (a long plan's).
    after: Option<i64>,
    best: Option<(f64, Vec<Event>)>,
    nodes: usize,
}

impl<'a> Dfs<'a> {
    /// A walk of the orders of `groups` (none empty) at `(x, t)` under `keeps`.
    fn new(
        groups: &'a [Vec<Event>],
        world: &'a World<'a>,
        (x, t): (Vec2, i64),
        keeps: &'a [KeepWindow],
    ) -> Dfs<'a> {
        Dfs {
            groups,
            keeps,
            first_leg: vec![None; world.regions.len()],
            world,
            x,
            t,
            heads: vec![0; groups.len()],
            due: if groups.iter().map(Vec::len).sum::<usize>() > FULL {
                groups
                    .iter()
                    .map(|g| {
                        let mut due = vec![i64::MAX; g.len() + 1];
                        for h in (0..g.len()).rev() {
                            due[h] = due[h + 1].min(g[h].deadline);
                        }
                        due
                    })
                    .collect()
            } else {
                Vec::new()
            },
            current: Vec::new(),
            runs: SmallVec::new(),
            after: None,
            best: None,
            nodes: 0,
        }
    }

    /// The earliest deadline among events not yet placed.
    fn later_deadline(&self) -> Option<i64> {
        let m = if self.due.is_empty() {
            let unplaced = self.groups.iter().zip(&self.heads).flat_map(|(g, &h)| &g[h..]);
            unplaced.map(|e| e.deadline).min().unwrap_or(i64::MAX)
        } else {
            self.due.iter().zip(&self.heads).map(|(d, &h)| d[h]).min().unwrap_or(i64::MAX)
        };
        let m = m.min(self.after.unwrap_or(i64::MAX));
        (m < i64::MAX).then_some(m)
    }

    /// Places `e`, from group `g`, after the current prefix, and extends the chain's
    /// recursion by it (its drift bound the earliest deadline of it and of every event still
    /// to place: what [`chain`] computes for the prefix with that as its later deadline).
    fn place(&mut self, e: Event, g: usize) {
        self.heads[g] += 1;
        let tf = self.t as f64;
        let later = self.later_deadline().map_or(f64::INFINITY, |d| d as f64 - tf);
        let m = later.min(e.deadline as f64 - tf);
        let tau = if m > 0.0 { m } else { 0.0 };
        let run = match self.runs.last() {
            None => Run::begin(&e, tau, self.world, tf, Engagement::Approach),
            Some(r) => {
                let mut r = r.clone();
                r.step(&e, self.current.len(), tau, self.world, false);
                r
            }
        };
        self.runs.push(run);
        self.current.push(e);
    }

    /// Whether `e` may come next: inside every region an until still keeps at this point.
    fn allowed(&self, e: &Event) -> bool {
        self.keeps.iter().all(|w| {
            let open = e.task == w.task || !self.current.iter().any(|c| c.task == w.task);
            !open || crate::guarantee::inside_keep(self.world, e.region(), w, self.t)
        })
    }

    /// Visits the complete sequences of the groups, in order, from the empty prefix (and leaves
    /// the prefix empty again). Searching (`out` `None`), it keeps the best in `best`, prunes
    /// what cannot beat it, and settles after `MAX_NODES` prefixes. Collecting, it pushes every
    /// sequence with its chain into `out`, and gives up (`false`, `out` incomplete) past
    /// [`MAX_SEQUENCES`] sequences or `MAX_NODES / 16` prefixes, few enough that the search,
    /// which visits no more, stays within its own limit.
    ///
    /// The walk keeps its own stack (a cursor per depth: the next group and alternative to
    /// try there) rather than recursing, so that a plan of a million events needs no deeper
    /// call stack than one of two.
    fn walk(&mut self, mut out: Option<&mut Vec<Sequence>>) -> bool {
        let total: usize = self.groups.iter().map(Vec::len).sum();
        let limit = if out.is_some() { MAX_NODES / 16 } else { MAX_NODES };
        // cursor[d]: where the search of event d of the sequence resumes; placed[d]: the group
        // event d came from.
        let mut cursor: Vec<(usize, usize)> = vec![(0, 0)];
        let mut placed: Vec<usize> = Vec::new();
        let result = 'walk: loop {
            if self.current.len() == total {
                match out.as_deref_mut() {
                    None => {
                        let b = self.value();
                        if self.best.as_ref().is_none_or(|(best, _)| b > *best) {
                            self.best = Some((b, self.current.clone()));
                        }
                    }
                    Some(out) => {
                        if out.len() == MAX_SEQUENCES {
                            break 'walk false;
                        }
                        let chain = self.chain();
                        let first = self.current[0].region();
                        out.push(Sequence { chain, first, events: self.current.clone() });
                    }
                }
                cursor.pop();
                self.retreat(&mut placed);
                continue;
            }
            let Some(&(mut g, mut choice)) = cursor.last() else { break true };
            let mut descend = false;
            while g < self.groups.len() {
                let h = self.heads[g];
                if h == self.groups[g].len() || choice == self.groups[g][h].regions.len() {
                    (g, choice) = (g + 1, 0);
                    continue;
                }
                if self.nodes >= limit {
                    break 'walk out.is_none();
                }
                self.nodes += 1;
                let mut e = self.groups[g][h].clone();
                e.choice = choice;
                choice += 1;
                if !self.allowed(&e) {
                    continue;
                }
                self.place(e, g);
                placed.push(g);
                descend = match out {
                    Some(_) => true,
                    None => {
                        let bound = self.value();
                        // Adding events only lowers the barrier: prune what cannot beat the
                        // best.
                        self.best.as_ref().is_none_or(|(best, _)| bound > *best)
                    }
                };
                if descend {
                    break;
                }
                self.retreat(&mut placed);
            }
            if let Some(c) = cursor.last_mut() {
                *c = (g, choice);
            }
            if descend {
                cursor.push((0, 0));
            } else {
                // Every way on from this prefix is tried: back to the one before it.
                cursor.pop();
                if cursor.is_empty() {
                    break true;
                }
                self.retreat(&mut placed);
            }
        };
        self.current.clear();
        self.runs.clear();
        self.heads.fill(0);
        result
    }

    /// Takes the last event off the prefix (it came from the last group of `placed`).
    fn retreat(&mut self, placed: &mut Vec<usize>) {
        if let Some(g) = placed.pop() {
            self.heads[g] -= 1;
            self.current.pop();
            self.runs.pop();
        }
    }

    /// The chain of the current prefix, approaching, with the events still to place after it.
    fn chain(&self) -> Chain {
        self.runs.last().map_or_else(
            || chain(&[], self.world, self.t, Engagement::Approach, Lookahead::default()),
            |r| r.finish(None, Engagement::Approach),
        )
    }

    fn value(&mut self) -> f64 {
        let c = self.chain();
        let d = first_leg(&mut self.first_leg, self.world, self.current[0].region(), self.x);
        c.barrier(d, self.world.closing)
    }
}

/// The first leg's distance from `x` to region `r`, computed once per region into `legs` (a
/// route around the regions to avoid is worth computing once, not once per sequence).
fn first_leg(legs: &mut [Option<f64>], world: &World<'_>, r: usize, x: Vec2) -> f64 {
    *legs[r].get_or_insert_with(|| world.first_leg(r, x))
}

/// `groups` without the empty ones.
fn pending(groups: &[Vec<Event>]) -> Vec<Vec<Event>> {
    groups.iter().filter(|g| !g.is_empty()).cloned().collect()
}

/// The most sequences [`Sequences`] keeps.
pub const MAX_SEQUENCES: usize = 256;

/// A complete sequence with its chain.
#[derive(Debug, Clone, PartialEq)]
struct Sequence {
    chain: Chain,
    /// The first event's region.
    first: usize,
    events: Vec<Event>,
}

/// Every sequence [`search`] chooses among at a time `t`, in its order, with its chain. The
/// agent's position enters a sequence's barrier only through the first leg's distance, so [`best`](Self::best) chooses for any position what `search`
/// would, without searching again: `search` keeps the first sequence of the largest barrier,
/// and what it prunes has a bound, hence a barrier, no larger than the best it has (adding
/// events to a prefix only lowers its chain's two numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct Sequences {
    sequences: Vec<Sequence>,
}

impl Sequences {
    /// The sequences of `groups` at `t` (as [`search`] takes them), or `None` when there are
    /// more than [`MAX_SEQUENCES`] or listing them takes more than `MAX_NODES / 16` prefixes.
    pub fn new(
        groups: &[Vec<Event>],
        world: &World<'_>,
        t: i64,
        keeps: &[KeepWindow],
    ) -> Option<Sequences> {
        let groups = pending(groups);
        let mut sequences = Vec::new();
        if groups.is_empty() {
            return Some(Sequences { sequences });
        }
        // The search orders only the first events of a long plan (`search_from`): a listing
        // of all would choose otherwise.
        if groups.iter().map(Vec::len).sum::<usize>() > FULL {
            return None;
        }
        // The agent's position plays no part in listing them.
        let mut dfs = Dfs::new(&groups, world, (Vec2::zeros(), t), keeps);
        if !dfs.walk(Some(&mut sequences)) {
            return None;
        }
        if sequences.is_empty() && !keeps.is_empty() {
            // As `search`: no order keeps inside the kept regions, so the best ignoring them.
            dfs.keeps = &[];
            dfs.nodes = 0;
            if !dfs.walk(Some(&mut sequences)) {
                return None;
            }
        }
        Some(Sequences { sequences })
    }

    /// What [`search`] finds for the agent at `x`, in `world` (the one these were made in).
    pub fn best(&self, world: &World<'_>, x: Vec2) -> Option<Candidate> {
        let mut legs: Vec<Option<f64>> = vec![None; world.regions.len()];
        let mut best: Option<(f64, &Sequence)> = None;
        for s in &self.sequences {
            let b = s.chain.barrier(first_leg(&mut legs, world, s.first, x), world.closing);
            if best.is_none_or(|(old, _)| b > old) {
                best = Some((b, s));
            }
        }
        best.map(|(barrier, s)| Candidate::new(s.events.clone(), barrier))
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
    search_from(groups, world, x, t, keeps, None)
}

/// [`search`], starting from `incumbent`, a sequence of the same events (the plan before a
/// visit, without its first event): what it returns is never below it, however the search
/// ends (cut off at `MAX_NODES`, or ordering only the first [`FULL`] events of a long plan).
///
/// A plan of more than `FULL` events is searched over the `FULL` due first (in deadline order
/// across the tasks, each task's own order kept); the others follow in the order of their
/// deadlines, each at the alternative whose worst-case distance from the one before is least,
/// and the whole is valued once. Such a plan is searched again at its next visit, long before
/// those events, so a re-plan costs the same for a plan of twenty events as for a thousand.
pub fn search_from(
    groups: &[Vec<Event>],
    world: &World<'_>,
    x: Vec2,
    t: i64,
    keeps: &[KeepWindow],
    incumbent: Option<&[Event]>,
) -> Option<Candidate> {
    let groups = pending(groups);
    if groups.is_empty() {
        return None;
    }
    let total: usize = groups.iter().map(Vec::len).sum();
    let (head, rest) = if total <= FULL { (groups, Vec::new()) } else { split(&groups) };
    let after = rest.iter().map(|e| e.deadline).min();
    let mut found = run_search(&head, world, (x, t), keeps, after);
    if found.is_none() && !keeps.is_empty() {
        found = run_search(&head, world, (x, t), &[], after);
    }
    if !rest.is_empty()
        && let Some((_, events)) = found.take()
    {
        let events = follow(events, rest, world);
        found = Some((value(&events, world, (x, t)), events));
    }
    if let Some(events) = incumbent.filter(|e| !e.is_empty()) {
        let b = value(events, world, (x, t));
        if found.as_ref().is_none_or(|(best, _)| b > *best) {
            found = Some((b, events.to_vec()));
        }
    }
    found.map(|(barrier, events)| Candidate::new(events, barrier))
}

/// The barrier of `events` at `(x, t)`, approaching.
fn value(events: &[Event], world: &World<'_>, (x, t): (Vec2, i64)) -> f64 {
    let c = chain(events, world, t, Engagement::Approach, Lookahead::default());
    c.barrier(world.first_leg(events[0].region(), x), world.closing)
}

/// The first events of `groups` by deadline (each group's prefix: [`FULL`] and [`CHOICES`]
/// bound them), and the others
/// in deadline order (ties in group order): each group's own order is kept, since a task's
/// events come due one after another.
fn split(groups: &[Vec<Event>]) -> (Vec<Vec<Event>>, Vec<Event>) {
    let mut taken = vec![0; groups.len()];
    let mut combinations = 1;
    for _ in 0..FULL {
        let next = (0..groups.len())
            .filter(|&g| taken[g] < groups[g].len())
            .min_by_key(|&g| (groups[g][taken[g]].deadline, g));
        let Some(g) = next else { break };
        let alternatives = groups[g][taken[g]].regions.len();
        if taken.iter().sum::<usize>() > 0 && combinations * alternatives > CHOICES {
            break;
        }
        combinations *= alternatives;
        taken[g] += 1;
    }
    let head = groups.iter().zip(&taken).map(|(g, &k)| g[..k].to_vec()).collect();
    let mut rest: Vec<(i64, usize, usize, Event)> = groups
        .iter()
        .zip(&taken)
        .enumerate()
        .flat_map(|(gi, (g, &k))| {
            g[k..].iter().enumerate().map(move |(i, e)| (e.deadline, gi, i, e.clone()))
        })
        .collect();
    rest.sort_by_key(|(d, gi, i, _)| (*d, *gi, *i));
    (head, rest.into_iter().map(|(_, _, _, e)| e).collect())
}

/// `events` followed by `rest`, each of those at the alternative whose worst-case distance
/// from the region before it is least.
fn follow(mut events: Vec<Event>, rest: Vec<Event>, world: &World<'_>) -> Vec<Event> {
    for mut e in rest {
        if let Some(prev) = events.last().map(Event::region) {
            let far = |k: usize| {
                let r = e.regions[k];
                world.gap(prev, r) + world.regions[r].v_max * (e.deadline as f64)
            };
            e.choice = (0..e.regions.len()).min_by(|&a, &b| far(a).total_cmp(&far(b))).unwrap_or(0);
        }
        events.push(e);
    }
    events
}

fn run_search(
    groups: &[Vec<Event>],
    world: &World<'_>,
    (x, t): (Vec2, i64),
    keeps: &[KeepWindow],
    after: Option<i64>,
) -> Option<(f64, Vec<Event>)> {
    let mut dfs = Dfs::new(groups, world, (x, t), keeps);
    dfs.after = after;
    dfs.walk(None);
    dfs.best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Shape;
    use crate::task::{Region, compile};

    /// A small xorshift: uniform in [0, 1).
    fn draw(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The kept sequences choose what the search chooses, for starts anywhere, with untils
    /// that keep regions among them; too many are not kept.
    #[test]
    fn kept_sequences_choose_as_the_search_does() {
        let disc = |name: &str, r: f64, v: f64| Region {
            name: name.into(),
            shape: Shape::Disc { radius: r },
            v_max: v,
            envelope: None,
        };
        let cases: Vec<(&str, Vec<Region>)> = vec![
            ("G[0,210] F[0,90] (a | b)", vec![disc("a", 0.5, 0.03), disc("b", 0.5, 0.03)]),
            (
                "F[0,60] G[0,10] (a | c) & F[150,180] b & G[0,190] F[0,110] (b | c)",
                vec![disc("a", 0.6, 0.01), disc("b", 0.6, 0.01), disc("c", 0.5, 0.015)],
            ),
            (
                "k U[0,80] (a | b) & F[100,150] c",
                vec![
                    disc("k", 4.0, 0.0),
                    disc("a", 0.4, 0.0),
                    disc("b", 0.5, 0.0),
                    disc("c", 0.5, 0.01),
                ],
            ),
        ];
        let mut rng = 0x2545_F491_4F6C_DD1Du64;
        for (text, regions) in cases {
            let spec = stl::parse(text).unwrap();
            let tasks = compile(&spec, &regions).unwrap();
            for _ in 0..20 {
                let centres: Vec<Vec2> = regions
                    .iter()
                    .map(|_| Vec2::new(10.0 * draw(&mut rng), 10.0 * draw(&mut rng)))
                    .collect();
                let entry: Vec<Shape> = regions.iter().map(|r| r.shape).collect();
                let world = World::new(&regions, &centres, 0.16, &entry);
                let groups: Vec<Vec<Event>> = tasks
                    .iter()
                    .enumerate()
                    .map(|(i, task)| task_events(task, i, Progress::start(task)))
                    .collect();
                let t = (30.0 * draw(&mut rng)) as i64;
                let keeps: Vec<KeepWindow> = tasks
                    .iter()
                    .enumerate()
                    .filter_map(|(i, task)| match task.kind {
                        TaskKind::Until { keep, deadline, .. } => Some(KeepWindow {
                            task: i,
                            region: keep,
                            rho: 0.1,
                            until: deadline,
                            tol: 0.0,
                        }),
                        _ => None,
                    })
                    .collect();
                let kept = Sequences::new(&groups, &world, t, &keeps).expect("few sequences");
                for _ in 0..25 {
                    let x = Vec2::new(12.0 * draw(&mut rng) - 1.0, 12.0 * draw(&mut rng) - 1.0);
                    let found = search(&groups, &world, x, t, &keeps);
                    assert!(found.is_some(), "{text}");
                    assert_eq!(kept.best(&world, x), found, "{text} at {x:?}, t = {t}");
                }
            }
        }
        // Five visits of four alternatives each: 1,024 sequences.
        let regions: Vec<Region> = ["a", "b", "c", "d"].map(|n| disc(n, 0.5, 0.01)).into();
        let tasks = compile(&stl::parse("G[0,250] F[0,50] (a | b | c | d)").unwrap(), &regions);
        let tasks = tasks.unwrap();
        let groups: Vec<Vec<Event>> =
            tasks.iter().map(|task| task_events(task, 0, Progress::start(task))).collect();
        let centres: Vec<Vec2> = (0..4).map(|k| Vec2::new(k as f64, 1.0)).collect();
        let entry: Vec<Shape> = regions.iter().map(|r| r.shape).collect();
        let world = World::new(&regions, &centres, 0.16, &entry);
        assert_eq!(groups[0].len(), 5);
        assert!(Sequences::new(&groups, &world, 0, &[]).is_none());
    }
}
