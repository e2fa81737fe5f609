//! The readiness probe's write (`/readyz`): one row of `settings`,
//! upserted and committed in the turn of every other write, so that it
//! succeeds exactly when a participant's write would.

use super::{Backend, Store, StoreError};
use crate::clock::Timestamp;

/// The setting the probe writes: when a write last succeeded. It describes
/// the database file, not the study (`copy::SETTINGS_OF_THE_FILE`).
pub(super) const READY_PROBE: &str = "ready_probe_at";

impl Store {
    /// Writes `now` into the probe's row and commits: `Ok` when the
    /// database takes a write now.
    pub async fn probe_write(&self, now: Timestamp) -> Result<(), StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            sqlx::query(
                "INSERT INTO settings (key, value) VALUES ($1, $2) \
                 ON CONFLICT (key) DO UPDATE SET value = excluded.value",
            )
            .bind(READY_PROBE)
            .bind(now)
            .execute(db.writer())
            .await?;
            Ok(())
        })
    }
}
