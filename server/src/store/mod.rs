//! The store: all of the server's SQL, and nothing else.
//!
//! Every write that must be atomic is one transaction here, begun with
//! `BEGIN IMMEDIATE` so that SQLite takes the write lock before the first
//! read (parallel consents then see each other's sessions, and a batch is
//! checked against the log it is appended to). The decisions inside those
//! transactions (which condition, whether a batch follows from the log) are
//! pure functions passed in by the caller. The SQL is plain enough for a
//! PostgreSQL backend to share, except where a comment says otherwise.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures_util::stream::{BoxStream, StreamExt};
use shared::{Condition, Variant};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{AssertSqlSafe, Sqlite, SqlitePool, Transaction};

use crate::assign::Assignment;
use crate::clock::Timestamp;
use crate::config::AssignmentPolicy;
use crate::domain::{Email, SessionId, SessionStage, SurveyAnswers};

mod batches;
mod error;
#[cfg(any(test, feature = "test-support"))]
mod inspect;
mod types;
use batches::EVENT_BODIES;
pub use batches::{BatchConnection, BatchTx, CheckedBatch, LogHead, NewEvent};
pub use error::{StoreError, Unavailable};
use types::Named;

/// A handle on the study's database; cheap to clone.
///
/// Reads go through a pool of connections (WAL readers never wait for the
/// writer); every write goes through the one connection of `writer`, so
/// writers queue in the pool, in order, instead of sleeping in SQLite's
/// busy handler.
#[derive(Debug, Clone)]
pub struct Store {
    /// The checkpointer thread runs while a clone of this lives (held,
    /// never read).
    _alive: Arc<()>,
    path: PathBuf,
    pool: SqlitePool,
    writer: SqlitePool,
    /// Held by every write, of this pool and of the batch writer's
    /// connection: writers queue here, in order.
    gate: Arc<tokio::sync::Mutex<()>>,
    /// Empties the WAL after the writes that must leave nothing behind.
    wal: Arc<batches::WalEmptier>,
    /// Token hash -> the session's unchanging facts, for the batch route,
    /// which would otherwise read the session row for every batch.
    keys: Arc<Mutex<HashMap<String, SessionKey>>>,
}

/// What never changes about a session: which it is and what it plays.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionKey {
    pub id: SessionId,
    pub condition: Condition,
    pub variant: Variant,
    /// Seeds the session's agent, which the server re-runs to check its log.
    pub seed: u64,
    /// When the session was created, on the server's clock: its events'
    /// times cannot be later than the time passed since.
    pub created_at: time::OffsetDateTime,
}

/// Session keys kept in memory at most; beyond, the map starts over.
const CACHED_KEYS: usize = 50_000;

/// A session as stored.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct SessionRow {
    pub id: SessionId,
    /// SHA-256 of the session's token (the token itself is never stored).
    pub token_hash: String,
    pub condition: Condition,
    pub variant: Variant,
    /// The agent's seed (below 2^53).
    pub seed: i64,
    pub stage: SessionStage,
    /// The `seq` the next batch must carry.
    pub next_seq: i64,
    pub event_count: i64,
    /// Consent, and the session's last request (server time).
    pub created_at: Timestamp,
    pub last_seen_at: Timestamp,
    /// Receipt of the batches with `start`, `ready`, `test_end`, and of the questionnaire.
    pub started_at: Option<Timestamp>,
    pub ready_at: Option<Timestamp>,
    pub tested_at: Option<Timestamp>,
    pub surveyed_at: Option<Timestamp>,
    /// The participant entered the raffle (the entry is kept apart, unlinkable).
    pub raffle_entered: bool,
    /// Excluded from analyses by the researcher, why and when.
    pub excluded: bool,
    pub exclusion_reason: Option<String>,
    pub excluded_at: Option<Timestamp>,
    /// Created while the study was a rehearsal.
    pub rehearsal: bool,
}

impl SessionRow {
    pub fn seed(&self) -> u64 {
        self.seed as u64
    }
}

const SESSION_COLUMNS: &str = "id, token_hash, condition, variant, seed, stage, next_seq, event_count, \
     created_at, last_seen_at, started_at, ready_at, tested_at, surveyed_at, raffle_entered, excluded, \
     exclusion_reason, excluded_at, rehearsal";

/// What a new session starts with (the condition comes from the assignment).
#[derive(Debug, Clone)]
pub struct NewSession {
    pub id: SessionId,
    pub token_hash: String,
    pub variant: Variant,
    pub seed: u64,
    pub now: Timestamp,
    pub rehearsal: bool,
}

