//! How experiments and jobs look in responses.

use fracfit_store::{Experiment, Job, JobKind, JobState, rfc3339};
use serde::Serialize;

/// An experiment as the API shows it.
#[derive(Debug, Serialize)]
pub struct ExperimentView {
    id: i64,
    name: String,
    created_at: String,
    content_hash: String,
    content_type: String,
    summary: serde_json::Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    curve: Option<serde_json::Value>,
}

pub(crate) fn experiment_view(e: Experiment, with_curve: bool) -> ExperimentView {
    ExperimentView {
        id: e.id,
        name: e.name,
        created_at: rfc3339(e.created_at_ms),
        content_hash: e.content_hash,
        content_type: e.content_type,
        summary: e.summary,
        curve: with_curve.then_some(e.curve),
    }
}

/// A job as the API shows it.
#[derive(Debug, Serialize)]
pub struct JobView {
    id: i64,
    kind: JobKind,
    state: JobState,
    attempts: i64,
    /// The worker that claimed it last (`host:pid:thread`).
    worker: Option<String>,
    created_at: String,
    started_at: Option<String>,
    finished_at: Option<String>,
    duration_s: Option<f64>,
    experiment_id: Option<i64>,
    cancel_requested: bool,
    progress: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    result: Option<serde_json::Value>,
    error: Option<String>,
    spec: serde_json::Value,
    links: serde_json::Value,
    /// Who ran it and how each run ended (one job's page only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) attempt_history: Option<Vec<AttemptView>>,
}

/// One claim of a job as the API shows it.
#[derive(Debug, Serialize)]
pub struct AttemptView {
    attempt: i64,
    worker: String,
    started_at: String,
    ended_at: Option<String>,
    outcome: Option<String>,
}

pub(crate) fn attempt_view(a: fracfit_store::Attempt) -> AttemptView {
    AttemptView {
        attempt: a.attempt,
        worker: a.worker,
        started_at: rfc3339(a.started_at_ms),
        ended_at: a.ended_at_ms.map(rfc3339),
        outcome: a.outcome,
    }
}

pub(crate) fn path_of(kind: JobKind, id: i64) -> String {
    match kind {
        JobKind::Calibration => format!("/v1/calibrations/{id}"),
        JobKind::Simulation => format!("/v1/simulations/{id}"),
    }
}

pub(crate) fn job_view(j: Job, with_result: bool) -> JobView {
    let duration_s = match (j.started_at_ms, j.finished_at_ms) {
        (Some(a), Some(b)) => Some((b - a) as f64 / 1e3),
        (Some(a), None) if j.state == JobState::Running => {
            Some((fracfit_store::now_ms() - a) as f64 / 1e3)
        }
        _ => None,
    };
    let own = path_of(j.kind, j.id);
    let mut links = serde_json::json!({
        "self": own,
        "cancel": format!("{own}/cancel"),
    });
    // Only calibrations have an event stream (`/v1/calibrations/{id}/events`).
    if j.kind == JobKind::Calibration
        && let Some(map) = links.as_object_mut()
    {
        map.insert("events".into(), format!("{own}/events").into());
    }
    JobView {
        links,
        id: j.id,
        kind: j.kind,
        state: j.state,
        attempts: j.attempts,
        worker: j.worker,
        created_at: rfc3339(j.created_at_ms),
        started_at: j.started_at_ms.map(rfc3339),
        finished_at: j.finished_at_ms.map(rfc3339),
        duration_s,
        experiment_id: j.experiment_id,
        cancel_requested: j.cancel_requested,
        progress: j.progress,
        result: if with_result { j.result } else { None },
        error: j.error,
        spec: j.spec,
        attempt_history: None,
    }
}
