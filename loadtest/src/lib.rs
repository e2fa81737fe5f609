//! `sophie-loadtest`: many bot participants at once against a study server
//! on loopback, each playing real sessions through the JSON API (consent,
//! then batches of events every `interval_ms`), replayed and stored like any
//! other. Bounded in participants and time. It reports batch latency, the
//! offered and stored event rates, and a check of the database against what
//! the bots were told: every batch answered 200 is stored, once.
//!
//! Without `--url` it starts its own `sophie serve` on a fresh database
//! (`api_client::served`), so that it can also kill it with SIGKILL mid-run
//! and start it again (`--kill-after`), compare with raw inserts of the same
//! rows into the same database, SQLite or PostgreSQL (`--raw`), and stream
//! `events.csv` while watching the server's memory (`--export`).
//!
//! **Several processes.** A study on PostgreSQL may be served by several
//! `sophie serve` processes at once: `--processes N` starts N on the same
//! `--db` (a `postgres://` URL; an SQLite file is served by one process, so
//! more than one on a file is refused), and `--url` may name several running
//! ones (repeated, or separated by commas). Participant i plays every session
//! at target i mod N ([`target_of`]); with `--retry-elsewhere` a request
//! that gets no answer or a 5xx goes to the next target instead, as a load
//! balancer sends it on when a process dies, and the session stays where it
//! was answered. The report gives each target's part ([`TargetReport`])
//! beside the totals; the check of the database runs once, for every
//! target's acknowledgements (the processes share the database), and the
//! export is the first target's. `--kill-after` kills the first process
//! only: the others keep serving while it starts again.
//!
//! **Watchers.** `--watchers N` adds admin viewers to the load: N follow one
//! live session (`/admin/api/sessions/{id}/live`, server-sent events), the
//! same one, picked from the overview and replaced when it is over, and one
//! follows `/admin/api/overview/live`; each parses every message. The report
//! gives what they received and how far behind the bots' 200s they parsed
//! each batch ([`watchers`]), beside the batch latency with them watching.
//!
//! The bots are `api_client`'s players ([`api_client::Player`] with
//! [`RetryPolicy::THROUGH_OUTAGES`]), the same code as `sophie simulate
//! --into`; this crate adds their pacing, the tallies and the checks. With
//! `--retry-elsewhere` a bot's player holds every target, from its home on
//! ([`api_client::Player::with_failover`]).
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
//! The check of the database reads it, SQLite or PostgreSQL, with the
//! server's own `Store` (this crate depends on `sophie-server` as a library
//! for that, for `--db` as the server reads it and for the content hash of a
//! batch); the raw baselines (`raw.rs`, `raw/postgres.rs`) are the only SQL here.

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
use sophie_server::config::StudyDb;
use sophie_server::domain::sha256_hex;
use sophie_server::store::Store;

pub mod raw;
pub mod watchers;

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
    /// Repeat it, or separate URLs by commas, for several processes of one
    /// study: participant i plays at the (i mod N)-th.
    #[arg(long, value_delimiter = ',')]
    pub url: Vec<String>,
    /// How many `sophie serve` processes to start, all on `--db`. More than
    /// one needs a database they share (a `postgres://` URL): an SQLite file
    /// is served by one process.
    #[arg(long, default_value_t = 1)]
    pub processes: usize,
    /// The database of the started servers, passed to `sophie serve --db` as
    /// given: an SQLite file or a `postgres://` URL [default: a temporary
    /// SQLite file, deleted after].
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Kill the started server (the first one, with several) with SIGKILL
    /// after this many seconds, and start it again.
    #[arg(long)]
    pub kill_after: Option<f64>,
    /// Send a request (a consent, a batch) that got no answer or a 5xx to the
    /// next target, as a load balancer does when a process dies (without it:
    /// to the same one, until it answers); the session's next batches stay
    /// where it was answered.
    #[arg(long)]
    pub retry_elsewhere: bool,
    /// Also insert the stored event rows straight into the database, in
    /// transactions of `batch` rows: into a fresh SQLite file beside an SQLite
    /// `--db`; on PostgreSQL, into a table like `events` in the same database
    /// (dropped after), with `UNNEST` and with `VALUES`, on one connection and
    /// on `--raw-connections`.
    #[arg(long)]
    pub raw: bool,
    /// With `--raw` on PostgreSQL: the connections inserting at once in the
    /// parallel runs, each every N-th transaction [default: 4].
    #[arg(long)]
    pub raw_connections: Option<usize>,
    /// After the load, stream events.csv (from the first target) and report its
    /// time and the server's memory.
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
    /// Admin viewers during the load: N follow one live session (the same
    /// one; the next when it is over), one more the live overview
    /// (`watchers.rs`).
    #[arg(long, default_value_t = 0)]
    pub watchers: usize,
    /// The admin token of the `--url` servers (for `--watchers`, `--export`);
    /// the servers this command starts are given it [default: a fresh one].
    #[arg(long)]
    pub admin_token: Option<String>,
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
    /// `--raw` on PostgreSQL: the same rows into a table like `events`.
    #[serde(default)]
    pub raw_postgres: Option<raw::postgres::RawPgInsert>,
    /// Stored events per second over the best raw PostgreSQL rows per second
    /// (of both statements, one connection or several), same batch size.
    #[serde(default)]
    pub ingest_to_raw_postgres: Option<f64>,
    pub export: Option<ExportCheck>,
    /// Each target's part, in the order given (one entry with one target).
    #[serde(default)]
    pub targets: Vec<TargetReport>,
    /// `--watchers`: what the admin viewers saw, and how far behind the bots.
    #[serde(default)]
    pub watch: Option<watchers::WatchReport>,
}

