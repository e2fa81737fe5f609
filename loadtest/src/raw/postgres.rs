//! `sophie-loadtest --raw` on PostgreSQL: the event rows the server stored,
//! read back from its database and inserted straight into `raw_events`, a
//! table made `LIKE events INCLUDING ALL` in the same database (its columns,
//! primary key and checks; not its foreign key, which `LIKE` does not copy),
//! in transactions of the load's batch size. Each run starts from an empty
//! table and is timed from its first `BEGIN` to its last `COMMIT`:
//!
//! - two statements: one `INSERT … SELECT * FROM UNNEST($1::text[], …)` per
//!   transaction, the way the server's batch writer writes events, and one
//!   plain multi-row `INSERT … VALUES (…), (…)`;
//! - on one connection (the server writes on one batch connection per
//!   process), and on several at once, each given every N-th transaction
//!   (PostgreSQL commits the WAL of concurrent transactions together, so its
//!   ceiling rises with connections).
//!
//! No HTTP, no replay, no locks of sessions: what PostgreSQL itself takes on
//! this machine for the same rows. `raw_events` is dropped afterwards.

use std::ops::Range;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sophie_server::config::PostgresUrl;
use sqlx::postgres::{PgArguments, PgConnectOptions};
use sqlx::query::Query;
use sqlx::{AssertSqlSafe, Connection, PgConnection, Postgres};

/// Connections of the parallel runs unless `--raw-connections` says otherwise.
pub const DEFAULT_CONNECTIONS: usize = 4;

/// The most parameters one statement may bind (the protocol counts them in 16 bits).
const MAX_PARAMETERS: usize = u16::MAX as usize;

/// The table the raw rows go to, beside `events`.
const TABLE: &str = "raw_events";

/// The columns of `events` (`migrations/postgres/0001_study.sql`), in the
/// order of the schema, with the type of the array `UNNEST` reads each from.
const COLUMNS: [(&str, &str); 13] = [
    ("session_id", "text"),
    ("idx", "int8"),
    ("seq", "int8"),
    ("type", "text"),
    ("step", "int8"),
    ("t_ms", "int8"),
    ("body", "text"),
    ("received_at", "text"),
    ("state", "text"),
    ("trial", "int8"),
    ("transition", "text"),
    ("seen", "bool"),
    ("stage", "text"),
];

/// How a transaction's rows are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Statement {
    /// One `INSERT … SELECT * FROM UNNEST(…)` over a column array each, as the server does.
    Unnest,
    /// One `INSERT … VALUES (…), (…)`, a parameter per cell.
    Values,
}

impl std::fmt::Display for Statement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Statement::Unnest => "UNNEST",
            Statement::Values => "VALUES",
        })
    }
}

/// One timed insert of all the rows.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PgRun {
    pub statement: Statement,
    /// Connections inserting at once, each every N-th transaction.
    pub connections: usize,
    pub seconds: f64,
    pub rows_per_s: f64,
}

/// What `--raw` measured on PostgreSQL.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RawPgInsert {
    pub rows: u64,
    pub rows_per_transaction: usize,
    /// Every run, in the order run: each statement on one connection, then
    /// each on `connections`.
    pub runs: Vec<PgRun>,
    /// The faster statement on one connection.
    pub one_connection: PgRun,
    /// The faster statement on several connections.
    pub parallel: PgRun,
    /// The best of all runs: PostgreSQL's ceiling for these rows.
    pub best_rows_per_s: f64,
}

/// The events read back, column by column (as `UNNEST` takes them).
#[derive(Debug, Default)]
struct Events {
    session_id: Vec<String>,
    idx: Vec<i64>,
    seq: Vec<i64>,
    kind: Vec<String>,
    step: Vec<i64>,
    t_ms: Vec<i64>,
    body: Vec<String>,
    received_at: Vec<String>,
    state: Vec<String>,
    trial: Vec<i64>,
    transition: Vec<Option<String>>,
    seen: Vec<Option<bool>>,
    stage: Vec<String>,
}

/// An event row as read, in the order of [`COLUMNS`].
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

