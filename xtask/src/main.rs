//! `cargo xtask`: what cargo alone cannot do here: install the toolchain the
//! browser client needs, build the WASM client, run the study locally, and
//! run every check including the browser tests (`cargo xtask ci` is CI).
//!
//! ```text
//! cargo xtask setup       idempotent installs (wasm target, wasm-bindgen CLI, Chromium, npm packages)
//! cargo xtask build-wasm  the client into static/pkg, optimised with wasm-opt -Oz
//! cargo xtask run         setup, build-wasm, then the release server on 127.0.0.1:8080
//! cargo xtask run --postgres [URL]  the same, but two servers (8080, 8081) on one PostgreSQL
//!                         database: URL's, else `sophie` in a cluster kept in data/postgres/
//! cargo xtask test        setup, fmt, clippy, unit and API tests (also against PostgreSQL),
//!                         wasm builds, browser tests
//! cargo xtask test --quick  fmt, clippy, unit, tidy and API tests only: the inner loop
//! cargo xtask ci          the same as test
//! cargo xtask browser-tests [FILE...]  setup, build-wasm and only the browser
//!                         tests (those FILEs of tests/browser/ alone if named)
//! cargo xtask measure     the client's size and speed figures (BENCHMARKS.md)
//! cargo xtask schemathesis  property-based API tests against /api/openapi.json
//! cargo xtask fuzz [seconds]  the fuzz targets of fuzz/, each for [seconds] (60)
//! cargo xtask postgres    a throwaway PostgreSQL cluster until Ctrl-C; prints its URL
//! ```

use std::ffi::OsStr;
use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use api_client::served::{self, Output, Served, ServedError};

mod fuzz;
mod postgres;
mod schemathesis;
#[cfg(test)]
mod tidy;

const WASM_TARGET: &str = "wasm32-unknown-unknown";
const BROWSER_TESTS: &str = "tests/browser";
const CHROMIUM: &str = "/usr/bin/chromium";
/// The API tests left out against PostgreSQL: they read SQLite's own files
/// (the database file as a copy of it gives it away, a full or read-only file).
const SQLITE_ONLY: &[&str] = &["forensics::", "faults::"];
/// Where `cargo xtask run --postgres` starts its two servers.
const POSTGRES_RUN_ADDRS: [&str; 2] = ["127.0.0.1:8080", "127.0.0.1:8081"];
/// The database of `cargo xtask run --postgres` in its own cluster, or when
/// the URL names none.
const POSTGRES_RUN_DATABASE: &str = "sophie";

const TEST_USAGE: &str = "\
usage: cargo xtask test [--quick]

  (no option)  every check, as CI runs it (.ci/run): setup (installs), fmt,
               clippy (workspace, and the client for wasm32), the workspace's
               unit, tidy and API tests, the API and multi-process tests
               against a throwaway PostgreSQL, fuzz smoke, Schemathesis,
               shared's wasm32 test under Node, the WASM build and the
               browser tests
  --quick      the developers' inner loop: fmt --check, clippy (workspace,
               all targets, -D warnings) and cargo test --workspace only;
               installs nothing";

