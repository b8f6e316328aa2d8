//! Scenarios: the TOML format (`file.rs`), validation with file/line/reason errors, the
//! built-in presets, and target motion.

pub mod file;
mod motion;

use std::ops::Range;
use std::path::Path;

use shield::{Region, Shape, Vec2};

pub use file::{DisturbanceFile as Disturbance, ScenarioFile};
pub use motion::{Motion, MotionState};

/// The built-in presets, by name, with their TOML text (also shipped under `scenarios/`).
pub const PRESETS: [(&str, &str); 2] = [
    ("case1", include_str!("../../../../scenarios/case1.toml")),
    ("case2", include_str!("../../../../scenarios/case2.toml")),
];

/// A scenario that could not be read: where and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ScenarioError {
    /// The file (or `<preset NAME>`).
    pub origin: String,
    /// 1-based line; 0 when the error concerns the whole file (it could not be read).
    pub line: usize,
    /// 1-based column; 0 with `line`.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            0 => write!(f, "{}: {}", self.origin, self.message),
            line => write!(f, "{}:{line}:{}: {}", self.origin, self.column, self.message),
        }
    }
}

/// The longest episode a scenario may ask for, in steps. Every environment keeps its episode's
/// trajectory and the deterministic targets' tracks, a few dozen bytes per step.
pub const MAX_HORIZON: u32 = 1_000_000;

/// Where an episode starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// Always here.
    Fixed(Vec2),
    /// Uniform in a disc (or the world), redrawn until the shield finds a feasible plan.
    Sample {
        /// Centre and radius of the disc; `None` for the whole world.
        around: Option<(Vec2, f64)>,
        /// Draws before giving up.
        max_draws: usize,
    },
}

/// A moving target region.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The region the shield sees (name, shape, speed bound).
    pub region: Region,
    /// How it really moves.
    pub motion: Motion,
}

/// The goal of the learner's reward: `inside` per step in the disc, minus `distance_weight`
/// per metre from its edge, per step outside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reward {
    /// Goal centre.
    pub centre: Vec2,
    /// Goal radius.
    pub radius: f64,
    /// Reward per step inside.
    pub inside: f64,
    /// Penalty per metre outside.
    pub distance_weight: f64,
}

impl Reward {
    /// The reward for being at `x` after a step.
    #[inline]
    pub fn at(&self, x: Vec2) -> f64 {
        let d = (x - self.centre).norm() - self.radius;
        if d <= 0.0 { self.inside } else { -self.distance_weight * d }
    }
}

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// Steps per episode.
    pub horizon: u32,
    /// The spec's text.
    pub spec_text: String,
    /// The parsed spec.
    pub spec: stl::Formula,
    /// World lower corner.
    pub world_min: Vec2,
    /// World upper corner.
    pub world_max: Vec2,
    /// Input bound.
    pub u_max: f64,
    /// Disturbance bound.
    pub d_max: f64,
    /// Disturbance model.
    pub disturbance: Disturbance,
    /// Episode starts.
    pub start: Start,
    /// The reward.
    pub reward: Reward,
    /// The targets, in file order (the shield's region table).
    pub targets: Vec<Target>,
    /// The shield's parameters (`[shield]`); each run picks its own mode.
    pub shield: shield::Config,
    /// The conditions of the exact shield's proof the scenario breaks (empty unless it asks
    /// for best effort).
    pub limitations: Vec<shield::Limitation>,
}

fn v(p: file::Point) -> Vec2 {
    Vec2::new(p.0[0], p.0[1])
}

/// An exact shield of `config` that builds even where the proof does not cover the spec, to
/// assess it ([`shield::Shield::assess`]).
fn exact_probe(
    spec: &stl::Formula,
    regions: &[Region],
    config: shield::Config,
) -> Result<shield::Shield, shield::Error> {
    let config = shield::Config { guarantee: shield::Guarantee::BestEffort, ..config };
    shield::Shield::new(spec, regions.to_vec(), config.with_mode(shield::Mode::Exact))
}

