//! The durable job queue: enqueue, claim with a lease, renew, finish, cancel, expire and list.
//! Every write a worker makes names its [`Claim`]; a worker whose lease has expired writes
//! nothing and learns it from [`Written::Lost`].

use sqlx::Row;

use crate::decode::{JOB_COLUMNS, job_of};
use crate::{
    Backend, CANCEL_CHANNEL, Claim, EVENTS_CHANNEL, JOBS_CHANNEL, Job, JobKind, JobOutcome,
    JobQuery, JobState, NewJob, Recovered, Store, StoreError, Written, now_ms,
};

/// The advisory lock that makes the queue-room check and the insert one step on PostgreSQL
/// (SQLite runs one writer at a time, so its single statement is enough).
const QUEUE_ROOM_LOCK: i64 = 0x0066_7261_6366_6974; // "fracfit" in ASCII

/// A running job whose lease has run out (or that never had one: rows from before leases).
const EXPIRED: &str =
    "state = 'running' AND (lease_expires_at_ms IS NULL OR lease_expires_at_ms < $1)";

impl Store {
    /// Queues a job. With an idempotency key already used, returns that job instead
    /// (`false`: nothing new was queued). One `INSERT … ON CONFLICT DO NOTHING`, so
    /// concurrent submissions with one key queue one job and all get it.
    pub async fn enqueue(&self, j: NewJob<'_>) -> Result<(Job, bool), StoreError> {
        let mut tx = self.pool.begin().await?;
        if self.backend() == Backend::Postgres {
            sqlx::query("SELECT pg_advisory_xact_lock($1)")
                .bind(QUEUE_ROOM_LOCK)
                .execute(&mut *tx)
                .await?;
        }
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "INSERT INTO jobs (kind, state, max_attempts, created_at_ms, experiment_id, scene_id, \
             spec_json, idempotency_key) SELECT $1, 'queued', $2, $3, $4, $5, $6, $7 \
             WHERE $8 IS NULL OR (SELECT COUNT(*) FROM jobs WHERE state = 'queued') < $8 \
             ON CONFLICT (idempotency_key) DO NOTHING RETURNING {JOB_COLUMNS}"
        )))
        .bind(j.kind.as_str())
        .bind(j.max_attempts)
        .bind(now_ms())
        .bind(j.experiment_id)
        .bind(j.scene_id)
        .bind(j.spec.to_string())
        .bind(j.idempotency_key)
        .bind(j.max_queued)
        .fetch_optional(&mut *tx)
        .await?;
        if row.is_some() {
            self.notify(&mut tx, JOBS_CHANNEL, "").await?;
        }
        tx.commit().await?;
        if let Some(r) = row {
            return Ok((job_of(&r)?, true));
        }
        // No row: the key was taken (its job is the answer, full queue or not), or the queue
        // is full.
        if let Some(key) = j.idempotency_key
            && let Some(found) = self.job_by_idempotency_key(key).await?
        {
            return Ok((found, false));
        }
        match j.max_queued {
            Some(max) => Err(StoreError::QueueFull(max)),
            None => Err(StoreError::NotFound("the job just queued".into())),
        }
    }

    /// `NOTIFY channel, payload` on PostgreSQL (delivered when `tx` commits); nothing on SQLite.
    pub(crate) async fn notify(
        &self,
        tx: &mut sqlx::Transaction<'_, sqlx::Any>,
        channel: &str,
        payload: &str,
    ) -> Result<(), StoreError> {
        if self.backend() == Backend::Postgres {
            sqlx::query("SELECT pg_notify($1, $2)")
                .bind(channel)
                .bind(payload)
                .execute(&mut **tx)
                .await?;
        }
        Ok(())
    }

    /// The job queued with `key`, if any.
    pub async fn job_by_idempotency_key(&self, key: &str) -> Result<Option<Job>, StoreError> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE idempotency_key = $1"
        )))
        .bind(key)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(job_of).transpose()
    }

    /// A job by id.
    pub async fn job(&self, id: i64) -> Result<Option<Job>, StoreError> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1"
        )))
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(job_of).transpose()
    }

    /// Claims the oldest queued job for `worker`, holding it for `lease_ms`: one
    /// `UPDATE … RETURNING` (with `FOR UPDATE SKIP LOCKED` on PostgreSQL, so claimers never
    /// wait on each other), so two workers never take the same job. The attempt is recorded.
    pub async fn claim(&self, worker: &str, lease_ms: i64) -> Result<Option<Job>, StoreError> {
        let now = now_ms();
        let skip_locked = match self.backend() {
            Backend::Postgres => " FOR UPDATE SKIP LOCKED",
            Backend::Sqlite => "",
        };
        let mut tx = self.pool.begin().await?;
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET state = 'running', claims = claims + 1, started_at_ms = $1, \
             heartbeat_at_ms = $1, lease_expires_at_ms = $2, worker = $3 \
             WHERE id = (SELECT id FROM jobs WHERE state = 'queued' ORDER BY id LIMIT 1\
             {skip_locked}) AND state = 'queued' RETURNING {JOB_COLUMNS}"
        )))
        .bind(now)
        .bind(now + lease_ms)
        .bind(worker)
        .fetch_optional(&mut *tx)
        .await?;
        let Some(row) = row else {
            return Ok(None);
        };
        let job = job_of(&row)?;
        sqlx::query(
            "INSERT INTO job_attempts (job_id, attempt, worker, started_at_ms) \
             VALUES ($1, $2, $3, $4)",
        )
        .bind(job.id)
        .bind(job.claims)
        .bind(worker)
        .bind(now)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(Some(job))
    }

    /// Renews a running job's lease for `lease_ms` from now, if it is still this claim's.
    pub async fn heartbeat(&self, claim: Claim, lease_ms: i64) -> Result<Written, StoreError> {
        let now = now_ms();
        let row = sqlx::query(
            "UPDATE jobs SET heartbeat_at_ms = $1, lease_expires_at_ms = $2 \
             WHERE id = $3 AND claims = $4 AND state = 'running' RETURNING cancel_requested",
        )
        .bind(now)
        .bind(now + lease_ms)
        .bind(claim.job_id)
        .bind(claim.attempt)
        .fetch_optional(&self.pool)
        .await?;
        written(row.as_ref())
    }

    /// Ends a running job: `succeeded` with a result, `failed` with an error, or `cancelled`
    /// (with the best result so far, if any). Nothing is written if the claim is stale.
    pub async fn finish(&self, claim: Claim, end: JobOutcome<'_>) -> Result<Written, StoreError> {
        let (state, result, error) = match end {
            JobOutcome::Succeeded(r) => ("succeeded", Some(r.to_string()), None),
            JobOutcome::Failed(e) => ("failed", None, Some(e.to_string())),
            JobOutcome::Incomplete { error, partial } => {
                ("failed", Some(partial.to_string()), Some(error.to_string()))
            }
            JobOutcome::Cancelled(r) => ("cancelled", r.map(|r| r.to_string()), None),
        };
        let now = now_ms();
        let mut tx = self.pool.begin().await?;
        let row = sqlx::query(
            "UPDATE jobs SET state = $1, result_json = $2, error = $3, finished_at_ms = $4, \
             lease_expires_at_ms = NULL WHERE id = $5 AND claims = $6 AND state = 'running' \
             RETURNING cancel_requested",
        )
        .bind(state)
        .bind(result)
        .bind(error)
        .bind(now)
        .bind(claim.job_id)
        .bind(claim.attempt)
        .fetch_optional(&mut *tx)
        .await?;
        if row.is_some() {
            end_attempt(&mut tx, claim, state, now).await?;
            self.notify(&mut tx, EVENTS_CHANNEL, &claim.job_id.to_string())
                .await?;
        }
        tx.commit().await?;
        written(row.as_ref())
    }

    /// Puts a running job back in the queue (graceful shutdown before it finished).
    pub async fn requeue(&self, claim: Claim) -> Result<Written, StoreError> {
        let now = now_ms();
        let mut tx = self.pool.begin().await?;
        let row = sqlx::query(
            "UPDATE jobs SET state = 'queued', started_at_ms = NULL, heartbeat_at_ms = NULL, \
             lease_expires_at_ms = NULL WHERE id = $1 AND claims = $2 AND state = 'running' \
             RETURNING cancel_requested",
        )
        .bind(claim.job_id)
        .bind(claim.attempt)
        .fetch_optional(&mut *tx)
        .await?;
        if row.is_some() {
            end_attempt(&mut tx, claim, "requeued", now).await?;
            self.notify(&mut tx, JOBS_CHANNEL, "").await?;
        }
        tx.commit().await?;
        written(row.as_ref())
    }

    /// Cancels a job: a queued one at once; a running one is flagged (and announced on
    /// PostgreSQL) and stops at its worker's next progress or heartbeat. Returns the job.
    pub async fn cancel(&self, id: i64) -> Result<Option<Job>, StoreError> {
        let now = now_ms();
        let mut tx = self.pool.begin().await?;
        sqlx::query(
            "UPDATE jobs SET state = 'cancelled', finished_at_ms = $1 WHERE id = $2 AND state = 'queued'",
        )
        .bind(now)
        .bind(id)
        .execute(&mut *tx)
        .await?;
        let flagged =
            sqlx::query("UPDATE jobs SET cancel_requested = 1 WHERE id = $1 AND state = 'running'")
                .bind(id)
                .execute(&mut *tx)
                .await?
                .rows_affected();
        if flagged > 0 {
            self.notify(&mut tx, CANCEL_CHANNEL, &id.to_string())
                .await?;
        }
        tx.commit().await?;
        self.job(id).await
    }

    /// Whether a cancel was asked for.
    pub async fn cancel_requested(&self, id: i64) -> Result<bool, StoreError> {
        let row = sqlx::query("SELECT cancel_requested FROM jobs WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(match row {
            Some(r) => r.try_get::<i64, _>("cancel_requested")? != 0,
            None => false,
        })
    }

    /// Jobs whose worker stopped renewing the lease (killed, its machine lost) go back to
    /// `queued` with `attempts + 1`, or fail once they have used up `max_attempts`; their
    /// attempt rows say `lease expired`. Any worker may run this at any time.
    pub async fn expire_leases(&self) -> Result<Recovered, StoreError> {
        let now = now_ms();
        let mut tx = self.pool.begin().await?;
        let failed = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET state = 'failed', attempts = attempts + 1, finished_at_ms = $1, \
             lease_expires_at_ms = NULL, error = 'its worker stopped renewing the lease ' || \
             (attempts + 1) || ' times (killed or lost); giving up' \
             WHERE {EXPIRED} AND attempts + 1 >= max_attempts RETURNING id, claims"
        )))
        .bind(now)
        .fetch_all(&mut *tx)
        .await?;
        let requeued = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET state = 'queued', attempts = attempts + 1, started_at_ms = NULL, \
             heartbeat_at_ms = NULL, lease_expires_at_ms = NULL WHERE {EXPIRED} \
             RETURNING id, claims"
        )))
        .bind(now)
        .fetch_all(&mut *tx)
        .await?;
        for row in failed.iter().chain(&requeued) {
            let claim = Claim {
                job_id: row.try_get("id")?,
                attempt: row.try_get("claims")?,
            };
            end_attempt(&mut tx, claim, "lease expired", now).await?;
        }
        if !requeued.is_empty() {
            self.notify(&mut tx, JOBS_CHANNEL, "").await?;
        }
        tx.commit().await?;
        Ok(Recovered {
            requeued: requeued.len() as u64,
            failed: failed.len() as u64,
        })
    }

    /// Jobs, newest first, filtered and paged.
    pub async fn jobs(&self, q: &JobQuery) -> Result<Vec<Job>, StoreError> {
        let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE ($1 IS NULL OR state = $1) \
             AND ($2 IS NULL OR kind = $2) AND ($3 IS NULL OR id < $3) ORDER BY id DESC LIMIT $4"
        )))
        .bind(q.state.map(JobState::as_str))
        .bind(q.kind.map(JobKind::as_str))
        .bind(q.before_id)
        .bind(q.limit)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(job_of).collect()
    }
}

/// Closes an attempt's history row.
async fn end_attempt(
    tx: &mut sqlx::Transaction<'_, sqlx::Any>,
    claim: Claim,
    outcome: &str,
    now: i64,
) -> Result<(), StoreError> {
    sqlx::query(
        "UPDATE job_attempts SET ended_at_ms = $1, outcome = $2 \
         WHERE job_id = $3 AND attempt = $4 AND outcome IS NULL",
    )
    .bind(now)
    .bind(outcome)
    .bind(claim.job_id)
    .bind(claim.attempt)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// A fenced write's answer from its `RETURNING cancel_requested` row.
pub(crate) fn written(row: Option<&sqlx::any::AnyRow>) -> Result<Written, StoreError> {
    Ok(match row {
        Some(r) => Written::Held {
            cancel_requested: r.try_get::<i64, _>("cancel_requested")? != 0,
        },
        None => Written::Lost,
    })
}
