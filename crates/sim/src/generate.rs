//! Random scenarios, for testing the shield's guarantee on the space users explore rather than
//! on the presets: worlds of several sizes, one to five regions (discs and boxes) with every
//! motion model (the adversarial `flee` and `pursue` included), specifications drawn from every
//! task kind, fixed and sampled starts, every disturbance model.
//!
//! A generated scenario is TOML text, read by the same loader as a user's file, so what the
//! loader refuses is refused here too; [`Generated::kinds`] says which task kinds it holds.

use std::fmt::Write as _;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// A task kind of the shield's fragment, as the generator draws them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// `F[a,b] R`.
    Reach,
    /// `F[a,b] G[0,c] R`.
    ReachHold,
    /// `G[a,b] F[0,d] R`.
    Periodic,
    /// `G[a,b] R`.
    KeepIn,
    /// `G[a,b] !R`.
    KeepOut,
    /// `R1 U[a,b] R2`.
    Until,
    /// A visit with alternatives, `(R1 | R2)`.
    Disjunction,
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 7] = [
        Kind::Reach,
        Kind::ReachHold,
        Kind::Periodic,
        Kind::KeepIn,
        Kind::KeepOut,
        Kind::Until,
        Kind::Disjunction,
    ];
}

/// A generated scenario.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The scenario file's text.
    pub toml: String,
    /// The task kinds its spec holds.
    pub kinds: Vec<Kind>,
    /// The harder variants it holds, by name (see [`FEATURES`]).
    pub features: Vec<&'static str>,
}

/// Variants of the task kinds that are easy to get wrong, named in [`Generated::features`].
pub const FEATURES: [&str; 6] = [
    "alternatives with a hold",
    "alternatives in an until",
    "a region to avoid whose window opens later",
    "a large disc to avoid",
    "a region kept to an envelope",
    "a region to avoid kept to an envelope",
];

#[derive(Debug, Clone, Copy)]
enum Shape {
    Disc(f64),
    Box(f64, f64),
}

impl Shape {
    /// Radius of the largest disc around the centre inside it.
    fn inner(self) -> f64 {
        match self {
            Shape::Disc(r) => r,
            Shape::Box(w, h) => w.min(h),
        }
    }

    /// Radius of the smallest disc around the centre holding it.
    fn outer(self) -> f64 {
        match self {
            Shape::Disc(r) => r,
            Shape::Box(w, h) => w.hypot(h),
        }
    }

    fn toml(self) -> String {
        match self {
            Shape::Disc(r) => format!("{{ type = \"disc\", radius = {r} }}"),
            Shape::Box(w, h) => format!("{{ type = \"box\", half = [{w}, {h}] }}"),
        }
    }
}

struct Region {
    name: String,
    shape: Shape,
    v_max: f64,
    motion: String,
    start: (f64, f64),
    /// Its `envelope = ...` line, if it has one.
    envelope: Option<String>,
}

struct Gen {
    rng: Pcg64Mcg,
    w: f64,
    h: f64,
    u_max: f64,
    d_max: f64,
    regions: Vec<Region>,
}

fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

