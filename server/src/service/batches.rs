//! A session's event batches: the caps a batch must fit, the one batch
//! parser (`shared::api`), then the batch writer, which replays the batch
//! with the session's own agent on top of the stored log and commits it.
//! Also the session's view, to resume.

use shared::World;
use shared::api::{BatchError, RawBatch, SessionView};

use crate::clock::Timestamp;
use crate::ingest::batch::Batch;
use crate::ingest::{Append, AppendError, Appended};
use crate::service::Services;
use crate::service::caps::{self, CapExceeded};
use crate::service::live::Change;
use crate::store::{SessionKey, SessionRow, StoreError};

/// Why a batch was refused; nothing of it was stored.
#[derive(Debug, thiserror::Error)]
pub enum BatchRefused {
    #[error(transparent)]
    Cap(#[from] CapExceeded),
    #[error(transparent)]
    Body(#[from] BatchError),
    #[error(transparent)]
    Append(#[from] AppendError),
}

/// The body's size, before anything is parsed.
pub fn check_size(services: &Services, bytes: usize) -> Result<(), BatchRefused> {
    Ok(caps::check_bytes(&services.study.limits, bytes)?)
}

/// Reads the body's shape; its events are parsed once the session is known.
pub fn read(body: &[u8]) -> Result<RawBatch<'_>, BatchRefused> {
    Ok(RawBatch::read(body)?)
}

/// Appends a batch of the authorised session `session`: idempotent per
/// (session, seq), stored whole or not at all.
pub async fn append(
    services: &Services,
    session: &SessionKey,
    batch: RawBatch<'_>,
) -> Result<Appended, BatchRefused> {
    let limits = &services.study.limits;
    if let Some(rate) = &services.batch_rate {
        rate.check(session.id)?;
    }
    caps::check_events(limits, batch.events.len())?;
    let batch = batch.parse_events()?;
    let now = services.clock.now();
    if !services.study.rehearsal {
        caps::check_clock(&batch.events, now - session.created_at, limits.clock_slack_ms)?;
    }
    let append = Append {
        world: World::get(session.variant),
        condition: session.condition,
        config: services.study.session_config(session.seed),
        verify_choices: services.study.verify_choices,
        session_id: session.id,
        seq: batch.seq as i64,
        batch: Batch::new(batch.events),
        events_per_session: limits.events_per_session,
        now: Timestamp::new(now),
    };
    let appended = services.batches.append(append).await?;
    if !appended.duplicate {
        services.live.publish(Change::Batch(session.id));
    }
    Ok(appended)
}

/// Why a session's view could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("a stored event does not read back: {0}")]
    Corrupt(#[from] serde_json::Error),
}

/// The session and its stored log, each event as the client sent it plus
/// the server's receive time and the replayed state (extra fields a
/// client's parser ignores); seeing it counts as the session being seen.
pub async fn view(services: &Services, session: SessionRow) -> Result<SessionView, ViewError> {
    let events = services
        .store
        .stored_events(&session.id)
        .await?
        .into_iter()
        .map(|stored| {
            let mut event: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&stored.body)?;
            event.insert("received_at".into(), stored.received_at.to_string().into());
            event.insert("state".into(), stored.state.into());
            Ok(serde_json::Value::Object(event))
        })
        .collect::<Result<Vec<serde_json::Value>, serde_json::Error>>()?;
    services
        .store
        .touch(&session.id, services.clock.timestamp())
        .await?;
    Ok(SessionView {
        condition: session.condition.name().to_owned(),
        variant: session.variant.name().to_owned(),
        stage: session.stage,
        next_seq: session.next_seq as u64,
        config: services.study.session_config(session.seed()),
        session_id: session.id.to_string(),
        events,
    })
}
