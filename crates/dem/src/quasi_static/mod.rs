//! Quasi-static implicit solver under CMOD control: the driver and the full level (the levels
//! are listed in ARCHITECTURE.md).
//!
//! Stages, one module each: [`system`] (forces and the iteration matrix), [`iteration`] (one
//! step by a bordered secant iteration), `newton` (one step by Newton's method with the
//! consistent tangent), [`FullLevel`] (either on every DOF, [`Iteration`]),
//! [`path_following`] (what a step holds fixed, and the machine's curve of a traced path),
//! and this driver (adaptive steps, energy, stop) over any [`Level`], whose state between
//! steps and each stage of a step are `stepper`'s.
//!
//! Energy at every step: the external work W = ∫P dΔ (trapezoidal, P the load on the load
//! group and Δ its displacement) must equal the stored elastic energy plus the energy
//! dissipated by bond damage and by friction; the relative imbalance is recorded.

mod drive;
mod full;
pub mod iteration;
mod level;
mod newton;
pub mod path_following;
mod stepper;
pub mod system;

pub use drive::{drive, run, run_viscoelastic};
pub use full::FullLevel;
pub(crate) use full::time_step_s;
pub use level::{Level, LevelInput, LevelOutput, RELATIVE_TOLERANCE, residual_tolerance_n};
pub use path_following::{Control, SnapBack};

use crate::DOFS_PER_PARTICLE;
use crate::constraints::{Component, Constraints, GroupId};
use crate::dofs::Slot;
use crate::element::{Element, ElementState};
use crate::error::DemError;
use crate::model::Assembly;
use iteration::GaugeVector;
use system::System;

/// One term of the CMOD gauge: `coefficient` × displacement of a particle's DOF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaugeTerm {
    /// Particle index.
    pub particle: usize,
    /// Which DOF.
    pub component: Component,
    /// Coefficient (–).
    pub coefficient: f64,
}

/// A loaded specimen: what to solve.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// Particles (rigid bodies included) and elastic bonds.
    pub assembly: &'a Assembly,
    /// Cohesive bonds and contacts.
    pub elements: &'a [Element],
    /// Supports and ties, including the load group.
    pub constraints: &'a Constraints,
    /// The group the load P acts on; its displacement is the load-point displacement.
    pub load_group: GroupId,
    /// CMOD = Σ coefficient·u over these terms.
    pub gauge: &'a [GaugeTerm],
}

/// How the full level iterates a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Iteration {
    /// The secant stiffness with Anderson acceleration: positive definite through
    /// softening, one factor kept over many iterations, linear convergence.
    #[default]
    Secant,
    /// Newton with the consistent tangent, by sparse LU of the bordered system: quadratic
    /// convergence where the laws are smooth, one factorisation per iteration.
    Newton,
    /// The secant iteration until a step does not converge; that step and every one after
    /// it by Newton, a step Newton does not converge retried by the secant iteration. Where
    /// the secant iteration converges throughout, the run is the secant run, bit for bit.
    Auto,
}

/// Where `"auto"` ([`Iteration::Auto`]) changed iteration.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Switches {
    /// The predicted CMOD (m) of the step the secant iteration did not converge, from which
    /// Newton iterated.
    pub newton_from_m: Option<f64>,
    /// The predicted CMOD (m) of each later step Newton did not converge and the secant
    /// iteration was given.
    pub secant_retries_at_m: Vec<f64>,
}

/// Step control and stopping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// First CMOD increment (m).
    pub initial_step_m: f64,
    /// Smallest increment before giving up (m).
    pub min_step_m: f64,
    /// Largest increment (m).
    pub max_step_m: f64,
    /// Stop at this CMOD (m).
    pub max_cmod_m: f64,
    /// Stop once the force falls below this after the peak (N).
    pub stop_force_n: f64,
    /// Force residual tolerance (N).
    pub tolerance_n: f64,
    /// Iterations per step before the step is cut.
    pub max_iterations: usize,
    /// Largest change of force per step, as a fraction of the peak so far.
    pub max_force_change: f64,
    /// Largest gap between the curve and the chord of one step, as a fraction of the peak so
    /// far (0: no limit). Bounds the step where the slope turns, as at the peak.
    pub max_curve_error: f64,
    /// Safety cap on the number of steps.
    pub max_steps: usize,
    /// How the full level iterates (the condensed levels have their own iteration).
    pub iteration: Iteration,
}

