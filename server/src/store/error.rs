//! The store's one error: a failure of the database itself, never the
//! caller's fault, and which of them say the database cannot take a write
//! just now (a 503 with `Retry-After`, not a 500).

/// A failure of the database itself (never the caller's fault).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database: {0}")]
    Sqlx(sqlx::Error),
    #[error("database migration: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    #[error("cannot create the database folder {path}: {source}")]
    Folder { path: String, source: std::io::Error },
    #[error("the database holds a value it cannot read: {0}")]
    Corrupt(String),
    #[error("database (batch writer): {0}")]
    Sqlite(rusqlite::Error),
    #[error("the batch writer has stopped (the server is shutting down)")]
    WriterStopped,
    #[error("cannot start a database thread: {0}")]
    Thread(std::io::Error),
    #[error("the PostgreSQL URL is not one the driver reads: {0}")]
    Url(String),
}

/// A stored value that does not decode (a condition, a stage, a time, an id
/// that is none) is [`StoreError::Corrupt`]; every other error is the driver's.
impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            sqlx::Error::ColumnDecode { index, source } => {
                StoreError::Corrupt(format!("column {index}: {source}"))
            }
            sqlx::Error::Decode(source) => StoreError::Corrupt(source.to_string()),
            e => StoreError::Sqlx(e),
        }
    }
}

impl From<rusqlite::Error> for StoreError {
    fn from(e: rusqlite::Error) -> Self {
        match e {
            rusqlite::Error::FromSqlConversionFailure(index, _, source) => {
                StoreError::Corrupt(format!("column {index}: {source}"))
            }
            e => StoreError::Sqlite(e),
        }
    }
}

/// Why the database cannot take a write now, though the request was fine:
/// the client should keep its data and try again later (HTTP 503).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unavailable {
    /// The disk or the database's size limit is full.
    Full,
    /// The database file or its folder cannot be written.
    ReadOnly,
    /// Another writer held the database for too long.
    Busy,
    /// The operating system failed to read or write the file.
    Io,
}

impl Unavailable {
    /// What is wrong, for the person who reads the error.
    pub fn message(self) -> &'static str {
        match self {
            Unavailable::Full => "the study's database is full; nothing was stored, please try again later",
            Unavailable::ReadOnly => {
                "the study's database is read-only at the moment; nothing was stored, please try again later"
            }
            Unavailable::Busy => "the study's database is busy; nothing was stored, please try again shortly",
            Unavailable::Io => {
                "the study's database cannot be written at the moment; nothing was stored, please try again later"
            }
        }
    }
}

impl StoreError {
    /// The failure, when it is the database's state rather than a bug: a
    /// full disk, a read-only file, a lock held too long, an I/O error.
    pub fn unavailable(&self) -> Option<Unavailable> {
        match self {
            StoreError::Sqlx(sqlx::Error::PoolTimedOut | sqlx::Error::PoolClosed) => Some(Unavailable::Busy),
            StoreError::Sqlx(sqlx::Error::Io(_)) => Some(Unavailable::Io),
            StoreError::Sqlx(sqlx::Error::Database(e)) => {
                match e.try_downcast_ref::<sqlx::postgres::PgDatabaseError>() {
                    Some(pg) => Unavailable::of_postgres(pg.code()),
                    None => Unavailable::of_sqlite(e.code()?.parse().ok()?, e.message()),
                }
            }
            StoreError::Sqlite(rusqlite::Error::SqliteFailure(e, message)) => {
                Unavailable::of_sqlite(e.extended_code, message.as_deref().unwrap_or_default())
            }
            StoreError::WriterStopped => Some(Unavailable::Busy),
            _ => None,
        }
    }
}

impl Unavailable {
    /// A PostgreSQL error code (SQLSTATE) that is the database's state.
    fn of_postgres(code: &str) -> Option<Unavailable> {
        match code {
            // disk_full, out_of_memory, too_many_connections: class 53.
            "53100" => Some(Unavailable::Full),
            c if c.starts_with("53") => Some(Unavailable::Busy),
            // read_only_sql_transaction (a standby, or default_transaction_read_only).
            "25006" => Some(Unavailable::ReadOnly),
            // serialization_failure, deadlock_detected, lock_not_available.
            "40001" | "40P01" | "55P03" => Some(Unavailable::Busy),
            // admin_shutdown, crash_shutdown, cannot_connect_now: the server restarts.
            "57P01" | "57P02" | "57P03" => Some(Unavailable::Busy),
            // connection_exception and its subclasses.
            c if c.starts_with("08") => Some(Unavailable::Io),
            // io_error and friends: class 58.
            c if c.starts_with("58") => Some(Unavailable::Io),
            _ => None,
        }
    }

    /// An SQLite (extended) result code that is the database's state.
    fn of_sqlite(code: i32, message: &str) -> Option<Unavailable> {
        // The primary result codes are the low byte of the extended ones.
        match code & 0xff {
            13 => Some(Unavailable::Full),    // SQLITE_FULL
            8 => Some(Unavailable::ReadOnly), // SQLITE_READONLY
            5 | 6 => Some(Unavailable::Busy), // SQLITE_BUSY, SQLITE_LOCKED
            // SQLITE_IOERR, SQLITE_CANTOPEN: a read-only file system says so.
            10 | 14 if message.contains("readonly") || message.contains("read-only") => {
                Some(Unavailable::ReadOnly)
            }
            10 | 14 => Some(Unavailable::Io),
            _ => None,
        }
    }
}
