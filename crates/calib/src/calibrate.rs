//! One calibration: starts from a space-filling design, argmin's Executor per start, then the
//! uncertainty at the best point and the result.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::observers::ObserverMode;
use argmin::core::{Executor, State};

pub use crate::config::{FitOptions, MAX_TIME_BUDGET_S, Method, SolverConfig, time_budget};
use crate::curve::MeasuredCurve;
use crate::forward::Forward;
use crate::identify;
use crate::lm::LevenbergMarquardt;
use crate::objective::{Control, Log, Objective, Stop};
use crate::params::Space;
use crate::profile;
use crate::progress::ProgressObserver;
pub use crate::progress::{Progress, ProgressSink, Stage};
use crate::replicates::{self, ReplicateFit, ReplicateReport};
pub use crate::report::{Calibration, Correlation, Fitted, SpecimenFit, StartResult};
use crate::report::{Figures, rms};
use crate::residuals::Targets;
use crate::simplex::Simplex;
use crate::uncertainty::{Uncertainty, estimate, identifiability};
use crate::{CalibError, halton};

/// What a calibration needs.
#[derive(Debug)]
pub struct Calibrator<'a> {
    /// Forward model.
    pub forward: &'a dyn Forward,
    /// Parameters.
    pub space: Space,
    /// The measured curves: one, or replicates of one scene fitted jointly.
    pub measured: &'a [MeasuredCurve],
    /// With replicates: the replicate whose own fit this is (progress says so).
    pub replicate: Option<usize>,
    /// Configuration.
    pub config: SolverConfig,
    /// With `--fit auto`: the candidate law this fit is of (progress says so).
    pub candidate: Option<String>,
}

impl std::fmt::Debug for dyn Forward + '_ {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Forward")
    }
}

/// `space` with each initial guess at a result's value (kept just inside the bounds): a fit
/// that goes on from another's optimum.
pub(crate) fn started_at(space: &Space, result: &Calibration) -> Space {
    let mut space = space.clone();
    for s in &mut space.specs {
        let margin = 1e-6 * (s.upper - s.lower);
        s.initial = result.parameters[&s.key()]
            .value
            .clamp(s.lower + margin, s.upper - margin);
    }
    space
}

/// How a start ended: its termination text, whether it met its tolerance, where it ended.
#[derive(Default)]
struct Ended {
    termination: String,
    converged: bool,
    best_u: Option<Vec<f64>>,
}

