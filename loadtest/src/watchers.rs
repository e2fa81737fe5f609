//! `--watchers N`: during the load, N admin viewers follow one live session
//! (`GET /admin/api/sessions/{id}/live`, server-sent events), all the same
//! one, and one more follows the overview (`GET /admin/api/overview/live`),
//! as the admin page's viewers do, so that the batch latency of a run with
//! watchers can be set beside the same load's without.
//!
//! A coordinator picks the session: the newest of the overview's
//! `playing_now` (`GET /admin/api/overview`) that is still being played. When
//! it is over (a `batch` whose stage is `tested` or `surveyed`, `gone`, the
//! stream's end, or no batch for [`STALLED_AFTER`]) it picks the newest
//! again, and every watcher moves to it. Each watcher parses every message
//! (the lines of [`SseParser`], then the data's JSON, every event of it), the
//! work a browser's viewer does.
//!
//! **Lag.** The bots note the instant of each 200 for the watched session
//! only ([`Watch::acknowledged`]); a watcher that parses that batch's message
//! (the same session and `seq`) records the time since, once per watcher and
//! message. A message parsed before its bot has its 200 counts 0 ms, and is
//! counted apart ([`WatchReport::seen_before_ack`]).

use std::collections::{HashMap, HashSet};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use tokio::sync::{mpsc, watch};

use crate::{Latency, histogram, lock, summarize};

/// A watched session without a `batch` message for this long is given up
/// for the newest (its bot stopped, or its stream went quiet).
pub const STALLED_AFTER: Duration = Duration::from_secs(5);

/// How often the coordinator looks again (a new session to pick, a stall).
const TICK: Duration = Duration::from_millis(250);

/// What the watchers saw (`--watchers`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct WatchReport {
    /// Viewers of the one watched session (the overview's follower besides).
    pub watchers: usize,
    /// Sessions the coordinator picked, one after another.
    pub sessions_watched: u64,
    /// `log` messages (the whole log, one per watcher and session).
    pub log_messages: u64,
    /// `batch` messages parsed, all watchers together.
    pub batch_messages: u64,
    /// Per `batch` message: from its bot's 200 to a watcher's parse of it.
    pub lag_ms: Latency,
    /// Of those, parsed before the bot had its 200 (counted as 0 ms).
    pub seen_before_ack: u64,
    /// `batch` messages without a bot's 200 to match (of a session no longer watched).
    pub unmatched_batches: u64,
    /// `overview` messages of `/admin/api/overview/live`.
    pub overview_messages: u64,
    /// Streams that failed (a refused request, a broken connection, bad JSON).
    pub stream_errors: u64,
    pub first_stream_error: Option<String>,
}

/// One server-sent event: its `event:` (`message` when none) and its
/// `data:` lines, joined by newlines.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SseMessage {
    pub event: String,
    pub data: String,
}

/// Server-sent events read from chunks as they come (a line or a message
/// may be split anywhere): lines end at `\n`, `\r\n` or `\r`; a blank line
/// ends a message; `:` lines are comments (keep-alives); a message without
/// `data:` is none. `id:` and `retry:` are read and ignored.
#[derive(Debug, Default)]
pub struct SseParser {
    buffer: Vec<u8>,
    /// Where the search for the next line's end goes on in `buffer`.
    scanned: usize,
    event: String,
    data: String,
    has_data: bool,
    /// Comment lines read (`:` ..., the keep-alives).
    pub comments: u64,
}

impl SseParser {
    /// Reads `bytes`; appends the messages they complete to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<SseMessage>) {
        self.buffer.extend_from_slice(bytes);
        let buffer = std::mem::take(&mut self.buffer);
        let mut start = 0;
        let mut i = self.scanned;
        while i < buffer.len() {
            let end = i;
            match buffer[i] {
                b'\n' => i += 1,
                // `\r\n` split between chunks: wait for the next byte.
                b'\r' if i + 1 == buffer.len() => break,
                b'\r' if buffer[i + 1] == b'\n' => i += 2,
                b'\r' => i += 1,
                _ => {
                    i += 1;
                    continue;
                }
            }
            self.line(&buffer[start..end], out);
            start = i;
        }
        self.scanned = i - start;
        self.buffer = buffer;
        self.buffer.drain(..start);
    }

    fn line(&mut self, line: &[u8], out: &mut Vec<SseMessage>) {
        if line.is_empty() {
            let event = std::mem::take(&mut self.event);
            let data = std::mem::take(&mut self.data);
            if std::mem::take(&mut self.has_data) {
                let event = if event.is_empty() {
                    "message".to_owned()
                } else {
                    event
                };
                out.push(SseMessage { event, data });
            }
            return;
        }
        if line[0] == b':' {
            self.comments += 1;
            return;
        }
        let line = String::from_utf8_lossy(line);
        let (field, value) = match line.split_once(':') {
            Some((field, value)) => (field, value.strip_prefix(' ').unwrap_or(value)),
            None => (&*line, ""),
        };
        match field {
            "event" => self.event = value.to_owned(),
            "data" => {
                if self.has_data {
                    self.data.push('\n');
                }
                self.data.push_str(value);
                self.has_data = true;
            }
            _ => {}
        }
    }
}

