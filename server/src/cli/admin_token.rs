//! `sophie admin-token --db FILE`: prints the admin token that `sophie serve`
//! generated and stored in the study database (the server shows it only at
//! the start that generated it, and never logs it).

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};

#[derive(clap::Args)]
pub struct Args {
    /// The study's SQLite file.
    #[arg(long)]
    pub db: PathBuf,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    if !args.db.is_file() {
        bail!("no study database at {}", args.db.display());
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let token = runtime.block_on(async {
        let store = crate::store::Store::open(&args.db)
            .await
            .with_context(|| format!("opening {}", args.db.display()))?;
        let token = store.setting("admin_token").await;
        store.close().await;
        anyhow::Ok(token?)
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
            args.db.display()
        ),
    }
}
