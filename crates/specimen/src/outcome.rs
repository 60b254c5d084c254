//! What a simulation returns: the finished [`Simulation`], or the [`SimulateError`] that
//! stopped it (with the converged part of a run that failed after some steps).

use fracfit_dem::DemError;
use fracfit_dem::quasi_static::Record;

use crate::error::SceneError;
use crate::model::Model;
use crate::post::crack::CrackEvent;
use crate::summary::Summary;

/// A finished simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The summary.
    pub summary: Summary,
    /// Every step's record.
    pub records: Vec<Record>,
    /// Every bond failure.
    pub crack_events: Vec<CrackEvent>,
    /// The model that ran (for pictures).
    pub model: Model,
}

/// Why a simulation failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SimulateError {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The solver failed (no convergence, singular system).
    #[error("solver: {0}")]
    Solver(DemError),
    /// The solver failed after some steps converged: the run up to the last of them (its
    /// curve, crack events and energy account), marked by its `stop_reason`.
    #[error(
        "solver: {error} (the run is kept to its last converged step, CMOD {:.4} mm, {:.1} N)",
        partial.0.summary.final_cmod_mm,
        partial.0.summary.final_force_n
    )]
    Incomplete {
        /// What stopped it.
        error: DemError,
        /// What converged before it.
        partial: PartialSimulation,
    },
}

/// The converged part of a simulation that failed.
#[derive(Debug, Clone)]
pub struct PartialSimulation(pub Box<Simulation>);

impl PartialEq for PartialSimulation {
    fn eq(&self, other: &Self) -> bool {
        self.0.summary == other.0.summary && self.0.records == other.0.records
    }
}

impl SimulateError {
    /// The solver's error, whether or not a partial run came with it.
    pub fn solver_error(&self) -> Option<&DemError> {
        match self {
            SimulateError::Solver(e) | SimulateError::Incomplete { error: e, .. } => Some(e),
            SimulateError::Scene(_) => None,
        }
    }

    /// The converged part of a run that failed, if any step converged.
    pub fn partial(&self) -> Option<&Simulation> {
        match self {
            SimulateError::Incomplete { partial, .. } => Some(&partial.0),
            _ => None,
        }
    }
}

impl From<DemError> for SimulateError {
    fn from(e: DemError) -> Self {
        SimulateError::Solver(e)
    }
}

impl From<fracfit_dem::quasi_static::RunError> for SimulateError {
    fn from(e: fracfit_dem::quasi_static::RunError) -> Self {
        SimulateError::Solver(e.error)
    }
}
