//! `sophie backup`'s SQL: a consistent copy of an SQLite study while its
//! server runs, and the copy's integrity check. `VACUUM INTO` reads one
//! snapshot on a connection of its own (in WAL mode the server's writers go
//! on meanwhile) and writes a new file of the live rows only, so the copy
//! holds no deleted data in its free pages either.

use std::path::Path;
use std::time::Duration;

use rusqlite::{Connection, OpenFlags};

use super::StoreError;

/// How long the copy waits for a lock it cannot share (a checkpoint that
/// truncates the WAL); reading the snapshot itself never waits for writers.
const BUSY_TIMEOUT: Duration = Duration::from_secs(30);

/// Opens an existing database file; never creates one.
fn open_existing(path: &Path) -> Result<Connection, StoreError> {
    let connection = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )?;
    connection.busy_timeout(BUSY_TIMEOUT)?;
    Ok(connection)
}

/// Writes a consistent copy of the SQLite study `from` into the new file
/// `to` (SQLite refuses a `to` that exists and is not empty).
pub fn vacuum_into(from: &Path, to: &str) -> Result<(), StoreError> {
    let connection = open_existing(from)?;
    connection.execute("VACUUM INTO ?1", [to])?;
    Ok(())
}

/// What `PRAGMA integrity_check` finds wrong in the file at `path`: nothing
/// when it answers `ok`.
pub fn integrity_problems(path: &Path) -> Result<Vec<String>, StoreError> {
    let connection = open_existing(path)?;
    let mut statement = connection.prepare("PRAGMA integrity_check")?;
    let answers = statement
        .query_map([], |row| row.get::<_, String>(0))?
        .collect::<Result<Vec<_>, _>>()?;
    Ok(answers.into_iter().filter(|answer| answer != "ok").collect())
}
