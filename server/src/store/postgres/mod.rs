//! A PostgreSQL database, which any number of `sophie serve` processes
//! share. Every write transaction of the store (consent and its assignment,
//! the questionnaire, the raffle, withdrawal, sign-ins) takes one advisory
//! lock for its duration, so these writes are one queue across all the
//! processes, as SQLite's are within one: the least-filled condition and
//! the insert of the session are one decision however many processes
//! consent at once. Batches do not take it: each locks the rows of its own
//! sessions (`batches`), so two processes append to different sessions at
//! once and to one session in turn.

pub(super) mod batches;

use std::str::FromStr;
use std::time::Duration;

use futures_util::stream::{BoxStream, StreamExt};
use sqlx::postgres::{PgConnectOptions, PgPoolOptions};
use sqlx::{PgPool, Postgres};

use super::error::StoreError;
use super::rows::{EVENTS_EXPORT, EventExport};
use super::write::WriteTx;
use crate::config::PostgresUrl;

/// The advisory lock of the study's writes ("sophie" in ASCII): one key for
/// one study, since a study is a database.
const WRITES_LOCK: i64 = 0x736f_7068_6965;

/// Connections of one process's pool at most. Several processes share the
/// server's `max_connections` (100 by default): keep processes × this
/// (plus one batch connection each) below it.
const POOL_CONNECTIONS: u32 = 16;

/// PostgreSQL has no turn to hand out: its locks are taken in the
/// transactions themselves.
#[derive(Debug)]
pub(super) struct Turn;

/// The PostgreSQL side of a [`Store`](super::Store).
#[derive(Debug)]
pub(super) struct PostgresDb {
    pool: PgPool,
    options: PgConnectOptions,
}

impl PostgresDb {
    /// Connects and runs the migrations (PostgreSQL's own, in
    /// `migrations/postgres/`; sqlx takes a lock of its own while it does,
    /// so processes that start together migrate once).
    pub(super) async fn open(url: &PostgresUrl) -> Result<PostgresDb, StoreError> {
        let options = PgConnectOptions::from_str(url.expose())
            .map_err(|e| StoreError::Url(e.to_string()))?
            .application_name("sophie");
        let pool = PgPoolOptions::new()
            .max_connections(POOL_CONNECTIONS)
            .acquire_timeout(Duration::from_secs(30))
            .connect_with(options.clone())
            .await?;
        sqlx::migrate!("../migrations/postgres").run(&pool).await?;
        Ok(PostgresDb { pool, options })
    }

    pub(super) async fn close(&self) {
        self.pool.close().await;
    }

    pub(super) fn readers(&self) -> &PgPool {
        &self.pool
    }

    /// Writes of one statement are atomic by themselves.
    pub(super) fn writer(&self) -> &PgPool {
        &self.pool
    }

    pub(super) async fn write_turn(&self) -> Turn {
        Turn
    }

    /// A write transaction holding the study's write lock until it ends.
    pub(super) async fn begin_write(&self) -> Result<WriteTx<Postgres, Turn>, StoreError> {
        let mut tx = self.pool.begin().await?;
        sqlx::query("SELECT pg_advisory_xact_lock($1)")
            .bind(WRITES_LOCK)
            .execute(&mut *tx)
            .await?;
        Ok(WriteTx::new(tx, Turn))
    }

    /// Nothing to empty: PostgreSQL's WAL and its dead rows are the
    /// database server's to recycle (autovacuum).
    pub(super) async fn empty_wal(&self, _turn: &Turn, _after: &str) {}

    /// A connection of its own for the batch writer's thread.
    pub(super) fn batch_connection(&self) -> Result<batches::PgBatches, StoreError> {
        batches::PgBatches::open(self.options.clone())
    }

    /// Every event, by session and position, streamed by the driver.
    pub(super) fn stream_events(&self) -> BoxStream<'_, Result<EventExport, StoreError>> {
        sqlx::query_as(EVENTS_EXPORT)
            .fetch(&self.pool)
            .map(|r| r.map_err(StoreError::from))
            .boxed()
    }
}