/// The watched session as the bots and the watchers share it.
#[derive(Default)]
struct Watched {
    session: Option<String>,
    /// Its bots' 200s: seq -> when.
    acknowledged: HashMap<u64, Instant>,
    /// Its messages parsed before their 200: seq -> how many watchers.
    early: HashMap<u64, u64>,
    /// When it was picked, or its last `batch` message.
    last_batch: Option<Instant>,
}

/// The watchers' tallies, and the bots' 200s for the watched session.
pub struct Watch {
    watchers: usize,
    watched: Mutex<Watched>,
    lag: Mutex<Histogram<u64>>,
    sessions: AtomicU64,
    log_messages: AtomicU64,
    batch_messages: AtomicU64,
    seen_before_ack: AtomicU64,
    unmatched: AtomicU64,
    overview_messages: AtomicU64,
    stream_errors: AtomicU64,
    first_stream_error: Mutex<Option<String>>,
}

impl Watch {
    pub fn new(watchers: usize) -> Watch {
        Watch {
            watchers,
            watched: Mutex::new(Watched::default()),
            lag: Mutex::new(histogram()),
            sessions: AtomicU64::new(0),
            log_messages: AtomicU64::new(0),
            batch_messages: AtomicU64::new(0),
            seen_before_ack: AtomicU64::new(0),
            unmatched: AtomicU64::new(0),
            overview_messages: AtomicU64::new(0),
            stream_errors: AtomicU64::new(0),
            first_stream_error: Mutex::new(None),
        }
    }

    /// From now on the watchers follow `session`.
    pub fn switch_to(&self, session: &str, at: Instant) {
        let mut watched = lock(&self.watched);
        let early: u64 = watched.early.values().sum();
        self.unmatched.fetch_add(early, Ordering::Relaxed);
        *watched = Watched {
            session: Some(session.to_owned()),
            last_batch: Some(at),
            ..Watched::default()
        };
        self.sessions.fetch_add(1, Ordering::Relaxed);
    }

    /// The session watched now.
    pub fn session(&self) -> Option<String> {
        lock(&self.watched).session.clone()
    }

    /// A bot had its 200 for batch `seq` of `session` at `at` (noted only
    /// for the watched session).
    pub fn acknowledged(&self, session: &str, seq: u64, at: Instant) {
        let mut watched = lock(&self.watched);
        if watched.session.as_deref() != Some(session) {
            return;
        }
        watched.acknowledged.insert(seq, at);
        if let Some(early) = watched.early.remove(&seq) {
            self.seen_before_ack.fetch_add(early, Ordering::Relaxed);
            let mut lag = lock(&self.lag);
            for _ in 0..early {
                let _ = lag.record(0);
            }
        }
    }

    /// A watcher parsed the `batch` message of `seq` of `session` at `at`.
    pub fn batch_seen(&self, session: &str, seq: u64, at: Instant) {
        self.batch_messages.fetch_add(1, Ordering::Relaxed);
        let mut watched = lock(&self.watched);
        if watched.session.as_deref() != Some(session) {
            self.unmatched.fetch_add(1, Ordering::Relaxed);
            return;
        }
        watched.last_batch = Some(at);
        match watched.acknowledged.get(&seq) {
            Some(&acked) => {
                let micros = at.saturating_duration_since(acked).as_micros() as u64;
                let _ = lock(&self.lag).record(micros);
            }
            None => *watched.early.entry(seq).or_default() += 1,
        }
    }

