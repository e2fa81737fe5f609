//! `sophie db copy --from DB --to DB`: moves a whole study between
//! databases (an SQLite file and a PostgreSQL server, either way, or two of
//! a kind). The target must hold no study. The copy is checked before the
//! command says it is done: every table has as many rows on the target as
//! on the source, and every session's log replays on the target through
//! `shared`, as the server would replay it.

use std::io::Write;

use anyhow::{Context, bail};
use futures_util::TryStreamExt;
use shared::World;

use crate::config::StudyDb;
use crate::ingest::batch::replay_stored;
use crate::store::Store;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: DbCommand,
}

#[derive(clap::Subcommand)]
pub enum DbCommand {
    /// Copy a whole study into an empty database, then check the copy.
    Copy {
        /// The study to copy: its SQLite file or a postgres:// URL.
        #[arg(long)]
        from: StudyDb,
        /// Where to: an SQLite file (created) or a postgres:// URL (its
        /// database must exist; the tables are created).
        #[arg(long)]
        to: StudyDb,
    },
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    match &args.command {
        DbCommand::Copy { from, to } => copy(from, to),
    }
}

fn copy(from: &StudyDb, to: &StudyDb) -> anyhow::Result<()> {
    if from == to {
        bail!("--from and --to are the same database ({from})");
    }
    let report = super::with_study_db(from, |source| async move {
        let target = Store::open(to).await.with_context(|| format!("opening {to}"))?;
        let result = copy_and_check(&source, &target).await;
        target.close().await;
        result
    })?;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "copied {from} ({}) to {to} ({}):",
        report.from_kind, report.to_kind
    )?;
    for (table, rows) in &report.counts {
        writeln!(out, "  {table:<15} {rows:>10} rows")?;
    }
    writeln!(
        out,
        "  every log replays on the target ({} sessions)",
        report.replayed
    )?;
    out.flush()?;
    Ok(())
}

struct Report {
    from_kind: &'static str,
    to_kind: &'static str,
    counts: Vec<(&'static str, i64)>,
    replayed: usize,
}

async fn copy_and_check(source: &Store, target: &Store) -> anyhow::Result<Report> {
    source.copy_into(target).await?;
    let counts = source.row_counts().await?;
    let copied = target.row_counts().await?;
    for ((table, n), (_, m)) in counts.iter().zip(&copied) {
        // The settings of the file itself are each database's own.
        if *table != "settings" && n != m {
            bail!("the copy of `{table}` has {m} rows where the source has {n}");
        }
    }
    let replayed = every_log_replays(target).await?;
    Ok(Report {
        from_kind: source.kind(),
        to_kind: target.kind(),
        counts,
        replayed,
    })
}

/// Checks that every session of `store` holds as many events as its row
/// says and that its log replays through `shared`, as the server would
/// replay it (also `sophie backup`'s check of its copy); returns how many
/// sessions it replayed.
pub(crate) async fn every_log_replays(store: &Store) -> anyhow::Result<usize> {
    let sessions: Vec<_> = store.stream_session_rows().try_collect().await?;
    for session in &sessions {
        let bodies = store.event_bodies(&session.id).await?;
        if bodies.len() as i64 != session.event_count {
            bail!(
                "session {} has {} events on the copy where its row says {}",
                session.id,
                bodies.len(),
                session.event_count
            );
        }
        replay_stored(World::get(session.variant), session.condition, None, &bodies)
            .with_context(|| format!("session {}'s log on the copy", session.id))?;
    }
    Ok(sessions.len())
}
