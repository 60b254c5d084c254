//! The rows of the store as Rust types: jobs and their states, experiments, events.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Job kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobKind {
    /// A calibration against an experiment.
    Calibration,
    /// A forward run of a scene.
    Simulation,
}

impl JobKind {
    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Calibration => "calibration",
            Self::Simulation => "simulation",
        }
    }
}

impl FromStr for JobKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "calibration" => Ok(Self::Calibration),
            "simulation" => Ok(Self::Simulation),
            _ => Err(format!("'{s}' is not calibration or simulation")),
        }
    }
}

/// Job states: queued → running → succeeded | failed | cancelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a worker.
    Queued,
    /// A worker has it.
    Running,
    /// Done, with a result.
    Succeeded,
    /// Done, with an error.
    Failed,
    /// Cancelled.
    Cancelled,
}

impl JobState {
    /// Every state, in order.
    pub const ALL: [Self; 5] = [
        Self::Queued,
        Self::Running,
        Self::Succeeded,
        Self::Failed,
        Self::Cancelled,
    ];

    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Running => "running",
            Self::Succeeded => "succeeded",
            Self::Failed => "failed",
            Self::Cancelled => "cancelled",
        }
    }

    /// Whether the job is over.
    pub fn is_terminal(self) -> bool {
        matches!(self, Self::Succeeded | Self::Failed | Self::Cancelled)
    }
}

impl FromStr for JobState {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                format!("'{s}' is not one of queued, running, succeeded, failed, cancelled")
            })
    }
}

/// A stored experiment (an uploaded curve).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Experiment {
    /// Id.
    pub id: i64,
    /// Name given at upload (or the file name).
    pub name: String,
    /// Upload time (Unix ms).
    pub created_at_ms: i64,
    /// sha256 of the upload.
    pub content_hash: String,
    /// Content type of the upload.
    pub content_type: String,
    /// The cleaned curve (JSON).
    pub curve: serde_json::Value,
    /// Its summary (JSON).
    pub summary: serde_json::Value,
}

/// A new experiment.
#[derive(Debug, Clone)]
pub struct NewExperiment<'a> {
    /// Name.
    pub name: &'a str,
    /// Content type.
    pub content_type: &'a str,
    /// The upload's bytes.
    pub original: &'a [u8],
    /// Cleaned curve.
    pub curve: serde_json::Value,
    /// Summary.
    pub summary: serde_json::Value,
}

/// A job row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Id.
    pub id: i64,
    /// Kind.
    pub kind: JobKind,
    /// State.
    pub state: JobState,
    /// Runs interrupted by a dead process.
    pub attempts: i64,
    /// Times a worker claimed it (1 for a job that ran once).
    pub claims: i64,
    /// Interrupted runs allowed before the job fails.
    pub max_attempts: i64,
    /// Times (Unix ms).
    pub created_at_ms: i64,
    /// When a worker last started it.
    pub started_at_ms: Option<i64>,
    /// When it ended.
    pub finished_at_ms: Option<i64>,
    /// Last sign of life from its worker.
    pub heartbeat_at_ms: Option<i64>,
    /// The experiment (calibrations).
    pub experiment_id: Option<i64>,
    /// The stored scene.
    pub scene_id: Option<i64>,
    /// The request as accepted.
    pub spec: serde_json::Value,
    /// Latest progress.
    pub progress: Option<serde_json::Value>,
    /// The result, when succeeded (or the best so far, when cancelled).
    pub result: Option<serde_json::Value>,
    /// Why it failed.
    pub error: Option<String>,
    /// Whether a cancel was asked for while it ran.
    pub cancel_requested: bool,
    /// Until when its worker holds it (Unix ms), while running.
    pub lease_expires_at_ms: Option<i64>,
    /// The worker that claimed it last.
    pub worker: Option<String>,
}

impl Job {
    /// The hold of the worker that claimed this job as it is now.
    pub fn claim(&self) -> Claim {
        Claim {
            job_id: self.id,
            attempt: self.claims,
        }
    }
}

/// A worker's hold on a running job: every write it makes to the job names the attempt it
/// claimed, so a worker whose lease expired (and whose job another worker took) writes
/// nothing (fencing by attempt number).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Claim {
    /// The job.
    pub job_id: i64,
    /// Its `claims` count when this worker took it.
    pub attempt: i64,
}

/// What a fenced write found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// The lease is this worker's; whether a cancel has been asked for.
    Held {
        /// A client asked to stop the job.
        cancel_requested: bool,
    },
    /// The job is no longer this worker's (its lease expired, or it ended): stop writing.
    Lost,
}

impl Written {
    /// Whether the job should stop here: cancelled, or no longer ours.
    pub fn should_stop(self) -> bool {
        !matches!(
            self,
            Self::Held {
                cancel_requested: false
            }
        )
    }
}

/// A new job.
#[derive(Debug, Clone)]
pub struct NewJob<'a> {
    /// Kind.
    pub kind: JobKind,
    /// Experiment (calibrations).
    pub experiment_id: Option<i64>,
    /// Scene.
    pub scene_id: Option<i64>,
    /// The request.
    pub spec: &'a serde_json::Value,
    /// `Idempotency-Key`, if given.
    pub idempotency_key: Option<&'a str>,
    /// Interrupted runs allowed.
    pub max_attempts: i64,
    /// Most queued jobs: checked in the insert itself, so concurrent submissions cannot pass
    /// it together; none for no limit.
    pub max_queued: Option<i64>,
}

/// A progress event of a job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobEvent {
    /// Event id (increasing).
    pub id: i64,
    /// Job.
    pub job_id: i64,
    /// Time (Unix ms).
    pub at_ms: i64,
    /// Optimiser iteration, if a calibration.
    pub iteration: Option<i64>,
    /// Forward runs so far.
    pub evaluations: Option<i64>,
    /// Best cost so far.
    pub best_cost: Option<f64>,
    /// The whole progress record.
    pub payload: serde_json::Value,
}

/// What a pass over expired leases did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Recovered {
    /// Jobs whose worker stopped renewing its lease, queued again.
    pub requeued: u64,
    /// Jobs that had used up their attempts, failed.
    pub failed: u64,
}

/// A filter and page of the job list.
#[derive(Debug, Clone, Default)]
pub struct JobQuery {
    /// Only this state.
    pub state: Option<JobState>,
    /// Only this kind.
    pub kind: Option<JobKind>,
    /// Jobs older than this id (the page token).
    pub before_id: Option<i64>,
    /// Page size.
    pub limit: i64,
}

/// How a running job ended.
#[derive(Debug, Clone, Copy)]
pub enum JobOutcome<'a> {
    /// With a result.
    Succeeded(&'a serde_json::Value),
    /// With an error.
    Failed(&'a str),
    /// With an error and what the run computed before it (a simulation's converged steps).
    Incomplete {
        /// What stopped it.
        error: &'a str,
        /// The partial result.
        partial: &'a serde_json::Value,
    },
    /// Cancelled, with the best result so far if any.
    Cancelled(Option<&'a serde_json::Value>),
}

/// A progress record to store.
#[derive(Debug, Clone)]
pub struct ProgressEvent {
    /// Whether to keep it as an event row (one per optimiser iteration), or only as the job's
    /// latest progress.
    pub store_event: bool,
    /// Optimiser iteration.
    pub iteration: Option<i64>,
    /// Forward runs.
    pub evaluations: Option<i64>,
    /// Best cost.
    pub best_cost: Option<f64>,
    /// The record.
    pub payload: serde_json::Value,
}
