//! fracfit's store: experiments, scenes, the durable job queue with leases and attempt
//! history, progress events, API tokens. One type over two backends through sqlx's `Any`
//! driver: SQLite (the embedded default: WAL, foreign keys on, busy timeout) and PostgreSQL
//! (many API and worker processes on many machines). Every query is written once, with `$N`
//! parameters both engines read; the few statements that differ (the claim's
//! `FOR UPDATE SKIP LOCKED`, the queue-room lock, `NOTIFY`) branch on [`Backend`].
//! Migrations in `migrations/sqlite` and `migrations/postgres` are embedded and run at open.

mod attempts;
mod clock;
mod copy;
mod decode;
mod events;
mod experiments;
mod queue;
mod stats;
mod tokens;
mod types;
mod url;

use std::time::Duration;

use sha2::{Digest, Sha256};
use sqlx::any::{AnyPoolOptions, install_default_drivers};
use sqlx::{AnyPool, Executor};

pub use attempts::{Attempt, Notice, Notifications};
pub use clock::{now_ms, rfc3339};
pub use copy::Copied;
pub use types::{
    Claim, Experiment, Job, JobEvent, JobKind, JobOutcome, JobQuery, JobState, NewExperiment,
    NewJob, ProgressEvent, Recovered, Written,
};
pub use url::{Backend, DatabaseUrl};

/// The PostgreSQL channel a queued job is announced on (`NOTIFY fracfit_jobs`).
pub const JOBS_CHANNEL: &str = "fracfit_jobs";
/// The PostgreSQL channel a cancel request is announced on, with the job id as payload.
pub const CANCEL_CHANNEL: &str = "fracfit_cancel";
/// The PostgreSQL channel new progress (or a job's end) is announced on, with the job id.
pub const EVENTS_CHANNEL: &str = "fracfit_events";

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
    /// A column that must hold a value is NULL.
    #[error("stored column {0} is NULL")]
    Null(&'static str),
    /// A row that should exist does not.
    #[error("{0} not found")]
    NotFound(String),
    /// The queue already holds its most jobs.
    #[error("{0} jobs are queued; try again later")]
    QueueFull(i64),
    /// The database URL is not one the store can open.
    #[error("database URL {url:?}: {why}")]
    Url {
        /// The URL as given (password hidden).
        url: String,
        /// What is wrong with it.
        why: String,
    },
    /// `migrate-store` into a store that already holds rows.
    #[error("the destination store is not empty ({0} rows); it must be new")]
    NotEmpty(i64),
}

/// The content hash of stored bytes: sha256, lower-case hex.
pub fn content_hash(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

/// The store.
#[derive(Debug, Clone)]
pub struct Store {
    pool: AnyPool,
    url: DatabaseUrl,
}

/// SQLite's settings for every connection: WAL so readers never block the writer, and a
/// busy timeout so concurrent writers (threads or processes) wait instead of failing.
const SQLITE_PRAGMAS: &str = "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL; \
     PRAGMA foreign_keys = ON; PRAGMA busy_timeout = 10000;";

/// PostgreSQL's setting for every session: a transaction left open by a client that stopped
/// mid-way (a worker stalled or its machine lost between two statements) is ended by the
/// server after this long, releasing the job row it locked. Without it the row stays locked
/// until the client wakes, and every other worker's lease sweep waits on it. The store's own
/// transactions last milliseconds; this is far above them and below any sensible lease.
/// The session is named after this process (`fracfit <pid>`) so `pg_stat_activity` shows
/// whose it is.
const POSTGRES_IDLE_TRANSACTION: &str = "SET idle_in_transaction_session_timeout = '5s'";

fn postgres_session_name() -> sqlx::AssertSqlSafe<String> {
    sqlx::AssertSqlSafe(format!(
        "SET application_name = 'fracfit {}'",
        std::process::id()
    ))
}

impl Store {
    /// Opens (creating if needed) the SQLite file at `path` and runs the migrations.
    pub async fn open(path: &std::path::Path) -> Result<Self, StoreError> {
        Self::connect(&DatabaseUrl::Sqlite(path.to_path_buf())).await
    }

    /// Opens the store at `url` and runs its backend's migrations.
    pub async fn connect(url: &DatabaseUrl) -> Result<Self, StoreError> {
        install_default_drivers();
        let options = AnyPoolOptions::new()
            .max_connections(match url.backend() {
                Backend::Sqlite => 8,
                Backend::Postgres => 16,
            })
            .acquire_timeout(Duration::from_secs(30));
        let options = match url.backend() {
            Backend::Sqlite => options.after_connect(|conn, _| {
                Box::pin(async move {
                    conn.execute(SQLITE_PRAGMAS).await?;
                    Ok(())
                })
            }),
            Backend::Postgres => options.after_connect(|conn, _| {
                Box::pin(async move {
                    conn.execute(POSTGRES_IDLE_TRANSACTION).await?;
                    conn.execute(postgres_session_name()).await?;
                    Ok(())
                })
            }),
        };
        let pool = options.connect(&url.sqlx_url()).await?;
        match url.backend() {
            Backend::Sqlite => sqlx::migrate!("../../migrations/sqlite").run(&pool).await?,
            Backend::Postgres => {
                sqlx::migrate!("../../migrations/postgres")
                    .run(&pool)
                    .await?
            }
        }
        Ok(Self {
            pool,
            url: url.clone(),
        })
    }

    /// Which engine holds the store.
    pub fn backend(&self) -> Backend {
        self.url.backend()
    }

    /// Where the store is.
    pub fn url(&self) -> &DatabaseUrl {
        &self.url
    }

    /// Closes the pool's connections.
    pub async fn close(&self) {
        self.pool.close().await;
    }
}
