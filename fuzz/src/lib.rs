//! The checks behind the fuzz targets (`fuzz_targets/`), as plain functions,
//! so that `cargo test` here also runs the committed seeds through them.
//!
//! - [`event_log`]: arbitrary bytes as a batch body, parsed the way the server
//!   parses it (the `shared` part only). Never panics; a malformed event is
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

use serde::{Deserialize, Serialize};
use serde_json::Value;
use shared::events::MalformedEvent;
use shared::{Condition, Event, Replay, Variant, World, measures, parse_events};

pub use script::replay;

/// The body of `POST /api/sessions/{id}/events` (`server/src/routes/api.rs`).
#[derive(Debug, Serialize, Deserialize)]
pub struct EventBatch {
    pub seq: u64,
    pub events: Vec<Value>,
}

/// The canonical body the server stores for an event (`server/src/log.rs`).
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

/// Arbitrary bytes as a batch body: `{"seq", "events"}` as the server reads
/// it, or else a bare array of events or a single event.
pub fn event_log(data: &[u8]) {
    let (seq, values) = if let Ok(batch) = serde_json::from_slice::<EventBatch>(data) {
        (batch.seq, batch.events)
    } else if let Ok(values) = serde_json::from_slice::<Vec<Value>>(data) {
        (0, values)
    } else if let Ok(value @ Value::Object(_)) = serde_json::from_slice::<Value>(data) {
        (0, vec![value])
    } else {
        return;
    };
    let events = match parse_events(&values) {
        Ok(events) => events,
        Err(error) => return check_malformed(&values, &error),
    };
    assert_eq!(events.len(), values.len());
    for (event, value) in events.iter().zip(&values) {
        // Canonical and stable: the stored body parses back to the same
        // event and serialises to the same body.
        let stored = body(event);
        let back = parse_stored(&stored);
        assert_eq!(&back, event, "{value} was stored as {stored}");
        assert_eq!(body(&back), stored, "the canonical form of {value} is not stable");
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
    let again = serde_json::to_vec(&serde_json::json!({"seq": seq, "events": events})).expect("serialises");
    let batch: EventBatch = serde_json::from_slice(&again).expect("a re-sent batch parses");
    assert_eq!(batch.seq, seq);
    assert_eq!(parse_events(&batch.events).as_ref(), Ok(&events));
    // Whatever replays has measures.
    for (world, condition) in sessions() {
        if Replay::log(world, condition, &events).is_ok() {
            measures(world, condition, &events).expect("a log that replays has measures");
        }
    }
}

/// The error names an event of the batch (the server indexes the batch
/// with it), the events before it parse, and it does not.
fn check_malformed(values: &[Value], error: &MalformedEvent) {
    assert!(error.index < values.len(), "{error} for {} events", values.len());
    assert!(parse_events(&values[..error.index]).is_ok());
    assert!(parse_events(&values[error.index..=error.index]).is_err());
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
