//! Several `sophie serve` processes on one PostgreSQL database behave as one
//! server: balanced assignment across them, a batch stored once whichever
//! process gets it, nothing acknowledged lost when one is killed, and the
//! schema, the exports and `sophie db copy` the same on both databases.
//!
//! These need a PostgreSQL server: `SOPHIE_TEST_POSTGRES` names it (a
//! superuser URL; each test makes a database of its own). `cargo xtask test`
//! starts a throwaway one and runs them with `--include-ignored`; without
//! it they are ignored.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Duration;

use api_client::ApiClient;
use api_client::Session;
use api_client::player::{PlayOptions, Player, plan};
use api_client::served::{Served, Signal};
use futures_util::TryStreamExt;
use shared::World;
use shared::api::EventBatch;
use shared::simulate::{StopRule, Teacher};
use sophie_server::config::StudyDb;
use sophie_server::store::Store;
use sophie_server::store::copy::TABLES as COPIED_TABLES;

const TOKEN: &str = "processes-test-admin-token-0123456789abcdef";
const NEEDS: &str = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)";

fn postgres_server() -> String {
    std::env::var("SOPHIE_TEST_POSTGRES").expect(NEEDS)
}

#[path = "../support/postgres.rs"]
mod postgres_support;

/// A fresh database on the test server, by URL.
fn fresh_database() -> String {
    postgres_support::create_database(&postgres_server())
}

/// `sophie serve` on `db`, rate limits off (one address plays everyone)
/// and a rehearsal (bots play faster than real time).
fn serve(db: &str) -> Served {
    Served::command(env!("CARGO_BIN_EXE_sophie"), db)
        .args(["--admin-token", TOKEN, "--no-rate-limits", "--rehearsal"])
        .start()
        .expect("sophie serve starts")
}