/// What `cargo xtask test --quick` leaves out of the full run.
const QUICK_SKIPS: &[&str] = &[
    "setup (wasm32 target, wasm-bindgen CLI, Chromium, npm, Schemathesis and cargo-fuzz installs)",
    "clippy of the client for wasm32",
    "the API and multi-process tests against PostgreSQL",
    "fuzz smoke",
    "Schemathesis",
    "shared's wasm32 test under Node",
    "the WASM build",
    "the browser tests",
];

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("setup") => setup(),
        Some("build-wasm") => build_wasm(),
        Some("run") => match (args.get(1).map(String::as_str), args.len()) {
            (None, _) => run(),
            (Some("--postgres"), 2 | 3) => run_postgres(args.get(2).map(String::as_str)),
            _ => {
                eprintln!("usage: cargo xtask run [--postgres [postgres://URL]]");
                return ExitCode::from(2);
            }
        },
        Some("test") => match args.get(1).map(String::as_str) {
            None => test(),
            Some("--quick") if args.len() == 2 => test_quick(),
            Some("--help" | "-h") => {
                println!("{TEST_USAGE}");
                Ok(())
            }
            _ => {
                eprintln!("{TEST_USAGE}");
                return ExitCode::from(2);
            }
        },
        Some("ci") => test(),
        Some("browser-tests") => setup()
            .and_then(|()| build_wasm())
            .and_then(|()| browser_tests(&args[1..])),
        Some("measure") => measure(),
        Some("schemathesis") => schemathesis::install().and_then(|()| schemathesis::run()),
        Some("fuzz") => fuzz::command(args.get(1).map(String::as_str)),
        Some("postgres") => postgres::command(),
        _ => {
            eprintln!(
                "usage: cargo xtask <setup | build-wasm | run [--postgres [URL]] | test [--quick] | ci | browser-tests | measure | schemathesis | fuzz [seconds] | postgres>"
            );
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("xtask: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// The workspace root (the parent of this crate).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask sits in the workspace")
        .to_path_buf()
}

fn step(name: &str) {
    println!("\n==> {name}");
    let _ = std::io::stdout().flush();
}

/// Runs a command in the workspace root and fails unless it succeeds.
fn run_cmd(program: &str, args: &[&str]) -> Result<()> {
    run_in(&root(), program, args)
}

fn run_in(dir: &Path, program: &str, args: &[&str]) -> Result<()> {
    check(Command::new(program).args(args).current_dir(dir))
}

/// Runs a command and fails unless it succeeds.
fn check(command: &mut Command) -> Result<()> {
    let program = command.get_program().to_string_lossy().into_owned();
    let status = command
        .status()
        .with_context(|| format!("could not start `{program}`"))?;
    if !status.success() {
        let args: Vec<_> = command.get_args().map(OsStr::to_string_lossy).collect();
        bail!("`{program} {}` failed ({status})", args.join(" "));
    }
    Ok(())
}

/// The output of a command, or `None` when it cannot run.
fn output(program: &str, args: &[&str]) -> Option<String> {
    let out = Command::new(program)
        .args(args)
        .current_dir(root())
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The `wasm-bindgen` version the lockfile pins: the CLI must be the same.
fn locked_wasm_bindgen() -> Result<String> {
    let lock = fs::read_to_string(root().join("Cargo.lock")).context("reading Cargo.lock")?;
    let mut lines = lock.lines();
    while let Some(line) = lines.next() {
        if line.trim() == r#"name = "wasm-bindgen""# {
            let version = lines.next().unwrap_or_default().trim();
            if let Some(v) = version
                .strip_prefix("version = \"")
                .and_then(|v| v.strip_suffix('"'))
            {
                return Ok(v.to_owned());
            }
        }
    }
    bail!("Cargo.lock has no wasm-bindgen package")
}

