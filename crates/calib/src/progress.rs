//! Progress of a fit, after every iteration of every start: what the CLI prints and the
//! service stores as events.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use argmin::core::observers::Observe;
use argmin::core::{Error, KV, State};
use serde::{Deserialize, Serialize};

use crate::objective::{Control, Log};
use crate::params::Space;

/// Progress after an iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Start (0-based).
    pub start: usize,
    /// Iteration within the start.
    pub iteration: u64,
    /// Forward runs so far (all starts).
    pub evaluations: usize,
    /// Best Σr² so far.
    pub best_cost: f64,
    /// Best values so far, by key.
    pub best_parameters: BTreeMap<String, f64>,
    /// Wall time so far (s).
    pub elapsed_s: f64,
    /// With replicates: the replicate whose own fit this is (0-based); none for the joint fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replicate: Option<usize>,
    /// What the runs are for: the fit's iterations, or the profiles after it.
    #[serde(default)]
    pub stage: Stage,
    /// With `--fit auto`: the candidate softening law this progress is of.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub candidate: Option<String>,
    /// During the profiles: the parameter being profiled (its key).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profiled: Option<String>,
}

/// The stage of a calibration a progress report is from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The optimiser's iterations (`iteration` counts them).
    #[default]
    Fit,
    /// The profile-likelihood runs after the fit (`iteration` counts their runs).
    Profile,
}

/// Where progress goes (the CLI prints it, the service stores it).
pub type ProgressSink = Arc<dyn Fn(&Progress) + Send + Sync>;

/// Hears argmin's iterations and tells the sink.
pub(crate) struct ProgressObserver {
    pub start: usize,
    pub replicate: Option<usize>,
    pub candidate: Option<String>,
    pub log: Arc<Mutex<Log>>,
    pub space: Space,
    pub control: Control,
    pub sink: ProgressSink,
}

impl<I: State> Observe<I> for ProgressObserver {
    fn observe_iter(&mut self, state: &I, _kv: &KV) -> Result<(), Error> {
        // Cancelled, the fit reports nothing more: under `fit: auto` candidates run side by
        // side, and each one's iteration in flight would otherwise still report.
        if self
            .control
            .cancel
            .load(std::sync::atomic::Ordering::Relaxed)
        {
            return Ok(());
        }
        let (best_cost, best_parameters) = match self.log.lock() {
            Ok(log) => log.best.as_ref().map_or((f64::NAN, BTreeMap::new()), |b| {
                (b.cost, self.space.named(&b.u))
            }),
            Err(_) => return Ok(()),
        };
        (self.sink)(&Progress {
            start: self.start,
            iteration: state.get_iter(),
            evaluations: self.control.evaluations(),
            best_cost,
            best_parameters,
            elapsed_s: self.control.started.elapsed().as_secs_f64(),
            replicate: self.replicate,
            stage: Stage::Fit,
            candidate: self.candidate.clone(),
            profiled: None,
        });
        Ok(())
    }
}