/// 1-based line and column of byte `offset` in `text` ([`stl::line_column`]).
fn position(text: &str, offset: usize) -> (usize, usize) {
    stl::line_column(text, offset)
}

/// Where the spec's text starts in the file, given the span of its TOML string: after the
/// opening quote (three for a multi-line string, with the newline right after them). `None`
/// for a string with escapes, which does not map onto the file character by character: its
/// errors point at the value's start.
fn spec_offset(text: &str, span: Range<usize>, value: &str) -> Option<usize> {
    let raw = text.get(span.clone()).unwrap_or("");
    let open = if raw.starts_with("\"\"\"") || raw.starts_with("'''") {
        let rest = &raw[3..];
        3 + if rest.starts_with("\r\n") { 2 } else { usize::from(rest.starts_with('\n')) }
    } else {
        1
    };
    (raw.get(open..open + value.len()) == Some(value)).then_some(span.start + open)
}

struct Ctx<'a> {
    origin: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, message: impl Into<String>) -> ScenarioError {
        let (line, column) = position(self.text, span.start);
        ScenarioError { origin: self.origin.to_owned(), line, column, message: message.into() }
    }
}

impl Scenario {
    /// Values per observation ([`batch::observe`](crate::batch::observe)): the agent's `x, y`,
    /// then each target's `x, y, vx, vy`, then the time left.
    pub fn obs_dim(&self) -> usize {
        3 + 4 * self.targets.len()
    }

    /// A built-in preset by name (`case1`, `case2`).
    pub fn preset(name: &str) -> Option<Scenario> {
        Scenario::from_preset(name)?.ok()
    }

    /// A preset name or a file path.
    pub fn load(name_or_path: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_preset(name_or_path).unwrap_or_else(|| {
            let path = Path::new(name_or_path);
            if path.exists() {
                return Scenario::from_file(path);
            }
            let presets: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            Err(ScenarioError {
                origin: name_or_path.to_owned(),
                line: 0,
                column: 0,
                message: format!(
                    "no such file, and not a built-in preset ({})",
                    presets.join(", ")
                ),
            })
        })
    }

    fn from_preset(name: &str) -> Option<Result<Scenario, ScenarioError>> {
        let (n, text) = PRESETS.iter().find(|(n, _)| *n == name)?;
        Some(Scenario::from_toml(text, &format!("<preset {n}>"), n))
    }

