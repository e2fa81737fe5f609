//! The lossless log: every event goes to the server in numbered batches,
//! stays in storage until the server has acknowledged it, and is retried
//! with backoff for as long as the page lives.
//!
//! Batches are numbered from 0 and the server stores batch `n` only after
//! `n - 1` (a gap is a 409), so they are delivered in order, one request at
//! a time. A sealed batch never changes: a retry sends the same bytes, which
//! the server recognises as a duplicate if the first attempt got through.
//! A failure (no answer, a 5xx, a timeout) only delays the next attempt; it
//! never stops the pipeline, and events keep being added behind it.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use shared::Event;
use shared::api::EventBatch;

use crate::ports::{Network, Reply, Request, Storage};

/// How the outbox paces itself, in milliseconds of game time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Policy {
    /// A new batch is sealed at most this often, unless a flush is asked for.
    pub batch_interval_ms: f64,
    /// The first retry waits this long; each further failure doubles it.
    pub backoff_base_ms: f64,
    pub backoff_max_ms: f64,
    /// A request without an answer after this long counts as failed.
    pub timeout_ms: f64,
    /// The most events one batch carries.
    pub max_batch_events: usize,
}

impl Default for Policy {
    fn default() -> Self {
        Self {
            batch_interval_ms: 1000.0,
            backoff_base_ms: 500.0,
            backoff_max_ms: 8000.0,
            timeout_ms: 10_000.0,
            max_batch_events: 200,
        }
    }
}

/// One numbered, frozen batch: the protocol's [`EventBatch`], stored as
/// it is sent, and the exact body sent, so that every retry is byte for
/// byte the same.
#[derive(Debug, Clone, PartialEq)]
struct Batch {
    sent: EventBatch,
    body: String,
}

impl Batch {
    fn new(sent: EventBatch) -> Batch {
        let body = serde_json::to_string(&sent).expect("events always serialise");
        Batch { sent, body }
    }
}

// Stored as what is sent; the body is made again when read back.
impl Serialize for Batch {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.sent.serialize(serializer)
    }
}

/// What is kept in storage: enough to resend everything unacknowledged.
/// Written from references to the outbox's own batches and events, read
/// back as owned ones.
#[derive(Serialize, Deserialize)]
struct Stored<B, E> {
    next_seq: u64,
    sealed: B,
    open: E,
}

#[derive(Debug, Clone, Copy)]
struct InFlight {
    seq: u64,
    sent_at: f64,
}

/// The session's unacknowledged events and the state of their delivery.
#[derive(Debug)]
pub struct Outbox {
    key: String,
    policy: Policy,
    /// The number the next sealed batch gets.
    next_seq: u64,
    sealed: VecDeque<Batch>,
    open: Vec<Event>,
    in_flight: Option<InFlight>,
    /// A 409 says the server's view differs: ask for its `next_seq` first.
    resync: Resync,
    retry_at: f64,
    failures: u32,
    last_seal_at: f64,
    flush_wanted: bool,
    dirty: bool,
    jitter_state: u64,
    rejected: Vec<String>,
    attempts: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Resync {
    No,
    Wanted,
    Asked,
}

impl Outbox {
    /// An outbox for the session under `key`, with whatever an earlier page
    /// of the same session left in `storage`.
    pub fn restore(key: String, storage: &dyn Storage, policy: Policy, seed: u64) -> Outbox {
        let stored = storage
            .get(&key)
            .and_then(|text| serde_json::from_str::<Stored<Vec<EventBatch>, Vec<Event>>>(&text).ok());
        let (next_seq, sealed, open) = match stored {
            Some(s) => (
                s.next_seq,
                // The bodies are not stored: seal them again.
                s.sealed.into_iter().map(Batch::new).collect(),
                s.open,
            ),
            None => (0, VecDeque::new(), Vec::new()),
        };
        Outbox {
            key,
            policy,
            next_seq,
            sealed,
            open,
            in_flight: None,
            resync: Resync::No,
            retry_at: 0.0,
            failures: 0,
            last_seal_at: f64::NEG_INFINITY,
            flush_wanted: false,
            dirty: false,
            jitter_state: seed | 1,
            rejected: Vec::new(),
            attempts: 0,
        }
    }

