//! Compiling an STL specification into the task kinds the shield enforces
//! (`docs/DESIGN.md` §3.1).

use stl::{Formula, FormulaKind};

use crate::error::{Error, Result};
use crate::geometry::Shape;

/// A region the specification may name: a shape around a moving centre with a speed bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Its name in the specification.
    pub name: String,
    /// Its shape.
    pub shape: Shape,
    /// Bound on the speed of its centre (m per step).
    pub v_max: f64,
    /// Where its centre stays besides the speed bound (`None`: anywhere its speed takes it).
    pub envelope: Option<crate::envelope::Envelope>,
}

impl Region {
    /// A region of `shape` whose centre moves at most `v_max` per step, anywhere.
    pub fn new(name: impl Into<String>, shape: Shape, v_max: f64) -> Region {
        Region { name: name.into(), shape, v_max, envelope: None }
    }

    /// The same region, its centre kept to `envelope` (`docs/exact-shield.md`, "Motion
    /// envelopes").
    pub fn with_envelope(self, envelope: crate::envelope::Envelope) -> Region {
        Region { envelope: Some(envelope), ..self }
    }
}

/// One conjunct of the specification, as the shield reads it. Times are steps from the start of
/// the episode.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskKind {
    /// `F[a,b] R` (`hold = 0`) or `F[a,b] G[0,c] R` (`hold = c`): be in one of `regions` at some
    /// `t` in `[release, deadline]` and stay in it `hold` more steps.
    Reach {
        /// Alternatives (indices into the region table).
        regions: Vec<usize>,
        /// Earliest entry time `a`.
        release: i64,
        /// Latest entry time `b`.
        deadline: i64,
        /// Steps to stay after entry.
        hold: i64,
    },
    /// `G[a,b] F[0,d] R`: in every window `[t, t+d]`, `t` in `[from, to]`, visit one of
    /// `regions`.
    Periodic {
        /// Alternatives.
        regions: Vec<usize>,
        /// `a`.
        from: i64,
        /// `b`.
        to: i64,
        /// `d`.
        period: i64,
    },
    /// `G[a,b] R` (`inside`) or `G[a,b] !R`.
    Invariant {
        /// The region.
        region: usize,
        /// Stay in (`true`) or out (`false`).
        inside: bool,
        /// `a`.
        from: i64,
        /// `b`.
        to: i64,
    },
    /// `R1 U[a,b] R2`: reach one of `regions` at some `t` in `[release, deadline]`, staying in
    /// `keep` from time 0 up to and including `t`.
    Until {
        /// `R1`.
        keep: usize,
        /// Alternatives for `R2`.
        regions: Vec<usize>,
        /// `a`.
        release: i64,
        /// `b`.
        deadline: i64,
    },
}

/// A compiled conjunct with the text it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// What to enforce.
    pub kind: TaskKind,
    /// The conjunct, printed.
    pub text: String,
}

/// What a region formula can be: alternatives, or one negated region.
enum RegionFormula {
    Any(Vec<usize>),
    Not(usize),
}

fn unsupported(f: &Formula, reason: impl Into<String>) -> Error {
    Error::Unsupported { formula: f.to_string(), span: f.span, reason: reason.into() }
}

fn region_index(name: &str, f: &Formula, regions: &[Region]) -> Result<usize> {
    regions.iter().position(|r| r.name == name).ok_or_else(|| {
        let suggestion = regions
            .iter()
            .map(|r| (strsim::levenshtein(name, &r.name), &r.name))
            .filter(|(d, _)| *d > 0 && *d <= name.chars().count() / 3)
            .min_by_key(|(d, _)| *d)
            .map(|(_, n)| n.clone());
        Error::UnknownRegion { name: name.to_owned(), span: f.span, suggestion }
    })
}

fn region_formula(f: &Formula, regions: &[Region]) -> Result<RegionFormula> {
    const HELP: &str = "a region formula is a region name, a negated region or a disjunction \
                        of region names";
    match &f.kind {
        FormulaKind::Region(name) => Ok(RegionFormula::Any(vec![region_index(name, f, regions)?])),
        FormulaKind::Or(fs) => {
            let mut out = Vec::new();
            for g in fs {
                match &g.kind {
                    FormulaKind::Region(name) => out.push(region_index(name, g, regions)?),
                    _ => return Err(unsupported(g, format!("in a disjunction, {HELP}"))),
                }
            }
            Ok(RegionFormula::Any(out))
        }
        FormulaKind::Not(g) => match &g.kind {
            FormulaKind::Region(name) => Ok(RegionFormula::Not(region_index(name, g, regions)?)),
            _ => Err(unsupported(f, HELP)),
        },
        _ => Err(unsupported(f, HELP)),
    }
}

