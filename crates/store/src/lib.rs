//! fracfit's store on SQLite (WAL, foreign keys on, busy timeout): experiments, scenes, the
//! durable job queue and its progress events, API tokens. Migrations in `migrations/` are
//! embedded and run at open. Queries are checked at run time, so nothing needs a live database
//! to build.

use std::str::FromStr;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Row, SqlitePool};

/// Store errors.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database failed.
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    /// Migrations failed.
    #[error("migrations: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// A stored JSON column did not parse.
    #[error("stored JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A row that should exist does not.
    #[error("{0} not found")]
    NotFound(String),
}

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

/// RFC 3339 UTC text of a Unix-millisecond time (civil-from-days, no time crate).
pub fn rfc3339(ms: i64) -> String {
    let secs = ms.div_euclid(1000);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        ms.rem_euclid(1000)
    )
}

/// Hex sha256.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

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

/// What start-up recovery did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Recovered {
    /// Jobs left running by a dead process, queued again.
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

const JOB_COLUMNS: &str = "id, kind, state, attempts, claims, max_attempts, created_at_ms, started_at_ms, \
     finished_at_ms, heartbeat_at_ms, experiment_id, scene_id, spec_json, progress_json, \
     result_json, error, cancel_requested";

/// The store.
#[derive(Debug, Clone)]
pub struct Store {
    pool: SqlitePool,
}

fn json_column(
    row: &sqlx::sqlite::SqliteRow,
    name: &str,
) -> Result<Option<serde_json::Value>, StoreError> {
    let text: Option<String> = row.try_get(name)?;
    Ok(match text {
        Some(t) => Some(serde_json::from_str(&t)?),
        None => None,
    })
}

fn job_of(row: &sqlx::sqlite::SqliteRow) -> Result<Job, StoreError> {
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
        spec: json_column(row, "spec_json")?.unwrap_or_default(),
        progress: json_column(row, "progress_json")?,
        result: json_column(row, "result_json")?,
        error: row.try_get("error")?,
        cancel_requested: row.try_get::<i64, _>("cancel_requested")? != 0,
    })
}

fn experiment_of(row: &sqlx::sqlite::SqliteRow) -> Result<Experiment, StoreError> {
    Ok(Experiment {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        created_at_ms: row.try_get("created_at_ms")?,
        content_hash: row.try_get("content_hash")?,
        content_type: row.try_get("content_type")?,
        curve: json_column(row, "curve_json")?.unwrap_or_default(),
        summary: json_column(row, "summary_json")?.unwrap_or_default(),
    })
}

impl Store {
    /// Opens (creating if needed) the database file at `path` and runs the migrations.
    pub async fn open(path: &std::path::Path) -> Result<Self, StoreError> {
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .busy_timeout(Duration::from_secs(10));
        let pool = SqlitePoolOptions::new()
            .max_connections(8)
            .connect_with(options)
            .await?;
        sqlx::migrate!("../../migrations").run(&pool).await?;
        Ok(Self { pool })
    }

    /// The pool (for health checks).
    pub fn pool(&self) -> &SqlitePool {
        &self.pool
    }

    /// Stores an experiment; the same bytes uploaded again return the stored one.
    pub async fn insert_experiment(
        &self,
        e: NewExperiment<'_>,
    ) -> Result<(Experiment, bool), StoreError> {
        let hash = sha256_hex(e.original);
        if let Some(found) = self.experiment_by_hash(&hash).await? {
            return Ok((found, false));
        }
        let id: i64 = sqlx::query(
            "INSERT INTO experiments (name, created_at_ms, content_hash, content_type, original, \
             curve_json, summary_json) VALUES (?, ?, ?, ?, ?, ?, ?) RETURNING id",
        )
        .bind(e.name)
        .bind(now_ms())
        .bind(&hash)
        .bind(e.content_type)
        .bind(e.original)
        .bind(e.curve.to_string())
        .bind(e.summary.to_string())
        .fetch_one(&self.pool)
        .await?
        .try_get("id")?;
        let stored = self
            .experiment(id)
            .await?
            .ok_or_else(|| StoreError::NotFound(format!("experiment {id}")))?;
        Ok((stored, true))
    }

