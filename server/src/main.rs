//! `sophie`: the study server and its command-line tools.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use sophie_server::cli;

// Requests parse and serialise many small JSON values on a few threads;
// mimalloc's thread-local free lists suit that better than glibc's arenas.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "sophie",
    version,
    about = "Sophie's Kitchen: an online study of how people teach a learning agent"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the study server: participant pages, JSON API, admin and exports.
    Serve(cli::serve::ServeArgs),
    /// Facts about a variant's world: states, shortest solution, Good states.
    WorldStats(cli::world_stats::Args),
    /// Simulated sessions with a scripted teacher, and the comparison tables.
    Simulate(cli::simulate::Args),
    /// Participants per condition a study needs: simulated and analytic power.
    Power(cli::power::Args),
    /// The researcher's analysis of a study database: tables, findings, survey.
    Analyze(cli::analyze::Args),
    /// Print the admin token that `serve` generated and stored in a study database.
    AdminToken(cli::admin_token::Args),
    /// A new token for a named researcher, and the study file's lines holding its hash.
    ResearcherToken(cli::researcher_token::Args),
    /// The study's database: `copy` moves a whole study between SQLite and PostgreSQL.
    Db(cli::db::Args),
    /// A consistent copy of a running SQLite study into a new file, checked (PostgreSQL: use pg_dump).
    Backup(cli::backup::Args),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Serve(args) => cli::serve::run(args),
        Command::WorldStats(args) => cli::world_stats::run(&args),
        Command::Simulate(args) => cli::simulate::run(&args),
        Command::Power(args) => cli::power::run(&args),
        Command::Analyze(args) => cli::analyze::run(&args),
        Command::AdminToken(args) => cli::admin_token::run(&args),
        Command::ResearcherToken(args) => cli::researcher_token::run(&args),
        Command::Db(args) => cli::db::run(&args),
        Command::Backup(args) => cli::backup::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
