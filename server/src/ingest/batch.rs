//! The event log's rules, as the server applies them to a batch: parse
//! event by event, replay through `shared` on top of the stored log with
//! the session's own agent (every choice must be the agent's), and derive
//! what is stored beside each event (state, trial, transition, seen).
//! Pure: the batch writer (`ingest`) calls [`check`] inside the transaction
//! that appends.

use shared::replay::Replayed;
use shared::{Condition, Event, Outcome, Replay, ReplayError, SessionConfig, World};

use sha2::{Digest, Sha256};

use crate::domain::{SessionStage, hex};
use crate::store::{CheckedBatch, NewEvent};

/// Why a batch does not follow from the log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error(transparent)]
    Rejected(#[from] ReplayError),
    #[error("the stored log cannot be read: {0}")]
    Corrupt(String),
}

/// A parsed batch with its canonical JSON and content hash.
#[derive(Debug, Clone)]
pub struct Batch {
    pub events: Vec<Event>,
    pub bodies: Vec<String>,
    /// Same events, same hash: how a re-sent batch is recognised.
    pub hash: String,
}

impl Batch {
    pub fn new(events: Vec<Event>) -> Batch {
        let bodies: Vec<String> = events
            .iter()
            .map(|e| serde_json::to_string(e).expect("events serialise"))
            .collect();
        // The hash of `[body,body,...]`, without building that string.
        let mut hasher = Sha256::new();
        hasher.update(b"[");
        for (i, body) in bodies.iter().enumerate() {
            if i > 0 {
                hasher.update(b",");
            }
            hasher.update(body.as_bytes());
        }
        hasher.update(b"]");
        let hash = hex(&hasher.finalize());
        Batch { events, bodies, hash }
    }
}

/// Parses a stored log.
pub fn parse_stored(bodies: &[String]) -> Result<Vec<Event>, LogError> {
    bodies
        .iter()
        .enumerate()
        .map(|(i, b)| serde_json::from_str(b).map_err(|e| LogError::Corrupt(format!("event {i}: {e}"))))
        .collect()
}

fn transition(outcome: Outcome) -> &'static str {
    match outcome {
        Outcome::Continue => "continue",
        Outcome::Goal => "goal",
        Outcome::Disaster => "disaster",
    }
}

/// The replay of a stored log (to check the next batch against): with the
/// session's agent when its `config` is given, else against the world only.
pub fn replay_stored(
    world: &'static World,
    condition: Condition,
    config: Option<&SessionConfig>,
    stored: &[String],
) -> Result<Replay<'static>, LogError> {
    let log = parse_stored(stored)?;
    let replayed = match config {
        Some(config) => Replay::verified_log(world, condition, config, &log),
        None => Replay::log(world, condition, &log),
    };
    let (replay, _) =
        replayed.map_err(|e| LogError::Corrupt(format!("the stored log does not replay: {e}")))?;
    Ok(replay)
}

/// Replays `batch` on top of `replay` (the stored log so far); on success
/// `replay` has moved past the batch and the rows to store are returned, on
/// error `replay` is unchanged.
pub fn check(replay: &mut Replay<'_>, batch: &Batch) -> Result<CheckedBatch, LogError> {
    let world = replay.world();
    let replayed = replay.check_batch(&batch.events)?;
    let variant = world.variant();
    let events = batch
        .events
        .iter()
        .zip(&batch.bodies)
        .zip(&replayed)
        .map(|((event, body), r): ((&Event, &String), &Replayed)| NewEvent {
            kind: event.kind.name(),
            step: i64::from(event.step),
            // Replay refused any t_ms from 2^53 on.
            t_ms: event.t_ms as i64,
            body: body.clone(),
            state: world.state(r.state).describe(variant),
            trial: i64::from(r.trial),
            transition: r.outcome.map(transition),
            seen: r.seen,
            stage: r.stage,
        })
        .collect();
    Ok(CheckedBatch {
        events,
        stage: SessionStage::from(replay.stage()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::{EventKind, Variant};

    #[test]
    fn the_same_events_have_the_same_hash() {
        let e = vec![Event::new(0, 0, EventKind::Start)];
        assert_eq!(Batch::new(e.clone()).hash, Batch::new(e).hash);
        assert_ne!(
            Batch::new(vec![Event::new(0, 0, EventKind::Start)]).hash,
            Batch::new(vec![Event::new(0, 1, EventKind::Start)]).hash
        );
    }

    #[test]
    fn a_batch_is_replayed_on_top_of_the_stored_log() {
        let world = World::get(Variant::Online);
        let start = Batch::new(vec![Event::new(0, 0, EventKind::Start)]);
        let config = SessionConfig::default();
        let mut replay = replay_stored(world, Condition::Baseline, Some(&config), &[]).unwrap();
        let checked = check(&mut replay, &start).unwrap();
        assert_eq!(checked.stage, SessionStage::Training);
        assert_eq!(
            checked.events[0].state,
            world.state(world.initial()).describe(Variant::Online)
        );
        // A second start does not follow from a log that has one.
        let mut replay = replay_stored(world, Condition::Baseline, Some(&config), &start.bodies).unwrap();
        let err = check(&mut replay, &start).unwrap_err();
        assert!(
            matches!(err, LogError::Rejected(ReplayError { index: 0, .. })),
            "{err}"
        );
    }
}
