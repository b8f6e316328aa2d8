//! The scenario file format: TOML, every key known (unknown keys are errors).

use serde::{Deserialize, Deserializer, de::Error as _};
use toml::Spanned;

/// `[x, y]`: exactly two numbers. (serde's fixed-size arrays would silently drop a third
/// coordinate in some tables and refuse it in others.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point(pub [f64; 2]);

impl<'de> Deserialize<'de> for Point {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Point, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        match v[..] {
            [x, y] => Ok(Point([x, y])),
            _ => Err(D::Error::invalid_length(v.len(), &"two coordinates [x, y]")),
        }
    }
}

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name shown in summaries (default: the file name).
    pub name: Option<String>,
    /// Steps per episode.
    pub horizon: Spanned<u32>,
    /// The STL task.
    pub spec: Spanned<String>,
    /// World bounds.
    pub world: Spanned<WorldFile>,
    /// The agent.
    pub agent: AgentFile,
    /// The disturbance model (default: uniform in the disc `|d| <= d_max`).
    #[serde(default)]
    pub disturbance: DisturbanceTable,
    /// The learner's reward.
    pub reward: RewardFile,
    /// Regions the spec names, as moving targets.
    pub targets: Spanned<Vec<TargetFile>>,
    /// Shield parameters (default: the shield's defaults).
    pub shield: Option<Spanned<ShieldFile>>,
}

/// `[shield]`: every key optional, each defaulting to `shield::Config::new`'s value.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShieldFile {
    /// Class-K gain of the CBF-QP's condition (per step).
    pub gamma: Option<Spanned<f64>>,
    /// Slack weight `K` of the CBF-QP.
    pub k_slack: Option<Spanned<f64>>,
    /// Margin (m) the exact shield takes off every disc.
    pub margin: Option<Spanned<f64>>,
    /// Margin (m) the CBF-QP keeps inside its regions.
    pub qp_margin: Option<Spanned<f64>>,
    /// What the exact shield must prove: `"proven"` (default) or `"best-effort"`.
    pub guarantee: Option<Spanned<String>>,
}

/// `[world]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// Lower corner.
    pub min: Point,
    /// Upper corner.
    pub max: Point,
}

/// `[agent]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentFile {
    /// Input bound (m per step).
    pub u_max: Spanned<f64>,
    /// Disturbance bound (m per step).
    pub d_max: Spanned<f64>,
    /// Where episodes start.
    pub start: Spanned<StartFile>,
}

/// `agent.start`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum StartFile {
    /// Always the same position.
    Fixed {
        /// The position.
        position: Point,
    },
    /// Uniform draws, redrawn until the shield finds a feasible plan (paper Def. 2).
    Sample {
        /// Draw within `radius` of this target's start (default: anywhere in the world).
        around: Option<String>,
        /// Radius (m) around the target.
        #[serde(default = "default_radius")]
        radius: f64,
        /// Draws before giving up.
        #[serde(default = "default_draws")]
        max_draws: usize,
    },
}

fn default_radius() -> f64 {
    3.0
}

fn default_draws() -> usize {
    1000
}

/// `[disturbance]`: a table with its `type` and nothing else. (A table tagged by `type` onto
/// an enum of unit variants would ignore unknown keys, so the table is a struct of its own.)
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceTable {
    /// The model.
    #[serde(rename = "type")]
    pub kind: DisturbanceFile,
}

/// The disturbance model, `[disturbance] type`.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceFile {
    /// Uniform in the disc `|d| <= d_max`.
    #[default]
    UniformDisc,
    /// Always on the disc's edge, in a uniform direction (the worst magnitude).
    Boundary,
    /// No disturbance.
    None,
    /// Exactly `d_max` long, chosen after the shield has acted: the worst of many directions
    /// for the state it leads to (`sim::adversary`), for testing the exact shield's claim.
    Adversarial,
}

impl std::fmt::Display for DisturbanceFile {
    /// Its name in a scenario file.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DisturbanceFile::UniformDisc => "uniform_disc",
            DisturbanceFile::Boundary => "boundary",
            DisturbanceFile::None => "none",
            DisturbanceFile::Adversarial => "adversarial",
        })
    }
}

/// `[reward]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardFile {
    /// The goal region.
    pub goal: Spanned<GoalFile>,
    /// Reward per step inside the goal (default 1).
    #[serde(default = "one")]
    pub inside: Spanned<f64>,
    /// Penalty per metre from the goal's edge, per step outside (default 0.01).
    #[serde(default = "hundredth")]
    pub distance_weight: Spanned<f64>,
}

fn one() -> Spanned<f64> {
    Spanned::new(0..0, 1.0)
}

fn hundredth() -> Spanned<f64> {
    Spanned::new(0..0, 0.01)
}

/// `reward.goal`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalFile {
    /// Centre.
    pub centre: Point,
    /// Radius.
    pub radius: f64,
}

/// `[[targets]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetFile {
    /// The region's name in the spec.
    pub name: Spanned<String>,
    /// Its shape.
    pub shape: ShapeFile,
    /// Speed bound the shield relies on (m per step).
    pub v_max: Spanned<f64>,
    /// How it moves (unknown to the shield).
    pub motion: Spanned<MotionFile>,
    /// Where its centre stays, known to the shield (`None`: anywhere its speed takes it).
    #[serde(default)]
    pub envelope: Option<Spanned<EnvelopeFile>>,
}

/// `targets.envelope`: a convex set the centre never leaves.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum EnvelopeFile {
    /// A road: the segment between two points.
    Segment {
        /// One end.
        from: Point,
        /// The other end.
        to: Point,
    },
    /// A zone: an axis-aligned box.
    Box {
        /// Lower-left corner.
        min: Point,
        /// Upper-right corner.
        max: Point,
    },
    /// A zone: a convex polygon, its points in order.
    Polygon {
        /// Its vertices.
        points: Vec<Point>,
    },
}

/// `targets.shape`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeFile {
    /// A disc.
    Disc {
        /// Radius (m).
        radius: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Half width and half height (m).
        half: Point,
    },
}

/// `targets.motion`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionFile {
    /// Does not move.
    Static {
        /// Where it is.
        position: Point,
    },
    /// Back and forth between two points, starting at `from`.
    Shuttle {
        /// Start and one end.
        from: Point,
        /// The other end.
        to: Point,
        /// Speed (m per step).
        speed: f64,
    },
    /// Around a circle, counter-clockwise.
    Circle {
        /// Centre of the circle.
        centre: Point,
        /// Radius of the circle (m).
        radius: f64,
        /// Speed along the circle (m per step).
        speed: f64,
        /// Starting angle (radians, 0 = +x).
        #[serde(default)]
        phase: f64,
    },
    /// Constant speed, heading perturbed each step by a uniform turn in `[-turn, turn]`,
    /// reflecting at the world's bounds.
    RandomWalk {
        /// Start position.
        start: Point,
        /// Speed (m per step).
        speed: f64,
        /// Largest turn per step (radians).
        turn: f64,
    },
    /// Away from the agent at full speed, held inside the world.
    Flee {
        /// Start position.
        start: Point,
        /// Speed (m per step).
        speed: f64,
    },
    /// Toward the agent at full speed, held inside the world.
    Pursue {
        /// Start position.
        start: Point,
        /// Speed (m per step).
        speed: f64,
    },
    /// Chosen after the shield has acted, each step the worst of several moves at full speed
    /// for the state they lead to (`sim::adversary`), held inside the world: for testing the
    /// exact shield's claim.
    Adversarial {
        /// Start position.
        start: Point,
        /// Speed (m per step).
        speed: f64,
    },
}
