//! Calibration of bonded-particle fracture models against measured force–CMOD curves.
//!
//! Stages: [`curve`] reads and cleans a lab file; [`residuals`] picks the compared points;
//! [`params`] maps bounded parameters (global or a phase's own) to unbounded ones; [`forward`]
//! runs the scene; [`objective`] is what argmin minimises (with budgets and cancellation);
//! [`simplex`] and [`lm`] are the two solvers; [`progress`] reports each iteration;
//! [`uncertainty`] gives standard errors and the information's eigen-analysis; [`profile`]
//! gives profile-likelihood intervals; [`identify`] words the identifiability warnings;
//! [`replicates`] reports replicate specimens; [`joint`] fits specimens of several scenes; [`realisations`] averages microstructure draws; [`report`] holds the result; [`calibrate`]
//! ties them together; [`twin`] makes synthetic "measured" curves for the regression tests.

pub mod calibrate;
pub mod config;
pub mod curve;
pub mod defaults;
pub mod forward;
pub mod halton;
pub mod identify;
pub mod joint;
pub mod lm;
pub mod objective;
pub mod params;
pub mod profile;
pub mod progress;
pub mod realisations;
pub mod replicates;
pub mod report;
pub mod residuals;
pub mod select;
pub mod simplex;
pub mod twin;
pub mod uncertainty;

pub use calibrate::{
    Calibration, Calibrator, FitOptions, Method, Progress, ProgressSink, SolverConfig, calibrate,
};
pub use curve::{ColumnChoice, CurveError, ForceUnit, MeasuredCurve, ReadOptions};
pub use forward::{Forward, SceneForward};
pub use objective::{Control, Stop};
pub use params::{Param, ParamOverride, Space};

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// A request field is wrong.
    #[error("{field}: {reason}")]
    Field {
        /// The field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The measured curve was refused.
    #[error("measured curve: {0}")]
    Curve(#[from] CurveError),
    /// The scene was refused.
    #[error(transparent)]
    Scene(#[from] fracfit_specimen::SceneError),
    /// Stopped before any forward run succeeded.
    #[error("stopped before any forward run succeeded: {0}")]
    Stopped(Stop),
    /// The optimiser failed.
    #[error("solver: {0}")]
    Solver(String),
    /// A forward run failed where it cannot be scored (a twin curve).
    #[error("forward run: {0}")]
    Forward(String),
}

impl CalibError {
    /// A field error.
    pub fn field(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Field {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