    /// Whether the watched session had no `batch` message for [`STALLED_AFTER`].
    fn stalled(&self, now: Instant) -> bool {
        lock(&self.watched)
            .last_batch
            .is_some_and(|last| now.saturating_duration_since(last) >= STALLED_AFTER)
    }

    fn stream_error(&self, what: String) {
        self.stream_errors.fetch_add(1, Ordering::Relaxed);
        lock(&self.first_stream_error).get_or_insert(what);
    }

    pub fn report(&self) -> WatchReport {
        let early: u64 = lock(&self.watched).early.values().sum();
        let count = |n: &AtomicU64| n.load(Ordering::Relaxed);
        WatchReport {
            watchers: self.watchers,
            sessions_watched: count(&self.sessions),
            log_messages: count(&self.log_messages),
            batch_messages: count(&self.batch_messages),
            lag_ms: summarize(&lock(&self.lag)),
            seen_before_ack: count(&self.seen_before_ack),
            unmatched_batches: count(&self.unmatched) + early,
            overview_messages: count(&self.overview_messages),
            stream_errors: count(&self.stream_errors),
            first_stream_error: lock(&self.first_stream_error).clone(),
        }
    }
}

/// What the watchers need: where, with what token, and the tallies.
pub struct Watching {
    pub watch: Arc<Watch>,
    /// Without a total timeout: a stream lasts as long as its session.
    pub http: reqwest::Client,
    pub base_url: String,
    pub admin_token: String,
}

/// Whether a session in `stage` is over (the game's log is whole).
fn finished(stage: Option<&str>) -> bool {
    matches!(stage, Some("tested" | "surveyed"))
}

impl Watching {
    fn get(&self, path: &str) -> reqwest::RequestBuilder {
        self.http
            .get(format!("{}{path}", self.base_url))
            .bearer_auth(&self.admin_token)
    }

    /// Runs the coordinator, the watchers and the overview's follower until
    /// `stop` turns true; `may_pick` says whether the load still goes on
    /// (after it, no new session is picked).
    pub async fn run(self: Arc<Self>, stop: watch::Receiver<bool>, may_pick: impl Fn() -> bool) {
        let (current_tx, current_rx) = watch::channel::<Option<String>>(None);
        let (over_tx, over_rx) = mpsc::unbounded_channel::<String>();
        let mut tasks = Vec::new();
        for _ in 0..self.watch.watchers {
            let (me, current, over, stop) = (self.clone(), current_rx.clone(), over_tx.clone(), stop.clone());
            tasks.push(tokio::spawn(me.watcher(current, over, stop)));
        }
        tasks.push(tokio::spawn(self.clone().overview(stop.clone())));
        drop(over_tx);
        self.coordinate(current_tx, over_rx, stop, may_pick).await;
        for task in tasks {
            let _ = task.await;
        }
    }

    /// Picks the session to watch, and the next when it is over.
    async fn coordinate(
        &self,
        current: watch::Sender<Option<String>>,
        mut over: mpsc::UnboundedReceiver<String>,
        mut stop: watch::Receiver<bool>,
        may_pick: impl Fn() -> bool,
    ) {
        let mut picked = HashSet::new();
        let mut tick = tokio::time::interval(TICK);
        let mut need_new = true;
        loop {
            tokio::select! {
                _ = stop.changed() => return,
                Some(session) = over.recv() => {
                    need_new |= self.watch.session().as_deref() == Some(&*session);
                }
                _ = tick.tick() => need_new |= self.watch.stalled(Instant::now()),
            }
            if !need_new || !may_pick() {
                continue;
            }
            match self.pick(&picked).await {
                Ok(Some(session)) => {
                    self.watch.switch_to(&session, Instant::now());
                    picked.insert(session.clone());
                    let _ = current.send(Some(session));
                    need_new = false;
                }
                // None playing yet: the next tick looks again.
                Ok(None) => {}
                Err(e) => self.watch.stream_error(format!("overview: {e:#}")),
            }
        }
    }

    /// The newest session of the overview's `playing_now` that is being
    /// played and was not watched before.
    async fn pick(&self, picked: &HashSet<String>) -> anyhow::Result<Option<String>> {
        let overview = self
            .get("/admin/api/overview")
            .timeout(Duration::from_secs(30))
            .send()
            .await?
            .error_for_status()?
            .bytes()
            .await?;
        let overview: Value = serde_json::from_slice(&overview)?;
        let playing = overview["playing_now"]
            .as_array()
            .context("the overview has no `playing_now`")?;
        Ok(playing
            .iter()
            .filter(|s| s["playing"].as_bool() == Some(true) && !finished(s["stage"].as_str()))
            .filter_map(|s| s["session_id"].as_str())
            .find(|id| !picked.contains(*id))
            .map(str::to_owned))
    }

