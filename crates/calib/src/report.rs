//! What a calibration reports: fitted values with their uncertainty, the headline errors,
//! the curves, and with replicates each one's own fit.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::config::SolverConfig;
use crate::curve::CurveSummary;
use crate::replicates::ReplicateReport;
use crate::residuals::Targets;
use crate::uncertainty::Identifiability;

/// A fitted parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fitted {
    /// Fitted value (unit in the key).
    pub value: f64,
    /// Standard error (sandwich), if the Jacobian allowed one.
    pub std_error: Option<f64>,
    /// Standard error from JᵀJ with one σ² (understates it under unequal noise).
    pub std_error_jtj: Option<f64>,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Initial guess.
    pub initial: f64,
}

/// Correlations of the fitted parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Correlation {
    /// Row and column order.
    pub parameters: Vec<String>,
    /// The matrix.
    pub matrix: Vec<Vec<f64>>,
}

/// How one start ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartResult {
    /// Where it started.
    pub from: BTreeMap<String, f64>,
    /// Best Σr² it reached.
    pub best_cost: f64,
    /// Why it ended.
    pub termination: String,
    /// Where it ended (its best point).
    #[serde(default)]
    pub reached: Option<BTreeMap<String, f64>>,
}

/// The result of a calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Fitted values by key (`strength_mpa`, `fracture_energy_j_m2`, …).
    pub parameters: BTreeMap<String, Fitted>,
    /// Correlation matrix (empty when the uncertainty could not be estimated).
    pub correlation: Correlation,
    /// RMS of the force residuals in % of the measured peak.
    pub rms_error_pct_of_peak: f64,
    /// Fitted peak minus measured peak, % of the measured peak.
    pub peak_force_error_pct: f64,
    /// Fitted ∫F dCMOD over measured, minus 1, % (the Gf error at equal ligament).
    pub gf_error_pct: f64,
    /// Best Σr².
    pub cost: f64,
    /// Forward runs.
    pub evaluations: usize,
    /// Forward runs that failed (counted at a penalty).
    pub failed_evaluations: usize,
    /// Wall time (s).
    pub wall_s: f64,
    /// Whether the optimiser met its tolerance (not a budget, cancellation or failure).
    pub converged: bool,
    /// Why it ended.
    pub termination: String,
    /// What to be careful about.
    pub warnings: Vec<String>,
    /// Each start.
    pub starts: Vec<StartResult>,
    /// The fitted curve `[[cmod_mm, force_n], …]`.
    pub curve_fit: Vec<[f64; 2]>,
    /// The measured (cleaned) curve; with replicates the first (all are in `replicates`).
    pub curve_measured: Vec<[f64; 2]>,
    /// Measured curve summary (the first curve's, with replicates).
    pub measured: CurveSummary,
    /// What the data determine: eigenvalues and eigenvectors of the scaled information (none
    /// when no Jacobian could be made).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identifiability: Option<Identifiability>,
    /// With several curves: each replicate's own fit, the spread and the outliers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replicates: Option<ReplicateReport>,
    /// With microstructure realisations: their mean (which `curve_fit` is) and the band of
    /// their spread at the fitted parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realisations: Option<crate::realisations::Band>,
    /// With several scenes (specimens of one material): each scene's fitted curve and its
    /// measured curves (`curve_fit` is the first scene's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specimens: Option<Vec<SpecimenFit>>,
    /// Compared points.
    pub residual_points: usize,
    /// The configuration used.
    pub config: SolverConfig,
    /// With `fit: auto`: the candidate softening laws, their criterion and the one chosen.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<Selection>,
    /// With `fit: auto`: where E came from (the record's initial slope) and whether the data
    /// determined it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modulus: Option<ModulusFromData>,
    /// A DC(T)'s ASTM D7313 figures from the measured curve and from the fitted one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standard: Option<StandardFigures>,
    /// The fit's last forward run: the model's size, the solver level it used, and how
    /// often the forward model condensed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<crate::forward::RunInfo>,
}

/// Where a `fit: auto`'s E came from ([`crate::select`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModulusFromData {
    /// The scene's E (GPa).
    pub scene_gpa: f64,
    /// E from the record's initial slope (GPa): the fit's start.
    pub start_gpa: f64,
    /// The record's loading-line slope (N/mm), the mean over its curves.
    pub measured_slope_n_per_mm: f64,
    /// The model's elastic slope at the scene's E (N/mm).
    pub model_slope_n_per_mm: f64,
    /// Whether E was fitted (the data determine it) in the chosen candidate.
    pub fitted: bool,
    /// What was done, in words.
    pub note: String,
}

/// One candidate law's fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// `linear`, `bilinear` or `exponential`.
    pub law: String,
    /// Fitted values by key.
    pub parameters: BTreeMap<String, f64>,
    /// Free parameters k.
    pub free_parameters: usize,
    /// RMS error, % of the measured peak.
    pub rms_error_pct_of_peak: f64,
    /// Σr².
    pub cost: f64,
    /// BIC = Σr²/σ² + k·ln n.
    pub criterion: f64,
    /// Its criterion minus the chosen one's.
    pub delta: f64,
    /// Forward runs of its fit (the chosen one's profiles are counted in the result only).
    pub evaluations: usize,
    /// Wall time (s).
    pub wall_s: f64,
    /// Whether its optimiser converged.
    pub converged: bool,
    /// Why it could not be fitted, if it could not (then it is not chosen).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The candidates and the choice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// `BIC`.
    pub criterion: String,
    /// How σ² was set and the choice made.
    pub rule: String,
    /// Compared points n.
    pub points: usize,
    /// σ² used (Σr² units: squared fractions of the peak).
    pub noise_variance: f64,
    /// The record's own scatter, as a variance of the same units.
    pub data_scatter_variance: f64,
    /// Each candidate, in the order linear, bilinear, exponential.
    pub candidates: Vec<Candidate>,
    /// The chosen law.
    pub chosen: String,
}

