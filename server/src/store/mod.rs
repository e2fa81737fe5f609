//! The store: all of the server's SQL, and nothing else, on either of two
//! databases: the embedded SQLite file (`sqlite`, the default) or a
//! PostgreSQL server that several processes share (`postgres`). Above the
//! store nothing knows which: [`Store`] has one set of methods, and each
//! query is written once, in SQL both databases read (`$1` parameters,
//! text times, `ON CONFLICT`), and run by [`on_db!`] on whichever it is.
//! What differs lives in the two modules: how a write waits its turn (a
//! gate in the process and `BEGIN IMMEDIATE`, or an advisory lock in the
//! database), the batch writer's connection, the WAL's upkeep.
//!
//! Every write that must be atomic is one transaction here, serialised with
//! the study's other such writes. The decisions inside those transactions
//! (which condition, whether a batch follows from the log) are pure
//! functions passed in by the caller.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use futures_util::stream::{BoxStream, StreamExt};
use shared::{Condition, Variant};
use sqlx::AssertSqlSafe;

use crate::assign::Assignment;
use crate::clock::Timestamp;
use crate::config::StudyDb;
use crate::domain::{Email, SessionId, SessionStage};

/// Runs `$body` once for whichever database `$store` is on, with `$db` the
/// backend (`sqlite::SqliteDb` or `postgres::PostgresDb`, which have the same
/// methods): the body is written once and compiled for both.
macro_rules! on_db {
    ($store:expr, $db:ident => $body:expr) => {
        match &*$store.db {
            Backend::Sqlite($db) => $body,
            Backend::Postgres($db) => $body,
        }
    };
}

/// The period in force, as SQL (1 until a new one is started).
const CURRENT_PERIOD: &str =
    "COALESCE((SELECT CAST(value AS BIGINT) FROM settings WHERE key = 'study_period'), 1)";

/// Appends `$entry` to the audit log inside the transaction `$tx`, with the
/// id after the largest (the write's turn is held, so no other takes it).
macro_rules! insert_audit {
    ($tx:expr, $entry:expr) => {{
        let entry: &$crate::store::AuditEntry = $entry;
        let id: i64 = sqlx::query_scalar("SELECT COALESCE(MAX(id), 0) + 1 FROM audit_log")
            .fetch_one(&mut *$tx)
            .await?;
        sqlx::query(
            "INSERT INTO audit_log (id, at, researcher, role, action, session_id, reason, detail) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
        )
        .bind(id)
        .bind(entry.at)
        .bind(&entry.researcher)
        .bind(entry.role)
        .bind(entry.action)
        .bind(entry.session_id)
        .bind(&entry.reason)
        .bind(&entry.detail)
        .execute(&mut *$tx)
        .await?;
    }};
}

mod admin_sessions;
pub mod annotations;
mod audit;
pub mod backup;
mod batches;
pub mod copy;
mod error;
mod exports;
mod health;
#[cfg(any(test, feature = "test-support"))]
mod inspect;
mod log;
mod overview;
mod postgres;
pub mod questionnaires;
mod raffle;
mod rows;
mod sessions;
mod settings;
mod sqlite;
mod types;
mod viewing;
mod write;
pub use batches::{BatchConnection, BatchTx};
pub use error::{StoreError, Unavailable};
use log::EVENT_BODIES;
pub use log::{CheckedBatch, LogHead, NewEvent};
pub use rows::*;
use rows::{CACHED_KEYS, SESSION_COLUMNS};

/// A handle on the study's database; cheap to clone.
#[derive(Debug, Clone)]
pub struct Store {
    db: Arc<Backend>,
    /// Which process this is, for the assignments it decides.
    process: Arc<str>,
    /// Token hash -> the session's unchanging facts, for the batch route,
    /// which would otherwise read the session row for every batch. Per
    /// process: a session withdrawn through another process stays here,
    /// harmlessly (its batches find no session in the database).
    keys: Arc<Mutex<HashMap<String, SessionKey>>>,
}

#[derive(Debug)]
enum Backend {
    Sqlite(sqlite::SqliteDb),
    /// Boxed: the larger by far (there is one per store).
    Postgres(Box<postgres::PostgresDb>),
}

/// The name of this process in the assignments' audit: host and process id.
fn process_name() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".to_owned());
    format!("{host}:{}", std::process::id())
}

/// The setting that holds `domain::admin_token_tag` of the token in use.
const ADMIN_TOKEN_TAG: &str = "admin_token_tag";

