//! The full level: the secant iteration on every particle's DOFs.

use super::iteration::{FactorCache, GaugeVector, StepFailure, StepInput, solve_step};
use super::system::System;
use super::{Level, LevelInput, LevelOutput, Problem, load_and_gauge};
use crate::error::DemError;

/// The full system: every particle's DOFs.
#[derive(Debug)]
pub struct FullLevel<'a> {
    system: System<'a>,
    load_unknown: usize,
    gauge: GaugeVector,
    cache: FactorCache,
}

impl<'a> FullLevel<'a> {
    /// Prepares the full system of a problem.
    pub fn new(problem: &Problem<'a>) -> Result<Self, DemError> {
        // Sequential factorisations: at these sizes threads cost more than they give, and the
        // service runs one scene per worker thread.
        faer::set_global_parallelism(faer::Par::Seq);
        let system = System::new(problem.assembly, problem.elements, problem.constraints)?;
        let (load_unknown, gauge) = load_and_gauge(&system, problem)?;
        Ok(Self {
            system,
            load_unknown,
            gauge,
            cache: FactorCache::default(),
        })
    }
}

impl Level for FullLevel<'_> {
    fn state_len(&self) -> usize {
        self.system.map().unknowns()
    }

    fn unknowns(&self) -> usize {
        self.system.map().unknowns()
    }

    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure> {
        let step = StepInput {
            target_m: input.target_m,
            x: input.z,
            load_n: input.load_n,
            committed: input.committed,
            tolerance_n: input.tolerance_n,
            max_iterations: input.max_iterations,
        };
        let out = solve_step(
            &self.system,
            self.load_unknown,
            &self.gauge,
            step,
            &mut self.cache,
        )?;
        Ok(LevelOutput {
            load_point_m: out.x[self.load_unknown],
            z: out.x,
            load_n: out.load_n,
            stored_j: out.eval.stored_j,
            states: out.eval.states,
            iterations: out.iterations,
        })
    }

    fn set_stale(&mut self, stale: bool) {
        self.cache.stale = stale;
    }

    fn factorisations(&self) -> usize {
        self.cache.factorisations
    }

    fn displacement(&self, z: &[f64], _load_n: f64) -> Option<Vec<f64>> {
        Some(self.system.map().expand(z))
    }

    fn easy_iterations(&self) -> usize {
        SECANT_EASY_ITERATIONS
    }
}

/// [`Level::easy_iterations`] of the full level's secant iteration.
const SECANT_EASY_ITERATIONS: usize = 20;
