//! `sophie-loadtest`: many bot participants at once against a study server
//! on loopback, each playing real sessions through the JSON API (consent,
//! then batches of events every `interval_ms`), replayed and stored like any
//! other. Bounded in participants and time. It reports batch latency, the
//! offered and stored event rates, and a check of the database against what
//! the bots were told: every batch answered 200 is stored, once.
//!
//! Without `--url` it starts its own `sophie serve` on a fresh database
//! (`api_client::served`), so that it can also kill it with SIGKILL mid-run
//! and start it again (`--kill-after`), compare with raw SQLite inserts of the
//! same rows (`--raw`), and stream `events.csv` while watching the server's
//! memory (`--export`).
//!
//! The bots are `api_client`'s players ([`api_client::Player`] with
//! [`RetryPolicy::THROUGH_OUTAGES`]), the same code as `sophie simulate
//! --into`; this crate adds their pacing, the tallies and the checks.
//!
//! **Which server binary.** The server is the real `sophie` executable, a
//! binary of another package (`sophie-server`), which cargo neither builds
//! for this one nor names (`CARGO_BIN_EXE_sophie` exists only in the server's
//! own tests). So, unless `--server-bin PATH` names one, the load test first
//! runs `cargo build -p sophie-server --bin sophie` in the profile it was
//! built in ([`api_client::served::build_binary`]: a second when nothing
//! changed) and runs `target/<profile>/sophie`: `cargo run --release -p
//! sophie-loadtest` always measures the server of the working tree, never a
//! stale binary. The tests in `loadtest/tests/` build it the same way, once.
//! The check of the database reads it with the server's own `Store` (this
//! crate depends on `sophie-server` as a library for that and for the
//! content hash of a batch); the raw baseline (`raw.rs`) is the one SQL here.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use api_client::player::{Delivery, Request};
use api_client::served::{Output, Served};
use api_client::{ApiClient, ClientError, Observer, PlayOptions, Player, RetryPolicy};
use hdrhistogram::Histogram;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use shared::api::{BatchAccepted, SessionCreated};
use shared::simulate::{StopRule, Teacher};
use sophie_server::domain::sha256_hex;
use sophie_server::store::Store;

pub mod raw;

#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Bot participants at once.
    #[arg(long, default_value_t = 200)]
    pub participants: usize,
    /// Seconds over which the bots arrive, one after another (not measured).
    #[arg(long, default_value_t = 5.0)]
    pub ramp: f64,
    /// Seconds of steady load after the ramp, measured (each bot then finishes its last batch).
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Events per batch.
    #[arg(long, default_value_t = 25)]
    pub batch: usize,
    /// Milliseconds between a bot's batches (0: as fast as the server answers).
    #[arg(long, default_value_t = 500)]
    pub interval_ms: u64,
    /// Stop starting batches once this many events are stored in all.
    #[arg(long)]
    pub until_events: Option<u64>,
    /// A running server to test; without it, one is started on a fresh database.
    #[arg(long)]
    pub url: Option<String>,
    /// The database of the started server [default: a temporary file, deleted after].
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Kill the started server with SIGKILL after this many seconds, and start it again.
    #[arg(long)]
    pub kill_after: Option<f64>,
    /// Also insert the stored event rows straight into SQLite, in transactions of `batch` rows.
    #[arg(long)]
    pub raw: bool,
    /// After the load, stream events.csv and report its time and the server's memory.
    #[arg(long)]
    pub export: bool,
    /// Who teaches the bots' agents.
    #[arg(long, default_value = "noisy")]
    pub teacher: Teacher,
    /// Seed of the bots' teachers and timing.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Start the server without choice verification (a rehearsal's setting), to
    /// measure what verification costs against a run without this flag.
    #[arg(long)]
    pub unverified: bool,
    /// The `sophie` executable to start [default: built by cargo first, in
    /// this tool's profile: `target/<profile>/sophie`].
    #[arg(long)]
    pub server_bin: Option<PathBuf>,
}