fn setup() -> Result<()> {
    step("setup: wasm32 target");
    let installed = output("rustup", &["target", "list", "--installed"]).unwrap_or_default();
    if installed.lines().any(|l| l.trim() == WASM_TARGET) {
        println!("{WASM_TARGET} is installed");
    } else {
        run_cmd("rustup", &["target", "add", WASM_TARGET])?;
    }

    step("setup: wasm-bindgen CLI");
    let wanted = locked_wasm_bindgen()?;
    let have = output("wasm-bindgen", &["--version"]).unwrap_or_default();
    if have.split_whitespace().nth(1) == Some(wanted.as_str()) {
        println!("wasm-bindgen {wanted} is installed");
    } else {
        // Without --locked: the registry may lack one of the CLI's locked dependencies.
        run_cmd("cargo", &["install", "wasm-bindgen-cli", "--version", &wanted])?;
    }

    step("setup: Chromium");
    if Path::new(CHROMIUM).exists() {
        println!("{CHROMIUM} is installed");
    } else {
        run_cmd("apt-get", &["update"])?;
        run_cmd("apt-get", &["install", "-y", "chromium", "chromium-driver"])?;
    }

    // The reverse proxy of `tests/browser/proxy.test.mjs`, which runs `deploy/Caddyfile`.
    step("setup: Caddy");
    if output("caddy", &["version"]).is_some() {
        println!("caddy is installed");
    } else {
        run_cmd("apt-get", &["update"])?;
        run_cmd("apt-get", &["install", "-y", "caddy"])?;
    }

    step("setup: npm packages of the browser tests");
    let dir = root().join(BROWSER_TESTS);
    let lock = fs::read(dir.join("package-lock.json")).context("reading tests/browser/package-lock.json")?;
    let stamp = dir.join("node_modules/.xtask-lock-stamp");
    let fingerprint = format!("{:016x}", fnv1a(&lock));
    if fs::read_to_string(&stamp).ok().as_deref() == Some(fingerprint.as_str()) {
        println!("node_modules matches package-lock.json");
    } else {
        run_in(&dir, "npm", &["ci", "--no-audit", "--no-fund"])?;
        fs::write(&stamp, &fingerprint)?;
    }
    schemathesis::install()?;
    fuzz::install()?;
    Ok(())
}

/// A stable fingerprint of the lockfile (no need for a cryptographic hash).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The two builds of the client: the participant's game, and the
/// researcher's viewer (the same crate with `--features viewer`), each
/// optimised for size into its own folder of `static/`.
const WASM_BUNDLES: [(&str, &str, &str); 2] = [
    ("", "static/pkg", "sophie_client"),
    ("viewer", "static/pkg-viewer", "sophie_viewer"),
];

fn build_wasm() -> Result<()> {
    for (features, folder, name) in WASM_BUNDLES {
        build_wasm_bundle(features, folder, name)?;
    }
    Ok(())
}

fn build_wasm_bundle(features: &str, folder: &str, name: &str) -> Result<()> {
    step(&format!(
        "build-wasm: cargo build (release, wasm32, optimised for size) -> {folder}"
    ));
    // The client's size profile is set here rather than in the workspace,
    // so that the server's release build keeps the defaults.
    let mut args = vec![
        "build",
        "--release",
        "--target",
        WASM_TARGET,
        "-p",
        "sophie-client",
    ];
    if !features.is_empty() {
        args.extend(["--features", features]);
    }
    check(
        Command::new("cargo")
            .args(&args)
            .env("CARGO_PROFILE_RELEASE_OPT_LEVEL", "z")
            .env("CARGO_PROFILE_RELEASE_LTO", "true")
            .env("CARGO_PROFILE_RELEASE_CODEGEN_UNITS", "1")
            .env("CARGO_PROFILE_RELEASE_PANIC", "abort")
            .current_dir(root()),
    )?;
    step("build-wasm: wasm-bindgen --target web");
    let root = root();
    let input = root.join("target/wasm32-unknown-unknown/release/sophie_client.wasm");
    let pkg = root.join(folder);
    fs::create_dir_all(&pkg)?;
    run_cmd(
        "wasm-bindgen",
        &[
            "--target",
            "web",
            "--no-typescript",
            "--out-name",
            name,
            "--out-dir",
            path_str(&pkg)?,
            path_str(&input)?,
        ],
    )?;
    step("build-wasm: wasm-opt -Oz");
    let wasm = pkg.join(format!("{name}_bg.wasm"));
    let before = fs::metadata(&wasm)?.len();
    let wasm_opt = root.join(BROWSER_TESTS).join("node_modules/.bin/wasm-opt");
    if !wasm_opt.exists() {
        bail!("{} is missing: run `cargo xtask setup`", wasm_opt.display());
    }
    let wasm_s = path_str(&wasm)?;
    run_cmd(
        path_str(&wasm_opt)?,
        &[
            "-Oz",
            "--enable-bulk-memory",
            "--enable-nontrapping-float-to-int",
            "--enable-sign-ext",
            "--enable-mutable-globals",
            "--enable-reference-types",
            "--enable-multivalue",
            wasm_s,
            "-o",
            wasm_s,
        ],
    )?;
    let after = fs::metadata(&wasm)?.len();
    let gzipped = gzip_size(&wasm)?;
    let kb = |bytes: u64| bytes as f64 / 1024.0;
    println!(
        "{folder}/{name}_bg.wasm: {:.1} KB before wasm-opt, {:.1} KB after, {:.1} KB ({gzipped} bytes) gzipped -9",
        kb(before),
        kb(after),
        kb(gzipped)
    );
    Ok(())
}