fn reach_regions(f: &Formula, regions: &[Region]) -> Result<Vec<usize>> {
    match region_formula(f, regions)? {
        RegionFormula::Any(ids) => Ok(ids),
        RegionFormula::Not(_) => {
            Err(unsupported(f, "a negated region can only be kept (G[a,b] !R), not reached"))
        }
    }
}

/// Splits the specification into conjuncts and compiles each one.
///
/// ```
/// use shield::{Region, Shape, TaskKind, compile};
/// let disc = |name: &str| Region { name: name.into(), shape: Shape::Disc { radius: 0.5 }, v_max: 0.03, envelope: None };
/// let spec = stl::parse("G[0,210] F[0,90] (charger1 | charger2)").unwrap();
/// let tasks = compile(&spec, &[disc("charger1"), disc("charger2")]).unwrap();
/// assert_eq!(tasks[0].kind, TaskKind::Periodic { regions: vec![0, 1], from: 0, to: 210, period: 90 });
/// ```
pub fn compile(spec: &Formula, regions: &[Region]) -> Result<Vec<Task>> {
    let conjuncts: Vec<&Formula> = match &spec.kind {
        FormulaKind::And(fs) => fs.iter().collect(),
        _ => vec![spec],
    };
    conjuncts.into_iter().map(|f| compile_one(f, regions)).collect()
}

