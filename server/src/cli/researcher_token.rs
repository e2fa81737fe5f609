//! `sophie researcher-token --name NAME --role viewer|admin`: a new token
//! for a named researcher, and the `[[server.researchers]]` lines that hold
//! its SHA-256 (the study file never holds the token itself).

use std::io::Write;

use anyhow::bail;

use crate::config::{ResearcherEntry, Researchers, Role, token_sha256};
use crate::domain::new_admin_token;

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RoleArg {
    /// Reads everything, changes nothing.
    Viewer,
    /// Everything.
    Admin,
}

#[derive(clap::Args)]
pub struct Args {
    /// The researcher's name, as the audit log shows it (not `admin`).
    #[arg(long)]
    pub name: String,
    #[arg(long, value_enum, default_value = "viewer")]
    pub role: RoleArg,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let role = match args.role {
        RoleArg::Viewer => Role::Viewer,
        RoleArg::Admin => Role::Admin,
    };
    let token = new_admin_token();
    let entry = ResearcherEntry {
        name: args.name.trim().to_owned(),
        role,
        token_sha256: token_sha256(&token),
    };
    // The same checks as the study file's.
    if let Err(problem) = Researchers::parse(vec![entry.clone()]) {
        bail!("{problem}");
    }
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "# The token of {} (give it to them; it is shown only now):",
        entry.name
    )?;
    writeln!(out, "# {token}")?;
    writeln!(
        out,
        "# The study file's lines (the token's SHA-256, not the token):"
    )?;
    writeln!(out, "[[server.researchers]]")?;
    writeln!(out, "name = {}", toml::Value::String(entry.name.clone()))?;
    writeln!(out, "role = \"{}\"", role.name())?;
    writeln!(out, "token_sha256 = \"{}\"", entry.token_sha256)?;
    out.flush()?;
    Ok(())
}
