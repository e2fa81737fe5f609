//! What differs between the browser and a test: the clock, the storage and
//! the network. The game only sees these traits; `browser.rs` implements them
//! with web APIs, and this module has in-memory versions for native tests.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

/// A monotonic clock in milliseconds (the browser's `performance.now()`).
pub trait Clock {
    fn now_ms(&self) -> f64;
}

/// A string key-value store that survives a reload (`localStorage`).
/// Writes may fail (a full or disabled store); the game then keeps going
/// with what it has in memory.
pub trait Storage {
    fn get(&self, key: &str) -> Option<String>;
    /// Returns whether the value was stored.
    fn set(&mut self, key: &str, value: &str) -> bool;
    fn remove(&mut self, key: &str);
}

/// A request to the study server; the routes are those of `docs/api.md` for the
/// page's own session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Request {
    /// `GET /api/sessions/{id}`: the stored log and the next batch number.
    GetSession,
    /// `POST /api/sessions/{id}/events` with `body` = `{"seq": seq, "events": [...]}`.
    PostEvents { seq: u64, body: String },
}

impl Request {
    pub fn kind(&self) -> RequestKind {
        match self {
            Request::GetSession => RequestKind::GetSession,
            Request::PostEvents { seq, .. } => RequestKind::PostEvents { seq: *seq },
        }
    }
}

/// Which request an answer belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestKind {
    GetSession,
    PostEvents { seq: u64 },
}

/// The server's answer, or why there was none.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Response {
    pub to: RequestKind,
    pub result: Result<Reply, NetError>,
}

/// An HTTP answer of any status.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Reply {
    pub status: u16,
    pub body: String,
    /// `Retry-After` in seconds, when the answer has one (429, 503).
    pub retry_after_s: Option<u32>,
}

/// The request did not reach the server or its answer did not come back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NetError(pub String);

/// Sends requests without waiting: each answer comes back later as a
/// [`Response`] through the game's input queue, like any other event.
pub trait Network {
    fn send(&mut self, request: Request);
    /// Queues a batch body for the events route as the page's last words (in
    /// the browser a `fetch` with `keepalive`, like the normal batch send
    /// but delivered even while the page goes away). There is no answer;
    /// returns whether the browser took it.
    fn beacon(&mut self, body: &str) -> bool;
}

/// A clock the test moves by hand.
#[derive(Debug, Clone, Default)]
pub struct ManualClock(Rc<RefCell<f64>>);

impl ManualClock {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn advance(&self, ms: f64) {
        *self.0.borrow_mut() += ms;
    }
}

impl Clock for ManualClock {
    fn now_ms(&self) -> f64 {
        *self.0.borrow()
    }
}

/// An in-memory store; clones share their contents, so a test can hand one
/// to a game and read it afterwards, or give it to a "reloaded" game.
#[derive(Debug, Clone, Default)]
pub struct MemoryStorage {
    map: Rc<RefCell<HashMap<String, String>>>,
    /// When set, every write fails (a full or disabled store).
    pub failing: Rc<RefCell<bool>>,
}

impl MemoryStorage {
    pub fn new() -> Self {
        Self::default()
    }
}

impl Storage for MemoryStorage {
    fn get(&self, key: &str) -> Option<String> {
        self.map.borrow().get(key).cloned()
    }

    fn set(&mut self, key: &str, value: &str) -> bool {
        if *self.failing.borrow() {
            return false;
        }
        self.map.borrow_mut().insert(key.to_owned(), value.to_owned());
        true
    }

    fn remove(&mut self, key: &str) {
        self.map.borrow_mut().remove(key);
    }
}

/// A network that only records what was asked of it; the test answers.
/// Clones share the record.
#[derive(Debug, Clone, Default)]
pub struct RecordingNetwork {
    pub sent: Rc<RefCell<Vec<Request>>>,
    pub beacons: Rc<RefCell<Vec<String>>>,
}

impl RecordingNetwork {
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes the requests sent since the last call.
    pub fn take(&self) -> Vec<Request> {
        std::mem::take(&mut *self.sent.borrow_mut())
    }
}

impl Network for RecordingNetwork {
    fn send(&mut self, request: Request) {
        self.sent.borrow_mut().push(request);
    }

    fn beacon(&mut self, body: &str) -> bool {
        self.beacons.borrow_mut().push(body.to_owned());
        true
    }
}
