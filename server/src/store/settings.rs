//! The study's settings: values the processes of one study share (the period, the keys).

use super::*;

impl Store {
    /// The stored value of `key`, if any.
    pub async fn setting(&self, key: &str) -> Result<Option<String>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
            .bind(key)
            .fetch_optional(db.readers())
            .await?))
    }

    /// The stored value of `key`, storing `make()` first if there is none
    /// (the first of several processes that start together stores it).
    pub async fn setting_or_insert(
        &self,
        key: &str,
        make: impl FnOnce() -> String,
    ) -> Result<String, StoreError> {
        let value = make();
        on_db!(self, db => {
            {
                let _turn = db.write_turn().await;
                sqlx::query("INSERT INTO settings (key, value) VALUES ($1, $2) ON CONFLICT (key) DO NOTHING")
                    .bind(key)
                    .bind(&value)
                    .execute(db.writer())
                    .await?;
            }
            Ok(sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
                .bind(key)
                .fetch_one(db.readers())
                .await?)
        })
    }
}
