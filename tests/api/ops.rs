//! Running the server: `/healthz`, `/readyz` (also on a read-only
//! database), `/metrics` (who may read it, and that its counts are what the
//! server stored), `sophie backup` while bots keep sending, and the systemd
//! unit of `deploy/`.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use api_client::player::{Delivery, Observer, plan};
use api_client::{ApiClient, PlayOptions, Player, Session};
use reqwest::header::{AUTHORIZATION, CONTENT_TYPE, RETRY_AFTER};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use shared::api::BatchAccepted;
use shared::simulate::{StopRule, Teacher, play};
use shared::{Event, World};

use crate::faults::{SmallDisk, needs_root};
use crate::helpers::{
    TestApp, as_sent, eventually, postgres_server, serve, spawn_app, spawn_app_with_server,
};

/// Whether the study database is an SQLite file; else says on stderr that
/// `test` (which reads or copies SQLite's files) is skipped.
fn on_sqlite(test: &str) -> bool {
    let sqlite = postgres_server().is_none();
    if !sqlite {
        eprintln!("skipped: {test} copies or breaks an SQLite file; SQLite only");
    }
    sqlite
}

/// The samples of an OpenMetrics text: series (name and labels) -> value.
pub(crate) fn samples(text: &str) -> HashMap<String, f64> {
    text.lines()
        .filter(|line| !line.starts_with('#') && !line.is_empty())
        .map(|line| {
            let (series, value) = line.rsplit_once(' ').expect("a sample");
            (series.to_owned(), value.parse().expect("a number"))
        })
        .collect()
}

/// `/metrics` as this machine reads it (a loopback client, no token).
async fn metrics(app: &TestApp) -> HashMap<String, f64> {
    let response = app.request(Method::GET, "/metrics").send().await.unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    samples(&response.text().await.unwrap())
}

#[tokio::test]
async fn healthz_says_alive_and_readyz_says_ready() {
    let app = spawn_app().await;
    for (path, status) in [("/healthz", "alive"), ("/readyz", "ready"), ("/readyz", "ready")] {
        let response = app.request(Method::GET, path).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{path}");
        assert_eq!(
            response.json::<Value>().await.unwrap(),
            json!({ "status": status })
        );
    }
}