/// One target's part of a run: the participants it was given, and what it
/// answered (with `--retry-elsewhere`, also batches of others' participants).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TargetReport {
    pub url: String,
    /// Bot participants whose sessions start here ([`target_of`]).
    pub participants: usize,
    pub batches_acknowledged: u64,
    pub events_acknowledged: u64,
    /// Its requests that failed and were sent again (here or, with
    /// `--retry-elsewhere`, for a batch, to the next target).
    pub retries: u64,
    /// Requests it refused in a way a bot cannot retry.
    pub errors: u64,
    /// Batches sent in the window that it answered.
    pub latency_ms: Latency,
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
    /// The process killed (the first target); any others kept serving.
    #[serde(default)]
    pub url: String,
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
            && self.watch.as_ref().is_none_or(|w| w.stream_errors == 0)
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

/// Refuses what cannot run, before anything starts.
pub fn check_args(args: &Args) -> anyhow::Result<()> {
    if args.participants == 0 || args.batch == 0 {
        bail!("--participants and --batch must be at least 1");
    }
    if !args.url.is_empty() && (args.kill_after.is_some() || args.raw || args.db.is_some()) {
        bail!("--kill-after, --raw and --db need the server this command starts (no --url)");
    }
    if args.url.iter().any(|url| url.trim().is_empty()) {
        bail!("an empty --url (URLs are separated by commas, or --url is repeated)");
    }
    if args.processes == 0 {
        bail!("--processes must be at least 1");
    }
    if !args.url.is_empty() && args.watchers > 0 && args.admin_token.is_none() {
        bail!("--watchers with --url needs the servers' --admin-token");
    }
    if !args.url.is_empty() && args.processes != 1 {
        bail!("--processes starts servers; with --url, name each process's URL instead");
    }
    let shared_db = match &args.db {
        Some(db) => study_db(db)?.shared_by_processes(),
        None => false,
    };
    if args.processes > 1 && !shared_db {
        let db = match &args.db {
            Some(file) => format!("--db {}", file.display()),
            None => "the default temporary file".to_owned(),
        };
        bail!(
            "--processes {} needs a database the processes share (--db postgres://...): \
             SQLite ({db}) is served by one process",
            args.processes
        );
    }
    if let Some(connections) = args.raw_connections {
        if !args.raw || !shared_db {
            bail!("--raw-connections is for --raw on PostgreSQL (--db postgres://...)");
        }
        if connections < 2 {
            bail!("--raw-connections must be at least 2 (one connection is measured anyway)");
        }
    }
    Ok(())
}

/// `--db` as the server reads it: an SQLite file, or a PostgreSQL database
/// (`postgres://`, `postgresql://`) that several processes may share.
fn study_db(db: &Path) -> anyhow::Result<StudyDb> {
    match db.to_str() {
        Some(text) => text.parse().map_err(|e: String| anyhow::anyhow!("--db: {e}")),
        None => Ok(StudyDb::File(db.to_owned())),
    }
}

