//! The CMOD-controlled driver: prediction, step control, commit, energy account and stop,
//! over any [`Level`]; [`run`] drives the full level.

use super::iteration::StepFailure;
use super::level::Level;
use super::stepper::Stepper;
use super::{FullLevel, Problem, Progress, Run, RunError, Settings, StopReason};
use crate::element::Element;
use crate::error::DemError;

/// Runs the CMOD-controlled quasi-static analysis on the full system.
pub fn run(
    problem: &Problem<'_>,
    settings: &Settings,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Run, RunError> {
    settings.validate()?;
    let mut level = FullLevel::new(problem)?;
    level.iteration = settings.iteration;
    drive(&mut level, problem.elements, settings, progress)
}

/// Runs the analysis on the full system with its bonds viscoelastic: the CMOD steps are time
/// steps at the machine's rate ([`FullLevel::viscoelastic`]).
pub fn run_viscoelastic(
    problem: &Problem<'_>,
    settings: &Settings,
    bulk: &crate::viscoelastic::bulk::BulkSpec,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Run, RunError> {
    settings.validate()?;
    let mut level = FullLevel::viscoelastic(problem, bulk)?;
    level.iteration = settings.iteration;
    drive(&mut level, problem.elements, settings, progress)
}

/// Drives a level through the CMOD steps: prediction, step control, energy, stopping. Where
/// CMOD control cannot converge after its step cuts, the steps hold the energy the softening
/// bonds dissipate (dissipation control, [`path_following`](super::path_following)) until
/// the CMOD passes the point again. A run that fails keeps what converged
/// ([`RunError::partial`]).
pub fn drive(
    level: &mut dyn Level,
    elements: &[Element],
    settings: &Settings,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Run, RunError> {
    settings.validate()?;
    let mut s = Stepper::new(level.state_len(), elements, settings);
    s.following_allowed = level.follows_paths();
    match steps(&mut s, level, progress) {
        Ok(stop) => Ok(s.finish(level, stop)),
        Err(error) => Err(RunError {
            error,
            partial: Some(Box::new(s.finish(level, StopReason::Error))),
        }),
    }
}

/// Takes steps until the run stops.
fn steps(
    s: &mut Stepper<'_>,
    level: &mut dyn Level,
    progress: &mut dyn FnMut(&Progress),
) -> Result<StopReason, DemError> {
    loop {
        if let Some(stop) = s.limit_reached() {
            return Ok(stop);
        }
        let Some((control, step)) = s.control(level) else {
            continue;
        };
        let out = match level.solve_step(s.input(control, step)) {
            Ok(out) => out,
            Err(StepFailure::Error(e)) => return Err(e),
            Err(StepFailure::NotConverged {
                residual_n,
                element,
            }) => {
                s.cut(level, step, residual_n, element)?;
                continue;
            }
        };
        if let Some(stop) = s.try_accept(level, out, step, progress)? {
            return Ok(stop);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::level::{LevelInput, LevelOutput};
    use super::*;

    /// A level whose every step fails with the residual `per_m`·(CMOD step) + `offset_n`.
    struct Failing {
        per_m: f64,
        offset_n: f64,
        tries: usize,
    }

    impl Level for Failing {
        fn state_len(&self) -> usize {
            2
        }
        fn unknowns(&self) -> usize {
            2
        }
        fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure> {
            self.tries += 1;
            Err(StepFailure::NotConverged {
                residual_n: self.per_m * input.control.target() + self.offset_n,
                element: None,
            })
        }
        fn set_stale(&mut self, _stale: bool) {}
        fn factorisations(&self) -> usize {
            0
        }
        fn displacement(&self, _z: &[f64], _load_n: f64) -> Option<Vec<f64>> {
            None
        }
    }

    fn settings() -> Settings {
        Settings {
            initial_step_m: 2e-6,
            min_step_m: 1e-10,
            max_step_m: 1e-5,
            max_cmod_m: 1e-3,
            stop_force_n: 1.0,
            tolerance_n: 1e-3,
            max_iterations: 10,
            max_force_change: 0.1,
            max_curve_error: 0.0,
            max_steps: 100,
            iteration: Default::default(),
        }
    }

    /// The seed's DC(T) at R = 0.35 mm cut a first step whose residual fell in proportion to
    /// it 14 times (a minimum of 60 iterations each) before its caller could retry another
    /// first increment: the second such cut now ends the run with a typed error.
    #[test]
    fn regression_a_scale_free_first_step_was_cut_down_to_the_smallest_step() {
        let mut level = Failing {
            per_m: 4e7,
            offset_n: 0.0,
            tries: 0,
        };
        let err = drive(&mut level, &[], &settings(), &mut |_| {}).expect_err("fails");
        assert_eq!(
            level.tries, 2,
            "gave up at the first cut whose residual scaled"
        );
        match err.error {
            DemError::ScaleFreeFirstStep {
                cmod_mm,
                residual_n,
            } => {
                assert!((cmod_mm - 1e-3).abs() < 1e-15, "{cmod_mm}");
                assert!((residual_n - 40.0).abs() < 1e-9, "{residual_n}");
            }
            e => panic!("expected a scale-free first step, got {e}"),
        }
        // A residual that does not scale with the step is cut down to the smallest step.
        let mut level = Failing {
            per_m: 4e7,
            offset_n: 1.0,
            tries: 0,
        };
        let err = drive(&mut level, &[], &settings(), &mut |_| {}).expect_err("fails");
        assert!(
            matches!(err.error, DemError::NoConvergence { step: 1, .. }),
            "{}",
            err.error
        );
        assert_eq!(level.tries, 15, "2 µm halved to below 0.1 nm");
    }
}
