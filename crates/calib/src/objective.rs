//! The objective argmin minimises: residuals of a forward run, with the evaluation budget,
//! the time budget and cancellation enforced through the cost function's error path
//! (argmin observers cannot stop a run).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use argmin::core::{CostFunction, Error, Operator};
use rayon::prelude::*;
use serde::Serialize;

use crate::forward::Forward;
use crate::params::Space;
use crate::residuals::Targets;

/// Each residual of a failed forward run: large and finite (Nelder–Mead hangs on ∞).
pub const PENALTY_RESIDUAL: f64 = 10.0;

/// Why a calibration stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// Someone cancelled it.
    #[error("cancelled")]
    Cancelled,
    /// The time budget ran out.
    #[error("time budget reached")]
    TimeBudget,
    /// The evaluation budget ran out.
    #[error("evaluation budget reached")]
    EvaluationBudget,
}

/// Budgets and the cancel flag, shared by every start of a calibration (and the caller).
#[derive(Debug, Clone)]
pub struct Control {
    /// Set to stop at the next evaluation.
    pub cancel: Arc<AtomicBool>,
    /// Forward runs so far.
    pub evaluations: Arc<AtomicUsize>,
    /// Most forward runs.
    pub max_evaluations: usize,
    /// Wall-time budget from `started`.
    pub time_budget: Option<Duration>,
    /// When the calibration started.
    pub started: Instant,
}

impl Control {
    /// A control with these budgets, started now.
    pub fn new(max_evaluations: usize, time_budget: Option<Duration>) -> Self {
        Self {
            cancel: Arc::new(AtomicBool::new(false)),
            evaluations: Arc::new(AtomicUsize::new(0)),
            max_evaluations,
            time_budget,
            started: Instant::now(),
        }
    }

    /// The reason to stop now, if any.
    pub fn stop(&self) -> Option<Stop> {
        if self.cancel.load(Ordering::Relaxed) {
            Some(Stop::Cancelled)
        } else if self
            .time_budget
            .is_some_and(|b| self.started.elapsed() >= b)
        {
            Some(Stop::TimeBudget)
        } else if self.evaluations.load(Ordering::Relaxed) >= self.max_evaluations {
            Some(Stop::EvaluationBudget)
        } else {
            None
        }
    }

    /// A control for a further fit within this one: the same cancel flag, clock and budgets,
    /// its own count of forward runs.
    pub fn child(&self) -> Self {
        Self {
            evaluations: Arc::new(AtomicUsize::new(0)),
            ..self.clone()
        }
    }

    /// Forward runs so far.
    pub fn evaluations(&self) -> usize {
        self.evaluations.load(Ordering::Relaxed)
    }
}

/// The best point seen, with what it produced.
#[derive(Debug, Clone, Default)]
pub struct Best {
    /// Unbounded point.
    pub u: Vec<f64>,
    /// Σ r².
    pub cost: f64,
    /// Residual vector.
    pub residuals: Vec<f64>,
    /// Simulated curves, one per scene.
    pub curves: Vec<Vec<[f64; 2]>>,
}

/// What every evaluation leaves behind (shared with the progress observer).
#[derive(Debug, Default)]
pub struct Log {
    /// The best point so far.
    pub best: Option<Best>,
    /// Forward runs that failed, with the reason of the last.
    pub failures: usize,
    /// The last failure's reason.
    pub last_failure: Option<String>,
    /// Why the run was stopped, if it was.
    pub stopped: Option<Stop>,
}

/// A forward run's residuals and its curves (one per scene).
type Run = (Vec<f64>, Vec<Vec<[f64; 2]>>);

/// The residual function of one start.
pub struct Objective<'a> {
    /// The forward model.
    pub forward: &'a dyn Forward,
    /// The parameter space.
    pub space: &'a Space,
    /// The measured side.
    pub residuals: &'a Targets,
    /// Budgets and cancellation.
    pub control: Control,
    /// Shared log.
    pub log: Arc<Mutex<Log>>,
    /// Evaluations in which a stop must not be an error: argmin's Nelder–Mead unwraps the
    /// cost of its initial simplex, so there a stop answers with the penalty instead.
    pub grace: usize,
    own: AtomicUsize,
}

impl std::fmt::Debug for Objective<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Objective")
            .field("space", self.space)
            .field("grace", &self.grace)
            .finish_non_exhaustive()
    }
}

impl<'a> Objective<'a> {
    /// An objective over `forward` and `residuals`.
    pub fn new(
        forward: &'a dyn Forward,
        space: &'a Space,
        residuals: &'a Targets,
        control: Control,
        log: Arc<Mutex<Log>>,
    ) -> Self {
        Self {
            forward,
            space,
            residuals,
            control,
            log,
            grace: 0,
            own: AtomicUsize::new(0),
        }
    }

    fn penalty(&self) -> Vec<f64> {
        vec![PENALTY_RESIDUAL; self.residuals.len()]
    }

