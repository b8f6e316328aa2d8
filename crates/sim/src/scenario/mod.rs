//! Scenarios: the TOML format (`file.rs`), validation section by section with file, line and
//! reason in every error (`validate.rs`), the built-in presets, and target motion.

pub mod file;
mod motion;
mod validate;

use std::ops::Range;
use std::path::Path;

use shield::{Region, Vec2};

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
    /// Where `agent.start` is written, `FILE:LINE:COLUMN` (or `<preset NAME>:...`), for errors
    /// about the starts it draws.
    pub start_at: String,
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

/// The text being read and its name, for errors that point into it.
struct Ctx<'a> {
    origin: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, message: impl Into<String>) -> ScenarioError {
        let (line, column) = stl::line_column(self.text, span.start);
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
        validate::scenario(file, &ctx, default_name)
    }

    /// The same scenario with other shield parameters (`[shield]`); the bounds `u_max` and
    /// `d_max` stay the scenario's. Refused as the shield would refuse them, when the exact
    /// shield's proof does not cover the scenario with them and a proven guarantee is asked
    /// for, and when a fixed start fails the loader's check with them (`StartRefused`).
    pub fn with_shield(&self, config: shield::Config) -> Result<Scenario, shield::Error> {
        let config = shield::Config {
            u_max: self.u_max,
            d_max: self.d_max,
            origin: self.shield.origin,
            ..config
        };
        config.validate_for(&self.regions())?;
        let floor = self.margin_floor();
        if config.margin < floor {
            return Err(shield::Error::InvalidParameter {
                parameter: shield::Parameter::Margin,
                what: "margin".into(),
                reason: format!(
                    "{} m is below the rounding floor {} m of this scenario's world \
                     (docs/exact-shield.md, \"Numerics\")",
                    shield::Short(config.margin),
                    shield::Short(floor)
                ),
            });
        }
        let regions = self.regions();
        let mut probe = exact_probe(&self.spec, &regions, config)?;
        let centres = self.starts();
        let limitations = probe.assess(&centres, 0)?;
        if config.guarantee == shield::Guarantee::Proven && !limitations.is_empty() {
            return Err(shield::Error::Unproven { limitations });
        }
        // A fixed start is held to the loader's check with the new parameters.
        if let Start::Fixed(p) = self.start {
            validate::fixed_start(&mut probe, p, &centres, config.guarantee).map_err(|why| {
                shield::Error::StartRefused {
                    reason: format!("{why} ({}: agent.start)", self.start_at),
                }
            })?;
        }
        Ok(Scenario { shield: config, limitations, ..self.clone() })
    }

    /// The same scenario in a world that fights back (`crate::adversary`): the disturbance
    /// and every target's moves chosen after the shield has acted, each the worst of several
    /// candidates for the state it leads to, every target at its `v_max` from where it starts,
    /// with feints in three of four episodes (phases of baiting the shield with its best
    /// move). What the exact shield claims holds in this world too; the `--world adversarial` of
    /// `shieldsim rollout`.
    pub fn adversarial(&self) -> Scenario {
        let mut sc = self.clone();
        sc.name = format!("{} (adversarial world)", self.name);
        sc.disturbance = Disturbance::Adversarial;
        for t in &mut sc.targets {
            t.motion = Motion::Adversarial { start: t.motion.position(0), speed: t.region.v_max };
        }
        sc
    }

    /// The least margin the exact shield may take in this scenario's world over its horizon
    /// ([`shield::margin_floor`]): the loader refuses a smaller one, and takes twice it by
    /// default.
    pub fn margin_floor(&self) -> f64 {
        let world = validate::World { min: self.world_min, max: self.world_max };
        world.margin_floor(&self.shield, self.horizon)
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
