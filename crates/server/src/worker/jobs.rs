//! The job bodies: a calibration or a simulation from its stored request, reporting progress
//! through the job's [`Hold`] (fenced by its claim, so a worker that lost the job writes
//! nothing).

use std::sync::Arc;

use std::time::Duration;

use fracfit_calib::joint::FitModel;
use fracfit_calib::select::AutoFit;
use fracfit_calib::{Calibrator, Control, MeasuredCurve, Progress, ProgressSink, Stop};
use fracfit_specimen::simulate::{SimulateError, StepProgress, simulate};
use fracfit_store::{Job, ProgressEvent, Store};
use tokio::runtime::Handle;

use super::Outcome;
use super::lease::Hold;
use crate::specs::{CalibrationRequest, SceneRef, SimulationRequest};

pub(super) fn calibration(store: &Store, handle: &Handle, job: &Job, hold: &Hold) -> Outcome {
    let request: CalibrationRequest = match stored_request(store, handle, job) {
        Ok(r) => r,
        Err(why) => return Outcome::Failed(why),
    };
    // Limits were checked when the job was accepted.
    let plan = match request.plan(f64::INFINITY) {
        Ok(p) => p,
        Err(p) => return Outcome::Failed(p.detail),
    };
    let experiments = match request.experiments() {
        Ok(e) => e,
        Err(p) => return Outcome::Failed(p.detail),
    };
    let mut curves = Vec::with_capacity(experiments.len());
    for (_, id) in &experiments {
        match stored_curve(store, handle, *id) {
            Ok(c) => curves.push(c),
            Err(why) => return Outcome::Failed(why),
        }
    }
    let budget = match fracfit_calib::calibrate::time_budget(plan.config.time_budget_s) {
        Ok(b) => b,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let mut control = Control::new(plan.config.max_evaluations, budget);
    control.cancel = Arc::clone(&hold.cancel);
    let (store2, handle2, hold2) = (store.clone(), handle.clone(), hold.clone());
    let sink: ProgressSink = Arc::new(move |p: &Progress| {
        let event = ProgressEvent {
            store_event: true,
            iteration: Some(p.iteration as i64),
            evaluations: Some(p.evaluations as i64),
            best_cost: p.best_cost.is_finite().then_some(p.best_cost),
            payload: match serde_json::to_value(p) {
                Ok(v) => v,
                Err(e) => {
                    serde_json::json!({ "error": format!("progress does not serialise: {e}") })
                }
            },
        };
        handle2.block_on(hold2.progress(&store2, &event));
    });
    let run = if plan.auto {
        AutoFit {
            scene: &plan.scenes[0].1,
            scene_name: &plan.scenes[0].0,
            realisations: request.realisations,
            measured: &curves,
            config: plan.config,
        }
        .run(&control, sink)
    } else {
        FitModel::new(
            &plan.scenes,
            &plan.curve_scenes,
            request.realisations,
            &curves,
            &plan.space,
        )
        .and_then(|model| {
            Calibrator {
                forward: model.forward(),
                space: plan.space.clone(),
                measured: &curves,
                replicate: None,
                config: plan.config,
                candidate: None,
            }
            .run(&control, sink)
            .map(|r| (r, model))
        })
    };
    match run {
        Ok((mut result, model)) => {
            result.warnings.extend(plan.notes.clone());
            result.add_run(&curves[0], model.last_run());
            if let Some(r) = result.replicates.as_mut() {
                for (fit, (_, id)) in r.curves.iter_mut().zip(&experiments) {
                    fit.label = format!("experiment {id}");
                }
            }
            let mut value = match to_json("the calibration", &result) {
                Ok(v) => v,
                Err(why) => return Outcome::Failed(why),
            };
            if let (Some(obj), Some(info)) = (value.as_object_mut(), model.last_run()) {
                match to_json("the scene summary", &info) {
                    Ok(v) => obj.insert("scene_summary".into(), v),
                    Err(why) => return Outcome::Failed(why),
                };
            }
            if result.termination == Stop::Cancelled.to_string() {
                Outcome::Stopped(Some(value))
            } else {
                Outcome::Done(value)
            }
        }
        Err(fracfit_calib::CalibError::Stopped(Stop::Cancelled)) => Outcome::Stopped(None),
        Err(e) => Outcome::Failed(e.to_string()),
    }
}

/// A stored experiment's cleaned curve.
fn stored_curve(store: &Store, handle: &Handle, id: i64) -> Result<MeasuredCurve, String> {
    match handle.block_on(store.experiment(id)) {
        Ok(Some(e)) => serde_json::from_value(e.curve)
            .map_err(|e| format!("stored curve of experiment {id} does not parse: {e}")),
        Ok(None) => Err(format!("experiment {id} is gone")),
        Err(e) => Err(e.to_string()),
    }
}

pub(super) fn simulation(store: &Store, handle: &Handle, job: &Job, hold: &Hold) -> Outcome {
    let request: SimulationRequest = match stored_request(store, handle, job) {
        Ok(r) => r,
        Err(why) => return Outcome::Failed(why),
    };
    let scene = match request.scene.resolve(&request.set, f64::INFINITY) {
        Ok(s) => s,
        Err(p) => return Outcome::Failed(p.detail),
    };
    let mut last = std::time::Instant::now();
    let mut progress = |p: &StepProgress| {
        if last.elapsed() < Duration::from_secs(1) {
            return;
        }
        last = std::time::Instant::now();
        let event = ProgressEvent {
            store_event: false,
            iteration: Some(p.step as i64),
            evaluations: None,
            best_cost: None,
            payload: serde_json::json!({
                "step": p.step,
                "fraction": p.fraction,
                "cmod_mm": 1e3 * p.record.cmod_m,
                "force_n": p.record.force_n,
            }),
        };
        handle.block_on(hold.progress(store, &event));
    };
    match simulate(&scene, &mut progress) {
        Ok(sim) => match to_json("the summary", &sim.summary) {
            Ok(v) => Outcome::Done(v),
            Err(why) => Outcome::Failed(why),
        },
        Err(e) => {
            let why = e.to_string();
            match e {
                SimulateError::Incomplete { partial, .. } => {
                    match to_json("the partial summary", &partial.0.summary) {
                        Ok(v) => Outcome::Incomplete(why, v),
                        Err(not) => Outcome::Failed(format!("{why}; {not}")),
                    }
                }
                _ => Outcome::Failed(why),
            }
        }
    }
}

/// A request whose scene can be replaced by the one pinned at submission.
trait PinnedScene: serde::de::DeserializeOwned {
    fn pin(&mut self, scene: SceneRef);
}

impl PinnedScene for CalibrationRequest {
    fn pin(&mut self, scene: SceneRef) {
        self.pin_scene(scene);
    }
}

impl PinnedScene for SimulationRequest {
    fn pin(&mut self, scene: SceneRef) {
        self.scene = scene;
    }
}

/// The job's request as accepted, running the scene stored with it.
fn stored_request<T: PinnedScene>(store: &Store, handle: &Handle, job: &Job) -> Result<T, String> {
    let mut request: T = serde_json::from_value(job.spec.clone())
        .map_err(|e| format!("stored request does not parse: {e}"))?;
    if let Some(scene) = stored_scene(store, handle, job)? {
        request.pin(scene);
    }
    Ok(request)
}

/// The scene stored with the job (what was pinned at submission), if it has one: the job
/// runs that, not whatever an example's name means now.
fn stored_scene(store: &Store, handle: &Handle, job: &Job) -> Result<Option<SceneRef>, String> {
    let Some(id) = job.scene_id else {
        return Ok(None);
    };
    match handle.block_on(store.scene(id)) {
        Ok(Some(scene)) => Ok(Some(SceneRef::Inline(scene))),
        Ok(None) => Err(format!("the job's scene {id} is not in the store")),
        Err(e) => Err(e.to_string()),
    }
}

/// A result as JSON, or why it cannot be: a job never succeeds with a null result.
fn to_json<T: serde::Serialize>(what: &str, value: &T) -> Result<serde_json::Value, String> {
    serde_json::to_value(value).map_err(|e| format!("{what} does not serialise: {e}"))
}

#[cfg(test)]
mod tests {
    use super::super::{Outcome, guarded};

    /// A lab curve is stored as JSON text and read back by the worker. Without serde_json's
    /// `float_roundtrip` some readings came back one ulp off, so a calibration through the
    /// service differed from `fracfit calibrate` on the same file in the last digits.
    #[test]
    fn regression_stored_curves_came_back_an_ulp_off_through_json() {
        let mut rng = fracfit_specimen::rng::Rng::new(0x9E37_79B9_7F4A_7C15);
        // Readings like a lab file's: CMOD in mm and force in kN, 17 digits.
        let values: Vec<f64> = (0..20_000).map(|_| 5.0 * rng.uniform()).collect();
        let text = serde_json::to_value(&values)
            .map(|v| v.to_string())
            .expect("numbers serialise");
        let back: Vec<f64> = serde_json::from_str(&text).expect("and parse back");
        assert_eq!(back.len(), values.len());
        let off = values
            .iter()
            .zip(&back)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(
            off,
            0,
            "{off} of {} values changed through JSON",
            values.len()
        );
    }

    /// A result that does not serialise was turned into a null by `unwrap_or_default`, and
    /// the job was recorded as succeeded with no result. Now the job fails saying what did
    /// not serialise.
    #[test]
    fn regression_a_result_that_did_not_serialise_succeeded_with_a_null_result() {
        // JSON object keys must be strings: a map keyed by pairs does not serialise.
        let bad: std::collections::BTreeMap<(i32, i32), f64> = [((1, 2), 3.0)].into();
        let why = super::to_json("the summary", &bad).expect_err("cannot serialise");
        assert!(why.starts_with("the summary does not serialise"), "{why}");
        assert_eq!(super::to_json("a number", &1.5), Ok(serde_json::json!(1.5)));
    }

    #[test]
    fn regression_a_panicking_job_body_killed_its_worker_and_left_the_job_running() {
        let out = guarded(|| panic!("index out of bounds"));
        match out {
            Outcome::Failed(why) => assert!(why.contains("index out of bounds"), "{why}"),
            _ => panic!("a panic must fail the job"),
        }
        assert!(matches!(
            guarded(|| Outcome::Done(serde_json::json!(1))),
            Outcome::Done(_)
        ));
    }
}