/// The target participant `participant` plays every session at, of
/// `targets`: round robin, so that each gets every N-th participant.
pub fn target_of(participant: usize, targets: usize) -> usize {
    participant % targets.max(1)
}

/// How many of `participants` each of `targets` gets ([`target_of`]).
fn participants_per_target(participants: usize, targets: usize) -> Vec<usize> {
    let mut per_target = vec![0; targets.max(1)];
    for participant in 0..participants {
        per_target[target_of(participant, targets)] += 1;
    }
    per_target
}

/// The most stored rows `--raw` inserts again.
const RAW_ROWS: u64 = 200_000;

/// Runs the load (and the checks asked for) and returns the report.
pub async fn load(args: &Args) -> anyhow::Result<Report> {
    check_args(args)?;
    let temp = tempfile::tempdir()?;
    // Passed to `sophie serve --db` as given; read by the check as the server reads it.
    let db = args.db.clone().unwrap_or_else(|| temp.path().join("loadtest.db"));
    let study = study_db(&db)?;
    let admin_token = match &args.admin_token {
        Some(token) => token.clone(),
        None => sha256_hex(format!("loadtest-{}", std::process::id()).as_bytes()),
    };
    let mut server = match args.url.is_empty() {
        false => None,
        true => {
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
            // One after another: each runs the migrations at its start.
            let served = (0..args.processes)
                .map(|_| own.start(None))
                .collect::<anyhow::Result<Vec<Served>>>()?;
            Some((own, served))
        }
    };
    let urls: Vec<String> = match &server {
        Some((_, served)) => served.iter().map(|s| s.url().to_owned()).collect(),
        None => args
            .url
            .iter()
            .map(|url| url.trim().trim_end_matches('/').to_owned())
            .collect(),
    };
    let shared = Arc::new(Shared::new(args, urls.clone()));
    let http = reqwest::Client::builder()
        .pool_max_idle_per_host(args.participants)
        .timeout(Duration::from_secs(30))
        .build()?;
    let clients: Arc<[ApiClient]> = urls
        .iter()
        .map(|url| ApiClient::with_http(url, http.clone()))
        .collect();
    let bots: Vec<_> = (0..args.participants)
        .map(|i| {
            let seed = args.seed.wrapping_mul(1_000_003).wrapping_add(i as u64);
            let options = PlayOptions {
                batch_size: args.batch,
                interval: Duration::from_millis(args.interval_ms),
                retry: RetryPolicy::THROUGH_OUTAGES,
                seed,
            };
            let home = target_of(i, clients.len());
            let player = match args.retry_elsewhere {
                // Every target, from its home on: the player moves on by itself.
                true => Player::with_failover(
                    (0..clients.len())
                        .map(|k| clients[(home + k) % clients.len()].clone())
                        .collect(),
                    options,
                ),
                false => Player::new(clients[home].clone(), options),
            };
            let bot = Bot {
                arrives_after: Duration::from_secs_f64(args.ramp * i as f64 / args.participants as f64),
                home,
                player,
                shared: shared.clone(),
                rng: ChaCha8Rng::seed_from_u64(seed),
            };
            tokio::spawn(bot.run())
        })
        .collect();
    // The viewers, at the first target (a session's stream is its server's).
    let (stop_watching, stopped) = tokio::sync::watch::channel(false);
    let watching = shared.watch.clone().map(|watch| {
        let watching = Arc::new(watchers::Watching {
            watch,
            http: reqwest::Client::builder()
                .connect_timeout(Duration::from_secs(30))
                .build()
                .expect("an HTTP client"),
            base_url: urls[0].clone(),
            admin_token: admin_token.clone(),
        });
        let load = shared.clone();
        tokio::spawn(watching.run(stopped, move || load.may_send()))
    });
    let kill = match (args.kill_after, server.as_mut()) {
        (Some(after), Some((own, served))) => {
            tokio::time::sleep(Duration::from_secs_f64(after)).await;
            // The first process only: any others keep serving meanwhile.
            let first = &mut served[0];
            first.kill()?;
            let down = Instant::now();
            let (own, port) = (own.clone(), first.port());
            // Off the bots' thread, which goes on meanwhile.
            *first = tokio::task::spawn_blocking(move || own.start(Some(port)))
                .await
                .context("restarting the server panicked")??;
            Some(Kill {
                at_seconds: after,
                restarted_after_ms: down.elapsed().as_secs_f64() * 1000.0,
                url: urls[0].clone(),
            })
        }
        _ => None,
    };
    for bot in bots {
        bot.await.context("a bot panicked")?;
    }
    let _ = stop_watching.send(true);
    if let Some(watching) = watching {
        watching.await.context("a watcher panicked")?;
    }
    let sending_seconds = shared.window();
    let sessions = std::mem::take(&mut *lock(&shared.sessions));
    let latency = lock(&shared.latency).clone();
    let latency_all = lock(&shared.latency_all).clone();
    // Once, for every target's sessions: the processes share the database.
    let verified = match &server {
        Some(_) => Some(verify(&study, &sessions).await?),
        None => None,
    };
    let export = match args.export {
        true => Some(
            export_check(
                &clients[0],
                &admin_token,
                server.as_ref().map(|(_, served)| &served[0]),
            )
            .await?,
        ),
        false => None,
    };
    drop(server);
    let events_acknowledged = shared.events.load(Ordering::Relaxed);
    let stored_events_per_s = shared.steady_events.load(Ordering::Relaxed) as f64 / sending_seconds.max(1e-9);
    let (raw, raw_postgres) = match (args.raw, &study) {
        (false, _) => (None, None),
        (true, StudyDb::File(_)) => (Some(raw::insert_rows(&db, args.batch, RAW_ROWS).await?), None),
        (true, StudyDb::Postgres(url)) => {
            let connections = args.raw_connections.unwrap_or(raw::postgres::DEFAULT_CONNECTIONS);
            let pg = raw::postgres::insert_rows(url, args.batch, RAW_ROWS, connections).await?;
            (None, Some(pg))
        }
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
        ingest_to_raw_postgres: raw_postgres
            .as_ref()
            .filter(|r| r.best_rows_per_s > 0.0)
            .map(|r| stored_events_per_s / r.best_rows_per_s),
        raw_postgres,
        export,
        targets: shared.target_reports(args.participants),
        watch: shared.watch.as_ref().map(|w| w.report()),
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

/// How this tool starts its `sophie serve` (each of them): on `db`, rate
/// limits off, a rehearsal (the bots play faster than real time).
#[derive(Clone)]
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
    /// The targets' URLs, and each one's part of the tallies above.
    urls: Vec<String>,
    targets: Vec<TargetTally>,
    /// Every session's acknowledged batches: seq -> (content hash, events).
    sessions: Mutex<HashMap<String, Vec<(String, u64)>>>,
    /// `--watchers`: the viewers' tallies, and the bots' 200s for the watched session.
    watch: Option<Arc<watchers::Watch>>,
}

/// One target's part of the tallies.
struct TargetTally {
    batches: AtomicU64,
    events: AtomicU64,
    retries: AtomicU64,
    errors: AtomicU64,
    /// Batches sent in the measured window that it answered.
    latency: Mutex<Histogram<u64>>,
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000, 3).expect("histogram bounds")
}