    /// Aligns the local batches with the server's `next_seq`: what it has
    /// stored is dropped, what follows is numbered on from there.
    pub fn reconcile(&mut self, server_next_seq: u64) {
        self.sealed.retain(|b| b.sent.seq >= server_next_seq);
        self.renumber_from(server_next_seq);
    }

    /// Numbers the sealed batches on from `first` (sealing again those whose
    /// number changes), and the next batch after them.
    fn renumber_from(&mut self, first: u64) {
        for (seq, b) in (first..).zip(self.sealed.iter_mut()) {
            if b.sent.seq != seq {
                let events = std::mem::take(&mut b.sent.events);
                *b = Batch::new(EventBatch { seq, events });
            }
        }
        self.next_seq = first + self.sealed.len() as u64;
        self.dirty = true;
    }

    /// The events not yet acknowledged, oldest first.
    pub fn pending(&self) -> impl Iterator<Item = &Event> {
        self.sealed
            .iter()
            .flat_map(|b| b.sent.events.iter())
            .chain(self.open.iter())
    }

    /// Forgets every unacknowledged event (a log the server cannot accept).
    pub fn discard_pending(&mut self) {
        self.sealed.clear();
        self.open.clear();
        self.dirty = true;
    }

    pub fn push(&mut self, event: Event) {
        self.open.push(event);
        self.dirty = true;
    }

    /// Asks for the open events to be sent now (a trial ended, the test ended).
    pub fn flush(&mut self) {
        self.flush_wanted = true;
    }

    /// Whether the server has acknowledged every event.
    pub fn all_acknowledged(&self) -> bool {
        self.sealed.is_empty() && self.open.is_empty()
    }

    /// The number of batches the server has acknowledged, as far as known.
    pub fn acknowledged_seq(&self) -> u64 {
        self.sealed.front().map_or(self.next_seq, |b| b.sent.seq)
    }

    pub fn unacknowledged_events(&self) -> usize {
        self.pending().count()
    }

    pub fn failures(&self) -> u32 {
        self.failures
    }

    pub fn attempts(&self) -> u64 {
        self.attempts
    }

    pub fn in_flight(&self) -> bool {
        self.in_flight.is_some()
    }

    /// Why the server refused batches, if it ever did (a bug, not a network
    /// problem: those batches are set aside and the rest goes on).
    pub fn rejected(&self) -> &[String] {
        &self.rejected
    }

    fn seal(&mut self, now: f64) {
        let n = self.open.len().min(self.policy.max_batch_events);
        let events: Vec<Event> = self.open.drain(..n).collect();
        self.sealed.push_back(Batch::new(EventBatch {
            seq: self.next_seq,
            events,
        }));
        self.next_seq += 1;
        self.last_seal_at = now;
        self.flush_wanted = !self.open.is_empty() && self.flush_wanted;
        self.dirty = true;
    }

    /// Seals and sends what is due; called every frame.
    pub fn tick(&mut self, now: f64, net: &mut dyn Network) {
        if let Some(f) = self.in_flight
            && now - f.sent_at >= self.policy.timeout_ms
        {
            self.fail(now);
        }
        if self.sealed.is_empty()
            && !self.open.is_empty()
            && (self.flush_wanted || now - self.last_seal_at >= self.policy.batch_interval_ms)
        {
            self.seal(now);
        }
        if self.in_flight.is_some() || now < self.retry_at {
            return;
        }
        match self.resync {
            Resync::Asked => {}
            Resync::Wanted => {
                self.resync = Resync::Asked;
                self.attempts += 1;
                net.send(Request::GetSession);
            }
            Resync::No => {
                if let Some(batch) = self.sealed.front() {
                    self.in_flight = Some(InFlight {
                        seq: batch.sent.seq,
                        sent_at: now,
                    });
                    self.attempts += 1;
                    net.send(Request::PostEvents {
                        seq: batch.sent.seq,
                        body: batch.body.clone(),
                    });
                }
            }
        }
    }

