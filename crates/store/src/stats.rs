//! Counts for health checks and metrics.

use sqlx::Row;

use crate::{JobState, Store, StoreError};

impl Store {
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
            "SELECT kind, COUNT(*) AS n, CAST(SUM(finished_at_ms - started_at_ms) AS DOUBLE PRECISION) / 1000.0 AS s \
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
}

impl Store {
    /// Whether the database answers: one `SELECT 1`.
    pub async fn ping(&self) -> Result<(), StoreError> {
        sqlx::query("SELECT 1").fetch_one(&self.pool).await?;
        Ok(())
    }
}
