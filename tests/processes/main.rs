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

/// A fresh database on the test server, by URL.
fn fresh_database() -> String {
    let server = postgres_server();
    let name = format!("p_{:032x}", rand::random::<u128>());
    let admin = server.clone();
    let create = name.clone();
    std::thread::spawn(move || {
        use sqlx::Connection;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        runtime.block_on(async {
            let mut conn = sqlx::PgConnection::connect(&admin).await.expect(NEEDS);
            sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {create}")))
                .execute(&mut conn)
                .await
                .unwrap();
        })
    })
    .join()
    .unwrap();
    let base = server.rsplit_once('/').map_or(server.as_str(), |(base, _)| base);
    format!("{base}/{name}")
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
    let deciders: BTreeSet<&str> = audit.iter().map(|a| a.decided_by.as_str()).collect();
    assert_eq!(deciders.len(), 2, "{deciders:?}");
    for pid in [a.pid(), b.pid()] {
        assert!(
            deciders.iter().any(|d| d.ends_with(&format!(":{pid}"))),
            "{deciders:?}"
        );
    }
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
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs PostgreSQL: SOPHIE_TEST_POSTGRES (cargo xtask test starts one)"]
async fn sigkill_of_one_process_under_load_loses_no_acknowledged_batch() {
    let db = fresh_database();
    let (mut a, b) = (serve(&db), serve(&db));
    let urls = [a.url().to_owned(), b.url().to_owned()];
    // Sessions on both processes, each sending its whole log in batches of
    // 25 and noting every acknowledged batch; those on the killed process
    // stop at their first failure.
    let players = (0..24u64).map(|i| {
        let url = urls[i as usize % 2].clone();
        tokio::spawn(async move {
            let mut player = player(&url, i);
            let created = match player.consent(&mut ()).await {
                Ok(created) => created,
                Err(_) => return None,
            };
            let session = Session::from(&created);
            let (plan, variant) = plan(&created, Teacher::Expert, StopRule::default()).unwrap();
            let log = shared::simulate::play(World::get(variant), &plan);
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
            Some((created.session_id, acknowledged))
        })
    });
    let players: Vec<_> = players.collect();
    tokio::time::sleep(Duration::from_millis(400)).await;
    a.signal(Signal::Kill).unwrap();
    a.wait().unwrap();
    let mut acknowledged = Vec::new();
    for player in players {
        if let Some(done) = player.await.unwrap() {
            acknowledged.push(done);
        }
    }
    assert!(
        acknowledged.iter().any(|(_, n)| *n > 0),
        "some batches were stored"
    );
    let store = open(&db).await;
    for (id, next_seq) in &acknowledged {
        let id = id.parse().unwrap();
        let row = store.session(&id).await.unwrap().expect("the session is stored");
        assert!(
            row.next_seq >= *next_seq as i64,
            "{id}: {} < {next_seq}",
            row.next_seq
        );
        let bodies = store.event_bodies(&id).await.unwrap();
        assert_eq!(bodies.len() as i64, row.event_count, "{id}");
        sophie_server::ingest::batch::replay_stored(World::get(row.variant), row.condition, None, &bodies)
            .unwrap_or_else(|e| panic!("{id}: {e}"));
    }
    // The other process went on serving all along, and still does.
    assert!(ApiClient::new(b.url()).create_session().await.is_ok());
}

/// The admin exports of a study, by file name.
async fn exports(url: &str) -> BTreeMap<&'static str, String> {
    let http = reqwest::Client::new();
    let mut files = BTreeMap::new();
    for file in ["sessions.csv", "events.csv", "measures.csv", "surveys.csv"] {
        let response = http
            .get(format!("{url}/admin/export/{file}"))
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
