//! The rows the store reads and writes, as typed values: what a caller
//! gets, whichever database holds them.

use shared::{Condition, Variant};

use crate::assign::Assignment;
use crate::clock::Timestamp;
use crate::config::AssignmentPolicy;
use crate::domain::{SessionId, SessionStage};
use crate::locale::Language;
use crate::recruitment::Recruit;

/// What never changes about a session: which it is and what it plays.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionKey {
    pub id: SessionId,
    pub condition: Condition,
    pub variant: Variant,
    /// Seeds the session's agent, which the server re-runs to check its log.
    pub seed: u64,
    /// When the session was created, on the server's clock: its events'
    /// times cannot be later than the time passed since.
    pub created_at: time::OffsetDateTime,
}

/// Session keys kept in memory at most; beyond, the map starts over.
pub(super) const CACHED_KEYS: usize = 50_000;

/// A session as stored.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct SessionRow {
    pub id: SessionId,
    /// SHA-256 of the session's token (the token itself is never stored).
    pub token_hash: String,
    pub condition: Condition,
    pub variant: Variant,
    /// The agent's seed (below 2^53).
    pub seed: i64,
    pub stage: SessionStage,
    /// The `seq` the next batch must carry.
    pub next_seq: i64,
    pub event_count: i64,
    /// Consent, and the session's last request (server time).
    pub created_at: Timestamp,
    pub last_seen_at: Timestamp,
    /// Receipt of the batches with `start`, `ready`, `test_end`, and of the questionnaire.
    pub started_at: Option<Timestamp>,
    pub ready_at: Option<Timestamp>,
    pub tested_at: Option<Timestamp>,
    pub surveyed_at: Option<Timestamp>,
    /// The participant entered the raffle (the entry is kept apart, unlinkable).
    pub raffle_entered: bool,
    /// Excluded from analyses by the researcher, why and when.
    pub excluded: bool,
    pub exclusion_reason: Option<String>,
    pub excluded_at: Option<Timestamp>,
    /// Created while the study was a rehearsal.
    pub rehearsal: bool,
    /// A researcher's preview of a condition: counted nowhere.
    pub preview: bool,
    /// Created while the study was a pilot (`pilot = true`).
    pub pilot: bool,
    /// The study period the session belongs to (1, then one more at each
    /// "new study period").
    pub period: i64,
    /// The tag of the language the session consented in (`en`, `de`).
    pub language: String,
}

impl SessionRow {
    pub fn seed(&self) -> u64 {
        self.seed as u64
    }
}

pub(super) const SESSION_COLUMNS: &str = "id, token_hash, condition, variant, seed, stage, next_seq, event_count, \
     created_at, last_seen_at, started_at, ready_at, tested_at, surveyed_at, raffle_entered, excluded, \
     exclusion_reason, excluded_at, rehearsal, preview, pilot, period, language";

/// What a new session starts with (the condition comes from the assignment).
#[derive(Debug, Clone)]
pub struct NewSession {
    pub id: SessionId,
    pub token_hash: String,
    pub variant: Variant,
    pub seed: u64,
    pub now: Timestamp,
    pub rehearsal: bool,
    /// A researcher's preview (the condition is the one asked for).
    pub preview: bool,
    pub pilot: bool,
    /// The language of the consent.
    pub language: Language,
    /// The platform's participant, if the study recruits through one.
    pub recruit: Option<NewRecruit>,
}

/// A platform's participant as stored: the ids (deleted on withdrawal) and
/// the keyed hash that counts one play (kept).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NewRecruit {
    pub recruit: Recruit,
    pub participant_hash: String,
}

/// What a consent came to.
#[derive(Debug, Clone)]
pub enum Creation {
    Created(Assignment),
    /// `close_at_target` and the target is reached, or every condition is
    /// at its own target.
    StudyComplete,
    /// The platform's participant has played before.
    AlreadyTookPart,
}

impl Creation {
    /// The assignment of a created session.
    pub fn created(self) -> Option<Assignment> {
        match self {
            Creation::Created(assignment) => Some(assignment),
            Creation::StudyComplete | Creation::AlreadyTookPart => None,
        }
    }
}

/// A session's platform ids, as `participants.csv` exports them.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct ParticipantRow {
    pub session_id: String,
    pub platform: String,
    pub participant: String,
    pub study: Option<String>,
    pub attempt: Option<String>,
    pub condition: String,
    pub stage: String,
    pub created_at: String,
    pub surveyed_at: Option<String>,
    pub excluded: bool,
    /// The body of the session's `test_end` event, whose score replay
    /// checked; `None` before the test ended.
    pub test_end: Option<String>,
    /// The attention checks its questionnaire failed; `None` before it.
    pub attention_failed: Option<i64>,
    #[sqlx(flatten)]
    pub flags: SessionFlags,
}

/// What every export of a session's rows ends with: whether the session is
/// a researcher's preview or a pilot's, and its study period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, sqlx::FromRow)]
pub struct SessionFlags {
    pub preview: bool,
    pub pilot: bool,
    pub period: i64,
}

impl SessionRow {
    pub fn flags(&self) -> SessionFlags {
        SessionFlags {
            preview: self.preview,
            pilot: self.pilot,
            period: self.period,
        }
    }
}

