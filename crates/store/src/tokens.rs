//! API tokens, stored only as their sha256.

use sqlx::Row;

use crate::{Store, StoreError, content_hash, now_ms};

impl Store {
    /// Every stored token hash (for the test that no token is kept in clear).
    pub async fn token_hashes(&self) -> Result<Vec<String>, StoreError> {
        let rows = sqlx::query("SELECT token_hash FROM api_tokens")
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(|r| Ok(r.try_get("token_hash")?)).collect()
    }

    /// Stores an API token's hash under a name.
    pub async fn add_token(&self, name: &str, token: &str) -> Result<(), StoreError> {
        sqlx::query("INSERT INTO api_tokens (name, token_hash, created_at_ms) VALUES ($1, $2, $3)")
            .bind(name)
            .bind(content_hash(token.as_bytes()))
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
        Ok(
            sqlx::query("SELECT 1 FROM api_tokens WHERE token_hash = $1")
                .bind(content_hash(token.as_bytes()))
                .fetch_optional(&self.pool)
                .await?
                .is_some(),
        )
    }
}
