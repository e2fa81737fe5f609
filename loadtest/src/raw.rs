//! The baseline of `sophie-loadtest --raw`: the event rows the server
//! stored, inserted straight into a fresh SQLite file of the same schema and
//! settings (WAL, synchronous NORMAL, foreign keys) with one prepared
//! statement, in transactions of the load's batch size. No HTTP, no replay,
//! no async driver: what SQLite itself takes on this machine. The only SQL
//! outside `store.rs`, because bypassing the store is the point.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use rusqlite::{Connection, params};
use serde::{Deserialize, Serialize};

/// The server's migrations, each one's SQL applied in order: the same schema.
static MIGRATIONS: sqlx::migrate::Migrator = sqlx::migrate!("../migrations");

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RawInsert {
    pub rows: u64,
    pub rows_per_transaction: usize,
    pub seconds: f64,
    pub rows_per_s: f64,
}

type Row = (
    String,
    i64,
    i64,
    String,
    i64,
    i64,
    String,
    String,
    String,
    i64,
    Option<String>,
    Option<bool>,
    String,
);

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
        let mut select = db.prepare(
            "SELECT session_id, idx, seq, type, step, t_ms, body, received_at, state, trial, transition, seen, \
             stage FROM src.events LIMIT ?1",
        )?;
        select
            .query_map(params![limit as i64], |r| {
                Ok((
                    r.get(0)?,
                    r.get(1)?,
                    r.get(2)?,
                    r.get(3)?,
                    r.get(4)?,
                    r.get(5)?,
                    r.get(6)?,
                    r.get(7)?,
                    r.get(8)?,
                    r.get(9)?,
                    r.get(10)?,
                    r.get(11)?,
                    r.get(12)?,
                ))
            })?
            .collect::<Result<_, _>>()?
    };
    db.execute_batch("DETACH DATABASE src")?;
    let began = Instant::now();
    for chunk in rows.chunks(per_transaction.max(1)) {
        let tx = db.transaction()?;
        {
            let mut insert = tx.prepare_cached(
                "INSERT INTO events (session_id, idx, seq, type, step, t_ms, body, received_at, state, trial, \
                 transition, seen, stage) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)",
            )?;
            for r in chunk {
                insert.execute(params![
                    r.0, r.1, r.2, r.3, r.4, r.5, r.6, r.7, r.8, r.9, r.10, r.11, r.12
                ])?;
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