/// A session that is not abandoned as of the cutoff bound to parameter
/// `$n`: its game is over (the stages from `tested` on), or it was seen
/// since. The same rule as `domain::abandoned`, negated; it decides which
/// sessions count for the balance of the assignment and which unfinished
/// ones the overview counts as abandoned.
fn not_abandoned(n: usize) -> String {
    format!("(stage IN ('tested', 'surveyed') OR last_seen_at >= ${n})")
}

/// A session that counts: not a researcher's preview, and of the study
/// period in force (a new period archives the sessions before it). The
/// counts, the target and the balance of the assignment read only these.
fn counted() -> String {
    format!("(NOT preview AND period = {CURRENT_PERIOD})")
}

/// Completed participants: counted sessions that answered the questionnaire.
fn count_completed() -> String {
    format!(
        "SELECT COUNT(*) FROM sessions WHERE stage = 'surveyed' AND {}",
        counted()
    )
}

/// The raffle entries in the order of their random ids.
const RAFFLE_ENTRIES: &str = "SELECT id, email, tickets, entered_on FROM raffle_entries ORDER BY id";

/// Rows of one statement when the raffle entries are written anew (four
/// parameters each, well under SQLite's limit of 32,766 and PostgreSQL's
/// of 65,535).
const RAFFLE_ENTRIES_PER_INSERT: usize = 500;

