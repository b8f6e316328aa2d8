//! MCAP logs of rollouts that Foxglove opens: the arena as `foxglove.SceneUpdate` (discs for
//! the regions and the goal, the agent and its track) and JSON channels for the agent, the
//! targets and the shield.
//!
//! Messages are JSON with JSON Schemas. Every episode is laid out after the previous one in log
//! time, one step per 100 ms. The writer is chunked: if a run is killed, the file stays readable
//! up to its last finished chunk by a streaming MCAP reader; an interrupted `shieldsim rollout`
//! (Ctrl-C) finishes the file properly.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use serde_json::{Value, json};
use shield::{Shape, Vec2};

use crate::env::StepRecord;
use crate::scenario::Scenario;

/// Why a log could not be written.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be created.
    #[error("{}: {error}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// The MCAP writer failed (writing to the file, most often).
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be encoded.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// Log time of one step.
pub const STEP_NS: u64 = 100_000_000;

/// Points of the agent's track in each `/scene` message: its last this many steps (the whole
/// episode for the presets). Every message carries its track, so a bound keeps a log of long
/// episodes linear in their length.
pub const TRACK_POINTS: usize = 300;

/// The channels and their schemas.
pub const TOPICS: [(&str, &str); 4] = [
    ("/scene", "foxglove.SceneUpdate"),
    ("/agent", "shieldsim.Agent"),
    ("/targets", "shieldsim.Targets"),
    ("/shield", "shieldsim.Shield"),
];

const SCENE_SCHEMA: &str = r##"{
  "title": "foxglove.SceneUpdate",
  "type": "object",
  "properties": {
    "deletions": { "type": "array", "items": { "type": "object" } },
    "entities": {
      "type": "array",
      "items": {
        "type": "object",
        "properties": {
          "timestamp": { "type": "object", "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } } },
          "frame_id": { "type": "string" },
          "id": { "type": "string" },
          "lifetime": { "type": "object", "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } } },
          "frame_locked": { "type": "boolean" },
          "metadata": { "type": "array", "items": { "type": "object" } },
          "arrows": { "type": "array", "items": { "type": "object" } },
          "cubes": { "type": "array", "items": { "type": "object" } },
          "spheres": { "type": "array", "items": { "type": "object" } },
          "cylinders": { "type": "array", "items": { "type": "object" } },
          "lines": { "type": "array", "items": { "type": "object" } },
          "triangles": { "type": "array", "items": { "type": "object" } },
          "texts": { "type": "array", "items": { "type": "object" } },
          "models": { "type": "array", "items": { "type": "object" } }
        }
      }
    }
  }
}"##;

const AGENT_SCHEMA: &str = r##"{
  "title": "shieldsim.Agent",
  "type": "object",
  "properties": {
    "episode": { "type": "integer" }, "t": { "type": "integer" },
    "x": { "type": "number" }, "y": { "type": "number" },
    "u_rl": { "type": "array", "items": { "type": "number" } },
    "action": { "type": "array", "items": { "type": "number" } },
    "u_cbf": { "type": "array", "items": { "type": "number" } }
  }
}"##;

const TARGETS_SCHEMA: &str = r##"{
  "title": "shieldsim.Targets",
  "type": "object",
  "properties": {
    "episode": { "type": "integer" }, "t": { "type": "integer" },
    "targets": { "type": "array", "items": { "type": "object", "properties": {
      "name": { "type": "string" }, "x": { "type": "number" }, "y": { "type": "number" } } } }
  }
}"##;

const SHIELD_SCHEMA: &str = r##"{
  "title": "shieldsim.Shield",
  "type": "object",
  "properties": {
    "episode": { "type": "integer" }, "t": { "type": "integer" },
    "barrier": { "type": ["number", "null"] }, "slack": { "type": "number" },
    "intervened": { "type": "boolean" }, "feasible": { "type": "boolean" },
    "event": { "type": ["object", "null"], "properties": {
      "task": { "type": "string" }, "region": { "type": "string" },
      "release": { "type": "integer" }, "deadline": { "type": "integer" },
      "engagement": { "type": "string" } } }
  }
}"##;

/// An MCAP file being written.
pub struct McapLog {
    writer: mcap::Writer<BufWriter<File>>,
    channels: [u16; 4],
    sequence: u32,
    episodes: u64,
    tasks: Vec<String>,
}

