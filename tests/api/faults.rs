//! Faults real studies meet, against the real `sophie` binary: the server
//! killed with SIGKILL under load, a full disk, a read-only database, and a
//! SIGTERM while a request is on the wire.
//!
//! Root-only tests: the full disk and the read-only database are a small
//! tmpfs this process mounts (and remounts read-only), which needs root.
//! Each such test starts with `if !needs_root("<test>") { return; }`: as
//! another user it prints `skipped: <test> needs root (mounts a tmpfs); the
//! full test command runs it as root` to stderr and passes; as root (this
//! machine, CI, the full test command) it runs.
//!
//! Waits are on events: a line the server logs, the listener closing.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use reqwest::StatusCode;
use serde_json::{Value, json};
use shared::simulate::{Plan, SimTiming, StopRule, Teacher, play};
use shared::{Condition, Event, Replay, World};
use sophie_server::cli::loadtest::Report;
use sophie_server::store::Store;

use crate::helpers::{ADMIN_TOKEN, Served, eventually, get_json};

/// Whether this process runs as root (its effective uid, the second of
/// `/proc/self/status`'s `Uid:` line, is 0), as `test` needs: when not,
/// says on stderr that `test` is skipped, and the test returns at once.
fn needs_root(test: &str) -> bool {
    let effective_uid = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| {
            status
                .lines()
                .find_map(|l| l.strip_prefix("Uid:"))
                .and_then(|ids| ids.split_whitespace().nth(1).map(str::to_owned))
        });
    let root = effective_uid.as_deref() == Some("0");
    if !root {
        eprintln!("skipped: {test} needs root (mounts a tmpfs); the full test command runs it as root");
    }
    root
}

/// A consented session and its real log (the expert teacher).
struct Participant {
    id: String,
    auth: String,
    log: Vec<Event>,
}