/// What a raffle entry is decided on, inside its transaction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RaffleCheck {
    /// The session's stage and whether it has entered; `None`: no session.
    pub session: Option<(SessionStage, bool)>,
    /// The address has entered already.
    pub email_taken: bool,
}

/// A stored batch's idempotency record.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct BatchRecord {
    pub seq: i64,
    pub content_hash: String,
    pub event_count: i64,
}

/// Sessions of one condition and stage, for the overview.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct StageCount {
    pub condition: Condition,
    pub stage: SessionStage,
    pub sessions: i64,
    /// Seen within the "active now" window.
    pub active: i64,
    /// Not abandoned: finished, or seen within the abandonment timeout.
    pub not_abandoned: i64,
}

/// One assignment's audit record, as stored and as the overview shows it.
#[derive(Debug, Clone, sqlx::FromRow, serde::Serialize, utoipa::ToSchema)]
#[schema(as = AssignmentView)]
pub struct AssignmentRow {
    #[schema(value_type = String)]
    pub session_id: SessionId,
    #[schema(value_type = String)]
    pub assigned_at: Timestamp,
    #[schema(value_type = String)]
    pub policy: AssignmentPolicy,
    pub counts: String,
    pub candidates: String,
    pub draw: i64,
    #[schema(value_type = String)]
    pub condition: Condition,
}

/// A questionnaire's free comment, as the admin overview lists it.
#[derive(Debug, Clone, sqlx::FromRow, serde::Serialize)]
pub struct CommentRow {
    pub session_id: SessionId,
    pub condition: Condition,
    pub submitted_at: Timestamp,
    pub comment: String,
}

/// A row of `sessions.csv`.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct SessionExport {
    #[sqlx(flatten)]
    pub session: SessionRow,
    pub batches: i64,
    pub policy: Option<AssignmentPolicy>,
    pub counts: Option<String>,
    pub candidates: Option<String>,
    pub draw: Option<i64>,
}

/// An event as stored: the client's JSON and what the server added.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct StoredEvent {
    pub body: String,
    pub received_at: Timestamp,
    /// `State::describe` of the replayed state.
    pub state: String,
}

/// A row of `events.csv`.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct EventExport {
    pub session_id: SessionId,
    pub condition: Condition,
    pub idx: i64,
    pub seq: i64,
    pub body: String,
    pub received_at: Timestamp,
    pub state: String,
    pub trial: i64,
    pub transition: Option<String>,
    pub seen: Option<bool>,
    /// The log's stage after the event.
    pub stage: shared::LogStage,
}

/// A row of `surveys.csv`: the answers in item order.
#[derive(Debug, Clone)]
pub struct SurveyExport {
    pub session_id: SessionId,
    pub condition: Condition,
    pub submitted_at: Timestamp,
    pub answers: Vec<i64>,
    pub comment: String,
}

/// A raffle entry.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct RaffleEntryRow {
    pub id: String,
    pub email: String,
    pub tickets: i64,
    pub entered_on: String,
}

/// A draw to keep.
#[derive(Debug, Clone)]
pub struct DrawRecord {
    pub id: String,
    pub drawn_at: Timestamp,
    pub seed: u64,
    pub requested: i64,
    pub entries: i64,
    pub tickets: i64,
    pub winners: Vec<String>,
}

/// The setting that holds `domain::admin_token_tag` of the token in use.
const ADMIN_TOKEN_TAG: &str = "admin_token_tag";

/// A session that is not abandoned as of the cutoff bound to its `?`: its
/// game is over (the stages from `tested` on), or it was seen since. The
/// same rule as `domain::abandoned`, negated; it decides which
/// sessions count for the balance of the assignment and which unfinished
/// ones the overview counts as abandoned.
const NOT_ABANDONED: &str = "(stage IN ('tested', 'surveyed') OR last_seen_at >= ?)";

/// Completed participants: sessions that answered the questionnaire.
const COUNT_COMPLETED: &str = "SELECT COUNT(*) FROM sessions WHERE stage = 'surveyed'";

/// The raffle entries in the order of their random ids.
const RAFFLE_ENTRIES: &str = "SELECT id, email, tickets, entered_on FROM raffle_entries ORDER BY id";

/// Rows of one statement when the raffle entries are written anew (four
/// parameters each, well under SQLite's limit of 32,766).
const RAFFLE_ENTRIES_PER_INSERT: usize = 500;