/// What a run measured and checked.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub participants: usize,
    pub batch: usize,
    pub interval_ms: u64,
    /// Events per second the bots offer while all are sending (participants x batch / interval).
    pub offered_events_per_s: Option<f64>,
    /// The measured window: from the end of the ramp to the last batch sent.
    pub sending_seconds: f64,
    pub sessions: u64,
    pub batches_acknowledged: u64,
    pub events_acknowledged: u64,
    /// Events of batches sent in the window, stored per second of the window.
    pub stored_events_per_s: f64,
    /// Answers `duplicate: true`: a batch stored before, whose answer the bot never got.
    pub duplicates_answered: u64,
    /// Requests that failed (connection refused or reset, 5xx, 429) and were sent again.
    pub retries: u64,
    /// Answers that a bot cannot retry (4xx other than 429): a bug, and the run fails.
    pub errors: u64,
    pub first_error: Option<String>,
    /// Batches sent in the window (the steady state).
    pub latency_ms: Latency,
    /// Every batch, the ramp included.
    pub latency_all_ms: Latency,
    /// `--kill-after`: when the server was killed and how long it was gone.
    pub kill: Option<Kill>,
    /// The check of the database against the bots' acknowledgements.
    pub verified: Option<Verification>,
    pub raw: Option<raw::RawInsert>,
    /// Stored events per second over raw SQLite rows per second, same batch size.
    pub ingest_to_raw: Option<f64>,
    pub export: Option<ExportCheck>,
}