fn sophie(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "sophie {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

async fn open(db: &str) -> Store {
    Store::open(&db.parse::<StudyDb>().unwrap()).await.unwrap()
}

fn batch(seq: u64, events: &[shared::Event]) -> EventBatch<&shared::Event> {
    EventBatch {
        seq,
        events: events.iter().collect(),
    }
}

fn player(url: &str, seed: u64) -> Player {
    Player::new(
        ApiClient::new(url),
        PlayOptions {
            batch_size: 25,
            seed,
            ..PlayOptions::default()
        },
    )
}

#[tokio::test]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn both_databases_have_the_same_tables_and_columns_and_the_copy_knows_them_all() {
    let dir = tempfile::tempdir().unwrap();
    let sqlite = Store::open(&StudyDb::File(dir.path().join("study.db")))
        .await
        .unwrap();
    let postgres = open(&fresh_database()).await;
    let tables = sqlite.tables().await.unwrap();
    assert_eq!(tables, postgres.tables().await.unwrap());
    let copied: BTreeSet<&str> = COPIED_TABLES.iter().map(|(t, _)| *t).collect();
    assert_eq!(tables.iter().map(String::as_str).collect::<BTreeSet<_>>(), copied);
    for (table, columns) in COPIED_TABLES {
        let names: Vec<String> = columns.iter().map(|(c, _)| (*c).to_owned()).collect();
        assert_eq!(
            sqlite.table_columns(table).await.unwrap(),
            names,
            "{table} on SQLite"
        );
        assert_eq!(
            postgres.table_columns(table).await.unwrap(),
            names,
            "{table} on PostgreSQL"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn two_hundred_parallel_consents_over_two_processes_are_balanced_within_one() {
    let db = fresh_database();
    let (a, b) = (serve(&db), serve(&db));
    let clients = [ApiClient::new(a.url()), ApiClient::new(b.url())];
    let consents = (0..200).map(|i| {
        let client = clients[i % 2].clone();
        tokio::spawn(async move { client.create_session().await.unwrap().condition })
    });
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for consent in consents {
        *counts.entry(consent.await.unwrap()).or_default() += 1;
    }
    assert_eq!(counts.len(), 4, "{counts:?}");
    let (min, max) = (counts.values().min().unwrap(), counts.values().max().unwrap());
    assert!(max - min <= 1, "{counts:?}");
    // The audit says which process decided each assignment: both did.
    let store = open(&db).await;
    let audit = store.recent_assignments(1000).await.unwrap();
    assert_eq!(audit.len(), 200);
    // One serialisable decision each: every consent saw all the earlier
    // ones, so the sessions it counted are 0, 1, …, 199, each once.
    let mut seen: Vec<u64> = audit
        .iter()
        .map(|a| {
            let counts: BTreeMap<String, u64> = serde_json::from_str(&a.counts).unwrap();
            counts.values().sum()
        })
        .collect();
    seen.sort_unstable();
    assert_eq!(seen, (0..200).collect::<Vec<u64>>());
    let deciders: BTreeSet<&str> = audit.iter().map(|a| a.decided_by.as_str()).collect();
    assert_eq!(deciders.len(), 2, "{deciders:?}");
    for pid in [a.pid(), b.pid()] {
        assert!(
            deciders.iter().any(|d| d.ends_with(&format!(":{pid}"))),
            "{deciders:?}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn consents_through_two_stores_are_one_decision_each_even_when_the_choice_is_slow() {
    use shared::{Condition, Variant};
    use sophie_server::clock::Timestamp;
    use sophie_server::config::AssignmentPolicy;
    use sophie_server::domain::SessionId;
    use sophie_server::store::NewSession;
    // Two stores on one database are two processes' pools. The choice
    // sleeps between the count and the insert, so that without one lock
    // over both, consents would count the same sessions and crowd into one
    // condition.
    let db = fresh_database();
    let stores = [open(&db).await, open(&db).await];
    let conditions = [Condition::Baseline, Condition::Guidance];
    let now = Timestamp::parse("2026-12-16T10:00:00.000Z").unwrap();
    let consents = (0..40).map(|i| {
        let store = stores[i % 2].clone();
        tokio::spawn(async move {
            let new = NewSession {
                id: SessionId::new(),
                token_hash: format!("token {i}"),
                variant: Variant::Online,
                seed: i as u64,
                now,
                rehearsal: false,
                preview: false,
                pilot: false,
                language: sophie_server::locale::Language::En,
                recruit: None,
            };
            store
                .create_session(new, &conditions, now, None, |counts| {
                    std::thread::sleep(Duration::from_millis(10));
                    sophie_server::assign::assign(AssignmentPolicy::Balanced, counts, &mut rand::rng())
                })
                .await
                .unwrap()
                .created()
                .expect("a session")
        })
    });
    let mut seen = Vec::new();
    let mut by_condition: BTreeMap<Condition, usize> = BTreeMap::new();
    for consent in consents.collect::<Vec<_>>() {
        let assignment = consent.await.unwrap();
        seen.push(assignment.counts.iter().map(|(_, n)| n).sum::<u64>());
        *by_condition.entry(assignment.condition).or_default() += 1;
    }
    seen.sort_unstable();
    assert_eq!(
        seen,
        (0..40).collect::<Vec<u64>>(),
        "each consent saw every earlier one"
    );
    assert_eq!(by_condition.values().collect::<Vec<_>>(), [&20, &20]);
}

#[tokio::test]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn a_batch_sent_to_one_process_and_retried_on_the_other_is_stored_once() {
    let db = fresh_database();
    let (a, b) = (serve(&db), serve(&db));
    let (on_a, on_b) = (ApiClient::new(a.url()), ApiClient::new(b.url()));
    let created = on_a.create_session().await.unwrap();
    let session = Session::from(&created);
    let (plan, variant) = plan(&created, Teacher::Expert, StopRule::default()).unwrap();
    let log = shared::simulate::play(World::get(variant), &plan);
    let first = &log[..25];
    // A batch that does not follow from the log is refused alike by both,
    // with the same answer, and stores nothing.
    let unfollowed = &log[1..26];
    let refused_a = on_a
        .post_batch(&session, &batch(0, unfollowed))
        .await
        .unwrap_err();
    let refused_b = on_b
        .post_batch(&session, &batch(0, unfollowed))
        .await
        .unwrap_err();
    assert_eq!(refused_a.status(), Some(422), "{refused_a:?}");
    assert_eq!(
        (refused_a.status(), refused_a.code()),
        (refused_b.status(), refused_b.code())
    );
    let stored = on_a.post_batch(&session, &batch(0, first)).await.unwrap();
    assert!(!stored.duplicate);
    let again = on_b.post_batch(&session, &batch(0, first)).await.unwrap();
    assert!(again.duplicate, "{again:?}");
    assert_eq!(
        (again.accepted, again.next_seq),
        (stored.accepted, stored.next_seq)
    );
    // The same seq with other content is a conflict on either process.
    let other = on_b
        .post_batch(&session, &batch(0, &log[..24]))
        .await
        .unwrap_err();
    assert_eq!(other.status(), Some(409), "{other:?}");
    // A gap is refused alike, and the next batch goes on from the other process.
    let gap = on_a
        .post_batch(&session, &batch(2, &log[25..50]))
        .await
        .unwrap_err();
    assert_eq!(gap.status(), Some(409), "{gap:?}");
    let next = on_b.post_batch(&session, &batch(1, &log[25..50])).await.unwrap();
    assert_eq!(next.next_seq, 2);
    let store = open(&db).await;
    let id = created.session_id.parse().unwrap();
    assert_eq!(store.event_count(&id).await.unwrap(), 50);
    assert_eq!(store.batch_records(&id).await.unwrap().len(), 2);
    // Both processes serve the session's stored log back.
    assert_eq!(on_a.session(&session).await.unwrap().events.len(), 50);
    assert_eq!(on_b.session(&session).await.unwrap().events.len(), 50);
    // The same batch at the same moment on both: one stores it, the other
    // waits for that commit and answers that it is stored.
    for _ in 0..20 {
        let created = on_a.create_session().await.unwrap();
        let session = Session::from(&created);
        let (bot, variant) =
            api_client::player::plan(&created, Teacher::Expert, StopRule::default()).unwrap();
        let log = shared::simulate::play(World::get(variant), &bot);
        let first = batch(0, &log[..25]);
        let (from_a, from_b) = tokio::join!(
            on_a.post_batch(&session, &first),
            on_b.post_batch(&session, &first)
        );
        let (from_a, from_b) = (from_a.unwrap(), from_b.unwrap());
        assert!(from_a.duplicate != from_b.duplicate, "{from_a:?} {from_b:?}");
        let id = created.session_id.parse().unwrap();
        assert_eq!(store.event_count(&id).await.unwrap(), 25);
    }
}

#[tokio::test]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn a_sign_in_on_one_process_works_on_the_other_and_signing_out_ends_it_on_both() {
    let db = fresh_database();
    let (a, b) = (serve(&db), serve(&db));
    let http = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let signed_in = http
        .post(format!("{}/admin/login", a.url()))
        .form(&[("token", TOKEN)])
        .send()
        .await
        .unwrap();
    let cookie = signed_in
        .headers()
        .get_all(reqwest::header::SET_COOKIE)
        .iter()
        .map(|v| v.to_str().unwrap().split(';').next().unwrap().to_owned())
        .find(|c| c.starts_with("sophie_admin="))
        .expect("the sign-in cookie");
    let overview = |url: &str| {
        http.get(format!("{url}/admin/api/overview"))
            .header(reqwest::header::COOKIE, &cookie)
            .send()
    };
    assert_eq!(
        overview(b.url()).await.unwrap().status(),
        200,
        "signed in on the other process"
    );
    let out = http
        .post(format!("{}/admin/logout", b.url()))
        .header(reqwest::header::COOKIE, &cookie)
        .send()
        .await
        .unwrap();
    assert!(
        out.status().is_redirection() || out.status().is_success(),
        "{}",
        out.status()
    );
    assert_eq!(
        overview(a.url()).await.unwrap().status(),
        401,
        "signed out on both"
    );
}

/// Each process keeps the analyses it computed, keyed by the version of the
/// data it reads from the database at every request (issue 16): a change
/// made through the other process shows in its next answer.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn an_analysis_kept_by_one_process_follows_a_change_made_through_the_other() {
    let db = fresh_database();
    let filled = sophie(&["simulate", "--teacher", "expert", "--sessions", "8", "--db", &db]);
    assert!(filled.contains("8 simulated participants"), "{filled}");
    let (a, b) = (serve(&db), serve(&db));
    let http = reqwest::Client::new();
    let analysis = |url: String| {
        let http = http.clone();
        async move {
            let response = http
                .get(format!("{url}/admin/analysis?format=json"))
                .bearer_auth(TOKEN)
                .send()
                .await
                .unwrap();
            assert_eq!(response.status(), 200);
            response.text().await.unwrap()
        }
    };
    let (a_url, b_url) = (a.url().to_owned(), b.url().to_owned());
    let first = analysis(a_url.clone()).await;
    assert!(analysis(a_url.clone()).await == first, "asked again, other bytes");
    assert!(
        analysis(b_url.clone()).await == first,
        "the other process, other bytes"
    );

    let report: serde_json::Value = serde_json::from_str(&first).unwrap();
    let session = report["findings"]["participants"][0]["session_id"]
        .as_str()
        .unwrap()
        .to_owned();
    let excluded = http
        .post(format!("{b_url}/admin/sessions/{session}/exclude"))
        .bearer_auth(TOKEN)
        .json(&serde_json::json!({"reason": "excluded through the other"}))
        .send()
        .await
        .unwrap();
    assert!(excluded.status().is_success(), "{}", excluded.status());
    let after = analysis(a_url.clone()).await;
    assert!(
        after != first,
        "the exclusion through the other process is not seen"
    );
    assert!(after.contains("excluded: excluded through the other"));
    assert!(analysis(b_url.clone()).await == after);

    let played = sophie(&[
        "simulate",
        "--teacher",
        "expert",
        "--sessions",
        "1",
        "--into",
        &b_url,
    ]);
    assert!(played.contains("1 simulated participants"), "{played}");
    let grown = analysis(a_url.clone()).await;
    assert!(
        grown != after,
        "the new participant through the other process is not seen"
    );
    assert!(analysis(b_url).await == grown);
}

/// What one bot got stored: the index of its process, its session, the
/// `next_seq` of its last acknowledged batch, and the batches of its log.
type Acknowledged = (usize, String, u64, u64);

/// Bots on the processes at `urls` in turn, each sending its whole log in
/// batches of 25 and noting what was acknowledged; a bot whose process goes
/// away stops at its first failure.
fn bots(urls: &[String], count: u64) -> Vec<tokio::task::JoinHandle<Option<Acknowledged>>> {
    (0..count)
        .map(|i| {
            let home = i as usize % urls.len();
            let url = urls[home].clone();
            tokio::spawn(async move {
                let mut player = player(&url, i);
                let created = player.consent(&mut ()).await.ok()?;
                let session = Session::from(&created);
                let (plan, variant) = plan(&created, Teacher::Expert, StopRule::default()).unwrap();
                let log = shared::simulate::play(World::get(variant), &plan);
                let batches = log.chunks(25).count() as u64;
                let mut acknowledged = 0;
                for (seq, events) in log.chunks(25).enumerate() {
                    match player
                        .client()
                        .post_batch(&session, &batch(seq as u64, events))
                        .await
                    {
                        Ok(answer) => acknowledged = answer.next_seq,
                        Err(_) => break,
                    }
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
                Some((home, created.session_id, acknowledged, batches))
            })
        })
        .collect()
}

async fn finished(bots: Vec<tokio::task::JoinHandle<Option<Acknowledged>>>) -> Vec<Acknowledged> {
    let mut done = Vec::new();
    for bot in bots {
        done.extend(bot.await.unwrap());
    }
    done
}

/// Every acknowledged batch is stored, and every stored log (of every
/// session, acknowledged or not) replays through `shared`.
async fn nothing_acknowledged_is_lost(db: &str, acknowledged: &[Acknowledged]) {
    let store = open(db).await;
    for (_, id, next_seq, _) in acknowledged {
        let row = store
            .session(&id.parse().unwrap())
            .await
            .unwrap()
            .expect("the session is stored");
        assert!(
            row.next_seq >= *next_seq as i64,
            "{id}: {} < {next_seq}",
            row.next_seq
        );
    }
    let sessions: Vec<_> = store.stream_session_rows().try_collect().await.unwrap();
    assert!(sessions.len() >= acknowledged.len());
    for row in sessions {
        let bodies = store.event_bodies(&row.id).await.unwrap();
        assert_eq!(bodies.len() as i64, row.event_count, "{}", row.id);
        sophie_server::ingest::batch::replay_stored(World::get(row.variant), row.condition, None, &bodies)
            .unwrap_or_else(|e| panic!("{}: {e}", row.id));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn sigkill_of_one_process_under_load_loses_no_acknowledged_batch() {
    let db = fresh_database();
    let (mut a, b) = (serve(&db), serve(&db));
    let bots = bots(&[a.url().to_owned(), b.url().to_owned()], 24);
    tokio::time::sleep(Duration::from_millis(400)).await;
    a.signal(Signal::Kill).unwrap();
    a.wait().unwrap();
    let acknowledged = finished(bots).await;
    assert!(
        acknowledged.iter().any(|(_, _, n, _)| *n > 0),
        "some batches were stored"
    );
    nothing_acknowledged_is_lost(&db, &acknowledged).await;
    // The other process went on serving all along, and still does.
    assert!(ApiClient::new(b.url()).create_session().await.is_ok());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn a_graceful_stop_of_one_process_loses_nothing_while_the_other_goes_on() {
    let db = fresh_database();
    let (mut a, b) = (serve(&db), serve(&db));
    let urls = [a.url().to_owned(), b.url().to_owned()];
    let bots = bots(&urls, 24);
    tokio::time::sleep(Duration::from_millis(400)).await;
    a.signal(Signal::Term).unwrap();
    assert!(a.wait().unwrap().success(), "a stop on SIGTERM is a clean exit");
    let acknowledged = finished(bots).await;
    nothing_acknowledged_is_lost(&db, &acknowledged).await;
    // Every bot of the process that stayed sent its whole log.
    let on_b: Vec<_> = acknowledged.iter().filter(|(home, ..)| *home == 1).collect();
    assert_eq!(on_b.len(), 12);
    for (_, id, next_seq, batches) in on_b {
        assert_eq!(next_seq, batches, "{id} on the process that stayed");
    }
}

/// The admin exports of a study and its analysis (CSV), by name.
async fn exports(url: &str) -> BTreeMap<&'static str, String> {
    let http = reqwest::Client::new();
    let mut files = BTreeMap::new();
    for file in [
        "sessions.csv",
        "events.csv",
        "measures.csv",
        "surveys.csv",
        "analysis",
    ] {
        let path = match file {
            "analysis" => "/admin/analysis?format=csv".to_owned(),
            csv => format!("/admin/export/{csv}"),
        };
        let response = http
            .get(format!("{url}{path}"))
            .bearer_auth(TOKEN)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), 200, "{file}");
        files.insert(file, response.text().await.unwrap());
    }
    files
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn a_study_copied_to_postgres_and_back_exports_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.db");
    let file = file.to_str().unwrap();
    let filled = sophie(&["simulate", "--teacher", "expert", "--sessions", "6", "--db", file]);
    assert!(filled.contains("6 simulated participants"), "{filled}");
    let pg = fresh_database();
    let copied = sophie(&["db", "copy", "--from", file, "--to", &pg]);
    assert!(
        copied.contains("every log replays on the target (6 sessions)"),
        "{copied}"
    );
    let back = dir.path().join("back.db");
    let back = back.to_str().unwrap();
    sophie(&["db", "copy", "--from", &pg, "--to", back]);
    // A second copy into a database that holds a study is refused.
    let refused = std::process::Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(["db", "copy", "--from", file, "--to", &pg])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("already holds a study"));
    let mut seen = Vec::new();
    for db in [file, pg.as_str(), back] {
        let server = serve(db);
        seen.push(exports(server.url()).await);
    }
    assert_eq!(seen[0], seen[1], "SQLite and PostgreSQL");
    assert_eq!(seen[0], seen[2], "SQLite, PostgreSQL, SQLite");
    assert_eq!(seen[0]["sessions.csv"].lines().count(), 7);
    let store = open(&pg).await;
    let rows: Vec<_> = store.stream_session_rows().try_collect().await.unwrap();
    assert_eq!(rows.len(), 6);
    assert!(Path::new(back).is_file());
}