    /// The residual vector at `u`, counting one forward run.
    pub fn residual_vector(&self, u: &[f64]) -> Result<Vec<f64>, Error> {
        let own = self.own.fetch_add(1, Ordering::Relaxed);
        if let Some(stop) = self.control.stop() {
            if let Ok(mut log) = self.log.lock() {
                log.stopped = Some(stop);
            }
            if own < self.grace {
                return Ok(self.penalty());
            }
            return Err(Error::new(stop));
        }
        self.control.evaluations.fetch_add(1, Ordering::Relaxed);
        Ok(self.book(u, self.run(u)))
    }

    /// The residual vectors at several points (a Jacobian's columns), the forward runs in
    /// parallel. Counted, recorded and answered in the points' order, so the result and the
    /// best point are those of one run after the other; when a stop could fall inside the
    /// batch (a budget with less room than the batch) the points run one by one instead.
    pub fn residual_vectors(&self, points: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, Error> {
        let room = self.control.stop().is_none()
            && self.control.evaluations.load(Ordering::Relaxed) + points.len()
                <= self.control.max_evaluations;
        if points.len() < 2 || !room {
            return points.iter().map(|u| self.residual_vector(u)).collect();
        }
        self.own.fetch_add(points.len(), Ordering::Relaxed);
        self.control
            .evaluations
            .fetch_add(points.len(), Ordering::Relaxed);
        let runs: Vec<_> = points.par_iter().map(|u| self.run(u)).collect();
        Ok(points
            .iter()
            .zip(runs)
            .map(|(u, run)| self.book(u, run))
            .collect())
    }

    /// One forward run's residuals and curves, or why it failed.
    fn run(&self, u: &[f64]) -> Result<Run, String> {
        if !u.iter().all(|x| x.is_finite()) {
            return Err(format!("non-finite parameter point {u:?}"));
        }
        self.forward.curves(self.space, u).and_then(|curves| {
            let r = self.residuals.evaluate(&curves);
            if r.iter().all(|x| x.is_finite()) {
                Ok((r, curves))
            } else {
                Err("the simulated curve is not finite".to_string())
            }
        })
    }

    /// Records a run (a failure at the penalty, the best point so far) and gives its
    /// residuals.
    fn book(&self, u: &[f64], run: Result<Run, String>) -> Vec<f64> {
        let (r, curves) = match run {
            Ok(ok) => ok,
            Err(why) => {
                if let Ok(mut log) = self.log.lock() {
                    log.failures += 1;
                    log.last_failure = Some(why);
                }
                (self.penalty(), Vec::new())
            }
        };
        let cost: f64 = r.iter().map(|x| x * x).sum();
        if let Ok(mut log) = self.log.lock()
            && log.best.as_ref().is_none_or(|b| cost < b.cost)
            && !curves.is_empty()
        {
            log.best = Some(Best {
                u: u.to_vec(),
                cost,
                residuals: r.clone(),
                curves,
            });
        }
        r
    }

    /// Forward-difference Jacobian of the residuals in u at `u` (where `r` = residuals there).
    pub fn jacobian(&self, u: &[f64], r: &[f64], step: f64) -> Result<Vec<Vec<f64>>, Error> {
        fd_jacobian(|points| self.residual_vectors(points), u, r, step)
    }
}

/// Forward-difference Jacobian (`columns[k][i]` = ∂rᵢ/∂uₖ); `f` gives the residuals at every
/// perturbed point at once, so its runs may go on in parallel.
pub fn fd_jacobian(
    f: impl FnOnce(&[Vec<f64>]) -> Result<Vec<Vec<f64>>, Error>,
    u: &[f64],
    r: &[f64],
    step: f64,
) -> Result<Vec<Vec<f64>>, Error> {
    let points: Vec<Vec<f64>> = (0..u.len())
        .map(|k| {
            let mut v = u.to_vec();
            v[k] += step;
            v
        })
        .collect();
    Ok(f(&points)?
        .iter()
        .map(|rk| rk.iter().zip(r).map(|(a, b)| (a - b) / step).collect())
        .collect())
}

/// An operator that evaluates several points at once (the LM Jacobian's columns).
pub trait BatchOperator: Operator<Param = Vec<f64>, Output = Vec<f64>> {
    /// The outputs at `points`, in order.
    fn apply_all(&self, points: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, Error>;
}

impl BatchOperator for &Objective<'_> {
    fn apply_all(&self, points: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, Error> {
        self.residual_vectors(points)
    }
}

impl CostFunction for &Objective<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Self::Param) -> Result<Self::Output, Error> {
        Ok(self.residual_vector(u)?.iter().map(|x| x * x).sum())
    }
}

impl Operator for &Objective<'_> {
    type Param = Vec<f64>;
    type Output = Vec<f64>;

    fn apply(&self, u: &Self::Param) -> Result<Self::Output, Error> {
        self.residual_vector(u)
    }
}
