//! The researchers' audit log and the study's periods: each change a
//! researcher makes is written in the same transaction as its audit row
//! where the store makes the change (exclusions, deletions, a new period),
//! so that neither is stored without the other.

use futures_util::stream::BoxStream;

use super::{AuditEntry, AuditRow, Backend, CURRENT_PERIOD, Store, StoreError, rows};
use crate::domain::SessionId;

const AUDIT_COLUMNS: &str = "id, at, researcher, role, action, session_id, reason, detail";

/// The setting that holds the study period in force (`CURRENT_PERIOD` reads it).
const STUDY_PERIOD: &str = "study_period";

impl Store {
    /// Appends a change made elsewhere (a draw, an annotation) to the audit log.
    pub async fn record_audit(&self, entry: &AuditEntry) -> Result<(), StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            insert_audit!(tx, entry);
            tx.commit().await?;
            Ok(())
        })
    }

    /// Sets (`Some(reason)`) or clears a session's exclusion with its audit
    /// row, in one transaction; returns whether the session exists (if not,
    /// nothing is written).
    pub async fn set_exclusion_audited(
        &self,
        session_id: &SessionId,
        reason: Option<&str>,
        entry: &AuditEntry,
    ) -> Result<bool, StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let done = sqlx::query(
                "UPDATE sessions SET excluded = $1, exclusion_reason = $2, excluded_at = $3 WHERE id = $4",
            )
            .bind(reason.is_some())
            .bind(reason)
            .bind(reason.map(|_| entry.at))
            .bind(session_id)
            .execute(&mut *tx)
            .await?;
            if done.rows_affected() == 0 {
                return Ok(false);
            }
            insert_audit!(tx, entry);
            tx.commit().await?;
            Ok(true)
        })
    }

    /// Starts a new study period with its audit row: the sessions so far
    /// stay as they are, marked with their period. Returns the new period.
    pub async fn start_period(&self, entry: &AuditEntry) -> Result<i64, StoreError> {
        let select = format!("SELECT {CURRENT_PERIOD}");
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let current: i64 = sqlx::query_scalar(sqlx::AssertSqlSafe(select))
                .fetch_one(&mut *tx)
                .await?;
            let next = current + 1;
            sqlx::query(
                "INSERT INTO settings (key, value) VALUES ($1, $2) \
                 ON CONFLICT (key) DO UPDATE SET value = excluded.value",
            )
            .bind(STUDY_PERIOD)
            .bind(next.to_string())
            .execute(&mut *tx)
            .await?;
            let entry = AuditEntry {
                detail: format!("period {next} begins; sessions of period {current} and before are archived"),
                ..entry.clone()
            };
            insert_audit!(tx, &entry);
            tx.commit().await?;
            Ok(next)
        })
    }

    /// The study period in force (1 until a new one is started).
    pub async fn current_period(&self) -> Result<i64, StoreError> {
        let select = format!("SELECT {CURRENT_PERIOD}");
        on_db!(self, db => Ok(sqlx::query_scalar(sqlx::AssertSqlSafe(select))
            .fetch_one(db.readers())
            .await?))
    }

    /// The latest audit rows, newest first.
    pub async fn recent_audit(&self, limit: i64) -> Result<Vec<AuditRow>, StoreError> {
        let sql = format!("SELECT {AUDIT_COLUMNS} FROM audit_log ORDER BY id DESC LIMIT $1");
        on_db!(self, db => Ok(sqlx::query_as(sqlx::AssertSqlSafe(sql))
            .bind(limit)
            .fetch_all(db.readers())
            .await?))
    }

    /// Every audit row, oldest first (`audit.csv`).
    pub fn stream_audit(&self) -> BoxStream<'_, Result<AuditRow, StoreError>> {
        let sql = format!("SELECT {AUDIT_COLUMNS} FROM audit_log ORDER BY id");
        on_db!(self, db => rows(sqlx::query_as(sqlx::AssertSqlSafe(sql)).fetch(db.readers())))
    }

    /// The sessions whose id, or whose platform participant id (a Prolific
    /// PID, an MTurk worker id), is `text` exactly, or whose id starts with
    /// it (at least 4 characters): the admin's search.
    pub async fn find_sessions(&self, text: &str, limit: i64) -> Result<Vec<SessionId>, StoreError> {
        let prefix = if text.chars().count() >= 4 {
            format!("{}%", text.replace(['%', '_', '\\'], ""))
        } else {
            text.to_owned()
        };
        on_db!(self, db => Ok(sqlx::query_scalar(
            "SELECT id FROM sessions WHERE id = $1 OR id LIKE $2 \
             OR id IN (SELECT session_id FROM recruits WHERE participant = $1) ORDER BY created_at, id LIMIT $3",
        )
        .bind(text)
        .bind(prefix)
        .bind(limit)
        .fetch_all(db.readers())
        .await?))
    }
}