#[tokio::test]
async fn readyz_is_a_503_that_says_read_only_when_the_database_cannot_take_a_write() {
    let test = "readyz_is_a_503_that_says_read_only_when_the_database_cannot_take_a_write";
    if !on_sqlite(test) || !needs_root(test) {
        return;
    }
    let disk = SmallDisk::mount("32m");
    let db = disk.path.join("study.db");
    let env = [("SOPHIE_RATE_LIMITS", "false"), ("SOPHIE_REHEARSAL", "true")];
    // A study under way, its server killed (a clean stop would remove the WAL,
    // without which SQLite cannot open the file on a read-only disk: faults.rs).
    {
        let mut server = serve(&db, &env);
        ApiClient::new(server.url())
            .create_session()
            .await
            .expect("a session");
        server.kill().unwrap();
    }
    disk.remount_read_only();
    let server = serve(&db, &env);
    let http = reqwest::Client::new();
    let get = |path: &str| http.get(format!("{}{path}", server.url())).send();

    let alive = get("/healthz").await.unwrap();
    assert_eq!(alive.status(), StatusCode::OK, "the process answers");
    let ready = get("/readyz").await.unwrap();
    assert_eq!(ready.status(), StatusCode::SERVICE_UNAVAILABLE);
    assert!(ready.headers().contains_key(RETRY_AFTER));
    let body: Value = ready.json().await.unwrap();
    assert_eq!(body["error"], "unavailable", "{body}");
    assert!(body["message"].as_str().unwrap().contains("read-only"), "{body}");

    let text = get("/metrics").await.unwrap().text().await.unwrap();
    let samples = samples(&text);
    assert!(
        samples.get(r#"sophie_database_errors_total{kind="read_only"}"#) >= Some(&1.0),
        "{text}"
    );
}

#[tokio::test]
async fn metrics_are_for_this_machine_or_the_admin_token() {
    let app = spawn_app().await;
    // The test's client is on this machine.
    let local = app.request(Method::GET, "/metrics").send().await.unwrap();
    assert_eq!(local.status(), StatusCode::OK);
    let content_type = local.headers()[CONTENT_TYPE].to_str().unwrap().to_owned();
    assert!(
        content_type.starts_with("application/openmetrics-text"),
        "{content_type}"
    );
    assert!(local.text().await.unwrap().ends_with("# EOF\n"));

    // Through a proxy (its headers), the peer on this machine is not the client.
    let proxied = || {
        app.request(Method::GET, "/metrics")
            .header("x-forwarded-for", "203.0.113.9")
    };
    for refused in [
        proxied(),
        proxied().header(AUTHORIZATION, "Bearer not-the-admin-token"),
    ] {
        let response = refused.send().await.unwrap();
        assert_eq!(response.status(), StatusCode::UNAUTHORIZED);
        let body: Value = response.json().await.unwrap();
        assert_eq!(body["error"], "unauthorized", "{body}");
    }
    let with_token = proxied()
        .header(AUTHORIZATION, format!("Bearer {}", app.admin_token))
        .send()
        .await
        .unwrap();
    assert_eq!(with_token.status(), StatusCode::OK);
}

#[tokio::test]
async fn after_bots_play_the_metrics_count_what_the_server_stored_by_route_template() {
    let app = spawn_app_with_server(|s| s.rate_limits.enabled = false, |_| {}).await;
    let client = ApiClient::new(&app.url);
    let mut sessions = Vec::new();
    for seed in 0..2 {
        let created = client.create_session().await.expect("a session");
        let session = Session::from(&created);
        let (plan, variant) = plan(&created, Teacher::Expert, StopRule::default()).unwrap();
        let log = play(World::get(variant), &plan);
        app.keep_pace(&session.id, &json!({ "events": log })).await;
        let options = PlayOptions {
            batch_size: 16,
            seed,
            ..PlayOptions::default()
        };
        let delivered = Player::new(client.clone(), options)
            .send_log(&session, &log, &mut ())
            .await
            .expect("every batch stored");
        assert!(delivered.complete);
        assert_eq!(delivered.duplicates, 0);
        sessions.push(session);
    }
    for path in ["/api/no-such-route", "/static/no-such-file.css"] {
        let unknown = app.request(Method::GET, path).send().await.unwrap();
        assert_eq!(unknown.status(), StatusCode::NOT_FOUND, "{path}");
    }

    // What the server stored, as the researcher reads it.
    let exported = app.export("/admin/export/sessions.csv").await;
    let events: f64 = exported
        .rows
        .iter()
        .map(|row| row[exported.column("events")].parse::<f64>().unwrap())
        .sum();
    let mut batches = 0.0;
    for session in &sessions {
        batches += client.session(session).await.unwrap().next_seq as f64;
    }
    assert!(
        batches > 10.0 && events > batches,
        "{batches} batches, {events} events"
    );

    let metrics = metrics(&app).await;
    let value = |series: &str| *metrics.get(series).unwrap_or_else(|| panic!("no {series}"));
    assert_eq!(value("sophie_batches_stored_total"), batches);
    assert_eq!(value("sophie_events_stored_total"), events);
    assert_eq!(
        value("sophie_batch_seconds_count"),
        batches,
        "one observation per batch"
    );
    assert_eq!(value(r#"sophie_batch_seconds_bucket{le="+Inf"}"#), batches);
    assert!(value("sophie_batch_seconds_sum") > 0.0);
    assert_eq!(
        value("sophie_batch_queue"),
        0.0,
        "nothing waits once every batch is answered"
    );
    assert_eq!(
        value(r#"sophie_http_requests_total{route="/api/sessions/{id}/events",method="POST",status="200"}"#),
        batches
    );
    assert_eq!(
        value(r#"sophie_http_requests_total{route="/api/sessions",method="POST",status="201"}"#),
        2.0
    );
    assert_eq!(
        value(r#"sophie_http_requests_total{route="unmatched",method="GET",status="404"}"#),
        1.0
    );
    assert_eq!(
        value(r#"sophie_http_requests_total{route="/static/{*path}",method="GET",status="404"}"#),
        1.0
    );
    assert!(
        !metrics
            .keys()
            .any(|k| k.starts_with("sophie_database_errors_total"))
    );
    // Templates only: no session's id in any label.
    for series in metrics.keys() {
        for session in &sessions {
            assert!(!series.contains(&session.id), "{series}");
        }
    }
}

/// A batch acknowledged to a bot, and when.
#[derive(Debug, Clone, Copy)]
struct Ack {
    seq: u64,
    events: usize,
    at: Instant,
}

/// Every session the bots started, with its log and its acknowledged batches.
#[derive(Debug, Default)]
struct Sent {
    sessions: Vec<(Session, Vec<Event>)>,
    acks: HashMap<String, Vec<Ack>>,
}

/// A bot's observer: writes down each acknowledgment, and stops the
/// session's batches once `stop` is set.
struct Recorder {
    session_id: String,
    sent: Arc<Mutex<Sent>>,
    stop: Arc<AtomicBool>,
}

impl Observer for Recorder {
    fn may_send(&mut self, _seq: u64) -> bool {
        !self.stop.load(Ordering::SeqCst)
    }

    fn acknowledged(&mut self, events: &[Event], answer: &BatchAccepted, _delivery: &Delivery) {
        assert!(!answer.duplicate);
        let ack = Ack {
            seq: answer.next_seq - 1,
            events: events.len(),
            at: Instant::now(),
        };
        let mut sent = self.sent.lock().unwrap();
        sent.acks.entry(self.session_id.clone()).or_default().push(ack);
    }
}

/// A bot participant: session after session, small batches a few
/// milliseconds apart, until `stop` is set.
async fn keep_playing(client: ApiClient, bot: u64, sent: Arc<Mutex<Sent>>, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::SeqCst) {
        let created = client.create_session().await.expect("a session");
        let session = Session::from(&created);
        let (plan, variant) = plan(&created, Teacher::Expert, StopRule::default()).unwrap();
        let log = play(World::get(variant), &plan);
        sent.lock().unwrap().sessions.push((session.clone(), log.clone()));
        let options = PlayOptions {
            batch_size: 8,
            interval: Duration::from_millis(5),
            seed: bot,
            ..PlayOptions::default()
        };
        let mut recorder = Recorder {
            session_id: session.id.clone(),
            sent: sent.clone(),
            stop: stop.clone(),
        };
        Player::new(client.clone(), options)
            .send_log(&session, &log, &mut recorder)
            .await
            .expect("every batch stored");
    }
}

/// `sophie` with `args`, run to its end.
fn sophie(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(args)
        .output()
        .expect("sophie runs")
}

#[tokio::test]
async fn a_backup_taken_while_bots_send_holds_every_batch_acknowledged_before_it_began() {
    if !on_sqlite("a_backup_taken_while_bots_send_holds_every_batch_acknowledged_before_it_began") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    let copy = dir.path().join("backup").join("copy.db");
    std::fs::create_dir_all(copy.parent().unwrap()).unwrap();
    let env = [("SOPHIE_RATE_LIMITS", "false"), ("SOPHIE_REHEARSAL", "true")];
    let server = serve(&db, &env);
    let client = ApiClient::new(server.url());
    let sent = Arc::new(Mutex::new(Sent::default()));
    let stop = Arc::new(AtomicBool::new(false));
    let bots: Vec<_> = (0..6)
        .map(|bot| tokio::spawn(keep_playing(client.clone(), bot, sent.clone(), stop.clone())))
        .collect();
    // Under way: each bot has batches stored, 60 in all.
    let under_way = || {
        let sent = sent.lock().unwrap();
        sent.acks.len() >= 6 && sent.acks.values().map(Vec::len).sum::<usize>() >= 60
    };
    eventually("the bots have sent 60 batches", Duration::from_secs(60), || {
        std::future::ready(under_way())
    })
    .await;

    let began = Instant::now();
    let output = {
        let (db, copy) = (db.clone(), copy.clone());
        tokio::task::spawn_blocking(move || {
            sophie(&[
                "backup".as_ref(),
                "--db".as_ref(),
                db.as_os_str(),
                "--to".as_ref(),
                copy.as_os_str(),
            ])
        })
        .await
        .unwrap()
    };
    let ended = Instant::now();
    stop.store(true, Ordering::SeqCst);
    for bot in bots {
        bot.await.unwrap();
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: Vec<&str> = stdout.lines().collect();
    assert_eq!(summary.len(), 1, "one line: {stdout}");
    assert!(summary[0].starts_with("backed up "), "{stdout}");
    for word in [
        " sessions, ",
        " events, ",
        " bytes; integrity ok, every log replays",
    ] {
        assert!(summary[0].contains(word), "{stdout}");
    }
    // The bots have stopped: what they sent is the test's alone now.
    let sent = std::mem::take(&mut *sent.lock().unwrap());
    let during = sent
        .acks
        .values()
        .flatten()
        .filter(|ack| ack.at > began && ack.at < ended)
        .count();
    assert!(during > 0, "batches were acknowledged while the backup ran");
    let before = sent.acks.values().flatten().filter(|ack| ack.at < began).count();
    eprintln!(
        "{}\n  {before} batches acknowledged before the backup began, {during} while it ran ({:?})",
        summary[0],
        ended - began
    );

    let analysis = sophie(&["analyze".as_ref(), "--db".as_ref(), copy.as_os_str()]);
    assert!(
        analysis.status.success(),
        "the copy is a study `sophie analyze` reads: {}",
        String::from_utf8_lossy(&analysis.stderr)
    );
    // The copy, served: every batch acknowledged before the backup began is
    // there, and what is there is the bots' logs.
    let copy_served = serve(&copy, &env);
    let restored = ApiClient::new(copy_served.url());
    let mut checked = 0;
    for (session, log) in &sent.sessions {
        // A session consented as the bots stopped has no batch at all.
        let before: Vec<&Ack> = sent
            .acks
            .get(&session.id)
            .into_iter()
            .flatten()
            .filter(|ack| ack.at < began)
            .collect();
        let Some(last) = before.iter().map(|ack| ack.seq).max() else {
            continue;
        };
        let events: usize = before.iter().map(|ack| ack.events).sum();
        let view = restored
            .session(session)
            .await
            .expect("the session is in the copy");
        assert!(
            view.next_seq > last,
            "{}: batch {last} is in the copy",
            session.id
        );
        assert!(view.events.len() >= events, "{}", session.id);
        assert_eq!(
            as_sent(&Value::Array(view.events.clone())),
            serde_json::to_value(&log[..view.events.len()]).unwrap()
        );
        checked += 1;
    }
    assert!(
        checked >= 6,
        "every bot had batches acknowledged before the backup"
    );
}

#[test]
fn backup_refuses_an_existing_target_the_study_itself_and_a_postgres_study() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    std::fs::write(&db, b"").unwrap();
    let taken = dir.path().join("taken.db");
    std::fs::write(&taken, b"keep me").unwrap();
    let refusal = |db: &std::ffi::OsStr, to: &Path, says: &str| {
        let output = sophie(&[
            "backup".as_ref(),
            "--db".as_ref(),
            db,
            "--to".as_ref(),
            to.as_os_str(),
        ]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{stderr}");
        assert!(stderr.contains(says), "{says}: {stderr}");
    };
    refusal(db.as_os_str(), &taken, "already exists");
    assert_eq!(std::fs::read(&taken).unwrap(), b"keep me");
    refusal(db.as_os_str(), &db, "the study database itself");
    refusal(
        "postgres://sophie@127.0.0.1:1/study".as_ref(),
        &dir.path().join("new.db"),
        "pg_dump",
    );
    refusal(
        dir.path().join("missing.db").as_os_str(),
        &dir.path().join("new.db"),
        "no study database",
    );
    assert!(!dir.path().join("new.db").exists());
}

#[test]
fn the_systemd_unit_passes_systemd_analyze_verify() {
    let Some(analyze) = ["/usr/bin/systemd-analyze", "/bin/systemd-analyze"]
        .into_iter()
        .map(Path::new)
        .find(|p| p.exists())
    else {
        eprintln!("skipped: the_systemd_unit_passes_systemd_analyze_verify needs systemd-analyze");
        return;
    };
    let unit =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/sophie.service")).unwrap();
    let installed = "/usr/local/bin/sophie";
    assert!(unit.contains(&format!(
        "ExecStart={installed} serve --study /etc/sophie/study.toml"
    )));
    // verify checks that ExecStart's binary exists: this build's stands in.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sophie.service");
    std::fs::write(&path, unit.replace(installed, env!("CARGO_BIN_EXE_sophie"))).unwrap();
    let output = Command::new(analyze)
        .arg("verify")
        .arg(&path)
        .output()
        .expect("systemd-analyze runs");
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(output.status.success(), "{said}");
    // Unknown keys are warnings only, named by the unit's path.
    assert!(!said.contains("sophie.service"), "{said}");
}
