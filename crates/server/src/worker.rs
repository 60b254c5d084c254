//! The worker pool: N OS threads do the CPU work off the tokio runtime, so the API stays
//! responsive while every worker is busy. Each claims a job from the store, runs the real
//! calibration or simulation, and records progress, the result or the error.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use fracfit_calib::{
    Calibrator, Control, MeasuredCurve, Progress, ProgressSink, SceneForward, Stop,
};
use fracfit_specimen::simulate::{StepProgress, simulate};
use fracfit_store::{Job, JobKind, JobOutcome, ProgressEvent, Store};
use tokio::runtime::Handle;

use crate::specs::{CalibrationRequest, SceneRef, SimulationRequest};

/// Shared between the API and the workers.
#[derive(Debug, Default)]
pub struct Pool {
    /// Cancel flags of the jobs running in this process.
    running: Mutex<HashMap<i64, Arc<AtomicBool>>>,
    /// Set when the server is shutting down.
    pub shutdown: AtomicBool,
    /// Workers busy now.
    pub busy: AtomicUsize,
    /// Workers started.
    pub size: AtomicUsize,
    kick: (Mutex<u64>, Condvar),
}

impl Pool {
    /// Wakes an idle worker (a job was queued).
    pub fn kick(&self) {
        if let Ok(mut n) = self.kick.0.lock() {
            *n += 1;
            self.kick.1.notify_all();
        }
    }

    fn wait(&self) {
        if let Ok(n) = self.kick.0.lock() {
            let _ = self.kick.1.wait_timeout(n, Duration::from_millis(500));
        }
    }

    /// Stops a job running here at its next evaluation.
    pub fn cancel(&self, id: i64) {
        if let Ok(map) = self.running.lock()
            && let Some(flag) = map.get(&id)
        {
            flag.store(true, Ordering::Relaxed);
        }
    }

    /// Asks every running job to stop (shutdown: they are re-queued).
    pub fn stop_all(&self) {
        self.shutdown.store(true, Ordering::Relaxed);
        if let Ok(map) = self.running.lock() {
            for flag in map.values() {
                flag.store(true, Ordering::Relaxed);
            }
        }
        self.kick();
    }

    fn register(&self, id: i64, flag: Arc<AtomicBool>) {
        if let Ok(mut map) = self.running.lock() {
            map.insert(id, flag);
        }
    }

    fn unregister(&self, id: i64) {
        if let Ok(mut map) = self.running.lock() {
            map.remove(&id);
        }
    }
}

/// Starts `n` worker threads; they stop after `pool.stop_all()` once their job is done.
pub fn start(
    n: usize,
    store: Store,
    pool: Arc<Pool>,
    handle: Handle,
) -> Vec<std::thread::JoinHandle<()>> {
    pool.size.store(n, Ordering::Relaxed);
    (0..n)
        .map(|k| {
            let (store, pool, handle) = (store.clone(), Arc::clone(&pool), handle.clone());
            std::thread::Builder::new()
                .name(format!("fracfit-worker-{k}"))
                .spawn(move || work(&store, &pool, &handle))
                .unwrap_or_else(|e| panic!("cannot start a worker thread: {e}"))
        })
        .collect()
}

fn work(store: &Store, pool: &Pool, handle: &Handle) {
    while !pool.shutdown.load(Ordering::Relaxed) {
        // Counted busy before the claim: a job the store shows running must never meet an
        // idle count (`/healthz` read 0 between the claim and the count, under load).
        pool.busy.fetch_add(1, Ordering::SeqCst);
        let claimed = handle.block_on(store.claim());
        if let Ok(Some(job)) = &claimed {
            run(store, pool, handle, job);
        }
        pool.busy.fetch_sub(1, Ordering::SeqCst);
        match claimed {
            Ok(Some(_)) => {}
            Ok(None) => pool.wait(),
            Err(e) => {
                tracing::error!(error = %e, "claiming a job failed");
                pool.wait();
            }
        }
    }
}

/// Runs a job body; a panic in it fails the job with the panic's message instead of killing
/// the worker thread and leaving the job `running` until the next restart.
fn guarded(body: impl FnOnce() -> Outcome) -> Outcome {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)).unwrap_or_else(|panic| {
        let why = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".into());
        tracing::error!(panic = %why, "a job body panicked");
        Outcome::Failed(format!(
            "internal error: the run panicked ({why}); it is logged"
        ))
    })
}

