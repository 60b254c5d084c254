//! Uploaded experiments and stored scenes, both deduplicated by content hash.

use sqlx::Row;

use crate::decode::experiment_of;
use crate::{Experiment, NewExperiment, Store, StoreError, content_hash, now_ms};

impl Store {
    /// Stores an experiment; the same bytes uploaded again return the stored one (`false`).
    /// One `INSERT … ON CONFLICT DO NOTHING`, so two identical uploads at once store one row
    /// and both get it (a check before the insert let the second fail on the unique hash).
    pub async fn insert_experiment(
        &self,
        e: NewExperiment<'_>,
    ) -> Result<(Experiment, bool), StoreError> {
        let hash = content_hash(e.original);
        let inserted = sqlx::query(
            "INSERT INTO experiments (name, created_at_ms, content_hash, content_type, original, \
             curve_json, summary_json) VALUES ($1, $2, $3, $4, $5, $6, $7) \
             ON CONFLICT (content_hash) DO NOTHING RETURNING id",
        )
        .bind(e.name)
        .bind(now_ms())
        .bind(&hash)
        .bind(e.content_type)
        .bind(e.original)
        .bind(e.curve.to_string())
        .bind(e.summary.to_string())
        .fetch_optional(&self.pool)
        .await?;
        let stored = self
            .experiment_where("content_hash = $1", &hash)
            .await?
            .ok_or_else(|| StoreError::NotFound(format!("experiment with hash {hash}")))?;
        Ok((stored, inserted.is_some()))
    }

    /// The experiment whose `column = ?` is `value`.
    async fn experiment_where(
        &self,
        condition: &'static str,
        value: impl for<'q> sqlx::Encode<'q, sqlx::Any> + sqlx::Type<sqlx::Any> + Send,
    ) -> Result<Option<Experiment>, StoreError> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT id, name, created_at_ms, content_hash, content_type, curve_json, summary_json \
             FROM experiments WHERE {condition}"
        )))
        .bind(value)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(experiment_of).transpose()
    }

    /// An experiment by id.
    pub async fn experiment(&self, id: i64) -> Result<Option<Experiment>, StoreError> {
        self.experiment_where("id = $1", id).await
    }

    /// The original upload of an experiment.
    pub async fn experiment_original(&self, id: i64) -> Result<Option<Vec<u8>>, StoreError> {
        let row = sqlx::query("SELECT original FROM experiments WHERE id = $1")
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
             summary_json FROM experiments WHERE ($1 IS NULL OR id < $1) ORDER BY id DESC LIMIT $2",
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
        let hash = content_hash(text.as_bytes());
        sqlx::query(
            "INSERT INTO scenes (created_at_ms, content_hash, scene_json) VALUES ($1, $2, $3) \
             ON CONFLICT (content_hash) DO NOTHING",
        )
        .bind(now_ms())
        .bind(&hash)
        .bind(&text)
        .execute(&self.pool)
        .await?;
        Ok(sqlx::query("SELECT id FROM scenes WHERE content_hash = $1")
            .bind(&hash)
            .fetch_one(&self.pool)
            .await?
            .try_get("id")?)
    }

    /// A stored scene.
    pub async fn scene(&self, id: i64) -> Result<Option<serde_json::Value>, StoreError> {
        let row = sqlx::query("SELECT scene_json FROM scenes WHERE id = $1")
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
}
