//! `cargo xtask fuzz [seconds]`: the cargo-fuzz targets of `fuzz/` (event-log
//! parsing and replay), each for a bounded time; `cargo xtask test` runs them
//! briefly as a smoke test. A crash fails the step and names its input.
//!
//! On stable Rust: cargo-fuzz's default AddressSanitizer needs
//! `-Zsanitizer`, i.e. nightly, but with `--sanitizer none` cargo-fuzz passes
//! no `-Z` flag at all (only `-Cpasses=sancov-module`, `-Cllvm-args=...`,
//! `--cfg fuzzing`), so the targets build on the stable toolchain without
//! `RUSTC_BOOTSTRAP`. `shared` is safe Rust: the sanitizer would add little.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};

use crate::{check, output, root, run_cmd, step};

/// The cargo-fuzz installed when there is none.
const CARGO_FUZZ: &str = "0.13.2";
/// Seconds per target of `cargo xtask fuzz` without an argument.
const DEFAULT_SECONDS: u64 = 60;

fn fuzz_dir() -> PathBuf {
    root().join("fuzz")
}

/// `cargo xtask fuzz [seconds]`.
pub fn command(seconds: Option<&str>) -> Result<()> {
    let seconds = match seconds {
        None => DEFAULT_SECONDS,
        Some(s) => s
            .parse()
            .with_context(|| format!("`cargo xtask fuzz [seconds]`: `{s}` is not a number of seconds"))?,
    };
    install()?;
    smoke(seconds)
}

/// Installs cargo-fuzz unless `cargo fuzz` already runs.
pub fn install() -> Result<()> {
    step("setup: cargo-fuzz");
    if let Some(version) = output("cargo", &["fuzz", "--version"]) {
        println!("{} is installed", version.trim());
        return Ok(());
    }
    run_cmd(
        "cargo",
        &["install", "cargo-fuzz", "--version", CARGO_FUZZ, "--locked"],
    )
}

/// `cargo fuzz <args>` in `fuzz/`, without a sanitizer (see the module doc).
fn cargo_fuzz(subcommand: &str) -> Command {
    let mut command = Command::new("cargo");
    command
        .args(["fuzz", subcommand, "--sanitizer", "none"])
        .current_dir(fuzz_dir());
    command
}

/// The targets of `fuzz/Cargo.toml`.
fn targets() -> Result<Vec<String>> {
    let out = Command::new("cargo")
        .args(["fuzz", "list"])
        .current_dir(fuzz_dir())
        .output()
        .context("running `cargo fuzz list`")?;
    if !out.status.success() {
        bail!(
            "`cargo fuzz list` failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let targets: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_owned)
        .collect();
    if targets.is_empty() {
        bail!("fuzz/ has no fuzz targets");
    }
    Ok(targets)
}

fn files_in(dir: &Path) -> BTreeSet<PathBuf> {
    fs::read_dir(dir)
        .map(|entries| entries.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default()
}

/// Runs every fuzz target for `seconds` (after one build of them all), from
/// `fuzz/corpus/<target>/`: the committed seeds and what earlier runs kept.
/// The run's new inputs go to a scratch directory under `fuzz/target/`;
/// afterwards only those that add coverage are merged into the corpus, so
/// that it grows with coverage, not with every run (git ignores all but the
/// seeds). Fails on the first crash, timeout or out-of-memory, naming the
/// input libFuzzer wrote to `fuzz/artifacts/<target>/`.
pub fn smoke(seconds: u64) -> Result<()> {
    step("fuzz: cargo fuzz build --sanitizer none (all targets)");
    check(&mut cargo_fuzz("build"))?;
    for target in targets()? {
        step(&format!("fuzz: {target} for {seconds} s"));
        let corpus = fuzz_dir().join("corpus").join(&target);
        let scratch = fuzz_dir().join("target/fuzz-run").join(&target);
        if scratch.exists() {
            fs::remove_dir_all(&scratch).with_context(|| format!("removing {}", scratch.display()))?;
        }
        fs::create_dir_all(&scratch)?;
        fs::create_dir_all(&corpus)?;
        let artifacts = fuzz_dir().join("artifacts").join(&target);
        let before = files_in(&artifacts);
        let mut command = cargo_fuzz("run");
        // libFuzzer writes new inputs to the first corpus directory only.
        command.arg(&target).arg(&scratch).arg(&corpus).args([
            "--",
            &format!("-max_total_time={seconds}"),
            // One input may take at most 10 s and 2 GB (an execution takes well under 1 ms).
            "-timeout=10",
            "-rss_limit_mb=2048",
            "-print_final_stats=1",
        ]);
        let dict = fuzz_dir().join(format!("{target}.dict"));
        if dict.exists() {
            command.arg(format!("-dict={}", dict.display()));
        }
        if let Err(error) = check(&mut command) {
            let found: Vec<String> = files_in(&artifacts)
                .difference(&before)
                .map(|p| p.display().to_string())
                .collect();
            if found.is_empty() {
                return Err(error.context(format!("fuzz target {target}")));
            }
            bail!(
                "fuzz target {target} failed on {}; reproduce in fuzz/ with `cargo fuzz run --sanitizer none {target} <input>` ({error})",
                found.join(", ")
            );
        }
        step(&format!(
            "fuzz: {target}: merge the new coverage into fuzz/corpus/{target}"
        ));
        check(cargo_fuzz("run").arg(&target).arg(&corpus).arg(&scratch).args([
            "--",
            "-merge=1",
            "-timeout=10",
            "-rss_limit_mb=2048",
        ]))?;
        fs::remove_dir_all(&scratch)?;
    }
    Ok(())
}
