//! The questionnaires: one transaction stores a whole questionnaire (its
//! row, every answer, the source's `surveys` row for the default one, the
//! session's stage), and the exports read the answers back in order.

use futures_util::stream::BoxStream;
use sqlx::AssertSqlSafe;

use super::{Backend, Store, StoreError, SurveyExport, parameters, rows, survey_columns};
use crate::clock::Timestamp;
use crate::domain::{SessionId, SessionStage, SurveyAnswers};

/// One value answered, as stored: a multiple choice has one per option
/// chosen (`choice` 0, 1, ...), every other item one (`choice` 0).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewAnswer {
    pub item: String,
    pub choice: i64,
    /// The item's place in the questionnaire (0-based).
    pub position: i64,
    /// The item's page (1-based).
    pub page: i64,
    pub kind: &'static str,
    pub answer: String,
}

/// A whole questionnaire, checked, to store.
#[derive(Debug, Clone, PartialEq)]
pub struct NewQuestionnaire {
    pub answers: Vec<NewAnswer>,
    pub attention_failed: u32,
    /// The default questionnaire's 18 answers and comment, also kept in
    /// `surveys` as before; `None` for a study's own questionnaire.
    pub source: Option<(SurveyAnswers, String)>,
}

/// A stored answer, with its session, for `survey_answers.csv` and the
/// wide `surveys.csv` of a study's own questionnaire.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct AnswerRow {
    pub session_id: String,
    pub condition: String,
    pub submitted_at: String,
    pub attention_failed: i64,
    pub item: String,
    pub choice: i64,
    pub position: i64,
    pub page: i64,
    pub kind: String,
    pub answer: String,
}

/// A session's questionnaire at a glance: when, and the checks it failed.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct QuestionnaireRow {
    pub session_id: String,
    pub attention_failed: i64,
}

