//! The researcher's sessions: the list (filtered), one session's record
//! (measures, questionnaire, batches with receive times, exclusion), its
//! log for the viewer, what a live viewer has not seen yet, and the agent's
//! mind at a step, recomputed by `shared`'s replay. Reads only: watching a
//! session changes nothing the participant sees or the store holds (it
//! does not even count as the session being seen).

use serde::Serialize;
use serde_json::value::RawValue;
use shared::api::SessionStage;
use shared::mind::{Mind, Moment};
use shared::{Condition, SessionConfig, Variant, World};
use utoipa::ToSchema;

use crate::clock::Timestamp;
use crate::domain::SessionId;
use crate::ingest::batch::parse_stored;
use crate::service::Services;
use crate::service::analysis::{AnalysisError, session_measures};
use crate::service::exports;
use crate::store::{BatchReceipt, LoggedEvent, SessionRow, StoreError};

/// Why a session's record could not be given.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("no session `{0}`")]
    NotFound(SessionId),
    /// The stored log does not read back or replay: changed behind the server's back.
    #[error("the stored log of session {session} cannot be used: {reason}")]
    Corrupt { session: SessionId, reason: String },
    #[error("step {step} is beyond the log: the session has taken {actions} actions")]
    StepBeyondLog { step: u32, actions: u32 },
    #[error("event {index} is beyond the log: the session has {events} events")]
    EventBeyondLog { index: usize, events: usize },
}

/// The sessions list's filters; each `None` lets every session through.
#[derive(Debug, Clone, Default)]
pub struct SessionFilter {
    pub condition: Option<Condition>,
    pub stage: Option<SessionStage>,
    pub excluded: Option<bool>,
    /// Consent on or after this day (UTC, `YYYY-MM-DD`).
    pub from: Option<time::Date>,
    /// Consent on or before this day (UTC).
    pub to: Option<time::Date>,
    /// Part of the session id, any case.
    pub id: Option<String>,
}

impl SessionFilter {
    fn admits(&self, row: &SessionRow) -> bool {
        let day = row.created_at.time().date();
        self.condition.is_none_or(|c| c == row.condition)
            && self.stage.is_none_or(|s| s == row.stage)
            && self.excluded.is_none_or(|e| e == row.excluded)
            && self.from.is_none_or(|from| day >= from)
            && self.to.is_none_or(|to| day <= to)
            && self
                .id
                .as_deref()
                .is_none_or(|part| row.id.to_string().contains(&part.to_ascii_lowercase()))
    }
}

/// One line of the sessions list.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SessionSummary {
    #[schema(value_type = String)]
    pub session_id: SessionId,
    #[schema(value_type = String)]
    pub condition: Condition,
    pub stage: SessionStage,
    /// Consent (server time, UTC).
    #[schema(value_type = String)]
    pub created_at: Timestamp,
    #[schema(value_type = String)]
    pub last_seen_at: Timestamp,
    pub events: i64,
    pub excluded: bool,
    pub rehearsal: bool,
    /// A researcher's preview, counted nowhere.
    pub preview: bool,
    /// Created while the study was a pilot.
    pub pilot: bool,
    /// The study period of the session.
    pub period: i64,
    /// Unfinished and seen within the "active now" window: being played now.
    pub playing: bool,
}

/// The sessions that passed the filter, newest first.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SessionList {
    /// Sessions that passed the filter (all of them, not only those shown).
    pub matched: usize,
    /// The first `limit` of them.
    pub sessions: Vec<SessionSummary>,
}

/// Sessions shown at most in one list.
pub const LIST_LIMIT: usize = 500;

/// The "active now" window's start: a session seen since is being played
/// (unless finished).
fn active_since(services: &Services) -> Timestamp {
    services.clock.minutes_ago(services.study.active_within_minutes)
}

fn summary(row: &SessionRow, active_since: Timestamp) -> SessionSummary {
    SessionSummary {
        session_id: row.id,
        condition: row.condition,
        stage: row.stage,
        created_at: row.created_at,
        last_seen_at: row.last_seen_at,
        events: row.event_count,
        excluded: row.excluded,
        rehearsal: row.rehearsal,
        preview: row.preview,
        pilot: row.pilot,
        period: row.period,
        playing: !row.stage.finished() && row.last_seen_at >= active_since,
    }
}

/// The sessions list, newest first.
pub async fn list(services: &Services, filter: &SessionFilter) -> Result<SessionList, StoreError> {
    let rows = services.store.sessions_newest_first().await?;
    let matched: Vec<&SessionRow> = rows.iter().filter(|row| filter.admits(row)).collect();
    let since = active_since(services);
    Ok(SessionList {
        matched: matched.len(),
        sessions: matched
            .into_iter()
            .take(LIST_LIMIT)
            .map(|row| summary(row, since))
            .collect(),
    })
}

