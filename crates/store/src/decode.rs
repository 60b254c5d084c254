//! Rows into the store's types. A JSON column that must hold a value and holds none is an
//! error, never a default.

use sqlx::Row;
use sqlx::any::AnyRow;

use crate::{Experiment, Job, JobEvent, StoreError};

pub(crate) const JOB_COLUMNS: &str = "id, kind, state, attempts, claims, max_attempts, created_at_ms, started_at_ms, \
     finished_at_ms, heartbeat_at_ms, experiment_id, scene_id, spec_json, progress_json, \
     result_json, error, cancel_requested, lease_expires_at_ms, worker";

pub(crate) fn json_column(
    row: &AnyRow,
    name: &str,
) -> Result<Option<serde_json::Value>, StoreError> {
    let text: Option<String> = row.try_get(name)?;
    Ok(match text {
        Some(t) => Some(serde_json::from_str(&t)?),
        None => None,
    })
}

/// A JSON column that must hold a value.
pub(crate) fn required_json(
    row: &AnyRow,
    name: &'static str,
) -> Result<serde_json::Value, StoreError> {
    json_column(row, name)?.ok_or(StoreError::Null(name))
}

pub(crate) fn job_of(row: &AnyRow) -> Result<Job, StoreError> {
    let kind: String = row.try_get("kind")?;
    let state: String = row.try_get("state")?;
    let bad = |e: String| StoreError::Database(sqlx::Error::Decode(e.into()));
    Ok(Job {
        id: row.try_get("id")?,
        kind: kind.parse().map_err(bad)?,
        state: state.parse().map_err(bad)?,
        attempts: row.try_get("attempts")?,
        claims: row.try_get("claims")?,
        max_attempts: row.try_get("max_attempts")?,
        created_at_ms: row.try_get("created_at_ms")?,
        started_at_ms: row.try_get("started_at_ms")?,
        finished_at_ms: row.try_get("finished_at_ms")?,
        heartbeat_at_ms: row.try_get("heartbeat_at_ms")?,
        experiment_id: row.try_get("experiment_id")?,
        scene_id: row.try_get("scene_id")?,
        spec: required_json(row, "spec_json")?,
        progress: json_column(row, "progress_json")?,
        result: json_column(row, "result_json")?,
        error: row.try_get("error")?,
        cancel_requested: row.try_get::<i64, _>("cancel_requested")? != 0,
        lease_expires_at_ms: row.try_get("lease_expires_at_ms")?,
        worker: row.try_get("worker")?,
    })
}

pub(crate) fn experiment_of(row: &AnyRow) -> Result<Experiment, StoreError> {
    Ok(Experiment {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        created_at_ms: row.try_get("created_at_ms")?,
        content_hash: row.try_get("content_hash")?,
        content_type: row.try_get("content_type")?,
        curve: required_json(row, "curve_json")?,
        summary: required_json(row, "summary_json")?,
    })
}

pub(crate) fn event_of(row: &AnyRow) -> Result<JobEvent, StoreError> {
    Ok(JobEvent {
        id: row.try_get("id")?,
        job_id: row.try_get("job_id")?,
        at_ms: row.try_get("at_ms")?,
        iteration: row.try_get("iteration")?,
        evaluations: row.try_get("evaluations")?,
        best_cost: row.try_get("best_cost")?,
        payload: required_json(row, "payload_json")?,
    })
}
