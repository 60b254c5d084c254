//! The defaults of a fit, in this one place: the library's [`crate::SolverConfig`], the CLI's flags,
//! the API's request fields and `api/openapi.yaml` (tested against the request type) take
//! theirs from here.

/// The optimiser: Levenberg–Marquardt, as the residuals are a smooth least-squares problem.
pub const OPTIMIZER: &str = "lm";
/// Most forward runs, all starts together.
pub const MAX_EVALUATIONS: usize = 150;
/// Starts.
pub const STARTS: usize = 1;
/// Seed of the start design.
pub const SEED: u64 = 0;
/// Compared curve points.
pub const POINTS: usize = 100;
/// The `fit` that chooses E and the softening law from the data ([`crate::select`]).
pub const AUTO_FIT: &str = "auto";
/// Parameters fitted when none are named: [`AUTO_FIT`].
pub const FIT: &str = AUTO_FIT;
/// Microstructure realisations per forward evaluation (1: the scene's own draw only).
pub const REALISATIONS: usize = 1;