/// The setting that says the database's free space holds no deleted data:
/// it has been written with `secure_delete` since it was created or rewritten.
const WITHOUT_DELETED_DATA: &str = "free_space_zeroed";

/// A database written before `secure_delete` was on keeps old copies of
/// rows (of withdrawn sessions too) in the free space of its pages; `VACUUM`
/// rewrites it from the live rows, once. A database `created` by this start
/// has been written with `secure_delete` from its first page and is only
/// marked. Returns whether it rewrote. A database that cannot take the write
/// now (full, read-only) is left for the next start.
async fn rewrite_once_without_deleted_data(writer: &SqlitePool, created: bool) -> Result<bool, StoreError> {
    let done: Option<String> = sqlx::query_scalar("SELECT value FROM settings WHERE key = ?")
        .bind(WITHOUT_DELETED_DATA)
        .fetch_optional(writer)
        .await?;
    if done.is_some() {
        return Ok(false);
    }
    if !created {
        tracing::info!("rewriting the database once (VACUUM) so that its free space holds no deleted data");
    }
    let rewrite = async {
        if !created {
            sqlx::query("VACUUM").execute(writer).await?;
        }
        sqlx::query("INSERT INTO settings (key, value) VALUES (?, 'yes')")
            .bind(WITHOUT_DELETED_DATA)
            .execute(writer)
            .await?;
        Ok::<_, StoreError>(())
    };
    match rewrite.await {
        Ok(()) => Ok(!created),
        Err(e) if e.unavailable().is_some() => {
            tracing::warn!("not rewriting the database now: {e}");
            Ok(false)
        }
        Err(e) => Err(e),
    }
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
    /// Opens (creating it and its folder if needed) the SQLite file and runs
    /// the migrations.
    pub async fn open(path: &Path) -> Result<Store, StoreError> {
        if let Some(folder) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(folder).map_err(|source| StoreError::Folder {
                path: folder.display().to_string(),
                source,
            })?;
        }
        let created = !path.exists();
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .busy_timeout(Duration::from_secs(30))
            // Deleted rows and freed pages are overwritten with zeros, so that
            // a withdrawal leaves nothing readable in the file (per connection).
            .pragma("secure_delete", "ON")
            // The checkpointer thread checkpoints (`store::batches`), never a commit.
            .pragma("wal_autocheckpoint", "0");
        // The writer keeps the tables' upper B-tree pages in its own cache
        // (64 MiB), so appending to a large log reads little from the file.
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .acquire_timeout(Duration::from_secs(30))
            .connect_with(options.clone().pragma("cache_size", "-65536"))
            .await?;
        sqlx::migrate!("../migrations").run(&writer).await?;
        let rewritten = rewrite_once_without_deleted_data(&writer, created).await?;
        let pool = SqlitePoolOptions::new()
            .max_connections(8)
            .connect_with(options)
            .await?;
        let alive = Arc::new(());
        let gate = Arc::new(tokio::sync::Mutex::new(()));
        let wal = Arc::new(batches::WalEmptier::open(path)?);
        if rewritten {
            // The rewrite went through the WAL. Blocking, but at the start,
            // before anything reads or waits.
            wal.empty(1)?;
        }
        batches::start_checkpointer(path, gate.clone(), wal.clone(), Arc::downgrade(&alive))?;
        Ok(Store {
            _alive: alive,
            path: path.to_owned(),
            pool,
            writer,
            gate,
            wal,
            keys: Arc::default(),
        })
    }

    /// Closes the pools (checkpointing the WAL).
    pub async fn close(&self) {
        self.pool.close().await;
        self.writer.close().await;
    }

    /// A write transaction on the write connection that holds SQLite's write
    /// lock from its first read on (SQLite only: PostgreSQL would use
    /// `SERIALIZABLE` or a lock).
    async fn begin_immediate(&self) -> Result<WriteTx, StoreError> {
        let gate = self.gate.clone().lock_owned().await;
        Ok(WriteTx {
            tx: self.begin_immediate_in_turn(&gate).await?,
            _gate: gate,
        })
    }

    /// As [`Store::begin_immediate`], for a caller that holds the turn to
    /// write for more than one transaction.
    async fn begin_immediate_in_turn(
        &self,
        _turn: &tokio::sync::OwnedMutexGuard<()>,
    ) -> Result<Transaction<'static, Sqlite>, StoreError> {
        Ok(self.writer.begin_with("BEGIN IMMEDIATE").await?)
    }

    /// The turn to write, for a write that is one statement.
    async fn write_turn(&self) -> tokio::sync::OwnedMutexGuard<()> {
        self.gate.clone().lock_owned().await
    }

    /// Empties the WAL after a write whose old data must not stay in the
    /// files (with `secure_delete`, the database file keeps none), still in
    /// the writer's `_turn`, so that no other write comes in between. The
    /// write is committed either way: when readers keep the WAL from being
    /// emptied for long, this logs it and the checkpointer empties it later,
    /// rather than failing a request whose data is already stored.
    async fn empty_wal(&self, _turn: &tokio::sync::OwnedMutexGuard<()>, after: &str) {
        /// Tries before leaving it to the checkpointer (about half a second).
        const ATTEMPTS: usize = 5;
        let wal = self.wal.clone();
        match tokio::task::spawn_blocking(move || wal.empty(ATTEMPTS)).await {
            Ok(Ok(true)) => {}
            Ok(Ok(false)) => {
                tracing::warn!(
                    "after {after}: readers keep the WAL from being emptied; the checkpointer will"
                )
            }
            Ok(Err(e)) => tracing::warn!("after {after}: emptying the WAL: {e}; the checkpointer will"),
            Err(e) => tracing::warn!("after {after}: the WAL emptier stopped: {e}; the checkpointer will"),
        }
    }

    /// A connection of its own for the batch writer's thread.
    pub fn batch_connection(&self) -> Result<BatchConnection, StoreError> {
        BatchConnection::open(&self.path, self.gate.clone())
    }

    // ---- settings ----

    /// The stored value of `key`, if any.
    pub async fn setting(&self, key: &str) -> Result<Option<String>, StoreError> {
        Ok(sqlx::query_scalar("SELECT value FROM settings WHERE key = ?")
            .bind(key)
            .fetch_optional(&self.pool)
            .await?)
    }

    /// The stored value of `key`, storing `make()` first if there is none.
    pub async fn setting_or_insert(
        &self,
        key: &str,
        make: impl FnOnce() -> String,
    ) -> Result<String, StoreError> {
        let value = make();
        let turn = self.write_turn().await;
        sqlx::query("INSERT INTO settings (key, value) VALUES (?, ?) ON CONFLICT (key) DO NOTHING")
            .bind(key)
            .bind(&value)
            .execute(&self.writer)
            .await?;
        drop(turn);
        Ok(sqlx::query_scalar("SELECT value FROM settings WHERE key = ?")
            .bind(key)
            .fetch_one(&self.pool)
            .await?)
    }

    // ---- sessions ----

    /// Creates a session in one transaction with its assignment: `choose`
    /// gets the counting sessions per enabled condition (finished, or seen
    /// since `counting_since`) as this transaction sees them.
    pub async fn create_session(
        &self,
        new: NewSession,
        conditions: &[Condition],
        counting_since: Timestamp,
        close_at: Option<u32>,
        choose: impl FnOnce(Vec<(Condition, u64)>) -> Assignment,
    ) -> Result<Option<Assignment>, StoreError> {
        let mut tx = self.begin_immediate().await?;
        if let Some(target) = close_at {
            let completed: i64 = sqlx::query_scalar(COUNT_COMPLETED)
                .fetch_one(&mut *tx)
                .await
                .map_err(StoreError::from)?;
            if completed >= i64::from(target) {
                return Ok(None);
            }
        }
        let sql =
            format!("SELECT condition, COUNT(*) FROM sessions WHERE {NOT_ABANDONED} GROUP BY condition");
        let rows: Vec<(Condition, i64)> = sqlx::query_as(AssertSqlSafe(sql))
            .bind(counting_since)
            .fetch_all(&mut *tx)
            .await
            .map_err(StoreError::from)?;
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
        let assignment = choose(counts);
        sqlx::query(
            "INSERT INTO sessions (id, token_hash, condition, variant, seed, stage, created_at, last_seen_at, rehearsal) \
             VALUES (?, ?, ?, ?, ?, 'consented', ?, ?, ?)",
        )
        .bind(new.id)
        .bind(&new.token_hash)
        .bind(assignment.condition)
        .bind(new.variant)
        .bind(new.seed as i64)
        .bind(new.now)
        .bind(new.now)
        .bind(new.rehearsal)
        .execute(&mut *tx)
        .await
        .map_err(StoreError::from)?;
        sqlx::query(
            "INSERT INTO assignments (session_id, assigned_at, policy, counts, candidates, draw, condition) \
             VALUES (?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(new.id)
        .bind(new.now)
        .bind(assignment.policy)
        .bind(assignment.counts_json())
        .bind(assignment.candidates_json())
        .bind(i64::from(assignment.draw))
        .bind(assignment.condition)
        .execute(&mut *tx)
        .await
        .map_err(StoreError::from)?;
        tx.commit().await.map_err(StoreError::from)?;
        Ok(Some(assignment))
    }

    pub async fn session(&self, id: &SessionId) -> Result<Option<SessionRow>, StoreError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = ?");
        Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?)
    }

    pub async fn session_by_token_hash(&self, hash: &str) -> Result<Option<SessionRow>, StoreError> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE token_hash = ?");
        Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(hash)
            .fetch_optional(&self.pool)
            .await?)
    }

    /// The session whose token has this hash (cached: these facts never
    /// change, and a deleted session leaves the cache with its rows).
    pub async fn session_key_by_token_hash(&self, hash: &str) -> Result<Option<SessionKey>, StoreError> {
        if let Some(key) = self.keys.lock().expect("session keys lock").get(hash) {
            return Ok(Some(key.clone()));
        }
        let row: Option<(SessionId, Condition, Variant, i64, Timestamp)> = sqlx::query_as(
            "SELECT id, condition, variant, seed, created_at FROM sessions WHERE token_hash = ?",
        )
        .bind(hash)
        .fetch_optional(&self.pool)
        .await?;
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
        let _turn = self.write_turn().await;
        let done = sqlx::query("UPDATE sessions SET last_seen_at = ? WHERE id = ?")
            .bind(now)
            .bind(id)
            .execute(&self.writer)
            .await;
        match done.map_err(StoreError::from) {
            Ok(_) => Ok(()),
            Err(e) if e.unavailable().is_some() => {
                tracing::warn!("not noting that session {id} was seen: {e}");
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    /// The stored events of a session, in order, as JSON.
    pub async fn event_bodies(&self, id: &SessionId) -> Result<Vec<String>, StoreError> {
        Ok(sqlx::query_scalar(EVENT_BODIES)
            .bind(id)
            .fetch_all(&self.pool)
            .await?)
    }

    /// The stored events of a session, in order: the JSON body with what the
    /// server added (its receive time and the replayed state).
    pub async fn stored_events(&self, id: &SessionId) -> Result<Vec<StoredEvent>, StoreError> {
        Ok(
            sqlx::query_as("SELECT body, received_at, state FROM events WHERE session_id = ? ORDER BY idx")
                .bind(id)
                .fetch_all(&self.pool)
                .await?,
        )
    }

    /// A session's stored batches in order of `seq` (for checks of the log).
    pub async fn batch_records(&self, session_id: &SessionId) -> Result<Vec<BatchRecord>, StoreError> {
        Ok(sqlx::query_as(
            "SELECT seq, content_hash, event_count FROM batches WHERE session_id = ? ORDER BY seq",
        )
        .bind(session_id)
        .fetch_all(&self.pool)
        .await?)
    }

    /// How many events a session has stored.
    pub async fn event_count(&self, session_id: &SessionId) -> Result<i64, StoreError> {
        Ok(
            sqlx::query_scalar("SELECT COUNT(*) FROM events WHERE session_id = ?")
                .bind(session_id)
                .fetch_one(&self.pool)
                .await?,
        )
    }

    /// Stores the questionnaire of a tested session, once.
    pub async fn submit_survey<E: From<StoreError>>(
        &self,
        session_id: &SessionId,
        answers: &SurveyAnswers,
        comment: &str,
        now: Timestamp,
        admit: impl FnOnce(Option<SessionStage>) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut tx = self.begin_immediate().await?;
        let stage: Option<SessionStage> = sqlx::query_scalar("SELECT stage FROM sessions WHERE id = ?")
            .bind(session_id)
            .fetch_optional(&mut *tx)
            .await
            .map_err(StoreError::from)?;
        admit(stage)?;
        let columns = survey_columns();
        let marks = vec!["?"; crate::config::SURVEY_ITEMS].join(", ");
        let sql = format!(
            "INSERT INTO surveys (session_id, submitted_at, {columns}, comment) VALUES (?, ?, {marks}, ?)"
        );
        let mut query = sqlx::query(AssertSqlSafe(sql)).bind(session_id).bind(now);
        for v in answers.values() {
            query = query.bind(i64::from(*v));
        }
        query
            .bind(comment)
            .execute(&mut *tx)
            .await
            .map_err(StoreError::from)?;
        sqlx::query("UPDATE sessions SET stage = 'surveyed', surveyed_at = ?, last_seen_at = ? WHERE id = ?")
            .bind(now)
            .bind(now)
            .bind(session_id)
            .execute(&mut *tx)
            .await
            .map_err(StoreError::from)?;
        tx.commit().await.map_err(StoreError::from)?;
        Ok(())
    }

    /// Withdrawal: deletes the session and every row of it. Returns whether
    /// there was such a session.
    pub async fn delete_session(&self, session_id: &SessionId) -> Result<bool, StoreError> {
        let turn = self.write_turn().await;
        let mut tx = self.begin_immediate_in_turn(&turn).await?;
        for sql in [
            "DELETE FROM events WHERE session_id = ?",
            "DELETE FROM batches WHERE session_id = ?",
            "DELETE FROM surveys WHERE session_id = ?",
            "DELETE FROM assignments WHERE session_id = ?",
        ] {
            sqlx::query(sql).bind(session_id).execute(&mut *tx).await?;
        }
        let deleted = sqlx::query("DELETE FROM sessions WHERE id = ?")
            .bind(session_id)
            .execute(&mut *tx)
            .await?
            .rows_affected();
        tx.commit().await?;
        if deleted > 0 {
            // The WAL still holds the session's rows as they were written.
            self.empty_wal(&turn, "a withdrawal").await;
        }
        drop(turn);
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
        let _turn = self.write_turn().await;
        let done = sqlx::query(
            "UPDATE sessions SET excluded = ?, exclusion_reason = ?, excluded_at = ? WHERE id = ?",
        )
        .bind(reason.is_some())
        .bind(reason)
        .bind(reason.map(|_| now))
        .bind(session_id)
        .execute(&self.writer)
        .await?;
        Ok(done.rows_affected() > 0)
    }

    // ---- raffle ----

    /// Enters a surveyed session's participant into the raffle: the entry
    /// gets its own random id and the day only; the session only a flag.
    ///
    /// Nothing in the files pairs the two. The flag is set in a transaction
    /// of its own, after the entry's: a crash in between leaves an entry
    /// whose session may enter once more (with another address), where the
    /// other order would lose a participant's entry for good. The entry's
    /// transaction writes the whole table anew in a random order, since
    /// SQLite places the cells of a page in the order they were written (the
    /// old cells are zeroed, `secure_delete`). Then the WAL, which holds both
    /// transactions one after the other, is emptied. All in one turn of the
    /// writers, so no other entry comes in between.
    pub async fn enter_raffle<E: From<StoreError>>(
        &self,
        session_id: &SessionId,
        email: &Email,
        entry_id: &str,
        tickets: u32,
        today: &str,
        admit: impl FnOnce(RaffleCheck) -> Result<(), E>,
    ) -> Result<(), E> {
        let turn = self.write_turn().await;
        let mut tx = self.begin_immediate_in_turn(&turn).await?;
        let row: Option<(SessionStage, bool)> =
            sqlx::query_as("SELECT stage, raffle_entered FROM sessions WHERE id = ?")
                .bind(session_id)
                .fetch_optional(&mut *tx)
                .await
                .map_err(StoreError::from)?;
        let taken: Option<i64> = sqlx::query_scalar("SELECT 1 FROM raffle_entries WHERE email = ?")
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
            let rows = vec!["(?, ?, ?, ?)"; chunk.len()].join(", ");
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
        tx.commit().await.map_err(StoreError::from)?;
        sqlx::query("UPDATE sessions SET raffle_entered = TRUE WHERE id = ?")
            .bind(session_id)
            .execute(&self.writer)
            .await
            .map_err(StoreError::from)?;
        self.empty_wal(&turn, "a raffle entry").await;
        Ok(())
    }

    pub async fn raffle_entries(&self) -> Result<Vec<RaffleEntryRow>, StoreError> {
        Ok(sqlx::query_as(RAFFLE_ENTRIES).fetch_all(&self.pool).await?)
    }

    pub fn stream_raffle_entries(&self) -> BoxStream<'_, Result<RaffleEntryRow, StoreError>> {
        rows(sqlx::query_as(RAFFLE_ENTRIES).fetch(&self.pool))
    }

    pub async fn record_draw(&self, draw: &DrawRecord) -> Result<(), StoreError> {
        let _turn = self.write_turn().await;
        sqlx::query(
            "INSERT INTO raffle_draws (id, drawn_at, seed, requested, entries, tickets, winners) \
             VALUES (?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(&draw.id)
        .bind(draw.drawn_at)
        .bind(draw.seed.to_string())
        .bind(draw.requested)
        .bind(draw.entries)
        .bind(draw.tickets)
        .bind(serde_json::to_string(&draw.winners).expect("ids serialise"))
        .execute(&self.writer)
        .await?;
        Ok(())
    }

    // ---- overview ----

    /// Completed participants: sessions that answered the questionnaire.
    pub async fn completed(&self) -> Result<i64, StoreError> {
        Ok(sqlx::query_scalar(COUNT_COMPLETED).fetch_one(&self.pool).await?)
    }

    /// Sessions by condition and stage, with how many were seen recently.
    pub async fn stage_counts(
        &self,
        active_since: Timestamp,
        abandoned_before: Timestamp,
    ) -> Result<Vec<StageCount>, StoreError> {
        let sql = format!(
            "SELECT condition, stage, COUNT(*) AS sessions, \
             SUM(CASE WHEN last_seen_at >= ? THEN 1 ELSE 0 END) AS active, \
             SUM(CASE WHEN {NOT_ABANDONED} THEN 1 ELSE 0 END) AS not_abandoned \
             FROM sessions GROUP BY condition, stage ORDER BY condition, stage"
        );
        Ok(sqlx::query_as(AssertSqlSafe(sql))
            .bind(active_since)
            .bind(abandoned_before)
            .fetch_all(&self.pool)
            .await?)
    }

    pub async fn recent_assignments(&self, limit: i64) -> Result<Vec<AssignmentRow>, StoreError> {
        Ok(sqlx::query_as(
            "SELECT session_id, assigned_at, policy, counts, candidates, draw, condition FROM assignments \
             ORDER BY assigned_at DESC, session_id LIMIT ?",
        )
        .bind(limit)
        .fetch_all(&self.pool)
        .await?)
    }

    /// The latest non-empty questionnaire comments, newest first.
    pub async fn recent_comments(&self, limit: i64) -> Result<Vec<CommentRow>, StoreError> {
        Ok(sqlx::query_as(
            "SELECT v.session_id, s.condition, v.submitted_at, v.comment FROM surveys v \
             JOIN sessions s ON s.id = v.session_id WHERE TRIM(v.comment) <> '' \
             ORDER BY v.submitted_at DESC, v.session_id LIMIT ?",
        )
        .bind(limit)
        .fetch_all(&self.pool)
        .await?)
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
        rows(sqlx::query_as(AssertSqlSafe(sql)).fetch(&self.pool))
    }

    /// Every event, by session and position (millions of rows: read on a
    /// thread of their own, see `batches::blocking_rows`).
    pub fn stream_events(&self) -> BoxStream<'_, Result<EventExport, StoreError>> {
        batches::blocking_rows(
            &self.path,
            "SELECT e.session_id, s.condition, e.idx, e.seq, e.body, e.received_at, e.state, e.trial, \
             e.transition, e.seen, e.stage FROM events e JOIN sessions s ON s.id = e.session_id \
             ORDER BY e.session_id, e.idx",
            |r| {
                Ok(EventExport {
                    session_id: r.get(0)?,
                    condition: r.get::<_, Named<Condition>>(1)?.0,
                    idx: r.get(2)?,
                    seq: r.get(3)?,
                    body: r.get(4)?,
                    received_at: r.get(5)?,
                    state: r.get(6)?,
                    trial: r.get(7)?,
                    transition: r.get(8)?,
                    seen: r.get(9)?,
                    stage: r.get::<_, Named<shared::LogStage>>(10)?.0,
                })
            },
        )
    }

    pub fn stream_surveys(&self) -> BoxStream<'_, Result<SurveyExport, StoreError>> {
        use sqlx::Row;
        let sql = format!(
            "SELECT v.session_id, s.condition, v.submitted_at, {}, v.comment FROM surveys v \
             JOIN sessions s ON s.id = v.session_id ORDER BY v.session_id",
            (1..=crate::config::SURVEY_ITEMS)
                .map(|i| format!("v.q{i}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        sqlx::query(AssertSqlSafe(sql))
            .fetch(&self.pool)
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
                })
            })
            .boxed()
    }

    /// Every session (for `measures.csv`), in id order.
    pub fn stream_session_rows(&self) -> BoxStream<'_, Result<SessionRow, StoreError>> {
        let sql = format!("SELECT {SESSION_COLUMNS} FROM sessions ORDER BY id");
        rows(sqlx::query_as(AssertSqlSafe(sql)).fetch(&self.pool))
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
        let mut tx = self.begin_immediate().await?;
        sqlx::query("DELETE FROM admin_sessions WHERE expires_at <= ?")
            .bind(now)
            .execute(&mut *tx)
            .await?;
        sqlx::query("INSERT INTO admin_sessions (id_hash, created_at, expires_at) VALUES (?, ?, ?)")
            .bind(id_hash)
            .bind(now)
            .bind(expires_at)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Whether `id_hash` is a sign-in that has not expired by `now`.
    pub async fn admin_session_valid(&self, id_hash: &str, now: Timestamp) -> Result<bool, StoreError> {
        let found: Option<i64> =
            sqlx::query_scalar("SELECT 1 FROM admin_sessions WHERE id_hash = ? AND expires_at > ?")
                .bind(id_hash)
                .bind(now)
                .fetch_optional(&self.pool)
                .await?;
        Ok(found.is_some())
    }

    /// Signs out: deletes the sign-in, if it is stored.
    pub async fn delete_admin_session(&self, id_hash: &str) -> Result<(), StoreError> {
        let turn = self.write_turn().await;
        sqlx::query("DELETE FROM admin_sessions WHERE id_hash = ?")
            .bind(id_hash)
            .execute(&self.writer)
            .await?;
        drop(turn);
        Ok(())
    }

    /// At start: deletes every sign-in if the admin token's tag is not the
    /// stored one (the token changed), else the expired ones; stores the
    /// tag. Returns how many were deleted, and whether the token changed.
    pub async fn settle_admin_sessions(
        &self,
        token_tag: &str,
        now: Timestamp,
    ) -> Result<(u64, bool), StoreError> {
        let mut tx = self.begin_immediate().await?;
        let stored: Option<String> = sqlx::query_scalar("SELECT value FROM settings WHERE key = ?")
            .bind(ADMIN_TOKEN_TAG)
            .fetch_optional(&mut *tx)
            .await?;
        let changed = stored.as_deref().is_some_and(|stored| stored != token_tag);
        let deleted = if changed {
            sqlx::query("DELETE FROM admin_sessions")
                .execute(&mut *tx)
                .await?
        } else {
            sqlx::query("DELETE FROM admin_sessions WHERE expires_at <= ?")
                .bind(now)
                .execute(&mut *tx)
                .await?
        };
        sqlx::query(
            "INSERT INTO settings (key, value) VALUES (?, ?) ON CONFLICT (key) DO UPDATE SET value = excluded.value",
        )
        .bind(ADMIN_TOKEN_TAG)
        .bind(token_tag)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok((deleted.rows_affected(), changed))
    }
}

