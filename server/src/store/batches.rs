//! Appending event batches: what the batch writer (`ingest`) asks of the
//! store, on a connection of its own, with the same methods on both
//! databases. SQLite's side is `sqlite::batches` (rusqlite, the write
//! gate), PostgreSQL's `postgres::batches` (row locks on the sessions, the
//! rows of a whole group written by one statement per table at commit).

use super::error::StoreError;
use super::log::{CheckedBatch, LogHead};
use super::postgres::batches::{PgBatchTx, PgBatches};
use super::sqlite::batches::{SqliteBatchTx, SqliteBatches};
use crate::clock::Timestamp;
use crate::domain::SessionId;

/// The batch writer's connection.
#[derive(Debug)]
pub enum BatchConnection {
    Sqlite(SqliteBatches),
    /// Boxed: the larger by far, and there is one per process.
    Postgres(Box<PgBatches>),
}

impl BatchConnection {
    /// A write transaction: on SQLite, after the store's other writers
    /// ahead in the queue; on PostgreSQL, alongside them (each session's row
    /// is locked by the transaction that appends to it). Blocking: call it
    /// from the writer's thread, never from the async runtime.
    pub fn transaction(&mut self) -> Result<BatchTx<'_>, StoreError> {
        Ok(match self {
            BatchConnection::Sqlite(c) => BatchTx::Sqlite(c.transaction()?),
            BatchConnection::Postgres(c) => BatchTx::Postgres(Box::new(c.transaction()?)),
        })
    }
}

/// A write transaction of the batch writer; nothing of it is visible to
/// others until [`BatchTx::commit`], and dropping it rolls it back.
pub enum BatchTx<'c> {
    Sqlite(SqliteBatchTx<'c>),
    /// Boxed: the larger by far (one allocation per group of batches).
    Postgres(Box<PgBatchTx<'c>>),
}

impl BatchTx<'_> {
    /// Takes the logs of these sessions for this transaction, in one go and
    /// in one order (so that two processes never wait for each other in a
    /// circle). SQLite's write lock already covers every session.
    pub fn lock_heads(&mut self, session_ids: &[SessionId]) -> Result<(), StoreError> {
        match self {
            BatchTx::Sqlite(_) => Ok(()),
            BatchTx::Postgres(tx) => tx.lock_heads(session_ids),
        }
    }

    /// The session's log position, or `None` if there is no such session.
    pub fn head(&mut self, session_id: &SessionId) -> Result<Option<LogHead>, StoreError> {
        match self {
            BatchTx::Sqlite(tx) => tx.head(session_id),
            BatchTx::Postgres(tx) => tx.head(session_id),
        }
    }

    /// The content hash and event count of batch `seq`, if it is stored.
    pub fn stored_batch(
        &mut self,
        session_id: &SessionId,
        seq: i64,
    ) -> Result<Option<(String, i64)>, StoreError> {
        match self {
            BatchTx::Sqlite(tx) => tx.stored_batch(session_id, seq),
            BatchTx::Postgres(tx) => tx.stored_batch(session_id, seq),
        }
    }

    /// The session's stored log (JSON bodies, in order).
    pub fn event_bodies(&mut self, session_id: &SessionId) -> Result<Vec<String>, StoreError> {
        match self {
            BatchTx::Sqlite(tx) => tx.event_bodies(session_id),
            BatchTx::Postgres(tx) => tx.event_bodies(session_id),
        }
    }

    /// Appends a checked batch at `head` (its `next_seq` is the batch's
    /// seq): its events, its idempotency record, the session's new position.
    pub fn append(
        &mut self,
        session_id: &SessionId,
        head: LogHead,
        content_hash: &str,
        now: Timestamp,
        checked: &CheckedBatch,
    ) -> Result<(), StoreError> {
        match self {
            BatchTx::Sqlite(tx) => tx.append(session_id, head, content_hash, now, checked),
            BatchTx::Postgres(tx) => tx.append(session_id, head, content_hash, now, checked),
        }
    }

    pub fn commit(self) -> Result<(), StoreError> {
        match self {
            BatchTx::Sqlite(tx) => tx.commit(),
            BatchTx::Postgres(tx) => tx.commit(),
        }
    }
}
