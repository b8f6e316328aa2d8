//! The paper's CBF-QP (eq. 10): `min |u|^2 + K eps` subject to CBF constraints
//! `a_i . u >= beta_i - eps` on the correction `u`, the input bound `|u + u_rl| <= u_max` and
//! `eps >= 0`. A closed form for one constraint in 2-D, and Clarabel for any number.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::error::{Error, Result};
use crate::exact::Disc;
use crate::geometry::Vec2;

/// One CBF constraint on the correction: `a . u >= beta - eps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraint {
    /// Gradient of the barrier with respect to the agent position.
    pub a: Vec2,
    /// Right-hand side (everything that does not depend on `u`, moved over).
    pub beta: f64,
}

/// A solved QP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// The correction `u_cbf`.
    pub u: Vec2,
    /// The slack `eps >= 0`.
    pub eps: f64,
    /// `|u|^2 + K eps`.
    pub objective: f64,
}

fn solution(u: Vec2, c: &Constraint, k: f64) -> Solution {
    let eps = (c.beta - c.a.dot(&u)).max(0.0);
    Solution { u, eps, objective: u.norm_squared() + k * eps }
}

/// The exact solution for one constraint.
///
/// The problem is `min |u|^2 + K max(0, beta - a.u)` over the input disc, strictly convex in
/// `u`. Its minimiser has one of six active sets — none; the constraint; the slack (multiplier
/// `K`); the input disc; the disc and the constraint; the disc and the slack — and each gives a
/// candidate in closed form. Every candidate is feasible, so the one with the least objective is
/// the minimiser.
pub fn closed_form(u_rl: Vec2, u_max: f64, k: f64, c: &Constraint) -> Solution {
    let disc = Disc { centre: -u_rl, radius: u_max };
    // Relative to the numbers involved: the candidates are sums with `u_rl` (up to
    // `1e6 u_max`, the shield's `TAME`), rounded to their ulp.
    let tol = 1e-12 * (u_max + u_rl.norm());
    let mut best: Option<Solution> = None;
    let mut consider = |u: Vec2| {
        if disc.contains(u, tol) {
            let s = solution(u, c, k);
            if best.is_none_or(|b| s.objective < b.objective) {
                best = Some(s);
            }
        }
    };
    let aa = c.a.norm_squared();
    consider(Vec2::zeros());
    consider(disc.project(Vec2::zeros()));
    if aa > 0.0 {
        consider(c.a * (c.beta / aa));
        consider(c.a * (k / 2.0));
        consider(disc.project(c.a * (k / 2.0)));
        // The line a.u = beta meets the circle |u + u_rl| = u_max.
        let base = disc.centre + c.a * ((c.beta - c.a.dot(&disc.centre)) / aa);
        let h2 = u_max * u_max - (base - disc.centre).norm_squared();
        if h2 >= 0.0 {
            let along = Vec2::new(-c.a.y, c.a.x) / aa.sqrt();
            let h = h2.sqrt();
            consider(base + along * h);
            consider(base - along * h);
        }
    }
    // The origin's projection onto the disc is always a candidate, so `best` is set.
    best.unwrap_or_else(|| solution(disc.project(Vec2::zeros()), c, k))
}

/// Clarabel settings: quiet, with tight tolerances (the QP is tiny) or Clarabel's defaults.
fn settings(tight: bool) -> clarabel::solver::DefaultSettings<f64> {
    let tol = if tight { 1e-10 } else { 1e-8 };
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .max_iter(200)
        .build()
        .unwrap_or_default()
}

/// Solves with tight tolerances, and again with the defaults when Clarabel does not report
/// `Solved` (it can stall short of very tight gaps, or stop at its iteration limit): every
/// solve's status is checked.
fn solve(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<DefaultSolver<f64>> {
    let mut last = SolverStatus::Unsolved;
    for tight in [true, false] {
        let mut solver = DefaultSolver::new(p, q, a, b, cones, settings(tight))
            .map_err(|e| Error::Solver { status: format!("setup: {e:?}") })?;
        solver.solve();
        last = solver.solution.status;
        if matches!(last, SolverStatus::Solved | SolverStatus::PrimalInfeasible) {
            return Ok(solver);
        }
    }
    Err(Error::Solver { status: format!("{last:?}") })
}

/// The CBF-QP with any number of constraints (sharing one slack), by Clarabel.
pub fn clarabel(u_rl: Vec2, u_max: f64, k: f64, constraints: &[Constraint]) -> Result<Solution> {
    // z = (u_x, u_y, eps); objective 1/2 z'Pz + q'z with P = diag(2, 2, 0).
    let p = CscMatrix::new(3, 3, vec![0, 1, 2, 2], vec![0, 1], vec![2.0, 2.0]);
    let q = [0.0, 0.0, k];
    let m = constraints.len();
    // Rows: m constraint rows, eps >= 0, then the cone (u_max, u + u_rl).
    let mut rows = Vec::with_capacity(m + 4);
    let mut b = Vec::with_capacity(m + 4);
    for c in constraints {
        rows.push([-c.a.x, -c.a.y, -1.0]);
        b.push(-c.beta);
    }
    rows.push([0.0, 0.0, -1.0]);
    b.push(0.0);
    rows.push([0.0, 0.0, 0.0]);
    b.push(u_max);
    rows.push([-1.0, 0.0, 0.0]);
    b.push(u_rl.x);
    rows.push([0.0, -1.0, 0.0]);
    b.push(u_rl.y);
    let a = dense_to_csc(&rows, 3);
    let cones = [SupportedConeT::NonnegativeConeT(m + 1), SupportedConeT::SecondOrderConeT(3)];
    let solver = solve(&p, &q, &a, &b, &cones)?;
    if solver.solution.status != SolverStatus::Solved {
        return Err(Error::Solver { status: format!("{:?}", solver.solution.status) });
    }
    let x = &solver.solution.x;
    let u = Vec2::new(x[0], x[1]);
    let eps = x[2].max(0.0);
    Ok(Solution { u, eps, objective: u.norm_squared() + k * eps })
}

fn dense_to_csc<const N: usize>(rows: &[[f64; N]], ncols: usize) -> CscMatrix<f64> {
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..ncols {
        for (i, r) in rows.iter().enumerate() {
            if r[j] != 0.0 {
                rowval.push(i);
                nzval.push(r[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), ncols, colptr, rowval, nzval)
}
