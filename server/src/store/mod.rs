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

pub mod annotations;
mod audit;
pub mod backup;
mod batches;
pub mod copy;
mod error;
mod health;
#[cfg(any(test, feature = "test-support"))]
mod inspect;
mod log;
mod postgres;
pub mod questionnaires;
mod rows;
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

    // ---- settings ----

    /// The stored value of `key`, if any.
    pub async fn setting(&self, key: &str) -> Result<Option<String>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
            .bind(key)
            .fetch_optional(db.readers())
            .await?))
    }

    /// The stored value of `key`, storing `make()` first if there is none
    /// (the first of several processes that start together stores it).
    pub async fn setting_or_insert(
        &self,
        key: &str,
        make: impl FnOnce() -> String,
    ) -> Result<String, StoreError> {
        let value = make();
        on_db!(self, db => {
            {
                let _turn = db.write_turn().await;
                sqlx::query("INSERT INTO settings (key, value) VALUES ($1, $2) ON CONFLICT (key) DO NOTHING")
                    .bind(key)
                    .bind(&value)
                    .execute(db.writer())
                    .await?;
            }
            Ok(sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
                .bind(key)
                .fetch_one(db.readers())
                .await?)
        })
    }

    // ---- sessions ----

    /// Creates a session in one transaction with its assignment: `choose`
    /// gets the counting sessions per enabled condition (finished, or seen
    /// since `counting_since`) as this transaction sees them, and gives the
    /// assignment, or `None` when no condition may take one more (every
    /// condition at its target: the study is complete).
    pub async fn create_session<A: Into<Option<Assignment>>>(
        &self,
        new: NewSession,
        conditions: &[Condition],
        counting_since: Timestamp,
        close_at: Option<u32>,
        choose: impl FnOnce(Vec<(Condition, u64)>) -> A,
    ) -> Result<Creation, StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            if let Some(target) = close_at {
                let completed: i64 = sqlx::query_scalar(AssertSqlSafe(count_completed()))
                    .fetch_one(&mut *tx)
                    .await?;
                if completed >= i64::from(target) {
                    return Ok(Creation::StudyComplete);
                }
            }
            if let Some(recruit) = &new.recruit {
                // One play per platform participant, decided in the same
                // transaction as the session (two consents at once: one wins).
                let first = sqlx::query(
                    "INSERT INTO recruits_seen (platform, participant_hash, first_seen_at) VALUES ($1, $2, $3) \
                     ON CONFLICT (platform, participant_hash) DO NOTHING",
                )
                .bind(recruit.recruit.platform())
                .bind(&recruit.participant_hash)
                .bind(new.now)
                .execute(&mut *tx)
                .await?
                .rows_affected();
                if first == 0 {
                    return Ok(Creation::AlreadyTookPart);
                }
            }
            let sql = format!(
                "SELECT condition, COUNT(*) FROM sessions WHERE {} AND {} GROUP BY condition",
                not_abandoned(1),
                counted()
            );
            let rows: Vec<(Condition, i64)> = sqlx::query_as(AssertSqlSafe(sql))
                .bind(counting_since)
                .fetch_all(&mut *tx)
                .await?;
            let counts = conditions
                .iter()
                .map(|c| {
                    let n = rows
                        .iter()
                        .find(|(condition, _)| condition == c)
                        .map_or(0, |(_, n)| *n);
                    (*c, n as u64)
                })
                .collect();
            let Some(assignment) = choose(counts).into() else {
                return Ok(Creation::StudyComplete);
            };
            let insert = format!(
                "INSERT INTO sessions (id, token_hash, condition, variant, seed, stage, created_at, last_seen_at, \
                 rehearsal, preview, pilot, period, language) \
                 VALUES ($1, $2, $3, $4, $5, 'consented', $6, $6, $7, $8, $9, {CURRENT_PERIOD}, $10)"
            );
            sqlx::query(AssertSqlSafe(insert))
            .bind(new.id)
            .bind(&new.token_hash)
            .bind(assignment.condition)
            .bind(new.variant)
            .bind(new.seed as i64)
            .bind(new.now)
            .bind(new.rehearsal)
            .bind(new.preview)
            .bind(new.pilot)
            .bind(new.language.tag())
            .execute(&mut *tx)
            .await?;
            sqlx::query(
                "INSERT INTO assignments (session_id, assigned_at, policy, counts, candidates, draw, condition, \
                 decided_by) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            )
            .bind(new.id)
            .bind(new.now)
            .bind(assignment.policy)
            .bind(assignment.counts_json())
            .bind(assignment.candidates_json())
            .bind(i64::from(assignment.draw))
            .bind(assignment.condition)
            .bind(&*self.process)
            .execute(&mut *tx)
            .await?;
            if let Some(NewRecruit { recruit, .. }) = &new.recruit {
                sqlx::query(
                    "INSERT INTO recruits (session_id, platform, participant, study, attempt, submit_to) \
                     VALUES ($1, $2, $3, $4, $5, $6)",
                )
                .bind(new.id)
                .bind(recruit.platform())
                .bind(recruit.participant())
                .bind(recruit.study())
                .bind(recruit.attempt())
                .bind(recruit.submit_to())
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
            Ok(Creation::Created(assignment))
        })
    }

    /// Whether a platform's participant (by the keyed hash of its id) has
    /// consented before.
    pub async fn recruit_seen(&self, platform: &str, participant_hash: &str) -> Result<bool, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar::<_, i64>(
                "SELECT COUNT(*) FROM recruits_seen WHERE platform = $1 AND participant_hash = $2",
            )
            .bind(platform)
            .bind(participant_hash)
            .fetch_one(db.readers())
            .await? > 0))
    }

    /// The platform ids of a session, if it came through a platform.
    pub async fn recruit(&self, session_id: &SessionId) -> Result<Option<RecruitRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
                "SELECT platform, participant, study, attempt, submit_to FROM recruits WHERE session_id = $1",
            )
            .bind(session_id)
            .fetch_optional(db.readers())
            .await?))
    }

    /// Every session's platform ids with what the researcher pays on, in
    /// the order sessions were created (`participants.csv`).
    pub fn stream_participants(&self) -> BoxStream<'_, Result<ParticipantRow, StoreError>> {
        const SQL: &str = "SELECT s.id AS session_id, r.platform, r.participant, r.study, r.attempt, \
             s.condition, s.stage, s.created_at, s.surveyed_at, s.excluded, s.preview, s.pilot, s.period, \
             (SELECT e.body FROM events e WHERE e.session_id = s.id AND e.type = 'test_end') AS test_end, \
             (SELECT q.attention_failed FROM questionnaires q WHERE q.session_id = s.id) AS attention_failed \
             FROM recruits r JOIN sessions s ON s.id = r.session_id ORDER BY s.created_at, s.id";
        on_db!(self, db => rows(sqlx::query_as(SQL).fetch(db.readers())))
    }

    pub async fn session(&self, id: &SessionId) -> Result<Option<SessionRow>, StoreError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = $1");
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(id)
            .fetch_optional(db.readers())
            .await?))
    }

    pub async fn session_by_token_hash(&self, hash: &str) -> Result<Option<SessionRow>, StoreError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE token_hash = $1");
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(hash)
            .fetch_optional(db.readers())
            .await?))
    }

    /// The session whose token has this hash (cached: these facts never
    /// change, and a deleted session leaves the cache with its rows).
    pub async fn session_key_by_token_hash(&self, hash: &str) -> Result<Option<SessionKey>, StoreError> {
        if let Some(key) = self.keys.lock().expect("session keys lock").get(hash) {
            return Ok(Some(key.clone()));
        }
        let row: Option<(SessionId, Condition, Variant, i64, Timestamp)> = on_db!(self, db => sqlx::query_as(
            "SELECT id, condition, variant, seed, created_at FROM sessions WHERE token_hash = $1",
        )
        .bind(hash)
        .fetch_optional(db.readers())
        .await?);
        let Some((id, condition, variant, seed, created_at)) = row else {
            return Ok(None);
        };
        let key = SessionKey {
            id,
            condition,
            variant,
            seed: seed as u64,
            created_at: created_at.time(),
        };
        let mut keys = self.keys.lock().expect("session keys lock");
        if keys.len() >= CACHED_KEYS {
            keys.clear();
        }
        keys.insert(hash.to_owned(), key.clone());
        Ok(Some(key))
    }

    /// Notes that the session was seen (it keeps counting for the balance).
    /// Bookkeeping of a read: when the database cannot take a write (full,
    /// read-only, busy) it is skipped, so that a participant can still
    /// resume from the stored log.
    pub async fn touch(&self, id: &SessionId, now: Timestamp) -> Result<(), StoreError> {
        let done = on_db!(self, db => {
            let _turn = db.write_turn().await;
            sqlx::query("UPDATE sessions SET last_seen_at = $1 WHERE id = $2")
                .bind(now)
                .bind(id)
                .execute(db.writer())
                .await
                .map(|_| ())
        });
        match done.map_err(StoreError::from) {
            Ok(()) => Ok(()),
            Err(e) if e.unavailable().is_some() => {
                tracing::warn!(session = %id, error = %e, "not noting that the session was seen");
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    /// The stored events of a session, in order, as JSON.
    pub async fn event_bodies(&self, id: &SessionId) -> Result<Vec<String>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar(EVENT_BODIES)
            .bind(id)
            .fetch_all(db.readers())
            .await?))
    }

    /// The stored events of a session, in order: the JSON body with what the
    /// server added (its receive time and the replayed state).
    pub async fn stored_events(&self, id: &SessionId) -> Result<Vec<StoredEvent>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT body, received_at, state FROM events WHERE session_id = $1 ORDER BY idx",
        )
        .bind(id)
        .fetch_all(db.readers())
        .await?))
    }

    /// A session's stored batches in order of `seq` (for checks of the log).
    pub async fn batch_records(&self, session_id: &SessionId) -> Result<Vec<BatchRecord>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT seq, content_hash, event_count FROM batches WHERE session_id = $1 ORDER BY seq",
        )
        .bind(session_id)
        .fetch_all(db.readers())
        .await?))
    }

    /// How many events a session has stored.
    pub async fn event_count(&self, session_id: &SessionId) -> Result<i64, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar("SELECT COUNT(*) FROM events WHERE session_id = $1")
            .bind(session_id)
            .fetch_one(db.readers())
            .await?))
    }

    /// Withdrawal: deletes the session and every row of it. Returns whether
    /// there was such a session.
    pub async fn delete_session(&self, session_id: &SessionId) -> Result<bool, StoreError> {
        self.delete_session_audited(session_id, None).await
    }

    /// Deletes the session and every row of it, clears its id from the
    /// audit log and, for a researcher's deletion, appends `audit` (which
    /// names no session), all in one transaction. Returns whether there was
    /// such a session (if not, nothing is written).
    pub async fn delete_session_audited(
        &self,
        session_id: &SessionId,
        audit: Option<&AuditEntry>,
    ) -> Result<bool, StoreError> {
        let deleted = on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            for sql in [
                "DELETE FROM recruits WHERE session_id = $1",
                "DELETE FROM annotations WHERE session_id = $1",
                "DELETE FROM events WHERE session_id = $1",
                "DELETE FROM batches WHERE session_id = $1",
                "DELETE FROM surveys WHERE session_id = $1",
                "DELETE FROM survey_answers WHERE session_id = $1",
                "DELETE FROM questionnaires WHERE session_id = $1",
                "DELETE FROM assignments WHERE session_id = $1",
                "UPDATE audit_log SET session_id = NULL WHERE session_id = $1",
            ] {
                sqlx::query(sql).bind(session_id).execute(&mut *tx).await?;
            }
            let deleted = sqlx::query("DELETE FROM sessions WHERE id = $1")
                .bind(session_id)
                .execute(&mut *tx)
                .await?
                .rows_affected();
            if deleted == 0 {
                // Nothing was there: nothing is written (not even the audit row).
                drop(tx);
                0
            } else {
                if let Some(entry) = audit {
                    insert_audit!(tx, entry);
                }
                let turn = tx.commit().await?;
                // SQLite's WAL still holds the session's rows as they were written.
                db.empty_wal(&turn, "a withdrawal").await;
                deleted
            }
        });
        self.keys
            .lock()
            .expect("session keys lock")
            .retain(|_, key| key.id != *session_id);
        Ok(deleted > 0)
    }

    /// Sets or clears a session's exclusion; returns whether the session exists.
    pub async fn set_exclusion(
        &self,
        session_id: &SessionId,
        reason: Option<&str>,
        now: Timestamp,
    ) -> Result<bool, StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            let done = sqlx::query(
                "UPDATE sessions SET excluded = $1, exclusion_reason = $2, excluded_at = $3 WHERE id = $4",
            )
            .bind(reason.is_some())
            .bind(reason)
            .bind(reason.map(|_| now))
            .bind(session_id)
            .execute(db.writer())
            .await?;
            Ok(done.rows_affected() > 0)
        })
    }

    // ---- raffle ----

    /// Enters a surveyed session's participant into the raffle: the entry
    /// gets its own random id and the day only; the session only a flag.
    ///
    /// Nothing in the tables pairs the two. The flag is set in a transaction
    /// of its own, after the entry's: a crash in between leaves an entry
    /// whose session may enter once more (with another address), where the
    /// other order would lose a participant's entry for good. The entry's
    /// transaction writes the whole table anew in a random order, since
    /// both databases place new rows in the order they were written. On
    /// SQLite (the old cells are zeroed, `secure_delete`) the WAL, which
    /// holds both transactions one after the other, is then emptied. All in
    /// one turn of the writers, so no other entry comes in between.
    pub async fn enter_raffle<E: From<StoreError>>(
        &self,
        session_id: &SessionId,
        email: &Email,
        entry_id: &str,
        tickets: u32,
        today: &str,
        admit: impl FnOnce(RaffleCheck) -> Result<(), E>,
    ) -> Result<(), E> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let row: Option<(SessionStage, bool)> =
                sqlx::query_as("SELECT stage, raffle_entered FROM sessions WHERE id = $1")
                    .bind(session_id)
                    .fetch_optional(&mut *tx)
                    .await
                    .map_err(StoreError::from)?;
            let taken: Option<String> = sqlx::query_scalar("SELECT id FROM raffle_entries WHERE email = $1")
                .bind(email.as_str())
                .fetch_optional(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            admit(RaffleCheck {
                session: row,
                email_taken: taken.is_some(),
            })?;
            let mut entries: Vec<RaffleEntryRow> = sqlx::query_as(RAFFLE_ENTRIES)
                .fetch_all(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            entries.push(RaffleEntryRow {
                id: entry_id.to_owned(),
                email: email.as_str().to_owned(),
                tickets: i64::from(tickets),
                entered_on: today.to_owned(),
            });
            rand::seq::SliceRandom::shuffle(entries.as_mut_slice(), &mut rand::rng());
            sqlx::query("DELETE FROM raffle_entries")
                .execute(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            for chunk in entries.chunks(RAFFLE_ENTRIES_PER_INSERT) {
                let rows = (0..chunk.len())
                    .map(|i| format!("({})", parameters(4 * i + 1, 4)))
                    .collect::<Vec<_>>()
                    .join(", ");
                let sql = format!("INSERT INTO raffle_entries (id, email, tickets, entered_on) VALUES {rows}");
                let mut insert = sqlx::query(AssertSqlSafe(sql));
                for entry in chunk {
                    insert = insert
                        .bind(&entry.id)
                        .bind(&entry.email)
                        .bind(entry.tickets)
                        .bind(&entry.entered_on);
                }
                insert.execute(&mut *tx).await.map_err(StoreError::from)?;
            }
            let turn = tx.commit().await?;
            sqlx::query("UPDATE sessions SET raffle_entered = TRUE WHERE id = $1")
                .bind(session_id)
                .execute(db.writer())
                .await
                .map_err(StoreError::from)?;
            db.empty_wal(&turn, "a raffle entry").await;
            Ok(())
        })
    }

    pub async fn raffle_entries(&self) -> Result<Vec<RaffleEntryRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(RAFFLE_ENTRIES).fetch_all(db.readers()).await?))
    }

    pub fn stream_raffle_entries(&self) -> BoxStream<'_, Result<RaffleEntryRow, StoreError>> {
        on_db!(self, db => rows(sqlx::query_as(RAFFLE_ENTRIES).fetch(db.readers())))
    }

    pub async fn record_draw(&self, draw: &DrawRecord) -> Result<(), StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            sqlx::query(
                "INSERT INTO raffle_draws (id, drawn_at, seed, requested, entries, tickets, winners) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7)",
            )
            .bind(&draw.id)
            .bind(draw.drawn_at)
            .bind(draw.seed.to_string())
            .bind(draw.requested)
            .bind(draw.entries)
            .bind(draw.tickets)
            .bind(serde_json::to_string(&draw.winners).expect("ids serialise"))
            .execute(db.writer())
            .await?;
            Ok(())
        })
    }

    // ---- overview ----

    /// Completed participants: sessions that answered the questionnaire.
    pub async fn completed(&self) -> Result<i64, StoreError> {
        on_db!(self, db => Ok(sqlx::query_scalar(AssertSqlSafe(count_completed()))
            .fetch_one(db.readers())
            .await?))
    }

    /// Sessions by condition and stage, with how many were seen recently.
    pub async fn stage_counts(
        &self,
        active_since: Timestamp,
        abandoned_before: Timestamp,
    ) -> Result<Vec<StageCount>, StoreError> {
        let sql = format!(
            "SELECT condition, stage, COUNT(*) AS sessions, \
             SUM(CASE WHEN last_seen_at >= $1 THEN 1 ELSE 0 END) AS active, \
             SUM(CASE WHEN {} THEN 1 ELSE 0 END) AS not_abandoned \
             FROM sessions WHERE {} GROUP BY condition, stage ORDER BY condition, stage",
            not_abandoned(2),
            counted()
        );
        on_db!(self, db => Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(active_since)
            .bind(abandoned_before)
            .fetch_all(db.readers())
            .await?))
    }

    pub async fn recent_assignments(&self, limit: i64) -> Result<Vec<AssignmentRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT session_id, assigned_at, policy, counts, candidates, draw, condition, decided_by \
             FROM assignments ORDER BY assigned_at DESC, session_id LIMIT $1",
        )
        .bind(limit)
        .fetch_all(db.readers())
        .await?))
    }

    /// The latest non-empty questionnaire comments, newest first.
    pub async fn recent_comments(&self, limit: i64) -> Result<Vec<CommentRow>, StoreError> {
        on_db!(self, db => Ok(sqlx::query_as(
            "SELECT v.session_id, s.condition, v.submitted_at, v.comment FROM surveys v \
             JOIN sessions s ON s.id = v.session_id WHERE TRIM(v.comment) <> '' \
             ORDER BY v.submitted_at DESC, v.session_id LIMIT $1",
        )
        .bind(limit)
        .fetch_all(db.readers())
        .await?))
    }

    // ---- exports (streamed: memory stays flat) ----

    pub fn stream_sessions(&self) -> BoxStream<'_, Result<SessionExport, StoreError>> {
        let columns = SESSION_COLUMNS
            .split(", ")
            .map(|c| format!("s.{}", c.trim()))
            .collect::<Vec<_>>()
            .join(", ");
        let sql = format!(
            "SELECT {columns}, (SELECT COUNT(*) FROM batches b WHERE b.session_id = s.id) AS batches, \
             a.policy, a.counts, a.candidates, a.draw \
             FROM sessions s LEFT JOIN assignments a ON a.session_id = s.id ORDER BY s.id"
        );
        on_db!(self, db => rows(sqlx::query_as(AssertSqlSafe(sql)).fetch(db.readers())))
    }

    /// Every event, by session and position.
    pub fn stream_events(&self) -> BoxStream<'_, Result<EventExport, StoreError>> {
        on_db!(self, db => db.stream_events())
    }

    pub fn stream_surveys(&self) -> BoxStream<'_, Result<SurveyExport, StoreError>> {
        self.stream_surveys_where(None)
    }

    /// The questionnaires, all or one session's.
    fn stream_surveys_where<'a>(
        &'a self,
        session: Option<&'a SessionId>,
    ) -> BoxStream<'a, Result<SurveyExport, StoreError>> {
        use sqlx::Row;
        let sql = format!(
            "SELECT v.session_id, s.condition, v.submitted_at, {}, v.comment, s.preview, s.pilot, s.period \
             FROM surveys v \
             JOIN sessions s ON s.id = v.session_id {} ORDER BY v.session_id",
            (1..=crate::config::SURVEY_ITEMS)
                .map(|i| format!("v.q{i}"))
                .collect::<Vec<_>>()
                .join(", "),
            if session.is_some() {
                "WHERE v.session_id = $1"
            } else {
                ""
            },
        );
        on_db!(self, db => {
            let query = sqlx::query(AssertSqlSafe(sql));
            let query = match session {
                Some(id) => query.bind(id),
                None => query,
            };
            query
            .fetch(db.readers())
            .map(|r| {
                let row = r?;
                Ok(SurveyExport {
                    session_id: row.try_get("session_id")?,
                    condition: row.try_get("condition")?,
                    submitted_at: row.try_get("submitted_at")?,
                    answers: (1..=crate::config::SURVEY_ITEMS)
                        .map(|i| row.try_get::<i64, _>(format!("q{i}").as_str()))
                        .collect::<Result<_, _>>()?,
                    comment: row.try_get("comment")?,
                    flags: SessionFlags {
                        preview: row.try_get("preview")?,
                        pilot: row.try_get("pilot")?,
                        period: row.try_get("period")?,
                    },
                })
            })
            .boxed()
        })
    }

    /// Every session (for `measures.csv`), in id order.
    pub fn stream_session_rows(&self) -> BoxStream<'_, Result<SessionRow, StoreError>> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions ORDER BY id");
        on_db!(self, db => rows(sqlx::query_as(AssertSqlSafe(sql)).fetch(db.readers())))
    }

    // ---- admin sessions (the researcher's sign-ins) ----

    /// Stores a sign-in (`id_hash` of `domain::AdminSessionId`), deleting
    /// the ones that have expired by `now` in the same transaction.
    pub async fn create_admin_session(
        &self,
        id_hash: &str,
        now: Timestamp,
        expires_at: Timestamp,
    ) -> Result<(), StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            sqlx::query("DELETE FROM admin_sessions WHERE expires_at <= $1")
                .bind(now)
                .execute(&mut *tx)
                .await?;
            sqlx::query("INSERT INTO admin_sessions (id_hash, created_at, expires_at) VALUES ($1, $2, $3)")
                .bind(id_hash)
                .bind(now)
                .bind(expires_at)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(())
        })
    }

    /// Whether `id_hash` is a sign-in that has not expired by `now`.
    pub async fn admin_session_valid(&self, id_hash: &str, now: Timestamp) -> Result<bool, StoreError> {
        let found: Option<String> = on_db!(self, db => sqlx::query_scalar(
            "SELECT id_hash FROM admin_sessions WHERE id_hash = $1 AND expires_at > $2",
        )
        .bind(id_hash)
        .bind(now)
        .fetch_optional(db.readers())
        .await?);
        Ok(found.is_some())
    }

    /// Signs out: deletes the sign-in, if it is stored.
    pub async fn delete_admin_session(&self, id_hash: &str) -> Result<(), StoreError> {
        on_db!(self, db => {
            let _turn = db.write_turn().await;
            sqlx::query("DELETE FROM admin_sessions WHERE id_hash = $1")
                .bind(id_hash)
                .execute(db.writer())
                .await?;
            Ok(())
        })
    }

    /// At start: deletes every sign-in if the admin token's tag is not the
    /// stored one (the token changed), else the expired ones; stores the
    /// tag. Returns how many were deleted, and whether the token changed.
    pub async fn settle_admin_sessions(
        &self,
        token_tag: &str,
        now: Timestamp,
    ) -> Result<(u64, bool), StoreError> {
        on_db!(self, db => {
            let mut tx = db.begin_write().await?;
            let stored: Option<String> = sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
                .bind(ADMIN_TOKEN_TAG)
                .fetch_optional(&mut *tx)
                .await?;
            let changed = stored.as_deref().is_some_and(|stored| stored != token_tag);
            let deleted = if changed {
                sqlx::query("DELETE FROM admin_sessions").execute(&mut *tx).await?
            } else {
                sqlx::query("DELETE FROM admin_sessions WHERE expires_at <= $1")
                    .bind(now)
                    .execute(&mut *tx)
                    .await?
            };
            sqlx::query(
                "INSERT INTO settings (key, value) VALUES ($1, $2) \
                 ON CONFLICT (key) DO UPDATE SET value = excluded.value",
            )
            .bind(ADMIN_TOKEN_TAG)
            .bind(token_tag)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            Ok((deleted.rows_affected(), changed))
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
