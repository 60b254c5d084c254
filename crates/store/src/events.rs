//! Progress of running jobs: the latest record on the job and an event row per iteration.

use crate::decode::event_of;
use crate::queue::written;
use crate::{Claim, EVENTS_CHANNEL, JobEvent, ProgressEvent, Store, StoreError, Written, now_ms};

impl Store {
    /// Records progress if the job is still this claim's: the job's latest progress, a
    /// heartbeat that renews the lease for `lease_ms`, and one event row. Says whether a
    /// cancel has been asked for, or that the job is no longer this worker's.
    pub async fn progress(
        &self,
        claim: Claim,
        lease_ms: i64,
        event: &ProgressEvent,
    ) -> Result<Written, StoreError> {
        let now = now_ms();
        let payload = event.payload.to_string();
        let mut tx = self.pool.begin().await?;
        let row = sqlx::query(
            "UPDATE jobs SET progress_json = $1, heartbeat_at_ms = $2, lease_expires_at_ms = $3 \
             WHERE id = $4 AND claims = $5 AND state = 'running' RETURNING cancel_requested",
        )
        .bind(&payload)
        .bind(now)
        .bind(now + lease_ms)
        .bind(claim.job_id)
        .bind(claim.attempt)
        .fetch_optional(&mut *tx)
        .await?;
        if row.is_some() && event.store_event {
            sqlx::query(
                "INSERT INTO job_events (job_id, at_ms, iteration, evaluations, best_cost, \
                 payload_json) VALUES ($1, $2, $3, $4, $5, $6)",
            )
            .bind(claim.job_id)
            .bind(now)
            .bind(event.iteration)
            .bind(event.evaluations)
            .bind(event.best_cost)
            .bind(&payload)
            .execute(&mut *tx)
            .await?;
        }
        if row.is_some() {
            self.notify(&mut tx, EVENTS_CHANNEL, &claim.job_id.to_string())
                .await?;
        }
        tx.commit().await?;
        written(row.as_ref())
    }

    /// Events of a job after event id `after`.
    pub async fn events(&self, job_id: i64, after: i64) -> Result<Vec<JobEvent>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, job_id, at_ms, iteration, evaluations, best_cost, payload_json \
             FROM job_events WHERE job_id = $1 AND id > $2 ORDER BY id",
        )
        .bind(job_id)
        .bind(after)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(event_of).collect()
    }
}
