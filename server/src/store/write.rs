//! A write transaction of the store, on either database, with the turn to
//! write that it was begun in (SQLite's write gate; PostgreSQL's lock is
//! the transaction's own).

use sqlx::{Database, Transaction};

use super::error::StoreError;

pub(super) struct WriteTx<DB: Database, Turn> {
    tx: Transaction<'static, DB>,
    turn: Turn,
}

impl<DB: Database, Turn> WriteTx<DB, Turn> {
    pub(super) fn new(tx: Transaction<'static, DB>, turn: Turn) -> Self {
        WriteTx { tx, turn }
    }

    /// Commits; the turn to write is still held until the returned one is
    /// dropped (for the writes that must empty SQLite's WAL before another).
    pub(super) async fn commit(self) -> Result<Turn, StoreError> {
        self.tx.commit().await?;
        Ok(self.turn)
    }
}

impl<DB: Database, Turn> std::ops::Deref for WriteTx<DB, Turn> {
    type Target = DB::Connection;
    fn deref(&self) -> &Self::Target {
        &self.tx
    }
}

impl<DB: Database, Turn> std::ops::DerefMut for WriteTx<DB, Turn> {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.tx
    }
}
