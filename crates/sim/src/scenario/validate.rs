//! From a parsed scenario file to a [`Scenario`], one section of the file at a time (world,
//! agent, horizon, targets, spec, shield, guarantee, start, reward). Every error points at the
//! value it is about, with its line and column; the shield's parameters are checked by the
//! shield itself ([`shield::Config::validate_for`]), which names the one that failed, and only
//! mapping that name to its place in the file happens here.

use std::ops::Range;

use shield::{Region, Shape, Vec2};

use super::file::{self, ScenarioFile};
use super::{
    Ctx, MAX_HORIZON, Motion, Reward, Scenario, ScenarioError, Start, Target, exact_probe,
    spec_offset, v,
};

/// The world's bounds, checked to be finite with `min < max` on both axes.
#[derive(Debug, Clone, Copy)]
pub(super) struct World {
    pub(super) min: Vec2,
    pub(super) max: Vec2,
}

impl World {
    fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// The largest coordinate magnitude an agent of `config` reaches in `horizon` steps from
    /// the world.
    fn coordinates(&self, config: &shield::Config, horizon: u32) -> f64 {
        let travel = (config.u_max + config.d_max) * f64::from(horizon);
        self.min.abs().max().max(self.max.abs().max()) + travel
    }

    /// [`shield::margin_floor_in`] for this world and `horizon`.
    pub(super) fn margin_floor(&self, config: &shield::Config, horizon: u32) -> f64 {
        let (u, d, h) = (config.u_max, config.d_max, f64::from(horizon));
        shield::margin_floor_in(u, d, (self.min, self.max), h)
    }

    /// `[x0, x1] x [y0, y1]`, for messages.
    fn describe(&self) -> String {
        format!("[{}, {}] x [{}, {}]", self.min.x, self.max.x, self.min.y, self.max.y)
    }
}

fn finite(p: Vec2) -> bool {
    p.x.is_finite() && p.y.is_finite()
}

/// The whole file, section by section, in the order a reader meets the errors.
pub(super) fn scenario(
    f: ScenarioFile,
    ctx: &Ctx<'_>,
    default_name: &str,
) -> Result<Scenario, ScenarioError> {
    let world = world(&f, ctx)?;
    let defaults = agent(&f, ctx)?;
    let horizon = horizon(&f, ctx)?;
    let targets = targets(&f, ctx, &world, &defaults)?;
    let regions: Vec<Region> = targets.iter().map(|t| t.region.clone()).collect();
    let (spec_text, spec) = spec(&f, ctx, &regions)?;
    let config = shield_table(&f, ctx, &regions, defaults, &world, horizon)?;
    let centres: Vec<Vec2> = targets.iter().map(|t| t.motion.position(0)).collect();
    let (probe, limitations) = guarantee(&f, ctx, &spec, &regions, config, &centres)?;
    if u64::from(horizon) < spec.horizon() {
        return Err(ctx.err(
            f.horizon.span(),
            format!(
                "horizon = {horizon} steps is shorter than the spec's horizon {} (its verdict at \
                 t = 0 needs that many)",
                spec.horizon()
            ),
        ));
    }
    let start = start(&f, ctx, &world, &targets, (probe, config.guarantee), &centres)?;
    let reward = reward(&f, ctx)?;
    let (line, column) = stl::line_column(ctx.text, f.agent.start.span().start);
    Ok(Scenario {
        start_at: format!("{}:{line}:{column}", ctx.origin),
        name: f.name.clone().unwrap_or_else(|| default_name.to_owned()),
        horizon,
        spec_text,
        spec,
        world_min: world.min,
        world_max: world.max,
        u_max: config.u_max,
        d_max: config.d_max,
        disturbance: f.disturbance.kind,
        start,
        reward,
        targets,
        shield: config,
        limitations,
    })
}

/// `[world]`.
fn world(f: &ScenarioFile, ctx: &Ctx<'_>) -> Result<World, ScenarioError> {
    let w = f.world.get_ref();
    let world = World { min: v(w.min), max: v(w.max) };
    if !(finite(world.min)
        && finite(world.max)
        && world.min.x < world.max.x
        && world.min.y < world.max.y)
    {
        return Err(ctx.err(
            f.world.span(),
            format!("empty world: min {:?} must be below max {:?} on both axes", w.min.0, w.max.0),
        ));
    }
    if !finite(world.max - world.min) {
        return Err(ctx.err(
            f.world.span(),
            format!(
                "world: min {:?} to max {:?} is wider than floating point can measure",
                w.min.0, w.max.0
            ),
        ));
    }
    Ok(world)
}