    /// The answer to a batch.
    pub fn on_posted(&mut self, seq: u64, result: Result<&Reply, ()>, now: f64) {
        let current = self.in_flight.is_some_and(|f| f.seq == seq);
        let front = self.sealed.front().is_some_and(|b| b.sent.seq == seq);
        match result {
            Ok(reply) if reply.status == 200 => {
                // A late answer to an earlier attempt acknowledges just the same.
                if front {
                    self.sealed.pop_front();
                    self.dirty = true;
                    self.failures = 0;
                    self.retry_at = now;
                }
                if current {
                    self.in_flight = None;
                }
            }
            Ok(reply) if reply.status == 422 && front => {
                // The server can never take this batch: keep the reason, set
                // it aside and number what follows on from its place.
                self.rejected.push(format!("batch {seq}: {}", reply.body));
                self.sealed.pop_front();
                self.renumber_from(seq);
                self.in_flight = None;
                self.retry_at = now;
            }
            Ok(reply) if reply.status == 409 && current => {
                self.resync = Resync::Wanted;
                self.fail(now);
            }
            Ok(reply) if reply.status == 429 && current => {
                // Too fast for the server's cap: the batch keeps its place
                // and goes again when the server says, or after the backoff.
                self.fail(now);
                if let Some(secs) = reply.retry_after_s {
                    self.retry_at = self.retry_at.max(now + f64::from(secs) * 1000.0);
                }
            }
            _ if current => self.fail(now),
            _ => {}
        }
    }

    /// The answer to the `GET` a 409 asked for.
    pub fn on_session(&mut self, server_next_seq: Result<u64, ()>, now: f64) {
        if self.resync != Resync::Asked {
            return;
        }
        match server_next_seq {
            Ok(next) => {
                self.reconcile(next);
                self.resync = Resync::No;
                self.retry_at = now;
            }
            Err(()) => {
                self.resync = Resync::Wanted;
                self.fail(now);
            }
        }
    }

    fn fail(&mut self, now: f64) {
        self.in_flight = None;
        self.failures += 1;
        self.retry_at = now + self.backoff(self.failures);
    }

    /// The wait before retry number `failures`: doubling from the base up to
    /// the maximum, spread by +-20% so that many clients do not retry in step.
    fn backoff(&mut self, failures: u32) -> f64 {
        let exp = failures.saturating_sub(1).min(16);
        let raw = (self.policy.backoff_base_ms * f64::from(1u32 << exp)).min(self.policy.backoff_max_ms);
        // xorshift64: no allocation, no global randomness.
        let mut x = self.jitter_state;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.jitter_state = x;
        let unit = (x >> 11) as f64 / (1u64 << 53) as f64;
        raw * (0.8 + 0.4 * unit)
    }

    /// The page is going away: seal everything and hand every unacknowledged
    /// batch to the network's last-words send (`Network::beacon`). They stay
    /// stored; a reload resends whatever the server did not get.
    pub fn beacon_all(&mut self, now: f64, net: &mut dyn Network) {
        while !self.open.is_empty() {
            self.seal(now);
        }
        for batch in &self.sealed {
            net.beacon(&batch.body);
        }
    }

