//! Faults real studies meet, against the real `sophie` binary: a full disk,
//! a read-only database, and a SIGTERM while a request is on the wire. (The
//! server killed with SIGKILL under load is the load tool's test:
//! `loadtest/tests/kill.rs`.) The bot is `api_client`'s, the server
//! `api_client::served`'s.
//!
//! Root-only tests: the full disk and the read-only database are a small
//! tmpfs this process mounts (and remounts read-only), which needs root.
//! Each such test starts with `if !needs_root("<test>") { return; }`: as
//! another user it prints `skipped: <test> needs root (mounts a tmpfs); the
//! full test command runs it as root` to stderr and passes; as root (this
//! machine, CI, the full test command) it runs.
//!
//! Waits are on events: a line the server logs, the listener closing.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use api_client::player::plan;
use api_client::{ApiClient, ClientError, Session};
use reqwest::StatusCode;
use shared::api::{BatchAccepted, EventBatch};
use shared::simulate::{StopRule, Teacher, play};
use shared::{Event, World};
use sophie_server::store::Store;

use crate::helpers::{ADMIN_TOKEN, Output, Signal, eventually, serve, serve_command};

/// Whether this process runs as root (its effective uid, the second of
/// `/proc/self/status`'s `Uid:` line, is 0), as `test` needs: when not,
/// says on stderr that `test` is skipped, and the test returns at once.
pub fn needs_root(test: &str) -> bool {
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

/// A consented session and its real log (the expert teacher, the session's
/// own condition, seed and timing), through `api_client`.
async fn consent(client: &ApiClient) -> (Session, Vec<Event>) {
    let created = client.create_session().await.expect("a session");
    let (plan, variant) = plan(&created, Teacher::Expert, StopRule::default()).unwrap();
    (Session::from(&created), play(World::get(variant), &plan))
}

async fn post_batch(
    client: &ApiClient,
    session: &Session,
    seq: usize,
    events: &[Event],
) -> Result<BatchAccepted, ClientError> {
    let batch = EventBatch {
        seq: seq as u64,
        events: events.iter().collect::<Vec<&Event>>(),
    };
    client.post_batch(session, &batch).await
}

async fn next_seq(client: &ApiClient, session: &Session) -> u64 {
    client.session(session).await.expect("the session").next_seq
}

/// A refusal of the database: a 503 that says `why` and when to try again.
fn assert_unavailable<T: std::fmt::Debug>(answer: Result<T, ClientError>, why: &str, what: &str) {
    let Err(ClientError::Status {
        status,
        body,
        retry_after,
    }) = answer
    else {
        panic!("{what}: not a refusal: {answer:?}")
    };
    assert_eq!(status, 503, "{what}: {body:?}");
    assert!(retry_after.is_some(), "{what}: 503 says when to retry");
    assert_eq!(body.error, "unavailable", "{what}: {body:?}");
    assert!(body.message.contains(why), "{what}: {body:?}");
}

/// A tmpfs of `size` at a new folder, unmounted on drop (needs root:
/// see [`needs_root`]).
pub struct SmallDisk {
    pub path: PathBuf,
}

impl SmallDisk {
    pub fn mount(size: &str) -> SmallDisk {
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
    pub fn remount_read_only(&self) {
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
    let server = serve(
        &disk.path.join("study.db"),
        &[("SOPHIE_RATE_LIMITS", "false"), ("SOPHIE_REHEARSAL", "true")],
    );
    let client = ApiClient::new(server.url());
    let (session, log) = consent(&client).await;
    let batches: Vec<&[Event]> = log.chunks(50).collect();
    assert!(batches.len() > 3);
    post_batch(&client, &session, 0, batches[0]).await.unwrap();

    let filler = disk.fill();
    // The WAL must grow for the next commits; the first one that cannot is refused.
    let mut refused = None;
    for (seq, events) in batches.iter().enumerate().skip(1) {
        match post_batch(&client, &session, seq, events).await {
            Err(e) if e.status() == Some(503) => {
                refused = Some((seq, e));
                break;
            }
            answer => {
                answer.unwrap_or_else(|e| panic!("batch {seq} before the disk ran out: {e}"));
            }
        }
    }
    let (seq, error) = refused.expect("a batch was refused once the disk was full");
    assert_unavailable::<()>(Err(error), "full", "the batch once the disk is full");
    assert_eq!(
        next_seq(&client, &session).await,
        seq as u64,
        "nothing of the refused batch is stored"
    );

    std::fs::remove_file(filler).unwrap();
    let answer = post_batch(&client, &session, seq, batches[seq])
        .await
        .expect("the same batch, once there is room");
    assert!(!answer.duplicate);
    assert_eq!(answer.accepted, batches[seq].len());
    for (later, events) in batches.iter().enumerate().skip(seq + 1) {
        post_batch(&client, &session, later, events).await.unwrap();
    }
    assert_eq!(next_seq(&client, &session).await, batches.len() as u64);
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
    // A study under way: a session with its first batch stored. The server
    // is killed, not stopped: a clean stop removes the WAL and its shared
    // memory, without which SQLite cannot open a WAL database on a
    // read-only disk at all; a disk that goes read-only under a running
    // server leaves them too.
    let (session, batches) = {
        let mut server = serve(&db, &env);
        let client = ApiClient::new(server.url());
        let (session, log) = consent(&client).await;
        let batches: Vec<Vec<Event>> = log.chunks(50).map(<[Event]>::to_vec).collect();
        assert!(batches.len() > 2);
        post_batch(&client, &session, 0, &batches[0]).await.unwrap();
        server.kill().unwrap();
        (session, batches)
    };
    // Mounted read-only once no process holds a file on it for writing.
    disk.remount_read_only();
    let before = database_files(&db);

    let server = serve(&db, &env);
    let client = ApiClient::new(server.url());
    // It serves what is stored.
    let view = client.session(&session).await.expect("the stored session");
    assert_eq!(view.next_seq, 1, "{view:?}");
    assert_eq!(view.events.len(), batches[0].len());
    // A write is refused with a 503 that says why and when to try again.
    for _ in 0..2 {
        let answer = post_batch(&client, &session, 1, &batches[1]).await;
        assert_unavailable(answer, "read-only", "the next batch");
    }
    assert_unavailable(client.create_session().await, "read-only", "a new session");
    // Nothing changed: as the server says, and in the files.
    assert_eq!(next_seq(&client, &session).await, 1, "the batch is not stored");
    let sessions = client
        .http()
        .get(client.url("/admin/export/sessions.csv"))
        .bearer_auth(ADMIN_TOKEN)
        .send()
        .await
        .unwrap();
    assert_eq!(sessions.status(), StatusCode::OK, "the exports are served");
    let sessions = crate::helpers::Csv::parse(&sessions.text().await.unwrap());
    assert_eq!(sessions.rows.len(), 1, "no new session");
    drop(server);
    assert!(
        database_files(&db) == before,
        "the database's files are unchanged"
    );
}

#[tokio::test]
async fn sigterm_finishes_the_request_in_flight_then_stops() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    // Its log of requests (each line in its `request` span, at debug) is kept.
    let mut server = serve_command(&db)
        .envs([("SOPHIE_RATE_LIMITS", "false"), ("SOPHIE_REHEARSAL", "true")])
        .env("SOPHIE_LOG", "warn,sophie_server=debug")
        .env("NO_COLOR", "1")
        .stderr(Output::Capture)
        .start()
        .expect("sophie serve starts");
    let client = ApiClient::new(server.url());
    let (session, log) = consent(&client).await;
    let body = serde_json::json!({"seq": 0, "events": &log[..30]}).to_string();
    let (head, tail) = body.split_at(body.len() / 2);

    // Half a request on the wire, then SIGTERM, then the other half.
    let addr = server.addr().to_string();
    let mut wire = TcpStream::connect(&addr).unwrap();
    write!(
        wire,
        "POST /api/sessions/{}/events HTTP/1.1\r\nHost: {addr}\r\nAuthorization: Bearer {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{head}",
        session.id,
        session.token,
        body.len()
    )
    .unwrap();
    wire.flush().unwrap();
    // The request is in flight once the router has its headers (and waits
    // for the rest of its body).
    let path = "/api/sessions/{id}/events";
    server
        .wait_for_stderr(
            |line| line.contains("started processing request") && line.contains(path),
            Duration::from_secs(30),
        )
        .unwrap_or_else(|| panic!("no log line of the request to {path} within 30 s"));
    server.signal(Signal::Term).unwrap();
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

    let status = server.wait().unwrap();
    assert!(status.success(), "a clean exit after SIGTERM: {status}");
    assert!(
        TcpStream::connect(&addr).is_err(),
        "no new connections after the shutdown"
    );
    let store = Store::open(&db.clone().into()).await.unwrap();
    assert_eq!(
        store.event_count(&session.id.parse().unwrap()).await.unwrap(),
        30,
        "the batch is stored"
    );
}
