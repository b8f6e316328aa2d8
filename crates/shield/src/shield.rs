//! The online shield (paper Alg. 1, lines 8-21): hits, holds, re-planning, alternatives, and
//! the corrected action in each mode.

use smallvec::SmallVec;

use crate::error::{Error, Parameter, Result, finite};
use crate::frame::{Frame, margin_floor_in};
use crate::geometry::{Shape, Short, Vec2, max_abs, robust_norm};
use crate::guarantee::{self, Guarantee, Limitation};
use crate::plan::{Chain, Engagement, Event, Lookahead, World};
use crate::search::{Candidate, KeepWindow, Progress, search, task_events, visits_needed};
use crate::task::{Region, Task, TaskKind, compile};

/// How the shield enforces the task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// The discrete-time robust shield: `b(x_{t+1}, t+1) >= 0` for every allowed disturbance
    /// and target move (beyond the paper).
    #[default]
    Exact,
    /// The paper's CBF-QP (eq. 10), with the disturbance bound in the constraint.
    CbfQp,
    /// No shield: the learner's action passes through.
    None,
}

impl Mode {
    /// Every mode, in the order of their names.
    pub const ALL: [Mode; 3] = [Mode::Exact, Mode::CbfQp, Mode::None];

    /// Its name on the command line, in MCAP logs and in Python: `exact`, `cbf-qp`, `none`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Exact => "exact",
            Mode::CbfQp => "cbf-qp",
            Mode::None => "none",
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Mode {
    type Err = String;

    /// A mode by its name (`cbf_qp` is accepted for `cbf-qp`).
    fn from_str(s: &str) -> std::result::Result<Mode, String> {
        let s = if s == "cbf_qp" { "cbf-qp" } else { s };
        Mode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("shield mode '{s}': expected 'exact', 'cbf-qp' or 'none'"))
    }
}

/// How the CBF-QP is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum QpSolver {
    /// The closed form when there is one constraint, Clarabel otherwise.
    #[default]
    ClosedForm,
    /// Clarabel always.
    Clarabel,
}

/// Shield parameters. `Config::new(u_max, d_max)` gives the defaults below.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Input bound `|u| <= u_max` (m per step).
    pub u_max: f64,
    /// Disturbance bound `|d| <= d_max` (m per step), below `u_max`.
    pub d_max: f64,
    /// Enforcement mode (default [`Mode::Exact`]).
    pub mode: Mode,
    /// Class-K gain of the CBF condition, `alpha(b) = gamma b` (default 0.5 per step).
    pub gamma: f64,
    /// Slack weight `K` of the CBF-QP (default 1e4).
    pub k_slack: f64,
    /// QP solver (default [`QpSolver::ClosedForm`]).
    pub solver: QpSolver,
    /// Safety margin (m) of the exact shield against rounding: taken off every set it asks
    /// the next state to be in, and off the closing speed of its chain (default
    /// [`default_margin`](crate::default_margin), `5e-9 u_max`). It must be at least the
    /// rounding floor of the scene ([`margin_floor`](crate::margin_floor)), which every
    /// reset checks for the positions it is given (`docs/exact-shield.md`, "Numerics").
    pub margin: f64,
    /// Margin (m) the CBF-QP keeps from region boundaries (default 0): its barrier asks for
    /// entries this far inside the first region, holds stay this far inside, and invariants
    /// keep this far from their boundary. The paper's condition holds in continuous time;
    /// applied once per step it loses up to a second-order term per step, and a learner that
    /// rides the barrier's edge can end a visit a millimetre outside. See `docs/RESULTS.md`.
    pub qp_margin: f64,
    /// What `Mode::Exact` must prove (default [`Guarantee::Proven`]): a specification outside
    /// the proof is refused, or with [`Guarantee::BestEffort`] run with its limitations
    /// reported.
    pub guarantee: Guarantee,
    /// Where the shield's own frame has its origin, in the caller's coordinates (default
    /// `None`: the agent's position at the first reset). Place it near the scene, for
    /// instance at the world's centre: the shield computes with positions relative to it.
    pub origin: Option<Vec2>,
}

impl Config {
    /// Defaults for the given bounds.
    pub fn new(u_max: f64, d_max: f64) -> Config {
        Config {
            u_max,
            d_max,
            mode: Mode::Exact,
            gamma: 0.5,
            k_slack: 1e4,
            solver: QpSolver::ClosedForm,
            margin: crate::frame::default_margin(u_max),
            qp_margin: 0.0,
            guarantee: Guarantee::Proven,
            origin: None,
        }
    }

    /// The same configuration in another mode.
    pub fn with_mode(mut self, mode: Mode) -> Config {
        self.mode = mode;
        self
    }

    /// Checks every parameter, each region ([`check_regions`](Self::check_regions)), and that
    /// `qp_margin` leaves something of each region.
    pub fn validate_for(&self, regions: &[Region]) -> Result<()> {
        self.validate()?;
        self.check_regions(regions)?;
        // With every shape valid, qp_margin against their sizes.
        match regions.iter().find(|r| self.qp_margin >= r.shape.inner_radius()) {
            Some(r) => Err(Error::InvalidParameter {
                parameter: Parameter::QpMargin,
                what: "qp_margin".into(),
                reason: format!(
                    "{} m leaves nothing of region '{}' (inner radius {} m)",
                    self.qp_margin,
                    r.name,
                    r.shape.inner_radius()
                ),
            }),
            None => Ok(()),
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<()> {
        let bad = |parameter: Parameter, reason: String| {
            let what = parameter.key().unwrap_or_default().into();
            Err(Error::InvalidParameter { parameter, what, reason })
        };
        if !(self.u_max.is_finite() && self.u_max > 0.0) {
            return bad(Parameter::UMax, format!("{} must be a positive number", self.u_max));
        }
        if !(self.d_max.is_finite() && self.d_max >= 0.0 && self.d_max < self.u_max) {
            return bad(
                Parameter::DMax,
                format!("{} must be in [0, u_max = {})", self.d_max, self.u_max),
            );
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return bad(Parameter::Gamma, format!("{} must be positive", self.gamma));
        }
        if !(self.k_slack.is_finite() && self.k_slack > 0.0) {
            return bad(Parameter::KSlack, format!("{} must be positive", self.k_slack));
        }
        if !(self.margin.is_finite() && self.margin > 0.0) {
            return bad(
                Parameter::Margin,
                format!(
                    "{} must be positive: the exact shield needs room for the rounding of every \
                     step",
                    self.margin
                ),
            );
        }
        if let Some(o) = self.origin
            && !(o.x.is_finite() && o.y.is_finite())
        {
            return bad(Parameter::Origin, format!("({}, {}) must be finite", o.x, o.y));
        }
        if !(self.qp_margin.is_finite() && self.qp_margin >= 0.0) {
            return bad(Parameter::QpMargin, format!("{} must be non-negative", self.qp_margin));
        }
        Ok(())
    }

    /// Checks each region against these bounds: a valid shape, and a speed bound below the
    /// speed `u_max - d_max` at which the agent closes in (else it could never catch or hold
    /// the region). Errors name the region and, as data, its index.
    pub fn check_regions(&self, regions: &[Region]) -> Result<()> {
        let closing = self.u_max - self.d_max;
        for (i, r) in regions.iter().enumerate() {
            let bad = |parameter: Parameter, reason: String| {
                Err(Error::InvalidParameter {
                    parameter,
                    what: format!("region '{}'", r.name),
                    reason,
                })
            };
            if !stl::is_signal_name(&r.name) {
                return bad(
                    Parameter::Name(i),
                    "a specification could not name it: a region's name must start with an \
                     ASCII letter or '_', go on with letters, digits and '_', and not be an STL \
                     keyword (G, F, U, and, not, true, ...)"
                        .into(),
                );
            }
            if !r.shape.is_valid() {
                return bad(Parameter::Shape(i), "shape sizes must be positive and finite".into());
            }
            if !(r.v_max.is_finite() && r.v_max >= 0.0) {
                return bad(
                    Parameter::Speed(i),
                    format!("v_max = {} must be a non-negative speed (m/step)", r.v_max),
                );
            }
            if let Some(why) = r.envelope.as_ref().and_then(crate::envelope::Envelope::problem) {
                return bad(Parameter::Envelope(i), format!("envelope: {why}"));
            }
            if r.v_max >= closing {
                return bad(
                    Parameter::Speed(i),
                    format!(
                        "it may move at up to {} m/step, faster than the agent can follow (it \
                         closes in at only u_max - d_max = {closing} m/step), so it could never \
                         be caught or held",
                        r.v_max
                    ),
                );
            }
        }
        Ok(())
    }
}

/// A measured target: centre and velocity (m per step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TargetState {
    /// Centre.
    pub position: Vec2,
    /// Velocity.
    pub velocity: Vec2,
}

/// A visit the shield registered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// The task.
    pub task: usize,
    /// The region entered.
    pub region: usize,
    /// When.
    pub t: i64,
    /// Steps past the event's deadline (0 when on time).
    pub lateness: i64,
    /// Whether the visit completed the event (a held event completes at the end of its hold,
    /// a periodic visit only when the plan counts it).
    pub completed: bool,
}

