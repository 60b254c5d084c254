//! `fracfit migrate-store`: the whole history from one store into a new one (SQLite to
//! PostgreSQL, typically), ids kept, in one transaction on the destination.

use sqlx::Row;
use sqlx::any::AnyRow;

use crate::{Backend, Store, StoreError};

/// A column's storage class: what it is read and bound as.
#[derive(Debug, Clone, Copy)]
enum Class {
    Int,
    Real,
    Text,
    Blob,
}

use Class::{Blob, Int, Real, Text};

/// The tables in foreign-key order, with their columns.
const TABLES: [(&str, &[(&str, Class)]); 6] = [
    (
        "experiments",
        &[
            ("id", Int),
            ("name", Text),
            ("created_at_ms", Int),
            ("content_hash", Text),
            ("content_type", Text),
            ("original", Blob),
            ("curve_json", Text),
            ("summary_json", Text),
        ],
    ),
    (
        "scenes",
        &[
            ("id", Int),
            ("created_at_ms", Int),
            ("content_hash", Text),
            ("scene_json", Text),
        ],
    ),
    (
        "jobs",
        &[
            ("id", Int),
            ("kind", Text),
            ("state", Text),
            ("attempts", Int),
            ("claims", Int),
            ("max_attempts", Int),
            ("created_at_ms", Int),
            ("started_at_ms", Int),
            ("finished_at_ms", Int),
            ("heartbeat_at_ms", Int),
            ("experiment_id", Int),
            ("scene_id", Int),
            ("spec_json", Text),
            ("progress_json", Text),
            ("result_json", Text),
            ("error", Text),
            ("cancel_requested", Int),
            ("idempotency_key", Text),
            ("lease_expires_at_ms", Int),
            ("worker", Text),
        ],
    ),
    (
        "job_events",
        &[
            ("id", Int),
            ("job_id", Int),
            ("at_ms", Int),
            ("iteration", Int),
            ("evaluations", Int),
            ("best_cost", Real),
            ("payload_json", Text),
        ],
    ),
    (
        "api_tokens",
        &[
            ("id", Int),
            ("name", Text),
            ("token_hash", Text),
            ("created_at_ms", Int),
        ],
    ),
    (
        "job_attempts",
        &[
            ("job_id", Int),
            ("attempt", Int),
            ("worker", Text),
            ("started_at_ms", Int),
            ("ended_at_ms", Int),
            ("outcome", Text),
        ],
    ),
];

/// Rows copied per table, in [`TABLES`] order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Copied {
    /// (table, rows).
    pub tables: Vec<(&'static str, u64)>,
}

type Query<'q> = sqlx::query::Query<'q, sqlx::Any, sqlx::any::AnyArguments>;

/// Binds column `name` of `row` to `q` as its class.
fn bind_column<'q>(
    q: Query<'q>,
    row: &AnyRow,
    name: &str,
    class: Class,
) -> Result<Query<'q>, StoreError> {
    Ok(match class {
        Int => q.bind(row.try_get::<Option<i64>, _>(name)?),
        Real => q.bind(row.try_get::<Option<f64>, _>(name)?),
        Text => q.bind(row.try_get::<Option<String>, _>(name)?),
        Blob => q.bind(row.try_get::<Option<Vec<u8>>, _>(name)?),
    })
}

impl Store {
    /// Rows in every table.
    pub async fn rows(&self) -> Result<i64, StoreError> {
        let mut total = 0;
        for (table, _) in TABLES {
            let row = sqlx::query(sqlx::AssertSqlSafe(format!(
                "SELECT COUNT(*) AS n FROM {table}"
            )))
            .fetch_one(&self.pool)
            .await?;
            total += row.try_get::<i64, _>("n")?;
        }
        Ok(total)
    }

    /// Copies every row of this store into `dest`, which must be empty; ids are kept and
    /// PostgreSQL's identity sequences moved past them. Nothing is written unless all is.
    pub async fn copy_into(&self, dest: &Store) -> Result<Copied, StoreError> {
        let already = dest.rows().await?;
        if already > 0 {
            return Err(StoreError::NotEmpty(already));
        }
        let mut tx = dest.pool.begin().await?;
        let mut copied = Copied { tables: Vec::new() };
        for (table, columns) in TABLES {
            let names: Vec<&str> = columns.iter().map(|c| c.0).collect();
            let list = names.join(", ");
            let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
                "SELECT {list} FROM {table} ORDER BY {}",
                names[0]
            )))
            .fetch_all(&self.pool)
            .await?;
            let params: Vec<String> = (1..=names.len()).map(|k| format!("${k}")).collect();
            let insert = format!(
                "INSERT INTO {table} ({list}) VALUES ({})",
                params.join(", ")
            );
            for row in &rows {
                let mut q = sqlx::query(sqlx::AssertSqlSafe(insert.clone()));
                for (name, class) in columns.iter() {
                    q = bind_column(q, row, name, *class)?;
                }
                q.execute(&mut *tx).await?;
            }
            if dest.backend() == Backend::Postgres && names[0] == "id" {
                sqlx::query(sqlx::AssertSqlSafe(format!(
                    "SELECT setval(pg_get_serial_sequence('{table}', 'id'), \
                     COALESCE((SELECT MAX(id) FROM {table}), 0) + 1, false)"
                )))
                .execute(&mut *tx)
                .await?;
            }
            copied.tables.push((table, rows.len() as u64));
        }
        tx.commit().await?;
        Ok(copied)
    }
}
