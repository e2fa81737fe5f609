//! `sophie-loadtest`: the load test of the study server (see the library's
//! documentation): `cargo run --release -p sophie-loadtest -- --participants 2000 --raw`,
//! or against several processes of one study: `... -- --processes 3 --db
//! postgres://... --kill-after 5 --retry-elsewhere`.

use std::process::ExitCode;

use clap::Parser;

// The bots serialise and parse many small JSON bodies, as the server does:
// the same allocator as the server's binary.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Many bot participants at once against a server on loopback: latency, throughput, no data lost.
///
/// Without --url it starts its own `sophie serve` (--processes of them, on one
/// --db), and checks the database against every batch answered 200. With
/// several targets, participant i plays at target i mod N, and the report
/// gives each target's part beside the totals.
#[derive(Parser)]
#[command(name = "sophie-loadtest", version)]
struct Cli {
    #[command(flatten)]
    args: sophie_loadtest::Args,
}

fn main() -> ExitCode {
    match sophie_loadtest::run(&Cli::parse().args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