impl Settings {
    /// Checks the settings, naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        use crate::error::require_positive;
        require_positive("initial_step", self.initial_step_m)?;
        require_positive("min_step", self.min_step_m)?;
        require_positive("max_step", self.max_step_m)?;
        require_positive("max_cmod", self.max_cmod_m)?;
        require_positive("stop_force", self.stop_force_n)?;
        require_positive("tolerance", self.tolerance_n)?;
        require_positive("max_force_change", self.max_force_change)?;
        crate::error::require_non_negative("max_curve_error", self.max_curve_error)?;
        if self.max_iterations == 0 {
            return Err(DemError::invalid("max_iterations", "must be at least 1"));
        }
        if self.max_steps == 0 {
            return Err(DemError::invalid("max_steps", "must be at least 1"));
        }
        if self.min_step_m > self.max_step_m {
            return Err(DemError::invalid(
                "min_step",
                format!("must not exceed max_step ({} m)", self.max_step_m),
            ));
        }
        Ok(())
    }
}

/// One converged step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    /// CMOD (m).
    pub cmod_m: f64,
    /// Load (N).
    pub force_n: f64,
    /// Load-point displacement (m).
    pub load_point_m: f64,
    /// External work so far (J).
    pub external_work_j: f64,
    /// Elastic energy stored (J).
    pub stored_j: f64,
    /// Energy dissipated by bond damage (J).
    pub dissipated_j: f64,
    /// Energy dissipated by friction (J).
    pub friction_j: f64,
    /// Energy dissipated by a viscoelastic bulk's dashpots (J; 0 for an elastic bulk).
    pub viscous_j: f64,
    /// Failed bonds.
    pub failed_bonds: usize,
    /// Iterations of this step.
    pub iterations: usize,
}

impl Record {
    /// |W − (stored + dissipated + friction + viscous)| / max(|W|, that sum), 0 before any
    /// energy is in the system.
    pub fn energy_balance_error(&self) -> f64 {
        let inside = self.stored_j + self.dissipated_j + self.friction_j + self.viscous_j;
        let scale = self.external_work_j.abs().max(inside);
        if scale <= 0.0 {
            return 0.0;
        }
        (self.external_work_j - inside).abs() / scale
    }
}

/// Why the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The force fell below the stop force after the peak.
    StopForce,
    /// CMOD reached its maximum.
    MaxCmod,
    /// The step cap was reached.
    MaxSteps,
    /// A step failed ([`RunError`] holds the error); the run is what converged before it.
    Error,
}

/// A run that ended on an error, with what it computed up to its last converged step: a
/// scene that fails deep in its tail still has a curve, crack events and an energy account.
#[derive(Debug, thiserror::Error)]
#[error("{error}")]
pub struct RunError {
    /// What stopped it.
    pub error: DemError,
    /// The steps that converged (`stop` is [`StopReason::Error`]); none where the run failed
    /// before its first step (an invalid setting, a singular system).
    pub partial: Option<Box<Run>>,
}

impl From<DemError> for RunError {
    fn from(error: DemError) -> Self {
        Self {
            error,
            partial: None,
        }
    }
}

