//! The researcher's annotations of sessions (coding): their rows and
//! queries. A write reads the session's log in its own transaction and lets
//! the caller decide on it (`decide`), so that a code is never placed on a
//! session withdrawn meanwhile, and a refused one stores nothing.

use futures_util::stream::BoxStream;
use shared::Condition;

use super::{Backend, Store, StoreError};
use crate::clock::Timestamp;
use crate::domain::SessionId;

/// An annotation as stored.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct AnnotationRow {
    pub id: i64,
    pub session_id: SessionId,
    /// 0: the log's first event; k: right after the session's k-th action.
    pub step: i64,
    /// Steps after `step` that the code covers.
    pub span: i64,
    /// The log's time at `step` (the server's, from the stored events).
    pub t_ms: i64,
    pub code: String,
    pub note: String,
    pub coder: String,
    pub created_at: Timestamp,
    pub updated_at: Timestamp,
}

/// A row of `annotations.csv`: the annotation and its session's flags.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct AnnotationExport {
    #[sqlx(flatten)]
    pub annotation: AnnotationRow,
    #[sqlx(flatten)]
    pub flags: super::SessionFlags,
}

/// What an annotation holds, as the caller decided it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AnnotationFields {
    pub step: i64,
    pub span: i64,
    pub t_ms: i64,
    pub code: String,
    pub note: String,
    pub coder: String,
}

/// A session's log as annotations are placed on it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogSteps {
    /// The first event's `t_ms`; `None`: the log is empty.
    pub first_t_ms: Option<i64>,
    /// Each `action` event's `t_ms`, in the log's order.
    pub action_t_ms: Vec<i64>,
}

/// Annotations of one code in one condition.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct AnnotationCount {
    pub condition: Condition,
    pub code: String,
    pub annotations: i64,
    /// Sessions with at least one annotation of the code.
    pub sessions: i64,
}

/// The setting that holds the largest annotation id given so far.
const LAST_ID: &str = "annotations_last_id";

const ANNOTATION_COLUMNS: &str =
    "id, session_id, step, span, t_ms, code, note, coder, created_at, updated_at";

/// The events that place a step: the first, and every action.
const LOG_STEPS: &str = "SELECT idx, type, t_ms FROM events WHERE session_id = $1 AND (idx = 0 OR type = 'action') \
     ORDER BY idx";

fn log_steps(rows: Vec<(i64, String, i64)>) -> LogSteps {
    LogSteps {
        first_t_ms: rows.iter().find(|(idx, _, _)| *idx == 0).map(|(_, _, t)| *t),
        action_t_ms: rows
            .into_iter()
            .filter(|(_, kind, _)| kind == "action")
            .map(|(_, _, t)| t)
            .collect(),
    }
}