/// Batch round trips that were answered 200.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Latency {
    pub count: u64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Kill {
    pub at_seconds: f64,
    pub restarted_after_ms: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Verification {
    pub sessions_checked: u64,
    /// Acknowledged batches missing from the database, or stored with other content.
    pub lost_batches: u64,
    /// Sessions whose stored events are not exactly their acknowledged batches' events.
    pub mismatched_sessions: u64,
    pub first_problem: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExportCheck {
    pub rows: u64,
    pub bytes: u64,
    pub seconds: f64,
    /// The server's resident memory before the export, and its peak after (MiB).
    pub rss_before_mib: Option<f64>,
    pub peak_after_mib: Option<f64>,
}

impl Report {
    /// Whether every check passed.
    pub fn passed(&self) -> bool {
        self.errors == 0
            && self
                .verified
                .as_ref()
                .is_none_or(|v| v.lost_batches == 0 && v.mismatched_sessions == 0)
    }
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    // One thread is plenty for the bots (they wait, mostly), and leaves the
    // other core to the server on a two-core machine.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let report = runtime.block_on(load(args))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
    }
    if !report.passed() {
        bail!("the load test found problems (see the report)");
    }
    Ok(())
}

/// Runs the load (and the checks asked for) and returns the report.
pub async fn load(args: &Args) -> anyhow::Result<Report> {
    if args.participants == 0 || args.batch == 0 {
        bail!("--participants and --batch must be at least 1");
    }
    if args.url.is_some() && (args.kill_after.is_some() || args.raw || args.db.is_some()) {
        bail!("--kill-after, --raw and --db need the server this command starts (no --url)");
    }
    let temp = tempfile::tempdir()?;
    let db = args.db.clone().unwrap_or_else(|| temp.path().join("loadtest.db"));
    let admin_token = sha256_hex(format!("loadtest-{}", std::process::id()).as_bytes());
    let mut server = match &args.url {
        Some(_) => None,
        None => {
            let exe = match &args.server_bin {
                Some(exe) => exe.clone(),
                None => server_binary()?,
            };
            let own = OwnServer {
                exe,
                db: db.clone(),
                admin_token: admin_token.clone(),
                verify_choices: !args.unverified,
            };
            let served = own.start(None)?;
            Some((own, served))
        }
    };
    let base = match (&args.url, &server) {
        (Some(url), _) => url.trim_end_matches('/').to_owned(),
        (None, Some((_, served))) => served.url().to_owned(),
        (None, None) => unreachable!("a server was started"),
    };
    let shared = Arc::new(Shared::new(args));
    let http = reqwest::Client::builder()
        .pool_max_idle_per_host(args.participants)
        .timeout(Duration::from_secs(30))
        .build()?;
    let client = ApiClient::with_http(&base, http);
    let bots: Vec<_> = (0..args.participants)
        .map(|i| {
            let seed = args.seed.wrapping_mul(1_000_003).wrapping_add(i as u64);
            let options = PlayOptions {
                batch_size: args.batch,
                interval: Duration::from_millis(args.interval_ms),
                retry: RetryPolicy::THROUGH_OUTAGES,
                seed,
            };
            let bot = Bot {
                arrives_after: Duration::from_secs_f64(args.ramp * i as f64 / args.participants as f64),
                player: Player::new(client.clone(), options),
                shared: shared.clone(),
                rng: ChaCha8Rng::seed_from_u64(seed),
            };
            tokio::spawn(bot.run())
        })
        .collect();
    let kill = match (args.kill_after, server.as_mut()) {
        (Some(after), Some((own, served))) => {
            tokio::time::sleep(Duration::from_secs_f64(after)).await;
            served.kill()?;
            let down = Instant::now();
            *served = own.start(Some(served.port()))?;
            Some(Kill {
                at_seconds: after,
                restarted_after_ms: down.elapsed().as_secs_f64() * 1000.0,
            })
        }
        _ => None,
    };
    for bot in bots {
        bot.await.context("a bot panicked")?;
    }
    let sending_seconds = shared.window();
    let sessions = std::mem::take(&mut *lock(&shared.sessions));
    let latency = lock(&shared.latency).clone();
    let latency_all = lock(&shared.latency_all).clone();
    let verified = match &server {
        Some(_) => Some(verify(&db, &sessions).await?),
        None => None,
    };
    let export = match args.export {
        true => Some(export_check(&client, &admin_token, server.as_ref().map(|(_, s)| s)).await?),
        false => None,
    };
    drop(server);
    let events_acknowledged = shared.events.load(Ordering::Relaxed);
    let stored_events_per_s = shared.steady_events.load(Ordering::Relaxed) as f64 / sending_seconds.max(1e-9);
    let raw = match args.raw {
        true => Some(raw::insert_rows(&db, args.batch, 200_000).await?),
        false => None,
    };
    Ok(Report {
        participants: args.participants,
        batch: args.batch,
        interval_ms: args.interval_ms,
        offered_events_per_s: (args.interval_ms > 0)
            .then(|| args.participants as f64 * args.batch as f64 * 1000.0 / args.interval_ms as f64),
        sending_seconds,
        sessions: sessions.len() as u64,
        batches_acknowledged: shared.batches.load(Ordering::Relaxed),
        events_acknowledged,
        stored_events_per_s,
        duplicates_answered: shared.duplicates.load(Ordering::Relaxed),
        retries: shared.retries.load(Ordering::Relaxed),
        errors: shared.errors.load(Ordering::Relaxed),
        first_error: lock(&shared.first_error).clone(),
        latency_ms: summarize(&latency),
        latency_all_ms: summarize(&latency_all),
        kill,
        verified,
        ingest_to_raw: raw.as_ref().map(|r| stored_events_per_s / r.rows_per_s),
        raw,
        export,
    })
}

/// The workspace this tool was built in.
fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("loadtest/ is in the workspace")
        .to_owned()
}

/// `sophie`, built by cargo in this tool's profile (see the crate's documentation).
pub fn server_binary() -> anyhow::Result<PathBuf> {
    let release = !cfg!(debug_assertions);
    let exe = api_client::served::build_binary(&workspace_root(), release)
        .context("building the server (or name one with --server-bin)")?;
    Ok(exe)
}

/// How this tool starts its `sophie serve`: on `db`, rate limits off, a
/// rehearsal (the bots play faster than real time).
struct OwnServer {
    exe: PathBuf,
    db: PathBuf,
    admin_token: String,
    verify_choices: bool,
}

impl OwnServer {
    /// Starts it on `port` (or a free one); after a kill the old process's
    /// port may take a moment to be free again.
    fn start(&self, port: Option<u16>) -> anyhow::Result<Served> {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let served = Served::command(&self.exe, &self.db)
                .port(port.unwrap_or(0))
                .args(["--admin-token", &self.admin_token])
                .env("SOPHIE_RATE_LIMITS", "false")
                .env("SOPHIE_REHEARSAL", "true")
                .env(
                    "SOPHIE_VERIFY_CHOICES",
                    if self.verify_choices { "true" } else { "false" },
                )
                .env("SOPHIE_LOG", "warn")
                .stderr(Output::Inherit)
                .start();
            match served {
                Ok(served) => return Ok(served),
                Err(e) if Instant::now() > deadline => {
                    return Err(e).with_context(|| format!("starting {}", self.exe.display()));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(100)),
            }
        }
    }
}

