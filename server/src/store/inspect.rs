//! Reading the whole database, for the tests (feature `test-support`, which
//! only the test targets enable): a dump that two equal databases share,
//! a table's columns, whether a table keeps SQLite's rowid.

use sqlx::AssertSqlSafe;

use super::{Store, StoreError};

impl Store {
    /// A textual dump of the whole database (schema and every row, sorted):
    /// two dumps are equal exactly when the databases hold the same data.
    pub async fn dump(&self) -> Result<String, StoreError> {
        let tables: Vec<(String, String)> =
            sqlx::query_as("SELECT name, sql FROM sqlite_master WHERE type = 'table' ORDER BY name")
                .fetch_all(&self.pool)
                .await?;
        let mut out = String::new();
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
                .fetch_all(&self.pool)
                .await?;
            for row in rows {
                out.push_str(&format!("{table}: {row}\n"));
            }
        }
        Ok(out)
    }

    /// The columns of a table, in order.
    pub async fn table_columns(&self, table: &str) -> Result<Vec<String>, StoreError> {
        let names = sqlx::query_scalar("SELECT name FROM pragma_table_info(?) ORDER BY cid").bind(table);
        Ok(names.fetch_all(&self.pool).await?)
    }

    /// Whether a table keeps SQLite's hidden rowid (an insertion order).
    pub async fn has_rowid(&self, table: &str) -> Result<bool, StoreError> {
        let sql = format!("SELECT rowid FROM \"{}\" LIMIT 1", table.replace('"', ""));
        Ok(sqlx::query(AssertSqlSafe(sql))
            .fetch_optional(&self.pool)
            .await
            .is_ok())
    }
}