impl Shared {
    fn new(args: &Args, urls: Vec<String>) -> Shared {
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
            latency: Mutex::new(histogram()),
            latency_all: Mutex::new(histogram()),
            targets: urls
                .iter()
                .map(|_| TargetTally {
                    batches: AtomicU64::new(0),
                    events: AtomicU64::new(0),
                    retries: AtomicU64::new(0),
                    errors: AtomicU64::new(0),
                    latency: Mutex::new(histogram()),
                })
                .collect(),
            urls,
            sessions: Mutex::new(HashMap::new()),
            watch: (args.watchers > 0).then(|| Arc::new(watchers::Watch::new(args.watchers))),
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

    /// A batch that `target` answered 200, counted in the total and in its part.
    fn acknowledged(&self, target: usize, answer: &BatchAccepted, delivery: &Delivery) {
        let accepted = answer.accepted as u64;
        let micros = delivery.round_trip.as_micros() as u64;
        let part = &self.targets[target];
        let _ = lock(&self.latency_all).record(micros);
        if self.steady(delivery.sent_at) {
            let _ = lock(&self.latency).record(micros);
            let _ = lock(&part.latency).record(micros);
            self.steady_events.fetch_add(accepted, Ordering::Relaxed);
        }
        if answer.duplicate {
            self.duplicates.fetch_add(1, Ordering::Relaxed);
        }
        self.batches.fetch_add(1, Ordering::Relaxed);
        part.batches.fetch_add(1, Ordering::Relaxed);
        part.events.fetch_add(accepted, Ordering::Relaxed);
        let total = self.events.fetch_add(accepted, Ordering::Relaxed) + accepted;
        if self.until_events.is_some_and(|n| total >= n) {
            self.stop_sending.store(true, Ordering::Relaxed);
        }
    }

    /// A request to `target` failed and is sent again.
    fn retrying(&self, target: usize) {
        self.retries.fetch_add(1, Ordering::Relaxed);
        self.targets[target].retries.fetch_add(1, Ordering::Relaxed);
    }

    /// A failure no bot retries, of a request to `target`.
    fn error(&self, target: usize, what: String) {
        self.errors.fetch_add(1, Ordering::Relaxed);
        self.targets[target].errors.fetch_add(1, Ordering::Relaxed);
        let what = match self.urls.len() {
            1 => what,
            _ => format!("{}: {what}", self.urls[target]),
        };
        lock(&self.first_error).get_or_insert(what);
    }

    /// Each target's part, for `participants` dealt round robin.
    fn target_reports(&self, participants: usize) -> Vec<TargetReport> {
        let dealt = participants_per_target(participants, self.targets.len());
        self.urls
            .iter()
            .zip(&self.targets)
            .zip(dealt)
            .map(|((url, part), participants)| TargetReport {
                url: url.clone(),
                participants,
                batches_acknowledged: part.batches.load(Ordering::Relaxed),
                events_acknowledged: part.events.load(Ordering::Relaxed),
                retries: part.retries.load(Ordering::Relaxed),
                errors: part.errors.load(Ordering::Relaxed),
                latency_ms: summarize(&lock(&part.latency)),
            })
            .collect()
    }
}

/// The bots' locks are held for a few instructions, never across an await.
fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// One bot participant: sessions one after another while sending lasts.
struct Bot {
    arrives_after: Duration,
    /// The target its sessions start at ([`target_of`]), its player's
    /// first (with `--retry-elsewhere` the player holds every target, from
    /// this one on).
    home: usize,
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
        let shared = self.shared.clone();
        let mut tally = Tally {
            shared: &shared,
            home: self.home,
            target: self.home,
            session_id: None,
            seq: 0,
            acknowledged: Vec::new(),
        };
        let result = self
            .player
            .play_session(shared.teacher, StopRule::default(), &mut tally)
            .await
            .map(drop);
        let Tally {
            target,
            session_id,
            acknowledged,
            ..
        } = tally;
        let go_on = match result {
            Ok(()) => true,
            Err(e) => {
                shared.error(target, e.to_string());
                // A batch refused ends its session; a failed consent, the bot.
                matches!(e.request(), Some(Request::Batch(_)))
            }
        };
        if let Some(id) = session_id {
            lock(&shared.sessions).insert(id, acknowledged);
        }
        go_on
    }
}