fn summarize(h: &Histogram<u64>) -> Latency {
    // Recorded in microseconds.
    let ms = |us: u64| us as f64 / 1000.0;
    Latency {
        count: h.len(),
        p50: ms(h.value_at_quantile(0.50)),
        p90: ms(h.value_at_quantile(0.90)),
        p99: ms(h.value_at_quantile(0.99)),
        max: ms(h.max()),
    }
}

/// What the bots share: the plan and the tallies.
struct Shared {
    teacher: Teacher,
    steady_from: Instant,
    sending_until: Instant,
    until_events: Option<u64>,
    stop_sending: AtomicBool,
    last_send_started: Mutex<Option<Instant>>,
    batches: AtomicU64,
    events: AtomicU64,
    /// Events of batches sent in the measured window.
    steady_events: AtomicU64,
    duplicates: AtomicU64,
    retries: AtomicU64,
    errors: AtomicU64,
    first_error: Mutex<Option<String>>,
    latency: Mutex<Histogram<u64>>,
    latency_all: Mutex<Histogram<u64>>,
    /// Every session's acknowledged batches: seq -> (content hash, events).
    sessions: Mutex<HashMap<String, Vec<(String, u64)>>>,
}

impl Shared {
    fn new(args: &Args) -> Shared {
        Shared {
            teacher: args.teacher,
            steady_from: Instant::now() + Duration::from_secs_f64(args.ramp),
            sending_until: Instant::now() + Duration::from_secs_f64(args.ramp + args.duration),
            until_events: args.until_events,
            stop_sending: AtomicBool::new(false),
            last_send_started: Mutex::new(None),
            batches: AtomicU64::new(0),
            events: AtomicU64::new(0),
            steady_events: AtomicU64::new(0),
            duplicates: AtomicU64::new(0),
            retries: AtomicU64::new(0),
            errors: AtomicU64::new(0),
            first_error: Mutex::new(None),
            latency: Mutex::new(Histogram::new_with_bounds(1, 60_000_000, 3).expect("histogram bounds")),
            latency_all: Mutex::new(Histogram::new_with_bounds(1, 60_000_000, 3).expect("histogram bounds")),
            sessions: Mutex::new(HashMap::new()),
        }
    }

    fn may_send(&self) -> bool {
        !self.stop_sending.load(Ordering::Relaxed) && Instant::now() < self.sending_until
    }

    /// Whether a batch sent at `at` is in the measured window.
    fn steady(&self, at: Instant) -> bool {
        at >= self.steady_from && at < self.sending_until
    }

    /// From the end of the ramp to the last batch sent.
    fn window(&self) -> f64 {
        let last = *lock(&self.last_send_started);
        let end = last.map_or(self.sending_until, |l| l.min(self.sending_until));
        end.saturating_duration_since(self.steady_from).as_secs_f64()
    }

    fn error(&self, what: String) {
        self.errors.fetch_add(1, Ordering::Relaxed);
        lock(&self.first_error).get_or_insert(what);
    }
}

/// The bots' locks are held for a few instructions, never across an await.
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// One bot participant: sessions one after another while sending lasts.
struct Bot {
    arrives_after: Duration,
    player: Player,
    shared: Arc<Shared>,
    rng: ChaCha8Rng,
}

impl Bot {
    async fn run(mut self) {
        // Arrive in turn over the ramp, at a random point of one interval.
        let spread = self.player.options().interval.max(Duration::from_millis(1));
        tokio::time::sleep(self.arrives_after + spread.mul_f64(self.rng.random::<f64>())).await;
        while self.shared.may_send() {
            if !self.session().await {
                break;
            }
        }
    }

