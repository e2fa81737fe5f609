//! The overview's counts: completed sessions, stages, recent assignments and comments.

use super::*;

impl Store {
    /// Completed participants: sessions that answered the questionnaire.
    pub async fn completed(&self) -> Result<i64, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar(AssertSqlSafe(count_completed()))
            .fetch_one(db.readers())
            .await?))
    }

    /// Sessions by condition and stage, with how many were seen recently.
    pub async fn stage_counts(
        &self,
        active_since: Timestamp,
        abandoned_before: Timestamp,
    ) -> Result<Vec<StageCount>, StoreError> {
        let sql = format!(
            "SELECT condition, stage, COUNT(*) AS sessions, \
             SUM(CASE WHEN last_seen_at >= $1 THEN 1 ELSE 0 END) AS active, \
             SUM(CASE WHEN {} THEN 1 ELSE 0 END) AS not_abandoned \
             FROM sessions WHERE {} GROUP BY condition, stage ORDER BY condition, stage",
            not_abandoned(2),
            counted()
        );
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(active_since)
            .bind(abandoned_before)
            .fetch_all(db.readers())
            .await?))
    }

    pub async fn recent_assignments(&self, limit: i64) -> Result<Vec<AssignmentRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT session_id, assigned_at, policy, counts, candidates, draw, condition, decided_by \
             FROM assignments ORDER BY assigned_at DESC, session_id LIMIT $1",
        )
        .bind(limit)
        .fetch_all(db.readers())
        .await?))
    }

    /// The latest non-empty questionnaire comments, newest first.
    pub async fn recent_comments(&self, limit: i64) -> Result<Vec<CommentRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT v.session_id, s.condition, v.submitted_at, v.comment FROM surveys v \
             JOIN sessions s ON s.id = v.session_id WHERE TRIM(v.comment) <> '' \
             ORDER BY v.submitted_at DESC, v.session_id LIMIT $1",
        )
        .bind(limit)
        .fetch_all(db.readers())
        .await?))
    }
}