/// The first event of the plan, as reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventInfo {
    /// Its task.
    pub task: usize,
    /// The region the plan uses.
    pub region: usize,
    /// Earliest time a visit counts.
    pub release: i64,
    /// Latest entry time.
    pub deadline: i64,
    /// What the agent is doing about it.
    pub engagement: Engagement,
}

/// What one call to [`Shield::filter`] did (`docs/DESIGN.md` §3.6). The default is the report of a
/// step that did nothing: zero actions, no barrier, no event, no hits.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The action to execute.
    pub action: Vec2,
    /// `action - u_rl`.
    pub u_cbf: Vec2,
    /// `b(x_t, t)` of the current plan (`+inf` with nothing left to plan).
    pub barrier: f64,
    /// The CBF-QP slack `eps` (0 in the other modes).
    pub slack: f64,
    /// Whether the action differs from the learner's.
    pub intervened: bool,
    /// Whether the constraints could all be met.
    pub feasible: bool,
    /// The first event of the plan, if any.
    pub event: Option<EventInfo>,
    /// Visits registered at this step.
    pub hits: Vec<Hit>,
}

impl Default for Report {
    fn default() -> Report {
        Report {
            action: Vec2::zeros(),
            u_cbf: Vec2::zeros(),
            barrier: f64::INFINITY,
            slack: 0.0,
            intervened: false,
            feasible: true,
            event: None,
            hits: Vec::new(),
        }
    }
}

/// Why a state cannot start an episode ([`Shield::start_problem`]): the region it breaks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StartProblem {
    /// The region's name.
    pub region: String,
    /// Whether the start is inside a region to avoid (else outside, or too near the edge of, a
    /// region an until keeps from the start).
    pub avoided: bool,
}

impl std::fmt::Display for StartProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.avoided {
            write!(
                f,
                "the start is inside region '{}', which is to be avoided (the shield keeps it out \
                 from the start, before its window opens too)",
                self.region
            )
        } else {
            write!(
                f,
                "the start is not inside region '{}' (or too near its edge to stay in it), which \
                 is to be kept from t = 0",
                self.region
            )
        }
    }
}

/// The shield: tasks compiled from a specification, the current plan, and the filter.
///
/// Call [`reset`](Self::reset) at the start of an episode, then [`filter`](Self::filter) once
/// per step with the state at that step. `filter` first registers visits at the current state
/// (hits, holds, re-planning), then corrects the learner's action.
#[derive(Debug, Clone)]
pub struct Shield {
    pub(crate) tasks: Vec<Task>,
    pub(crate) regions: Vec<Region>,
    pub(crate) config: Config,
    pub(crate) progress: Vec<Progress>,
    pub(crate) plan: Vec<Event>,
    pub(crate) engagement: Engagement,
    pub(crate) centres: Vec<Vec2>,
    pub(crate) t: i64,
    ready: bool,
    /// The worst-case closing speed the chain uses (`docs/exact-shield.md`).
    pub(crate) closing: f64,
    /// Each region's entry shape, the part of it the shield aims at ([`World::entry`]).
    pub(crate) entry: Vec<Shape>,
    /// Around regions to avoid in a specification with visits (`docs/exact-shield.md`): the
    /// regions, their octagons at the current centres, and the constants of the proof.
    pub(crate) avoid: Option<Avoidance>,
    /// The conditions of the exact shield's proof this specification breaks (static ones, and
    /// the motion ones as of the last reset); empty for a proven run.
    limitations: Vec<Limitation>,
    /// How many of `limitations` do not depend on the regions' positions.
    static_limitations: usize,
    /// Whether the specification has an until (whose kept region restricts alternatives).
    pub(crate) has_untils: bool,
    /// Whether it has a region to keep or avoid at all (an until or `G[a,b] !R`).
    pub(crate) has_keeps: bool,
    /// Whether its steps may take the common step ([`crate::lean`]).
    pub(crate) lean: bool,
    /// The plan in the form the common step reads, rebuilt wherever the plan changes
    /// ([`set_plan`](Self::set_plan)).
    pub(crate) lean_plan: crate::lean::LeanPlan,
    /// The sequences resets chose among, for a reset at the same time with the region centres
    /// where they were (every episode of a scenario whose targets start where they always
    /// do): only the agent's start differs, and choosing again is cheap.
    start_plans: Option<StartPlans>,
    /// The extra length of a leg between events around regions to avoid (0 without).
    pub(crate) detour: f64,
    /// The configuration and the regions as the caller gave them, in the caller's units
    /// (`config` and `regions` are in the frame's).
    pub(crate) given: (Config, Vec<Region>),
    /// The shield's own frame ([`crate::frame`]); its origin is fixed at the first reset
    /// when the configuration gives none.
    pub(crate) frame: Frame,
    /// Whether `frame` has its origin.
    placed: bool,
    /// The last step any task looks at.
    horizon: i64,
    /// The targets' measured velocities in the frame, for the CBF-QP.
    velocities: Vec<Vec2>,
    /// The plan's events past `plan::HEAD`, summarised when the plan was set (never for the
    /// CBF-QP, whose gradient reads every event).
    pub(crate) tail: Option<crate::plan::Tail>,
    /// NaN when some region has a motion envelope ([`enveloped`](Self::enveloped)), else 0:
    /// the start of `filter_into`'s finiteness sum, which sends every step of such a shield
    /// through its checks, the centres' against their envelopes among them.
    poison: f64,
    /// The tasks as compiled; `tasks` holds them with each until's deadline for the episode
    /// (`tighten_untils`).
    compiled: Vec<Task>,
}