impl Gen {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        r3(self.rng.random_range(lo..=hi))
    }

    fn chance(&mut self, p: f64) -> bool {
        self.rng.random::<f64>() < p
    }

    fn int(&mut self, lo: i64, hi: i64) -> i64 {
        self.rng.random_range(lo..=hi.max(lo))
    }

    fn closing(&self) -> f64 {
        self.u_max - self.d_max
    }

    /// Steps to cross the world at the worst-case closing speed.
    fn crossing(&self) -> f64 {
        self.w.hypot(self.h) / self.closing()
    }

    fn shape(&mut self, big: bool) -> Shape {
        let (lo, hi) = if big { (1.2, 2.5) } else { (0.3, 0.9) };
        if self.chance(0.5) {
            Shape::Disc(self.uniform(lo, hi))
        } else {
            Shape::Box(self.uniform(lo, hi), self.uniform(lo, hi))
        }
    }

    /// A point at least `room` from the world's edges.
    fn point(&mut self, room: f64) -> (f64, f64) {
        let room = room.min(self.w / 2.0 - 0.1).min(self.h / 2.0 - 0.1);
        (self.uniform(room, self.w - room), self.uniform(room, self.h - room))
    }

    /// A new region of `shape` moving at up to `v_max` (0: static), its motion kept in the
    /// world; the motion model is drawn from all of them.
    fn region(&mut self, shape: Shape, v_max: f64, at: Option<(f64, f64)>) -> usize {
        let name = format!("r{}", self.regions.len());
        let start = at.unwrap_or_else(|| self.point(1.0));
        let (x, y) = start;
        // Where it stays, for two in five moving regions: the road a shuttle runs on, a box
        // around a circle, a box or diamond zone around the start of the others.
        let enveloped = v_max > 0.0 && self.chance(0.4);
        let room = x.min(self.w - x).min(y).min(self.h - y);
        let mut envelope = None;
        let motion = if v_max == 0.0 {
            format!("{{ type = \"static\", position = [{x}, {y}] }}")
        } else {
            match self.int(0, 4) {
                0 => {
                    let (tx, ty) = self.point(1.0);
                    if enveloped {
                        envelope = Some(format!(
                            "{{ type = \"segment\", from = [{x}, {y}], to = [{tx}, {ty}] }}"
                        ));
                    }
                    format!(
                        "{{ type = \"shuttle\", from = [{x}, {y}], to = [{tx}, {ty}], speed = {v_max} }}"
                    )
                }
                1 if room > 0.2 => {
                    // A circle through the start, inside the world.
                    let rad = r3(self.uniform(0.05, 1.0).min(room / 2.0) - 0.001).max(0.01);
                    let cx = r3(x - rad);
                    if enveloped {
                        // Its bounding box, grown by what the world leaves.
                        let grow = self.uniform(0.0, 1.0);
                        let (lo, hi) = (cx - rad, cx + rad);
                        let (bl, br) = (r3((lo - grow).max(0.0)), r3((hi + grow).min(self.w)));
                        let (bb, bt) =
                            (r3((y - rad - grow).max(0.0)), r3((y + rad + grow).min(self.h)));
                        envelope = Some(format!(
                            "{{ type = \"box\", min = [{}, {}], max = [{}, {}] }}",
                            bl.min(lo),
                            bb.min(y - rad),
                            br.max(hi),
                            bt.max(y + rad)
                        ));
                    }
                    format!(
                        "{{ type = \"circle\", centre = [{cx}, {y}], radius = {rad}, speed = {v_max}, phase = 0.0 }}"
                    )
                }
                k => {
                    if enveloped && room > 0.05 {
                        let r = r3(self.uniform(0.3, 3.0).min(room));
                        envelope = Some(if self.chance(0.5) {
                            let (a, b) = (r3(self.uniform(0.1, r)), r3(self.uniform(0.1, r)));
                            format!(
                                "{{ type = \"box\", min = [{}, {}], max = [{}, {}] }}",
                                r3(x - a),
                                r3(y - b),
                                r3(x + r - a + 0.05).min(self.w),
                                r3(y + r - b + 0.05).min(self.h)
                            )
                        } else {
                            format!(
                                "{{ type = \"polygon\", points = [[{}, {y}], [{x}, {}], [{}, {y}], [{x}, {}]] }}",
                                r3(x - r),
                                r3(y - r),
                                r3(x + r),
                                r3(y + r)
                            )
                        });
                    }
                    match k {
                        1 | 2 => {
                            let turn = self.uniform(0.0, 0.6);
                            format!(
                                "{{ type = \"random_walk\", start = [{x}, {y}], speed = {v_max}, turn = {turn} }}"
                            )
                        }
                        3 => format!("{{ type = \"flee\", start = [{x}, {y}], speed = {v_max} }}"),
                        _ => {
                            format!("{{ type = \"pursue\", start = [{x}, {y}], speed = {v_max} }}")
                        }
                    }
                }
            }
        };
        self.regions.push(Region { name, shape, v_max, motion, start, envelope });
        self.regions.len() - 1
    }

    /// A speed bound for a region: static a third of the time, else a fraction of the
    /// agent's closing speed.
    fn speed(&mut self, most: f64) -> f64 {
        if self.chance(0.35) { 0.0 } else { self.uniform(0.002, most * self.closing()) }
    }
}

