//! The embedded SQLite file: one process, its writes in one queue.
//!
//! Reads go through a pool of connections (WAL readers never wait for the
//! writer); every write goes through the one connection of `writer`, so
//! writers queue in the pool, in order, instead of sleeping in SQLite's
//! busy handler. A write transaction begins with `BEGIN IMMEDIATE`, so that
//! SQLite takes the write lock before the first read (parallel consents
//! then see each other's sessions). The batch writer's own connection takes
//! the same gate (`batches`), and a thread checkpoints the WAL.

pub(super) mod batches;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use futures_util::stream::BoxStream;
use shared::Condition;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Sqlite, SqlitePool};

use super::error::StoreError;
use super::rows::{EVENTS_EXPORT, EventExport};
use super::types::Named;
use super::write::WriteTx;

/// The turn to write: held, every other writer of the file waits.
pub(super) type Turn = tokio::sync::OwnedMutexGuard<()>;

/// The SQLite side of a [`Store`](super::Store).
#[derive(Debug)]
pub(super) struct SqliteDb {
    /// The checkpointer thread runs while this lives (held, never read).
    _alive: Arc<()>,
    path: PathBuf,
    pool: SqlitePool,
    writer: SqlitePool,
    /// Held by every write, of this pool and of the batch writer's
    /// connection: writers queue here, in order.
    gate: Arc<tokio::sync::Mutex<()>>,
    /// Empties the WAL after the writes that must leave nothing behind.
    wal: Arc<batches::WalEmptier>,
}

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
    let done: Option<String> = sqlx::query_scalar("SELECT value FROM settings WHERE key = $1")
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
        sqlx::query("INSERT INTO settings (key, value) VALUES ($1, 'yes')")
            .bind(WITHOUT_DELETED_DATA)
            .execute(writer)
            .await?;
        Ok::<_, StoreError>(())
    };
    match rewrite.await {
        Ok(()) => Ok(!created),
        Err(e) if e.unavailable().is_some() => {
            tracing::warn!(error = %e, "not rewriting the database now");
            Ok(false)
        }
        Err(e) => Err(e),
    }
}

impl SqliteDb {
    /// Opens (creating it and its folder if needed) the SQLite file and runs
    /// the migrations.
    pub(super) async fn open(path: &Path) -> Result<SqliteDb, StoreError> {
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
            // The checkpointer thread checkpoints (`batches`), never a commit.
            .pragma("wal_autocheckpoint", "0");
        // The writer keeps the tables' upper B-tree pages in its own cache
        // (64 MiB), so appending to a large log reads little from the file.
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .acquire_timeout(Duration::from_secs(30))
            .connect_with(options.clone().pragma("cache_size", "-65536"))
            .await?;
        sqlx::migrate!("../migrations/sqlite").run(&writer).await?;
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
        Ok(SqliteDb {
            _alive: alive,
            path: path.to_owned(),
            pool,
            writer,
            gate,
            wal,
        })
    }

    /// Closes the pools (checkpointing the WAL).
    pub(super) async fn close(&self) {
        self.pool.close().await;
        self.writer.close().await;
    }

    /// The pool of readers.
    pub(super) fn readers(&self) -> &SqlitePool {
        &self.pool
    }

    /// The one connection that writes; use it in a [`Turn`].
    pub(super) fn writer(&self) -> &SqlitePool {
        &self.writer
    }

    /// The turn to write, for a write that is one statement.
    pub(super) async fn write_turn(&self) -> Turn {
        self.gate.clone().lock_owned().await
    }

    /// A write transaction on the write connection, in its turn, holding
    /// SQLite's write lock from its first read on.
    pub(super) async fn begin_write(&self) -> Result<WriteTx<Sqlite, Turn>, StoreError> {
        let turn = self.write_turn().await;
        Ok(WriteTx::new(
            self.writer.begin_with("BEGIN IMMEDIATE").await?,
            turn,
        ))
    }

    /// Empties the WAL after a write whose old data must not stay in the
    /// files (with `secure_delete`, the database file keeps none), still in
    /// the writer's `_turn`, so that no other write comes in between. The
    /// write is committed either way: when readers keep the WAL from being
    /// emptied for long, this logs it and the checkpointer empties it later,
    /// rather than failing a request whose data is already stored.
    pub(super) async fn empty_wal(&self, _turn: &Turn, after: &str) {
        /// Tries before leaving it to the checkpointer (about half a second).
        const ATTEMPTS: usize = 5;
        let wal = self.wal.clone();
        match tokio::task::spawn_blocking(move || wal.empty(ATTEMPTS)).await {
            Ok(Ok(true)) => {}
            Ok(Ok(false)) => {
                tracing::warn!(
                    after,
                    "readers keep the WAL from being emptied; the checkpointer will"
                )
            }
            Ok(Err(e)) => tracing::warn!(after, error = %e, "emptying the WAL failed; the checkpointer will"),
            Err(e) => tracing::warn!(after, error = %e, "the WAL emptier stopped; the checkpointer will"),
        }
    }

    /// A connection of its own for the batch writer's thread.
    pub(super) fn batch_connection(&self) -> Result<batches::SqliteBatches, StoreError> {
        batches::SqliteBatches::open(&self.path, self.gate.clone())
    }

    /// Every event, by session and position (millions of rows: read on a
    /// thread of their own, see `batches::blocking_rows`).
    pub(super) fn stream_events(&self) -> BoxStream<'static, Result<EventExport, StoreError>> {
        batches::blocking_rows(&self.path, EVENTS_EXPORT, |r| {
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
                flags: crate::store::SessionFlags {
                    preview: r.get(11)?,
                    pilot: r.get(12)?,
                    period: r.get(13)?,
                },
            })
        })
    }
}