async fn consent(client: &reqwest::Client, url: &str) -> Participant {
    let created: Value = client
        .post(format!("{url}/api/sessions"))
        .json(&json!({"consent": true}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let condition: Condition = serde_json::from_value(created["condition"].clone()).unwrap();
    let plan = Plan {
        condition,
        teacher: Teacher::Expert,
        seed: created["config"]["seed"].as_u64().unwrap(),
        timing: SimTiming::default(),
        stop: StopRule::default(),
    };
    Participant {
        id: created["session_id"].as_str().unwrap().to_owned(),
        auth: format!("Bearer {}", created["token"].as_str().unwrap()),
        log: play(World::get(shared::Variant::Online), &plan),
    }
}

async fn post_batch(
    client: &reqwest::Client,
    url: &str,
    p: &Participant,
    seq: usize,
    events: &[Event],
) -> reqwest::Response {
    client
        .post(format!("{url}/api/sessions/{}/events", p.id))
        .header("Authorization", &p.auth)
        .json(&json!({"seq": seq, "events": events}))
        .send()
        .await
        .unwrap()
}

async fn next_seq(client: &reqwest::Client, url: &str, p: &Participant) -> u64 {
    let session = get_json(client, &format!("{url}/api/sessions/{}", p.id), &p.auth).await;
    session["next_seq"].as_u64().unwrap()
}

#[tokio::test]
async fn a_server_killed_under_load_keeps_every_acknowledged_batch_once() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    // 40 bots sending every 20 ms: requests are in flight when SIGKILL comes.
    let output = Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args([
            "loadtest",
            "--participants",
            "40",
            "--ramp",
            "0.5",
            "--duration",
            "4",
            "--interval-ms",
            "20",
            "--kill-after",
            "1.5",
            "--json",
            "--db",
        ])
        .arg(&db)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: Report = serde_json::from_str(&stdout).unwrap();
    assert!(report.kill.is_some(), "the server was killed: {stdout}");
    assert!(
        report.retries > 0,
        "the kill cut requests, which the bots sent again: {stdout}"
    );
    assert_eq!(report.errors, 0, "{stdout}");
    let verified = report.verified.as_ref().expect("verified");
    assert_eq!(verified.lost_batches, 0, "{stdout}");
    assert_eq!(verified.mismatched_sessions, 0, "{stdout}");
    assert!(verified.sessions_checked >= 40);

    // Independently of the bots' tally: every stored log is exactly what
    // replay accepts, with no event twice (a duplicate breaks the steps).
    let store = Store::open(&db).await.unwrap();
    let mut stored_events = 0;
    let mut sessions = store.stream_session_rows();
    let mut rows = Vec::new();
    while let Some(row) = futures_util::StreamExt::next(&mut sessions).await {
        rows.push(row.unwrap());
    }
    drop(sessions);
    for row in rows {
        let bodies = store.event_bodies(&row.id).await.unwrap();
        let log: Vec<Event> = bodies.iter().map(|b| serde_json::from_str(b).unwrap()).collect();
        Replay::log(World::get(row.variant), row.condition, &log)
            .unwrap_or_else(|e| panic!("session {} does not replay: {e}", row.id));
        let batches = store.batch_records(&row.id).await.unwrap();
        assert_eq!(batches.len() as i64, row.next_seq, "one record per batch");
        assert_eq!(
            batches.iter().map(|b| b.event_count).sum::<i64>(),
            log.len() as i64
        );
        stored_events += log.len() as u64;
    }
    assert_eq!(stored_events, report.events_acknowledged, "stored = acknowledged");
}

/// A tmpfs of `size` at a new folder, unmounted on drop (needs root:
/// see [`needs_root`]).
struct SmallDisk {
    path: PathBuf,
}

impl SmallDisk {
    fn mount(size: &str) -> SmallDisk {
        let path = std::env::temp_dir().join(format!("sophie-full-{}-{}", std::process::id(), rand_suffix()));
        std::fs::create_dir_all(&path).unwrap();
        let status = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&path)
            .status()
            .expect("mount runs");
        assert!(status.success(), "mounting a tmpfs (this test needs root)");
        SmallDisk { path }
    }

    /// Remounts it read-only, as the kernel does a disk with errors (only
    /// once no file on it is open for writing: else `mount` says it is busy).
    fn remount_read_only(&self) {
        let status = Command::new("mount")
            .args(["-o", "remount,ro"])
            .arg(&self.path)
            .status()
            .expect("mount runs");
        assert!(status.success(), "remounting the tmpfs read-only");
    }

    /// Writes a file until the disk is full; returns it.
    fn fill(&self) -> PathBuf {
        let filler = self.path.join("filler");
        let mut file = std::fs::File::create(&filler).unwrap();
        let chunk = vec![0u8; 4096];
        while file.write_all(&chunk).is_ok() {}
        let _ = file.sync_all();
        filler
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.path).status();
        let _ = std::fs::remove_dir(&self.path);
    }
}

fn rand_suffix() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

#[tokio::test]
async fn a_full_disk_gives_503_stores_nothing_and_the_same_batch_succeeds_once_there_is_room() {
    if !needs_root("a_full_disk_gives_503_stores_nothing_and_the_same_batch_succeeds_once_there_is_room") {
        return;
    }
    let disk = SmallDisk::mount("8m");
    let server = Served::start(
        &disk.path.join("study.db"),
        &[("SOPHIE_RATE_LIMITS", "false"), ("SOPHIE_REHEARSAL", "true")],
    );
    let client = reqwest::Client::new();
    let p = consent(&client, &server.url).await;
    let batches: Vec<&[Event]> = p.log.chunks(50).collect();
    assert!(batches.len() > 3);
    assert_eq!(
        post_batch(&client, &server.url, &p, 0, batches[0]).await.status(),
        200
    );

    let filler = disk.fill();
    // The WAL must grow for the next commits; the first one that cannot is refused.
    let mut refused = None;
    for (seq, events) in batches.iter().enumerate().skip(1) {
        let response = post_batch(&client, &server.url, &p, seq, events).await;
        if response.status() == StatusCode::SERVICE_UNAVAILABLE {
            let retry_after = response.headers().get("retry-after").cloned();
            let body: Value = response.json().await.unwrap();
            refused = Some((seq, body, retry_after));
            break;
        }
        assert_eq!(response.status(), 200, "batch {seq} before the disk ran out");
    }
    let (seq, body, retry_after) = refused.expect("a batch was refused once the disk was full");
    assert_eq!(body["error"], "unavailable", "{body}");
    assert!(body["message"].as_str().unwrap().contains("full"), "{body}");
    assert!(retry_after.is_some(), "503 says when to retry");
    assert_eq!(
        next_seq(&client, &server.url, &p).await,
        seq as u64,
        "nothing of the refused batch is stored"
    );

    std::fs::remove_file(filler).unwrap();
    let response = post_batch(&client, &server.url, &p, seq, batches[seq]).await;
    assert_eq!(response.status(), 200, "the same batch, once there is room");
    let answer: Value = response.json().await.unwrap();
    assert_eq!(answer["duplicate"], false);
    assert_eq!(answer["accepted"], batches[seq].len());
    for (later, events) in batches.iter().enumerate().skip(seq + 1) {
        assert_eq!(
            post_batch(&client, &server.url, &p, later, events).await.status(),
            200
        );
    }
    assert_eq!(next_seq(&client, &server.url, &p).await, batches.len() as u64);
}

