//! `sophie admin-token --db FILE`: prints the admin token that `sophie serve`
//! generated and stored in the study database (the server shows it only at
//! the start that generated it, and never logs it).

use crate::config::StudyDb;
use std::io::Write;

use anyhow::bail;

#[derive(clap::Args)]
pub struct Args {
    /// The study's database: its SQLite file, or a postgres:// URL.
    #[arg(long)]
    pub db: StudyDb,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let token = super::with_study_db(&args.db, |store| async move {
        Ok(store.setting("admin_token").await?)
    })?;
    match token {
        Some(token) => {
            let mut out = std::io::stdout().lock();
            writeln!(out, "{token}")?;
            out.flush()?;
            Ok(())
        }
        None => bail!(
            "{} holds no admin token: a server started with --admin-token or SOPHIE_ADMIN_TOKEN uses that one",
            args.db
        ),
    }
}