/// One session's acknowledgements, and the run's tallies.
struct Tally<'a> {
    shared: &'a Shared,
    /// Its bot's home: the player's client `k` is target `home + k`.
    home: usize,
    /// The target its requests go to: its bot's home, or with
    /// `--retry-elsewhere` where its last batch was answered.
    target: usize,
    session_id: Option<String>,
    /// The batch being sent.
    seq: u64,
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

    fn sending(&mut self, seq: u64, at: Instant) {
        self.seq = seq;
        *lock(&self.shared.last_send_started) = Some(at);
    }

    fn retrying(&mut self, _request: Request, _error: &ClientError) {
        self.shared.retrying(self.target);
    }

    fn acknowledged(&mut self, events: &[shared::Event], answer: &BatchAccepted, delivery: &Delivery) {
        self.target = (self.home + delivery.client) % self.shared.targets.len();
        self.shared.acknowledged(self.target, answer, delivery);
        if let (Some(watch), Some(id)) = (&self.shared.watch, &self.session_id) {
            watch.acknowledged(id, self.seq, Instant::now());
        }
        self.acknowledged
            .push((content_hash(events), answer.accepted as u64));
    }
}

/// The content hash the server keeps for a batch (`ingest::batch::Batch`).
fn content_hash(events: &[shared::Event]) -> String {
    sophie_server::ingest::batch::Batch::new(events.to_vec()).hash
}