impl From<RunError> for DemError {
    fn from(e: RunError) -> Self {
        e.error
    }
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct Run {
    /// Step records, starting with the unloaded state.
    pub records: Vec<Record>,
    /// Total iterations.
    pub iterations: usize,
    /// Factorisations of the iteration matrix.
    pub factorisations: usize,
    /// Why it stopped.
    pub stop: StopReason,
    /// Final element states.
    pub states: Vec<ElementState>,
    /// Final global displacements (empty if the level cannot give them).
    pub displacement: Vec<f64>,
    /// Unknowns solved for.
    pub unknowns: usize,
    /// Every bond failure, in the order of the steps.
    pub failures: Vec<Failure>,
    /// Where the traced path snapped back (the CMOD fell): the jumps of the machine's curve.
    pub snap_backs: Vec<SnapBack>,
    /// Steps taken under path following rather than CMOD control.
    pub followed_steps: usize,
    /// Each accepted step's largest residual at each iterate (N), `records[k + 1]`'s at k;
    /// empty lists where the level does not report them.
    pub residuals_n: Vec<Vec<f64>>,
    /// Where `"auto"` changed iteration ([`Level::switches`]).
    pub switches: Switches,
}

/// A cohesive bond that failed in a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Failure {
    /// Index of the element.
    pub element: usize,
    /// Step (1-based, as in the records).
    pub step: usize,
    /// CMOD at the end of the step (m).
    pub cmod_m: f64,
    /// Force at the end of the step (N).
    pub force_n: f64,
    /// Sliding share of the effective opening at failure (0 tension … 1 shear).
    pub shear_share: f64,
}

/// Progress after each step, for a caller that reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Steps done.
    pub step: usize,
    /// Fraction of the way to the maximum CMOD or past the peak to the stop force, 0–1.
    pub fraction: f64,
    /// The last record.
    pub record: Record,
}

pub(crate) fn gauge_vector(
    system: &System<'_>,
    gauge: &[GaugeTerm],
) -> Result<GaugeVector, DemError> {
    let mut g = vec![0.0; system.map().unknowns()];
    let mut offset_m = 0.0;
    for t in gauge {
        let k = DOFS_PER_PARTICLE * t.particle + t.component as usize;
        match system.map().slots().get(k) {
            Some(Slot::Unknown(r, f)) => g[*r] += t.coefficient * f,
            Some(Slot::Known(v)) => offset_m += t.coefficient * v,
            None => {
                return Err(DemError::ParticleIndex {
                    field: "gauge".into(),
                    index: t.particle,
                    count: system.map().slots().len() / DOFS_PER_PARTICLE,
                });
            }
        }
    }
    if g.iter().all(|v| *v == 0.0) {
        return Err(DemError::invalid(
            "gauge",
            "the CMOD gauge has no free degree of freedom",
        ));
    }
    Ok(GaugeVector { g, offset_m })
}

/// Σ δn over elements `bonds` as a gauge on the unknowns: δn = n·(u_j − u_i).
pub(crate) fn opening_gauge(
    system: &System<'_>,
    bonds: &[usize],
    weights: &[f64],
) -> Result<GaugeVector, DemError> {
    let mut terms = Vec::with_capacity(4 * bonds.len());
    for (&k, &w) in bonds.iter().zip(weights) {
        let e = system
            .elements
            .get(k)
            .ok_or_else(|| DemError::invalid("control", format!("no element {k} to follow")))?;
        let (nx, ny) = (e.geometry.nx, e.geometry.ny);
        for (particle, sign) in [(e.i, -1.0), (e.j, 1.0)] {
            for (component, c) in [(Component::Ux, nx), (Component::Uy, ny)] {
                terms.push(GaugeTerm {
                    particle,
                    component,
                    coefficient: w * sign * c,
                });
            }
        }
    }
    gauge_vector(system, &terms)
}

/// The load group's unknown and the CMOD gauge of a problem on its system.
pub(crate) fn load_and_gauge(
    system: &System<'_>,
    problem: &Problem<'_>,
) -> Result<(usize, GaugeVector), DemError> {
    let load = system
        .map()
        .group_unknown(problem.load_group)
        .ok_or_else(|| DemError::invalid("load_group", "no DOF is tied to the load group"))?;
    Ok((load, gauge_vector(system, problem.gauge)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The balance error was reported as 0 whenever the external work was not positive, which
    /// hid a load point that had run away.
    #[test]
    fn regression_energy_balance_error_hid_negative_work() {
        let r = Record {
            external_work_j: -5.0,
            dissipated_j: 1.0,
            ..Record::default()
        };
        assert!(r.energy_balance_error() > 1.0);
        assert_eq!(Record::default().energy_balance_error(), 0.0);
    }
}