impl Events {
    fn len(&self) -> usize {
        self.session_id.len()
    }

    fn push(&mut self, row: Row) {
        let (
            session_id,
            idx,
            seq,
            kind,
            step,
            t_ms,
            body,
            received_at,
            state,
            trial,
            transition,
            seen,
            stage,
        ) = row;
        self.session_id.push(session_id);
        self.idx.push(idx);
        self.seq.push(seq);
        self.kind.push(kind);
        self.step.push(step);
        self.t_ms.push(t_ms);
        self.body.push(body);
        self.received_at.push(received_at);
        self.state.push(state);
        self.trial.push(trial);
        self.transition.push(transition);
        self.seen.push(seen);
        self.stage.push(stage);
    }

    /// `rows` bound as one array per column, for [`unnest_sql`].
    fn bind_arrays<'q>(
        &'q self,
        query: Query<'q, Postgres, PgArguments>,
        rows: Range<usize>,
    ) -> Query<'q, Postgres, PgArguments> {
        query
            .bind(&self.session_id[rows.clone()])
            .bind(&self.idx[rows.clone()])
            .bind(&self.seq[rows.clone()])
            .bind(&self.kind[rows.clone()])
            .bind(&self.step[rows.clone()])
            .bind(&self.t_ms[rows.clone()])
            .bind(&self.body[rows.clone()])
            .bind(&self.received_at[rows.clone()])
            .bind(&self.state[rows.clone()])
            .bind(&self.trial[rows.clone()])
            .bind(&self.transition[rows.clone()])
            .bind(&self.seen[rows.clone()])
            .bind(&self.stage[rows])
    }

    /// `rows` bound cell by cell, row after row, for [`values_sql`].
    fn bind_cells<'q>(
        &'q self,
        mut query: Query<'q, Postgres, PgArguments>,
        rows: Range<usize>,
    ) -> Query<'q, Postgres, PgArguments> {
        for i in rows {
            query = query
                .bind(&self.session_id[i])
                .bind(self.idx[i])
                .bind(self.seq[i])
                .bind(&self.kind[i])
                .bind(self.step[i])
                .bind(self.t_ms[i])
                .bind(&self.body[i])
                .bind(&self.received_at[i])
                .bind(&self.state[i])
                .bind(self.trial[i])
                .bind(&self.transition[i])
                .bind(self.seen[i])
                .bind(&self.stage[i]);
        }
        query
    }
}

/// `session_id, idx, …`: the columns, in order.
fn column_list() -> String {
    COLUMNS.map(|(name, _)| name).join(", ")
}

/// Reads up to `limit` stored events.
fn select_sql() -> String {
    format!("SELECT {} FROM events LIMIT $1", column_list())
}

/// The server's form: one array parameter per column.
fn unnest_sql() -> String {
    let arrays: Vec<String> = COLUMNS
        .iter()
        .enumerate()
        .map(|(i, (_, ty))| format!("${}::{ty}[]", i + 1))
        .collect();
    format!(
        "INSERT INTO {TABLE} ({}) SELECT * FROM UNNEST({})",
        column_list(),
        arrays.join(", ")
    )
}

/// A multi-row `VALUES` of `rows` rows, a parameter per cell, numbered row after row.
fn values_sql(rows: usize) -> String {
    let width = COLUMNS.len();
    let tuples: Vec<String> = (0..rows)
        .map(|row| {
            let marks: Vec<String> = (1..=width).map(|col| format!("${}", row * width + col)).collect();
            format!("({})", marks.join(", "))
        })
        .collect();
    format!(
        "INSERT INTO {TABLE} ({}) VALUES {}",
        column_list(),
        tuples.join(", ")
    )
}

/// The statements that can write `per_transaction` rows in one statement:
/// `VALUES` binds a parameter per cell, so not more than the protocol's
/// 65,535 (5,041 rows); `UNNEST` binds one per column whatever the rows.
fn statements(per_transaction: usize) -> Vec<Statement> {
    let mut statements = vec![Statement::Unnest];
    if per_transaction * COLUMNS.len() <= MAX_PARAMETERS {
        statements.push(Statement::Values);
    }
    statements
}

