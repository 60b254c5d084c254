//! The CMOD-controlled driver: prediction, step control, commit, energy account and stop,
//! over any [`Level`]; [`run`] drives the full level.

use super::iteration::StepFailure;
use super::path_following::{Control, Followed};
use super::stepper::Stepper;
use super::{FullLevel, Problem, Progress, Run, RunError, Settings, StopReason};
use crate::element::{Element, ElementState};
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

/// One way of solving a CMOD step: the full system, or a condensed one.
pub trait Level {
    /// Length of the state vector z the driver extrapolates between steps.
    fn state_len(&self) -> usize;
    /// Unknowns of the level, as reported.
    fn unknowns(&self) -> usize;
    /// Solves one step.
    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure>;
    /// Asks for a fresh iteration matrix before the next iteration.
    fn set_stale(&mut self, stale: bool);
    /// Factorisations made so far.
    fn factorisations(&self) -> usize;
    /// Where the level changed iteration (the full level under `"auto"`).
    fn switches(&self) -> super::Switches {
        super::Switches::default()
    }
    /// Hears every accepted step (a level that watches something updates it here).
    fn committed(&mut self, _out: &LevelOutput) {}
    /// Global displacements for state z, if the level can give them.
    fn displacement(&self, z: &[f64], load_n: f64) -> Option<Vec<f64>>;
    /// What a [`Control::Dissipation`] over `followed` holds, Σ wₖ·δnₖ, at state z (J). The
    /// condensed levels' state is each element's (normal, shear) opening, read here; the full
    /// level, whose state is displacements, overrides it.
    fn dissipation_j(&self, z: &[f64], followed: &Followed) -> f64 {
        followed.dissipation_j(|k| z.get(2 * k).copied().unwrap_or(0.0))
    }
    /// Whether a step may hold the dissipation instead of the CMOD. A viscoelastic bulk
    /// cannot: its time step is the CMOD increment over the machine's rate.
    fn follows_paths(&self) -> bool {
        true
    }
    /// The CMOD step the level takes when the step control asks for `step_m` (m): the reduced
    /// level with a viscoelastic bulk condenses once per Δt, so it keeps its steps on a
    /// ladder. The last step to the largest CMOD is taken as asked.
    fn admissible_step_m(&self, step_m: f64) -> f64 {
        step_m
    }
    /// Iterations a step may take and still let the next step grow and keep the factor. A
    /// Newton level converges in a few; the secant iteration converges linearly, in about
    /// ten, and counting it as struggling kept its steps at the first step's size.
    fn easy_iterations(&self) -> usize {
        6
    }
}

/// Largest force residual as a share of the load (–). Below `tolerance_n / RELATIVE_TOLERANCE`
/// of load the absolute tolerance alone would accept an iterate whose residual is a sizeable
/// share of the load: a DC(T) whose first step was cut to 0.3 N then ended 2 % out of
/// balance with a tolerance of 0.02 N.
pub const RELATIVE_TOLERANCE: f64 = 1e-3;

/// The force residual a step at load `load_n` must reach: the absolute tolerance, or
/// [`RELATIVE_TOLERANCE`] of the load where that is smaller (never below a millionth of the
/// absolute tolerance, which rounding can reach).
pub fn residual_tolerance_n(tolerance_n: f64, load_n: f64) -> f64 {
    (RELATIVE_TOLERANCE * load_n.abs()).clamp(1e-6 * tolerance_n, tolerance_n)
}

/// What a level's step needs.
#[derive(Debug)]
pub struct LevelInput<'s> {
    /// What the step holds fixed, and its target.
    pub control: Control,
    /// Predicted state.
    pub z: Vec<f64>,
    /// Predicted load (N).
    pub load_n: f64,
    /// Committed element states.
    pub committed: &'s [ElementState],
    /// Force residual tolerance (N).
    pub tolerance_n: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

/// A converged step of a level.
#[derive(Debug, Clone)]
pub struct LevelOutput {
    /// State.
    pub z: Vec<f64>,
    /// CMOD (m).
    pub cmod_m: f64,
    /// Load (N).
    pub load_n: f64,
    /// Element states to commit.
    pub states: Vec<ElementState>,
    /// Elastic energy (J), a viscoelastic bulk's arms included.
    pub stored_j: f64,
    /// Viscous energy a viscoelastic bulk has dissipated so far (J; 0 when elastic).
    pub viscous_j: f64,
    /// What the trapezoid of P·dΔ misses of the step's work (J; 0 when elastic): a
    /// viscoelastic bulk's force is curved within a step ([`crate::viscoelastic::bulk::BulkTrial`]).
    pub work_defect_j: f64,
    /// Load-point displacement (m).
    pub load_point_m: f64,
    /// Iterations used.
    pub iterations: usize,
    /// The largest residual at each iterate (N), where the level reports it.
    pub residuals_n: Vec<f64>,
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

    #[test]
    fn the_residual_tolerance_is_the_absolute_one_or_a_share_of_a_small_load() {
        assert_eq!(residual_tolerance_n(0.02, 1000.0), 0.02);
        assert_eq!(residual_tolerance_n(0.02, -1000.0), 0.02);
        assert!((residual_tolerance_n(0.02, 0.33) - 0.33e-3).abs() < 1e-15);
        assert_eq!(residual_tolerance_n(0.02, 0.0), 0.02e-6);
    }
}