/// What the resets at time `t` with the region centres at `centres` know of their plans.
#[derive(Debug, Clone)]
struct StartPlans {
    t: i64,
    centres: Vec<Vec2>,
    kept: Kept,
}

/// The sequences of [`StartPlans`]: listed at the second reset with the same time and centres,
/// so that a scenario whose targets start anywhere never pays for the listing.
#[derive(Debug, Clone)]
enum Kept {
    /// One reset so far: none listed.
    Seen,
    /// Listed.
    Sequences(crate::search::Sequences),
    /// Too many to keep: every reset searches.
    TooMany,
}

/// The regions to avoid in a specification with visits, which the barrier routes around.
#[derive(Debug, Clone)]
pub(crate) struct Avoidance {
    /// The avoided regions (indices into the region table).
    pub(crate) regions: Vec<usize>,
    /// Each one's octagon around its shape grown by its clearance `d_max + w + margin`,
    /// centred at the origin.
    pub(crate) origin: Vec<crate::route::Polygon>,
    /// The octagons at the current centres.
    pub(crate) zones: crate::route::Zones,
    /// The extra length of a leg between two events ([`guarantee::detour`]).
    pub(crate) detour: f64,
    /// The push radius `d_max + w_max + margin` of the measure `M` (the margin for the
    /// rounding of the world's step).
    pub(crate) ball: f64,
    /// How much further the route's distance may grow in one step than without them:
    /// `2 w_max + 2 W` (`W` the sum of their speeds).
    pub(crate) slack: f64,
    /// `w_max`.
    pub(crate) w_max: f64,
    /// Where the last action aimed (`x + u`) and the octagons' centres then.
    pub(crate) aimed: Option<(Vec2, Vec<Vec2>)>,
    /// The centres the octagons in `zones` are at.
    pub(crate) placed: Vec<Vec2>,
}

impl Avoidance {
    /// The base point of this step from where the last action aimed: that point moved with
    /// the region to avoid next to it (within `2 w_max` of its octagon then), if the agent is
    /// within `r` of it and it is outside every octagon now; else `None`.
    pub(crate) fn base_from_aim(&self, centres: &[Vec2], x: Vec2) -> Option<Vec2> {
        let (z, then) = self.aimed.as_ref()?;
        let mut y = *z;
        if self.w_max > 0.0 {
            // (Past an edge line by at most 2 w_max: near the octagon; the regions to avoid are
            // far apart, so at most one is.)
            for (k, &r) in self.regions.iter().enumerate() {
                if self.origin[k].depth(*z - then[k]) <= 2.0 * self.w_max {
                    y = *z + (centres[r] - then[k]);
                    break;
                }
            }
        }
        let tol = 1e-9 * (1.0 + max_abs(x));
        ((y - x).norm() <= self.ball + tol && self.zones.outside(y, 0.0)).then_some(y)
    }

    /// The octagons at `centres`.
    pub(crate) fn zones_at(&self, centres: &[Vec2]) -> crate::route::Zones {
        let polygons =
            self.regions.iter().zip(&self.origin).map(|(&r, o)| o.translated(centres[r])).collect();
        crate::route::Zones::with_ball(polygons, self.ball)
    }

    /// Moves the octagons to `centres`.
    pub(crate) fn place(&mut self, centres: &[Vec2]) {
        if self.placed.len() != self.regions.len() {
            let (base, legs) = (self.zones.base, std::mem::take(&mut self.zones.legs));
            self.zones = self.zones_at(centres);
            (self.zones.base, self.zones.legs) = (base, legs);
            self.placed = self.regions.iter().map(|&r| centres[r]).collect();
            return;
        }
        let mut moved = false;
        for (k, &r) in self.regions.iter().enumerate() {
            if self.placed[k] != centres[r] {
                self.zones.polygons[k].translate_from(&self.origin[k], centres[r]);
                self.placed[k] = centres[r];
                moved = true;
            }
        }
        if moved {
            self.zones.moved();
        }
    }
}

/// How far past `u_max` a learner's action is taken as it is. Farther actions are scaled back
/// to this length along their direction: the CBF-QP solves for the correction `u - u_rl`,
/// which loses every digit of the answer to cancellation once `|u_rl|` is some 1e16 times
/// `u_max` (and `|u_rl|^2` overflows past 1e154). The corrected action moves by about
/// `u_max / TAME` relative to the limit of ever longer actions in that direction.
const TAME: f64 = 1e6;

/// `u`, or for an action longer than `TAME * u_max`, the action of that length in its
/// direction.
#[inline]
pub(crate) fn tame(u: Vec2, u_max: f64) -> Vec2 {
    let limit = TAME * u_max;
    if u.norm_squared() <= limit * limit { u } else { shorten(u, limit) }
}

#[cold]
#[inline(never)]
fn shorten(u: Vec2, limit: f64) -> Vec2 {
    u * (limit / robust_norm(u))
}

fn check_vec(what: &'static str, v: Vec2) -> Result<Vec2> {
    finite(what, v.x)?;
    finite(what, v.y)?;
    Ok(v)
}