    /// One viewer: follows the watched session, moves with it.
    async fn watcher(
        self: Arc<Self>,
        mut current: watch::Receiver<Option<String>>,
        over: mpsc::UnboundedSender<String>,
        mut stop: watch::Receiver<bool>,
    ) {
        loop {
            let session = current.borrow_and_update().clone();
            if let Some(session) = session {
                tokio::select! {
                    _ = stop.changed() => return,
                    _ = current.changed() => continue,
                    followed = self.follow(&session) => {
                        if let Err(e) = followed {
                            self.watch.stream_error(format!("session {session}: {e:#}"));
                        }
                        let _ = over.send(session);
                    }
                }
            }
            // Over (or none yet): wait for the next.
            tokio::select! {
                _ = stop.changed() => return,
                changed = current.changed() => if changed.is_err() { return },
            }
        }
    }

    /// Follows `session` until it is over (or its stream ends).
    async fn follow(&self, session: &str) -> anyhow::Result<()> {
        let mut response = self
            .get(&format!("/admin/api/sessions/{session}/live"))
            .send()
            .await?
            .error_for_status()?;
        let mut parser = SseParser::default();
        let mut messages = Vec::new();
        while let Some(chunk) = response.chunk().await? {
            parser.push(&chunk, &mut messages);
            for message in messages.drain(..) {
                let stage = match message.event.as_str() {
                    "gone" => return Ok(()),
                    "log" => {
                        let log: Value = serde_json::from_str(&message.data).context("a `log`")?;
                        self.watch.log_messages.fetch_add(1, Ordering::Relaxed);
                        log["stage"].as_str().map(str::to_owned)
                    }
                    "batch" => {
                        let batch: Value = serde_json::from_str(&message.data).context("a `batch`")?;
                        let seq = batch["seq"].as_u64().context("a `batch` without `seq`")?;
                        self.watch.batch_seen(session, seq, Instant::now());
                        batch["stage"].as_str().map(str::to_owned)
                    }
                    other => anyhow::bail!("an unexpected event `{other}`"),
                };
                if finished(stage.as_deref()) {
                    return Ok(());
                }
            }
        }
        Ok(())
    }

    /// The overview's follower: every `overview` parsed, until `stop`; a
    /// stream that fails is opened again after a second.
    async fn overview(self: Arc<Self>, mut stop: watch::Receiver<bool>) {
        loop {
            tokio::select! {
                _ = stop.changed() => return,
                followed = self.follow_overview() => {
                    if let Err(e) = followed {
                        self.watch.stream_error(format!("overview/live: {e:#}"));
                    }
                }
            }
            tokio::select! {
                _ = stop.changed() => return,
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
            }
        }
    }

