//! The exports' rows, streamed so that memory stays flat.

use super::*;

impl Store {
    pub fn stream_sessions(&self) -> BoxStream<'_, Result<SessionExport, StoreError>> {
        let columns = SESSION_COLUMNS
            .split(", ")
            .map(|c| format!("s.{}", c.trim()))
            .collect::<Vec<_>>()
            .join(", ");
        let sql = format!(
            "SELECT {columns}, (SELECT COUNT(*) FROM batches b WHERE b.session_id = s.id) AS batches, \
             a.policy, a.counts, a.candidates, a.draw \
             FROM sessions s LEFT JOIN assignments a ON a.session_id = s.id ORDER BY s.id"
        );
        on_db!(self, db => rows(sqlx::query_as(AssertSqlSafe(sql)).fetch(db.readers())))
    }

    /// Every event, by session and position.
    pub fn stream_events(&self) -> BoxStream<'_, Result<EventExport, StoreError>> {
        on_db!(self, db => db.stream_events())
    }

    pub fn stream_surveys(&self) -> BoxStream<'_, Result<SurveyExport, StoreError>> {
        self.stream_surveys_where(None)
    }

    /// The questionnaires, all or one session's.
    pub(super) fn stream_surveys_where<'a>(
        &'a self,
        session: Option<&'a SessionId>,
    ) -> BoxStream<'a, Result<SurveyExport, StoreError>> {
        use sqlx::Row;
        let sql = format!(
            "SELECT v.session_id, s.condition, v.submitted_at, {}, v.comment, s.preview, s.pilot, s.period \
             FROM surveys v \
             JOIN sessions s ON s.id = v.session_id {} ORDER BY v.session_id",
            (1..=crate::config::SURVEY_ITEMS)
                .map(|i| format!("v.q{i}"))
                .collect::<Vec<_>>()
                .join(", "),
            if session.is_some() {
                "WHERE v.session_id = $1"
            } else {
                ""
            },
        );
        on_db!(self, db => {
            let query = sqlx::query(AssertSqlSafe(sql));
            let query = match session {
                Some(id) => query.bind(id),
                None => query,
            };
            query
            .fetch(db.readers())
            .map(|r| {
                let row = r?;
                Ok(SurveyExport {
                    session_id: row.try_get("session_id")?,
                    condition: row.try_get("condition")?,
                    submitted_at: row.try_get("submitted_at")?,
                    answers: (1..=crate::config::SURVEY_ITEMS)
                        .map(|i| row.try_get::<i64, _>(format!("q{i}").as_str()))
                        .collect::<Result<_, _>>()?,
                    comment: row.try_get("comment")?,
                    flags: SessionFlags {
                        preview: row.try_get("preview")?,
                        pilot: row.try_get("pilot")?,
                        period: row.try_get("period")?,
                    },
                })
            })
            .boxed()
        })
    }

    /// Every session (for `measures.csv`), in id order.
    pub fn stream_session_rows(&self) -> BoxStream<'_, Result<SessionRow, StoreError>> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions ORDER BY id");
        on_db!(self, db => rows(sqlx::query_as(AssertSqlSafe(sql)).fetch(db.readers())))
    }
}
