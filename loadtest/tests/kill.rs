//! The load tool run as a person runs it (its binary, `--json`), against the
//! real `sophie` of the working tree (`SOPHIE_SERVER_BIN`, or built once by
//! cargo: [`sophie_loadtest::server_binary`]; cargo names another package's
//! binary to no test) and passed as `--server-bin`: the server killed with
//! SIGKILL under load keeps every acknowledged batch once, and a small run
//! checks its database, the raw-SQLite baseline and the export.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use futures_util::StreamExt;
use shared::{Event, Replay, World};
use sophie_loadtest::Report;
use sophie_server::config::StudyDb;
use sophie_server::store::Store;

/// `sophie`: the one `SOPHIE_SERVER_BIN` names (`cargo xtask test` passes
/// the one its `cargo test --workspace` built for the API tests), else
/// built once for all the tests of this file.
fn sophie() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| match std::env::var_os("SOPHIE_SERVER_BIN") {
        Some(given) => {
            let given = PathBuf::from(given);
            assert!(
                given.is_file(),
                "SOPHIE_SERVER_BIN names no file: {}",
                given.display()
            );
            given
        }
        None => sophie_loadtest::server_binary().expect("cargo builds the server"),
    })
}

/// Runs `sophie-loadtest --json --server-bin <sophie> <args>` and reads its
/// report; `args` as typed on a command line, split at whitespace.
fn loadtest(args: &str, db: &Path) -> (Report, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_sophie-loadtest"))
        .args(args.split_whitespace())
        .arg("--json")
        .arg("--server-bin")
        .arg(sophie())
        .arg("--db")
        .arg(db)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: Report = serde_json::from_str(&stdout).unwrap();
    (report, stdout)
}

#[tokio::test]
async fn a_server_killed_under_load_keeps_every_acknowledged_batch_once() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    // 40 bots sending every 20 ms: requests are in flight when SIGKILL comes.
    let (report, stdout) = loadtest(
        "--participants 40 --ramp 0.5 --duration 4 --interval-ms 20 --kill-after 1.5",
        &db,
    );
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
    let store = Store::open(&StudyDb::File(db.clone())).await.unwrap();
    let mut stored_events = 0;
    let mut sessions = store.stream_session_rows();
    let mut rows = Vec::new();
    while let Some(row) = sessions.next().await {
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
    store.close().await;
    assert_eq!(stored_events, report.events_acknowledged, "stored = acknowledged");
}

#[test]
fn a_small_run_is_verified_with_the_raw_baseline_and_the_export() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    let (report, stdout) = loadtest(
        "--participants 8 --ramp 0.2 --duration 1.5 --interval-ms 50 --raw --export",
        &db,
    );
    assert!(report.passed(), "{stdout}");
    assert!(report.batches_acknowledged > 0, "{stdout}");
    assert_eq!(report.duplicates_answered, 0, "no kill, no duplicate: {stdout}");
    assert_eq!(report.latency_all_ms.count, report.batches_acknowledged);
    let verified = report.verified.as_ref().expect("verified");
    assert_eq!(verified.sessions_checked, report.sessions);
    let raw = report.raw.as_ref().expect("the raw baseline");
    assert_eq!(
        raw.rows, report.events_acknowledged,
        "every stored row, inserted again"
    );
    assert!(raw.rows_per_s > 0.0 && report.ingest_to_raw.is_some());
    let export = report.export.as_ref().expect("the export");
    assert_eq!(
        export.rows, report.events_acknowledged,
        "one row per stored event"
    );
}

#[test]
fn watchers_follow_one_live_session_after_another_behind_the_bots() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    // Sessions of about 30 batches every 50 ms: several end during the run.
    let (report, stdout) = loadtest(
        "--participants 6 --ramp 0.2 --duration 6 --interval-ms 50 --watchers 3",
        &db,
    );
    assert!(report.passed(), "{stdout}");
    let watch = report.watch.as_ref().expect("the watchers' report");
    assert_eq!(watch.watchers, 3);
    assert_eq!(watch.stream_errors, 0, "{stdout}");
    assert!(watch.sessions_watched >= 1, "{stdout}");
    assert!(
        watch.log_messages >= 3,
        "each watcher had the whole log first: {stdout}"
    );
    assert!(watch.batch_messages > 0, "{stdout}");
    assert!(
        watch.overview_messages >= 1,
        "the overview comes at once: {stdout}"
    );
    // Every batch message is matched to its bot's 200, or counted apart.
    assert_eq!(
        watch.lag_ms.count + watch.unmatched_batches,
        watch.batch_messages,
        "{stdout}"
    );
    assert!(watch.seen_before_ack <= watch.lag_ms.count);
    // Without --watchers, no viewer and no report of them.
    let quiet_db = dir.path().join("quiet.db");
    let (quiet, stdout) = loadtest("--participants 2 --ramp 0 --duration 0.5", &quiet_db);
    assert!(quiet.watch.is_none(), "{stdout}");
}