    /// One participant's session; false if the bot should stop.
    async fn session(&mut self) -> bool {
        let mut tally = Tally {
            shared: &self.shared,
            session_id: None,
            acknowledged: Vec::new(),
        };
        let result = self
            .player
            .play_session(self.shared.teacher, StopRule::default(), &mut tally)
            .await;
        let Tally {
            session_id,
            acknowledged,
            ..
        } = tally;
        let go_on = match result {
            Ok(_) => true,
            Err(e) => {
                self.shared.error(e.to_string());
                // A batch refused ends its session; a failed consent, the bot.
                matches!(e.request(), Some(Request::Batch(_)))
            }
        };
        if let Some(id) = session_id {
            lock(&self.shared.sessions).insert(id, acknowledged);
        }
        go_on
    }
}

/// One session's acknowledgements, and the run's tallies.
struct Tally<'a> {
    shared: &'a Shared,
    session_id: Option<String>,
    /// Per acknowledged batch, in order: its content hash and events stored.
    acknowledged: Vec<(String, u64)>,
}

impl Observer for Tally<'_> {
    fn consented(&mut self, created: &SessionCreated) {
        self.session_id = Some(created.session_id.clone());
    }

    fn may_send(&mut self, _seq: u64) -> bool {
        self.shared.may_send()
    }

    fn sending(&mut self, _seq: u64, at: Instant) {
        *lock(&self.shared.last_send_started) = Some(at);
    }

    fn retrying(&mut self, _request: Request, _error: &ClientError) {
        self.shared.retries.fetch_add(1, Ordering::Relaxed);
    }

    fn acknowledged(&mut self, events: &[shared::Event], answer: &BatchAccepted, delivery: &Delivery) {
        let shared = self.shared;
        let accepted = answer.accepted as u64;
        let micros = delivery.round_trip.as_micros() as u64;
        let _ = lock(&shared.latency_all).record(micros);
        if shared.steady(delivery.sent_at) {
            let _ = lock(&shared.latency).record(micros);
            shared.steady_events.fetch_add(accepted, Ordering::Relaxed);
        }
        if answer.duplicate {
            shared.duplicates.fetch_add(1, Ordering::Relaxed);
        }
        shared.batches.fetch_add(1, Ordering::Relaxed);
        let total = shared.events.fetch_add(accepted, Ordering::Relaxed) + accepted;
        if shared.until_events.is_some_and(|n| total >= n) {
            shared.stop_sending.store(true, Ordering::Relaxed);
        }
        self.acknowledged.push((content_hash(events), accepted));
    }
}

/// The content hash the server keeps for a batch (`ingest::batch::Batch`).
fn content_hash(events: &[shared::Event]) -> String {
    sophie_server::ingest::batch::Batch::new(events.to_vec()).hash
}

/// Checks the database against the acknowledgements: each acknowledged
/// batch is stored with its content, and a session's stored events are
/// exactly its acknowledged batches' events.
async fn verify(db: &Path, sessions: &HashMap<String, Vec<(String, u64)>>) -> anyhow::Result<Verification> {
    let store = Store::open(db).await?;
    let mut lost = 0;
    let mut mismatched = 0;
    let mut first_problem = None;
    for (id, acknowledged) in sessions {
        let id: sophie_server::domain::SessionId = id.parse()?;
        let stored = store.batch_records(&id).await?;
        let mut problem = None;
        for (seq, (hash, _)) in acknowledged.iter().enumerate() {
            match stored.get(seq) {
                Some(record) if record.seq == seq as i64 && &record.content_hash == hash => {}
                _ => {
                    lost += 1;
                    problem.get_or_insert(format!("session {id}: acknowledged batch {seq} is not stored"));
                }
            }
        }
        let expected: u64 = acknowledged.iter().map(|(_, n)| n).sum();
        let events = store.event_count(&id).await?;
        if stored.len() != acknowledged.len() || events != expected as i64 {
            mismatched += 1;
            problem.get_or_insert(format!(
                "session {id}: {} batches and {events} events stored, {} batches and {expected} events acknowledged",
                stored.len(),
                acknowledged.len()
            ));
        }
        if first_problem.is_none() {
            first_problem = problem;
        }
    }
    store.close().await;
    Ok(Verification {
        sessions_checked: sessions.len() as u64,
        lost_batches: lost,
        mismatched_sessions: mismatched,
        first_problem,
    })
}

