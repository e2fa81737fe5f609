//! What a batch appends to a session's log, as the batch writer hands it to
//! either database.

use crate::clock::Timestamp;
use crate::domain::SessionStage;

/// A session's stored log, in order (the same SQL on both databases).
pub(super) const EVENT_BODIES: &str = "SELECT body FROM events WHERE session_id = $1 ORDER BY idx";

/// One event to append, with what replay derived for it.
#[derive(Debug, Clone)]
pub struct NewEvent {
    pub kind: &'static str,
    pub step: i64,
    pub t_ms: i64,
    /// The event as JSON, in `shared`'s canonical form.
    pub body: String,
    /// `State::describe` of the replayed state.
    pub state: String,
    pub trial: i64,
    /// For actions: `continue`, `goal` or `disaster`.
    pub transition: Option<&'static str>,
    /// For guidance: whether the agent saw it.
    pub seen: Option<bool>,
    /// The log's stage after the event.
    pub stage: shared::LogStage,
}

/// A batch that follows from the stored log.
#[derive(Debug, Clone)]
pub struct CheckedBatch {
    pub events: Vec<NewEvent>,
    /// The session's stage after the batch.
    pub stage: SessionStage,
}

/// Where a session's log stands, as the batch writer reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogHead {
    pub next_seq: i64,
    pub event_count: i64,
    pub stage: SessionStage,
}

/// When a session's log reached each stage, as a batch that took it to
/// `stage` at `now` records it (`None`: not yet).
pub(super) fn reached(stage: SessionStage, now: Timestamp) -> [Option<Timestamp>; 3] {
    [
        SessionStage::Training,
        SessionStage::Testing,
        SessionStage::Tested,
    ]
    .map(|s| (stage >= s).then_some(now))
}
