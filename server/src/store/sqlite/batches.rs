//! SQLite's side of appending event batches, on the batch writer's own
//! connection, and the WAL's upkeep. The writer runs on a thread of its own
//! (`ingest`), so this connection is synchronous (rusqlite): a group of
//! batches is one transaction with prepared statements and no hop between
//! threads per statement. The store's other writes take the same write
//! gate, so that writers queue in the process instead of sleeping in
//! SQLite's busy handler.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};

use crate::clock::Timestamp;
use crate::domain::{SessionId, SessionStage};
use crate::store::error::{StoreError, Unavailable};
use crate::store::log::{CheckedBatch, EVENT_BODIES, LogHead, reached};
use crate::store::types::Named;

/// The batch writer's connection to an SQLite file.
pub struct SqliteBatches {
    conn: Connection,
    gate: Arc<tokio::sync::Mutex<()>>,
}

impl std::fmt::Debug for SqliteBatches {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SqliteBatches")
    }
}

impl SqliteBatches {
    /// Opens the (migrated) database at `path` with the store's settings.
    pub(in crate::store) fn open(
        path: &Path,
        gate: Arc<tokio::sync::Mutex<()>>,
    ) -> Result<SqliteBatches, StoreError> {
        let conn = Connection::open(path)?;
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        conn.pragma_update(None, "foreign_keys", true)?;
        // As the store's pool: deleted content is overwritten with zeros.
        conn.pragma_update(None, "secure_delete", true)?;
        // The upper B-tree pages of a large log stay in memory (64 MiB).
        conn.pragma_update(None, "cache_size", -65536)?;
        // Checkpoints are the checkpointer's (below), never a commit's.
        conn.pragma_update(None, "wal_autocheckpoint", 0)?;
        conn.busy_timeout(Duration::from_secs(30))?;
        conn.set_prepared_statement_cache_capacity(32);
        Ok(SqliteBatches { conn, gate })
    }

    /// A write transaction (SQLite's write lock from the start), after the
    /// store's other writers ahead in the queue. Blocking: call it from the
    /// writer's thread, never from the async runtime.
    pub fn transaction(&mut self) -> Result<SqliteBatchTx<'_>, StoreError> {
        let gate = self.gate.blocking_lock();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        Ok(SqliteBatchTx { tx, _gate: gate })
    }
}

/// A write transaction of the batch writer; nothing of it is visible to
/// others until [`SqliteBatchTx::commit`], and dropping it rolls it back.
pub struct SqliteBatchTx<'c> {
    tx: rusqlite::Transaction<'c>,
    _gate: tokio::sync::MutexGuard<'c, ()>,
}

impl SqliteBatchTx<'_> {
    /// The session's log position, or `None` if there is no such session.
    pub fn head(&self, session_id: &SessionId) -> Result<Option<LogHead>, StoreError> {
        Ok(self
            .tx
            .prepare_cached("SELECT next_seq, event_count, stage FROM sessions WHERE id = $1")?
            .query_row(params![session_id], |r| {
                Ok(LogHead {
                    next_seq: r.get(0)?,
                    event_count: r.get(1)?,
                    stage: r.get::<_, Named<SessionStage>>(2)?.0,
                })
            })
            .optional()?)
    }

    /// The content hash and event count of batch `seq`, if it is stored.
    pub fn stored_batch(
        &self,
        session_id: &SessionId,
        seq: i64,
    ) -> Result<Option<(String, i64)>, StoreError> {
        Ok(self
            .tx
            .prepare_cached(
                "SELECT content_hash, event_count FROM batches WHERE session_id = ?1 AND seq = ?2",
            )?
            .query_row(params![session_id, seq], |r| Ok((r.get(0)?, r.get(1)?)))
            .optional()?)
    }

    /// The session's stored log (JSON bodies, in order).
    pub fn event_bodies(&self, session_id: &SessionId) -> Result<Vec<String>, StoreError> {
        let mut select = self.tx.prepare_cached(EVENT_BODIES)?;
        let bodies = select
            .query_map(params![session_id], |r| r.get(0))?
            .collect::<Result<_, _>>()?;
        Ok(bodies)
    }

    /// Appends a checked batch at `head` (its `next_seq` is the batch's
    /// seq): its events, its idempotency record, the session's new position.
    pub fn append(
        &self,
        session_id: &SessionId,
        head: LogHead,
        content_hash: &str,
        now: Timestamp,
        checked: &CheckedBatch,
    ) -> Result<(), StoreError> {
        let seq = head.next_seq;
        let mut insert = self.tx.prepare_cached(
            "INSERT INTO events (session_id, idx, seq, type, step, t_ms, body, received_at, state, trial, \
             transition, seen, stage) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)",
        )?;
        for (i, e) in checked.events.iter().enumerate() {
            insert.execute(params![
                session_id,
                head.event_count + i as i64,
                seq,
                e.kind,
                e.step,
                e.t_ms,
                e.body,
                now,
                e.state,
                e.trial,
                e.transition,
                e.seen,
                e.stage.name(),
            ])?;
        }
        let accepted = checked.events.len() as i64;
        self.tx
            .prepare_cached(
                "INSERT INTO batches (session_id, seq, content_hash, event_count, received_at) \
                 VALUES (?1, ?2, ?3, ?4, ?5)",
            )?
            .execute(params![session_id, seq, content_hash, accepted, now])?;
        let [started, ready, tested] = reached(checked.stage, now);
        self.tx
            .prepare_cached(
                "UPDATE sessions SET next_seq = next_seq + 1, event_count = event_count + ?1, stage = ?2, \
                 last_seen_at = ?3, started_at = COALESCE(started_at, ?4), ready_at = COALESCE(ready_at, ?5), \
                 tested_at = COALESCE(tested_at, ?6) WHERE id = ?7",
            )?
            .execute(params![
                accepted,
                checked.stage.name(),
                now,
                started,
                ready,
                tested,
                session_id,
            ])?;
        Ok(())
    }

    pub fn commit(self) -> Result<(), StoreError> {
        Ok(self.tx.commit()?)
    }
}