/// The sessions being played now, newest first (the overview's list).
pub async fn playing_now(services: &Services) -> Result<Vec<SessionSummary>, StoreError> {
    let since = active_since(services);
    let rows = services.store.playing_since(since, LIST_LIMIT as i64).await?;
    Ok(rows.iter().map(|row| summary(row, since)).collect())
}

/// A questionnaire's answers beside their statements.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SurveyRecord {
    #[schema(value_type = String)]
    pub submitted_at: Timestamp,
    pub answers: Vec<SurveyAnswer>,
    pub comment: String,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SurveyAnswer {
    pub topic: String,
    pub text: String,
    /// 1 (strongly disagree) to 7 (strongly agree).
    pub answer: i64,
}

/// Everything the session's page shows beside the viewer.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SessionRecord {
    #[serde(flatten)]
    pub summary: SessionSummary,
    #[schema(value_type = String)]
    pub variant: Variant,
    #[schema(value_type = Option<String>)]
    pub started_at: Option<Timestamp>,
    #[schema(value_type = Option<String>)]
    pub ready_at: Option<Timestamp>,
    #[schema(value_type = Option<String>)]
    pub tested_at: Option<Timestamp>,
    #[schema(value_type = Option<String>)]
    pub surveyed_at: Option<Timestamp>,
    pub exclusion_reason: Option<String>,
    #[schema(value_type = Option<String>)]
    pub excluded_at: Option<Timestamp>,
    /// The measures of `measures.csv`, in its order; `null` where undefined
    /// (every one, when `log_error` is set).
    pub measures: Vec<MeasureValue>,
    /// `null`, or why the stored log cannot be used (it does not replay:
    /// changed behind the server's back), so that no measure is computed.
    pub log_error: Option<String>,
    pub survey: Option<SurveyRecord>,
    pub batches: Vec<BatchLine>,
}

/// One measure of a session, as its cell of `measures.csv`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MeasureValue {
    pub name: String,
    /// `null` where undefined.
    pub value: Option<MeasureCell>,
}

/// A measure's value: a number, or a word (`test_outcome`).
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum MeasureCell {
    Number(f64),
    Word(String),
}

impl MeasureCell {
    fn of(cell: String) -> Option<MeasureCell> {
        match cell.parse::<f64>() {
            _ if cell.is_empty() => None,
            Ok(n) => Some(MeasureCell::Number(n)),
            Err(_) => Some(MeasureCell::Word(cell)),
        }
    }
}

/// A stored batch: its place in the log and when the server received it.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct BatchLine {
    pub seq: i64,
    /// The log position of its first event.
    pub first_event: i64,
    /// How many events it holds.
    pub events: i64,
    #[schema(value_type = String)]
    pub received_at: Timestamp,
}

fn batch_lines(receipts: &[BatchReceipt]) -> Vec<BatchLine> {
    let mut first_event = 0;
    receipts
        .iter()
        .map(|r| {
            let line = BatchLine {
                seq: r.seq,
                first_event,
                events: r.event_count,
                received_at: r.received_at,
            };
            first_event += r.event_count;
            line
        })
        .collect()
}

async fn row(services: &Services, id: &SessionId) -> Result<SessionRow, SessionError> {
    services
        .store
        .session(id)
        .await?
        .ok_or(SessionError::NotFound(*id))
}

/// One session's record.
pub async fn record(services: &Services, id: &SessionId) -> Result<SessionRecord, SessionError> {
    let row = row(services, id).await?;
    let (measures, log_error) = match session_measures(&services.store, &row).await {
        Ok(m) => (Some(m), None),
        Err(AnalysisError::Store(e)) => return Err(e.into()),
        Err(e @ AnalysisError::StoredLog { .. }) => (None, Some(e.to_string())),
    };
    // The columns of measures.csv after its five identifying ones.
    let measures = exports::measures_columns()
        .into_iter()
        .skip(5)
        .zip(exports::measure_cells(measures.as_ref()))
        .map(|(column, cell)| MeasureValue {
            name: column.name,
            value: MeasureCell::of(cell),
        })
        .collect();
    let survey = services.store.survey_of(id).await?.map(|s| SurveyRecord {
        submitted_at: s.submitted_at,
        answers: services
            .study
            .survey
            .iter()
            .zip(&s.answers)
            .map(|(item, &answer)| SurveyAnswer {
                topic: item.topic.clone(),
                text: item.text.clone(),
                answer,
            })
            .collect(),
        comment: s.comment,
    });
    let batches = batch_lines(&services.store.batch_receipts(id).await?);
    Ok(SessionRecord {
        summary: summary(&row, active_since(services)),
        variant: row.variant,
        started_at: row.started_at,
        ready_at: row.ready_at,
        tested_at: row.tested_at,
        surveyed_at: row.surveyed_at,
        exclusion_reason: row.exclusion_reason,
        excluded_at: row.excluded_at,
        measures,
        log_error,
        survey,
        batches,
    })
}

