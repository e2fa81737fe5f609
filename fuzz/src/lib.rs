//! The checks behind the fuzz targets (`fuzz_targets/`), as plain functions,
//! so that `cargo test` here also runs the committed seeds through them.
//!
//! - [`event_log`]: arbitrary bytes as a batch body, read by the server's own
//!   batch parser (`shared::api::parse_batch`). Never panics; a malformed event is
//!   named by its index in the batch; what parses serialises to the canonical
//!   body the server stores, which parses back to the same events.
//! - [`replay`]: bytes read as a script ([`script`]) that builds mostly valid
//!   sessions (actions chosen by index among those available in the replayed
//!   state), split into batches and checked by `Replay::check_batch`. Never
//!   panics; a refused batch changes nothing and is refused at its first event
//!   that does not follow; what is accepted batch by batch is accepted whole
//!   with the same outputs; its measures compute, the same from its stored
//!   bodies; it rebuilds an agent.

pub mod script;

use shared::api::{BatchError, EventBatch, RawBatch, parse_batch};
use shared::events::MalformedEvent;
use shared::{Condition, Event, Replay, Variant, World, measures, parse_events};

pub use script::replay;

/// The canonical body the server stores for an event (`server/src/ingest/batch.rs`).
pub fn body(event: &Event) -> String {
    serde_json::to_string(event).expect("events serialise")
}

/// Parses a stored body back, as the server does before a replay.
pub fn parse_stored(body: &str) -> Event {
    serde_json::from_str(body).unwrap_or_else(|e| panic!("the stored body {body} does not parse: {e}"))
}

/// Every (variant, condition) pair.
fn sessions() -> impl Iterator<Item = (&'static World, Condition)> {
    Variant::ALL
        .into_iter()
        .flat_map(|v| Condition::ALL.map(|c| (World::get(v), c)))
}

// ---------------------------------------------------------------------------
// event_log

/// Arbitrary bytes as a batch body, read by the server's own parser
/// (`shared::api::parse_batch`, which `POST /api/sessions/{id}/events` calls).
pub fn event_log(data: &[u8]) {
    let batch = match parse_batch(data) {
        Ok(batch) => batch,
        Err(BatchError::Event(error)) => return check_malformed(data, &error),
        // Not JSON, or not `{"seq", "events"}`: the shape alone is refused.
        Err(_) => return assert!(RawBatch::read(data).is_err()),
    };
    let (seq, events) = (batch.seq, batch.events);
    for event in &events {
        // Canonical and stable: the stored body parses back to the same
        // event and serialises to the same body.
        let stored = body(event);
        let back = parse_stored(&stored);
        assert_eq!(&back, event, "{event:?} was stored as {stored}");
        assert_eq!(body(&back), stored, "the canonical form of {event:?} is not stable");
        // As `GET /api/sessions/{id}` returns it: with the server's fields.
        let mut returned = serde_json::to_value(event).expect("events serialise");
        let object = returned.as_object_mut().expect("an event is a JSON object");
        object.insert("received_at".into(), "2026-12-15T09:00:00.000Z".into());
        object.insert("state".into(), "agent=shelf held=none".into());
        assert_eq!(
            parse_events(&[returned]).as_deref(),
            Ok(std::slice::from_ref(event))
        );
    }
    // The batch sent again (a retry, a reloaded page) is the same batch.
    let resent = EventBatch { seq, events };
    let again = serde_json::to_vec(&resent).expect("serialises");
    assert_eq!(parse_batch(&again).as_ref(), Ok(&resent), "a re-sent batch parses as sent");
    // Whatever replays has measures.
    for (world, condition) in sessions() {
        if Replay::log(world, condition, &resent.events).is_ok() {
            measures(world, condition, &resent.events).expect("a log that replays has measures");
        }
    }
}

/// The error names an event of the batch (the server indexes the batch
/// with it), the events before it parse, and it does not.
fn check_malformed(data: &[u8], error: &MalformedEvent) {
    let raw = RawBatch::read(data).expect("an event is named only in a batch of the right shape");
    assert!(error.index < raw.events.len(), "{error} for {} events", raw.events.len());
    let part = |events: &[&serde_json::value::RawValue]| {
        RawBatch {
            seq: raw.seq,
            events: events.to_vec(),
        }
        .parse_events()
    };
    assert!(part(&raw.events[..error.index]).is_ok());
    assert!(part(&raw.events[error.index..=error.index]).is_err());
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    fn seeds(target: &str) -> Vec<Vec<u8>> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus").join(target);
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("seed-"))
            .collect();
        files.sort();
        assert!(!files.is_empty(), "no seeds in {}", dir.display());
        files.iter().map(|p| std::fs::read(p).unwrap()).collect()
    }

    #[test]
    fn the_event_log_seeds_pass() {
        for seed in seeds("event_log") {
            super::event_log(&seed);
        }
    }

    #[test]
    fn the_replay_seeds_pass() {
        for seed in seeds("replay") {
            super::replay(&seed);
        }
    }
}