/// A session's platform ids as stored.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct RecruitRow {
    pub platform: String,
    pub participant: String,
    pub study: Option<String>,
    pub attempt: Option<String>,
    pub submit_to: Option<String>,
}

impl RecruitRow {
    pub fn recruit(self) -> Option<Recruit> {
        Recruit::from_stored(
            &self.platform,
            self.participant,
            self.study,
            self.attempt,
            self.submit_to,
        )
    }
}

/// What a raffle entry is decided on, inside its transaction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RaffleCheck {
    /// The session's stage and whether it has entered; `None`: no session.
    pub session: Option<(SessionStage, bool)>,
    /// The address has entered already.
    pub email_taken: bool,
}

/// A stored batch's idempotency record.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct BatchRecord {
    pub seq: i64,
    pub content_hash: String,
    pub event_count: i64,
}

/// Sessions of one condition and stage, for the overview.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct StageCount {
    pub condition: Condition,
    pub stage: SessionStage,
    pub sessions: i64,
    /// Seen within the "active now" window.
    pub active: i64,
    /// Not abandoned: finished, or seen within the abandonment timeout.
    pub not_abandoned: i64,
}

/// One assignment's audit record, as stored and as the overview shows it.
#[derive(Debug, Clone, sqlx::FromRow, serde::Serialize, utoipa::ToSchema)]
#[schema(as = AssignmentView)]
pub struct AssignmentRow {
    #[schema(value_type = String)]
    pub session_id: SessionId,
    #[schema(value_type = String)]
    pub assigned_at: Timestamp,
    #[schema(value_type = String)]
    pub policy: AssignmentPolicy,
    pub counts: String,
    pub candidates: String,
    pub draw: i64,
    #[schema(value_type = String)]
    pub condition: Condition,
    /// The server process that decided it (`host:pid`): on PostgreSQL,
    /// several serve one study.
    pub decided_by: String,
}

/// A questionnaire's free comment, as the admin overview lists it.
#[derive(Debug, Clone, sqlx::FromRow, serde::Serialize)]
pub struct CommentRow {
    pub session_id: SessionId,
    pub condition: Condition,
    pub submitted_at: Timestamp,
    pub comment: String,
}

/// A row of `sessions.csv`.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct SessionExport {
    #[sqlx(flatten)]
    pub session: SessionRow,
    pub batches: i64,
    pub policy: Option<AssignmentPolicy>,
    pub counts: Option<String>,
    pub candidates: Option<String>,
    pub draw: Option<i64>,
}

/// An event as stored: the client's JSON and what the server added.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct StoredEvent {
    pub body: String,
    pub received_at: Timestamp,
    /// `State::describe` of the replayed state.
    pub state: String,
}

/// A row of `events.csv`.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct EventExport {
    pub session_id: SessionId,
    pub condition: Condition,
    pub idx: i64,
    pub seq: i64,
    pub body: String,
    pub received_at: Timestamp,
    pub state: String,
    pub trial: i64,
    pub transition: Option<String>,
    pub seen: Option<bool>,
    /// The log's stage after the event.
    pub stage: shared::LogStage,
    #[sqlx(flatten)]
    pub flags: SessionFlags,
}

/// A row of `surveys.csv`: the answers in item order.
#[derive(Debug, Clone)]
pub struct SurveyExport {
    pub session_id: SessionId,
    pub condition: Condition,
    pub submitted_at: Timestamp,
    pub answers: Vec<i64>,
    pub comment: String,
    pub flags: SessionFlags,
}

/// A raffle entry.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct RaffleEntryRow {
    pub id: String,
    pub email: String,
    pub tickets: i64,
    pub entered_on: String,
}

/// A draw to keep.
#[derive(Debug, Clone)]
pub struct DrawRecord {
    pub id: String,
    pub drawn_at: Timestamp,
    pub seed: u64,
    pub requested: i64,
    pub entries: i64,
    pub tickets: i64,
    pub winners: Vec<String>,
}

/// `events.csv`'s rows, by session and position.
pub(super) const EVENTS_EXPORT: &str = "SELECT e.session_id, s.condition, e.idx, e.seq, e.body, e.received_at, e.state, \
     e.trial, e.transition, e.seen, e.stage, s.preview, s.pilot, s.period \
     FROM events e JOIN sessions s ON s.id = e.session_id \
     ORDER BY e.session_id, e.idx";

/// A stored batch as the server received it.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct BatchReceipt {
    pub seq: i64,
    pub event_count: i64,
    pub received_at: Timestamp,
}

/// One stored event with the batch it came in.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct LoggedEvent {
    pub idx: i64,
    pub seq: i64,
    /// The event's JSON as the client sent it (canonical).
    pub body: String,
    pub received_at: Timestamp,
}

/// An audit row as it is written: who, what, when, which session, why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AuditEntry {
    pub at: Timestamp,
    pub researcher: String,
    pub role: &'static str,
    pub action: &'static str,
    pub session_id: Option<SessionId>,
    pub reason: String,
    pub detail: String,
}

/// An audit row as stored.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub struct AuditRow {
    pub id: i64,
    pub at: Timestamp,
    pub researcher: String,
    pub role: String,
    pub action: String,
    /// `None`: no session, or one deleted since.
    pub session_id: Option<String>,
    pub reason: String,
    pub detail: String,
}