/// The scenario of `seed`.
pub fn scenario(seed: u64) -> Generated {
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5CE7_A810);
    let w = r3(rng.random_range(8.0..=14.0));
    let h = r3(rng.random_range(6.0..=12.0));
    let u_max = r3(rng.random_range(0.15..=0.3));
    let d_max = r3(u_max * rng.random_range(0.0..=0.3));
    let mut g = Gen { rng, w, h, u_max, d_max, regions: Vec::new() };
    let cross = g.crossing();
    let mut conjuncts: Vec<String> = Vec::new();
    let mut kinds: Vec<Kind> = Vec::new();
    let mut features: Vec<&'static str> = Vec::new();
    // Where a start must lie: inside a region kept from t = 0.
    let mut start_in: Option<usize> = None;
    let tasks = g.int(1, 3);
    for _ in 0..tasks {
        if g.regions.len() >= 4 {
            break;
        }
        let kind = Kind::ALL[g.int(0, 6) as usize];
        let text = match kind {
            Kind::Reach | Kind::ReachHold | Kind::Disjunction => {
                let shape = g.shape(false);
                let v = g.speed(0.2);
                let r = g.region(shape, v, None);
                let mut names = g.regions[r].name.clone();
                if kind == Kind::Disjunction {
                    let shape = g.shape(false);
                    let v = g.speed(0.2);
                    let r2 = g.region(shape, v, None);
                    names = format!("({names} | {})", g.regions[r2].name);
                }
                let b = g.int((0.5 * cross) as i64, (1.6 * cross) as i64);
                let a = g.int(0, b / 2);
                // Alternatives with a hold too: the agent may enter either, and the shield must
                // only take a hold that leaves the rest of the plan in time.
                if kind == Kind::ReachHold || (kind == Kind::Disjunction && g.chance(0.4)) {
                    if kind == Kind::Disjunction {
                        features.push(FEATURES[0]);
                    }
                    let c = g.int(2, 15);
                    format!("F[{a},{b}] G[0,{c}] {names}")
                } else {
                    format!("F[{a},{b}] {names}")
                }
            }
            Kind::Periodic => {
                let shape = g.shape(false);
                let v = g.speed(0.2);
                let r = g.region(shape, v, None);
                let d = g.int((0.7 * cross) as i64, (1.5 * cross) as i64);
                let b = g.int(d, 2 * d);
                format!("G[0,{b}] F[0,{d}] {}", g.regions[r].name)
            }
            Kind::KeepIn => {
                let shape = g.shape(true);
                let v = g.speed(0.1);
                let r = g.region(shape, v, None);
                let a = if g.chance(0.3) && start_in.is_none() {
                    start_in = Some(r);
                    0
                } else {
                    g.int((0.5 * cross) as i64, (1.2 * cross) as i64)
                };
                let len = g.int(5, 40);
                format!("G[{a},{}] {}", a + len, g.regions[r].name)
            }
            Kind::KeepOut => {
                let shape = g.shape(false);
                let v = g.speed(0.15);
                let r = g.region(shape, v, None);
                let b = g.int((0.5 * cross) as i64, (2.0 * cross) as i64);
                // Now and then a window that opens later (kept out from the start all the same).
                let a = if g.chance(0.3) { g.int(1, (b / 2).max(1)) } else { 0 };
                if a > 0 {
                    features.push(FEATURES[2]);
                }
                format!("G[{a},{b}] !{}", g.regions[r].name)
            }
            Kind::Until => {
                // A big region to keep, and most of the time a target well inside it.
                let outer = g.shape(true);
                let vk = if g.chance(0.6) { 0.0 } else { g.uniform(0.001, 0.01) };
                let k = g.region(outer, vk, None);
                let b = g.int((0.3 * cross) as i64, (0.9 * cross) as i64);
                let (cx, cy) = g.regions[k].start;
                let inner = Shape::Disc(g.uniform(0.25, (outer.inner() / 2.5).max(0.26)));
                let room = outer.inner() - inner.outer();
                let (px, py) = if g.chance(0.8) {
                    let off = g.uniform(0.0, (room / 2.0).max(0.0));
                    let a = g.uniform(0.0, std::f64::consts::TAU);
                    (r3(cx + off * a.cos()), r3(cy + off * a.sin()))
                } else {
                    g.point(1.0)
                };
                let vp =
                    if g.chance(0.5) { 0.0 } else { r3((room / 4.0 / b.max(1) as f64).max(0.0)) };
                let p = g.region(inner, vp, Some((px, py)));
                let mut target = g.regions[p].name.clone();
                // Sometimes two alternatives, each placed like the first.
                if g.regions.len() < 4 && g.chance(0.3) {
                    let off = g.uniform(0.0, (room / 2.0).max(0.0));
                    let a = g.uniform(0.0, std::f64::consts::TAU);
                    let q =
                        g.region(inner, vp, Some((r3(cx + off * a.cos()), r3(cy + off * a.sin()))));
                    target = format!("({target} | {})", g.regions[q].name);
                    features.push(FEATURES[1]);
                }
                if start_in.is_none() {
                    start_in = Some(k);
                }
                let a = g.int(0, b / 3);
                format!("{} U[{a},{b}] {target}", g.regions[k].name)
            }
        };
        kinds.push(kind);
        conjuncts.push(text);
    }
    // Obstacles in the way: a region to avoid across the straight way between two regions to
    // visit (or a region and where the start is drawn), most often standing still, so that
    // routes have to go around it.
    let visits: Vec<usize> = (0..g.regions.len()).collect();
    if !visits.is_empty() && g.regions.len() < 5 && g.chance(0.5) {
        let extra = g.int(1, 2);
        for _ in 0..extra {
            if g.regions.len() >= 5 {
                break;
            }
            let i = visits[g.int(0, visits.len() as i64 - 1) as usize];
            let a = g.regions[i].start;
            let b = match start_in {
                Some(k) if g.chance(0.5) => g.regions[k].start,
                _ => {
                    let j = visits[g.int(0, visits.len() as i64 - 1) as usize];
                    g.regions[j].start
                }
            };
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let len = dx.hypot(dy);
            if len < 4.0 {
                continue;
            }
            let t = g.uniform(0.4, 0.6);
            let off = g.uniform(-0.4, 0.4);
            let (x, y) = (r3(a.0 + t * dx - off * dy / len), r3(a.1 + t * dy + off * dx / len));
            if !(0.5..g.w - 0.5).contains(&x) || !(0.5..g.h - 0.5).contains(&y) {
                continue;
            }
            let shape = if g.chance(0.6) {
                Shape::Disc(g.uniform(0.2, 0.5))
            } else {
                Shape::Box(g.uniform(0.15, 0.45), g.uniform(0.15, 0.45))
            };
            let v = if g.chance(0.8) { 0.0 } else { g.uniform(0.0005, 0.002) };
            let r = g.region(shape, v, Some((x, y)));
            let until = stl::parse(&conjuncts.join(" & ")).map_or(100, |f| f.horizon()).max(1);
            conjuncts.push(format!("G[0,{until}] !{}", g.regions[r].name));
            kinds.push(Kind::KeepOut);
        }
    }
    // Sometimes a large static disc to avoid (its octagon reaches well past it), where there
    // is room for it: as large as the regions' worst-case drift over the task leaves.
    if !g.regions.is_empty() && g.regions.len() < 5 && g.chance(0.25) {
        let until = stl::parse(&conjuncts.join(" & ")).map_or(100, |f| f.horizon()).max(1);
        for _ in 0..20 {
            let (x, y) = g.point(0.5);
            let free = g
                .regions
                .iter()
                .map(|r| {
                    (x - r.start.0).hypot(y - r.start.1) - r.shape.outer() - r.v_max * until as f64
                })
                .fold(f64::INFINITY, f64::min);
            let radius = ((free - 1.2) / 1.1).min(2.5);
            if radius >= 0.8 {
                let shape = Shape::Disc(r3(g.uniform(0.8, radius)));
                let r = g.region(shape, 0.0, Some((x, y)));
                conjuncts.push(format!("G[0,{until}] !{}", g.regions[r].name));
                kinds.push(Kind::KeepOut);
                features.push(FEATURES[3]);
                break;
            }
        }
    }
    let spec = conjuncts.join(" & ");
    let spec_horizon = stl::parse(&spec).map_or(1, |f| f.horizon()).max(1);
    let horizon = spec_horizon + g.int(0, 20) as u64;
    let disturbance = ["uniform_disc", "boundary", "none"][g.int(0, 2) as usize];
    let start = match start_in {
        Some(k) => {
            let (x, y) = g.regions[k].start;
            let r = g.regions[k].shape.inner() * 0.3;
            if g.chance(0.5) {
                format!("{{ type = \"fixed\", position = [{x}, {y}] }}")
            } else {
                format!(
                    "{{ type = \"sample\", around = \"{}\", radius = {}, max_draws = 200 }}",
                    g.regions[k].name,
                    r3(r.max(0.01))
                )
            }
        }
        None if g.chance(0.5) => "{ type = \"sample\", max_draws = 200 }".to_owned(),
        None => {
            let k = g.int(0, g.regions.len() as i64 - 1) as usize;
            format!(
                "{{ type = \"sample\", around = \"{}\", radius = 3.0, max_draws = 200 }}",
                g.regions[k].name
            )
        }
    };
    let (gx, gy) = g.point(1.0);
    let mut toml = String::new();
    let _ = writeln!(toml, "name = \"generated-{seed}\"");
    let _ = writeln!(toml, "horizon = {horizon}");
    let _ = writeln!(toml, "spec = \"{spec}\"");
    let _ = writeln!(toml, "\n[world]\nmin = [0.0, 0.0]\nmax = [{w}, {h}]");
    let _ = writeln!(toml, "\n[agent]\nu_max = {u_max}\nd_max = {d_max}\nstart = {start}");
    let _ = writeln!(toml, "\n[disturbance]\ntype = \"{disturbance}\"");
    let _ = writeln!(toml, "\n[reward]\ngoal = {{ centre = [{gx}, {gy}], radius = 1.0 }}");
    for r in &g.regions {
        let _ = writeln!(
            toml,
            "\n[[targets]]\nname = \"{}\"\nshape = {}\nv_max = {}\nmotion = {}",
            r.name,
            r.shape.toml(),
            r.v_max,
            r.motion
        );
        if let Some(e) = &r.envelope {
            let _ = writeln!(toml, "envelope = {e}");
        }
    }
    let avoided = |r: &Region| {
        let word = format!("!{}", r.name);
        spec.split([' ', '(', ')']).any(|w| w == word)
    };
    if g.regions.iter().any(|r| r.envelope.is_some()) {
        features.push(FEATURES[4]);
    }
    if g.regions.iter().any(|r| r.envelope.is_some() && avoided(r)) {
        features.push(FEATURES[5]);
    }
    kinds.sort();
    kinds.dedup();
    features.sort_unstable();
    features.dedup();
    Generated { toml, kinds, features }
}