/// How often the checkpointer copies the WAL into the database.
const CHECKPOINT_EVERY: Duration = Duration::from_millis(500);
/// The checkpointer holds the writers only for this many frames at most.
const FRAMES_LEFT_FOR_THE_GATE: i64 = 256;
/// Passes without the gate at most, should the writers outrun the copy.
const MAX_PASSES: usize = 8;
/// How long one attempt to empty the WAL waits for readers of an older
/// snapshot (the writers are held meanwhile, so briefly).
const READERS_WAIT: Duration = Duration::from_millis(100);

/// Empties the WAL: copies every frame into the database and truncates the
/// file to nothing. The WAL keeps old versions of pages (the rows of a
/// withdrawn session, a raffle entry's transaction next to its session's)
/// until they are overwritten, so the writes that must leave nothing behind
/// empty it before they answer, holding the write gate. A reader of an older
/// snapshot (a long export) keeps it from being emptied; then the
/// checkpointer tries again each round, holding the gate, until it is.
#[derive(Debug)]
pub(in crate::store) struct WalEmptier {
    conn: std::sync::Mutex<Connection>,
    /// The WAL may still hold what an emptying was for.
    pending: AtomicBool,
}

impl WalEmptier {
    pub(in crate::store) fn open(path: &Path) -> Result<WalEmptier, StoreError> {
        let conn = Connection::open(path)?;
        // `TRUNCATE` waits for the readers in the busy handler.
        conn.busy_timeout(READERS_WAIT)?;
        Ok(WalEmptier {
            conn: std::sync::Mutex::new(conn),
            pending: AtomicBool::new(false),
        })
    }

    /// Empties the WAL in at most `attempts` tries; whether it is empty now.
    /// Call it holding the write gate, so that no write comes in between.
    pub(in crate::store) fn empty(&self, attempts: usize) -> Result<bool, StoreError> {
        self.pending.store(true, Ordering::SeqCst);
        let conn = self.conn.lock().expect("WAL emptier lock");
        for _ in 0..attempts {
            // The first column is 1 when readers (or a checkpoint running
            // elsewhere) kept the WAL from being copied whole and truncated.
            match conn.query_row("PRAGMA wal_checkpoint(TRUNCATE)", [], |r| r.get::<_, i64>(0)) {
                Ok(0) => {
                    self.pending.store(false, Ordering::SeqCst);
                    return Ok(true);
                }
                Ok(_) => std::thread::sleep(READERS_WAIT / 10),
                Err(e) => {
                    let e = StoreError::from(e);
                    if e.unavailable() != Some(Unavailable::Busy) {
                        return Err(e);
                    }
                }
            }
        }
        Ok(false)
    }

    fn pending(&self) -> bool {
        self.pending.load(Ordering::SeqCst)
    }
}