/// `$from, $from+1, …`: `count` parameters, numbered from `from`.
fn parameters(from: usize, count: usize) -> String {
    (from..from + count)
        .map(|i| format!("${i}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A query's rows as a stream of the store's results.
fn rows<'a, T: Send + 'a>(
    rows: BoxStream<'a, Result<T, sqlx::Error>>,
) -> BoxStream<'a, Result<T, StoreError>> {
    rows.map(|r| r.map_err(StoreError::from)).boxed()
}

fn survey_columns() -> String {
    (1..=crate::config::SURVEY_ITEMS)
        .map(|i| format!("q{i}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Store {
    /// Opens the study's database, creating an SQLite file (and its folder)
    /// if there is none, and runs the migrations.
    pub async fn open(db: &StudyDb) -> Result<Store, StoreError> {
        let backend = match db {
            StudyDb::File(path) => Backend::Sqlite(sqlite::SqliteDb::open(path).await?),
            StudyDb::Postgres(url) => Backend::Postgres(Box::new(postgres::PostgresDb::open(url).await?)),
        };
        Ok(Store {
            db: Arc::new(backend),
            process: process_name().into(),
            keys: Arc::default(),
        })
    }

    /// Closes the pools (on SQLite, checkpointing the WAL).
    pub async fn close(&self) {
        on_db!(self, db => db.close().await)
    }

    /// Whether several processes may serve this study at once (PostgreSQL).
    pub fn shared_by_processes(&self) -> bool {
        matches!(*self.db, Backend::Postgres(_))
    }

    /// The name this process writes in the assignments it decides.
    pub fn process(&self) -> &str {
        &self.process
    }

    /// A connection of its own for the batch writer's thread.
    pub fn batch_connection(&self) -> Result<BatchConnection, StoreError> {
        Ok(match &*self.db {
            Backend::Sqlite(db) => BatchConnection::Sqlite(db.batch_connection()?),
            Backend::Postgres(db) => BatchConnection::Postgres(Box::new(db.batch_connection()?)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::AssignmentPolicy;

    async fn store() -> (tempfile::TempDir, Store) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&StudyDb::File(dir.path().join("study.db")))
            .await
            .unwrap();
        (dir, store)
    }

    async fn create(store: &Store, id: SessionId, now: Timestamp) {
        let new = NewSession {
            id,
            token_hash: format!("hash of {id}"),
            variant: Variant::Online,
            seed: 7,
            now,
            rehearsal: false,
            preview: false,
            pilot: false,
            language: crate::locale::Language::En,
            recruit: None,
        };
        let mut rng = rand::rng();
        store
            .create_session(new, &[Condition::Baseline], now, None, |counts| {
                crate::assign::assign(AssignmentPolicy::Balanced, counts, &mut rng)
            })
            .await
            .unwrap()
            .created()
            .expect("a session");
    }

    impl Store {
        fn sqlite(&self) -> &sqlite::SqliteDb {
            match &*self.db {
                Backend::Sqlite(db) => db,
                Backend::Postgres(_) => panic!("an SQLite store"),
            }
        }
    }

    async fn stored_text(store: &Store, sql: &'static str) -> String {
        sqlx::query_scalar(sql)
            .fetch_one(store.sqlite().readers())
            .await
            .unwrap()
    }

    #[tokio::test]
    async fn a_session_of_a_legacy_id_reads_back_as_it_was_stored() {
        let (_dir, store) = store().await;
        let now = Timestamp::parse("2026-12-15T08:20:30.123Z").unwrap();
        let legacy: SessionId = "0123456789abcdef".parse().unwrap();
        create(&store, legacy, now).await;
        create(&store, SessionId::new(), now).await;
        let row = store.session(&legacy).await.unwrap().unwrap();
        assert_eq!(row.id, legacy);
        assert_eq!(row.id.to_string(), "0123456789abcdef");
        assert_eq!(
            stored_text(&store, "SELECT MIN(id) FROM sessions").await,
            "0123456789abcdef"
        );
        assert_eq!(
            (row.condition, row.variant, row.stage),
            (Condition::Baseline, Variant::Online, SessionStage::Consented)
        );
        let ids: Vec<SessionId> = store.stream_session_rows().map(|r| r.unwrap().id).collect().await;
        assert_eq!(ids.len(), 2);
        assert!(ids.contains(&legacy));
        assert!(store.delete_session(&legacy).await.unwrap());
        assert!(store.session(&legacy).await.unwrap().is_none());
    }

    #[tokio::test]
    async fn times_are_stored_as_the_text_they_were_and_read_back_to_it() {
        let (_dir, store) = store().await;
        let now = Timestamp::parse("2026-12-15T08:20:30.123Z").unwrap();
        let id = SessionId::new();
        create(&store, id, now).await;
        assert_eq!(
            stored_text(
                &store,
                "SELECT created_at || '|' || last_seen_at || '|' || id FROM sessions"
            )
            .await,
            format!("2026-12-15T08:20:30.123Z|2026-12-15T08:20:30.123Z|{id}")
        );
        let row = store.session(&id).await.unwrap().unwrap();
        assert_eq!(row.created_at, now);
        assert_eq!(row.last_seen_at.to_string(), "2026-12-15T08:20:30.123Z");
        assert_eq!(row.started_at, None);
    }

    #[tokio::test]
    async fn the_abandoned_rule_counts_in_sql_as_in_rust() {
        let (_dir, store) = store().await;
        let seen = Timestamp::parse("2026-12-15T08:20:30.123Z").unwrap();
        let later = Timestamp::parse("2026-12-15T08:20:30.124Z").unwrap();
        create(&store, SessionId::new(), seen).await;
        for (cutoff, not_abandoned) in [(seen, 1), (later, 0)] {
            // "Active now" from another cutoff, the other way round.
            let active_since = if cutoff == seen { later } else { seen };
            let counts = store.stage_counts(active_since, cutoff).await.unwrap();
            assert_eq!(counts.len(), 1);
            assert_eq!(counts[0].not_abandoned, not_abandoned, "cutoff {cutoff}");
            assert_eq!(counts[0].active, 1 - not_abandoned, "active since {active_since}");
            assert_eq!(
                crate::domain::abandoned(counts[0].stage, seen, cutoff),
                not_abandoned == 0
            );
        }
    }

    #[tokio::test]
    async fn a_stored_value_of_no_known_name_is_corrupt() {
        let (_dir, store) = store().await;
        let now = Timestamp::parse("2026-12-15T08:20:30.123Z").unwrap();
        let id = SessionId::new();
        create(&store, id, now).await;
        for (sql, what) in [
            ("UPDATE sessions SET condition = 'telepathy'", "telepathy"),
            (
                "UPDATE sessions SET condition = 'baseline', stage = 'asleep'",
                "asleep",
            ),
            (
                "UPDATE sessions SET stage = 'consented', created_at = 'yesterday'",
                "yesterday",
            ),
        ] {
            sqlx::query(sql).execute(store.sqlite().writer()).await.unwrap();
            match store.session(&id).await {
                Err(StoreError::Corrupt(message)) => assert!(message.contains(what), "{message}"),
                other => panic!("{sql}: {other:?}"),
            }
        }
        sqlx::query("UPDATE sessions SET created_at = last_seen_at, stage = 'asleep'")
            .execute(store.sqlite().writer())
            .await
            .unwrap();
        let mut connection = store.batch_connection().unwrap();
        let head = tokio::task::spawn_blocking(move || connection.transaction()?.head(&id).map(|_| ()))
            .await
            .unwrap();
        assert!(
            matches!(head, Err(StoreError::Corrupt(ref m)) if m.contains("asleep")),
            "{head:?}"
        );
    }
}