    /// Reads and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Scenario, ScenarioError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            origin: origin.clone(),
            line: 0,
            column: 0,
            message: format!("cannot read the file: {e}"),
        })?;
        let stem =
            path.file_stem().map_or_else(|| origin.clone(), |s| s.to_string_lossy().into_owned());
        Scenario::from_toml(&text, &origin, &stem)
    }

    /// Parses and validates scenario text; `origin` names it in errors, `default_name` is used
    /// when the file has no `name`.
    pub fn from_toml(
        text: &str,
        origin: &str,
        default_name: &str,
    ) -> Result<Scenario, ScenarioError> {
        let ctx = Ctx { origin, text };
        let file: ScenarioFile = toml::from_str(text).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            ctx.err(span, e.message().trim().to_owned())
        })?;
        Scenario::validate(file, &ctx, default_name)
    }

    fn validate(
        f: ScenarioFile,
        ctx: &Ctx<'_>,
        default_name: &str,
    ) -> Result<Scenario, ScenarioError> {
        let world = f.world.get_ref();
        let (world_min, world_max) = (v(world.min), v(world.max));
        let finite = |p: Vec2| p.x.is_finite() && p.y.is_finite();
        if !(finite(world_min)
            && finite(world_max)
            && world_min.x < world_max.x
            && world_min.y < world_max.y)
        {
            return Err(ctx.err(
                f.world.span(),
                format!(
                    "empty world: min {:?} must be below max {:?} on both axes",
                    world.min.0, world.max.0
                ),
            ));
        }
        let (u_max, d_max) = (*f.agent.u_max.get_ref(), *f.agent.d_max.get_ref());
        if !(u_max.is_finite() && u_max > 0.0) {
            return Err(ctx.err(f.agent.u_max.span(), format!("u_max = {u_max} must be positive")));
        }
        if !(d_max.is_finite() && (0.0..u_max).contains(&d_max)) {
            return Err(ctx.err(
                f.agent.d_max.span(),
                format!("d_max = {d_max} must be in [0, u_max = {u_max})"),
            ));
        }
        let closing = u_max - d_max;
        let horizon = *f.horizon.get_ref();
        if !(1..=MAX_HORIZON).contains(&horizon) {
            return Err(ctx.err(
                f.horizon.span(),
                format!("horizon = {horizon} steps must be in [1, {MAX_HORIZON}]"),
            ));
        }
        let inside_world = |p: Vec2| {
            p.x >= world_min.x && p.x <= world_max.x && p.y >= world_min.y && p.y <= world_max.y
        };
        if f.targets.get_ref().is_empty() {
            return Err(ctx.err(f.targets.span(), "no targets: the spec needs regions to name"));
        }
        let mut targets: Vec<Target> = Vec::new();
        for t in f.targets.get_ref() {
            let name = t.name.get_ref();
            if targets.iter().any(|o| &o.region.name == name) {
                return Err(ctx.err(t.name.span(), format!("target '{name}' is defined twice")));
            }
            let shape = match t.shape {
                file::ShapeFile::Disc { radius } => Shape::Disc { radius },
                file::ShapeFile::Box { half } => Shape::Box { half: v(half) },
            };
            if !shape.is_valid() {
                return Err(ctx
                    .err(t.name.span(), format!("target '{name}': shape sizes must be positive")));
            }
            let v_max = *t.v_max.get_ref();
            if !(v_max.is_finite() && v_max >= 0.0) {
                return Err(ctx.err(
                    t.v_max.span(),
                    format!("target '{name}': v_max = {v_max} must be non-negative"),
                ));
            }
            if v_max >= closing {
                return Err(ctx.err(
                    t.v_max.span(),
                    format!(
                        "target '{name}' may move at {v_max} m/step, faster than the agent can follow \
                         (u_max - d_max = {closing}): it could never be reached or held"
                    ),
                ));
            }
            let motion = Motion::from_file(t.motion.get_ref())
                .map_err(|m| ctx.err(t.motion.span(), format!("target '{name}': {m}")))?;
            if let Some(p) = motion.extremes().into_iter().find(|&p| !inside_world(p)) {
                return Err(ctx.err(
                    t.motion.span(),
                    format!(
                        "target '{name}' would be at ({}, {}), outside the world [{}, {}] x [{}, {}]",
                        p.x, p.y, world_min.x, world_max.x, world_min.y, world_max.y
                    ),
                ));
            }
            if motion.speed() > v_max * (1.0 + 1e-12) {
                return Err(ctx.err(
                    t.motion.span(),
                    format!(
                        "target '{name}' moves at {} m/step, above its v_max = {v_max}",
                        motion.speed()
                    ),
                ));
            }
            targets.push(Target { region: Region { name: name.clone(), shape, v_max }, motion });
        }
        let spec_text = f.spec.get_ref().clone();
        // Byte `i` of the spec's text, in the file.
        let spec_start = spec_offset(ctx.text, f.spec.span(), &spec_text);
        let spec_at = |i: usize| spec_start.map_or(f.spec.span().start, |s| s + i);
        let spec = stl::parse(&spec_text).map_err(|e| {
            let (line, column) = position(ctx.text, spec_at(e.span.start));
            ScenarioError {
                origin: ctx.origin.to_owned(),
                line,
                column,
                message: format!("spec: {e}\n{}", e.render(&spec_text)),
            }
        })?;
        let regions: Vec<Region> = targets.iter().map(|t| t.region.clone()).collect();
        shield::compile(&spec, &regions).map_err(|e| {
            let at = e.span().map_or(f.spec.span().start, |s| spec_at(s.start));
            let (line, column) = position(ctx.text, at);
            let detail = e
                .span()
                .map(|_| {
                    format!(
                        "\n{}",
                        stl::render(&spec_text, e.span().unwrap_or_default(), &e.to_string())
                    )
                })
                .unwrap_or_default();
            ScenarioError {
                origin: ctx.origin.to_owned(),
                line,
                column,
                message: format!("spec: {e}{detail}"),
            }
        })?;
        let mut config = shield::Config::new(u_max, d_max);
        if let Some(table) = &f.shield {
            let p = table.get_ref();
            let keys = [
                ("gamma", &p.gamma, &mut config.gamma),
                ("k_slack", &p.k_slack, &mut config.k_slack),
                ("margin", &p.margin, &mut config.margin),
                ("qp_margin", &p.qp_margin, &mut config.qp_margin),
            ];
            if let Some(g) = &p.guarantee {
                config.guarantee = g
                    .get_ref()
                    .parse()
                    .map_err(|e: String| ctx.err(g.span(), format!("shield: {e}")))?;
            }
            let mut spans = Vec::new();
            for (key, given, slot) in keys {
                if let Some(value) = given {
                    *slot = *value.get_ref();
                    spans.push((key, value.span()));
                }
            }
            config.validate_for(&regions).map_err(|e| {
                let span = match &e {
                    shield::Error::InvalidParameter { what, .. } => {
                        spans.iter().find(|(k, _)| k == what).map(|(_, s)| s.clone())
                    }
                    _ => None,
                };
                ctx.err(span.unwrap_or_else(|| table.span()), format!("shield: {e}"))
            })?;
        }
        // The exact shield's proof (docs/exact-shield.md): the conditions the spec breaks are
        // refused here unless the scenario asks for best effort.
        let centres0: Vec<Vec2> = targets.iter().map(|t| t.motion.position(0)).collect();
        let guarantee_span = f
            .shield
            .as_ref()
            .and_then(|t| t.get_ref().guarantee.as_ref().map(toml::Spanned::span))
            .unwrap_or_else(|| f.spec.span());
        let probe = exact_probe(&spec, &regions, config)
            .map_err(|e| ctx.err(f.spec.span(), format!("spec: {e}")))?;
        let limitations =
            probe.assess(&centres0, 0).map_err(|e| ctx.err(f.spec.span(), format!("spec: {e}")))?;
        if config.guarantee == shield::Guarantee::Proven && !limitations.is_empty() {
            let e = shield::Error::Unproven { limitations };
            return Err(ctx.err(guarantee_span, format!("spec: {e}")));
        }
        if u64::from(horizon) < spec.horizon() {
            return Err(ctx.err(
                f.horizon.span(),
                format!("horizon = {horizon} steps is shorter than the spec's horizon {} (its verdict at t = 0 needs that many)", spec.horizon()),
            ));
        }
        let start = match f.agent.start.get_ref() {
            file::StartFile::Fixed { position } => {
                let p = v(*position);
                if !(finite(p) && inside_world(p)) {
                    return Err(ctx.err(
                        f.agent.start.span(),
                        format!(
                            "start: position ({}, {}) is not inside the world [{}, {}] x [{}, {}]",
                            p.x, p.y, world_min.x, world_max.x, world_min.y, world_max.y
                        ),
                    ));
                }
                // Paper Def. 2: the task must be enforceable from the start, in the worst case.
                let mut probe = probe.clone();
                let b = probe
                    .reset(p, &centres0, 0)
                    .map_err(|e| ctx.err(f.agent.start.span(), format!("start: {e}")))?;
                if let Some(why) = probe.start_problem(p) {
                    return Err(ctx.err(
                        f.agent.start.span(),
                        format!("start: from ({}, {}): {why}", p.x, p.y),
                    ));
                }
                if b < 0.0 {
                    return Err(ctx.err(
                        f.agent.start.span(),
                        format!(
                            "start: from ({}, {}) the task cannot be enforced: the shield's \
                             barrier there is {b:.3} < 0, so some deadline is missed in the worst \
                             case (paper Def. 2). Move the start closer to the first region, or \
                             use a sampled start",
                            p.x, p.y
                        ),
                    ));
                }
                Start::Fixed(p)
            }
            file::StartFile::Sample { around, radius, max_draws } => {
                if *max_draws == 0 || !(radius.is_finite() && *radius > 0.0) {
                    return Err(ctx.err(
                        f.agent.start.span(),
                        "start: radius must be positive and max_draws at least 1",
                    ));
                }
                let around = match around {
                    None => None,
                    Some(name) => {
                        let t =
                            targets.iter().find(|t| &t.region.name == name).ok_or_else(|| {
                                ctx.err(
                                    f.agent.start.span(),
                                    format!("start: no target named '{name}'"),
                                )
                            })?;
                        Some((t.motion.position(0), *radius))
                    }
                };
                Start::Sample { around, max_draws: *max_draws }
            }
        };
        let g = f.reward.goal.get_ref();
        if !(g.radius.is_finite() && g.radius > 0.0 && finite(v(g.centre))) {
            return Err(ctx.err(
                f.reward.goal.span(),
                "reward.goal: the radius must be positive and the centre finite",
            ));
        }
        for (key, value) in
            [("inside", &f.reward.inside), ("distance_weight", &f.reward.distance_weight)]
        {
            if !value.get_ref().is_finite() {
                return Err(ctx.err(
                    value.span(),
                    format!("reward.{key} = {} must be a finite number", value.get_ref()),
                ));
            }
        }
        Ok(Scenario {
            name: f.name.clone().unwrap_or_else(|| default_name.to_owned()),
            horizon,
            spec_text,
            spec,
            world_min,
            world_max,
            u_max,
            d_max,
            disturbance: f.disturbance.kind,
            start,
            reward: Reward {
                centre: v(g.centre),
                radius: g.radius,
                inside: *f.reward.inside.get_ref(),
                distance_weight: *f.reward.distance_weight.get_ref(),
            },
            targets,
            shield: config,
            limitations,
        })
    }

    /// The same scenario with other shield parameters (`[shield]`); the bounds `u_max` and
    /// `d_max` stay the scenario's. Refused as the shield would refuse them, and, asking for a
    /// proven guarantee, when the exact shield's proof does not cover the scenario with them.
    pub fn with_shield(&self, config: shield::Config) -> Result<Scenario, shield::Error> {
        let config = shield::Config { u_max: self.u_max, d_max: self.d_max, ..config };
        config.validate_for(&self.regions())?;
        let regions = self.regions();
        let limitations = exact_probe(&self.spec, &regions, config)?.assess(&self.starts(), 0)?;
        if config.guarantee == shield::Guarantee::Proven && !limitations.is_empty() {
            return Err(shield::Error::Unproven { limitations });
        }
        Ok(Scenario { shield: config, limitations, ..self.clone() })
    }

    /// Each target's centre at t = 0.
    pub fn starts(&self) -> Vec<Vec2> {
        self.targets.iter().map(|t| t.motion.position(0)).collect()
    }

    /// The shield's region table.
    pub fn regions(&self) -> Vec<Region> {
        self.targets.iter().map(|t| t.region.clone()).collect()
    }

    /// The target names, in table order.
    pub fn target_names(&self) -> Vec<&str> {
        self.targets.iter().map(|t| t.region.name.as_str()).collect()
    }
}