/// Checks the database against the acknowledgements: each acknowledged
/// batch is stored with its content, and a session's stored events are
/// exactly its acknowledged batches' events.
async fn verify(
    db: &StudyDb,
    sessions: &HashMap<String, Vec<(String, u64)>>,
) -> anyhow::Result<Verification> {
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
    if r.targets.len() > 1 {
        print_targets(&r.targets);
    }
    if let Some(k) = &r.kill {
        println!(
            "killed (SIGKILL)       at {:.1} s, serving again after {:.0} ms",
            k.at_seconds, k.restarted_after_ms
        );
        if r.targets.len() > 1 {
            println!("                       only {}; the others kept serving", k.url);
        }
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
    if let Some(pg) = &r.raw_postgres {
        for line in raw_postgres_lines(pg, r.ingest_to_raw_postgres) {
            println!("{line}");
        }
    }
    if let Some(w) = &r.watch {
        for line in watch_lines(w) {
            println!("{line}");
        }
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

/// `--raw` on PostgreSQL: the faster statement on one connection and on
/// several, and stored/raw against the best; then every run.
fn raw_postgres_lines(pg: &raw::postgres::RawPgInsert, ratio: Option<f64>) -> Vec<String> {
    let (one, par) = (&pg.one_connection, &pg.parallel);
    let ratio = ratio.map_or_else(|| "-".to_owned(), |r| format!("{r:.2}"));
    let mut head = format!(
        "raw PostgreSQL         {:.0} rows/s (1 connection, {} rows in {}-row transactions, {})",
        one.rows_per_s, pg.rows, pg.rows_per_transaction, one.statement
    );
    if par.connections != one.connections {
        head += &format!(
            "; {:.0} rows/s ({} connections, {})",
            par.rows_per_s, par.connections, par.statement
        );
    }
    head += &format!("; stored/raw = {ratio}");
    let runs: Vec<String> = pg
        .runs
        .iter()
        .map(|run| {
            let plural = if run.connections == 1 { "" } else { "s" };
            format!(
                "{} {:.0} ({} connection{plural})",
                run.statement, run.rows_per_s, run.connections
            )
        })
        .collect();
    vec![head, format!("  every run (rows/s)   {}", runs.join(", "))]
}

/// `--watchers`: what they saw, and the lag behind the bots' 200s.
fn watch_lines(w: &watchers::WatchReport) -> Vec<String> {
    let l = &w.lag_ms;
    let mut lines = vec![
        format!(
            "watchers               {} on one session at a time ({} sessions), 1 on the overview",
            w.watchers, w.sessions_watched
        ),
        format!(
            "  messages             {} batch, {} log, {} overview",
            w.batch_messages, w.log_messages, w.overview_messages
        ),
        format!(
            "  lag behind the 200   p50 {:.2}  p90 {:.2}  p99 {:.2}  max {:.2}  (ms, n = {}; {} before the 200, {} unmatched)",
            l.p50, l.p90, l.p99, l.max, l.count, w.seen_before_ack, w.unmatched_batches
        ),
    ];
    if w.stream_errors > 0 {
        lines.push(format!(
            "  stream errors        {} (first: {})",
            w.stream_errors,
            w.first_stream_error.as_deref().unwrap_or("-")
        ));
    }
    lines
}

/// Each target's part, one line each, under the totals.
fn print_targets(targets: &[TargetReport]) {
    let width = targets.iter().map(|t| t.url.len()).max().unwrap_or(0).max(20);
    println!(
        "{:<width$}  participants  batches    events  retries  errors  p50 ms  p99 ms",
        "per target",
        width = width + 2
    );
    for t in targets {
        println!(
            "  {:<width$}  {:>12}  {:>7}  {:>8}  {:>7}  {:>6}  {:>6.2}  {:>6.2}",
            t.url,
            t.participants,
            t.batches_acknowledged,
            t.events_acknowledged,
            t.retries,
            t.errors,
            t.latency_ms.p50,
            t.latency_ms.p99
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    /// The arguments of a command line, split at whitespace.
    fn args(line: &str) -> Args {
        let words = std::iter::once("sophie-loadtest").chain(line.split_whitespace());
        Cli::try_parse_from(words).unwrap().args
    }

    fn refusal(line: &str) -> String {
        check_args(&args(line)).unwrap_err().to_string()
    }

    #[test]
    fn participants_are_dealt_to_the_targets_in_turn() {
        let dealt: Vec<usize> = (0..7).map(|i| target_of(i, 3)).collect();
        assert_eq!(dealt, [0, 1, 2, 0, 1, 2, 0]);
        assert!((0..5).all(|i| target_of(i, 1) == 0));
        assert_eq!(participants_per_target(7, 3), [3, 2, 2]);
        assert_eq!(participants_per_target(2, 3), [1, 1, 0]);
        assert_eq!(participants_per_target(200, 1), [200]);
    }

    #[test]
    fn urls_are_repeated_or_separated_by_commas() {
        assert_eq!(args("--url http://a:1/").url, ["http://a:1/"]);
        assert_eq!(
            args("--url http://a:1 --url http://b:2").url,
            ["http://a:1", "http://b:2"]
        );
        assert_eq!(
            args("--url http://a:1,http://b:2 --url http://c:3").url,
            ["http://a:1", "http://b:2", "http://c:3"]
        );
        assert!(args("").url.is_empty());
        check_args(&args("--url http://a:1,http://b:2 --retry-elsewhere")).unwrap();
        assert!(refusal("--url http://a:1,").contains("an empty --url"));
        assert!(refusal("--url http://a:1 --processes 2").contains("--processes starts servers"));
        assert!(refusal("--url http://a:1 --kill-after 1").contains("need the server this command starts"));
    }

    #[test]
    fn watchers_at_running_servers_need_their_admin_token() {
        assert_eq!(args("").watchers, 0);
        assert_eq!(args("--watchers 50").watchers, 50);
        check_args(&args("--watchers 50")).unwrap();
        check_args(&args("--url http://a:1 --watchers 5 --admin-token secret")).unwrap();
        check_args(&args("--url http://a:1")).unwrap();
        assert!(refusal("--url http://a:1 --watchers 5").contains("needs the servers' --admin-token"));
    }

    #[test]
    fn several_processes_need_a_database_they_share() {
        check_args(&args("")).unwrap();
        check_args(&args("--processes 1 --db /tmp/study.db --raw")).unwrap();
        check_args(&args("--processes 3 --db postgres://sophie@localhost/study")).unwrap();
        check_args(&args(
            "--processes 2 --db postgresql://localhost/study --kill-after 2",
        ))
        .unwrap();
        let file = refusal("--processes 2 --db /tmp/study.db");
        assert!(
            file.contains("SQLite (--db /tmp/study.db) is served by one process"),
            "{file}"
        );
        let default = refusal("--processes 2");
        assert!(default.contains("the default temporary file"), "{default}");
        assert!(refusal("--processes 0").contains("at least 1"));
        check_args(&args("--raw --db postgres://localhost/study")).unwrap();
        assert!(refusal("--db mysql://localhost/study").contains("--db: `mysql://`"));
        assert!(
            study_db(Path::new("postgres://u:p@h:5432/db"))
                .unwrap()
                .shared_by_processes()
        );
        assert!(
            !study_db(Path::new("data/postgres.db"))
                .unwrap()
                .shared_by_processes()
        );
    }

    #[test]
    fn raw_runs_on_either_database_and_its_connections_on_postgres_only() {
        check_args(&args("--raw")).unwrap();
        check_args(&args("--raw --db /tmp/study.db")).unwrap();
        check_args(&args("--raw --db postgres://localhost/study")).unwrap();
        check_args(&args(
            "--raw --db postgres://localhost/study --processes 2 --raw-connections 8",
        ))
        .unwrap();
        assert_eq!(args("--raw").raw_connections, None);
        assert_eq!(args("--raw-connections 3").raw_connections, Some(3));
        for line in [
            "--raw --raw-connections 4",
            "--raw --db /tmp/study.db --raw-connections 4",
            "--db postgres://localhost/study --raw-connections 4",
        ] {
            assert!(
                refusal(line).contains("--raw-connections is for --raw on PostgreSQL"),
                "{line}"
            );
        }
        assert!(refusal("--raw --db postgres://h/s --raw-connections 1").contains("at least 2"));
        assert!(refusal("--url http://a:1 --raw").contains("need the server this command starts"));
    }

    #[test]
    fn raw_postgres_names_the_faster_statement_of_each_run() {
        use raw::postgres::{PgRun, RawPgInsert, Statement};
        let run = |statement, connections, rows_per_s| PgRun {
            statement,
            connections,
            seconds: 1.0,
            rows_per_s,
        };
        let pg = RawPgInsert {
            rows: 24_000,
            rows_per_transaction: 25,
            runs: vec![
                run(Statement::Unnest, 1, 3_010.4),
                run(Statement::Values, 1, 2_900.0),
                run(Statement::Unnest, 4, 8_000.0),
                run(Statement::Values, 4, 9_100.0),
            ],
            one_connection: run(Statement::Unnest, 1, 3_010.4),
            parallel: run(Statement::Values, 4, 9_100.0),
            best_rows_per_s: 9_100.0,
        };
        let lines = raw_postgres_lines(&pg, Some(0.456));
        assert_eq!(
            lines[0],
            "raw PostgreSQL         3010 rows/s (1 connection, 24000 rows in 25-row transactions, UNNEST); \
             9100 rows/s (4 connections, VALUES); stored/raw = 0.46"
        );
        assert_eq!(
            lines[1],
            "  every run (rows/s)   UNNEST 3010 (1 connection), VALUES 2900 (1 connection), \
             UNNEST 8000 (4 connections), VALUES 9100 (4 connections)"
        );
        assert!(raw_postgres_lines(&pg, None)[0].ends_with("stored/raw = -"));
        // In the JSON report, the statements in lower case.
        let json = serde_json::to_value(&pg).unwrap();
        assert_eq!(json["parallel"]["statement"], "values");
        assert_eq!(json["one_connection"]["connections"], 1);
    }

    #[test]
    fn each_target_gets_its_part_and_the_totals_are_their_sum() {
        let urls = vec![
            "http://a:1".to_owned(),
            "http://b:2".to_owned(),
            "http://c:3".to_owned(),
        ];
        let shared = Shared::new(&args("--ramp 0 --duration 600"), urls);
        let answer = |accepted, duplicate| BatchAccepted {
            accepted,
            duplicate,
            next_seq: 1,
            stage: shared::api::SessionStage::Training,
        };
        let delivery = |ms| Delivery {
            sent_at: Instant::now(),
            round_trip: Duration::from_millis(ms),
            attempts: 1,
            client: 0,
        };
        for _ in 0..3 {
            shared.acknowledged(0, &answer(25, false), &delivery(2));
        }
        shared.acknowledged(2, &answer(10, true), &delivery(40));
        shared.retrying(2);
        shared.error(1, "batch 3: 422 not_replayable: ...".to_owned());
        let parts = shared.target_reports(7);
        let urls: Vec<&str> = parts.iter().map(|t| t.url.as_str()).collect();
        assert_eq!(urls, ["http://a:1", "http://b:2", "http://c:3"]);
        let column = |f: fn(&TargetReport) -> u64| parts.iter().map(f).collect::<Vec<_>>();
        assert_eq!(column(|t| t.participants as u64), [3, 2, 2]);
        assert_eq!(column(|t| t.batches_acknowledged), [3, 0, 1]);
        assert_eq!(column(|t| t.events_acknowledged), [75, 0, 10]);
        assert_eq!(column(|t| t.retries), [0, 0, 1]);
        assert_eq!(column(|t| t.errors), [0, 1, 0]);
        assert_eq!(column(|t| t.latency_ms.count), [3, 0, 1]);
        assert!((parts[0].latency_ms.p50 - 2.0).abs() < 0.01 && (parts[0].latency_ms.p99 - 2.0).abs() < 0.01);
        assert!((parts[2].latency_ms.p99 - 40.0).abs() < 0.1);
        // The totals, as without targets.
        assert_eq!(shared.batches.load(Ordering::Relaxed), 4);
        assert_eq!(shared.events.load(Ordering::Relaxed), 85);
        assert_eq!(shared.duplicates.load(Ordering::Relaxed), 1);
        assert_eq!(shared.retries.load(Ordering::Relaxed), 1);
        assert_eq!(shared.errors.load(Ordering::Relaxed), 1);
        assert_eq!(lock(&shared.latency).len(), 4);
        // With several targets, the first error names its target.
        assert_eq!(
            lock(&shared.first_error).as_deref(),
            Some("http://b:2: batch 3: 422 not_replayable: ...")
        );
    }

    #[test]
    fn one_target_keeps_the_first_error_as_it_was() {
        let shared = Shared::new(&args(""), vec!["http://a:1".to_owned()]);
        shared.error(0, "consent: 500 internal: ...".to_owned());
        assert_eq!(
            lock(&shared.first_error).as_deref(),
            Some("consent: 500 internal: ...")
        );
        assert_eq!(shared.target_reports(200)[0].participants, 200);
    }
}
