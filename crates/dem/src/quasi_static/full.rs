//! The full level: the secant iteration on every particle's DOFs.

use super::iteration::{FactorCache, GaugeVector, StepFailure, StepInput, solve_step};
use super::path_following::Followed;
use super::system::System;
use super::{Control, Level, LevelInput, LevelOutput, Problem, load_and_gauge, opening_gauge};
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
        let following;
        let gauge = match &input.control {
            Control::Cmod { .. } => &self.gauge,
            Control::Dissipation { followed, .. } => {
                following = opening_gauge(&self.system, &followed.bonds, &followed.rates_n)
                    .map_err(StepFailure::Error)?;
                &following
            }
        };
        let step = StepInput {
            target_m: input.control.target(),
            x: input.z,
            load_n: input.load_n,
            committed: input.committed,
            tolerance_n: input.tolerance_n,
            max_iterations: input.max_iterations,
        };
        let out = solve_step(
            &self.system,
            self.load_unknown,
            gauge,
            step,
            &mut self.cache,
        )?;
        Ok(LevelOutput {
            cmod_m: self.gauge.value(&out.x),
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

    fn dissipation_j(&self, z: &[f64], followed: &Followed) -> f64 {
        let u = self.system.map().expand(z);
        let at = |p: usize, c: usize| u[crate::DOFS_PER_PARTICLE * p + c];
        followed.dissipation_j(|k| {
            self.system.elements.get(k).map_or(0.0, |e| {
                let g = e.geometry;
                g.nx * (at(e.j, 0) - at(e.i, 0)) + g.ny * (at(e.j, 1) - at(e.i, 1))
            })
        })
    }
}

/// [`Level::easy_iterations`] of the full level's secant iteration.
const SECANT_EASY_ITERATIONS: usize = 20;
