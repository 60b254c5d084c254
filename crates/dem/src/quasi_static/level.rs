//! What the driver asks of a way of solving one CMOD step ([`Level`]): the step's input and
//! output, and the residual a step must reach. Its own module, so that the driver
//! (`drive`) and its state between steps (`stepper`) both use it and neither the other's.

use super::iteration::StepFailure;
use super::path_following::{Control, Followed};
use crate::element::ElementState;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_residual_tolerance_is_the_absolute_one_or_a_share_of_a_small_load() {
        assert_eq!(residual_tolerance_n(0.02, 1000.0), 0.02);
        assert_eq!(residual_tolerance_n(0.02, -1000.0), 0.02);
        assert!((residual_tolerance_n(0.02, 0.33) - 0.33e-3).abs() < 1e-15);
        assert_eq!(residual_tolerance_n(0.02, 0.0), 0.02e-6);
    }
}