impl Store {
    /// Stores the questionnaire of a session that `admit` (given its stage)
    /// lets answer, once, in one transaction: all of it or nothing.
    pub async fn submit_survey<E: From<StoreError>>(
        &self,
        session_id: &SessionId,
        questionnaire: &NewQuestionnaire,
        now: Timestamp,
        admit: impl FnOnce(Option<SessionStage>) -> Result<(), E>,
    ) -> Result<(), E> {
        let items = crate::config::SURVEY_ITEMS;
        let source_sql = format!(
            "INSERT INTO surveys (session_id, submitted_at, {}, comment) VALUES ($1, $2, {}, ${})",
            survey_columns(),
            parameters(3, items),
            items + 3
        );
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let stage: Option<SessionStage> = sqlx::query_scalar("SELECT stage FROM sessions WHERE id = $1")
                .bind(session_id)
                .fetch_optional(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            admit(stage)?;
            if let Some((answers, comment)) = &questionnaire.source {
                let mut query = sqlx::query(AssertSqlSafe(source_sql)).bind(session_id).bind(now);
                for v in answers.values() {
                    query = query.bind(i64::from(*v));
                }
                query.bind(comment).execute(&mut *tx).await.map_err(StoreError::from)?;
            }
            sqlx::query("INSERT INTO questionnaires (session_id, submitted_at, attention_failed) VALUES ($1, $2, $3)")
                .bind(session_id)
                .bind(now)
                .bind(i64::from(questionnaire.attention_failed))
                .execute(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            for a in &questionnaire.answers {
                sqlx::query(
                    "INSERT INTO survey_answers (session_id, item, choice, position, page, kind, answer) \
                     VALUES ($1, $2, $3, $4, $5, $6, $7)",
                )
                .bind(session_id)
                .bind(&a.item)
                .bind(a.choice)
                .bind(a.position)
                .bind(a.page)
                .bind(a.kind)
                .bind(&a.answer)
                .execute(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            }
            sqlx::query("UPDATE sessions SET stage = 'surveyed', surveyed_at = $1, last_seen_at = $1 WHERE id = $2")
                .bind(now)
                .bind(session_id)
                .execute(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// Every stored answer, by session, then in the questionnaire's order.
    pub fn stream_answers(&self) -> BoxStream<'_, Result<AnswerRow, StoreError>> {
        const SQL: &str = "SELECT a.session_id, s.condition, q.submitted_at, q.attention_failed, a.item, a.choice, \
             a.position, a.page, a.kind, a.answer FROM survey_answers a \
             JOIN questionnaires q ON q.session_id = a.session_id JOIN sessions s ON s.id = a.session_id \
             ORDER BY a.session_id, a.position, a.choice";
        on_db!(self, db => rows(sqlx::query_as(SQL).fetch(db.readers())))
    }

    /// Every answered questionnaire with the attention checks it failed,
    /// by session.
    pub async fn questionnaires(&self) -> Result<Vec<QuestionnaireRow>, StoreError> {
        const SQL: &str = "SELECT session_id, attention_failed FROM questionnaires ORDER BY session_id";
        on_db!(self, db => Ok(sqlx::query_as(SQL).fetch_all(db.readers()).await?))
    }

    /// Every answered questionnaire, even of a session without answers
    /// (every item optional and left empty), by session: the wide file's
    /// rows.
    pub fn stream_questionnaires(&self) -> BoxStream<'_, Result<AnswerRow, StoreError>> {
        // A questionnaire with no answer shows as one row with an empty item.
        const SQL: &str = "SELECT q.session_id, s.condition, q.submitted_at, q.attention_failed, \
             COALESCE(a.item, '') AS item, COALESCE(a.choice, 0) AS choice, COALESCE(a.position, -1) AS position, \
             COALESCE(a.page, 0) AS page, COALESCE(a.kind, '') AS kind, COALESCE(a.answer, '') AS answer \
             FROM questionnaires q JOIN sessions s ON s.id = q.session_id \
             LEFT JOIN survey_answers a ON a.session_id = q.session_id \
             ORDER BY q.session_id, position, choice";
        on_db!(self, db => rows(sqlx::query_as(SQL).fetch(db.readers())))
    }

    /// The questionnaires as the analysis reads a study's own: each one's
    /// answers to the Likert items `likert`, in that order. Every Likert
    /// item must be answered, so a questionnaire without one of them was
    /// answered to another questionnaire (the study file changed) and is
    /// left out.
    pub async fn own_surveys(&self, likert: &[String]) -> Result<Vec<SurveyExport>, StoreError> {
        use sqlx::Row;
        const HEADS: &str = "SELECT q.session_id, s.condition, q.submitted_at, s.preview, s.pilot, s.period \
             FROM questionnaires q \
             JOIN sessions s ON s.id = q.session_id ORDER BY q.session_id";
        const LIKERT: &str = "SELECT session_id, item, answer FROM survey_answers WHERE kind = 'likert'";
        let (heads, answers) = on_db!(self, db => {
            let heads = sqlx::query(HEADS).fetch_all(db.readers()).await?;
            let answers: Vec<(String, String, String)> = sqlx::query_as(LIKERT).fetch_all(db.readers()).await?;
            let heads = heads
                .iter()
                .map(|row| {
                    let flags = super::SessionFlags {
                        preview: row.try_get("preview")?,
                        pilot: row.try_get("pilot")?,
                        period: row.try_get("period")?,
                    };
                    Ok((row.try_get("session_id")?, row.try_get("condition")?, row.try_get("submitted_at")?, flags))
                })
                .collect::<Result<Vec<_>, sqlx::Error>>()?;
            (heads, answers)
        });
        let answers: std::collections::HashMap<(String, String), i64> = answers
            .into_iter()
            .filter_map(|(session, item, answer)| Some(((session, item), answer.parse().ok()?)))
            .collect();
        Ok(heads
            .into_iter()
            .filter_map(
                |(session_id, condition, submitted_at, flags): (SessionId, _, _, _)| {
                    let id = session_id.to_string();
                    let values = likert
                        .iter()
                        .map(|item| answers.get(&(id.clone(), item.clone())).copied())
                        .collect::<Option<Vec<i64>>>()?;
                    Some(SurveyExport {
                        session_id,
                        condition,
                        submitted_at,
                        answers: values,
                        comment: String::new(),
                        flags,
                    })
                },
            )
            .collect())
    }
}
