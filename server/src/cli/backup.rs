//! `sophie backup --db FILE --to FILE`: a consistent copy of an SQLite
//! study, also while `sophie serve` runs on it (`store::backup`: one
//! snapshot, the server's writes go on). The copy is checked before the
//! command says it is done: it opens, `PRAGMA integrity_check` says `ok`, and
//! every session's log replays (`db::every_log_replays`, as `sophie db copy`
//! checks its copies). A PostgreSQL study is `pg_dump`'s to back up.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::config::StudyDb;
use crate::store::backup::{integrity_problems, vacuum_into};

#[derive(clap::Args)]
pub struct Args {
    /// The study's SQLite file (a server may be running on it).
    #[arg(long)]
    pub db: StudyDb,
    /// The copy to write: a new file (an existing one is refused).
    #[arg(long)]
    pub to: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let from = match &args.db {
        StudyDb::File(path) => path,
        StudyDb::Postgres(url) => bail!(
            "{url} is a PostgreSQL study: back it up with PostgreSQL's own tool, e.g. \
             `pg_dump --format=custom --file=study.dump '<the URL>'` (`sophie backup` copies SQLite studies)"
        ),
    };
    let to = &args.to;
    refuse_target(from, to)?;
    let to_text = to
        .to_str()
        .with_context(|| format!("{} is not a path SQLite can be given (not UTF-8)", to.display()))?;
    if let Err(e) = vacuum_into(from, to_text) {
        // A copy cut short is no backup: nothing is left behind.
        let _ = std::fs::remove_file(to);
        return Err(e).with_context(|| format!("copying {} to {}", from.display(), to.display()));
    }
    std::fs::File::open(to)
        .and_then(|file| file.sync_all())
        .with_context(|| format!("writing {} to disk", to.display()))?;

    let problems = integrity_problems(to).with_context(|| format!("opening the copy {}", to.display()))?;
    if !problems.is_empty() {
        bail!(
            "the copy {} fails SQLite's integrity check (left there for inspection): {}",
            to.display(),
            problems.join("; ")
        );
    }
    let (sessions, events) = super::with_study_db(&StudyDb::File(to.clone()), |copy| async move {
        let sessions = super::db::every_log_replays(&copy).await?;
        let events = copy
            .row_counts()
            .await?
            .into_iter()
            .find_map(|(table, rows)| (table == "events").then_some(rows))
            .unwrap_or_default();
        Ok((sessions, events))
    })
    .with_context(|| format!("checking the copy {} (left there for inspection)", to.display()))?;
    let bytes = std::fs::metadata(to)?.len();
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "backed up {} to {}: {sessions} sessions, {events} events, {bytes} bytes; \
         integrity ok, every log replays",
        from.display(),
        to.display()
    )?;
    out.flush()?;
    Ok(())
}

/// The copy goes into a new file: never over the study itself, nor over
/// anything else already there.
fn refuse_target(from: &Path, to: &Path) -> anyhow::Result<()> {
    if !from.is_file() {
        bail!("no study database at {}", from.display());
    }
    let same = match (from.canonicalize(), to.canonicalize()) {
        (Ok(from), Ok(to)) => from == to,
        _ => false,
    };
    if same {
        bail!(
            "--to is the study database itself ({}): name a new file",
            to.display()
        );
    }
    if to.exists() {
        bail!("{} already exists: the backup goes into a new file", to.display());
    }
    Ok(())
}