impl Shield {
    /// Compiles `spec` against `regions` and checks `config`.
    pub fn new(spec: &stl::Formula, regions: Vec<Region>, config: Config) -> Result<Shield> {
        config.validate_for(&regions)?;
        let tasks = compile(spec, &regions)?;
        // The proof's conditions, in the caller's units (their messages print lengths).
        let limitations = guarantee::static_limitations(&tasks, &regions, &config);
        let frame = Frame::new(config.u_max, config.origin.unwrap_or_else(Vec2::zeros));
        let given = (config, regions);
        let config = frame.config(&given.0);
        let regions: Vec<Region> = given.1.iter().map(|r| frame.region(r)).collect();
        if config.mode == Mode::Exact
            && config.guarantee == Guarantee::Proven
            && !limitations.is_empty()
        {
            return Err(Error::Unproven { limitations });
        }
        let progress = tasks.iter().map(Progress::start).collect();
        let compiled = tasks.clone();
        let centres = vec![Vec2::zeros(); regions.len()];
        // The exact shield's proof lowers the closing speed for untils and moving regions to
        // avoid; the other modes keep the paper's u_max - d_max.
        let closing = match config.mode {
            Mode::Exact => guarantee::closing_speed(&tasks, &regions, &config),
            Mode::CbfQp | Mode::None => config.u_max - config.d_max,
        };
        let entry = regions.iter().map(|r| guarantee::entry_shape(&config, r)).collect();
        // Only the exact shield routes around regions to avoid; the CBF-QP is the paper's
        // method, its barrier the paper's and the regions to avoid linear CBFs of their own.
        let avoid = match config.mode {
            Mode::Exact => guarantee::avoidance(&tasks, &regions, &config),
            Mode::CbfQp | Mode::None => None,
        };
        let detour = avoid.as_ref().map_or(0.0, |a| a.detour);
        let has_untils = tasks.iter().any(|t| matches!(t.kind, TaskKind::Until { .. }));
        let horizon = i64::try_from(spec.horizon()).unwrap_or(i64::MAX);
        let velocities = vec![Vec2::zeros(); regions.len()];
        let has_keeps = has_untils
            || tasks.iter().any(|t| matches!(t.kind, TaskKind::Invariant { inside: false, .. }));
        let enveloped = given.1.iter().any(|r| r.envelope.is_some());
        let mut shield = Shield {
            tasks,
            regions,
            config,
            progress,
            plan: Vec::new(),
            engagement: Engagement::Approach,
            centres,
            t: 0,
            ready: false,
            closing,
            entry,
            avoid,
            static_limitations: limitations.len(),
            has_untils,
            has_keeps,
            detour,
            limitations,
            lean: false,
            lean_plan: crate::lean::LeanPlan::default(),
            start_plans: None,
            placed: given.0.origin.is_some(),
            given,
            frame,
            horizon,
            velocities,
            tail: None,
            poison: if enveloped { f64::NAN } else { 0.0 },
            compiled,
        };
        shield.lean = shield.lean_applies();
        Ok(shield)
    }

    /// The conditions of the exact shield's proof that this specification breaks, as of the
    /// last reset (empty when the run is proven; see [`Guarantee`]).
    pub fn limitations(&self) -> &[Limitation] {
        &self.limitations
    }

