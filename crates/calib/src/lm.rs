//! Levenberg–Marquardt on a finite-difference Jacobian, built on argmin's `Solver` trait
//! (argmin has no LM). Marquardt's scaling: (JᵀJ + λ·diag JᵀJ) δ = −Jᵀr.

use argmin::core::{Error, IterState, KV, Problem, Solver, TerminationReason, TerminationStatus};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::objective::{BatchOperator, fd_jacobian};

/// The LM state argmin carries: parameters, Jacobian columns, residuals.
pub type LmState = IterState<Vec<f64>, (), Vec<Vec<f64>>, (), Vec<f64>, f64>;

/// Settings of the damped Gauss–Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LmSettings {
    /// Initial damping λ (–).
    pub initial_damping: f64,
    /// Finite-difference step in the unbounded variable (–).
    pub fd_step: f64,
    /// Stop when an accepted step lowers Σr² by less than this fraction (–).
    pub cost_tolerance: f64,
    /// Stop when the step in u is shorter than this (–).
    pub step_tolerance: f64,
    /// Rejected trials per iteration before giving up.
    pub max_rejections: usize,
}

impl Default for LmSettings {
    fn default() -> Self {
        Self {
            initial_damping: 1e-2,
            fd_step: 1e-2,
            cost_tolerance: 1e-4,
            step_tolerance: 1e-4,
            max_rejections: 6,
        }
    }
}

/// The solver.
#[derive(Debug, Clone)]
pub struct LevenbergMarquardt {
    settings: LmSettings,
    damping: f64,
    done: Option<&'static str>,
}

impl LevenbergMarquardt {
    /// A solver with these settings.
    pub fn new(settings: LmSettings) -> Self {
        Self {
            settings,
            damping: settings.initial_damping,
            done: None,
        }
    }
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

/// The damped Gauss–Newton step at damping λ.
fn step(jac: &[Vec<f64>], r: &[f64], damping: f64) -> Option<Vec<f64>> {
    let p = jac.len();
    let mut a = DMatrix::<f64>::zeros(p, p);
    let mut g = DVector::<f64>::zeros(p);
    for i in 0..p {
        g[i] = -jac[i].iter().zip(r).map(|(a, b)| a * b).sum::<f64>();
        for k in 0..p {
            a[(i, k)] = jac[i].iter().zip(&jac[k]).map(|(a, b)| a * b).sum();
        }
    }
    let scale = (0..p).map(|i| a[(i, i)]).fold(0.0, f64::max).max(1e-300);
    for i in 0..p {
        a[(i, i)] += damping * a[(i, i)].max(1e-9 * scale);
    }
    // A singular system (a zero Jacobian where every run failed) has no step.
    a.lu()
        .solve(&g)
        .filter(|d| d.iter().all(|x| x.is_finite()))
        .map(|d| d.iter().copied().collect())
}

impl<O> Solver<O, LmState> for LevenbergMarquardt
where
    O: BatchOperator,
{
    fn name(&self) -> &str {
        "Levenberg-Marquardt (finite-difference Jacobian)"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let mut state = state;
        let u = state
            .take_param()
            .ok_or_else(|| Error::msg("Levenberg-Marquardt needs an initial point"))?;
        let r = problem.apply(&u)?;
        let jac = fd_jacobian(
            |points| problem.problem("apply_all", |o| o.apply_all(points)),
            &u,
            &r,
            self.settings.fd_step,
        )?;
        let c = cost(&r);
        Ok((state.param(u).cost(c).residuals(r).jacobian(jac), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let mut state = state;
        let (Some(u), Some(r), Some(jac)) = (
            state.take_param(),
            state.take_residuals(),
            state.take_jacobian(),
        ) else {
            return Err(Error::msg("Levenberg-Marquardt state lost its point"));
        };
        let c = cost(&r);
        for _ in 0..self.settings.max_rejections {
            let Some(d) = step(&jac, &r, self.damping) else {
                self.damping *= 10.0;
                continue;
            };
            let trial: Vec<f64> = u.iter().zip(&d).map(|(a, b)| a + b).collect();
            let rt = problem.apply(&trial)?;
            let ct = cost(&rt);
            if ct < c {
                self.damping = (self.damping / 3.0).max(1e-9);
                let length = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                if c - ct < self.settings.cost_tolerance * c {
                    self.done = Some("cost change below tolerance");
                } else if length < self.settings.step_tolerance {
                    self.done = Some("step below tolerance");
                }
                // At the last point too: the uncertainty needs the Jacobian at the optimum.
                let jt = fd_jacobian(
                    |points| problem.problem("apply_all", |o| o.apply_all(points)),
                    &trial,
                    &rt,
                    self.settings.fd_step,
                )?;
                let kv = argmin::kv!("damping" => self.damping; "step" => length;);
                return Ok((
                    state.param(trial).cost(ct).residuals(rt).jacobian(jt),
                    Some(kv),
                ));
            }
            self.damping *= 4.0;
        }
        self.done = Some("no step lowered the cost");
        Ok((state.param(u).cost(c).residuals(r).jacobian(jac), None))
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        match self.done {
            Some(_) => TerminationStatus::Terminated(TerminationReason::SolverConverged),
            None => TerminationStatus::NotTerminated,
        }
    }
}

impl LevenbergMarquardt {
    /// Why the iteration stopped, once it has.
    pub fn reason(&self) -> Option<&'static str> {
        self.done
    }
}