/// Starts the checkpointer: a thread with a connection of its own that
/// copies the WAL back into the database every [`CHECKPOINT_EVERY`], so
/// that commits never checkpoint and no batch waits for the copy and its
/// fsyncs. A round is `PASSIVE` checkpoints while the writers go on, each
/// copying what the last one left, until at most
/// [`FRAMES_LEFT_FOR_THE_GATE`] frames are left; then one more holding the
/// write gate, so that the whole WAL is copied and the next write starts it
/// over from the beginning (under steady writes a passive checkpoint never
/// catches the last frames, and the WAL would only grow; letting it grow
/// and starting over now and then measured slower). Starting over leaves
/// the old frames in the file until they are overwritten; when an emptying
/// of the WAL ([`WalEmptier`]) could not finish, the gated step empties it
/// instead. The thread ends once `alive` can no longer be upgraded (the last
/// `Store` is gone).
pub(in crate::store) fn start_checkpointer(
    path: &Path,
    gate: Arc<tokio::sync::Mutex<()>>,
    emptier: Arc<WalEmptier>,
    alive: std::sync::Weak<()>,
) -> Result<(), StoreError> {
    let conn = Connection::open(path)?;
    conn.busy_timeout(Duration::from_secs(5))?;
    std::thread::Builder::new()
        .name("checkpointer".into())
        .spawn(move || {
            // (frames in the WAL, frames copied) after a passive checkpoint.
            let checkpoint = || {
                conn.query_row("PRAGMA wal_checkpoint(PASSIVE)", [], |r| {
                    Ok((r.get::<_, i64>(1)?, r.get::<_, i64>(2)?))
                })
            };
            while alive.upgrade().is_some() {
                std::thread::sleep(CHECKPOINT_EVERY);
                let round = (|| -> Result<(), StoreError> {
                    // Copy while the writers go on, each pass the frames the
                    // last one left (fewer each time), until few are left...
                    let mut copied_before = 0;
                    for _ in 0..MAX_PASSES {
                        let (wal, copied) = checkpoint()?;
                        let left = wal - copied_before;
                        copied_before = copied;
                        if left <= FRAMES_LEFT_FOR_THE_GATE {
                            break;
                        }
                    }
                    // ...then copy the rest with the writers held, so that the
                    // whole WAL is copied and the next write starts it over.
                    let _turn = gate.blocking_lock();
                    if emptier.pending() {
                        if emptier.empty(1)? {
                            tracing::info!("the WAL is emptied (readers had kept it)");
                        }
                        return Ok(());
                    }
                    checkpoint()?;
                    Ok(())
                })();
                if let Err(e) = round {
                    tracing::warn!(error = %e, "WAL checkpoint failed");
                }
            }
        })
        .map_err(StoreError::Thread)?;
    Ok(())
}

/// Rows of `sql` read on a thread of their own with a read-only connection
/// and handed over a thousand at a time: a long export then costs no
/// hand-over between threads per row. The thread stops when the stream is
/// dropped (the client went away).
pub(in crate::store) fn blocking_rows<T: Send + 'static>(
    path: &Path,
    sql: &'static str,
    map: fn(&rusqlite::Row<'_>) -> rusqlite::Result<T>,
) -> futures_util::stream::BoxStream<'static, Result<T, StoreError>> {
    use futures_util::StreamExt;
    const ROWS_PER_HANDOVER: usize = 1024;
    let (tx, rx) = tokio::sync::mpsc::channel::<Result<Vec<T>, StoreError>>(4);
    let path = path.to_owned();
    std::thread::spawn(move || {
        let read = || -> Result<(), StoreError> {
            let conn = Connection::open_with_flags(
                &path,
                rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY | rusqlite::OpenFlags::SQLITE_OPEN_NO_MUTEX,
            )?;
            conn.busy_timeout(Duration::from_secs(30))?;
            let mut select = conn.prepare(sql)?;
            let mut rows = select.query([])?;
            let mut chunk = Vec::with_capacity(ROWS_PER_HANDOVER);
            while let Some(row) = rows.next()? {
                chunk.push(map(row)?);
                if chunk.len() == ROWS_PER_HANDOVER {
                    let full = std::mem::replace(&mut chunk, Vec::with_capacity(ROWS_PER_HANDOVER));
                    if tx.blocking_send(Ok(full)).is_err() {
                        return Ok(());
                    }
                }
            }
            if !chunk.is_empty() {
                let _ = tx.blocking_send(Ok(chunk));
            }
            Ok(())
        };
        if let Err(e) = read() {
            let _ = tx.blocking_send(Err(e));
        }
    });
    futures_util::stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|item| (item, rx)) })
        .flat_map(|chunk| {
            let items: Vec<Result<T, StoreError>> = match chunk {
                Ok(rows) => rows.into_iter().map(Ok).collect(),
                Err(e) => vec![Err(e)],
            };
            futures_util::stream::iter(items)
        })
        .boxed()
}