    /// What this shield's runs prove, as reported ([`guarantee::reported`]): `"proven"` or
    /// `"best-effort"` for the exact shield, `"none"` for the others.
    pub fn guarantee(&self) -> &'static str {
        guarantee::reported(self.config().mode, &self.limitations)
    }

    /// Every condition of the proof the specification breaks with the regions' centres at
    /// `centres` at time `t` (where they start): the static ones and those of their motions.
    pub fn assess(&self, centres: &[Vec2], t: i64) -> Result<Vec<Limitation>> {
        self.check_count(centres.len())?;
        let (config, regions) = &self.given;
        let mut out = guarantee::static_limitations(&self.tasks, regions, config);
        out.extend(guarantee::motion_limitations(&self.tasks, regions, config, centres, t));
        Ok(out)
    }

    /// Why `x` cannot start an episode with the regions where the last reset put them, if it
    /// cannot: it is inside a region to avoid, or outside (or too near the edge of) a region
    /// an until keeps from the start. The barrier says whether the visits can be made.
    pub fn start_problem(&self, x: Vec2) -> Option<StartProblem> {
        self.start_problem_at(self.frame.point(x))
    }

    /// [`start_problem`](Self::start_problem) for a point of the frame.
    fn start_problem_at(&self, x: Vec2) -> Option<StartProblem> {
        for (region, inside) in self.keep_constraints(self.t) {
            let reg = &self.regions[region];
            let c = self.centres[region];
            let sd = reg.shape.signed_distance(c, x);
            if !inside && sd <= self.config.margin {
                return Some(StartProblem { region: reg.name.clone(), avoided: true });
            }
            if inside {
                let rho = guarantee::clearance(&self.config, reg);
                let core = crate::exact::Rounded::level_set(&reg.shape, c, -rho);
                if sd > 0.0 || core.is_none_or(|k| k.excess(x) > rho) {
                    return Some(StartProblem { region: reg.name.clone(), avoided: false });
                }
            }
        }
        None
    }

    /// The compiled tasks.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// Whether [`reset`](Self::reset) has been called.
    pub fn is_ready(&self) -> bool {
        self.ready
    }

    /// The region table, as given.
    pub fn regions(&self) -> &[Region] {
        &self.given.1
    }

    /// The configuration, as given.
    pub fn config(&self) -> &Config {
        &self.given.0
    }

    /// The current plan.
    pub fn plan(&self) -> &[Event] {
        &self.plan
    }

    /// What the agent is doing about the first event.
    pub fn engagement(&self) -> Engagement {
        self.engagement
    }

    /// Each task's progress.
    pub fn progress(&self) -> &[Progress] {
        &self.progress
    }

    #[inline(always)]
    pub(crate) fn world(&self) -> World<'_> {
        World {
            regions: &self.regions,
            centres: &self.centres,
            closing: self.closing,
            entry: &self.entry,
            detour: self.detour,
            zones: self.avoid.as_ref().map(|a| &a.zones),
        }
    }

    /// One measured state per region, or an error naming both counts.
    fn check_count(&self, got: usize) -> Result<()> {
        if got == self.regions.len() {
            Ok(())
        } else {
            Err(Error::TargetCount { expected: self.regions.len(), got })
        }
    }

    /// Each until's deadline for this episode (`docs/exact-shield.md`, "Untils"): the earlier
    /// of its own and the last step at which every alternative of its target surely still
    /// lies inside the region it keeps (`guarantee::until_room`), so the visit is planned
    /// before any could leave. Left as written when one may leave before the window opens
    /// (a condition the proof then reports broken).
    fn tighten_untils(&mut self, t: i64) {
        for (task, compiled) in self.tasks.iter_mut().zip(&self.compiled) {
            let TaskKind::Until { keep, ref regions, release, deadline } = compiled.kind else {
                continue;
            };
            let rho = guarantee::clearance(&self.config, &self.regions[keep]);
            let tol = self.config.margin;
            let room = guarantee::until_room(&self.regions, &self.centres, keep, regions, rho, tol);
            let last = t.saturating_add(room.max(0));
            let effective =
                if room >= 0 && last >= release { deadline.min(last) } else { deadline };
            if let TaskKind::Until { deadline: d, .. } = &mut task.kind {
                *d = effective;
            }
        }
    }

    /// Whether some region has a motion envelope.
    #[inline]
    fn enveloped(&self) -> bool {
        self.poison.is_nan()
    }

    /// Whether every region with a motion envelope has its centre in it, within the margin
    /// (positions in the caller's units): the proof's conditions assume it.
    #[cold]
    #[inline(never)]
    fn check_envelopes(&self, mut positions: impl Iterator<Item = Vec2>, t: i64) -> Result<()> {
        let (cfg, regions) = &self.given;
        for r in regions {
            let Some(p) = positions.next() else { break };
            if let Some(e) = &r.envelope
                && !e.contains(p, cfg.margin)
            {
                return Err(Error::OutsideEnvelope {
                    region: r.name.clone(),
                    position: (p.x, p.y),
                    t,
                    envelope: e.to_string(),
                });
            }
        }
        Ok(())
    }

    /// The octagons of the regions to avoid at the current centres.
    #[inline]
    fn update_zones(&mut self) {
        if let Some(a) = &mut self.avoid {
            a.place(&self.centres);
        }
    }

    /// Starts an episode at time `t` with the agent at `agent` and the region centres at
    /// `targets` (one per region, in table order). Plans, registers visits at the start, and
    /// returns the barrier: non-negative when the start is feasible (paper Def. 2), `-inf` for
    /// a start inside a region to avoid or outside one to keep ([`start_problem`](Self::start_problem)).
    /// In `Mode::Exact` with [`Guarantee::Proven`], an error when the regions' starts break a
    /// condition of the proof ([`assess`](Self::assess)).
    pub fn reset(&mut self, agent: Vec2, targets: &[Vec2], t: i64) -> Result<f64> {
        check_vec("agent position", agent)?;
        self.check_count(targets.len())?;
        for &p in targets {
            check_vec("target position", p)?;
        }
        if self.enveloped() {
            self.check_envelopes(targets.iter().copied(), t)?;
        }
        if !self.placed {
            self.frame.origin = agent;
            self.placed = true;
        }
        if self.enveloped() {
            // The envelopes in the frame (its origin is fixed by now).
            let frame = self.frame;
            for (r, g) in self.regions.iter_mut().zip(&self.given.1) {
                r.envelope = g.envelope.as_ref().map(|e| e.map(|p| frame.point(p)));
            }
        }
        self.progress = self.tasks.iter().map(Progress::start).collect();
        self.t = t;
        if self.config.mode == Mode::Exact {
            let (config, regions) = &self.given;
            let motion = guarantee::motion_limitations(&self.tasks, regions, config, targets, t);
            if self.config.guarantee == Guarantee::Proven && !motion.is_empty() {
                return Err(Error::Unproven { limitations: motion });
            }
            self.limitations.truncate(self.static_limitations);
            self.limitations.extend(motion);
        }
        // Checked above: into the frame.
        let frame = self.frame;
        for (c, &p) in self.centres.iter_mut().zip(targets) {
            *c = frame.point(p);
        }
        if self.has_untils && self.config.mode != Mode::CbfQp {
            self.tighten_untils(t);
        }
        self.update_zones();
        if let Some(a) = &self.avoid {
            let span = (self.horizon - t).max(0) as f64;
            let (regions, centres, margin) = (&self.regions, &self.centres, self.config.margin);
            let legs =
                guarantee::leg_detours(regions, centres, span, &a.regions, &a.origin, margin);
            if let Some(a) = &mut self.avoid {
                a.zones.legs = legs;
            }
        }
        let world_agent = agent;
        let agent = frame.point(agent);
        if let Some(a) = &mut self.avoid {
            a.aimed = None;
            a.zones.base = None;
        }
        self.engagement = Engagement::Approach;
        let plan = self.start_plan(agent, t).map(|c| c.events).unwrap_or_default();
        self.set_plan(plan);
        self.ready = true;
        let refused = self.start_problem_at(agent).is_some();
        self.register(agent, t, &mut Vec::new());
        let b = if refused { f64::NEG_INFINITY } else { self.barrier_in_frame(agent) };
        if self.config.mode == Mode::Exact && b >= 0.0 {
            self.check_resolution(world_agent, targets)?;
        }
        Ok(b)
    }

    /// Whether the margin absorbs the rounding of a step among these positions, with
    /// coordinates as far out as the agent may go before the specification's last step
    /// ([`margin_floor`], `docs/exact-shield.md`, "Numerics"); an error naming the floor when
    /// it does not. Asked of accepted starts only: from any other the barrier is negative,
    /// and nothing is claimed.
    fn check_resolution(&self, agent: Vec2, targets: &[Vec2]) -> Result<()> {
        let (cfg, _) = &self.given;
        let horizon = self.horizon as f64;
        let (lo, hi) = targets.iter().fold((agent, agent), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
        let floor = margin_floor_in(cfg.u_max, cfg.d_max, (lo, hi), horizon);
        let coordinates = max_abs(lo).max(max_abs(hi)) + (cfg.u_max + cfg.d_max) * horizon;
        let extent = robust_norm(hi - lo);
        if cfg.margin >= floor {
            return Ok(());
        }
        Err(Error::InvalidParameter {
            parameter: Parameter::Margin,
            what: "margin".into(),
            reason: format!(
                "{} is below the rounding floor {} of this scene: its coordinates reach {}, where \
                 floating point resolves {}, among points up to {} apart over {} steps; raise \
                 the margin to at least the floor, or place the scene nearer the origin",
                Short(cfg.margin),
                Short(floor),
                Short(coordinates),
                Short(crate::frame::ulp(coordinates)),
                Short(extent),
                self.horizon
            ),
        })
    }

    /// Takes `plan` as the plan, and mirrors it for the common step (`LeanPlan`): every change
    /// of the plan but its first event's choice goes through here.
    fn set_plan(&mut self, plan: Vec<Event>) {
        self.plan = plan;
        self.tail = match self.config.mode {
            Mode::CbfQp => None,
            Mode::Exact | Mode::None => crate::plan::Tail::build(&self.plan, &self.world(), self.t),
        };
        self.lean_plan.rebuild(&self.plan, &self.regions, &self.entry, self.tail);
    }

    /// The chain of the plan (its tail as summarised) in `world` at `t`.
    #[inline]
    pub(crate) fn plan_chain(
        &self,
        world: &World<'_>,
        t: i64,
        engagement: Engagement,
        look: Lookahead,
    ) -> Chain {
        crate::plan::chain_tailed(&self.plan, self.tail.as_ref(), world, t as f64, engagement, look)
    }

    /// [`best_plan`](Self::best_plan) at the start of an episode, from the sequences of the
    /// last reset where time and centres are the same to the bit (`StartPlans`).
    fn start_plan(&mut self, agent: Vec2, t: i64) -> Option<Candidate> {
        let same = self.start_plans.as_ref().is_some_and(|s| {
            s.t == t
                && s.centres
                    .iter()
                    .zip(&self.centres)
                    .all(|(a, b)| (a.x.to_bits(), a.y.to_bits()) == (b.x.to_bits(), b.y.to_bits()))
        });
        if !same {
            let centres = self.centres.clone();
            self.start_plans = Some(StartPlans { t, centres, kept: Kept::Seen });
        } else if self.start_plans.as_ref().is_some_and(|s| matches!(s.kept, Kept::Seen)) {
            let groups = self.task_groups(&self.progress);
            let keeps = self.keep_windows(&self.progress);
            let kept = match crate::search::Sequences::new(&groups, &self.world(), t, &keeps) {
                Some(sequences) => Kept::Sequences(sequences),
                None => Kept::TooMany,
            };
            if let Some(s) = &mut self.start_plans {
                s.kept = kept;
            }
        }
        let found = match self.start_plans.as_ref().map(|s| &s.kept) {
            Some(Kept::Sequences(sequences)) => sequences.best(&self.world(), agent),
            _ => self.best_plan(&self.progress, agent, t),
        };
        #[cfg(debug_assertions)]
        assert_eq!(found, self.best_plan(&self.progress, agent, t), "start plans differ");
        found
    }

    /// Each task's pending events given `progress`.
    fn task_groups(&self, progress: &[Progress]) -> Vec<Vec<Event>> {
        self.tasks
            .iter()
            .zip(progress)
            .enumerate()
            .map(|(i, (task, p))| task_events(task, i, *p))
            .collect()
    }

    fn best_plan(&self, progress: &[Progress], x: Vec2, t: i64) -> Option<Candidate> {
        let groups = self.task_groups(progress);
        let keeps = self.keep_windows(progress);
        search(&groups, &self.world(), x, t, &keeps)
    }

    /// The regions the pending untils keep.
    fn keep_windows(&self, progress: &[Progress]) -> SmallVec<[KeepWindow; 2]> {
        self.tasks
            .iter()
            .zip(progress)
            .enumerate()
            .filter_map(|(i, (task, p))| match task.kind {
                TaskKind::Until { keep, deadline, .. }
                    if *p == (Progress::Visit { done: false }) =>
                {
                    Some(KeepWindow {
                        task: i,
                        region: keep,
                        rho: guarantee::clearance(&self.config, &self.regions[keep]),
                        until: deadline,
                        tol: self.config.margin,
                    })
                }
                _ => None,
            })
            .collect()
    }

    /// `b(x, t)` of the current plan at the last time the shield saw; `+inf` when nothing is
    /// left to plan.
    pub fn barrier(&self, x: Vec2) -> f64 {
        self.barrier_in_frame(self.frame.point(x))
    }

    /// [`barrier`](Self::barrier) at a point of the frame.
    fn barrier_in_frame(&self, x: Vec2) -> f64 {
        self.barrier_from(self.current_chain().as_ref(), x)
    }

    /// `b(x, t)` of the current plan and engagement with the region centres at `centres`,
    /// without registering anything: what the barrier would be if the world were so.
    pub fn barrier_at(&self, x: Vec2, t: i64, centres: &[Vec2]) -> Result<f64> {
        self.check_count(centres.len())?;
        let x = self.frame.point(x);
        let centres: Vec<Vec2> = centres.iter().map(|&c| self.frame.point(c)).collect();
        let centres = &centres[..];
        let Some(first) = self.plan.first() else { return Ok(f64::INFINITY) };
        let zones = self.avoid.as_ref().map(|a| a.zones_at(centres));
        let world = World { centres, zones: zones.as_ref(), ..self.world() };
        let c = self.plan_chain(&world, t, self.engagement, Lookahead::default());
        Ok(c.barrier(world.first_leg(first.region(), x), world.closing))
    }

    pub(crate) fn inside(&self, region: usize, x: Vec2) -> bool {
        self.regions[region].shape.contains(self.centres[region], x)
    }

    /// Registers visits at `(x, t)`: hits, holds, counting periodic visits, re-planning.
    fn register(&mut self, x: Vec2, t: i64, hits: &mut Vec<Hit>) {
        // Each pass completes an event or stops; the bound only guards against a logic error.
        for _ in 0..=self.plan.len() + self.tasks.len() {
            let Some(first) = self.plan.first() else { break };
            // The plan's own choice first, where alternatives overlap.
            let inside = match first.regions.iter().position(|&r| self.inside(r, x)) {
                Some(k) if k < first.choice && self.inside(first.region(), x) => Some(first.choice),
                other => other,
            };
            if let Engagement::Holding { until } = self.engagement {
                if inside == Some(first.choice) {
                    if t >= until {
                        let e = &self.plan[0];
                        hits.push(Hit {
                            task: e.task,
                            region: e.region(),
                            t,
                            lateness: 0,
                            completed: true,
                        });
                        self.complete(x, t);
                        continue;
                    }
                    break;
                }
                // The hold broke: start over (a later entry may still be in time).
                self.engagement = Engagement::Approach;
            }
            match inside {
                Some(k) if t >= first.release => {
                    // A hit in another alternative than the plan's is taken only if it leaves
                    // the barrier non-negative (or no lower): the plan it replaces is valid,
                    // while holding, waiting or going on from there may not be.
                    if k != first.choice
                        && (first.hold > 0 || first.periodic)
                        && !self.keeps_allow(first.regions[k], t)
                    {
                        // A hold or wait outside what a pending until keeps: not taken.
                        self.engagement = Engagement::Approach;
                        break;
                    }
                    let other = (k != first.choice).then(|| {
                        (
                            self.plan.clone(),
                            self.progress.clone(),
                            hits.len(),
                            self.barrier_in_frame(x),
                        )
                    });
                    self.plan[0].choice = k;
                    let e = &self.plan[0];
                    let (hold, periodic) = (e.hold, e.periodic);
                    let hit = e.hit(k, t);
                    let mut stop = false;
                    if hold > 0 {
                        self.engagement = Engagement::Holding { until: t + hold };
                        hits.push(hit);
                        stop = true;
                    } else if periodic && !self.count_visit(x, t) {
                        self.engagement = Engagement::Waiting;
                        hits.push(hit);
                        stop = true;
                    } else {
                        hits.push(Hit { completed: true, ..hit });
                        if !periodic {
                            self.complete(x, t);
                        }
                    }
                    if let Some((plan, progress, n, before)) = other {
                        let after = self.barrier_in_frame(x);
                        if after < 0.0 && after < before {
                            // Not inside the plan's choice: approach it.
                            self.set_plan(plan);
                            self.progress = progress;
                            self.engagement = Engagement::Approach;
                            hits.truncate(n);
                            break;
                        }
                    }
                    if stop {
                        break;
                    }
                }
                Some(k) => {
                    // Inside an alternative before its release: wait there, unless it is
                    // another alternative than the plan's and waiting in it would leave less
                    // time than going on to the plan's (the agent only passes through).
                    let planned = self.plan[0].choice;
                    if k != planned && !self.keeps_allow(first.regions[k], t) {
                        self.engagement = Engagement::Approach;
                        break;
                    }
                    if k != planned {
                        // Whether waiting or not, a switch must leave no less time than the
                        // plan's own choice does (its barrier as the agent is engaged now).
                        let before = self.barrier_in_frame(x);
                        self.plan[0].choice = k;
                        let world = self.world();
                        let wait =
                            self.plan_chain(&world, t, Engagement::Waiting, Lookahead::default());
                        if wait.floor < before {
                            self.plan[0].choice = planned;
                            if !self.inside(self.plan[0].region(), x) {
                                self.engagement = Engagement::Approach;
                            }
                            break;
                        }
                    }
                    self.plan[0].choice = k;
                    self.engagement = Engagement::Waiting;
                    break;
                }
                None => {
                    self.engagement = Engagement::Approach;
                    break;
                }
            }
        }
    }

    /// Whether `region` lies inside every region a pending until keeps, as the plan search
    /// asks of the alternatives it chooses (`guarantee::inside_keep`): waiting or holding there
    /// never asks the agent to leave what it keeps.
    fn keeps_allow(&self, region: usize, t: i64) -> bool {
        !self.has_untils
            || self
                .keep_windows(&self.progress)
                .iter()
                .all(|w| guarantee::inside_keep(&self.world(), region, w, t))
    }

    /// Whether counting a visit at `t` to the first event's task, a periodic one, could plan
    /// no fewer visits than the plan has: counting only ranks above keeping when it plans fewer
    /// visits or a larger barrier, so such a count is not worth a search (keeping is valid),
    /// and [`count_visit`](Self::count_visit) declines it at once. False for any other task.
    #[inline]
    pub(crate) fn count_plans_no_fewer(&self, t: i64) -> bool {
        let Some(task) = self.plan.first().map(|e| e.task) else { return false };
        let TaskKind::Periodic { to, period, .. } = self.tasks[task].kind else { return false };
        let planned = self.plan.iter().filter(|e| e.task == task).count() as i64;
        let after = if t >= to { 0 } else { visits_needed(t, to, period) };
        after >= planned
    }

    /// A periodic visit at `(x, t)`: counts it (re-planning from it) if the plan that counts it
    /// ranks above the current one, which stays valid whatever is decided.
    fn count_visit(&mut self, x: Vec2, t: i64) -> bool {
        let task = self.plan[0].task;
        if self.count_plans_no_fewer(t) {
            return false;
        }
        let mut progress = self.progress.clone();
        progress[task] = Progress::Periodic { last: Some(t) };
        let world = self.world();
        let keep = Candidate {
            events: Vec::new(),
            barrier: self.plan_chain(&world, t, Engagement::Waiting, Lookahead::default()).floor,
            visits: self.plan.iter().filter(|e| e.periodic).count(),
        };
        let counted = self.best_plan(&progress, x, t);
        let take = match &counted {
            Some(c) => c.better_than(&keep),
            None => true,
        };
        if take {
            self.progress = progress;
            self.set_plan(counted.map(|c| c.events).unwrap_or_default());
            self.engagement = Engagement::Approach;
            self.forget_base();
        }
        take
    }

    /// The first event is done: update its task and re-plan.
    fn complete(&mut self, x: Vec2, t: i64) {
        let task = self.plan[0].task;
        self.progress[task] = match self.progress[task] {
            Progress::Periodic { .. } => Progress::Periodic { last: Some(t) },
            _ => Progress::Visit { done: true },
        };
        self.engagement = Engagement::Approach;
        // The plan without its first event is a candidate (the re-plan argument of
        // docs/exact-shield.md): the search starts from it.
        let groups = self.task_groups(&self.progress);
        let keeps = self.keep_windows(&self.progress);
        let rest = &self.plan[1.min(self.plan.len())..];
        let plan = crate::search::search_from(&groups, &self.world(), x, t, &keeps, Some(rest))
            .map(|c| c.events)
            .unwrap_or_default();
        self.set_plan(plan);
        self.forget_base();
    }

    /// After a re-plan the first leg goes to another goal: measure it afresh (`M(x)`, which
    /// counts `x` itself, as the chain's legs from the whole region do) rather than from the
    /// point carried for the old goal, which could be up to `2 (d_max + w_max)` longer
    /// (docs/exact-shield.md, "Regions to avoid with visits").
    fn forget_base(&mut self) {
        if let Some(a) = &mut self.avoid {
            a.zones.base = None;
        }
    }

    /// The chain of the current plan and engagement at the current time.
    #[inline]
    fn current_chain(&self) -> Option<Chain> {
        self.plan.first()?;
        Some(self.plan_chain(&self.world(), self.t, self.engagement, Lookahead::default()))
    }

    /// `b(x)` from the current plan's chain.
    #[inline]
    fn barrier_from(&self, c: Option<&Chain>, x: Vec2) -> f64 {
        match (c, self.plan.first()) {
            (Some(c), Some(first)) => {
                let r = first.region();
                let d = match self.avoid {
                    None => self.entry[r].signed_distance(self.centres[r], x),
                    Some(_) => self.world().first_leg(r, x),
                };
                c.barrier(d, self.closing)
            }
            _ => f64::INFINITY,
        }
    }

    /// Switches the first event to the alternative with the highest barrier (paper Alg. 1,
    /// lines 19-21); returns the barrier and the chain of the plan as chosen.
    fn choose_alternative(&mut self, x: Vec2) -> (f64, Option<Chain>) {
        let chain_now = self.current_chain();
        let current = self.barrier_from(chain_now.as_ref(), x);
        if self.engagement != Engagement::Approach
            || self.plan.first().is_none_or(|e| e.regions.len() < 2)
        {
            return (current, chain_now);
        }
        let mut best = (current, self.plan[0].choice, chain_now);
        let closing = self.closing;
        // Only alternatives inside every region a pending until keeps (few specs have one).
        let keeps =
            if self.has_untils { self.keep_windows(&self.progress) } else { SmallVec::new() };
        for k in 0..self.plan[0].regions.len() {
            if k == best.1 {
                continue;
            }
            // The first event's own slack bounds the barrier from above: skip an alternative
            // that cannot beat the best without evaluating its whole chain.
            let e = &self.plan[0];
            let r = e.regions[k];
            let tau = self.plan.iter().map(|e| e.deadline).min().unwrap_or(e.deadline) - self.t;
            let dist = self.entry[r].signed_distance(self.centres[r], x);
            let arrive = (dist + self.regions[r].v_max * tau as f64) / closing;
            if (e.deadline - self.t) as f64 - arrive <= best.0
                || !keeps.iter().all(|w| guarantee::inside_keep(&self.world(), r, w, self.t))
            {
                continue;
            }
            self.plan[0].choice = k;
            let c = self.current_chain();
            let b = self.barrier_from(c.as_ref(), x);
            if b > best.0 {
                best = (b, k, c);
            }
        }
        self.plan[0].choice = best.1;
        (best.0, best.2)
    }

    /// One step: registers visits at `(agent, t)`, then corrects `u_rl`.
    ///
    /// `targets` holds one measured state per region, in table order. NaN or infinite inputs
    /// are errors, never propagated.
    pub fn filter(
        &mut self,
        agent: Vec2,
        u_rl: Vec2,
        targets: &[TargetState],
        t: i64,
    ) -> Result<Report> {
        let mut report = Report::default();
        self.filter_into(agent, u_rl, targets, t, &mut report)?;
        Ok(report)
    }

    /// [`filter`](Self::filter), writing the report into `out` and reusing its storage: the
    /// call for a simulator that steps millions of times. After an error `out` holds no
    /// meaningful report.
    pub fn filter_into(
        &mut self,
        agent: Vec2,
        u_rl: Vec2,
        targets: &[TargetState],
        t: i64,
        out: &mut Report,
    ) -> Result<()> {
        if !self.ready {
            return Err(Error::NotReset);
        }
        if t < self.t {
            return Err(Error::TimeWentBack { t, last: self.t });
        }
        // Every input finite is the rule, in the shield's frame (`crate::frame`) too: one
        // branch-free pass over the inputs as the frame holds them decides it (a sum is an
        // infinity or a NaN when one of its terms is), and only otherwise do the checks below
        // look for the first bad value, to name it. A sum of finite values that overflows
        // sends the step down the checks too, which find nothing and go on as here.
        self.check_count(targets.len())?;
        let frame = self.frame;
        let mut x = frame.point(agent);
        let mut u = frame.vector(u_rl);
        // NaN from the start when some region has an envelope: the checks below then also
        // look at where the regions are.
        let mut sum = self.poison + x.x + x.y + u.x + u.y;
        for (c, s) in self.centres.iter_mut().zip(targets) {
            *c = frame.point(s.position);
            sum += c.x + c.y + s.velocity.x + s.velocity.y;
        }
        if !sum.is_finite() {
            check_vec("agent position", agent)?;
            check_vec("action", u_rl)?;
            for s in targets {
                check_vec("target velocity", s.velocity)?;
                check_vec("target position", s.position)?;
            }
            // Finite as given: an action too long for the frame is shortened first (`tame`),
            // and positions the frame cannot hold (near the largest number, the origin across
            // zero from them) are refused.
            u = frame.vector(tame(u_rl, self.given.0.u_max));
            x = frame.point(agent);
            let local = self.centres.iter().fold(x.x + x.y + u.x + u.y, |z, c| z + c.x + c.y);
            if !local.is_finite() {
                return Err(Error::NonFinite {
                    what: "position in the shield's frame",
                    value: local,
                });
            }
            if self.enveloped() {
                self.check_envelopes(targets.iter().map(|s| s.position), t)?;
            }
        }
        self.update_zones();
        if self.config.mode == Mode::CbfQp {
            for (v, s) in self.velocities.iter_mut().zip(targets) {
                *v = frame.vector(s.velocity);
            }
        }
        self.t = t;
        if let Some(a) = &self.avoid {
            let base = a.base_from_aim(&self.centres, x);
            if let Some(a) = &mut self.avoid {
                a.zones.base = base;
            }
        }
        out.hits.clear();
        if self.lean {
            if let Some(step) = self.lean_step(x, u) {
                #[cfg(debug_assertions)]
                let general = self.clone();
                if let Some(e) = self.plan.first_mut() {
                    e.choice = step.choice;
                }
                self.engagement = Engagement::Approach;
                self.write_report(out, u_rl, step.action, step.barrier, 0.0, step.feasible);
                #[cfg(debug_assertions)]
                general.check_lean((x, u, u_rl, t), out, self);
                return Ok(());
            }
            if let Some((step, hit)) = self.lean_engaged(x, u) {
                #[cfg(debug_assertions)]
                let general = self.clone();
                if self.engagement == Engagement::Approach {
                    self.engagement = Engagement::Waiting;
                }
                out.hits.extend(hit);
                self.write_report(out, u_rl, step.action, step.barrier, 0.0, step.feasible);
                #[cfg(debug_assertions)]
                general.check_lean((x, u, u_rl, t), out, self);
                return Ok(());
            }
        }
        self.general_step(x, u, u_rl, t, out)
    }

    /// Builds with debug assertions: the general path from the state before the common step
    /// (`self`) gives the same report and state, to the bit, as the common step did.
    #[cfg(debug_assertions)]
    fn check_lean(
        mut self,
        (x, u, u_rl, t): (Vec2, Vec2, Vec2, i64),
        lean: &Report,
        after: &Shield,
    ) {
        // The common step leaves the route state alone: it requires that there is none.
        assert!(self.avoid.is_none() && after.avoid.is_none());
        let mut report = Report::default();
        let done = self.general_step(x, u, u_rl, t, &mut report);
        assert!(done.is_ok(), "the general step failed where the common step did not: {done:?}");
        let bits = |r: &Report| {
            (
                [r.action.x, r.action.y, r.u_cbf.x, r.u_cbf.y, r.barrier, r.slack]
                    .map(f64::to_bits),
                r.intervened,
                r.feasible,
                r.event,
                r.hits.clone(),
            )
        };
        assert_eq!(bits(&report), bits(lean), "the common step differs from the general one");
        assert_eq!(self.plan, after.plan);
        assert_eq!(self.engagement, after.engagement);
        assert_eq!(self.progress, after.progress);
    }

    /// The step's general path, after the inputs are checked and the centres set: registers
    /// visits, chooses the alternative, and filters the action. `x` and `u` are the agent and
    /// the learner's action in the frame, `u_rl` the action as given.
    #[inline(always)]
    fn general_step(
        &mut self,
        x: Vec2,
        u: Vec2,
        u_rl: Vec2,
        t: i64,
        out: &mut Report,
    ) -> Result<()> {
        self.register(x, t, &mut out.hits);
        let (barrier, chain_now) = self.choose_alternative(x);
        let (action, slack, feasible) = match self.config.mode {
            Mode::None => (u, 0.0, true),
            Mode::Exact => self.exact(x, tame(u, self.config.u_max), chain_now.as_ref()),
            Mode::CbfQp => {
                self.cbf_qp(x, tame(u, self.config.u_max), &self.velocities, chain_now.as_ref())?
            }
        };
        if let Some(a) = &mut self.avoid {
            // The octagons' centres now, in the storage of the last step's.
            let mut then = a.aimed.take().map(|(_, v)| v).unwrap_or_default();
            then.clear();
            then.extend(a.regions.iter().map(|&r| self.centres[r]));
            a.aimed = Some((x + action, then));
        }
        self.write_report(out, u_rl, action, barrier, slack, feasible);
        Ok(())
    }

    /// Fills `out` (but its hits) for a step that executes `action` against the learner's
    /// `u_rl`, with the plan's first event as it now stands.
    #[inline(always)]
    fn write_report(
        &self,
        out: &mut Report,
        u_rl: Vec2,
        action: Vec2,
        barrier: f64,
        slack: f64,
        feasible: bool,
    ) {
        // `action` is in the frame; without a shield the learner's action passes as given.
        let action =
            if self.config.mode == Mode::None { u_rl } else { self.frame.caller_vector(action) };
        let u_cbf = action - u_rl;
        out.event = self.plan.first().map(|e| EventInfo {
            task: e.task,
            region: e.region(),
            release: e.release,
            deadline: e.deadline,
            engagement: self.engagement,
        });
        out.action = action;
        out.u_cbf = u_cbf;
        out.barrier = barrier;
        out.slack = slack;
        let tiny = 1e-12 * self.given.0.u_max;
        out.intervened = u_cbf.norm_squared() > tiny * tiny;
        out.feasible = feasible;
    }

    /// Regions the agent must be in (`true`) or out of (`false`) at time `t`.
    pub(crate) fn keep_constraints(&self, t: i64) -> impl Iterator<Item = (usize, bool)> + '_ {
        self.tasks.iter().zip(&self.progress).filter_map(move |(task, p)| match task.kind {
            // Staying inside is a held visit (`task_events`), kept by the hold. A region to
            // avoid is kept out from the start, not only from its window's opening: an agent
            // let in before it opens might not get out in time (docs/exact-shield.md). Regions
            // the barrier routes around are avoided for the whole episode.
            TaskKind::Invariant { region, inside: false, to, .. }
                if self.avoid.is_some() || t <= to =>
            {
                Some((region, false))
            }
            TaskKind::Until { keep, .. } if *p == (Progress::Visit { done: false }) => {
                Some((keep, true))
            }
            _ => None,
        })
    }
}