/// The transactions of `rows` rows, `per_transaction` each (the last may be
/// shorter), dealt to `connections` in turn: transaction k to connection k mod N.
fn deal(rows: usize, per_transaction: usize, connections: usize) -> Vec<Vec<Range<usize>>> {
    let per_transaction = per_transaction.max(1);
    let mut shares = vec![Vec::new(); connections.max(1)];
    let mut start = 0;
    let mut k = 0;
    while start < rows {
        let end = (start + per_transaction).min(rows);
        let share = k % shares.len();
        shares[share].push(start..end);
        start = end;
        k += 1;
    }
    shares
}

/// The faster of `runs` on `connections` connections.
fn fastest(runs: &[PgRun], connections: usize) -> Option<PgRun> {
    runs.iter()
        .filter(|r| r.connections == connections)
        .max_by(|a, b| a.rows_per_s.total_cmp(&b.rows_per_s))
        .cloned()
}

/// Inserts up to `limit` of the events stored in the database at `url`
/// into `raw_events` beside them, `per_transaction` rows per transaction,
/// with each statement on one connection and on `connections`.
pub async fn insert_rows(
    url: &PostgresUrl,
    per_transaction: usize,
    limit: u64,
    connections: usize,
) -> anyhow::Result<RawPgInsert> {
    let per_transaction = per_transaction.max(1);
    let options = PgConnectOptions::from_str(url.expose())
        .with_context(|| format!("--raw: the URL {url}"))?
        .application_name("sophie-loadtest-raw");
    let mut admin = PgConnection::connect_with(&options)
        .await
        .with_context(|| format!("--raw: connecting to {url}"))?;
    let mut events = Events::default();
    for row in sqlx::query_as::<_, Row>(AssertSqlSafe(select_sql()))
        .bind(i64::try_from(limit).unwrap_or(i64::MAX))
        .fetch_all(&mut admin)
        .await
        .context("--raw: reading the stored events")?
    {
        events.push(row);
    }
    let events = Arc::new(events);
    sqlx::raw_sql(AssertSqlSafe(format!(
        "DROP TABLE IF EXISTS {TABLE}; CREATE TABLE {TABLE} (LIKE events INCLUDING ALL)"
    )))
    .execute(&mut admin)
    .await
    .with_context(|| format!("--raw: creating {TABLE}"))?;
    let measured = measure(&mut admin, &options, &events, per_transaction, connections).await;
    // Dropped whatever happened, then the first error told.
    let dropped = sqlx::raw_sql(AssertSqlSafe(format!("DROP TABLE IF EXISTS {TABLE}")))
        .execute(&mut admin)
        .await;
    let _ = admin.close().await;
    let runs = measured?;
    dropped.with_context(|| format!("--raw: dropping {TABLE}"))?;
    let one_connection = fastest(&runs, 1).expect("one connection was measured");
    let parallel = fastest(&runs, connections).expect("the connections were measured");
    let best = runs.iter().map(|r| r.rows_per_s).fold(0.0, f64::max);
    Ok(RawPgInsert {
        rows: events.len() as u64,
        rows_per_transaction: per_transaction,
        runs,
        one_connection,
        parallel,
        best_rows_per_s: best,
    })
}

/// Every statement on one connection, then on `connections`, each from an empty table.
async fn measure(
    admin: &mut PgConnection,
    options: &PgConnectOptions,
    events: &Arc<Events>,
    per_transaction: usize,
    connections: usize,
) -> anyhow::Result<Vec<PgRun>> {
    let mut runs = Vec::new();
    let counts = match connections > 1 {
        true => vec![1, connections],
        false => vec![1],
    };
    for n in counts {
        for statement in statements(per_transaction) {
            sqlx::raw_sql(AssertSqlSafe(format!("TRUNCATE {TABLE}")))
                .execute(&mut *admin)
                .await?;
            let run = timed(options, events, per_transaction, statement, n)
                .await
                .with_context(|| format!("--raw: inserting with {statement} on {n} connection(s)"))?;
            // Off the clock: every row went in, once (the primary key refuses a second).
            let inserted: i64 = sqlx::query_scalar(AssertSqlSafe(format!("SELECT count(*) FROM {TABLE}")))
                .fetch_one(&mut *admin)
                .await?;
            anyhow::ensure!(
                inserted as usize == events.len(),
                "--raw: {statement} on {n} connection(s) left {inserted} rows in {TABLE}, not {}",
                events.len()
            );
            runs.push(run);
        }
    }
    Ok(runs)
}