/// What the viewer needs to replay a session: its game and its log.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct SessionLog {
    #[schema(value_type = String)]
    pub session_id: SessionId,
    #[schema(value_type = String)]
    pub condition: Condition,
    #[schema(value_type = String)]
    pub variant: Variant,
    pub stage: SessionStage,
    pub config: SessionConfig,
    /// The events as the client sent them, in order.
    #[schema(value_type = Vec<Object>)]
    pub events: Vec<Box<RawValue>>,
    pub batches: Vec<BatchLine>,
}

fn raw(body: String) -> Result<Box<RawValue>, serde_json::Error> {
    RawValue::from_string(body)
}

/// A session's whole log.
pub async fn log(services: &Services, id: &SessionId) -> Result<SessionLog, SessionError> {
    let row = row(services, id).await?;
    let events = services.store.events_from(id, 0).await?;
    let batches = batch_lines(&services.store.batch_receipts(id).await?);
    Ok(SessionLog {
        session_id: row.id,
        condition: row.condition,
        variant: row.variant,
        stage: row.stage,
        config: services.study.session_config(row.seed()),
        events: bodies(id, events)?,
        batches,
    })
}

fn bodies(id: &SessionId, events: Vec<LoggedEvent>) -> Result<Vec<Box<RawValue>>, SessionError> {
    events
        .into_iter()
        .map(|e| {
            raw(e.body).map_err(|e| SessionError::Corrupt {
                session: *id,
                reason: e.to_string(),
            })
        })
        .collect()
}

/// A batch the viewer has not seen, as the live stream sends it.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct BatchAppended {
    pub seq: i64,
    /// The log position of its first event.
    pub first_event: i64,
    #[schema(value_type = Vec<Object>)]
    pub events: Vec<Box<RawValue>>,
    #[schema(value_type = String)]
    pub received_at: Timestamp,
    /// The session's stage after it.
    pub stage: SessionStage,
}

/// The batches stored after the first `held` events, whole; `None`: the
/// session is gone (withdrawn).
pub async fn appended_since(
    services: &Services,
    id: &SessionId,
    held: i64,
) -> Result<Option<Vec<BatchAppended>>, SessionError> {
    let Some(row) = services.store.session(id).await? else {
        return Ok(None);
    };
    if row.event_count <= held {
        return Ok(Some(Vec::new()));
    }
    let events = services.store.events_from(id, held).await?;
    let mut batches: Vec<BatchAppended> = Vec::new();
    for event in events {
        let (seq, idx, received_at) = (event.seq, event.idx, event.received_at);
        let body = raw(event.body).map_err(|e| SessionError::Corrupt {
            session: *id,
            reason: e.to_string(),
        })?;
        match batches.last_mut() {
            Some(batch) if batch.seq == seq => batch.events.push(body),
            _ => batches.push(BatchAppended {
                seq,
                first_event: idx,
                events: vec![body],
                received_at,
                stage: row.stage,
            }),
        }
    }
    Ok(Some(batches))
}

/// Where in a log the mind is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MindAt {
    /// Right after the k-th action (0: the log's first event).
    Step(u32),
    /// Right after the event at this position.
    Event(usize),
    /// After the last event.
    End,
}

/// The agent's mind at a moment of a session, by `shared`'s replay of the
/// stored log with the session's own agent, which takes each choice as
/// logged (`shared::mind`), so that every stored log has its mind, verified
/// or not. A log that does not replay (changed behind the server's back)
/// has its moments before the event that does not; a moment from there on
/// is [`SessionError::Corrupt`].
pub async fn mind(services: &Services, id: &SessionId, at: MindAt) -> Result<Moment, SessionError> {
    let row = row(services, id).await?;
    let corrupt = |reason: String| SessionError::Corrupt { session: *id, reason };
    let bodies = services.store.event_bodies(id).await?;
    let events = parse_stored(&bodies).map_err(|e| corrupt(e.to_string()))?;
    let config = services.study.session_config(row.seed());
    let mut mind = Mind::new(World::get(row.variant), row.condition, &config);
    // On error the mind keeps the moments before the event.
    let failed = mind.extend(&events).err();
    let moments = mind.moments();
    let index = match at {
        MindAt::Step(step) => mind.index_of_step(step),
        MindAt::Event(index) => (index < moments.len()).then_some(index),
        MindAt::End if failed.is_some() => None,
        MindAt::End => moments.len().checked_sub(1),
    };
    let Some(index) = index else {
        return Err(match (failed, at) {
            (Some(e), _) => corrupt(format!(
                "it does not replay: {e}; the mind is known before that event only"
            )),
            (None, MindAt::Step(step)) => SessionError::StepBeyondLog {
                step,
                actions: moments.last().map_or(0, |m| m.step),
            },
            (None, MindAt::Event(index)) => SessionError::EventBeyondLog {
                index,
                events: moments.len(),
            },
            (None, MindAt::End) => SessionError::EventBeyondLog { index: 0, events: 0 },
        });
    };
    Ok(moments[index].clone())
}