/// The scenario `text` in other units and at another place: every length multiplied by
/// `scale` (speeds too, since a step is the unit of time), every position then moved by
/// `offset`, and `reward.distance_weight` (per metre) divided by `scale`. Defaults that are
/// lengths (a sampled start's radius, the reward's weight) are written out scaled. Used to
/// check that the shield decides the same in any unit and anywhere (`docs/exact-shield.md`,
/// "Numerics").
pub fn transform(text: &str, offset: [f64; 2], scale: f64) -> Result<String, String> {
    use toml::Value;
    let mut doc: toml::Table = text.parse().map_err(|e| format!("{e}"))?;
    let point = |v: &mut Value| {
        if let Some(a) = v.as_array_mut() {
            for (k, x) in a.iter_mut().enumerate() {
                if let Some(f) = x.as_float().or_else(|| x.as_integer().map(|i| i as f64)) {
                    *x = Value::Float(f * scale + offset[k.min(1)]);
                }
            }
        }
    };
    let length = |v: &mut Value| {
        if let Some(f) = v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
            *v = Value::Float(f * scale);
        } else if let Some(a) = v.as_array_mut() {
            for x in a {
                if let Some(f) = x.as_float().or_else(|| x.as_integer().map(|i| i as f64)) {
                    *x = Value::Float(f * scale);
                }
            }
        }
    };
    let table = |doc: &mut toml::Table, key: &str| -> Option<toml::Table> {
        doc.get(key).and_then(Value::as_table).cloned()
    };
    let apply = |t: &mut toml::Table, points: &[&str], lengths: &[&str]| {
        for (k, v) in t.iter_mut() {
            if points.contains(&k.as_str()) {
                point(v);
            } else if lengths.contains(&k.as_str()) {
                length(v);
            }
        }
    };
    if let Some(mut w) = table(&mut doc, "world") {
        apply(&mut w, &["min", "max"], &[]);
        doc.insert("world".into(), Value::Table(w));
    }
    if let Some(mut a) = table(&mut doc, "agent") {
        apply(&mut a, &[], &["u_max", "d_max"]);
        if let Some(Value::Table(start)) = a.get_mut("start") {
            if start.get("type").and_then(Value::as_str) == Some("sample")
                && !start.contains_key("radius")
            {
                start.insert("radius".into(), Value::Float(3.0));
            }
            apply(start, &["position"], &["radius"]);
        }
        doc.insert("agent".into(), Value::Table(a));
    }
    if let Some(mut r) = table(&mut doc, "reward") {
        if let Some(Value::Table(goal)) = r.get_mut("goal") {
            apply(goal, &["centre"], &["radius"]);
        }
        let w = r.get("distance_weight").and_then(Value::as_float).unwrap_or(0.01);
        r.insert("distance_weight".into(), Value::Float(w / scale));
        doc.insert("reward".into(), Value::Table(r));
    }
    if let Some(mut s) = table(&mut doc, "shield") {
        apply(&mut s, &[], &["margin", "qp_margin"]);
        doc.insert("shield".into(), Value::Table(s));
    }
    if let Some(Value::Array(targets)) = doc.get_mut("targets") {
        for t in targets.iter_mut() {
            let Some(t) = t.as_table_mut() else { continue };
            apply(t, &[], &["v_max"]);
            if let Some(Value::Table(shape)) = t.get_mut("shape") {
                apply(shape, &[], &["radius", "half"]);
            }
            if let Some(Value::Table(motion)) = t.get_mut("motion") {
                apply(motion, &["position", "from", "to", "centre", "start"], &["speed", "radius"]);
            }
            if let Some(Value::Table(envelope)) = t.get_mut("envelope") {
                apply(envelope, &["from", "to", "min", "max"], &[]);
                if let Some(Value::Array(points)) = envelope.get_mut("points") {
                    points.iter_mut().for_each(point);
                }
            }
        }
    }
    toml::to_string(&doc).map_err(|e| format!("{e}"))
}