fn path_str(path: &Path) -> Result<&str> {
    path.to_str()
        .with_context(|| format!("{} is not UTF-8", path.display()))
}

/// The size of the file after `gzip -9`, as a web server would send it.
fn gzip_size(path: &Path) -> Result<u64> {
    let out = Command::new("gzip")
        .args([OsStr::new("-9"), OsStr::new("-c"), path.as_os_str()])
        .output()
        .context("running gzip")?;
    if !out.status.success() {
        bail!("gzip failed");
    }
    Ok(out.stdout.len() as u64)
}

/// What `cargo xtask run` builds: the installs, the client, the release server.
fn build_for_run(task: &str) -> Result<()> {
    setup()?;
    build_wasm()?;
    step(&format!("{task}: cargo build --release -p sophie-server"));
    run_cmd("cargo", &["build", "--release", "-p", "sophie-server"])
}

fn run() -> Result<()> {
    build_for_run("run")?;
    step("run: sophie serve on http://127.0.0.1:8080");
    let root = root();
    fs::create_dir_all(root.join("data"))?;
    let mut command = Command::new(root.join("target/release/sophie"));
    command
        .args(["serve", "--addr", "127.0.0.1:8080", "--db", "data/study.db"])
        .current_dir(&root);
    exec(command)
}