async fn export_check(
    client: &ApiClient,
    admin_token: &str,
    server: Option<&Served>,
) -> anyhow::Result<ExportCheck> {
    let memory = |s: Option<&Served>, field: &str| s.and_then(|s| proc_status_mib(s.pid(), field));
    let rss_before_mib = memory(server, "VmRSS");
    if let Some(s) = server {
        // Resets the peak (VmHWM) to the current size, so that the peak
        // after is the export's (Linux; ignored where unsupported).
        let _ = std::fs::write(format!("/proc/{}/clear_refs", s.pid()), "5");
    }
    let began = Instant::now();
    let mut response = client
        .http()
        .get(client.url("/admin/export/events.csv"))
        .bearer_auth(admin_token)
        .timeout(Duration::from_secs(600))
        .send()
        .await?
        .error_for_status()?;
    let mut bytes = 0u64;
    let mut lines = 0u64;
    while let Some(chunk) = response.chunk().await? {
        bytes += chunk.len() as u64;
        lines += chunk.iter().filter(|&&b| b == b'\n').count() as u64;
    }
    Ok(ExportCheck {
        rows: lines.saturating_sub(1),
        bytes,
        seconds: began.elapsed().as_secs_f64(),
        rss_before_mib,
        peak_after_mib: memory(server, "VmHWM"),
    })
}

/// A field of `/proc/<pid>/status` in MiB (Linux).
fn proc_status_mib(pid: u32, field: &str) -> Option<f64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with(&format!("{field}:")))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn print_table(r: &Report) {
    println!("participants           {}", r.participants);
    println!("batch / interval       {} events / {} ms", r.batch, r.interval_ms);
    if let Some(offered) = r.offered_events_per_s {
        println!("offered                {offered:.0} events/s");
    }
    println!(
        "measured window        {:.1} s (after the ramp)",
        r.sending_seconds
    );
    println!("sessions               {}", r.sessions);
    println!("batches acknowledged   {}", r.batches_acknowledged);
    println!("events acknowledged    {}", r.events_acknowledged);
    println!("stored                 {:.0} events/s", r.stored_events_per_s);
    for (name, l) in [
        ("batch latency (ms)", &r.latency_ms),
        ("  with the ramp", &r.latency_all_ms),
    ] {
        println!(
            "{name:<22} p50 {:.2}  p90 {:.2}  p99 {:.2}  max {:.2}  (n = {})",
            l.p50, l.p90, l.p99, l.max, l.count
        );
    }
    println!("retries                {}", r.retries);
    println!("duplicates answered    {}", r.duplicates_answered);
    println!("errors                 {}", r.errors);
    if let Some(e) = &r.first_error {
        println!("first error            {e}");
    }
    if let Some(k) = &r.kill {
        println!(
            "killed (SIGKILL)       at {:.1} s, serving again after {:.0} ms",
            k.at_seconds, k.restarted_after_ms
        );
    }
    if let Some(v) = &r.verified {
        println!(
            "verified               {} sessions: {} acknowledged batches lost, {} sessions mismatched",
            v.sessions_checked, v.lost_batches, v.mismatched_sessions
        );
        if let Some(p) = &v.first_problem {
            println!("first problem          {p}");
        }
    }
    if let (Some(raw), Some(ratio)) = (&r.raw, r.ingest_to_raw) {
        println!(
            "raw SQLite             {:.0} rows/s ({} rows in {}-row transactions); stored/raw = {ratio:.2}",
            raw.rows_per_s, raw.rows, raw.rows_per_transaction
        );
    }
    if let Some(e) = &r.export {
        println!(
            "events.csv             {} rows, {:.1} MiB in {:.2} s",
            e.rows,
            e.bytes as f64 / 1048576.0,
            e.seconds
        );
        if let (Some(before), Some(peak)) = (e.rss_before_mib, e.peak_after_mib) {
            println!("server memory          {before:.1} MiB before, peak {peak:.1} MiB after");
        }
    }
}
