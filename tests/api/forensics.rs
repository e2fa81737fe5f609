//! What an attacker holding the raw files (`study.db` and `study.db-wal`)
//! can read back: nothing of a withdrawn session, and no pairing of raffle
//! e-mails with sessions better than chance.

use std::path::Path;

use reqwest::{Method, StatusCode};

use sophie_server::store::Store;

use crate::helpers::{TestApp, eventually, short_plan, spawn_app};

/// The database file and its WAL (a missing WAL is empty) as text of the
/// same length: ASCII stays, every other byte is a NUL (SQLite stores text
/// as UTF-8, and every needle here is ASCII).
struct RawFiles {
    db: String,
    wal: String,
    /// The WAL's page size, from its header (0 without one).
    wal_page_size: usize,
}

impl RawFiles {
    fn read(app: &TestApp) -> RawFiles {
        RawFiles::of(&app.db_path())
    }

    fn of(db: &Path) -> RawFiles {
        let wal = std::fs::read(db.with_file_name("study.db-wal")).unwrap_or_default();
        let ascii = |bytes: &[u8]| -> String {
            bytes
                .iter()
                .map(|&b| if b.is_ascii() { char::from(b) } else { '\0' })
                .collect()
        };
        RawFiles {
            db: ascii(&std::fs::read(db).expect("the database file")),
            wal_page_size: wal
                .get(8..12)
                .map_or(0, |b| u32::from_be_bytes(b.try_into().unwrap()) as usize),
            wal: ascii(&wal),
        }
    }

    fn hold(&self, needle: &str) -> bool {
        self.db.contains(needle) || self.wal.contains(needle)
    }

    /// The index of the WAL frame at byte `offset`: after the WAL's 32-byte
    /// header, frames of a 24-byte header and a page.
    fn wal_frame(&self, offset: usize) -> usize {
        offset.saturating_sub(32) / (24 + self.wal_page_size)
    }
}

fn offsets(text: &str, needle: &str) -> Vec<usize> {
    text.match_indices(needle).map(|(i, _)| i).collect()
}

#[tokio::test]
async fn a_withdrawn_session_leaves_no_trace_in_the_database_file_or_its_wal() {
    let app = spawn_app().await;
    let keep = app.surveyed_session(Some("keep@example.org")).await;
    let gone = app.consent().await;
    let log = shared::simulate::play(gone.world(), &short_plan(&gone));
    // Small batches: many updates of the session's row, each of which
    // used to leave a copy of it behind.
    app.send_log(&gone, &log, 4).await;
    let comment = "my words alone, 4f1c9e: please forget them";
    app.submit_survey(&gone, 3, comment).await;
    let token_hash = sophie_server::domain::SessionToken::parse(&gone.token)
        .unwrap()
        .hash();
    // Its event bodies that no other session has (the kept one could play
    // the same action at the same time).
    let kept_bodies = app.store.event_bodies(&keep.id.parse().unwrap()).await.unwrap();
    let own_bodies: Vec<String> = app
        .store
        .event_bodies(&gone.id.parse().unwrap())
        .await
        .unwrap()
        .into_iter()
        .filter(|b| !kept_bodies.iter().any(|k| k.contains(b.as_str())))
        .collect();
    assert!(own_bodies.len() > 10, "{} bodies of its own", own_bodies.len());
    let mut traces = vec![gone.id.clone(), token_hash, comment.to_owned()];
    traces.extend(own_bodies);

    // The search finds them before the withdrawal.
    let files = RawFiles::read(&app);
    for trace in &traces {
        assert!(
            files.hold(trace),
            "before the withdrawal, `{trace}` is in the files"
        );
    }

    let response = app.session_api(Method::DELETE, &gone, "").send().await.unwrap();
    assert_eq!(response.status(), StatusCode::NO_CONTENT);
    let files = RawFiles::read(&app);
    for trace in &traces {
        assert!(
            !files.db.contains(trace.as_str()),
            "the database file still holds `{trace}`"
        );
        assert!(
            !files.wal.contains(trace.as_str()),
            "the WAL still holds `{trace}`"
        );
    }
    assert!(files.hold(&keep.id), "the other session stays");
}

