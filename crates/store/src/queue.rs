//! The durable job queue: enqueue, claim, heartbeat, finish, cancel, recovery and listing.

use sqlx::Row;

use crate::decode::{JOB_COLUMNS, job_of};
use crate::{
    Job, JobKind, JobOutcome, JobQuery, JobState, NewJob, Recovered, Store, StoreError, now_ms,
};

impl Store {
    /// Queues a job. With an idempotency key already used, returns that job instead
    /// (`false`: nothing new was queued). One `INSERT … ON CONFLICT DO NOTHING`, so
    /// concurrent submissions with one key queue one job and all get it.
    pub async fn enqueue(&self, j: NewJob<'_>) -> Result<(Job, bool), StoreError> {
        // One statement: the room check and the insert cannot be split by another submission.
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "INSERT INTO jobs (kind, state, max_attempts, created_at_ms, experiment_id, scene_id, \
             spec_json, idempotency_key) SELECT ?, 'queued', ?, ?, ?, ?, ?, ? \
             WHERE ? IS NULL OR (SELECT COUNT(*) FROM jobs WHERE state = 'queued') < ? \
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
        .bind(j.max_queued)
        .fetch_optional(&self.pool)
        .await?;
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

    /// The job queued with `key`, if any.
    pub async fn job_by_idempotency_key(&self, key: &str) -> Result<Option<Job>, StoreError> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE idempotency_key = ?"
        )))
        .bind(key)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(job_of).transpose()
    }

    /// A job by id.
    pub async fn job(&self, id: i64) -> Result<Option<Job>, StoreError> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?"
        )))
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(job_of).transpose()
    }

    /// Claims the oldest queued job for a worker: one `UPDATE … RETURNING`, so two workers
    /// never take the same job.
    pub async fn claim(&self) -> Result<Option<Job>, StoreError> {
        let now = now_ms();
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET state = 'running', claims = claims + 1, started_at_ms = ?1, \
             heartbeat_at_ms = ?1 \
             WHERE id = (SELECT id FROM jobs WHERE state = 'queued' ORDER BY id LIMIT 1) \
             AND state = 'queued' RETURNING {JOB_COLUMNS}"
        )))
        .bind(now)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(job_of).transpose()
    }

    /// A running job's sign of life.
    pub async fn heartbeat(&self, id: i64) -> Result<(), StoreError> {
        sqlx::query("UPDATE jobs SET heartbeat_at_ms = ? WHERE id = ? AND state = 'running'")
            .bind(now_ms())
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Ends a running job: `succeeded` with a result, `failed` with an error, or `cancelled`
    /// (with the best result so far, if any).
    pub async fn finish(&self, id: i64, end: JobOutcome<'_>) -> Result<(), StoreError> {
        let (state, result, error) = match end {
            JobOutcome::Succeeded(r) => ("succeeded", Some(r.to_string()), None),
            JobOutcome::Failed(e) => ("failed", None, Some(e.to_string())),
            JobOutcome::Cancelled(r) => ("cancelled", r.map(|r| r.to_string()), None),
        };
        sqlx::query(
            "UPDATE jobs SET state = ?, result_json = ?, error = ?, finished_at_ms = ? \
             WHERE id = ? AND state = 'running'",
        )
        .bind(state)
        .bind(result)
        .bind(error)
        .bind(now_ms())
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Puts a running job back in the queue (graceful shutdown before it finished).
    pub async fn requeue(&self, id: i64) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE jobs SET state = 'queued', started_at_ms = NULL, heartbeat_at_ms = NULL \
             WHERE id = ? AND state = 'running'",
        )
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Cancels a job: a queued one at once; a running one is flagged and stops at its next
    /// evaluation. Returns the job as it is now.
    pub async fn cancel(&self, id: i64) -> Result<Option<Job>, StoreError> {
        let now = now_ms();
        sqlx::query(
            "UPDATE jobs SET state = 'cancelled', finished_at_ms = ? WHERE id = ? AND state = 'queued'",
        )
        .bind(now)
        .bind(id)
        .execute(&self.pool)
        .await?;
        sqlx::query("UPDATE jobs SET cancel_requested = 1 WHERE id = ? AND state = 'running'")
            .bind(id)
            .execute(&self.pool)
            .await?;
        self.job(id).await
    }

    /// Whether a cancel was asked for.
    pub async fn cancel_requested(&self, id: i64) -> Result<bool, StoreError> {
        let row = sqlx::query("SELECT cancel_requested FROM jobs WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(match row {
            Some(r) => r.try_get::<i64, _>("cancel_requested")? != 0,
            None => false,
        })
    }

    /// Start-up recovery: jobs left `running` by a dead process go back to `queued` with
    /// `attempts + 1`, or fail once they have used up `max_attempts`, with the reason kept.
    pub async fn recover(&self) -> Result<Recovered, StoreError> {
        let mut tx = self.pool.begin().await?;
        let failed = sqlx::query(
            "UPDATE jobs SET state = 'failed', attempts = attempts + 1, finished_at_ms = ?, \
             error = 'interrupted ' || (attempts + 1) || ' times by a stopped server; giving up' \
             WHERE state = 'running' AND attempts + 1 >= max_attempts",
        )
        .bind(now_ms())
        .execute(&mut *tx)
        .await?
        .rows_affected();
        let requeued = sqlx::query(
            "UPDATE jobs SET state = 'queued', attempts = attempts + 1, started_at_ms = NULL, \
             heartbeat_at_ms = NULL WHERE state = 'running'",
        )
        .execute(&mut *tx)
        .await?
        .rows_affected();
        tx.commit().await?;
        Ok(Recovered { requeued, failed })
    }

    /// Jobs, newest first, filtered and paged.
    pub async fn jobs(&self, q: &JobQuery) -> Result<Vec<Job>, StoreError> {
        let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE (?1 IS NULL OR state = ?1) \
             AND (?2 IS NULL OR kind = ?2) AND (?3 IS NULL OR id < ?3) ORDER BY id DESC LIMIT ?4"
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

#[cfg(test)]
mod tests {
    use crate::{JobKind, JobState, NewJob, Store, StoreError};

    fn job<'a>(spec: &'a serde_json::Value, key: Option<&'a str>) -> NewJob<'a> {
        NewJob {
            kind: JobKind::Simulation,
            experiment_id: None,
            scene_id: None,
            spec,
            idempotency_key: key,
            max_attempts: 3,
            max_queued: Some(2),
        }
    }

    async fn queued(store: &Store) -> i64 {
        let counts = store.counts().await.expect("counts");
        counts
            .iter()
            .find(|(s, _)| *s == JobState::Queued)
            .map_or(0, |c| c.1)
    }

    /// The room check is part of the insert: 16 concurrent submissions against room for two
    /// queue two and are refused as full, never a third; a key already queued still gets its
    /// job when the queue is full. (The API checked the room, then inserted: submissions
    /// racing between the two could pass the check together.)
    #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
    async fn regression_the_queue_limit_was_checked_apart_from_the_insert() {
        let path = std::env::temp_dir().join(format!(
            "fracfit-queue-limit-{}-{}.db",
            std::process::id(),
            crate::clock::now_ms()
        ));
        let store = Store::open(&path).await.expect("store");
        let spec = serde_json::json!({"scene": "dct_homogeneous"});
        let (keyed, created) = store.enqueue(job(&spec, Some("k"))).await.expect("first");
        assert!(created);
        let tasks: Vec<_> = (0..16)
            .map(|_| {
                let (store, spec) = (store.clone(), spec.clone());
                tokio::spawn(async move { store.enqueue(job(&spec, None)).await.map(|j| j.1) })
            })
            .collect();
        let (mut ok, mut full) = (0, 0);
        for t in tasks {
            match t.await.expect("task") {
                Ok(true) => ok += 1,
                Err(StoreError::QueueFull(2)) => full += 1,
                other => panic!("unexpected {other:?}"),
            }
        }
        assert_eq!((ok, full), (1, 15));
        assert_eq!(queued(&store).await, 2);
        let (again, created) = store.enqueue(job(&spec, Some("k"))).await.expect("retry");
        assert_eq!((again.id, created), (keyed.id, false));
        let _ = std::fs::remove_file(&path);
    }
}