    async fn experiment_by_hash(&self, hash: &str) -> Result<Option<Experiment>, StoreError> {
        let row = sqlx::query(
            "SELECT id, name, created_at_ms, content_hash, content_type, curve_json, summary_json \
             FROM experiments WHERE content_hash = ?",
        )
        .bind(hash)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(experiment_of).transpose()
    }

    /// An experiment by id.
    pub async fn experiment(&self, id: i64) -> Result<Option<Experiment>, StoreError> {
        let row = sqlx::query(
            "SELECT id, name, created_at_ms, content_hash, content_type, curve_json, summary_json \
             FROM experiments WHERE id = ?",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(experiment_of).transpose()
    }

    /// The original upload of an experiment.
    pub async fn experiment_original(&self, id: i64) -> Result<Option<Vec<u8>>, StoreError> {
        let row = sqlx::query("SELECT original FROM experiments WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(match row {
            Some(r) => Some(r.try_get("original")?),
            None => None,
        })
    }

    /// Experiments, newest first, older than `before_id`.
    pub async fn experiments(
        &self,
        before_id: Option<i64>,
        limit: i64,
    ) -> Result<Vec<Experiment>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, name, created_at_ms, content_hash, content_type, '{}' AS curve_json, \
             summary_json FROM experiments WHERE (?1 IS NULL OR id < ?1) ORDER BY id DESC LIMIT ?2",
        )
        .bind(before_id)
        .bind(limit)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(experiment_of).collect()
    }

    /// Stores a scene (deduplicated by content) and returns its id.
    pub async fn insert_scene(&self, scene: &serde_json::Value) -> Result<i64, StoreError> {
        let text = scene.to_string();
        let hash = sha256_hex(text.as_bytes());
        sqlx::query(
            "INSERT INTO scenes (created_at_ms, content_hash, scene_json) VALUES (?, ?, ?) \
             ON CONFLICT (content_hash) DO NOTHING",
        )
        .bind(now_ms())
        .bind(&hash)
        .bind(&text)
        .execute(&self.pool)
        .await?;
        Ok(sqlx::query("SELECT id FROM scenes WHERE content_hash = ?")
            .bind(&hash)
            .fetch_one(&self.pool)
            .await?
            .try_get("id")?)
    }

    /// A stored scene.
    pub async fn scene(&self, id: i64) -> Result<Option<serde_json::Value>, StoreError> {
        let row = sqlx::query("SELECT scene_json FROM scenes WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(match row {
            Some(r) => Some(serde_json::from_str(
                &r.try_get::<String, _>("scene_json")?,
            )?),
            None => None,
        })
    }

    /// Queues a job. With an idempotency key already used, returns that job instead
    /// (`false`: nothing new was queued).
    pub async fn enqueue(&self, j: NewJob<'_>) -> Result<(Job, bool), StoreError> {
        if let Some(key) = j.idempotency_key {
            let row = sqlx::query(sqlx::AssertSqlSafe(format!(
                "SELECT {JOB_COLUMNS} FROM jobs WHERE idempotency_key = ?"
            )))
            .bind(key)
            .fetch_optional(&self.pool)
            .await?;
            if let Some(r) = row {
                return Ok((job_of(&r)?, false));
            }
        }
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "INSERT INTO jobs (kind, state, max_attempts, created_at_ms, experiment_id, scene_id, \
             spec_json, idempotency_key) VALUES (?, 'queued', ?, ?, ?, ?, ?, ?) RETURNING {JOB_COLUMNS}"
        )))
        .bind(j.kind.as_str())
        .bind(j.max_attempts)
        .bind(now_ms())
        .bind(j.experiment_id)
        .bind(j.scene_id)
        .bind(j.spec.to_string())
        .bind(j.idempotency_key)
        .fetch_one(&self.pool)
        .await?;
        Ok((job_of(&row)?, true))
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
        rows.iter()
            .map(|r| {
                Ok(JobEvent {
                    id: r.try_get("id")?,
                    job_id: r.try_get("job_id")?,
                    at_ms: r.try_get("at_ms")?,
                    iteration: r.try_get("iteration")?,
                    evaluations: r.try_get("evaluations")?,
                    best_cost: r.try_get("best_cost")?,
                    payload: json_column(r, "payload_json")?.unwrap_or_default(),
                })
            })
            .collect()
    }

    /// Ends a running job: `succeeded` with a result, `failed` with an error, or `cancelled`
    /// (with the best result so far, if any).
    pub async fn finish(&self, id: i64, end: Finish<'_>) -> Result<(), StoreError> {
        let (state, result, error) = match end {
            Finish::Succeeded(r) => ("succeeded", Some(r.to_string()), None),
            Finish::Failed(e) => ("failed", None, Some(e.to_string())),
            Finish::Cancelled(r) => ("cancelled", r.map(|r| r.to_string()), None),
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

    /// Jobs per state (every state present, zero if none).
    pub async fn counts(&self) -> Result<Vec<(JobState, i64)>, StoreError> {
        let rows = sqlx::query("SELECT state, COUNT(*) AS n FROM jobs GROUP BY state")
            .fetch_all(&self.pool)
            .await?;
        let mut out: Vec<(JobState, i64)> = JobState::ALL.iter().map(|s| (*s, 0)).collect();
        for r in rows {
            let state: String = r.try_get("state")?;
            let n: i64 = r.try_get("n")?;
            if let Some(slot) = out.iter_mut().find(|(s, _)| s.as_str() == state) {
                slot.1 = n;
            }
        }
        Ok(out)
    }

    /// Durations (s) of finished jobs by kind: count and sum, for the metrics.
    pub async fn durations(&self) -> Result<Vec<(String, i64, f64)>, StoreError> {
        let rows = sqlx::query(
            "SELECT kind, COUNT(*) AS n, SUM(finished_at_ms - started_at_ms) / 1000.0 AS s \
             FROM jobs WHERE finished_at_ms IS NOT NULL AND started_at_ms IS NOT NULL GROUP BY kind",
        )
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                Ok((
                    r.try_get("kind")?,
                    r.try_get("n")?,
                    r.try_get::<Option<f64>, _>("s")?.unwrap_or(0.0),
                ))
            })
            .collect()
    }

    /// Rows in each table: experiments, scenes, jobs, job events, tokens (to show that a
    /// refused request changed nothing).
    pub async fn table_counts(&self) -> Result<[i64; 5], StoreError> {
        let row = sqlx::query(
            "SELECT (SELECT COUNT(*) FROM experiments) AS e, (SELECT COUNT(*) FROM scenes) AS s, \
             (SELECT COUNT(*) FROM jobs) AS j, (SELECT COUNT(*) FROM job_events) AS v, \
             (SELECT COUNT(*) FROM api_tokens) AS t",
        )
        .fetch_one(&self.pool)
        .await?;
        Ok([
            row.try_get("e")?,
            row.try_get("s")?,
            row.try_get("j")?,
            row.try_get("v")?,
            row.try_get("t")?,
        ])
    }

    /// Every stored token hash (for the test that no token is kept in clear).
    pub async fn token_hashes(&self) -> Result<Vec<String>, StoreError> {
        let rows = sqlx::query("SELECT token_hash FROM api_tokens")
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(|r| Ok(r.try_get("token_hash")?)).collect()
    }

    /// Stores an API token's hash under a name.
    pub async fn add_token(&self, name: &str, token: &str) -> Result<(), StoreError> {
        sqlx::query("INSERT INTO api_tokens (name, token_hash, created_at_ms) VALUES (?, ?, ?)")
            .bind(name)
            .bind(sha256_hex(token.as_bytes()))
            .bind(now_ms())
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Whether any token exists (then writes need one).
    pub async fn tokens_exist(&self) -> Result<bool, StoreError> {
        Ok(sqlx::query("SELECT 1 FROM api_tokens LIMIT 1")
            .fetch_optional(&self.pool)
            .await?
            .is_some())
    }

    /// Whether `token` is a stored token.
    pub async fn token_valid(&self, token: &str) -> Result<bool, StoreError> {
        Ok(sqlx::query("SELECT 1 FROM api_tokens WHERE token_hash = ?")
            .bind(sha256_hex(token.as_bytes()))
            .fetch_optional(&self.pool)
            .await?
            .is_some())
    }
}

/// How a running job ended.
#[derive(Debug, Clone, Copy)]
pub enum Finish<'a> {
    /// With a result.
    Succeeded(&'a serde_json::Value),
    /// With an error.
    Failed(&'a str),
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
