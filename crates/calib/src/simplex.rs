//! argmin's Nelder–Mead with a stopping rule in parameter space: argmin's own rule is an
//! absolute spread of the vertex costs, which has no natural scale here (Σr² is ~1e-8 for a
//! noiseless twin and ~1e-2 for a noisy lab curve).

use std::collections::VecDeque;

use argmin::core::{
    CostFunction, Error, IterState, KV, Problem, Solver, State, TerminationReason,
    TerminationStatus,
};
use argmin::solver::neldermead::NelderMead;

/// Nelder–Mead's state.
pub type SimplexState = IterState<Vec<f64>, (), (), (), (), f64>;

/// Nelder–Mead that stops once the best vertex has settled.
pub struct Simplex {
    inner: NelderMead<Vec<f64>, f64>,
    history: VecDeque<(Vec<f64>, f64)>,
    window: usize,
    step_tolerance: f64,
    cost_tolerance: f64,
}

impl std::fmt::Debug for Simplex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simplex")
            .field("window", &self.window)
            .field("step_tolerance", &self.step_tolerance)
            .finish_non_exhaustive()
    }
}

impl Simplex {
    /// A simplex at `start` and `start + step·eₖ`; it stops when, over the last 4(p+1)
    /// iterations, the best point moved less than `step_tolerance` (in u) and its cost fell by
    /// less than `cost_tolerance` of itself.
    pub fn new(start: &[f64], step: f64, step_tolerance: f64, cost_tolerance: f64) -> Self {
        let mut vertices = vec![start.to_vec()];
        for k in 0..start.len() {
            let mut v = start.to_vec();
            v[k] += step;
            vertices.push(v);
        }
        Self {
            inner: NelderMead::new(vertices),
            history: VecDeque::new(),
            window: 4 * (start.len() + 1),
            step_tolerance,
            cost_tolerance,
        }
    }

    fn settled(&self) -> bool {
        let (Some(first), Some(last)) = (self.history.front(), self.history.back()) else {
            return false;
        };
        if self.history.len() < self.window {
            return false;
        }
        let moved = self.history.iter().fold(0.0_f64, |m, (u, _)| {
            let d: f64 = u.iter().zip(&last.0).map(|(a, b)| (a - b) * (a - b)).sum();
            m.max(d.sqrt())
        });
        moved < self.step_tolerance && first.1 - last.1 <= self.cost_tolerance * last.1.abs()
    }
}

impl<O> Solver<O, SimplexState> for Simplex
where
    O: CostFunction<Param = Vec<f64>, Output = f64>,
{
    fn name(&self) -> &str {
        "Nelder-Mead (argmin)"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        state: SimplexState,
    ) -> Result<(SimplexState, Option<KV>), Error> {
        self.inner.init(problem, state)
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: SimplexState,
    ) -> Result<(SimplexState, Option<KV>), Error> {
        let (state, kv) = self.inner.next_iter(problem, state)?;
        if let Some(u) = state.get_param() {
            self.history.push_back((u.clone(), state.get_cost()));
            if self.history.len() > self.window {
                self.history.pop_front();
            }
        }
        Ok((state, kv))
    }

    fn terminate(&mut self, state: &SimplexState) -> TerminationStatus {
        let inner = <NelderMead<Vec<f64>, f64> as Solver<O, SimplexState>>::terminate(
            &mut self.inner,
            state,
        );
        if inner.terminated() {
            return inner;
        }
        if self.settled() {
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        } else {
            TerminationStatus::NotTerminated
        }
    }
}