/// A DC(T)'s ASTM D7313 figures, from the data and from the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StandardFigures {
    /// `ASTM D7313`.
    pub standard: String,
    /// The test temperature read from the record's temperature column (°C), if it has one.
    pub temperature_c: Option<f64>,
    /// From the measured (cleaned) curve; the first one with replicates.
    pub measured: crate::curve::D7313Figures,
    /// From the fitted curve.
    pub fitted: crate::curve::D7313Figures,
}

impl Calibration {
    /// Keeps the fit's last forward run (`info`) in [`Calibration::run`], and fills
    /// [`Calibration::standard`] for a DC(T) (the run knows the ligament and thickness); an
    /// SE(B) has none.
    pub fn add_run(
        &mut self,
        measured: &crate::curve::MeasuredCurve,
        info: Option<crate::forward::RunInfo>,
    ) {
        if let Some(i) = info.as_ref().filter(|i| i.specimen == "dct") {
            self.standard =
                StandardFigures::of(measured, &self.curve_fit, i.ligament_mm, i.thickness_mm);
        }
        self.run = info;
    }
}

impl StandardFigures {
    /// The figures of a fit's first measured curve and its fitted curve on a specimen with
    /// this ligament and thickness (mm); `None` for a curve too short.
    pub fn of(
        measured: &crate::curve::MeasuredCurve,
        fitted: &[[f64; 2]],
        ligament_mm: f64,
        thickness_mm: f64,
    ) -> Option<Self> {
        Some(Self {
            standard: "ASTM D7313".into(),
            temperature_c: measured.source.temperature_c,
            measured: crate::curve::d7313(&measured.points(), ligament_mm, thickness_mm)?,
            fitted: crate::curve::d7313(fitted, ligament_mm, thickness_mm)?,
        })
    }
}

/// One scene of a fit to several: its fitted curve and how it meets its measured curves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpecimenFit {
    /// The scene's name (its file or example).
    pub scene: String,
    /// The measured curves compared with it (0-based, in the order given).
    pub curves: Vec<usize>,
    /// RMS of the force residuals of those curves, % of each one's peak.
    pub rms_error_pct_of_peak: f64,
    /// Fitted peak over the mean measured peak of those curves, minus 1, %.
    pub peak_force_error_pct: f64,
    /// The scene's fitted curve `[[cmod_mm, force_n], …]`.
    pub curve_fit: Vec<[f64; 2]>,
    /// Its measured (cleaned) curves.
    pub curves_measured: Vec<Vec<[f64; 2]>>,
}

/// RMS of a residual slice (–).
pub(crate) fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// The fit's headline errors (%): RMS over every compared point of every curve; for each
/// scene its simulated peak against the mean peak of its curves, and ∫F dCMOD against each
/// curve's, averaged over the curves; the scenes' peak errors averaged.
pub(crate) struct Figures {
    pub rms_pct: f64,
    pub peak_pct: f64,
    pub gf_pct: f64,
    /// Each scene's RMS (%) over its curves' compared points.
    pub scene_rms_pct: Vec<f64>,
    /// Each scene's peak error (%).
    pub scene_peak_pct: Vec<f64>,
}

impl Figures {
    pub(crate) fn of(targets: &Targets, r: &[f64], curves: &[Vec<[f64; 2]>]) -> Self {
        let scenes = targets.scene_count().max(1);
        let mut points = Vec::new();
        let mut scene_points = vec![Vec::new(); scenes];
        for ((t, range), &s) in targets
            .curves
            .iter()
            .zip(targets.ranges())
            .zip(&targets.scenes)
        {
            let own = &r[range.start..range.start + t.cmod_mm.len()];
            points.extend_from_slice(own);
            scene_points[s].extend_from_slice(own);
        }
        let empty = Vec::new();
        let curve = |s: usize| curves.get(s).unwrap_or(&empty);
        let scene_peak: Vec<f64> = (0..scenes)
            .map(|s| {
                let end = targets.final_cmod_mm(s);
                let fit = curve(s)
                    .iter()
                    .filter(|p| p[0] <= end)
                    .map(|p| p[1])
                    .fold(0.0, f64::max);
                let peaks: Vec<f64> = targets.of_scene(s).map(|t| t.peak_force_n).collect();
                let measured = peaks.iter().sum::<f64>() / peaks.len().max(1) as f64;
                fit / measured - 1.0
            })
            .collect();
        let gf = targets
            .curves
            .iter()
            .zip(&targets.scenes)
            .map(|(t, &s)| t.area_of(curve(s)) / t.area_n_mm - 1.0)
            .sum::<f64>()
            / targets.curves.len() as f64;
        Self {
            rms_pct: 100.0 * rms(&points),
            peak_pct: 100.0 * scene_peak.iter().sum::<f64>() / scenes as f64,
            gf_pct: 100.0 * gf,
            scene_rms_pct: scene_points.iter().map(|p| 100.0 * rms(p)).collect(),
            scene_peak_pct: scene_peak.iter().map(|p| 100.0 * p).collect(),
        }
    }
}
