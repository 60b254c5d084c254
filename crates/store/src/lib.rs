//! fracfit's store on SQLite (WAL, foreign keys on, busy timeout): experiments, scenes, the
//! durable job queue and its progress events, API tokens. Migrations in `migrations/` are
//! embedded and run at open. Queries are checked at run time, so nothing needs a live database
//! to build.

mod clock;
mod decode;
mod events;
mod experiments;
mod queue;
mod stats;
mod tokens;
mod types;

use std::time::Duration;

use sha2::{Digest, Sha256};
use sqlx::SqlitePool;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};

pub use clock::{now_ms, rfc3339};
pub use types::{
    Experiment, Job, JobEvent, JobKind, JobOutcome, JobQuery, JobState, NewExperiment, NewJob,
    ProgressEvent, Recovered,
};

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
}

/// The content hash of stored bytes: sha256, lower-case hex.
pub fn content_hash(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

/// The store.
#[derive(Debug, Clone)]
pub struct Store {
    pool: SqlitePool,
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
}
