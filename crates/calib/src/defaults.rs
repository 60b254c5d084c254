//! The defaults of a fit, in this one place: the library's [`crate::SolverConfig`], the CLI's flags,
//! the API's request fields and `api/openapi.yaml` (tested against the request type) take
//! theirs from here.

/// Solver name: Levenberg–Marquardt, as the residuals are a smooth least-squares problem.
pub const SOLVER: &str = "lm";
/// Most forward runs, all starts together.
pub const MAX_EVALUATIONS: usize = 150;
/// Starts.
pub const STARTS: usize = 1;
/// Seed of the start design.
pub const SEED: u64 = 0;
/// Compared curve points.
pub const POINTS: usize = 100;
/// Parameters fitted when none are named: `auto`, E and the softening law chosen from the
/// data ([`crate::select`]).
pub const FIT: &str = crate::select::AUTO;
/// Microstructure realisations per forward evaluation (1: the scene's own draw only).
pub const REALISATIONS: usize = 1;