fn compile_one(f: &Formula, regions: &[Region]) -> Result<Task> {
    if let Some(op) = f.unbounded_future() {
        return Err(unsupported(
            op,
            "an operator without an interval (G phi, F phi, p U q, p W q) has no deadline to \
             plan for; the shield needs bounded windows such as F[0,100]",
        ));
    }
    let kind = match &f.kind {
        FormulaKind::Eventually(i, inner) => {
            let (a, b) = (i64::from(i.lo), i64::from(i.hi));
            match &inner.kind {
                // F[a,b] G[c1,c2] R == F[a+c1, b+c1] G[0, c2-c1] R
                FormulaKind::Always(j, r) => TaskKind::Reach {
                    regions: reach_regions(r, regions)?,
                    release: a + i64::from(j.lo),
                    deadline: b + i64::from(j.lo),
                    hold: i64::from(j.hi - j.lo),
                },
                _ => TaskKind::Reach {
                    regions: reach_regions(inner, regions)?,
                    release: a,
                    deadline: b,
                    hold: 0,
                },
            }
        }
        FormulaKind::Always(i, inner) => {
            let (a, b) = (i64::from(i.lo), i64::from(i.hi));
            match &inner.kind {
                // G[a,b] F[c,d] R == G[a+c, b+c] F[0, d-c] R
                FormulaKind::Eventually(j, r) => TaskKind::Periodic {
                    regions: reach_regions(r, regions)?,
                    from: a + i64::from(j.lo),
                    to: b + i64::from(j.lo),
                    period: i64::from(j.hi - j.lo),
                },
                _ => match region_formula(inner, regions)? {
                    RegionFormula::Any(ids) if ids.len() == 1 => {
                        TaskKind::Invariant { region: ids[0], inside: true, from: a, to: b }
                    }
                    RegionFormula::Any(_) => {
                        return Err(unsupported(
                            f,
                            "staying inside a union of regions is not enforceable; keep one \
                             region (G[a,b] R) or reach alternatives (F[a,b] (R1 | R2))",
                        ));
                    }
                    RegionFormula::Not(id) => {
                        TaskKind::Invariant { region: id, inside: false, from: a, to: b }
                    }
                },
            }
        }
        FormulaKind::Until(i, keep, target) => {
            let keep = match region_formula(keep, regions)? {
                RegionFormula::Any(ids) if ids.len() == 1 => ids[0],
                _ => return Err(unsupported(keep, "the left side of U must be one region")),
            };
            TaskKind::Until {
                keep,
                regions: reach_regions(target, regions)?,
                release: i64::from(i.lo),
                deadline: i64::from(i.hi),
            }
        }
        FormulaKind::Once(..) | FormulaKind::Historically(..) | FormulaKind::Since(..) => {
            return Err(unsupported(
                f,
                "past-time operators (once, historically, since) are for monitoring; the \
                 shield enforces future-time tasks only",
            ));
        }
        _ => {
            return Err(unsupported(
                f,
                "the shield enforces conjunctions of F[a,b] R, F[a,b] G[0,c] R, \
                 G[a,b] F[0,d] R, G[a,b] R, G[a,b] !R and R1 U[a,b] R2 (R: region names)",
            ));
        }
    };
    if let TaskKind::Periodic { period: 0, .. } = kind {
        return Err(unsupported(f, "a periodic task needs a window of at least one step"));
    }
    Ok(Task { kind, text: f.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec2;

    fn regions() -> Vec<Region> {
        ["target1", "target2", "charger", "wall"]
            .iter()
            .map(|n| Region {
                name: (*n).into(),
                shape: Shape::Box { half: Vec2::new(1.0, 1.0) },
                v_max: 0.01,
                envelope: None,
            })
            .collect()
    }

    fn tasks(text: &str) -> Result<Vec<Task>> {
        compile(&stl::parse(text).unwrap(), &regions())
    }

    #[test]
    fn case2_compiles_with_holds_and_a_period() {
        let t = tasks(
            "F[0,60] G[0,10] target1 & F[150,180] G[0,10] target2 & G[0,190] F[0,110] charger",
        )
        .unwrap();
        assert_eq!(
            t[0].kind,
            TaskKind::Reach { regions: vec![0], release: 0, deadline: 60, hold: 10 }
        );
        assert_eq!(
            t[1].kind,
            TaskKind::Reach { regions: vec![1], release: 150, deadline: 180, hold: 10 }
        );
        assert_eq!(
            t[2].kind,
            TaskKind::Periodic { regions: vec![2], from: 0, to: 190, period: 110 }
        );
        assert_eq!(t[2].text, "G[0,190] F[0,110] charger");
    }

    #[test]
    fn shifted_forms_are_normalised() {
        let t = tasks("F[5,10] G[2,4] target1 & G[0,20] F[3,7] charger").unwrap();
        assert_eq!(
            t[0].kind,
            TaskKind::Reach { regions: vec![0], release: 7, deadline: 12, hold: 2 }
        );
        assert_eq!(t[1].kind, TaskKind::Periodic { regions: vec![2], from: 3, to: 23, period: 4 });
    }

    #[test]
    fn invariants_and_until() {
        let t = tasks("G[0,50] !wall & G[10,20] charger & charger U[0,30] (target1 | target2)")
            .unwrap();
        assert_eq!(t[0].kind, TaskKind::Invariant { region: 3, inside: false, from: 0, to: 50 });
        assert_eq!(t[1].kind, TaskKind::Invariant { region: 2, inside: true, from: 10, to: 20 });
        assert_eq!(
            t[2].kind,
            TaskKind::Until { keep: 2, regions: vec![0, 1], release: 0, deadline: 30 }
        );
    }

    #[test]
    fn unsupported_formulas_name_the_subformula_and_its_span() {
        let src = "F[0,5] target1 & G[0,9] (x >= 1)";
        let err = compile(&stl::parse(src).unwrap(), &regions()).unwrap_err();
        let span = err.span().unwrap();
        assert_eq!(&src[span.range()], "(x >= 1)");
        assert!(err.to_string().starts_with("cannot enforce 'x >= 1'"), "{err}");
        for bad in [
            "F[0,5] !wall",
            "G[0,5] (target1 | target2)",
            "F[0,3] F[0,2] target1",
            "target1 | F[0,2] target2",
            "(target1 | target2) U[0,3] charger",
        ] {
            assert!(matches!(tasks(bad), Err(Error::Unsupported { .. })), "{bad}");
        }
        let err = tasks("F[0,5] targt1").unwrap_err();
        assert_eq!(err.to_string(), "unknown region 'targt1' (did you mean 'target1'?)");
        let src = "F[0,9] target1 & once[0,3] charger";
        let err = compile(&stl::parse(src).unwrap(), &regions()).unwrap_err();
        assert_eq!(&src[err.span().unwrap().range()], "once[0,3] charger");
        assert!(err.to_string().contains("past-time operators"), "{err}");
    }
}
