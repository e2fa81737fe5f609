//! Reading the whole database, for the tests (feature `test-support`, which
//! only the test targets enable): a dump that two equal databases share,
//! a table's columns, whether a table keeps SQLite's rowid.

use sqlx::AssertSqlSafe;

use super::{Backend, Store, StoreError};

/// Tables of PostgreSQL's dump: the study's, not the migrator's.
const PG_TABLES: &str = "SELECT table_name::text FROM information_schema.tables \
     WHERE table_schema = current_schema() AND table_name NOT LIKE '\\_sqlx%' ORDER BY table_name";

impl Store {
    /// A textual dump of the whole database (schema and every row, sorted):
    /// two dumps of one database are equal exactly when it holds the same
    /// data.
    pub async fn dump(&self) -> Result<String, StoreError> {
        let mut out = String::new();
        match &*self.db {
            Backend::Sqlite(db) => {
                let tables: Vec<(String, String)> =
                    sqlx::query_as("SELECT name, sql FROM sqlite_master WHERE type = 'table' ORDER BY name")
                        .fetch_all(db.readers())
                        .await?;
                for (table, schema) in tables {
                    out.push_str(&schema);
                    out.push_str(";\n");
                    let columns = self.table_columns(&table).await?;
                    let expr = columns
                        .iter()
                        .map(|c| format!("quote(\"{c}\")"))
                        .collect::<Vec<_>>()
                        .join(" || ',' || ");
                    let sql = format!("SELECT {expr} FROM \"{table}\" ORDER BY 1");
                    let rows: Vec<String> = sqlx::query_scalar(AssertSqlSafe(sql))
                        .fetch_all(db.readers())
                        .await?;
                    for row in rows {
                        out.push_str(&format!("{table}: {row}\n"));
                    }
                }
            }
            Backend::Postgres(db) => {
                let tables: Vec<String> = sqlx::query_scalar(PG_TABLES).fetch_all(db.readers()).await?;
                for table in tables {
                    let columns = self.table_columns(&table).await?;
                    out.push_str(&format!("TABLE {table} ({});\n", columns.join(", ")));
                    let sql = format!("SELECT row_to_json(t)::text FROM \"{table}\" t ORDER BY 1");
                    let rows: Vec<String> = sqlx::query_scalar(AssertSqlSafe(sql))
                        .fetch_all(db.readers())
                        .await?;
                    for row in rows {
                        out.push_str(&format!("{table}: {row}\n"));
                    }
                }
            }
        }
        Ok(out)
    }

    /// The study's tables, by name (the migrator's own left out).
    pub async fn tables(&self) -> Result<Vec<String>, StoreError> {
        Ok(match &*self.db {
            Backend::Sqlite(db) => {
                sqlx::query_scalar(
                    "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE '\\_sqlx%' ESCAPE '\\' \
                     ORDER BY name",
                )
                .fetch_all(db.readers())
                .await?
            }
            Backend::Postgres(db) => sqlx::query_scalar(PG_TABLES).fetch_all(db.readers()).await?,
        })
    }

    /// The columns of a table, in order.
    pub async fn table_columns(&self, table: &str) -> Result<Vec<String>, StoreError> {
        Ok(match &*self.db {
            Backend::Sqlite(db) => {
                sqlx::query_scalar("SELECT name FROM pragma_table_info($1) ORDER BY cid")
                    .bind(table)
                    .fetch_all(db.readers())
                    .await?
            }
            Backend::Postgres(db) => {
                sqlx::query_scalar(
                    "SELECT column_name::text FROM information_schema.columns \
                     WHERE table_schema = current_schema() AND table_name = $1 ORDER BY ordinal_position",
                )
                .bind(table)
                .fetch_all(db.readers())
                .await?
            }
        })
    }

    /// Whether a table keeps SQLite's hidden rowid (an insertion order).
    /// PostgreSQL has none: its rows' places (`ctid`) are not kept across
    /// the rewrite of a table.
    pub async fn has_rowid(&self, table: &str) -> Result<bool, StoreError> {
        let Backend::Sqlite(db) = &*self.db else {
            return Ok(false);
        };
        let sql = format!("SELECT rowid FROM \"{}\" LIMIT 1", table.replace('"', ""));
        Ok(sqlx::query(AssertSqlSafe(sql))
            .fetch_optional(db.readers())
            .await
            .is_ok())
    }
}
