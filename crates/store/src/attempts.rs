//! A job's attempt history (who ran it, from when to when, how it ended) and notices from
//! other processes (PostgreSQL's `LISTEN/NOTIFY`): jobs queued, cancels, new progress.

use serde::Serialize;
use sqlx::Row;
use sqlx::postgres::PgListener;

use crate::{
    Backend, CANCEL_CHANNEL, DatabaseUrl, EVENTS_CHANNEL, JOBS_CHANNEL, Store, StoreError,
};

/// One claim of a job by a worker.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Attempt {
    /// The job's claim count when it was taken (1 for the first run).
    pub attempt: i64,
    /// The worker (`host:pid:thread`).
    pub worker: String,
    /// When it was claimed (Unix ms).
    pub started_at_ms: i64,
    /// When it ended (Unix ms), if it has.
    pub ended_at_ms: Option<i64>,
    /// `succeeded`, `failed`, `cancelled`, `requeued` or `lease expired`; none while running.
    pub outcome: Option<String>,
}

impl Store {
    /// A job's attempts, first first.
    pub async fn attempts(&self, job_id: i64) -> Result<Vec<Attempt>, StoreError> {
        let rows = sqlx::query(
            "SELECT attempt, worker, started_at_ms, ended_at_ms, outcome FROM job_attempts \
             WHERE job_id = $1 ORDER BY attempt",
        )
        .bind(job_id)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                Ok(Attempt {
                    attempt: r.try_get("attempt")?,
                    worker: r.try_get("worker")?,
                    started_at_ms: r.try_get("started_at_ms")?,
                    ended_at_ms: r.try_get("ended_at_ms")?,
                    outcome: r.try_get("outcome")?,
                })
            })
            .collect()
    }

    /// Wake-ups from other processes: on PostgreSQL a listener on the job and cancel
    /// channels; on SQLite none (its one machine's workers poll, briefly).
    pub async fn listen(&self) -> Result<Option<Notifications>, StoreError> {
        let DatabaseUrl::Postgres(url) = self.url() else {
            return Ok(None);
        };
        debug_assert_eq!(self.backend(), Backend::Postgres);
        let mut listener = PgListener::connect(url).await?;
        listener
            .listen_all([JOBS_CHANNEL, CANCEL_CHANNEL, EVENTS_CHANNEL])
            .await?;
        Ok(Some(Notifications(listener)))
    }
}

/// What another process announced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Notice {
    /// A job was queued (or queued again).
    JobQueued,
    /// A client asked to cancel this running job.
    Cancel(i64),
    /// This job has new progress, or has ended.
    Progress(i64),
}

/// A PostgreSQL listener on fracfit's channels.
#[derive(Debug)]
pub struct Notifications(PgListener);

impl Notifications {
    /// The next notice; after a lost connection sqlx reconnects and re-listens, and the
    /// caller should look at the queue once (notices sent meanwhile are gone).
    pub async fn recv(&mut self) -> Result<Notice, StoreError> {
        loop {
            let n = self.0.recv().await?;
            let id = n.payload().parse();
            match (n.channel(), id) {
                (CANCEL_CHANNEL, Ok(id)) => return Ok(Notice::Cancel(id)),
                (EVENTS_CHANNEL, Ok(id)) => return Ok(Notice::Progress(id)),
                (JOBS_CHANNEL, _) => return Ok(Notice::JobQueued),
                _ => {}
            }
        }
    }
}