/// `[agent]`'s bounds `u_max` and `d_max`, as the shield checks them: the shield's default
/// configuration for them, which `[shield]` may change.
fn agent(f: &ScenarioFile, ctx: &Ctx<'_>) -> Result<shield::Config, ScenarioError> {
    let config = shield::Config::new(*f.agent.u_max.get_ref(), *f.agent.d_max.get_ref());
    config.validate().map_err(|e| {
        let span = match e {
            shield::Error::InvalidParameter { parameter: shield::Parameter::DMax, .. } => {
                f.agent.d_max.span()
            }
            _ => f.agent.u_max.span(),
        };
        ctx.err(span, format!("agent: {e}"))
    })?;
    Ok(config)
}

/// `horizon`, in steps.
fn horizon(f: &ScenarioFile, ctx: &Ctx<'_>) -> Result<u32, ScenarioError> {
    let horizon = *f.horizon.get_ref();
    if !(1..=MAX_HORIZON).contains(&horizon) {
        return Err(ctx.err(
            f.horizon.span(),
            format!("horizon = {horizon} steps must be in [1, {MAX_HORIZON}]"),
        ));
    }
    Ok(horizon)
}

/// `[[targets]]`: names, shapes and speeds (checked by the shield against the agent's bounds
/// in `config`), and motions, each inside the world and within its `v_max`.
fn targets(
    f: &ScenarioFile,
    ctx: &Ctx<'_>,
    world: &World,
    config: &shield::Config,
) -> Result<Vec<Target>, ScenarioError> {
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
        let envelope = t.envelope.as_ref().map(|e| envelope(e, ctx, world, name)).transpose()?;
        let region = Region { name: name.clone(), shape, v_max: *t.v_max.get_ref(), envelope };
        // The shield's own checks (shape, speed against the agent's), placed in the file.
        config.check_regions(std::slice::from_ref(&region)).map_err(|e| match e {
            shield::Error::InvalidParameter { parameter, reason, .. } => {
                let span = match parameter {
                    shield::Parameter::Speed(_) => t.v_max.span(),
                    _ => t.name.span(),
                };
                ctx.err(span, format!("target '{name}': {reason}"))
            }
            e => ctx.err(t.name.span(), format!("target '{name}': {e}")),
        })?;
        let v_max = region.v_max;
        let motion = Motion::from_file(t.motion.get_ref())
            .map_err(|m| ctx.err(t.motion.span(), format!("target '{name}': {m}")))?;
        if let Some(p) = motion.extremes().into_iter().find(|&p| !world.contains(p)) {
            return Err(ctx.err(
                t.motion.span(),
                format!(
                    "target '{name}' would be at ({}, {}), outside the world {}",
                    p.x,
                    p.y,
                    world.describe()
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
        if let (Some(e), Some(span)) = (&region.envelope, t.envelope.as_ref().map(|e| e.span())) {
            // A few ulps of its coordinates: a shuttle's far end, recomputed along the road,
            // may round off it.
            let tol = 4.0 * shield::ulp(e.extent());
            if let Some(why) = motion.leaves(e, tol) {
                return Err(ctx.err(
                    span,
                    format!(
                        "target '{name}': its motion ({motion}) {why}, outside its envelope ({e})"
                    ),
                ));
            }
        }
        targets.push(Target { region, motion });
    }
    Ok(targets)
}

/// `targets.envelope`: a usable convex set inside the world.
fn envelope(
    e: &toml::Spanned<file::EnvelopeFile>,
    ctx: &Ctx<'_>,
    world: &World,
    name: &str,
) -> Result<shield::Envelope, ScenarioError> {
    let out = match e.get_ref() {
        file::EnvelopeFile::Segment { from, to } => {
            shield::Envelope::Segment { from: v(*from), to: v(*to) }
        }
        file::EnvelopeFile::Box { min, max } => {
            shield::Envelope::Box { min: v(*min), max: v(*max) }
        }
        file::EnvelopeFile::Polygon { points } => {
            shield::Envelope::Polygon { points: points.iter().map(|&p| v(p)).collect() }
        }
    };
    if let Some(why) = out.problem() {
        return Err(ctx.err(e.span(), format!("target '{name}': envelope ({}): {why}", out.kind())));
    }
    if let Some(p) = out.vertices().into_iter().find(|&p| !world.contains(p)) {
        return Err(ctx.err(
            e.span(),
            format!(
                "target '{name}': envelope ({}) reaches ({}, {}), outside the world {}",
                out.kind(),
                p.x,
                p.y,
                world.describe()
            ),
        ));
    }
    Ok(out)
}

/// `spec`: parsed, and compiled against the targets (a spec outside the shield's fragment, or
/// naming a region that is not a target, is refused here). Errors point into the spec's text
/// inside the file, with the offending part underlined.
fn spec(
    f: &ScenarioFile,
    ctx: &Ctx<'_>,
    regions: &[Region],
) -> Result<(String, stl::Formula), ScenarioError> {
    let spec_text = f.spec.get_ref().clone();
    let spec_start = spec_offset(ctx.text, f.spec.span(), &spec_text);
    // Byte `i` of the spec's text, in the file.
    let spec_at = |i: usize| spec_start.map_or(f.spec.span().start, |s| s + i);
    let in_spec = |at: usize, message: String| {
        let (line, column) = stl::line_column(ctx.text, at);
        ScenarioError { origin: ctx.origin.to_owned(), line, column, message }
    };
    let spec = stl::parse(&spec_text).map_err(|e| {
        in_spec(spec_at(e.span.start), format!("spec: {e}\n{}", e.render(&spec_text)))
    })?;
    shield::compile(&spec, regions).map_err(|e| match e.span() {
        Some(span) => in_spec(
            spec_at(span.start),
            format!("spec: {e}\n{}", stl::render(&spec_text, span, &e.to_string())),
        ),
        None => in_spec(f.spec.span().start, format!("spec: {e}")),
    })?;
    Ok((spec_text, spec))
}

/// `[shield]`: the parameters given replace the defaults in `config`, and the shield checks
/// them; an error points at the parameter it names.
fn shield_table(
    f: &ScenarioFile,
    ctx: &Ctx<'_>,
    regions: &[Region],
    mut config: shield::Config,
    world: &World,
    horizon: u32,
) -> Result<shield::Config, ScenarioError> {
    // The shield's frame is centred on the world, and its margin covers the rounding of the
    // world's coordinates and distances (`shield::margin_floor`).
    config.origin = Some((world.min + world.max) / 2.0);
    let floor = world.margin_floor(&config, horizon);
    config.margin = config.margin.max(2.0 * floor);
    let Some(table) = &f.shield else { return Ok(config) };
    let p = table.get_ref();
    if let Some(g) = &p.guarantee {
        config.guarantee =
            g.get_ref().parse().map_err(|e: String| ctx.err(g.span(), format!("shield: {e}")))?;
    }
    let keys = [
        ("gamma", &p.gamma, &mut config.gamma),
        ("k_slack", &p.k_slack, &mut config.k_slack),
        ("margin", &p.margin, &mut config.margin),
        ("qp_margin", &p.qp_margin, &mut config.qp_margin),
    ];
    let mut spans: Vec<(&str, Range<usize>)> = Vec::new();
    for (key, given, slot) in keys {
        if let Some(value) = given {
            *slot = *value.get_ref();
            spans.push((key, value.span()));
        }
    }
    config.validate_for(regions).map_err(|e| {
        let span = match &e {
            shield::Error::InvalidParameter { what, .. } => {
                spans.iter().find(|(k, _)| k == what).map(|(_, s)| s.clone())
            }
            _ => None,
        };
        ctx.err(span.unwrap_or_else(|| table.span()), format!("shield: {e}"))
    })?;
    if let Some(m) = &p.margin
        && config.margin < floor
    {
        return Err(ctx.err(
            m.span(),
            format!(
                "shield: margin = {} m is below the rounding floor {} m of this world (its \
                 coordinates reach {} m, resolved to {} m, over {horizon} steps): raise it, or \
                 leave it out and the loader takes twice the floor",
                shield::Short(config.margin),
                shield::Short(floor),
                shield::Short(world.coordinates(&config, horizon)),
                shield::Short(shield::ulp(world.coordinates(&config, horizon)))
            ),
        ));
    }
    Ok(config)
}

/// The exact shield's proof (`docs/exact-shield.md`): the conditions the scenario breaks, with
/// the regions at their starts; refused unless the scenario asks for best effort. Returns the
/// shield that assessed it (a start is checked with it) and the conditions broken.
fn guarantee(
    f: &ScenarioFile,
    ctx: &Ctx<'_>,
    spec: &stl::Formula,
    regions: &[Region],
    config: shield::Config,
    centres: &[Vec2],
) -> Result<(shield::Shield, Vec<shield::Limitation>), ScenarioError> {
    let probe = exact_probe(spec, regions, config)
        .map_err(|e| ctx.err(f.spec.span(), format!("spec: {e}")))?;
    let limitations =
        probe.assess(centres, 0).map_err(|e| ctx.err(f.spec.span(), format!("spec: {e}")))?;
    if config.guarantee == shield::Guarantee::Proven && !limitations.is_empty() {
        let span = f
            .shield
            .as_ref()
            .and_then(|t| t.get_ref().guarantee.as_ref().map(toml::Spanned::span))
            .unwrap_or_else(|| f.spec.span());
        let e = shield::Error::Unproven { limitations };
        return Err(ctx.err(span, format!("spec: {e}")));
    }
    Ok((probe, limitations))
}

/// Whether an episode can begin at the fixed start `p` with the targets at `centres` (`probe`
/// the exact shield with the scenario's parameters, `guarantee` what the scenario asks for):
/// `Ok(proven)`, else why not. Every start
/// outside the regions to avoid runs under best effort; asking for a proof, it must also lie
/// inside every region an until keeps from the start, and the task be enforceable from it in
/// the worst case (a non-negative barrier, paper Def. 2).
pub(crate) fn fixed_start(
    probe: &mut shield::Shield,
    p: Vec2,
    centres: &[Vec2],
    guarantee: shield::Guarantee,
) -> Result<bool, String> {
    let b = probe.reset(p, centres, 0).map_err(|e| e.to_string())?;
    let at = format!("from ({}, {})", p.x, p.y);
    let best_effort = guarantee == shield::Guarantee::BestEffort;
    match probe.start_problem(p) {
        Some(why) if why.avoided || !best_effort => return Err(format!("{at}: {why}")),
        Some(_) => return Ok(false),
        None => {}
    }
    if b < 0.0 && !best_effort {
        return Err(format!(
            "{at} the task cannot be enforced: the shield's barrier there is {} < 0, so some \
             deadline is missed in the worst case (paper Def. 2). Move the start closer to the \
             first region, use a sampled start, or ask for guarantee = \"best-effort\"",
            shield::Short(b)
        ));
    }
    Ok(b >= 0.0 && probe.limitations().is_empty())
}

/// `agent.start`: a fixed start must lie in the world and pass [`fixed_start`]; a sampled one
/// needs a positive radius, at least one draw and, to sample around a target, a target of
/// that name.
fn start(
    f: &ScenarioFile,
    ctx: &Ctx<'_>,
    world: &World,
    targets: &[Target],
    (mut probe, guarantee): (shield::Shield, shield::Guarantee),
    centres: &[Vec2],
) -> Result<Start, ScenarioError> {
    let span = f.agent.start.span();
    match f.agent.start.get_ref() {
        file::StartFile::Fixed { position } => {
            let p = v(*position);
            if !(finite(p) && world.contains(p)) {
                return Err(ctx.err(
                    span,
                    format!(
                        "start: position ({}, {}) is not inside the world {}",
                        p.x,
                        p.y,
                        world.describe()
                    ),
                ));
            }
            fixed_start(&mut probe, p, centres, guarantee)
                .map_err(|why| ctx.err(span, format!("start: {why}")))?;
            Ok(Start::Fixed(p))
        }
        file::StartFile::Sample { around, radius, max_draws } => {
            if *max_draws == 0 || !(radius.is_finite() && *radius > 0.0) {
                return Err(
                    ctx.err(span, "start: radius must be positive and max_draws at least 1")
                );
            }
            let around = match around {
                None => None,
                Some(name) => {
                    let t = targets.iter().find(|t| &t.region.name == name).ok_or_else(|| {
                        ctx.err(span.clone(), format!("start: no target named '{name}'"))
                    })?;
                    Some((t.motion.position(0), *radius))
                }
            };
            Ok(Start::Sample { around, max_draws: *max_draws })
        }
    }
}

/// `[reward]`.
fn reward(f: &ScenarioFile, ctx: &Ctx<'_>) -> Result<Reward, ScenarioError> {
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
    Ok(Reward {
        centre: v(g.centre),
        radius: g.radius,
        inside: *f.reward.inside.get_ref(),
        distance_weight: *f.reward.distance_weight.get_ref(),
    })
}
