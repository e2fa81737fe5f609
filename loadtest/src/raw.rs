//! The baseline of `sophie-loadtest --raw`: the event rows the server
//! stored, inserted straight into a fresh SQLite file of the same schema and
//! settings (WAL, synchronous NORMAL, foreign keys) with one prepared
//! statement, in transactions of the load's batch size. No HTTP, no replay,
//! no async driver: what SQLite itself takes on this machine. SQL outside
//! the server's store on purpose, because bypassing the store is the point.
//! On a PostgreSQL `--db`, [`postgres`] measures PostgreSQL's own ceiling instead.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use rusqlite::types::Value;
use rusqlite::{Connection, params, params_from_iter};
use serde::{Deserialize, Serialize};

pub mod postgres;

/// The server's migrations, each one's SQL applied in order: the same schema.
static MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("../migrations/sqlite");

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RawInsert {
    pub rows: u64,
    pub rows_per_transaction: usize,
    pub seconds: f64,
    pub rows_per_s: f64,
}

/// The columns of an event row, in the order of the schema.
const EVENT_COLUMNS: &str =
    "session_id, idx, seq, type, step, t_ms, body, received_at, state, trial, transition, seen, stage";

/// One event row, its cells as SQLite holds them.
type Row = Vec<Value>;

/// Inserts up to `limit` of the events stored in `source` into a new
/// database beside it, `per_transaction` rows per transaction.
pub async fn insert_rows(source: &Path, per_transaction: usize, limit: u64) -> anyhow::Result<RawInsert> {
    let source = source.to_owned();
    tokio::task::spawn_blocking(move || insert_blocking(&source, per_transaction, limit)).await?
}

fn insert_blocking(source: &Path, per_transaction: usize, limit: u64) -> anyhow::Result<RawInsert> {
    let target = source.with_extension("raw.db");
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", target.display()));
    }
    let mut db = Connection::open(&target).context("creating the raw database")?;
    db.pragma_update(None, "journal_mode", "WAL")?;
    db.pragma_update(None, "synchronous", "NORMAL")?;
    db.pragma_update(None, "foreign_keys", true)?;
    for migration in MIGRATIONS.iter() {
        db.execute_batch(migration.sql.as_str())?;
    }
    db.execute("ATTACH DATABASE ?1 AS src", params![source.display().to_string()])?;
    db.execute_batch("INSERT INTO sessions SELECT * FROM src.sessions")?;
    let rows: Vec<Row> = {
        let mut select = db.prepare(&format!("SELECT {EVENT_COLUMNS} FROM src.events LIMIT ?1"))?;
        let width = select.column_count();
        select
            .query_map(params![limit as i64], |r| (0..width).map(|i| r.get(i)).collect())?
            .collect::<Result<_, _>>()?
    };
    db.execute_batch("DETACH DATABASE src")?;
    let began = Instant::now();
    for chunk in rows.chunks(per_transaction.max(1)) {
        let tx = db.transaction()?;
        {
            let marks: Vec<String> = (1..=chunk[0].len()).map(|i| format!("?{i}")).collect();
            let mut insert = tx.prepare_cached(&format!(
                "INSERT INTO events ({EVENT_COLUMNS}) VALUES ({})",
                marks.join(", ")
            ))?;
            for row in chunk {
                insert.execute(params_from_iter(row))?;
            }
        }
        tx.commit()?;
    }
    let seconds = began.elapsed().as_secs_f64();
    drop(db);
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", target.display()));
    }
    Ok(RawInsert {
        rows: rows.len() as u64,
        rows_per_transaction: per_transaction,
        seconds,
        rows_per_s: rows.len() as f64 / seconds.max(1e-9),
    })
}
