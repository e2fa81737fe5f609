//! What the researcher's session pages and the live viewer read: a
//! session's batches with their receive times, its log from a position on,
//! its questionnaire. Reads only: watching a session changes nothing.

use futures_util::TryStreamExt;
use sqlx::AssertSqlSafe;

use super::{
    Backend, BatchReceipt, LoggedEvent, SESSION_COLUMNS, SessionRow, Store, StoreError, SurveyExport,
};
use crate::clock::Timestamp;
use crate::domain::SessionId;

impl Store {
    /// A session's batches in order of `seq`, with their receive times.
    pub async fn batch_receipts(&self, session_id: &SessionId) -> Result<Vec<BatchReceipt>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT seq, event_count, received_at FROM batches WHERE session_id = $1 ORDER BY seq",
        )
        .bind(session_id)
        .fetch_all(db.readers())
        .await?))
    }

    /// A session's stored events from position `from` on, in order.
    pub async fn events_from(
        &self,
        session_id: &SessionId,
        from: i64,
    ) -> Result<Vec<LoggedEvent>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT idx, seq, body, received_at FROM events WHERE session_id = $1 AND idx >= $2 ORDER BY idx",
        )
        .bind(session_id)
        .bind(from)
        .fetch_all(db.readers())
        .await?))
    }

    /// Every session, newest first (the admin's sessions list filters them).
    pub async fn sessions_newest_first(&self) -> Result<Vec<SessionRow>, StoreError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions ORDER BY created_at DESC, id");
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql)).fetch_all(db.readers()).await?))
    }

    /// Unfinished sessions seen since `since`, newest first: being played now.
    pub async fn playing_since(&self, since: Timestamp, limit: i64) -> Result<Vec<SessionRow>, StoreError> {
        let sql = format!(
            "SELECT {SESSION_COLUMNS} FROM sessions WHERE stage IN ('consented', 'training', 'testing') \
             AND last_seen_at >= $1 ORDER BY created_at DESC, id LIMIT $2"
        );
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(since)
            .bind(limit)
            .fetch_all(db.readers())
            .await?))
    }

    /// A session's questionnaire, once answered.
    pub async fn survey_of(&self, session_id: &SessionId) -> Result<Option<SurveyExport>, StoreError> {
        let mine: Vec<SurveyExport> = self.stream_surveys_where(Some(session_id)).try_collect().await?;
        Ok(mine.into_iter().next())
    }
}
