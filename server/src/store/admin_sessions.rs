//! The researchers' sign-ins (admin sessions) and their upkeep.

use super::*;

impl Store {
    /// Stores a sign-in (`id_hash` of `domain::AdminSessionId`), deleting
    /// the ones that have expired by `now` in the same transaction.
    pub async fn create_admin_session(
        &self,
        id_hash: &str,
        now: Timestamp,
        expires_at: Timestamp,
    ) -> Result<(), StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            sqlx::query("DELETE FROM admin_sessions WHERE expires_at <= $1")
                .bind(now)
                .execute(&mut *tx)
                .await?;
            sqlx::query("INSERT INTO admin_sessions (id_hash, created_at, expires_at) VALUES ($1, $2, $3)")
                .bind(id_hash)
                .bind(now)
                .bind(expires_at)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// Whether `id_hash` is a sign-in that has not expired by `now`.
    pub async fn admin_session_valid(&self, id_hash: &str, now: Timestamp) -> Result<bool, StoreError> {
        let found: Option<String> = on_db!(self, db => sqlx::query_scalar(
            "SELECT id_hash FROM admin_sessions WHERE id_hash = $1 AND expires_at > $2",
        )
        .bind(id_hash)
        .bind(now)
        .fetch_optional(db.readers())
        .await?);
        Ok(found.is_some())
    }

    /// Signs out: deletes the sign-in, if it is stored.
    pub async fn delete_admin_session(&self, id_hash: &str) -> Result<(), StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            sqlx::query("DELETE FROM admin_sessions WHERE id_hash = $1")
                .bind(id_hash)
                .execute(db.writer())
                .await?;
            Ok(())
        })
    }

    /// At start: deletes every sign-in if the admin token's tag is not the
    /// stored one (the token changed), else the expired ones; stores the
    /// tag. Returns how many were deleted, and whether the token changed.
    pub async fn settle_admin_sessions(
        &self,
        token_tag: &str,
        now: Timestamp,
    ) -> Result<(u64, bool), StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let stored: Option<String> = sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
                .bind(ADMIN_TOKEN_TAG)
                .fetch_optional(&mut *tx)
                .await?;
            let changed = stored.as_deref().is_some_and(|stored| stored != token_tag);
            let deleted = if changed {
                sqlx::query("DELETE FROM admin_sessions").execute(&mut *tx).await?
            } else {
                sqlx::query("DELETE FROM admin_sessions WHERE expires_at <= $1")
                    .bind(now)
                    .execute(&mut *tx)
                    .await?
            };
            sqlx::query(
                "INSERT INTO settings (key, value) VALUES ($1, $2) \
                 ON CONFLICT (key) DO UPDATE SET value = excluded.value",
            )
            .bind(ADMIN_TOKEN_TAG)
            .bind(token_tag)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            Ok((deleted.rows_affected(), changed))
        })
    }
}
