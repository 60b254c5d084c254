//! Progress of running jobs: the latest record on the job and an event row per iteration.

use sqlx::Row;

use crate::decode::event_of;
use crate::{JobEvent, ProgressEvent, Store, StoreError, now_ms};

impl Store {
    /// Records progress: one event row, the job's latest progress and a heartbeat. Returns
    /// whether a cancel has been asked for.
    pub async fn progress(&self, id: i64, event: &ProgressEvent) -> Result<bool, StoreError> {
        let now = now_ms();
        let payload = event.payload.to_string();
        let mut tx = self.pool.begin().await?;
        if event.store_event {
            sqlx::query(
                "INSERT INTO job_events (job_id, at_ms, iteration, evaluations, best_cost, \
                 payload_json) VALUES (?, ?, ?, ?, ?, ?)",
            )
            .bind(id)
            .bind(now)
            .bind(event.iteration)
            .bind(event.evaluations)
            .bind(event.best_cost)
            .bind(&payload)
            .execute(&mut *tx)
            .await?;
        }
        let row = sqlx::query(
            "UPDATE jobs SET progress_json = ?, heartbeat_at_ms = ? WHERE id = ? \
             RETURNING cancel_requested",
        )
        .bind(&payload)
        .bind(now)
        .bind(id)
        .fetch_optional(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(match row {
            Some(r) => r.try_get::<i64, _>("cancel_requested")? != 0,
            None => false,
        })
    }

    /// Events of a job after event id `after`.
    pub async fn events(&self, job_id: i64, after: i64) -> Result<Vec<JobEvent>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, job_id, at_ms, iteration, evaluations, best_cost, payload_json \
             FROM job_events WHERE job_id = ? AND id > ? ORDER BY id",
        )
        .bind(job_id)
        .bind(after)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(event_of).collect()
    }
}