/// `cargo xtask run --postgres [URL]`: two servers on one PostgreSQL
/// database, as a study behind a load balancer runs. Without a URL, the
/// database `sophie` of a cluster kept in `data/postgres/`, so that the study
/// survives restarts. Ctrl-C stops both servers (SIGTERM), then the cluster.
fn run_postgres(url: Option<&str>) -> Result<()> {
    let task = "run --postgres";
    // Before the cluster: Ctrl-C during the build must still stop it.
    let interrupts = postgres::Interrupts::catch();
    let root = root();
    let (cluster, db_url) = match url {
        Some(url) => {
            let db_url = match postgres::database_of(url) {
                Some(_) => url.to_owned(),
                None => postgres::with_database(url, POSTGRES_RUN_DATABASE)?,
            };
            (None, db_url)
        }
        None => {
            step(&format!("{task}: PostgreSQL in data/postgres (kept across runs)"));
            let started = Instant::now();
            let cluster = postgres::Cluster::persistent(&root.join("data/postgres"))?;
            println!("{} in {:.1?}", cluster.url(), started.elapsed());
            let db_url = postgres::with_database(&cluster.url(), POSTGRES_RUN_DATABASE)?;
            (Some(cluster), db_url)
        }
    };
    let tools = cluster
        .as_ref()
        .map(|c| c.tools().clone())
        .or_else(postgres::find_tools);
    postgres::create_database(&db_url, tools.as_ref())?;
    build_for_run(task)?;
    let shown = postgres::redacted(&db_url);
    let exe = root.join("target/release/sophie");
    let mut servers = Vec::new();
    for addr in POSTGRES_RUN_ADDRS {
        step(&format!("{task}: sophie serve --addr {addr} --db {shown}"));
        // One after the other: the first start settles the admin token in the database.
        let served = Served::command(&exe, &db_url)
            .addr(addr)
            .current_dir(&root)
            .stderr(Output::Inherit)
            .start()
            .with_context(|| format!("starting sophie serve on {addr}"))?;
        println!("{}", served.url());
        if let Some(admin) = served.admin_line() {
            println!("{admin}");
        }
        servers.push(served);
    }
    let urls: Vec<&str> = servers.iter().map(Served::url).collect();
    step(&format!(
        "{task}: {} on {shown}; Ctrl-C stops them{}",
        urls.join(" and "),
        if cluster.is_some() { " and PostgreSQL" } else { "" }
    ));
    let exited = 'watch: loop {
        if interrupts.interrupted() {
            break None;
        }
        for served in &mut servers {
            if let Some(status) = served.try_exited()? {
                break 'watch Some((served.url().to_owned(), status));
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    for served in servers {
        let url = served.url().to_owned();
        let stopped = served
            .stop()
            .with_context(|| format!("stopping the server on {url}"))?;
        println!("{url} stopped ({})", stopped.status);
    }
    if let Some(cluster) = cluster {
        let stopping = Instant::now();
        cluster.stop()?;
        println!(
            "PostgreSQL stopped in {:.1?} (its data stays in data/postgres)",
            stopping.elapsed()
        );
    }
    match exited {
        Some((url, status)) => bail!("the server on {url} exited by itself ({status})"),
        None => Ok(()),
    }
}

#[cfg(unix)]
fn exec(mut command: Command) -> Result<()> {
    use std::os::unix::process::CommandExt;
    Err(command.exec()).context("could not start the server")
}

#[cfg(not(unix))]
fn exec(mut command: Command) -> Result<()> {
    let status = command.status()?;
    if !status.success() {
        bail!("the server exited with {status}");
    }
    Ok(())
}

/// The full run. The WASM client is built before anything that compiles
/// the server, which embeds it: the server and every test binary that
/// links it are then compiled once, not again for the browser tests.
/// Incremental compilation is off (`CARGO_INCREMENTAL=0`): from a fresh
/// clone its caches only cost time and disk. Each part's time is printed at
/// the end, the installs apart.
fn test() -> Result<()> {
    // SAFETY: set before any thread is started; every cargo below inherits it.
    unsafe { std::env::set_var("CARGO_INCREMENTAL", "0") };
    prune_incremental()?;
    let mut timer = Timer::start();
    timer.part("setup (installs)", setup)?;
    timer.part("fmt", || fmt_check("test"))?;
    timer.part("WASM build (game and viewer)", build_wasm)?;
    timer.part("clippy (workspace)", || clippy_workspace("test"))?;
    timer.part("clippy (client, wasm32)", || {
        step("test: cargo clippy (client, wasm32, with the viewer)");
        run_cmd(
            "cargo",
            &[
                "clippy",
                "-p",
                "sophie-client",
                "--target",
                WASM_TARGET,
                "--features",
                "viewer",
                "--",
                "-D",
                "warnings",
            ],
        )
    })?;
    timer.part("cargo test --workspace (build and run)", || {
        workspace_tests("test")
    })?;
    timer.part("API and process tests on PostgreSQL", || postgres_tests("test"))?;
    // Event-log parsing and replay under libFuzzer, 20 s per target.
    timer.part("fuzz smoke (build and run)", || fuzz::smoke(20))?;
    timer.part("Schemathesis", schemathesis::run)?;
    // Builds `shared` for wasm32 and runs its cross-target determinism test
    // under Node (wasm-bindgen-test-runner, set in .cargo/config.toml).
    timer.part("shared on wasm32 under Node", || {
        step("test: cargo test -p sophie-shared (wasm32, under Node)");
        run_cmd("cargo", &["test", "-p", "sophie-shared", "--target", WASM_TARGET])
    })?;
    timer.part("browser tests", || browser_tests(&[]))?;
    timer.finish();
    Ok(())
}

/// Deletes the incremental caches of earlier builds (the quick loop's):
/// the full run does not read them, and they grow without bound.
fn prune_incremental() -> Result<()> {
    let target = root().join("target");
    let Ok(entries) = fs::read_dir(&target) else {
        return Ok(());
    };
    let mut freed = 0;
    for entry in entries.flatten() {
        let profiles = [entry.path().join("incremental")].into_iter().chain(
            fs::read_dir(entry.path())
                .into_iter()
                .flatten()
                .flatten()
                .map(|e| e.path().join("incremental")),
        );
        for cache in profiles.filter(|p| p.is_dir()) {
            freed += du(&cache).unwrap_or(0);
            fs::remove_dir_all(&cache).with_context(|| format!("removing {}", cache.display()))?;
        }
    }
    if freed > 0 {
        println!("removed incremental caches: {:.1} GB", freed as f64 / 1e9);
    }
    Ok(())
}

/// The time of each part of a run, printed at its end with `target/`'s size.
struct Timer {
    started: Instant,
    parts: Vec<(&'static str, std::time::Duration)>,
}

impl Timer {
    fn start() -> Timer {
        Timer {
            started: Instant::now(),
            parts: Vec::new(),
        }
    }

    fn part(&mut self, name: &'static str, run: impl FnOnce() -> Result<()>) -> Result<()> {
        let started = Instant::now();
        let result = run();
        self.parts.push((name, started.elapsed()));
        if result.is_err() {
            self.print();
        }
        result
    }

    fn print(&self) {
        step("test: where the time went");
        let installs = self.parts.first().map_or(0.0, |(_, d)| d.as_secs_f64());
        for (name, took) in &self.parts {
            println!("{:>8.1} s  {name}", took.as_secs_f64());
        }
        let all = self.started.elapsed().as_secs_f64();
        println!(
            "{all:>8.1} s  in all ({:.1} min; {:.1} min without the installs)",
            all / 60.0,
            (all - installs) / 60.0
        );
        match du(&root().join("target")) {
            Some(bytes) => println!("target/ holds {:.1} GB", bytes as f64 / 1e9),
            None => println!("target/: size unknown"),
        }
    }

    fn finish(self) {
        self.print();
    }
}

/// The bytes of the files under `dir`, as `du` counts them.
fn du(dir: &Path) -> Option<u64> {
    let out = Command::new("du").args(["-sb"]).arg(dir).output().ok()?;
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// `cargo xtask test --quick`: the developers' inner loop, the steps of the
/// full run that need nothing installed (the same fmt, clippy and workspace
/// tests, so that a quick pass is not a weaker pass of those).
fn test_quick() -> Result<()> {
    let task = "test --quick";
    let started = Instant::now();
    let result = fmt_check(task)
        .and_then(|()| clippy_workspace(task))
        .and_then(|()| workspace_tests(task));
    let outcome = if result.is_ok() { "passed" } else { "failed" };
    step(&format!("{task}: {outcome} in {:.0?}", started.elapsed()));
    println!("skipped:");
    for skip in QUICK_SKIPS {
        println!("  - {skip}");
    }
    println!("the full `cargo xtask test` runs them all, and is the one CI runs (.ci/run)");
    result
}

fn fmt_check(task: &str) -> Result<()> {
    step(&format!("{task}: cargo fmt --check"));
    run_cmd("cargo", &["fmt", "--all", "--", "--check"])
}

fn clippy_workspace(task: &str) -> Result<()> {
    step(&format!("{task}: cargo clippy (workspace)"));
    run_cmd(
        "cargo",
        &["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"],
    )
}

/// Unit, property, tidy (xtask) and API tests. The load tool's tests run
/// the `sophie` that this very build makes for the API tests
/// (`SOPHIE_SERVER_BIN`), instead of building one of their own.
fn workspace_tests(task: &str) -> Result<()> {
    step(&format!("{task}: cargo test --workspace"));
    let sophie = api_client::served::target_binary(&root(), "debug");
    check(
        Command::new("cargo")
            .args(["test", "--workspace"])
            .env("SOPHIE_SERVER_BIN", sophie)
            .current_dir(root()),
    )
}

/// The API tests with each test's study in a fresh database of a throwaway
/// PostgreSQL cluster (`SOPHIE_TEST_POSTGRES`; the tests of [`SQLITE_ONLY`]
/// left out), then the tests of several `sophie serve` on one database. The
/// cluster is stopped and removed however they end, Ctrl-C included.
fn postgres_tests(task: &str) -> Result<()> {
    let interrupts = postgres::Interrupts::catch();
    step(&format!("{task}: a throwaway PostgreSQL cluster"));
    let started = Instant::now();
    let cluster = postgres::Cluster::throwaway()?;
    println!("{} in {:.1?}", cluster.url(), started.elapsed());
    // `--workspace`, as the workspace's tests just ran: the same features,
    // so nothing is compiled again (with `-p sophie-server` cargo resolves
    // the features anew and rebuilds the server and its dependents).
    let mut api: Vec<&str> = vec!["test", "--workspace", "--test", "api", "--"];
    for skip in SQLITE_ONLY {
        api.extend(["--skip", skip]);
    }
    let processes = [
        "test",
        "--workspace",
        "--test",
        "processes",
        "--",
        "--include-ignored",
    ];
    let result = [api.as_slice(), processes.as_slice()]
        .iter()
        .try_for_each(|args| {
            let shown = format!("cargo {}", args.join(" "));
            step(&format!(
                "{task}: {shown} (SOPHIE_TEST_POSTGRES={})",
                cluster.url()
            ));
            let started = Instant::now();
            check(
                Command::new("cargo")
                    .args(*args)
                    .env("SOPHIE_TEST_POSTGRES", cluster.url())
                    .current_dir(root()),
            )?;
            println!("{shown}: passed in {:.0?}", started.elapsed());
            Ok(())
        });
    let stopping = Instant::now();
    let stopped = cluster.stop();
    println!("PostgreSQL stopped and removed in {:.1?}", stopping.elapsed());
    result.and(stopped)?;
    if interrupts.interrupted() {
        bail!("interrupted");
    }
    Ok(())
}

/// Kills the server when the browser tests end, however they end, and
/// deletes its database.
struct Server {
    served: Served,
    db: PathBuf,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.served.kill();
        for suffix in ["", "-wal", "-shm"] {
            let _ = fs::remove_file(format!("{}{suffix}", self.db.display()));
        }
    }
}

fn random_hex(bytes: usize) -> Result<String> {
    let mut buf = vec![0u8; bytes];
    fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut buf))
        .context("reading /dev/urandom")?;
    Ok(buf.iter().map(|b| format!("{b:02x}")).collect())
}

/// Starts `target/debug/sophie serve` on a free port with a fresh database
/// and returns it with its base URL. A real study (the browser tests play in
/// real time); see [`start_rehearsal`].
fn start_server(admin_token: &str) -> Result<(Server, String)> {
    start_server_with(admin_token, &[])
}

/// As [`start_server`], for Schemathesis: a rehearsal, since simulated
/// participants play into it faster than real time, and without the rate
/// limits, since its probes with wrong credentials would otherwise spend the
/// admin sign-in allowance and meet a (documented) 429 where they test the
/// 401 (the API tests cover the limits).
fn start_rehearsal(admin_token: &str) -> Result<(Server, String)> {
    start_server_with(admin_token, &["--rehearsal", "--no-rate-limits"])
}

/// `target/debug/sophie serve` (`api_client::served`, as the tests and the
/// load tool start it), its log in `tests/browser/artifacts/server.log`.
/// Without `--static-dir`: the browser tests play the files built into the
/// binary, as a copied binary serves them.
fn start_server_with(admin_token: &str, flags: &[&str]) -> Result<(Server, String)> {
    let root = root();
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH)?.as_nanos();
    let db = std::env::temp_dir().join(format!("sophie-browser-{}-{nanos}.db", std::process::id()));
    let artifacts = root.join(BROWSER_TESTS).join("artifacts");
    fs::create_dir_all(&artifacts)?;
    let log = fs::File::create(artifacts.join("server.log"))?;
    let served = Served::command(served::target_binary(&root, "debug"), &db)
        .args(["--admin-token", admin_token])
        .args(flags)
        .current_dir(&root)
        .stderr(Output::File(log))
        .start();
    let served = match served {
        Ok(served) => served,
        Err(ServedError::Exited { status, .. }) => {
            bail!("the server exited before listening ({status}); see tests/browser/artifacts/server.log")
        }
        Err(e) => return Err(e).context("starting target/debug/sophie"),
    };
    let url = served.url().to_owned();
    Ok((Server { served, db }, url))
}