/// Sessions that enter the raffle in the pairing test.
const ENTRANTS: usize = 16;

/// The most correct pairings any one order may give. A random pairing of 16
/// has k right with probability about e^-1/k! (its fixed points are close to
/// Poisson(1)): 1 right on average, 8 or more with probability 1.0e-5. The
/// attacker tries at most 14 orders, so a storage that keeps no order fails this
/// test about once in 7,000 runs at worst (the union bound), while an order
/// that follows the sessions' gives 16 of 16.
const MOST_RIGHT_BY_CHANCE: usize = 7;

/// The attacker: every order of the e-mails it can see in the files, each
/// read forwards and backwards. Each is a list of e-mails, first to last;
/// an order that does not show every e-mail is left out.
fn visible_orders(files: &RawFiles, copy: &Path, emails: &[String]) -> Vec<(String, Vec<String>)> {
    let mut orders: Vec<(String, Vec<String>)> = Vec::new();
    let mut by_key = |name: &str, key: &dyn Fn(&str) -> Option<usize>| {
        let keys: Option<Vec<(usize, &String)>> = emails.iter().map(|e| Some((key(e)?, e))).collect();
        if let Some(mut keys) = keys {
            keys.sort();
            orders.push((
                name.to_owned(),
                keys.into_iter().map(|(_, e)| e.clone()).collect(),
            ));
        }
    };
    let (db, wal) = (&files.db, &files.wal);
    by_key("first offset in the database", &|e| {
        offsets(db, e).first().copied()
    });
    by_key("last offset in the database", &|e| offsets(db, e).last().copied());
    by_key("first offset in the WAL", &|e| offsets(wal, e).first().copied());
    by_key("last offset in the WAL", &|e| offsets(wal, e).last().copied());
    by_key("first WAL frame", &|e| {
        offsets(wal, e).first().map(|&o| files.wal_frame(o))
    });
    // The rows as SQLite reads them from the files, unsorted and by the
    // e-mails' index.
    let conn = rusqlite::Connection::open(copy).unwrap();
    for (name, sql) in [
        ("SELECT * FROM raffle_entries", "SELECT email FROM raffle_entries"),
        (
            "the e-mail index",
            "SELECT email FROM raffle_entries ORDER BY email",
        ),
    ] {
        let rows: Vec<String> = conn
            .prepare(sql)
            .unwrap()
            .query_map([], |r| r.get(0))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        orders.push((name.to_owned(), rows));
    }
    let backwards: Vec<(String, Vec<String>)> = orders
        .iter()
        .map(|(name, order)| {
            (
                format!("{name}, backwards"),
                order.iter().rev().cloned().collect(),
            )
        })
        .collect();
    orders.extend(backwards);
    orders
}