impl Calibrator<'_> {
    /// The start points in u: the initial guess, then a Halton design over the middle 70% of
    /// each range, shifted by the seed (Cranley–Patterson) so runs are reproducible.
    pub fn start_points(&self) -> Vec<Vec<f64>> {
        let first: Vec<f64> = self.space.specs.iter().map(|s| s.initial).collect();
        let mut out = vec![self.space.unbounded(&first)];
        let shift = halton::rotation(self.config.seed, self.space.len());
        for i in 1..self.config.starts.max(1) {
            let t: Vec<f64> = (0..self.space.len())
                .map(|k| 0.15 + 0.7 * (halton::point(i, k) + shift[k]).fract())
                .collect();
            out.push(self.space.unbounded_of_fractions(&t));
        }
        out
    }

    /// Runs the calibration. A stop (cancel, budget) ends it early with the best point so far;
    /// only a stop before any forward run succeeded is an error.
    pub fn run(&self, control: &Control, sink: ProgressSink) -> Result<Calibration, CalibError> {
        if self.measured.is_empty() {
            return Err(CalibError::field("data", "no measured curve was given"));
        }
        let mut result = self.fit(control, sink.clone())?;
        // Replicates of one scene get their own fits; specimens of several scenes their
        // scenes' fits (`specimens`) instead.
        if self.measured.len() > 1 && self.forward.scene_names().is_empty() {
            let report = self.own_fits(&result, control, &sink)?;
            for c in report.curves.iter().filter(|c| c.outlier) {
                result.warnings.push(format!(
                    "curve {} is an outlier ({}); the joint fit includes it",
                    c.index + 1,
                    c.outlier_reasons.join("; ")
                ));
            }
            result.replicates = Some(report);
            result.wall_s = control.started.elapsed().as_secs_f64();
        }
        Ok(result)
    }

    /// Each replicate fitted alone from the joint values, with the spread and outliers.
    fn own_fits(
        &self,
        joint: &Calibration,
        control: &Control,
        sink: &ProgressSink,
    ) -> Result<ReplicateReport, CalibError> {
        let space = started_at(&self.space, joint);
        let targets = Targets::new(self.measured, self.config.residuals);
        let ranges = targets.ranges();
        let joint_r = targets.evaluate(std::slice::from_ref(&joint.curve_fit));
        let mut fits = Vec::with_capacity(self.measured.len());
        for (k, curve) in self.measured.iter().enumerate() {
            let own = Calibrator {
                forward: self.forward,
                space: space.clone(),
                measured: std::slice::from_ref(curve),
                replicate: Some(k),
                config: self.config,
                candidate: self.candidate.clone(),
            };
            let r = own.fit(&control.child(), sink.clone())?;
            let points = targets.curves[k].cmod_mm.len();
            let joint_rms = rms(&joint_r[ranges[k].start..ranges[k].start + points]);
            fits.push(ReplicateFit {
                index: k,
                label: format!("curve {}", k + 1),
                peak_force_n: targets.curves[k].peak_force_n,
                parameters: r
                    .parameters
                    .iter()
                    .map(|(k, p)| (k.clone(), p.value))
                    .collect(),
                rms_error_pct_of_peak: r.rms_error_pct_of_peak,
                joint_rms_error_pct_of_peak: 100.0 * joint_rms,
                evaluations: r.evaluations,
                converged: r.converged,
                outlier: false,
                outlier_reasons: Vec::new(),
                curve_measured: r.curve_measured,
                curve_fit: r.curve_fit,
            });
        }
        Ok(replicates::report(fits))
    }

    /// One fit of every curve together: every start, then the result at the best point. When
    /// a profile's far probe finds a point better than that optimum (another basin), one more
    /// start runs from there and the result is made again.
    fn fit(&self, control: &Control, sink: ProgressSink) -> Result<Calibration, CalibError> {
        let started = Instant::now();
        let scenes: Vec<usize> = (0..self.measured.len())
            .map(|k| self.forward.scene_of(k))
            .collect();
        let residuals = Targets::of_scenes(self.measured, &scenes, self.config.residuals);
        let log = Arc::new(Mutex::new(Log::default()));
        let context = StartContext {
            residuals: &residuals,
            control,
            log: &log,
            sink: &sink,
        };
        let mut acc = Starts::default();
        for (index, u0) in self.start_points().into_iter().enumerate() {
            if !self.start(index, &u0, &context, &mut acc)? {
                break;
            }
        }
        let result = self.finish(&context, &acc, started)?;
        let Some((key, u0)) = better_point(&result, &self.space) else {
            return Ok(result);
        };
        let index = acc.starts.len();
        if !self.start(index, &u0, &context, &mut acc)? {
            return Ok(result);
        }
        let mut again = self.finish(&context, &acc, started)?;
        again.warnings.insert(
            0,
            format!(
                "the profile of {key} found a better point than the first optimum (another \
                 basin); start {} ran from there",
                index + 1
            ),
        );
        Ok(again)
    }

    /// Runs one start from `u0`; `false` when a stop ended it (no more starts).
    fn start(
        &self,
        index: usize,
        u0: &[f64],
        c: &StartContext<'_>,
        acc: &mut Starts,
    ) -> Result<bool, CalibError> {
        let mut objective = Objective::new(
            self.forward,
            &self.space,
            c.residuals,
            c.control.clone(),
            c.log.clone(),
        );
        let observer = ProgressObserver {
            start: index,
            replicate: self.replicate,
            candidate: self.candidate.clone(),
            log: c.log.clone(),
            space: self.space.clone(),
            control: c.control.clone(),
            sink: c.sink.clone(),
        };
        let outcome = match self.config.method {
            Method::NelderMead => {
                objective.grace = self.space.len() + 1;
                let solver = Simplex::new(
                    u0,
                    self.config.simplex_step,
                    self.config.step_tolerance,
                    self.config.cost_tolerance,
                );
                Executor::new(&objective, solver)
                    .configure(|s| s.max_iters(10_000))
                    .add_observer(observer, ObserverMode::Always)
                    .run()
                    .map(|r| (r.state().get_best_cost(), termination_of(r.state()), None))
            }
            Method::Lm => {
                let mut settings = self.config.lm;
                settings.cost_tolerance = self.config.cost_tolerance;
                settings.step_tolerance = self.config.step_tolerance;
                Executor::new(&objective, LevenbergMarquardt::new(settings))
                    .configure(|s| s.param(u0.to_vec()).max_iters(200))
                    .add_observer(observer, ObserverMode::Always)
                    .run()
                    .map(|r| {
                        let s = r.state();
                        let jac = s.get_param().cloned().zip(s.get_jacobian().cloned());
                        (s.get_best_cost(), termination_of(s), jac)
                    })
            }
        };
        match outcome {
            Ok((cost, end, jac)) => {
                acc.starts.push(StartResult {
                    from: self.space.named(u0),
                    best_cost: cost,
                    termination: end.termination.clone(),
                    reached: end.best_u.as_ref().map(|u| self.space.named(u)),
                });
                acc.ended.converged |= end.converged;
                acc.ended.termination = end.termination;
                acc.last_jacobian = jac.or(acc.last_jacobian.take());
                Ok(true)
            }
            Err(e) => {
                let Some(stop) = e.downcast_ref::<Stop>().copied() else {
                    return Err(CalibError::Solver(e.to_string()));
                };
                acc.starts.push(StartResult {
                    from: self.space.named(u0),
                    best_cost: f64::NAN,
                    termination: stop.to_string(),
                    reached: None,
                });
                acc.ended = Ended {
                    termination: stop.to_string(),
                    converged: false,
                    best_u: None,
                };
                Ok(false)
            }
        }
    }

    fn finish(
        &self,
        f: &StartContext<'_>,
        acc: &Starts,
        started: Instant,
    ) -> Result<Calibration, CalibError> {
        let (best, failures, last_failure, stopped) = {
            let log = f
                .log
                .lock()
                .map_err(|_| CalibError::Solver("log poisoned".into()))?;
            (
                log.best.clone(),
                log.failures,
                log.last_failure.clone(),
                log.stopped,
            )
        };
        let Some(best) = best else {
            return Err(match (stopped, last_failure) {
                (Some(stop), _) => CalibError::Stopped(stop),
                (None, Some(why)) => CalibError::Solver(format!("every forward run failed: {why}")),
                (None, None) => CalibError::Solver("no forward run was made".into()),
            });
        };
        let mut warnings = Vec::new();
        let jac = match &acc.last_jacobian {
            Some((u, jac)) if *u == best.u => Some(jac.clone()),
            _ => self.jacobian_at(f.control, f.residuals, &best),
        };
        let dv_du = self.space.derivative(&best.u);
        let uncertainty = jac
            .as_ref()
            .and_then(|j| estimate(j, &best.residuals, &dv_du));
        if uncertainty.is_none() {
            warnings.push(
                "no uncertainty: the Jacobian at the optimum is singular or could not be \
                 computed (a parameter without influence on the curve, or a stop)"
                    .to_string(),
            );
        }
        let values = self.space.values(&best.u);
        let parameters = self.fitted(&values, uncertainty.as_ref());
        warnings.extend(identify::poorly_identified(
            &self.space,
            &values,
            uncertainty.as_ref(),
            &best.u,
        ));
        let owned: Vec<String> = self.space.specs.iter().map(|s| s.key()).collect();
        let keys: Vec<&str> = owned.iter().map(String::as_str).collect();
        let mut information = jac
            .as_ref()
            .and_then(|j| identifiability(j, &best.residuals, &dv_du, &values, &keys));
        if let (Some(id), Some(jac)) = (information.as_mut(), jac.as_ref()) {
            // `identifiability` answers only with residual degrees of freedom (n > p).
            let sigma2 = best.cost / (best.residuals.len() - self.space.len()) as f64;
            let guess: Vec<Option<f64>> = (0..values.len())
                .map(|k| uncertainty.as_ref().map(|u| u.std_error[k] / values[k]))
                .collect();
            let at = profile::Optimum {
                u: &best.u,
                cost: best.cost,
                sigma2,
                jac,
            };
            id.profile = if self.config.profiles {
                self.profiles(f, &at, &guess)
            } else {
                None
            };
            if id.profile.is_none() && self.config.profiles {
                warnings.push(
                    "no profile-likelihood intervals: stopped (cancel or time budget); the \
                     identifiability rests on the information matrix alone"
                        .into(),
                );
            }
            let named = self.space.named(&best.u);
            let (rivals, text) =
                identify::rival_minima(&acc.starts, &named, (best.cost, sigma2), id);
            id.equally_good_starts = rivals;
            id.settle();
            warnings.extend(identify::undetermined(id, &parameters));
            warnings.extend(text);
        }
        if failures > 0 {
            warnings.push(format!(
                "{failures} forward runs failed and were scored as a penalty (last: {})",
                last_failure.unwrap_or_default()
            ));
        }
        if !acc.ended.converged {
            warnings.push(format!("not converged: {}", acc.ended.termination));
        }
        let figures = Figures::of(f.residuals, &best.residuals, &best.curves);
        let specimens = self.specimens(f.residuals, &figures, &best.curves);
        let realisations = match self.forward.band(&self.space, &best.u) {
            Some(Ok(band)) => Some(band),
            Some(Err(why)) => {
                warnings.push(format!("no realisation band at the optimum: {why}"));
                None
            }
            None => None,
        };
        Ok(Calibration {
            parameters,
            correlation: Correlation {
                parameters: self.space.specs.iter().map(|s| s.key()).collect(),
                matrix: uncertainty.map(|u| u.correlation).unwrap_or_default(),
            },
            rms_error_pct_of_peak: figures.rms_pct,
            peak_force_error_pct: figures.peak_pct,
            gf_error_pct: figures.gf_pct,
            cost: best.cost,
            evaluations: f.control.evaluations(),
            failed_evaluations: failures,
            wall_s: started.elapsed().as_secs_f64(),
            converged: acc.ended.converged,
            termination: acc.ended.termination.clone(),
            warnings,
            starts: acc.starts.clone(),
            curve_fit: best.curves.first().cloned().unwrap_or_default(),
            curve_measured: self.measured[0].points(),
            measured: self.measured[0].summary(),
            replicates: None,
            realisations,
            specimens,
            identifiability: information,
            residual_points: f.residuals.len(),
            config: self.config,
            selection: None,
            modulus: None,
            standard: None,
            run: None,
        })
    }

    /// The Jacobian at the best point, outside the budgets (cancellation still stops it).
    fn jacobian_at(
        &self,
        control: &Control,
        residuals: &Targets,
        best: &crate::objective::Best,
    ) -> Option<Vec<Vec<f64>>> {
        let mut unlimited = control.clone();
        unlimited.max_evaluations = usize::MAX;
        unlimited.time_budget = None;
        let log = Arc::new(Mutex::new(Log::default()));
        let objective = Objective::new(self.forward, &self.space, residuals, unlimited, log);
        objective
            .jacobian(&best.u, &best.residuals, self.config.lm.fd_step)
            .ok()
    }

    /// Profile-likelihood intervals ([`crate::profile`]), outside the evaluation budget
    /// (cancellation and the time budget still stop them).
    /// The profiles at the optimum, telling the sink after every run.
    fn profiles(
        &self,
        f: &StartContext<'_>,
        at: &profile::Optimum<'_>,
        guess: &[Option<f64>],
    ) -> Option<profile::Profile> {
        let mut own = f.control.child();
        own.max_evaluations = usize::MAX;
        let log = Arc::new(Mutex::new(Log::default()));
        let objective = Objective::new(self.forward, &self.space, f.residuals, own, log);
        let best_parameters = self.space.named(at.u);
        let report = |key: &str, runs: usize| {
            (f.sink)(&Progress {
                start: 0,
                iteration: runs as u64,
                evaluations: f.control.evaluations(),
                best_cost: at.cost,
                best_parameters: best_parameters.clone(),
                elapsed_s: f.control.started.elapsed().as_secs_f64(),
                replicate: self.replicate,
                stage: Stage::Profile,
                candidate: self.candidate.clone(),
                profiled: Some(key.to_string()),
            });
        };
        profile::profile(&objective, &self.space, at, guess, &report)
    }

    /// Each scene's part of a fit to several scenes; `None` for one scene.
    fn specimens(
        &self,
        targets: &Targets,
        figures: &Figures,
        curves: &[Vec<[f64; 2]>],
    ) -> Option<Vec<SpecimenFit>> {
        let names = self.forward.scene_names();
        if names.is_empty() {
            return None;
        }
        let fits = names
            .into_iter()
            .enumerate()
            .map(|(s, scene)| {
                let own: Vec<usize> = (0..targets.scenes.len())
                    .filter(|&k| targets.scenes[k] == s)
                    .collect();
                SpecimenFit {
                    scene,
                    curves_measured: own.iter().map(|&k| self.measured[k].points()).collect(),
                    curves: own,
                    rms_error_pct_of_peak: figures
                        .scene_rms_pct
                        .get(s)
                        .copied()
                        .unwrap_or(f64::NAN),
                    peak_force_error_pct: figures
                        .scene_peak_pct
                        .get(s)
                        .copied()
                        .unwrap_or(f64::NAN),
                    curve_fit: curves.get(s).cloned().unwrap_or_default(),
                }
            })
            .collect();
        Some(fits)
    }

    fn fitted(&self, values: &[f64], u: Option<&Uncertainty>) -> BTreeMap<String, Fitted> {
        self.space
            .specs
            .iter()
            .enumerate()
            .map(|(k, s)| {
                (
                    s.key(),
                    Fitted {
                        value: values[k],
                        std_error: u.map(|u| u.std_error[k]),
                        std_error_jtj: u.map(|u| u.std_error_jtj[k]),
                        lower: s.lower,
                        upper: s.upper,
                        initial: s.initial,
                    },
                )
            })
            .collect()
    }
}