/// Builds `target/debug/sophie` as `cargo test --workspace` builds it (the
/// same features, so after the workspace's tests nothing but what changed
/// is compiled again; `cargo build -p sophie-server` resolves the features
/// anew and rebuilds the server and its dependencies, about five minutes
/// here). After the WASM build only the server, which embeds it, and what
/// links it are rebuilt.
pub(crate) fn build_debug_server(task: &str) -> Result<()> {
    step(&format!(
        "{task}: cargo test --workspace --no-run (target/debug/sophie)"
    ));
    run_cmd("cargo", &["test", "--workspace", "--no-run"])
}

/// Builds the server, starts it on a free port with a fresh database and
/// runs Node in tests/browser against it (`what` names the run in the
/// step line of `task` and in the error).
fn node_against_server(task: &str, what: &str, args: &[String]) -> Result<()> {
    build_debug_server(task)?;
    step(&format!("{task}: {what}"));
    let token = random_hex(24)?;
    let (server, base_url) = start_server(&token)?;
    println!("server at {base_url}");
    let result = check(
        Command::new("node")
            .args(args)
            .current_dir(root().join(BROWSER_TESTS))
            .env("SOPHIE_BASE_URL", &base_url)
            .env("SOPHIE_ADMIN_TOKEN", &token)
            .env("SOPHIE_SERVER_BIN", served::target_binary(&root(), "debug"))
            .env("CHROMIUM", CHROMIUM),
    );
    drop(server);
    result.with_context(|| format!("{what} failed"))
}

fn measure() -> Result<()> {
    setup()?;
    build_wasm()?;
    node_against_server(
        "measure",
        "first frame and frame time in headless Chromium",
        &["measure.mjs".to_owned()],
    )
}

/// The browser tests: every `*.test.mjs` of tests/browser/, or only the
/// `named` ones (the inner loop's way to run one file).
fn browser_tests(named: &[String]) -> Result<()> {
    let mut files: Vec<String> = fs::read_dir(root().join(BROWSER_TESTS))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".test.mjs"))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("no browser tests in {BROWSER_TESTS}");
    }
    if !named.is_empty() {
        let unknown: Vec<&String> = named.iter().filter(|n| !files.contains(n)).collect();
        if !unknown.is_empty() {
            bail!("no such browser test file in {BROWSER_TESTS}: {unknown:?} (there are {files:?})");
        }
        files = named.to_vec();
    }
    let mut args = vec!["--test".to_owned(), "--test-concurrency=1".to_owned()];
    args.extend(files);
    node_against_server("test", "browser tests (node --test, headless Chromium)", &args)
}