#[tokio::test]
async fn raffle_e_mails_cannot_be_paired_with_sessions_from_the_files() {
    let app = spawn_app().await;
    // (session id, e-mail) in the order of entry; the addresses are random,
    // so that their alphabetical order says nothing.
    let mut entered = Vec::new();
    for _ in 0..ENTRANTS {
        let email = format!("{:016x}@example.org", rand::random::<u64>());
        let session = app.surveyed_session(Some(&email)).await;
        entered.push((session.id, email));
        // Finer times than the day, so that the attacker knows the order of
        // the sessions exactly (the strongest attacker).
        app.clock.advance(time::Duration::minutes(1));
    }
    let files = RawFiles::read(&app);
    // The attacker's own copy of the files, opened as SQLite.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("study.db");
    std::fs::copy(app.db_path(), &copy).unwrap();
    let wal = app.db_path().with_file_name("study.db-wal");
    if wal.exists() {
        std::fs::copy(&wal, dir.path().join("study.db-wal")).unwrap();
    }
    let sessions: Vec<String> = {
        let conn = rusqlite::Connection::open(&copy).unwrap();
        conn.prepare("SELECT id FROM sessions WHERE raffle_entered ORDER BY surveyed_at")
            .unwrap()
            .query_map([], |r| r.get(0))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap()
    };
    let truth: Vec<&String> = entered.iter().map(|(id, _)| id).collect();
    assert_eq!(
        sessions.iter().collect::<Vec<_>>(),
        truth,
        "the attacker knows the order of the sessions"
    );
    let emails: Vec<String> = entered.iter().map(|(_, e)| e.clone()).collect();

    let orders = visible_orders(&files, &copy, &emails);
    assert!(
        orders.len() >= 8,
        "the attacker sees the database's orders at least"
    );
    // The k-th e-mail of an order is paired with the k-th session.
    let right: Vec<(String, usize)> = orders
        .iter()
        .map(|(name, order)| {
            let right = order
                .iter()
                .zip(&sessions)
                .filter(|(email, session)| entered.iter().any(|(s, e)| s == *session && e == *email))
                .count();
            (name.clone(), right)
        })
        .collect();
    let report: Vec<String> = right
        .iter()
        .map(|(name, right)| format!("{name}: {right} of {ENTRANTS}"))
        .collect();
    eprintln!("pairings right, by order:\n{}", report.join("\n"));
    let best = right.iter().map(|(_, r)| *r).max().unwrap();
    assert!(
        best <= MOST_RIGHT_BY_CHANCE,
        "an order in the files pairs e-mails with sessions better than chance:\n{}",
        report.join("\n")
    );
}

#[tokio::test]
async fn a_reader_holding_the_wal_delays_its_emptying_but_not_the_withdrawal() {
    let app = spawn_app().await;
    let gone = app.surveyed_session(None).await;
    // A long export, say: a read transaction on the snapshot before the
    // withdrawal keeps the WAL's frames from being copied and dropped.
    let reader = rusqlite::Connection::open(app.db_path()).unwrap();
    reader
        .execute_batch("BEGIN; SELECT COUNT(*) FROM events;")
        .unwrap();
    let started = std::time::Instant::now();
    let response = app.session_api(Method::DELETE, &gone, "").send().await.unwrap();
    assert_eq!(response.status(), StatusCode::NO_CONTENT);
    assert!(
        started.elapsed() < std::time::Duration::from_secs(5),
        "the withdrawal waited {:?} for the reader",
        started.elapsed()
    );
    assert!(
        RawFiles::read(&app).hold(&gone.id),
        "the reader's snapshot keeps the session's pages"
    );
    reader.execute_batch("COMMIT").unwrap();
    // The checkpointer empties the WAL at its next round (every 0.5 s).
    let (app, gone) = (&app, &gone);
    eventually(
        "the files no longer hold the withdrawn session once the reader ended",
        std::time::Duration::from_secs(10),
        || async move { !RawFiles::read(app).hold(&gone.id) },
    )
    .await;
}

#[tokio::test]
async fn a_database_written_without_secure_delete_is_rewritten_once_at_the_start() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("study.db");
    Store::open(&path.clone().into()).await.unwrap().close().await;
    // An older server's writes: a deleted row stays in the page's free space.
    let secret = "deleted long ago, 0c7d2a";
    {
        let old = rusqlite::Connection::open(&path).unwrap();
        old.pragma_update(None, "secure_delete", false).unwrap();
        old.execute_batch(&format!(
            "DELETE FROM settings WHERE key = 'free_space_zeroed'; \
             INSERT INTO settings (key, value) VALUES ('old', '{secret}'); \
             DELETE FROM settings WHERE key = 'old';"
        ))
        .unwrap();
    }
    assert!(
        RawFiles::of(&path).hold(secret),
        "the old server left it in the file"
    );
    let store = Store::open(&path.clone().into()).await.unwrap();
    assert!(
        !RawFiles::of(&path).hold(secret),
        "the start rewrote the file without it"
    );
    // Once: the rewrite is noted.
    assert!(store.setting("free_space_zeroed").await.unwrap().is_some());
}
