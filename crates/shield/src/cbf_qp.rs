//! The paper's CBF-QP (`Mode::CbfQp`, eq. 10): the barrier's condition and the keeps as linear
//! constraints on the correction, solved in closed form for one constraint and by Clarabel for
//! several.

use crate::error::Result;
use crate::exact::Disc;
use crate::geometry::Vec2;
use crate::plan::{Chain, Engagement, chain_piece_gradient};
use crate::qp::{self, Constraint};
use crate::shield::{QpSolver, Shield};

impl Shield {
    /// The paper's CBF-QP, with the worst-case disturbance in each constraint.
    /// `chain_now` is the chain of the plan at this step (`None` when nothing is planned).
    pub(crate) fn cbf_qp(
        &self,
        x: Vec2,
        u_rl: Vec2,
        velocities: &[Vec2],
        chain_now: Option<&Chain>,
    ) -> Result<(Vec2, f64, bool)> {
        let cfg = &self.config;
        let world = self.world();
        let mut constraints = Vec::new();
        // A CBF h with gradient a (in x), dh/dc for one region and dh/dt: a.(u + u_rl) +
        // dc.v + dt - |a| d_max + gamma h >= -eps.
        let mut add = |a: Vec2, drift: f64, h: f64| {
            let beta = -(a.dot(&u_rl) + drift - a.norm() * cfg.d_max + cfg.gamma * h);
            constraints.push(Constraint { a, beta });
        };
        if let (Some(first), Some(c)) = (self.plan.first(), chain_now) {
            // While approaching, the barrier's reach piece, with entries `qp_margin` inside the
            // first region: the part an action can change. (The other piece, from release
            // times and holds, does not depend on `x`; constraining the least of the two left
            // the QP idle while that piece was the least, and the reach piece could then fall
            // below 0 in one step: docs/RESULTS.md, "The CBF-QP and release times".)
            if self.engagement == Engagement::Approach {
                let g = chain_piece_gradient(
                    c,
                    &self.plan,
                    &world,
                    x,
                    self.engagement,
                    cfg.qp_margin,
                    true,
                );
                let drift: f64 =
                    g.dc.iter().zip(velocities).map(|(d, v)| d.dot(v)).sum::<f64>() + g.dt;
                add(g.dx, drift, g.value);
            } else {
                let r = first.region();
                let shape = &self.regions[r].shape;
                let n = shape.signed_distance_gradient(self.centres[r], x);
                let h = shape.membership(self.centres[r], x);
                add(-n, n.dot(&velocities[r]), h - cfg.qp_margin);
            }
        }
        for (region, inside) in self.keep_constraints(self.t + 1) {
            let shape = &self.regions[region].shape;
            let n = shape.signed_distance_gradient(self.centres[region], x);
            let sd = shape.signed_distance(self.centres[region], x);
            let sign = if inside { -1.0 } else { 1.0 };
            add(sign * n, -sign * n.dot(&velocities[region]), sign * sd - cfg.qp_margin);
        }
        // A constraint with no gradient in x cannot be met by any action (a keep at a region's
        // very centre): dropped, not folded into the shared slack, where it would relax the
        // others.
        constraints.retain(|c| c.a.norm_squared() > 0.0);
        let input = Disc { centre: -u_rl, radius: cfg.u_max };
        let mut feasible = true;
        let sol = match (constraints.as_mut_slice(), cfg.solver) {
            ([], _) => {
                let u = input.project(Vec2::zeros());
                qp::Solution { u, eps: 0.0, objective: u.norm_squared() }
            }
            ([c], QpSolver::ClosedForm) => qp::closed_form(u_rl, cfg.u_max, cfg.k_slack, c),
            (cs, _) => {
                match qp::clarabel(u_rl, cfg.u_max, cfg.k_slack, cs) {
                    Ok(s) => s,
                    // The status is checked; without a solution, enforce the most violated
                    // constraint alone, exactly, and say the step was not fully solved.
                    Err(_) => {
                        feasible = false;
                        let worst = cs
                            .iter()
                            .max_by(|a, b| (a.beta / a.a.norm()).total_cmp(&(b.beta / b.a.norm())))
                            .copied()
                            .unwrap_or(Constraint { a: Vec2::zeros(), beta: 0.0 });
                        qp::closed_form(u_rl, cfg.u_max, cfg.k_slack, &worst)
                    }
                }
            }
        };
        Ok((u_rl + sol.u, sol.eps, feasible))
    }
}