    /// Writes the unacknowledged events to storage if they changed.
    pub fn persist(&mut self, storage: &mut dyn Storage) {
        if !self.dirty {
            return;
        }
        self.dirty = false;
        if self.all_acknowledged() {
            storage.remove(&self.key);
            return;
        }
        let stored = Stored {
            next_seq: self.next_seq,
            sealed: &self.sealed,
            open: &self.open,
        };
        let text = serde_json::to_string(&stored).expect("events always serialise");
        // A store that refuses is tried again at the next change; the events
        // are still in memory and on their way to the server.
        storage.set(&self.key, &text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ports::{MemoryStorage, RecordingNetwork};
    use shared::EventKind;

    fn event(t: u64) -> Event {
        Event::new(0, t, EventKind::Start)
    }

    fn reply(status: u16, body: &str) -> Reply {
        Reply {
            status,
            body: body.into(),
            retry_after_s: None,
        }
    }

    fn ok() -> Reply {
        reply(200, r#"{"accepted":1,"duplicate":false}"#)
    }

    fn posted(net: &RecordingNetwork) -> Vec<(u64, String)> {
        net.take()
            .into_iter()
            .filter_map(|r| match r {
                Request::PostEvents { seq, body } => Some((seq, body)),
                Request::GetSession => None,
            })
            .collect()
    }

    fn outbox(storage: &MemoryStorage) -> Outbox {
        Outbox::restore("k".into(), storage, Policy::default(), 7)
    }

    /// An empty store, a network and a fresh outbox on them.
    fn fresh() -> (MemoryStorage, RecordingNetwork, Outbox) {
        let storage = MemoryStorage::new();
        let out = outbox(&storage);
        (storage, RecordingNetwork::new(), out)
    }

    /// The same, after one event at 1 ms has gone out as batch 0.
    fn sending_one() -> (MemoryStorage, RecordingNetwork, Outbox) {
        let (storage, mut net, mut out) = fresh();
        out.push(event(1));
        out.tick(0.0, &mut net);
        (storage, net, out)
    }

    #[test]
    fn batches_are_numbered_from_zero_and_sent_one_at_a_time() {
        let (_, mut net, mut out) = sending_one();
        let sent = posted(&net);
        assert_eq!(sent.len(), 1);
        assert_eq!(sent[0].0, 0);
        assert!(
            sent[0]
                .1
                .starts_with(r#"{"seq":0,"events":[{"step":0,"t_ms":1,"type":"start"}"#),
            "{}",
            sent[0].1
        );
        // While batch 0 is unanswered nothing else goes out, even after the interval.
        out.push(event(2));
        out.tick(1500.0, &mut net);
        assert!(posted(&net).is_empty());
        out.on_posted(0, Ok(&ok()), 1600.0);
        out.tick(1600.0, &mut net);
        let sent = posted(&net);
        assert_eq!(sent.iter().map(|s| s.0).collect::<Vec<_>>(), vec![1]);
        out.on_posted(1, Ok(&ok()), 1700.0);
        assert!(out.all_acknowledged());
        assert_eq!(out.acknowledged_seq(), 2);
    }

    #[test]
    fn events_are_batched_about_every_interval_unless_flushed() {
        let (_, mut net, mut out) = fresh();
        out.push(event(0));
        out.tick(0.0, &mut net);
        out.on_posted(0, Ok(&ok()), 10.0);
        out.push(event(20));
        out.tick(500.0, &mut net);
        assert!(posted(&net).len() == 1, "only batch 0 so far");
        out.tick(999.0, &mut net);
        assert!(posted(&net).is_empty(), "too early for the next batch");
        out.flush();
        out.tick(1000.0 - 1.0 + 0.5, &mut net);
        assert_eq!(posted(&net).len(), 1, "a flush seals at once");
    }

    #[test]
    fn a_failed_batch_is_retried_with_growing_backoff_and_the_same_bytes() {
        let (_, mut net, mut out) = sending_one();
        let first = posted(&net);
        let mut now = 0.0;
        let mut waits = Vec::new();
        for _ in 0..8 {
            out.on_posted(0, Err(()), now);
            // Find when the retry goes out.
            let failed_at = now;
            loop {
                now += 10.0;
                out.tick(now, &mut net);
                let sent = posted(&net);
                if !sent.is_empty() {
                    assert_eq!(sent, first, "a retry sends the same batch");
                    break;
                }
            }
            waits.push(now - failed_at);
        }
        assert!(waits[0] >= 400.0 && waits[0] <= 620.0, "{waits:?}");
        assert!(waits[3] > waits[1] * 2.0, "{waits:?}");
        assert!(waits.iter().all(|&w| w <= 8000.0 * 1.2 + 10.0), "{waits:?}");
        // Events keep being taken behind the failing batch.
        out.push(event(2));
        out.on_posted(0, Ok(&ok()), now);
        out.tick(now + 1000.0, &mut net);
        assert_eq!(posted(&net)[0].0, 1);
        assert_eq!(out.failures(), 0);
    }

    #[test]
    fn a_request_without_an_answer_times_out_and_is_retried() {
        let (_, mut net, mut out) = sending_one();
        assert_eq!(posted(&net).len(), 1);
        out.tick(10_000.0, &mut net);
        out.tick(20_000.0, &mut net);
        assert_eq!(posted(&net).len(), 1, "retried after the timeout");
        // The late answer of the first attempt still acknowledges the batch.
        out.on_posted(0, Ok(&ok()), 20_001.0);
        assert!(out.all_acknowledged());
    }

    #[test]
    fn unacknowledged_events_survive_a_reload_and_stored_batches_are_dropped() {
        let (mut storage, mut net, mut out) = sending_one();
        out.push(event(2));
        out.persist(&mut storage);
        let sent = posted(&net);
        // The page dies; the server did store batch 0.
        let mut again = outbox(&storage);
        assert_eq!(again.unacknowledged_events(), 2);
        again.reconcile(1);
        assert_eq!(again.pending().map(|e| e.t_ms).collect::<Vec<_>>(), vec![2]);
        again.tick(0.0, &mut net);
        assert_eq!(posted(&net)[0].0, 1);
        // Had it not, batch 0 goes again, byte for byte.
        let mut third = outbox(&storage);
        third.reconcile(0);
        third.tick(0.0, &mut net);
        assert_eq!(posted(&net), sent);
    }

    #[test]
    fn storage_is_cleared_once_everything_is_acknowledged() {
        let (mut storage, mut net, mut out) = fresh();
        out.push(event(1));
        out.persist(&mut storage);
        assert!(storage.get("k").is_some());
        out.tick(0.0, &mut net);
        out.on_posted(0, Ok(&ok()), 1.0);
        out.persist(&mut storage);
        assert!(storage.get("k").is_none());
    }

    #[test]
    fn a_conflict_asks_the_server_and_renumbers_from_its_next_seq() {
        let (_, mut net, mut out) = fresh();
        // Pretend an old page numbered on too far.
        out.reconcile(0);
        out.push(event(1));
        out.tick(0.0, &mut net);
        net.take();
        out.on_posted(0, Ok(&reply(409, "")), 1.0);
        out.tick(5000.0, &mut net);
        assert_eq!(net.take(), vec![Request::GetSession]);
        out.on_session(Ok(0), 5001.0);
        out.tick(5002.0, &mut net);
        assert_eq!(posted(&net)[0].0, 0);
    }

    #[test]
    fn too_many_batches_waits_as_told_and_keeps_the_batch() {
        let (_storage, net, mut out) = sending_one();
        let sent = posted(&net);
        let mut slow_down = reply(429, r#"{"error":"too_many_batches"}"#);
        slow_down.retry_after_s = Some(3);
        out.on_posted(0, Ok(&slow_down), 1.0);
        assert!(!out.all_acknowledged());
        // Nothing before the server's three seconds, however short the backoff.
        out.tick(2_900.0, &mut net.clone());
        assert!(posted(&net).is_empty());
        out.tick(3_002.0, &mut net.clone());
        assert_eq!(posted(&net), sent, "the same batch, byte for byte");
        out.on_posted(0, Ok(&ok()), 3_100.0);
        assert!(out.all_acknowledged());
    }

    #[test]
    fn a_refused_batch_is_set_aside_and_does_not_block_the_rest() {
        let (_, mut net, mut out) = sending_one();
        out.push(event(2));
        out.flush();
        out.on_posted(0, Ok(&reply(422, "bad")), 1.0);
        out.tick(2.0, &mut net);
        let sent = posted(&net);
        assert_eq!(sent.last().unwrap().0, 0, "the next batch takes the free number");
        assert_eq!(out.rejected().len(), 1);
    }

    #[test]
    fn page_hide_beacons_every_unacknowledged_batch() {
        let (_, mut net, mut out) = sending_one();
        out.push(event(2));
        out.beacon_all(10.0, &mut net);
        let beacons = net.beacons.borrow().clone();
        assert_eq!(beacons.len(), 2);
        assert!(beacons[0].starts_with(r#"{"seq":0,"#));
        assert!(beacons[1].starts_with(r#"{"seq":1,"#));
        assert!(
            !out.all_acknowledged(),
            "a beacon has no answer: the batches stay"
        );
    }

    #[test]
    fn a_full_store_does_not_stop_delivery() {
        let (mut storage, mut net, mut out) = fresh();
        *storage.failing.borrow_mut() = true;
        out.push(event(1));
        out.persist(&mut storage);
        out.tick(0.0, &mut net);
        assert_eq!(posted(&net).len(), 1);
    }
}
