//! What a fit is asked to do: the optimiser, its budget and the residual options, from the
//! caller's flags or request fields, checked and defaulted ([`crate::defaults`]).

use serde::{Deserialize, Serialize};

use crate::CalibError;
use crate::defaults;
use crate::lm::LmSettings;
use crate::residuals::ResidualOptions;

/// The optimiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Nelder–Mead simplex (argmin): robust, more runs. Results written before the name was
    /// snake_case say `nelder-mead`.
    #[serde(alias = "nelder-mead")]
    NelderMead,
    /// Levenberg–Marquardt on a finite-difference Jacobian (our solver on argmin's traits);
    /// the default ([`defaults::OPTIMIZER`]).
    #[default]
    Lm,
}

impl Method {
    /// The names the optimisers are called by.
    pub const NAMES: [&'static str; 2] = ["lm", "nelder_mead"];

    /// Parses `lm` or `nelder_mead` (`nelder-mead`, the older spelling, too).
    pub fn parse(text: &str) -> Result<Self, CalibError> {
        match text.trim().to_ascii_lowercase().as_str() {
            "nelder_mead" | "nelder-mead" | "nm" => Ok(Self::NelderMead),
            "lm" | "levenberg-marquardt" | "gauss-newton" => Ok(Self::Lm),
            other => Err(CalibError::field(
                "optimizer",
                format!("unknown optimizer '{other}' (use lm or nelder_mead)"),
            )),
        }
    }

    /// The name it is called by.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lm => "lm",
            Self::NelderMead => "nelder_mead",
        }
    }
}

/// The whole solver configuration (kept in the result, so a run can be repeated).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// `lm` or `nelder_mead`.
    pub method: Method,
    /// Most forward runs, all starts together.
    pub max_evaluations: usize,
    /// Wall-time budget (s); none if absent.
    pub time_budget_s: Option<f64>,
    /// Starts: the initial guess, then points of a Halton design.
    pub starts: usize,
    /// Seed of the start design.
    pub seed: u64,
    /// Nelder–Mead: initial simplex edge in u (–).
    pub simplex_step: f64,
    /// Stop when the best point moves less than this in u (–).
    pub step_tolerance: f64,
    /// Stop when Σr² falls by less than this fraction (–).
    pub cost_tolerance: f64,
    /// Levenberg–Marquardt settings.
    pub lm: LmSettings,
    /// How residuals are formed.
    pub residuals: ResidualOptions,
    /// Whether the profile-likelihood intervals are run after the fit (`fit: auto` runs
    /// them for the chosen law only).
    pub profiles: bool,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            method: Method::default(),
            max_evaluations: defaults::MAX_EVALUATIONS,
            time_budget_s: None,
            starts: defaults::STARTS,
            seed: defaults::SEED,
            simplex_step: 0.4,
            step_tolerance: 1e-3,
            cost_tolerance: 1e-4,
            lm: LmSettings::default(),
            residuals: ResidualOptions::default(),
            profiles: true,
        }
    }
}

/// What a caller states (CLI flags, API fields), validated into a [`SolverConfig`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions<'a> {
    /// The optimiser: `lm` or `nelder_mead`.
    pub optimizer: &'a str,
    /// Most forward runs (1–10000).
    pub max_evals: usize,
    /// Starts (1–64).
    pub starts: usize,
    /// Seed of the start design.
    pub seed: u64,
    /// Wall-time budget (s, > 0).
    pub time_budget_s: Option<f64>,
    /// Compared points (10–2000).
    pub points: usize,
    /// Peak-force residual weight (≥ 0).
    pub peak_weight: f64,
    /// Gf residual weight (≥ 0).
    pub gf_weight: f64,
}

/// The longest wall-time budget a fit takes (s): a year. Far beyond any fit, and far below
/// what a `Duration` holds (a budget of 1e20 s once panicked in `Duration::from_secs_f64`).
pub const MAX_TIME_BUDGET_S: f64 = 365.0 * 86_400.0;

/// A wall-time budget in seconds as a `Duration`, or an error naming `time_budget_s`.
pub fn time_budget(seconds: Option<f64>) -> Result<Option<std::time::Duration>, CalibError> {
    let Some(t) = seconds else {
        return Ok(None);
    };
    if !(t.is_finite() && t > 0.0 && t <= MAX_TIME_BUDGET_S) {
        return Err(CalibError::field(
            "time_budget_s",
            format!("must be > 0 s and at most {MAX_TIME_BUDGET_S} s (a year), got {t}"),
        ));
    }
    std::time::Duration::try_from_secs_f64(t)
        .map(Some)
        .map_err(|e| CalibError::field("time_budget_s", format!("{t} s: {e}")))
}

impl FitOptions<'_> {
    /// The solver configuration, or the first field out of range.
    pub fn config(&self) -> Result<SolverConfig, CalibError> {
        let range = |field: &str, v: usize, lo: usize, hi: usize| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(CalibError::field(
                    field,
                    format!("must lie in {lo}–{hi}, got {v}"),
                ))
            }
        };
        range("max_evals", self.max_evals, 1, 10_000)?;
        range("starts", self.starts, 1, 64)?;
        range("points", self.points, 10, 2000)?;
        for (field, w) in [
            ("peak_weight", self.peak_weight),
            ("gf_weight", self.gf_weight),
        ] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(CalibError::field(field, format!("must be ≥ 0, got {w}")));
            }
        }
        time_budget(self.time_budget_s)?;
        let mut config = SolverConfig {
            method: Method::parse(self.optimizer)?,
            max_evaluations: self.max_evals,
            time_budget_s: self.time_budget_s,
            starts: self.starts,
            seed: self.seed,
            ..SolverConfig::default()
        };
        config.residuals.points = self.points;
        config.residuals.peak_weight = self.peak_weight;
        config.residuals.gf_weight = self.gf_weight;
        Ok(config)
    }
}
