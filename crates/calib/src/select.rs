//! `fit: auto`, the default: what the record says about E and the softening law.
//!
//! 1. **E from the initial slope.** One forward run at the scene's values gives the model's
//!    elastic slope (its first step, before any bond softens); the record's loading line
//!    ([`crate::curve::loading_line`], the steepest 10 %-of-peak window) gives the measured
//!    one. Every elastic stiffness is proportional to E at fixed ν, so E starts at
//!    E_scene · measured / model.
//! 2. **The candidates.** Linear, bilinear (both kink ratios free) and exponential softening,
//!    each fitting strength, fracture energy and E, run side by side. Where the fit leaves
//!    E's relative standard error above [`MODULUS_DETERMINED`], the data do not determine
//!    it: that candidate is fitted again with E held at the slope's value.
//! 3. **The choice.** By the Bayesian information criterion with a known noise variance,
//!    BIC = Σr²/σ² + k·ln n (n compared points, k free parameters), σ² the residual
//!    variance of the richest candidate (Mallows' choice: a model rich enough to fit leaves
//!    noise) and no less than the record's own scatter. An extra parameter must lower Σr²
//!    by ln n ≈ 4.6 σ² to be kept, so a linear record is not given a bilinear law.
//!
//! A fit of several scenes, of a microstructure or of a viscoelastic bulk is not a candidate
//! fit: `auto` there fits strength and fracture energy ([`FALLBACK_FIT`]), and says so.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

use fracfit_specimen::Scene;
use fracfit_specimen::scene::SofteningName;
use rayon::prelude::*;

use crate::CalibError;
use crate::calibrate::{Calibration, Calibrator, SolverConfig, started_at};
use crate::curve::{MeasuredCurve, loading_line};
use crate::joint::FitModel;
use crate::objective::Control;
use crate::params::{Param, Space};
use crate::progress::ProgressSink;

/// The `fit` value that asks for this (defined with the defaults, which `calibrate` reads).
pub use crate::defaults::AUTO_FIT as AUTO;

/// What `auto` fits where candidates do not apply.
pub const FALLBACK_FIT: &str = "strength,fracture_energy";

/// Largest relative standard error of E at which the data determine it (–).
pub const MODULUS_DETERMINED: f64 = 0.10;

pub use crate::report::{Candidate, ModulusFromData, Selection};

/// What an `auto` fit needs.
#[derive(Debug)]
pub struct AutoFit<'a> {
    /// The scene (its values are the start; its softening is replaced by each candidate's).
    pub scene: &'a Scene,
    /// Its name in results.
    pub scene_name: &'a str,
    /// Microstructure realisations per run (1 for a homogeneous scene).
    pub realisations: usize,
    /// The measured curves (replicates of the scene).
    pub measured: &'a [MeasuredCurve],
    /// The configuration (budgets are per candidate).
    pub config: SolverConfig,
}

/// Whether candidate laws apply to this scene, or why not.
pub fn refusal(scene: &Scene) -> Option<&'static str> {
    if scene.microstructure.is_some() {
        Some("a heterogeneous scene's softening is its phases'")
    } else if scene.material.viscoelastic.is_some() {
        Some("a viscoelastic bulk's modulus follows its Prony series")
    } else {
        None
    }
}

fn law_name(law: SofteningName) -> &'static str {
    match law {
        SofteningName::Linear => "linear",
        SofteningName::Bilinear => "bilinear",
        SofteningName::Exponential => "exponential",
    }
}

/// The scatter of a curve about a smooth one, as a variance in squared fractions of its
/// peak: the second differences of neighbouring points, over 6 (white noise's).
pub fn scatter_variance(curve: &MeasuredCurve) -> f64 {
    let f = &curve.force_n;
    let peak = f.iter().copied().fold(0.0, f64::max);
    if f.len() < 3 || peak <= 0.0 {
        return 0.0;
    }
    let sum: f64 = f
        .windows(3)
        .map(|w| (w[0] - 2.0 * w[1] + w[2]).powi(2))
        .sum();
    sum / (6.0 * (f.len() - 2) as f64) / (peak * peak)
}