/// What every start of one fit shares.
struct StartContext<'a> {
    residuals: &'a Targets,
    control: &'a Control,
    log: &'a Arc<Mutex<Log>>,
    sink: &'a ProgressSink,
}

/// What the starts of one fit have left: each one's end, how the last ended, and the last
/// Jacobian (reused when it was made at the best point).
#[derive(Default)]
struct Starts {
    starts: Vec<StartResult>,
    ended: Ended,
    last_jacobian: Option<(Vec<f64>, Vec<Vec<f64>>)>,
}

/// A point a profile's far probe found better than the optimum (Δχ² < 0), as a start.
fn better_point(result: &Calibration, space: &Space) -> Option<(String, Vec<f64>)> {
    let profile = result.identifiability.as_ref()?.profile.as_ref()?;
    let (key, basin) = profile
        .second_basin
        .iter()
        .filter_map(|(k, b)| b.as_ref().map(|b| (k, b)))
        .filter(|(_, b)| b.dchi2 < 0.0)
        .min_by(|a, b| a.1.dchi2.total_cmp(&b.1.dchi2))?;
    let values: Option<Vec<f64>> = space
        .specs
        .iter()
        .map(|s| basin.parameters.get(&s.key()).copied())
        .collect();
    Some((key.clone(), space.unbounded(&values?)))
}

fn termination_of<I: State<Param = Vec<f64>>>(state: &I) -> Ended {
    let reason = state.get_termination_reason();
    Ended {
        best_u: state.get_best_param().cloned(),
        termination: reason.map_or_else(|| "not terminated".to_string(), |r| r.text().to_string()),
        converged: matches!(
            reason,
            Some(argmin::core::TerminationReason::SolverConverged)
                | Some(argmin::core::TerminationReason::TargetCostReached)
        ),
    }
}

/// Convenience: calibrate `forward` against `measured` (one curve, or replicates fitted
/// jointly), with a fresh control.
pub fn calibrate(
    forward: &dyn Forward,
    space: Space,
    measured: &[MeasuredCurve],
    config: SolverConfig,
    sink: ProgressSink,
) -> Result<Calibration, CalibError> {
    let control = Control::new(config.max_evaluations, time_budget(config.time_budget_s)?);
    Calibrator {
        forward,
        space,
        measured,
        replicate: None,
        config,
        candidate: None,
    }
    .run(&control, sink)
}