/// A write transaction of the store's pool, holding the write gate.
struct WriteTx {
    tx: Transaction<'static, Sqlite>,
    _gate: tokio::sync::OwnedMutexGuard<()>,
}

impl std::ops::Deref for WriteTx {
    type Target = sqlx::SqliteConnection;
    fn deref(&self) -> &Self::Target {
        &self.tx
    }
}

impl std::ops::DerefMut for WriteTx {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.tx
    }
}

impl WriteTx {
    async fn commit(self) -> Result<(), sqlx::Error> {
        self.tx.commit().await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::AssignmentPolicy;

    async fn store() -> (tempfile::TempDir, Store) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("study.db")).await.unwrap();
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
        };
        let mut rng = rand::rng();
        store
            .create_session(new, &[Condition::Baseline], now, None, |counts| {
                crate::assign::assign(AssignmentPolicy::Balanced, counts, &mut rng)
            })
            .await
            .unwrap()
            .unwrap();
    }

    async fn stored_text(store: &Store, sql: &'static str) -> String {
        sqlx::query_scalar(sql).fetch_one(&store.pool).await.unwrap()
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
            sqlx::query(sql).execute(&store.writer).await.unwrap();
            match store.session(&id).await {
                Err(StoreError::Corrupt(message)) => assert!(message.contains(what), "{message}"),
                other => panic!("{sql}: {other:?}"),
            }
        }
        sqlx::query("UPDATE sessions SET created_at = last_seen_at, stage = 'asleep'")
            .execute(&store.writer)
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