/// How a job body ended.
enum Outcome {
    Done(serde_json::Value),
    Failed(String),
    Stopped(Option<serde_json::Value>),
}

fn run(store: &Store, pool: &Pool, handle: &Handle, job: &Job) {
    let span = tracing::info_span!("job", id = job.id, kind = job.kind.as_str());
    let _enter = span.enter();
    tracing::info!("started");
    let cancel = Arc::new(AtomicBool::new(false));
    pool.register(job.id, Arc::clone(&cancel));
    let outcome = guarded(|| match job.kind {
        JobKind::Calibration => calibration(store, handle, job, &cancel),
        JobKind::Simulation => simulation(store, handle, job),
    });
    pool.unregister(job.id);
    let user_cancel = handle
        .block_on(store.cancel_requested(job.id))
        .unwrap_or(false);
    let end = match &outcome {
        Outcome::Done(r) => JobOutcome::Succeeded(r),
        Outcome::Failed(e) => JobOutcome::Failed(e),
        Outcome::Stopped(_) if pool.shutdown.load(Ordering::Relaxed) && !user_cancel => {
            tracing::info!("re-queued at shutdown");
            if let Err(e) = handle.block_on(store.requeue(job.id)) {
                tracing::error!(error = %e, "re-queueing failed");
            }
            return;
        }
        Outcome::Stopped(r) => JobOutcome::Cancelled(r.as_ref()),
    };
    if let Err(e) = handle.block_on(store.finish(job.id, end)) {
        tracing::error!(error = %e, "storing the outcome failed");
    }
    tracing::info!(state = ?std::mem::discriminant(&end), "ended");
}

fn calibration(store: &Store, handle: &Handle, job: &Job, cancel: &Arc<AtomicBool>) -> Outcome {
    let mut request: CalibrationRequest = match serde_json::from_value(job.spec.clone()) {
        Ok(r) => r,
        Err(e) => return Outcome::Failed(format!("stored request does not parse: {e}")),
    };
    match stored_scene(store, handle, job) {
        Ok(Some(scene)) => request.scene = scene,
        Ok(None) => {}
        Err(why) => return Outcome::Failed(why),
    }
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
    let forward = SceneForward::for_curves(&plan.scene, &curves);
    let budget = match fracfit_calib::calibrate::time_budget(plan.config.time_budget_s) {
        Ok(b) => b,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let mut control = Control::new(plan.config.max_evaluations, budget);
    control.cancel = Arc::clone(cancel);
    let (store2, handle2, id, flag) = (store.clone(), handle.clone(), job.id, Arc::clone(cancel));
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
        match handle2.block_on(store2.progress(id, &event)) {
            Ok(true) => flag.store(true, Ordering::Relaxed),
            Ok(false) => {}
            Err(e) => tracing::warn!(error = %e, "progress not stored"),
        }
    });
    let calibrator = Calibrator {
        forward: &forward,
        space: plan.space,
        measured: &curves,
        replicate: None,
        config: plan.config,
    };
    match calibrator.run(&control, sink) {
        Ok(mut result) => {
            if let Some(r) = result.replicates.as_mut() {
                for (fit, (_, id)) in r.curves.iter_mut().zip(&experiments) {
                    fit.label = format!("experiment {id}");
                }
            }
            let mut value = match to_json("the calibration", &result) {
                Ok(v) => v,
                Err(why) => return Outcome::Failed(why),
            };
            if let (Some(obj), Some(info)) = (value.as_object_mut(), forward.last_run()) {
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

fn simulation(store: &Store, handle: &Handle, job: &Job) -> Outcome {
    let mut request: SimulationRequest = match serde_json::from_value(job.spec.clone()) {
        Ok(r) => r,
        Err(e) => return Outcome::Failed(format!("stored request does not parse: {e}")),
    };
    match stored_scene(store, handle, job) {
        Ok(Some(scene)) => request.scene = scene,
        Ok(None) => {}
        Err(why) => return Outcome::Failed(why),
    }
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
        if let Err(e) = handle.block_on(store.progress(job.id, &event)) {
            tracing::warn!(error = %e, "progress not stored");
        }
    };
    match simulate(&scene, &mut progress) {
        Ok(sim) => match to_json("the summary", &sim.summary) {
            Ok(v) => Outcome::Done(v),
            Err(why) => Outcome::Failed(why),
        },
        Err(e) => Outcome::Failed(e.to_string()),
    }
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
    use super::{Outcome, guarded};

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