impl Store {
    /// Stores an annotation of `session_id` as `decide` makes it from the
    /// session's log (`None`: no such session), in one transaction.
    pub async fn insert_annotation<E: From<StoreError>>(
        &self,
        session_id: &SessionId,
        now: Timestamp,
        decide: impl FnOnce(Option<LogSteps>) -> Result<AnnotationFields, E>,
    ) -> Result<AnnotationRow, E> {
        let select = format!("SELECT {ANNOTATION_COLUMNS} FROM annotations WHERE id = $1");
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let sessions: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM sessions WHERE id = $1")
                .bind(session_id)
                .fetch_one(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            let log = if sessions > 0 {
                let rows = sqlx::query_as(LOG_STEPS)
                    .bind(session_id)
                    .fetch_all(&mut *tx)
                    .await
                    .map_err(StoreError::from)?;
                Some(log_steps(rows))
            } else {
                None
            };
            let fields = decide(log)?;
            // In the write's turn: no other insert takes the same id. The
            // largest id given is kept, so that a deleted one is never given
            // again (a viewer may still hold it).
            let largest: i64 = sqlx::query_scalar("SELECT COALESCE(MAX(id), 0) FROM annotations")
                .fetch_one(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            let given: Option<String> = sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
                .bind(LAST_ID)
                .fetch_optional(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            let given = given.and_then(|v| v.parse::<i64>().ok()).unwrap_or(0);
            let id = largest.max(given) + 1;
            sqlx::query(
                "INSERT INTO settings (key, value) VALUES ($1, $2) \
                 ON CONFLICT (key) DO UPDATE SET value = excluded.value",
            )
            .bind(LAST_ID)
            .bind(id.to_string())
            .execute(&mut *tx)
            .await
            .map_err(StoreError::from)?;
            sqlx::query(
                "INSERT INTO annotations (id, session_id, step, span, t_ms, code, note, coder, created_at, \
                 updated_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $9)",
            )
            .bind(id)
            .bind(session_id)
            .bind(fields.step)
            .bind(fields.span)
            .bind(fields.t_ms)
            .bind(&fields.code)
            .bind(&fields.note)
            .bind(&fields.coder)
            .bind(now)
            .execute(&mut *tx)
            .await
            .map_err(StoreError::from)?;
            let row: AnnotationRow = sqlx::query_as(sqlx::AssertSqlSafe(select))
                .bind(id)
                .fetch_one(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            tx.commit().await?;
            Ok(row)
        })
    }

    /// Changes annotation `id` as `decide` makes it from the stored one and
    /// its session's log, in one transaction; `None`: no such annotation.
    pub async fn update_annotation<E: From<StoreError>>(
        &self,
        id: i64,
        now: Timestamp,
        decide: impl FnOnce(&AnnotationRow, LogSteps) -> Result<AnnotationFields, E>,
    ) -> Result<Option<AnnotationRow>, E> {
        let select = format!("SELECT {ANNOTATION_COLUMNS} FROM annotations WHERE id = $1");
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let stored: Option<AnnotationRow> = sqlx::query_as(sqlx::AssertSqlSafe(select.clone()))
                .bind(id)
                .fetch_optional(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            let Some(stored) = stored else {
                return Ok(None);
            };
            let rows = sqlx::query_as(LOG_STEPS)
                .bind(stored.session_id)
                .fetch_all(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            let fields = decide(&stored, log_steps(rows))?;
            sqlx::query(
                "UPDATE annotations SET step = $1, span = $2, t_ms = $3, code = $4, note = $5, coder = $6, \
                 updated_at = $7 WHERE id = $8",
            )
            .bind(fields.step)
            .bind(fields.span)
            .bind(fields.t_ms)
            .bind(&fields.code)
            .bind(&fields.note)
            .bind(&fields.coder)
            .bind(now)
            .bind(id)
            .execute(&mut *tx)
            .await
            .map_err(StoreError::from)?;
            let row: AnnotationRow = sqlx::query_as(sqlx::AssertSqlSafe(select))
                .bind(id)
                .fetch_one(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            tx.commit().await?;
            Ok(Some(row))
        })
    }

    /// Deletes annotation `id`; returns whether there was one.
    pub async fn delete_annotation(&self, id: i64) -> Result<bool, StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            let done = sqlx::query("DELETE FROM annotations WHERE id = $1")
                .bind(id)
                .execute(db.writer())
                .await?;
            Ok(done.rows_affected() > 0)
        })
    }

    /// A session's annotations by step, then id.
    pub async fn session_annotations(
        &self,
        session_id: &SessionId,
    ) -> Result<Vec<AnnotationRow>, StoreError> {
        let sql =
            format!("SELECT {ANNOTATION_COLUMNS} FROM annotations WHERE session_id = $1 ORDER BY step, id");
        on_db!(self, db => Ok(sqlx::query_as(sqlx::AssertSqlSafe(sql))
            .bind(session_id)
            .fetch_all(db.readers())
            .await?))
    }

    /// Every annotation, by session, step and id (`annotations.csv`).
    pub fn stream_annotations(&self) -> BoxStream<'_, Result<AnnotationExport, StoreError>> {
        let columns = ANNOTATION_COLUMNS
            .split(", ")
            .map(|c| format!("a.{c}"))
            .collect::<Vec<_>>()
            .join(", ");
        let sql = format!(
            "SELECT {columns}, s.preview, s.pilot, s.period FROM annotations a \
             JOIN sessions s ON s.id = a.session_id ORDER BY a.session_id, a.step, a.id"
        );
        on_db!(self, db => super::rows(sqlx::query_as(sqlx::AssertSqlSafe(sql)).fetch(db.readers())))
    }

    /// Annotations and annotated sessions per (condition, code), of the
    /// sessions not excluded from analyses.
    pub async fn annotation_counts(&self) -> Result<Vec<AnnotationCount>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT s.condition, a.code, COUNT(*) AS annotations, COUNT(DISTINCT a.session_id) AS sessions \
             FROM annotations a JOIN sessions s ON s.id = a.session_id WHERE s.excluded = FALSE \
             GROUP BY s.condition, a.code ORDER BY a.code, s.condition",
        )
        .fetch_all(db.readers())
        .await?))
    }
}