fn stamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn pose(p: Vec2, z: f64) -> Value {
    json!({ "position": { "x": p.x, "y": p.y, "z": z }, "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } })
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

/// A region as a flat cylinder (disc) or cube (box).
fn region_entity(id: &str, shape: &Shape, centre: Vec2, ns: u64, rgba: Value) -> Value {
    let (cylinders, cubes) = match *shape {
        Shape::Disc { radius } => (
            vec![
                json!({ "pose": pose(centre, 0.0), "size": { "x": 2.0 * radius, "y": 2.0 * radius, "z": 0.02 },
                         "bottom_scale": 1.0, "top_scale": 1.0, "color": rgba }),
            ],
            vec![],
        ),
        // A rounded box is drawn as its bounding box.
        Shape::Box { half } | Shape::Rounded { half, .. } => {
            let r = if let Shape::Rounded { radius, .. } = *shape { radius } else { 0.0 };
            (
                vec![],
                vec![
                    json!({ "pose": pose(centre, 0.0), "size": { "x": 2.0 * (half.x + r), "y": 2.0 * (half.y + r), "z": 0.02 }, "color": rgba }),
                ],
            )
        }
    };
    json!({ "timestamp": stamp(ns), "frame_id": "world", "id": id, "lifetime": stamp(0), "frame_locked": false,
            "metadata": [], "arrows": [], "cubes": cubes, "spheres": [], "cylinders": cylinders, "lines": [],
            "triangles": [], "texts": [], "models": [] })
}

impl McapLog {
    /// Creates the file and its channels.
    pub fn create(path: &Path, scenario: &Scenario) -> Result<McapLog, LogError> {
        let file = File::create(path)
            .map_err(|error| LogError::Create { path: path.to_owned(), error })?;
        let options = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("shieldsim ", env!("CARGO_PKG_VERSION")));
        let mut writer = options.create(BufWriter::new(file))?;
        let mut channels = [0u16; 4];
        let schemas = [SCENE_SCHEMA, AGENT_SCHEMA, TARGETS_SCHEMA, SHIELD_SCHEMA];
        for (k, ((topic, schema_name), schema)) in TOPICS.iter().zip(schemas).enumerate() {
            let sid = writer.add_schema(schema_name, "jsonschema", schema.as_bytes())?;
            let mut meta = BTreeMap::new();
            meta.insert("scenario".to_owned(), scenario.name.clone());
            channels[k] = writer.add_channel(sid, topic, "json", &meta)?;
        }
        let mut meta = BTreeMap::new();
        meta.insert("scenario".to_owned(), scenario.name.clone());
        meta.insert("spec".to_owned(), scenario.spec_text.clone());
        meta.insert("horizon".to_owned(), scenario.horizon.to_string());
        writer.write_metadata(&mcap::records::Metadata {
            name: "shieldsim".into(),
            metadata: meta,
        })?;
        let tasks = shield::compile(&scenario.spec, &scenario.regions())
            .map(|t| t.into_iter().map(|t| t.text).collect())
            .unwrap_or_default();
        Ok(McapLog { writer, channels, sequence: 0, episodes: 0, tasks })
    }

    fn write(&mut self, channel: usize, ns: u64, value: &Value) -> Result<(), LogError> {
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.writer.write_to_known_channel(&header, &serde_json::to_vec(value)?)?;
        Ok(())
    }

    /// Logs one episode: `records` (one per step) and the final agent position. Returns early,
    /// with the steps so far written, once `stop` is set (Ctrl-C).
    pub fn episode(
        &mut self,
        scenario: &Scenario,
        episode: u64,
        records: &[StepRecord],
        stop: &AtomicBool,
    ) -> Result<(), LogError> {
        let base = self.episodes * (u64::from(scenario.horizon) + 10) * STEP_NS;
        self.episodes += 1;
        let goal = &scenario.reward;
        let mut track: VecDeque<Value> = VecDeque::with_capacity(TRACK_POINTS.min(records.len()));
        for r in records {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let ns = base + u64::from(r.t) * STEP_NS;
            if track.len() == TRACK_POINTS {
                track.pop_front();
            }
            track.push_back(json!({ "x": r.agent.x, "y": r.agent.y, "z": 0.05 }));
            let mut entities = vec![region_entity(
                "goal",
                &Shape::Disc { radius: goal.radius },
                goal.centre,
                ns,
                colour(0.2, 0.8, 0.2, 0.35),
            )];
            for (t, &c) in scenario.targets.iter().zip(&r.centres) {
                let current = r
                    .report
                    .event
                    .is_some_and(|e| scenario.targets[e.region].region.name == t.region.name);
                let rgba =
                    if current { colour(1.0, 0.6, 0.1, 0.6) } else { colour(0.2, 0.4, 1.0, 0.5) };
                entities.push(region_entity(&t.region.name, &t.region.shape, c, ns, rgba));
            }
            let agent_colour = if r.report.intervened {
                colour(1.0, 0.1, 0.1, 1.0)
            } else {
                colour(0.9, 0.9, 0.9, 1.0)
            };
            entities.push(json!({ "timestamp": stamp(ns), "frame_id": "world", "id": "agent", "lifetime": stamp(0),
                "frame_locked": false, "metadata": [], "arrows": [], "cubes": [],
                "spheres": [{ "pose": pose(r.agent, 0.1), "size": { "x": 0.25, "y": 0.25, "z": 0.25 }, "color": agent_colour }],
                "cylinders": [], "triangles": [], "texts": [], "models": [],
                "lines": [{ "type": 0, "pose": pose(Vec2::zeros(), 0.0), "thickness": 0.03, "scale_invariant": false,
                            "points": track, "color": colour(1.0, 1.0, 0.3, 0.8), "colors": [], "indices": [] }] }));
            self.write(0, ns, &json!({ "deletions": [], "entities": entities }))?;
            let a = r.action;
            self.write(1, ns, &json!({ "episode": episode, "t": r.t, "x": r.agent.x, "y": r.agent.y,
                "u_rl": [r.u_rl.x, r.u_rl.y], "action": [a.x, a.y], "u_cbf": [r.report.u_cbf.x, r.report.u_cbf.y] }))?;
            let targets: Vec<Value> = scenario
                .targets
                .iter()
                .zip(&r.centres)
                .map(|(t, c)| json!({ "name": t.region.name, "x": c.x, "y": c.y }))
                .collect();
            self.write(2, ns, &json!({ "episode": episode, "t": r.t, "targets": targets }))?;
            let event = r.report.event.map(|e| json!({
                "task": self.tasks.get(e.task).cloned().unwrap_or_default(), "region": scenario.targets[e.region].region.name,
                "release": e.release, "deadline": e.deadline, "engagement": e.engagement.name() }));
            let barrier =
                if r.report.barrier.is_finite() { json!(r.report.barrier) } else { Value::Null };
            self.write(
                3,
                ns,
                &json!({ "episode": episode, "t": r.t, "barrier": barrier, "slack": r.report.slack,
                "intervened": r.report.intervened, "feasible": r.report.feasible, "event": event }),
            )?;
        }
        Ok(())
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<(), LogError> {
        self.writer.finish()?;
        Ok(())
    }
}