/// All the rows into the empty `raw_events` with `statement`, on
/// `connections` connections at once (connected before the clock starts).
async fn timed(
    options: &PgConnectOptions,
    events: &Arc<Events>,
    per_transaction: usize,
    statement: Statement,
    connections: usize,
) -> anyhow::Result<PgRun> {
    let mut links = Vec::with_capacity(connections);
    for _ in 0..connections {
        links.push(PgConnection::connect_with(options).await?);
    }
    let shares = deal(events.len(), per_transaction, connections);
    let began = Instant::now();
    let mut tasks = tokio::task::JoinSet::new();
    for (link, share) in links.into_iter().zip(shares) {
        let events = events.clone();
        tasks.spawn(async move { insert_share(link, &events, &share, per_transaction, statement).await });
    }
    let mut done = Vec::with_capacity(connections);
    let mut failed = None;
    while let Some(joined) = tasks.join_next().await {
        match joined.context("an inserting task panicked")? {
            Ok(link) => done.push(link),
            Err(e) => {
                failed.get_or_insert(e);
            }
        }
    }
    let seconds = began.elapsed().as_secs_f64();
    for link in done {
        let _ = link.close().await;
    }
    if let Some(e) = failed {
        return Err(e.into());
    }
    Ok(PgRun {
        statement,
        connections,
        seconds,
        rows_per_s: events.len() as f64 / seconds.max(1e-9),
    })
}