impl AutoFit<'_> {
    fn model(&self, scene: &Scene, space: &Space) -> Result<FitModel, CalibError> {
        let scenes = [(self.scene_name.to_string(), scene.clone())];
        let curve_scene = vec![0; self.measured.len()];
        FitModel::new(
            &scenes,
            &curve_scene,
            self.realisations,
            self.measured,
            space,
        )
    }

    /// E from the record's initial slope: one forward run at the scene's values.
    pub fn modulus_start(&self, control: &Control) -> Result<ModulusFromData, CalibError> {
        let e0 = self.scene.material.youngs_modulus_gpa;
        let space = Space::new(self.scene, &[Param::YoungsModulus], &BTreeMap::new())?;
        let model = self.model(self.scene, &space)?;
        if let Some(stop) = control.stop() {
            return Err(CalibError::Stopped(stop));
        }
        let curve = model
            .forward()
            .curve(&space, &space.unbounded(&[e0]))
            .map_err(CalibError::Forward)?;
        let model_slope = curve
            .iter()
            .find(|p| p[0] > 0.0 && p[1] > 0.0)
            .map(|p| p[1] / p[0])
            .ok_or_else(|| CalibError::Forward("the model's curve has no loading point".into()))?;
        let slopes: Vec<f64> = self
            .measured
            .iter()
            .filter_map(|c| loading_line(&c.cmod_mm, &c.force_n, 0.0).map(|l| l.0))
            .collect();
        if slopes.is_empty() {
            return Err(CalibError::field(
                "data",
                "no loading line: too few points between 0 and half the peak",
            ));
        }
        let measured_slope = slopes.iter().sum::<f64>() / slopes.len() as f64;
        let (lo, hi) = Param::YoungsModulus.default_bounds(e0);
        let start = (e0 * measured_slope / model_slope).clamp(1.0001 * lo, 0.9999 * hi);
        Ok(ModulusFromData {
            scene_gpa: e0,
            start_gpa: start,
            measured_slope_n_per_mm: measured_slope,
            model_slope_n_per_mm: model_slope,
            fitted: true,
            note: format!(
                "E starts at {start:.3} GPa: the scene's {e0} GPa times the record's loading \
                 slope {measured_slope:.0} N/mm over the model's elastic slope \
                 {model_slope:.0} N/mm"
            ),
        })
    }

    /// One candidate fitted from E = `e_gpa` (E free unless `fix_modulus`), without
    /// profiles.
    fn fit_candidate(
        &self,
        law: SofteningName,
        e_gpa: f64,
        fix_modulus: bool,
        control: &Control,
        sink: &ProgressSink,
    ) -> Result<Fitted, CalibError> {
        let mut scene = self.scene.clone();
        scene.material.softening = law;
        scene.material.youngs_modulus_gpa = e_gpa;
        let mut params = vec![Param::Strength, Param::FractureEnergy];
        if !fix_modulus {
            params.push(Param::YoungsModulus);
        }
        if law == SofteningName::Bilinear {
            params.extend([Param::KinkOpeningRatio, Param::KinkForceRatio]);
        }
        let space = Space::new(&scene, &params, &BTreeMap::new())?;
        let model = self.model(&scene, &space)?;
        let result = Calibrator {
            forward: model.forward(),
            space: space.clone(),
            measured: self.measured,
            replicate: None,
            config: SolverConfig {
                profiles: false,
                ..self.config
            },
            candidate: Some(law_name(law).to_string()),
        }
        .run(&control.child(), Arc::clone(sink))?;
        Ok(Fitted {
            result,
            model,
            space,
            modulus_fitted: !fix_modulus,
        })
    }

    /// The chosen candidate again from its optimum, with its profiles (if the caller's
    /// configuration asks for them), on the same forward model (no new condensation).
    fn with_profiles(
        &self,
        chosen: Fitted,
        law: &str,
        control: &Control,
        sink: &ProgressSink,
    ) -> Result<Fitted, CalibError> {
        let space = started_at(&chosen.space, &chosen.result);
        let result = Calibrator {
            forward: chosen.model.forward(),
            space,
            measured: self.measured,
            replicate: None,
            config: self.config,
            candidate: Some(law.to_string()),
        }
        .run(&control.child(), Arc::clone(sink))?;
        Ok(Fitted { result, ..chosen })
    }

    /// A candidate with E free, and again with E held where the data leave it undetermined.
    fn candidate(
        &self,
        law: SofteningName,
        modulus: &ModulusFromData,
        control: &Control,
        sink: &ProgressSink,
    ) -> Result<Fitted, CalibError> {
        let free = self.fit_candidate(law, modulus.start_gpa, false, control, sink)?;
        let e = &free.result.parameters[Param::YoungsModulus.key()];
        let determined = e
            .std_error
            .is_some_and(|se| se / e.value <= MODULUS_DETERMINED);
        // Stopped (cancel, budget), the free fit is what there is.
        if determined || control.stop().is_some() {
            return Ok(free);
        }
        self.fit_candidate(law, modulus.start_gpa, true, control, sink)
    }

    /// Runs the candidates and returns the chosen one's calibration (with the selection and
    /// the modulus in it) and its model.
    pub fn run(
        &self,
        control: &Control,
        sink: ProgressSink,
    ) -> Result<(Calibration, FitModel), CalibError> {
        let started = Instant::now();
        let mut modulus = self.modulus_start(control)?;
        let laws = [
            SofteningName::Linear,
            SofteningName::Bilinear,
            SofteningName::Exponential,
        ];
        let fits: Vec<_> = laws
            .par_iter()
            .map(|&law| {
                let t = Instant::now();
                (
                    law,
                    self.candidate(law, &modulus, control, &sink),
                    t.elapsed().as_secs_f64(),
                )
            })
            .collect();
        let (mut selection, chosen) = choose(fits, self.measured)?;
        let law = selection.chosen.clone();
        // Stopped (cancel, time budget): the best candidate so far, without its profiles.
        let chosen = match control.stop() {
            Some(_) => chosen,
            None => self.with_profiles(chosen, &law, control, &sink)?,
        };
        let Fitted {
            mut result,
            model,
            modulus_fitted,
            ..
        } = chosen;
        modulus.fitted = modulus_fitted;
        // Every run the choice took: the slope's, each candidate's, the chosen's profiles.
        let candidate_runs: usize = selection.candidates.iter().map(|c| c.evaluations).sum();
        result.evaluations += 1 + candidate_runs;
        if !modulus_fitted {
            modulus.note.push_str(&format!(
                "; the data did not determine E (relative standard error above {:.0} %), so it \
                 was held there",
                100.0 * MODULUS_DETERMINED
            ));
        }
        selection.rule = format!(
            "BIC = Σr²/σ² + k·ln n with n = {} and σ² the richest candidate's residual \
             variance, no less than the record's scatter; the smallest wins",
            selection.points
        );
        result.warnings.insert(
            0,
            format!(
                "fit auto: {} softening chosen by BIC over {} (see selection)",
                selection.chosen,
                selection
                    .candidates
                    .iter()
                    .filter(|c| c.law != selection.chosen)
                    .map(|c| c.law.as_str())
                    .collect::<Vec<_>>()
                    .join(" and ")
            ),
        );
        result.wall_s = started.elapsed().as_secs_f64();
        result.selection = Some(selection);
        result.modulus = Some(modulus);
        Ok((result, model))
    }
}