/// The files of the database beside `db` (its WAL and shared memory too),
/// by name.
fn database_files(db: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(db.parent().unwrap())
        .unwrap()
        .map(|entry| {
            let entry = entry.unwrap();
            (
                entry.file_name().to_string_lossy().into_owned(),
                std::fs::read(entry.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[tokio::test]
async fn a_read_only_database_is_served_and_a_write_is_a_503_that_says_read_only() {
    if !needs_root("a_read_only_database_is_served_and_a_write_is_a_503_that_says_read_only") {
        return;
    }
    let disk = SmallDisk::mount("32m");
    let db = disk.path.join("study.db");
    let env = [("SOPHIE_RATE_LIMITS", "false"), ("SOPHIE_REHEARSAL", "true")];
    let client = reqwest::Client::new();
    // A study under way: a session with its first batch stored. The server
    // is killed, not stopped: a clean stop removes the WAL and its shared
    // memory, without which SQLite cannot open a WAL database on a
    // read-only disk at all; a disk that goes read-only under a running
    // server leaves them too.
    let (p, batches) = {
        let server = Served::start(&db, &env);
        let p = consent(&client, &server.url).await;
        let batches: Vec<Vec<Event>> = p.log.chunks(50).map(<[Event]>::to_vec).collect();
        assert!(batches.len() > 2);
        assert_eq!(
            post_batch(&client, &server.url, &p, 0, &batches[0])
                .await
                .status(),
            200
        );
        server.signal("KILL");
        (p, batches)
    };
    // Mounted read-only once no process holds a file on it for writing.
    disk.remount_read_only();
    let before = database_files(&db);

    let server = Served::start(&db, &env);
    // It serves what is stored.
    let session = get_json(&client, &format!("{}/api/sessions/{}", server.url, p.id), &p.auth).await;
    assert_eq!(session["next_seq"], 1, "{session}");
    assert_eq!(session["events"].as_array().unwrap().len(), batches[0].len());
    // A write is refused with a 503 that says why and when to try again.
    let check_refused = |response: reqwest::Response, what: &'static str| async move {
        assert_eq!(response.status(), StatusCode::SERVICE_UNAVAILABLE, "{what}");
        assert!(
            response.headers().contains_key("retry-after"),
            "{what}: 503 says when to retry"
        );
        let body: Value = response.json().await.unwrap();
        assert_eq!(body["error"], "unavailable", "{what}: {body}");
        assert!(
            body["message"].as_str().unwrap().contains("read-only"),
            "{what}: {body}"
        );
    };
    for _ in 0..2 {
        check_refused(
            post_batch(&client, &server.url, &p, 1, &batches[1]).await,
            "the next batch",
        )
        .await;
    }
    let consent = client
        .post(format!("{}/api/sessions", server.url))
        .json(&json!({"consent": true}))
        .send()
        .await
        .unwrap();
    check_refused(consent, "a new session").await;
    // Nothing changed: as the server says, and in the files.
    assert_eq!(
        next_seq(&client, &server.url, &p).await,
        1,
        "the batch is not stored"
    );
    let sessions = client
        .get(format!("{}/admin/export/sessions.csv", server.url))
        .bearer_auth(ADMIN_TOKEN)
        .send()
        .await
        .unwrap();
    assert_eq!(sessions.status(), 200, "the exports are served");
    let sessions = crate::helpers::Csv::parse(&sessions.text().await.unwrap());
    assert_eq!(sessions.rows.len(), 1, "no new session");
    drop(server);
    assert!(
        database_files(&db) == before,
        "the database's files are unchanged"
    );
}

/// `sophie serve` on `db` as [`Served::start`] starts it, with its log of
/// requests (`tower_http` and its `request` span at debug) sent line by line
/// to the receiver.
fn start_with_request_log(db: &Path, env: &[(&str, &str)]) -> (Served, mpsc::Receiver<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--admin-token",
            ADMIN_TOKEN,
            "--db",
        ])
        .arg(db)
        .envs(env.iter().copied())
        .env("SOPHIE_LOG", "warn,tower_http=debug,sophie_server=debug")
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    std::thread::spawn(move || for _ in stdout.lines() {});
    let (lines, log) = mpsc::channel();
    let stderr = BufReader::new(child.stderr.take().unwrap());
    std::thread::spawn(move || {
        for line in stderr.lines().map_while(Result::ok) {
            if lines.send(line).is_err() {
                break;
            }
        }
    });
    let url = first
        .trim()
        .strip_prefix("listening on ")
        .expect(&first)
        .to_owned();
    (Served { child, url }, log)
}

/// Waits for the log line that contains every one of `parts`.
fn wait_for_line(log: &mpsc::Receiver<String>, parts: &[&str], within: Duration) -> String {
    let deadline = std::time::Instant::now() + within;
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match log.recv_timeout(left) {
            Ok(line) if parts.iter().all(|p| line.contains(p)) => return line,
            Ok(_) => {}
            Err(e) => panic!("no log line with {parts:?} within {within:?}: {e}"),
        }
    }
}

#[tokio::test]
async fn sigterm_finishes_the_request_in_flight_then_stops() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    let (mut server, log) = start_with_request_log(
        &db,
        &[("SOPHIE_RATE_LIMITS", "false"), ("SOPHIE_REHEARSAL", "true")],
    );
    let client = reqwest::Client::new();
    let p = consent(&client, &server.url).await;
    let body = json!({"seq": 0, "events": &p.log[..30]}).to_string();
    let (head, tail) = body.split_at(body.len() / 2);

    // Half a request on the wire, then SIGTERM, then the other half.
    let addr = server.url.strip_prefix("http://").unwrap().to_owned();
    let mut wire = TcpStream::connect(&addr).unwrap();
    write!(
        wire,
        "POST /api/sessions/{}/events HTTP/1.1\r\nHost: {addr}\r\nAuthorization: {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{head}",
        p.id,
        p.auth,
        body.len()
    )
    .unwrap();
    wire.flush().unwrap();
    // The request is in flight once the router has its headers (and waits
    // for the rest of its body).
    wait_for_line(
        &log,
        &[
            "started processing request",
            &format!("/api/sessions/{}/events", p.id),
        ],
        Duration::from_secs(30),
    );
    server.signal("TERM");
    // The shutdown has begun once the listener is closed.
    eventually(
        "the listener closes after SIGTERM",
        Duration::from_secs(30),
        || {
            let addr = addr.clone();
            async move { tokio::net::TcpStream::connect(&addr).await.is_err() }
        },
    )
    .await;
    wire.write_all(tail.as_bytes()).unwrap();
    let mut answer = String::new();
    wire.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    wire.read_to_string(&mut answer).unwrap();
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
    assert!(answer.contains(r#""accepted":30"#), "{answer}");

    let status = server.child.wait().unwrap();
    assert!(status.success(), "a clean exit after SIGTERM: {status}");
    assert!(
        TcpStream::connect(&addr).is_err(),
        "no new connections after the shutdown"
    );
    let store = Store::open(&db).await.unwrap();
    assert_eq!(
        store.event_count(&p.id.parse().unwrap()).await.unwrap(),
        30,
        "the batch is stored"
    );
}