/// One connection's transactions, one statement each.
async fn insert_share(
    mut link: PgConnection,
    events: &Events,
    share: &[Range<usize>],
    per_transaction: usize,
    statement: Statement,
) -> Result<PgConnection, sqlx::Error> {
    // Built once (the last, shorter transaction of `VALUES` has its own):
    // the driver prepares each text once per connection.
    let full: Arc<str> = match statement {
        Statement::Unnest => unnest_sql(),
        Statement::Values => values_sql(per_transaction),
    }
    .into();
    for rows in share {
        let sql = match statement {
            Statement::Values if rows.len() != per_transaction => values_sql(rows.len()).into(),
            _ => full.clone(),
        };
        let query = sqlx::query(AssertSqlSafe(sql));
        let query = match statement {
            Statement::Unnest => events.bind_arrays(query, rows.clone()),
            Statement::Values => events.bind_cells(query, rows.clone()),
        };
        let mut tx = link.begin().await?;
        query.execute(&mut *tx).await?;
        tx.commit().await?;
    }
    Ok(link)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn the_columns_are_those_of_the_events_table() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../migrations/postgres");
        let schema = std::fs::read_to_string(dir.join("0001_study.sql")).unwrap();
        let table = schema
            .split("CREATE TABLE events (")
            .nth(1)
            .and_then(|rest| rest.split("\n);").next())
            .expect("the events table");
        let columns: Vec<(String, String)> = table
            .lines()
            .map(str::trim)
            .filter(|line| !line.is_empty() && !line.starts_with("PRIMARY KEY") && !line.starts_with("--"))
            .map(|line| {
                let mut words = line.split_whitespace();
                let name = words.next().unwrap().to_owned();
                let ty = match words.next().unwrap().trim_end_matches(',') {
                    "TEXT" => "text",
                    "BIGINT" => "int8",
                    "BOOLEAN" => "bool",
                    other => panic!("a type to map: {other}"),
                };
                (name, ty.to_owned())
            })
            .collect();
        let ours: Vec<(String, String)> = COLUMNS
            .iter()
            .map(|(n, t)| (n.to_string(), t.to_string()))
            .collect();
        assert_eq!(columns, ours);
        // No later migration changes the table.
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let sql = std::fs::read_to_string(&path).unwrap().to_lowercase();
            if !path.ends_with("0001_study.sql") {
                assert!(!sql.contains("table events"), "{} changes events", path.display());
            }
        }
    }

    #[test]
    fn unnest_is_the_servers_statement_into_raw_events() {
        assert_eq!(
            unnest_sql(),
            "INSERT INTO raw_events (session_id, idx, seq, type, step, t_ms, body, received_at, state, \
             trial, transition, seen, stage) SELECT * FROM UNNEST($1::text[], $2::int8[], \
             $3::int8[], $4::text[], $5::int8[], $6::int8[], $7::text[], $8::text[], $9::text[], \
             $10::int8[], $11::text[], $12::bool[], $13::text[])"
        );
        assert_eq!(
            select_sql(),
            "SELECT session_id, idx, seq, type, step, t_ms, body, received_at, state, trial, \
             transition, seen, stage FROM events LIMIT $1"
        );
    }

    #[test]
    fn values_numbers_its_parameters_row_after_row() {
        let one = values_sql(1);
        assert!(
            one.ends_with("stage) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13)"),
            "{one}"
        );
        let two = values_sql(2);
        assert!(two.contains("$13), ($14, $15,"), "{two}");
        assert!(two.ends_with("$26)"), "{two}");
        let batch = values_sql(25);
        assert_eq!(batch.matches('(').count(), 1 + 25);
        assert!(batch.ends_with("$325)"));
        assert!(!batch.contains("$326"));
    }

    #[test]
    fn values_is_measured_while_its_parameters_fit_in_one_statement() {
        assert_eq!(statements(25), [Statement::Unnest, Statement::Values]);
        assert_eq!(statements(5_041), [Statement::Unnest, Statement::Values]);
        assert_eq!(statements(5_042), [Statement::Unnest]);
        assert_eq!(Statement::Unnest.to_string(), "UNNEST");
        assert_eq!(serde_json::to_string(&Statement::Values).unwrap(), "\"values\"");
    }

    #[test]
    fn transactions_are_dealt_to_the_connections_in_turn() {
        // Each connection's transactions as (first row, end).
        let dealt = |rows, per, n| -> Vec<Vec<(usize, usize)>> {
            deal(rows, per, n)
                .into_iter()
                .map(|share| share.into_iter().map(|r| (r.start, r.end)).collect())
                .collect()
        };
        assert_eq!(dealt(60, 25, 1), [[(0, 25), (25, 50), (50, 60)]]);
        assert_eq!(
            dealt(110, 25, 4),
            [
                vec![(0, 25), (100, 110)],
                vec![(25, 50)],
                vec![(50, 75)],
                vec![(75, 100)]
            ]
        );
        assert_eq!(dealt(10, 25, 4), [vec![(0, 10)], vec![], vec![], vec![]]);
        assert_eq!(dealt(0, 25, 2), [Vec::<(usize, usize)>::new(), Vec::new()]);
        // Every row once, whatever the split.
        for (rows, per, n) in [(1_000, 25, 4), (999, 7, 3), (5, 1, 8)] {
            let mut all: Vec<usize> = deal(rows, per, n).into_iter().flatten().flatten().collect();
            all.sort();
            assert_eq!(all, (0..rows).collect::<Vec<_>>());
        }
    }

    #[test]
    fn the_faster_statement_is_the_ceiling_of_each_count() {
        let run = |statement, connections, rows_per_s| PgRun {
            statement,
            connections,
            seconds: 1.0,
            rows_per_s,
        };
        let runs = [
            run(Statement::Unnest, 1, 3_000.0),
            run(Statement::Values, 1, 3_500.0),
            run(Statement::Unnest, 4, 9_000.0),
            run(Statement::Values, 4, 8_000.0),
        ];
        assert_eq!(fastest(&runs, 1).unwrap().statement, Statement::Values);
        assert_eq!(fastest(&runs, 4).unwrap().statement, Statement::Unnest);
        assert!(fastest(&runs, 2).is_none());
    }
}