/// A candidate's fit: its result, its forward model and space, and whether E was free.
struct Fitted {
    result: Calibration,
    model: FitModel,
    space: Space,
    modulus_fitted: bool,
}

/// The choice among the candidates' fits (`(law, fit, wall s)`).
fn choose(
    fits: Vec<(SofteningName, Result<Fitted, CalibError>, f64)>,
    measured: &[MeasuredCurve],
) -> Result<(Selection, Fitted), CalibError> {
    let n = fits
        .iter()
        .find_map(|(_, r, _)| r.as_ref().ok().map(|f| f.result.residual_points))
        .unwrap_or(0);
    let scatter = measured.iter().map(scatter_variance).sum::<f64>() / measured.len().max(1) as f64;
    let richest = fits
        .iter()
        .filter_map(|(_, r, _)| r.as_ref().ok())
        .max_by_key(|f| f.result.parameters.len());
    let sigma2 = richest
        .map(|f| f.result.cost / (n.saturating_sub(f.result.parameters.len())).max(1) as f64)
        .unwrap_or(scatter)
        .max(scatter);
    let ln_n = (n.max(1) as f64).ln();
    let mut candidates = Vec::new();
    let mut best: Option<(f64, Fitted, String)> = None;
    let mut last_error = None;
    for (law, fit, wall_s) in fits {
        let name = law_name(law).to_string();
        match fit {
            Ok(fitted) => {
                let c = &fitted.result;
                let k = c.parameters.len();
                let criterion = c.cost / sigma2 + k as f64 * ln_n;
                candidates.push(Candidate {
                    law: name.clone(),
                    parameters: c
                        .parameters
                        .iter()
                        .map(|(k, p)| (k.clone(), p.value))
                        .collect(),
                    free_parameters: k,
                    rms_error_pct_of_peak: c.rms_error_pct_of_peak,
                    cost: c.cost,
                    criterion,
                    delta: 0.0,
                    evaluations: c.evaluations,
                    wall_s,
                    converged: c.converged,
                    error: None,
                });
                if best.as_ref().is_none_or(|(b, _, _)| criterion < *b) {
                    best = Some((criterion, fitted, name));
                }
            }
            Err(e) => {
                let why = e.to_string();
                candidates.push(Candidate {
                    law: name,
                    parameters: BTreeMap::new(),
                    free_parameters: 0,
                    rms_error_pct_of_peak: f64::NAN,
                    cost: f64::NAN,
                    criterion: f64::NAN,
                    delta: f64::NAN,
                    evaluations: 0,
                    wall_s,
                    converged: false,
                    error: Some(why),
                });
                last_error = Some(e);
            }
        }
    }
    let Some((b, fitted, chosen)) = best else {
        return Err(last_error.unwrap_or_else(|| CalibError::Solver("no candidate ran".into())));
    };
    for c in &mut candidates {
        c.delta = c.criterion - b;
    }
    let selection = Selection {
        criterion: "BIC".into(),
        rule: String::new(),
        points: n,
        noise_variance: sigma2,
        data_scatter_variance: scatter,
        candidates,
        chosen,
    };
    Ok((selection, fitted))
}

