//! Moving a study between databases (`sophie db copy`): every table, row by
//! row, from one store into another that holds no study yet, in one
//! transaction on the target (a copy that fails leaves the target empty).
//! [`TABLES`] names every column of every table; a test holds it to both
//! databases' migrations, so a column added to the schema and not here
//! fails the tests instead of being left behind.

use futures_util::stream::{BoxStream, StreamExt, TryStreamExt};
use sqlx::{AssertSqlSafe, Row};

use super::{Backend, Store, StoreError};

/// How a column's values travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Text,
    Int,
    Bool,
}

use Kind::{Bool, Int, Text};

/// Every table of a study and its columns, in the order of the foreign keys
/// (a session before its rows).
pub const TABLES: &[(&str, &[(&str, Kind)])] = &[
    ("settings", &[("key", Text), ("value", Text)]),
    (
        "sessions",
        &[
            ("id", Text),
            ("token_hash", Text),
            ("condition", Text),
            ("variant", Text),
            ("seed", Int),
            ("stage", Text),
            ("next_seq", Int),
            ("event_count", Int),
            ("created_at", Text),
            ("last_seen_at", Text),
            ("started_at", Text),
            ("ready_at", Text),
            ("tested_at", Text),
            ("surveyed_at", Text),
            ("raffle_entered", Bool),
            ("excluded", Bool),
            ("exclusion_reason", Text),
            ("excluded_at", Text),
            ("rehearsal", Bool),
            ("preview", Bool),
            ("pilot", Bool),
            ("period", Int),
            ("language", Text),
        ],
    ),
    (
        "assignments",
        &[
            ("session_id", Text),
            ("assigned_at", Text),
            ("policy", Text),
            ("counts", Text),
            ("candidates", Text),
            ("draw", Int),
            ("condition", Text),
            ("decided_by", Text),
        ],
    ),
    (
        "batches",
        &[
            ("session_id", Text),
            ("seq", Int),
            ("content_hash", Text),
            ("event_count", Int),
            ("received_at", Text),
        ],
    ),
    (
        "events",
        &[
            ("session_id", Text),
            ("idx", Int),
            ("seq", Int),
            ("type", Text),
            ("step", Int),
            ("t_ms", Int),
            ("body", Text),
            ("received_at", Text),
            ("state", Text),
            ("trial", Int),
            ("transition", Text),
            ("seen", Bool),
            ("stage", Text),
        ],
    ),
    (
        "surveys",
        &[
            ("session_id", Text),
            ("submitted_at", Text),
            ("q1", Int),
            ("q2", Int),
            ("q3", Int),
            ("q4", Int),
            ("q5", Int),
            ("q6", Int),
            ("q7", Int),
            ("q8", Int),
            ("q9", Int),
            ("q10", Int),
            ("q11", Int),
            ("q12", Int),
            ("q13", Int),
            ("q14", Int),
            ("q15", Int),
            ("q16", Int),
            ("q17", Int),
            ("q18", Int),
            ("comment", Text),
        ],
    ),
    (
        "questionnaires",
        &[
            ("session_id", Text),
            ("submitted_at", Text),
            ("attention_failed", Int),
        ],
    ),
    (
        "survey_answers",
        &[
            ("session_id", Text),
            ("item", Text),
            ("choice", Int),
            ("position", Int),
            ("page", Int),
            ("kind", Text),
            ("answer", Text),
        ],
    ),
    (
        "raffle_entries",
        &[
            ("id", Text),
            ("email", Text),
            ("tickets", Int),
            ("entered_on", Text),
        ],
    ),
    (
        "raffle_draws",
        &[
            ("id", Text),
            ("drawn_at", Text),
            ("seed", Text),
            ("requested", Int),
            ("entries", Int),
            ("tickets", Int),
            ("winners", Text),
        ],
    ),
    (
        "admin_sessions",
        &[("id_hash", Text), ("created_at", Text), ("expires_at", Text)],
    ),
    (
        "recruits",
        &[
            ("session_id", Text),
            ("platform", Text),
            ("participant", Text),
            ("study", Text),
            ("attempt", Text),
            ("submit_to", Text),
        ],
    ),
    (
        "recruits_seen",
        &[
            ("platform", Text),
            ("participant_hash", Text),
            ("first_seen_at", Text),
        ],
    ),
    (
        "annotations",
        &[
            ("id", Int),
            ("session_id", Text),
            ("step", Int),
            ("span", Int),
            ("t_ms", Int),
            ("code", Text),
            ("note", Text),
            ("coder", Text),
            ("created_at", Text),
            ("updated_at", Text),
        ],
    ),
    (
        "audit_log",
        &[
            ("id", Int),
            ("at", Text),
            ("researcher", Text),
            ("role", Text),
            ("action", Text),
            ("session_id", Text),
            ("reason", Text),
            ("detail", Text),
        ],
    ),
];

/// Settings that describe the database file itself, not the study: the
/// target keeps its own.
const SETTINGS_OF_THE_FILE: &[&str] = &["free_space_zeroed", super::health::READY_PROBE];

/// One value of a row, whichever database it came from.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Text(Option<String>),
    Int(Option<i64>),
    Bool(Option<bool>),
}