    async fn follow_overview(&self) -> anyhow::Result<()> {
        let mut response = self
            .get("/admin/api/overview/live")
            .send()
            .await?
            .error_for_status()?;
        let mut parser = SseParser::default();
        let mut messages = Vec::new();
        while let Some(chunk) = response.chunk().await? {
            parser.push(&chunk, &mut messages);
            for message in messages.drain(..) {
                anyhow::ensure!(
                    message.event == "overview",
                    "an unexpected event `{}`",
                    message.event
                );
                let overview: Value = serde_json::from_str(&message.data).context("an `overview`")?;
                anyhow::ensure!(
                    overview["playing_now"].is_array(),
                    "an `overview` without `playing_now`"
                );
                self.watch.overview_messages.fetch_add(1, Ordering::Relaxed);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(event: &str, data: &str) -> SseMessage {
        SseMessage {
            event: event.to_owned(),
            data: data.to_owned(),
        }
    }

    /// A stream as axum writes it, with what the parser must also take.
    const STREAM: &str = "event: log\ndata: {\"stage\":\"training\",\"events\":[]}\n\n\
        :\n\n\
        event: batch\r\ndata: {\"seq\":0,\"stage\":\"training\"}\r\n\r\n\
        event:batch\rdata:{\"seq\":1,\rdata: \"stage\":\"tested\"}\r\r\
        : keep-alive\n\
        event: gone\nid: 7\nretry: 100\ndata: {}\n\n\
        data: plain, é\ndata\n\n\
        event: no-data\n\n\
        event: cut off";

    fn expected() -> Vec<SseMessage> {
        vec![
            message("log", "{\"stage\":\"training\",\"events\":[]}"),
            message("batch", "{\"seq\":0,\"stage\":\"training\"}"),
            message("batch", "{\"seq\":1,\n\"stage\":\"tested\"}"),
            message("gone", "{}"),
            message("message", "plain, é\n"),
        ]
    }

    #[test]
    fn messages_are_read_whole_and_comments_skipped() {
        let mut parser = SseParser::default();
        let mut out = Vec::new();
        parser.push(STREAM.as_bytes(), &mut out);
        assert_eq!(out, expected());
        assert_eq!(parser.comments, 2);
        // The last message is not over yet: its blank line completes it.
        parser.push(b"\ndata: now\n\n", &mut out);
        assert_eq!(out.last(), Some(&message("cut off", "now")));
    }

    #[test]
    fn a_message_split_anywhere_is_read_the_same() {
        let bytes = STREAM.as_bytes();
        for cut in 0..=bytes.len() {
            let mut parser = SseParser::default();
            let mut out = Vec::new();
            parser.push(&bytes[..cut], &mut out);
            parser.push(&bytes[cut..], &mut out);
            assert_eq!(out, expected(), "cut at {cut}");
        }
        // And byte by byte.
        let mut parser = SseParser::default();
        let mut out = Vec::new();
        for byte in bytes {
            parser.push(std::slice::from_ref(byte), &mut out);
        }
        assert_eq!(out, expected());
        assert_eq!(parser.comments, 2);
    }

    #[test]
    fn lag_runs_from_the_bots_200_to_the_watchers_parse() {
        let watch = Watch::new(2);
        let t0 = Instant::now();
        let ms = |n: u64| t0 + Duration::from_millis(n);
        // Before a session is watched, nothing is noted.
        watch.acknowledged("a", 0, ms(0));
        watch.switch_to("a", ms(0));
        watch.acknowledged("b", 0, ms(1));
        watch.acknowledged("a", 0, ms(10));
        watch.batch_seen("a", 0, ms(14));
        watch.batch_seen("a", 0, ms(30));
        // A watcher faster than the bot's answer: 0 ms, counted apart.
        watch.batch_seen("a", 1, ms(40));
        watch.acknowledged("a", 1, ms(41));
        // A straggler of another session, and one never acknowledged.
        watch.batch_seen("b", 0, ms(50));
        watch.batch_seen("a", 2, ms(60));
        let report = watch.report();
        assert_eq!(report.watchers, 2);
        assert_eq!(report.sessions_watched, 1);
        assert_eq!(report.batch_messages, 5);
        assert_eq!(report.lag_ms.count, 3);
        assert_eq!(report.seen_before_ack, 1);
        assert_eq!(report.unmatched_batches, 2);
        assert!((report.lag_ms.max - 20.0).abs() < 0.1, "{:?}", report.lag_ms);
        assert!(report.lag_ms.p50 < 4.01, "{:?}", report.lag_ms);
        // The next session starts afresh; what was early stays unmatched.
        watch.switch_to("b", ms(70));
        watch.acknowledged("a", 2, ms(71));
        watch.acknowledged("b", 5, ms(80));
        watch.batch_seen("b", 5, ms(81));
        let report = watch.report();
        assert_eq!(report.sessions_watched, 2);
        assert_eq!((report.lag_ms.count, report.unmatched_batches), (4, 2));
    }

    #[test]
    fn a_watched_session_stalls_without_batches() {
        let watch = Watch::new(1);
        let t0 = Instant::now();
        assert!(!watch.stalled(t0 + STALLED_AFTER), "nothing watched");
        watch.switch_to("a", t0);
        assert!(!watch.stalled(t0 + STALLED_AFTER / 2));
        watch.batch_seen("a", 0, t0 + STALLED_AFTER / 2);
        assert!(!watch.stalled(t0 + STALLED_AFTER));
        assert!(watch.stalled(t0 + STALLED_AFTER * 2));
        assert!(finished(Some("tested")) && finished(Some("surveyed")));
        assert!(!finished(Some("training")) && !finished(None));
    }
}