/// What a `fit` field asks for, resolved against the scenes.
#[derive(Debug, Clone, PartialEq)]
pub struct FitPlan {
    /// Whether the candidates run ([`AutoFit`]).
    pub auto: bool,
    /// The parameters: the ones named, or with `auto` the candidates' common ones
    /// (strength, fracture energy, E), or [`FALLBACK_FIT`] where candidates do not apply.
    pub params: Vec<Param>,
    /// Why `auto` fell back, for the result's warnings.
    pub note: Option<String>,
}

/// Resolves a `fit` field (`auto`, or a parameter list) for a fit of `scenes` scenes, the
/// first of them `first`.
pub fn plan_fit(fit: &str, first: &Scene, scenes: usize) -> Result<FitPlan, CalibError> {
    if !fit.trim().eq_ignore_ascii_case(AUTO) {
        return Ok(FitPlan {
            auto: false,
            params: Param::parse_list(fit)?,
            note: None,
        });
    }
    let why = match scenes {
        1 => refusal(first),
        _ => Some("a fit of several scenes shares its laws between them"),
    };
    match why {
        None => Ok(FitPlan {
            auto: true,
            params: vec![Param::Strength, Param::FractureEnergy, Param::YoungsModulus],
            note: None,
        }),
        Some(why) => Ok(FitPlan {
            auto: false,
            params: Param::parse_list(FALLBACK_FIT)?,
            note: Some(format!(
                "fit auto: no candidate laws here ({why}); strength and fracture energy fitted"
            )),
        }),
    }
}