/// A row of either database, read column by column as [`Kind`] says.
trait ReadColumn {
    fn value(&self, i: usize, kind: Kind) -> Result<Value, sqlx::Error>;
}

macro_rules! read_column {
    ($($row:ty),*) => {$(
        impl ReadColumn for $row {
            fn value(&self, i: usize, kind: Kind) -> Result<Value, sqlx::Error> {
                Ok(match kind {
                    Text => Value::Text(self.try_get(i)?),
                    Int => Value::Int(self.try_get(i)?),
                    Bool => Value::Bool(self.try_get(i)?),
                })
            }
        }
    )*};
}

read_column!(sqlx::sqlite::SqliteRow, sqlx::postgres::PgRow);

/// Rows per insert statement (parameters stay under SQLite's 32,766).
const ROWS_PER_INSERT: usize = 500;

/// Why a copy did not happen.
#[derive(Debug, thiserror::Error)]
pub enum CopyError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(
        "the target already holds a study ({sessions} sessions, {entries} raffle entries): copy into an empty database"
    )]
    TargetNotEmpty { sessions: i64, entries: i64 },
}

impl From<sqlx::Error> for CopyError {
    fn from(e: sqlx::Error) -> Self {
        CopyError::Store(e.into())
    }
}

impl Store {
    /// Rows per table, in [`TABLES`]' order.
    pub async fn row_counts(&self) -> Result<Vec<(&'static str, i64)>, StoreError> {
        let mut counts = Vec::with_capacity(TABLES.len());
        for (table, _) in TABLES {
            let sql = format!("SELECT COUNT(*) FROM {table}");
            let n: i64 =
                on_db!(self, db => sqlx::query_scalar(AssertSqlSafe(sql)).fetch_one(db.readers()).await?);
            counts.push((*table, n));
        }
        Ok(counts)
    }

    /// Copies every row of this study into `target`, which must hold none.
    pub async fn copy_into(&self, target: &Store) -> Result<(), CopyError> {
        let sessions = target.row_counts().await?;
        let count = |t: &str| sessions.iter().find(|(n, _)| *n == t).map_or(0, |(_, n)| *n);
        if count("sessions") > 0 || count("raffle_entries") > 0 {
            return Err(CopyError::TargetNotEmpty {
                sessions: count("sessions"),
                entries: count("raffle_entries"),
            });
        }
        on_db!(target, db => {
            let mut tx = db.begin_write().await?;
            for (table, columns) in TABLES {
                let keep = SETTINGS_OF_THE_FILE.iter().map(|k| format!("'{k}'")).collect::<Vec<_>>();
                let clear = match *table {
                    "settings" => format!("DELETE FROM settings WHERE key NOT IN ({})", keep.join(", ")),
                    _ => format!("DELETE FROM {table}"),
                };
                sqlx::query(AssertSqlSafe(clear)).execute(&mut *tx).await?;
                let names = columns.iter().map(|(c, _)| *c).collect::<Vec<_>>().join(", ");
                let mut rows = self.table_rows(table, columns).try_chunks(ROWS_PER_INSERT);
                while let Some(chunk) = rows.try_next().await.map_err(|e| e.1)? {
                    let tuples = (0..chunk.len())
                        .map(|i| format!("({})", super::parameters(i * columns.len() + 1, columns.len())))
                        .collect::<Vec<_>>()
                        .join(", ");
                    let sql = format!("INSERT INTO {table} ({names}) VALUES {tuples} ON CONFLICT DO NOTHING");
                    let mut insert = sqlx::query(AssertSqlSafe(sql));
                    for value in chunk.into_iter().flatten() {
                        insert = match value {
                            Value::Text(v) => insert.bind(v),
                            Value::Int(v) => insert.bind(v),
                            Value::Bool(v) => insert.bind(v),
                        };
                    }
                    insert.execute(&mut *tx).await?;
                }
            }
            tx.commit().await?;
            Ok(())
        })
    }

    /// A table's rows, streamed in the order of its first column (the
    /// settings of the file left out).
    fn table_rows<'a>(
        &'a self,
        table: &'static str,
        columns: &'static [(&'static str, Kind)],
    ) -> BoxStream<'a, Result<Vec<Value>, StoreError>> {
        let names = columns.iter().map(|(c, _)| *c).collect::<Vec<_>>().join(", ");
        let sql = format!("SELECT {names} FROM {table} ORDER BY 1");
        let decode = move |row: &dyn ReadColumn| -> Result<Vec<Value>, sqlx::Error> {
            columns
                .iter()
                .enumerate()
                .map(|(i, (_, kind))| row.value(i, *kind))
                .collect()
        };
        let rows = on_db!(self, db => sqlx::query(AssertSqlSafe(sql))
            .fetch(db.readers())
            .map(move |row| Ok(decode(&row?)?))
            .boxed());
        rows.try_filter(move |row| {
            let file_setting = table == "settings"
                && matches!(&row[0], Value::Text(Some(k)) if SETTINGS_OF_THE_FILE.contains(&k.as_str()));
            std::future::ready(!file_setting)
        })
        .boxed()
    }

    /// Which database this store is on, by name (for messages).
    pub fn kind(&self) -> &'static str {
        match &*self.db {
            Backend::Sqlite(_) => "SQLite",
            Backend::Postgres(_) => "PostgreSQL",
        }
    }
}
