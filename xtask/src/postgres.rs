//! A PostgreSQL cluster of xtask's own: a throwaway one for the API tests
//! against PostgreSQL (`cargo xtask test`, `cargo xtask postgres`), and a
//! persistent one in `data/postgres/` for `cargo xtask run --postgres`.
//!
//! The binaries come from PATH, else from the newest
//! `/usr/lib/postgresql/<version>/bin/` (Debian's layout, where PATH only has
//! the client wrappers); without them xtask installs Debian's `postgresql`
//! package, as it installs Chromium. PostgreSQL refuses to run as root: as
//! root, `initdb` and `pg_ctl` run as the `postgres` system user
//! (`runuser`), which owns the cluster's folder. The cluster listens on
//! 127.0.0.1 (a free port, new at every start) and on a Unix socket in its
//! folder, logs to `postgres.log` there, and keeps fsync on: benchmarks are
//! measured against it. Dropping a [`Cluster`] stops it; a throwaway one's
//! folder is removed too, whether the run it served passed or not.
//!
//! `pg_ctl` starts the server in a session of its own, so Ctrl-C does not
//! reach it: the commands that keep a cluster while they wait hold an
//! [`Interrupts`], which turns Ctrl-C and SIGTERM into a flag, so that they
//! return and the cluster's `Drop` runs.

use std::ffi::{OsStr, OsString};
use std::fs;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};

use crate::{check, output, random_hex, step};

/// The superuser `initdb` creates, and the user of [`Cluster::url`].
pub const SUPERUSER: &str = "postgres";
/// The unprivileged system user the server runs as when xtask runs as root
/// (Debian's package creates it).
const SYSTEM_USER: &str = "postgres";
/// Where Debian installs each major version's server binaries.
const VERSIONED_DIRS: &str = "/usr/lib/postgresql";
/// The Debian package installed when the binaries are missing.
const APT_PACKAGE: &str = "postgresql";
/// The three binaries a cluster needs (`initdb` and `pg_ctl` find `postgres`
/// beside themselves).
const SERVER_TOOLS: [&str; 3] = ["initdb", "pg_ctl", "postgres"];
/// The server's settings: connections for many parallel tests and several
/// servers, and fsync on, as in production.
const SETTINGS: &[(&str, &str)] = &[
    ("max_connections", "300"),
    ("shared_buffers", "128MB"),
    ("fsync", "on"),
];
/// How long `pg_ctl` waits for a start or a stop, in seconds.
const PG_CTL_TIMEOUT: &str = "60";
/// The longest Unix socket path (`sun_path` less its NUL).
const MAX_SOCKET_PATH: usize = 107;
/// Starts tried on a fresh free port, in case another process took the port
/// between our probe and the server's bind.
const START_ATTEMPTS: usize = 3;

/// The binaries of one PostgreSQL installation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tools {
    pub initdb: PathBuf,
    pub pg_ctl: PathBuf,
    pub postgres: PathBuf,
}

impl Tools {
    /// A client program (`psql`, `pg_isready`, `createdb`) of the same
    /// installation if it has one, else from PATH; `None` if neither has it.
    pub fn client(&self, name: &str) -> Option<PathBuf> {
        let own = fs::canonicalize(&self.initdb)
            .ok()
            .and_then(|p| p.parent().map(|dir| dir.join(name)))
            .filter(|p| is_executable(p));
        own.or_else(|| client_on_path(name))
    }
}

/// `name` on PATH, if it is there.
fn client_on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| is_executable(p))
}

fn is_executable(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    }
    #[cfg(not(unix))]
    {
        path.is_file()
    }
}

/// The version a folder of [`VERSIONED_DIRS`] is named after (`15`, `9.6`),
/// comparable numerically; `None` for any other name.
fn version_key(name: &str) -> Option<Vec<u64>> {
    name.split('.').map(|part| part.parse().ok()).collect()
}

/// Where the binaries are: all three on PATH (`path_var`), else the bin
/// folder of the highest version in `versioned` (`(name, bin folder)`) that
/// has all three. `is_executable` says whether a file is there; pure
/// otherwise, so that the order is tested without touching the machine.
fn discover(
    path_var: Option<&OsStr>,
    versioned: &[(String, PathBuf)],
    is_executable: impl Fn(&Path) -> bool,
) -> Option<Tools> {
    let dirs: Vec<PathBuf> = path_var
        .map(|p| std::env::split_paths(p).collect())
        .unwrap_or_default();
    let on_path = |name: &str| dirs.iter().map(|d| d.join(name)).find(|p| is_executable(p));
    if let [Some(initdb), Some(pg_ctl), Some(postgres)] = SERVER_TOOLS.map(on_path) {
        return Some(Tools {
            initdb,
            pg_ctl,
            postgres,
        });
    }
    let mut versions: Vec<(Vec<u64>, &PathBuf)> = versioned
        .iter()
        .filter_map(|(name, bin)| Some((version_key(name)?, bin)))
        .collect();
    versions.sort_by(|a, b| b.0.cmp(&a.0));
    versions.into_iter().find_map(|(_, bin)| {
        let [initdb, pg_ctl, postgres] = SERVER_TOOLS.map(|name| bin.join(name));
        SERVER_TOOLS
            .iter()
            .all(|name| is_executable(&bin.join(name)))
            .then_some(Tools {
                initdb,
                pg_ctl,
                postgres,
            })
    })
}

/// The binaries on this machine, without installing anything.
pub fn find_tools() -> Option<Tools> {
    let versioned: Vec<(String, PathBuf)> = fs::read_dir(VERSIONED_DIRS)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .map(|e| (e.file_name().to_string_lossy().into_owned(), e.path().join("bin")))
                .collect()
        })
        .unwrap_or_default();
    discover(std::env::var_os("PATH").as_deref(), &versioned, is_executable)
}

/// The binaries, installing Debian's `postgresql` package (non-interactive)
/// only when they are missing.
pub fn tools() -> Result<Tools> {
    if let Some(tools) = find_tools() {
        return Ok(tools);
    }
    step(&format!("setup: PostgreSQL (apt-get install {APT_PACKAGE})"));
    let apt = |args: &[&str]| {
        check(
            Command::new("apt-get")
                .args(args)
                .env("DEBIAN_FRONTEND", "noninteractive"),
        )
    };
    apt(&["update"])
        .and_then(|()| apt(&["install", "-y", "--no-install-recommends", APT_PACKAGE]))
        .context("PostgreSQL's initdb, pg_ctl and postgres are missing, and installing them failed")?;
    find_tools().with_context(|| {
        format!(
            "after `apt-get install {APT_PACKAGE}`, initdb, pg_ctl and postgres are neither all on PATH \
             nor in {VERSIONED_DIRS}/<version>/bin/: install PostgreSQL's server binaries"
        )
    })
}

/// Who runs `initdb` and `pg_ctl`.
#[derive(Debug, Clone, PartialEq, Eq)]
enum RunAs {
    /// This process's user (not root).
    Me,
    /// Root: the unprivileged system user, through `runuser`.
    User { name: String, uid: u32, gid: u32 },
}

impl RunAs {
    /// [`RunAs::Me`] unless `id -u` is 0; then [`SYSTEM_USER`], created as a
    /// system user if Debian's package has not.
    fn for_this_process() -> Result<RunAs> {
        let uid = output("id", &["-u"]).context("`id -u` failed")?;
        if uid.trim() != "0" {
            return Ok(RunAs::Me);
        }
        if output("id", &["-u", SYSTEM_USER]).is_none() {
            println!("running as root: creating the system user `{SYSTEM_USER}` for PostgreSQL");
            check(Command::new("useradd").args([
                "--system",
                "--user-group",
                "--no-create-home",
                "--shell",
                "/usr/sbin/nologin",
                SYSTEM_USER,
            ]))
            .with_context(|| {
                format!(
                    "PostgreSQL refuses to run as root, and there is no `{SYSTEM_USER}` user to run it as \
                     (creating one failed): run xtask as another user, or create `{SYSTEM_USER}`"
                )
            })?;
        }
        let id = |flag: &str| -> Result<u32> {
            output("id", &[flag, SYSTEM_USER])
                .and_then(|s| s.trim().parse().ok())
                .with_context(|| format!("`id {flag} {SYSTEM_USER}` failed"))
        };
        Ok(RunAs::User {
            name: SYSTEM_USER.to_owned(),
            uid: id("-u")?,
            gid: id("-g")?,
        })
    }

    /// `program`, run as this user.
    fn command(&self, program: &Path) -> Command {
        match self {
            RunAs::Me => Command::new(program),
            RunAs::User { name, .. } => {
                let mut command = Command::new("runuser");
                command.args(["-u", name, "--"]).arg(program);
                command
            }
        }
    }

    /// Gives `folder` to this user and checks that it can write there (every
    /// folder above must let it through).
    fn take(&self, folder: &Path) -> Result<()> {
        let RunAs::User { name, uid, gid } = self else {
            return Ok(());
        };
        chown(folder, *uid, *gid)?;
        let writable = Command::new("runuser")
            .args(["-u", name, "--", "test", "-w"])
            .arg(folder)
            .status()
            .is_ok_and(|s| s.success());
        if !writable {
            bail!(
                "the `{name}` user cannot write to {} (PostgreSQL cannot run as root): every folder above it \
                 must be searchable by `{name}`",
                folder.display()
            );
        }
        Ok(())
    }
}

#[cfg(unix)]
fn chown(folder: &Path, uid: u32, gid: u32) -> Result<()> {
    std::os::unix::fs::chown(folder, Some(uid), Some(gid))
        .with_context(|| format!("giving {} to uid {uid}", folder.display()))
}

#[cfg(not(unix))]
fn chown(_folder: &Path, _uid: u32, _gid: u32) -> Result<()> {
    Ok(())
}

/// `initdb`'s arguments: trust on the loopback (a local, throwaway
/// cluster), the [`SUPERUSER`], UTF-8, and the C locale, whatever the
/// machine's.
fn initdb_args(data: &Path) -> Vec<OsString> {
    let mut args: Vec<OsString> = vec!["-D".into(), data.into()];
    args.extend(["--auth=trust", "-U", SUPERUSER, "--encoding=UTF8", "--locale=C"].map(OsString::from));
    args
}

/// A word for the shell that `pg_ctl` hands the server's options to.
fn shell_quote(word: &str) -> String {
    format!("'{}'", word.replace('\'', r"'\''"))
}

/// The server's options (`pg_ctl -o`): 127.0.0.1 on `port`, the Unix socket
/// in `socket_dir` (none when `None`), and [`SETTINGS`].
fn server_options(port: u16, socket_dir: Option<&Path>) -> String {
    let socket_dir = socket_dir
        .map(|d| d.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut options = format!(
        "-c listen_addresses=127.0.0.1 -c port={port} -c unix_socket_directories={}",
        shell_quote(&socket_dir)
    );
    for (name, value) in SETTINGS {
        options.push_str(&format!(" -c {name}={value}"));
    }
    options
}

/// `pg_ctl start`, waiting until the server accepts connections.
fn start_args(data: &Path, log: &Path, options: &str) -> Vec<OsString> {
    let mut args: Vec<OsString> = vec!["-D".into(), data.into(), "-l".into(), log.into()];
    args.extend(["-w", "-t", PG_CTL_TIMEOUT, "-s", "-o", options, "start"].map(OsString::from));
    args
}

/// `pg_ctl stop` in `mode` (`fast`: roll back the sessions, checkpoint, exit).
fn stop_args(data: &Path, mode: &str) -> Vec<OsString> {
    let mut args: Vec<OsString> = vec!["-D".into(), data.into()];
    args.extend(["-m", mode, "-w", "-t", PG_CTL_TIMEOUT, "-s", "stop"].map(OsString::from));
    args
}

/// Whether the server's socket in `dir` fits a Unix socket path.
fn socket_fits(dir: &Path, port: u16) -> bool {
    dir.join(format!(".s.PGSQL.{port}")).as_os_str().len() <= MAX_SOCKET_PATH
}

/// A port nobody listens on now: bound as port 0, then let go.
fn free_port() -> Result<u16> {
    let listener = TcpListener::bind("127.0.0.1:0").context("binding 127.0.0.1:0 for a free port")?;
    Ok(listener.local_addr()?.port())
}

/// Runs a command quietly; on failure, the error holds what it printed.
fn run_quiet(command: &mut Command, what: &str) -> Result<()> {
    let out = command.output().with_context(|| {
        format!(
            "could not start `{}` ({what})",
            command.get_program().to_string_lossy()
        )
    })?;
    if !out.status.success() {
        bail!(
            "{what} failed ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// A running PostgreSQL cluster: `data/` (PGDATA), `postgres.log` and the
/// Unix socket in its folder. Stopped when dropped; a throwaway one's folder
/// is removed as well.
#[derive(Debug)]
pub struct Cluster {
    tools: Tools,
    run_as: RunAs,
    folder: PathBuf,
    port: u16,
    /// Whether the folder stays after the stop ([`Cluster::persistent`]).
    keep: bool,
    running: bool,
}

impl Cluster {
    /// A fresh cluster in a new temporary folder, removed with it.
    pub fn throwaway() -> Result<Cluster> {
        let (tools, run_as) = (tools()?, RunAs::for_this_process()?);
        let nanos = SystemTime::now().duration_since(UNIX_EPOCH)?.as_nanos();
        let name = format!(
            "sophie-postgres-{}-{nanos:x}-{}",
            std::process::id(),
            random_hex(4)?
        );
        let folder = std::env::temp_dir().join(name);
        create_private_dir(&folder)?;
        // From here on, a failure removes the folder (Drop).
        let mut cluster = Cluster::new(tools, run_as, folder, false);
        cluster.run_as.take(&cluster.folder)?;
        cluster.initdb()?;
        cluster.start()?;
        Ok(cluster)
    }

    /// The cluster in `dir` (`data/postgres/`), initialised at its first start
    /// and kept: stopped when dropped, never removed, so that a study in it
    /// survives restarts.
    pub fn persistent(dir: &Path) -> Result<Cluster> {
        let (tools, run_as) = (tools()?, RunAs::for_this_process()?);
        fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let folder = fs::canonicalize(dir).with_context(|| format!("resolving {}", dir.display()))?;
        let mut cluster = Cluster::new(tools, run_as, folder, true);
        cluster.run_as.take(&cluster.folder)?;
        if !cluster.data().join("PG_VERSION").exists() {
            cluster.initdb()?;
        } else if cluster.is_running() {
            if let Some(pid) = cluster.live_owner() {
                bail!(
                    "PostgreSQL in {} is in use by xtask (process {pid}): stop that one first",
                    cluster.folder.display()
                );
            }
            // Left running by a run that was killed: start it over on a port we know.
            println!(
                "PostgreSQL in {} was still running: stopping it first",
                cluster.folder.display()
            );
            cluster.running = true;
            cluster.stop_server()?;
        }
        cluster.start()?;
        // Which xtask uses it, so that a second one does not stop it under the first.
        fs::write(cluster.owner_file(), std::process::id().to_string())?;
        Ok(cluster)
    }

    fn new(tools: Tools, run_as: RunAs, folder: PathBuf, keep: bool) -> Cluster {
        Cluster {
            tools,
            run_as,
            folder,
            port: 0,
            keep,
            running: false,
        }
    }

    /// `postgres://postgres@127.0.0.1:PORT/postgres`: the superuser, no password.
    pub fn url(&self) -> String {
        format!("postgres://{SUPERUSER}@127.0.0.1:{}/postgres", self.port)
    }

    /// The cluster's folder (`data/`, `postgres.log`, the socket).
    pub fn folder(&self) -> &Path {
        &self.folder
    }

    pub fn tools(&self) -> &Tools {
        &self.tools
    }

    fn data(&self) -> PathBuf {
        self.folder.join("data")
    }

    /// The id of the xtask process that started the server (a persistent
    /// cluster's), removed when it stops it.
    fn owner_file(&self) -> PathBuf {
        self.folder.join("xtask.pid")
    }

    /// The xtask process that started the running server, if it still runs.
    fn live_owner(&self) -> Option<u32> {
        let pid: u32 = fs::read_to_string(self.owner_file()).ok()?.trim().parse().ok()?;
        (pid != std::process::id() && Path::new("/proc").join(pid.to_string()).exists()).then_some(pid)
    }

    fn log(&self) -> PathBuf {
        self.folder.join("postgres.log")
    }

    /// The end of the server's log, for an error message.
    fn log_tail(&self) -> String {
        let text = fs::read_to_string(self.log()).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(15)..].join("\n");
        format!("{}:\n{tail}", self.log().display())
    }

    fn pg_ctl(&self, args: Vec<OsString>) -> Command {
        let mut command = self.run_as.command(&self.tools.pg_ctl);
        // A folder the system user may enter, whatever ours is.
        command.args(args).current_dir(&self.folder);
        command
    }

    fn initdb(&self) -> Result<()> {
        let mut command = self.run_as.command(&self.tools.initdb);
        command.args(initdb_args(&self.data())).current_dir(&self.folder);
        run_quiet(&mut command, &format!("initdb in {}", self.folder.display()))
    }

    fn is_running(&self) -> bool {
        let mut args: Vec<OsString> = vec!["-D".into(), self.data().into()];
        args.push("status".into());
        self.pg_ctl(args).output().is_ok_and(|o| o.status.success())
    }

    /// `pg_ctl -w start` on a free port, then `pg_isready` if there is one.
    fn start(&mut self) -> Result<()> {
        for attempt in 1..=START_ATTEMPTS {
            let port = free_port()?;
            let socket_dir = socket_fits(&self.folder, port).then_some(self.folder.as_path());
            if socket_dir.is_none() {
                println!(
                    "{} is too long a path for a Unix socket: PostgreSQL listens on TCP only",
                    self.folder.display()
                );
            }
            let log_before = fs::metadata(self.log()).map(|m| m.len()).unwrap_or(0);
            let options = server_options(port, socket_dir);
            let out = self
                .pg_ctl(start_args(&self.data(), &self.log(), &options))
                .output()
                .context("could not start pg_ctl")?;
            if out.status.success() {
                self.port = port;
                self.running = true;
                return self.wait_ready();
            }
            let log = fs::read(self.log()).unwrap_or_default();
            let new_log = String::from_utf8_lossy(log.get(log_before as usize..).unwrap_or_default());
            if attempt == START_ATTEMPTS || !new_log.contains("in use") {
                bail!(
                    "`pg_ctl start` failed ({}): {}\n{}",
                    out.status,
                    String::from_utf8_lossy(&out.stderr).trim(),
                    self.log_tail()
                );
            }
        }
        unreachable!("the last attempt returns")
    }

    /// `pg_isready` against the TCP port (`pg_ctl -w` has already waited for
    /// the server to say it is ready; this checks it from outside).
    fn wait_ready(&self) -> Result<()> {
        let Some(pg_isready) = self.tools.client("pg_isready") else {
            return Ok(());
        };
        let port = self.port.to_string();
        let mut command = Command::new(pg_isready);
        command.args([
            "-q",
            "-h",
            "127.0.0.1",
            "-p",
            &port,
            "-U",
            SUPERUSER,
            "-d",
            "postgres",
            "-t",
            "30",
        ]);
        run_quiet(&mut command, &format!("pg_isready on port {port}"))
            .with_context(|| format!("PostgreSQL started but does not answer; {}", self.log_tail()))
    }

    /// `pg_ctl -m fast stop`, `-m immediate` if that fails.
    fn stop_server(&mut self) -> Result<()> {
        if !self.running {
            return Ok(());
        }
        self.running = false;
        let fast = run_quiet(
            &mut self.pg_ctl(stop_args(&self.data(), "fast")),
            "pg_ctl -m fast stop",
        );
        if fast.is_ok() || !self.is_running() {
            return Ok(());
        }
        run_quiet(
            &mut self.pg_ctl(stop_args(&self.data(), "immediate")),
            "pg_ctl -m immediate stop",
        )
        .with_context(|| format!("stopping PostgreSQL in {}", self.folder.display()))
    }

    /// Stops the server and, for a throwaway cluster, removes its folder;
    /// as dropping it does, but reporting what failed.
    pub fn stop(mut self) -> Result<()> {
        self.shut_down()
    }

    fn shut_down(&mut self) -> Result<()> {
        let ours = self.running;
        let stopped = self.stop_server();
        if ours {
            let _ = fs::remove_file(self.owner_file());
        }
        if !self.keep && self.folder.exists() {
            fs::remove_dir_all(&self.folder)
                .with_context(|| format!("removing {}", self.folder.display()))?;
        }
        stopped
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if let Err(error) = self.shut_down() {
            eprintln!("xtask: PostgreSQL: {error:#}");
        }
    }
}

#[cfg(unix)]
fn create_private_dir(folder: &Path) -> Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    fs::DirBuilder::new()
        .mode(0o700)
        .create(folder)
        .with_context(|| format!("creating {}", folder.display()))
}

#[cfg(not(unix))]
fn create_private_dir(folder: &Path) -> Result<()> {
    fs::create_dir(folder).with_context(|| format!("creating {}", folder.display()))
}

/// The URL's parts around its database: `(before, database, after)`, as
/// `postgres://u@h:5432`, `study`, `?sslmode=disable`; `None` for another scheme.
fn url_parts(url: &str) -> Option<(&str, &str, &str)> {
    let scheme_len = ["postgres://", "postgresql://"]
        .iter()
        .find(|s| url.len() >= s.len() && url[..s.len()].eq_ignore_ascii_case(s))?
        .len();
    let rest = &url[scheme_len..];
    let path_at = rest.find(['/', '?']).map_or(url.len(), |i| scheme_len + i);
    let (before, path) = url.split_at(path_at);
    let path = path.strip_prefix('/').unwrap_or(path);
    let query_at = path.find('?').unwrap_or(path.len());
    let (database, after) = path.split_at(query_at);
    Some((before, database, after))
}

/// The database a `postgres://` URL names, if it names one.
pub fn database_of(url: &str) -> Option<&str> {
    url_parts(url).map(|(_, db, _)| db).filter(|db| !db.is_empty())
}

/// The same server and options, database `name`.
pub fn with_database(url: &str, name: &str) -> Result<String> {
    let (before, _, after) =
        url_parts(url).with_context(|| format!("`{}` is not a postgres:// URL", redacted(url)))?;
    Ok(format!("{before}/{name}{after}"))
}

/// The URL with its password, if any, replaced by `***`, for printing.
pub fn redacted(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    let authority_end = rest.find(['/', '?']).unwrap_or(rest.len());
    match rest[..authority_end].rsplit_once('@') {
        Some((user_info, _)) if user_info.contains(':') => {
            let user = user_info.split(':').next().unwrap_or_default();
            format!("{scheme}://{user}:***{}", &rest[user_info.len()..])
        }
        _ => url.to_owned(),
    }
}

/// Creates the database `url` names unless it exists (`psql -l`, then
/// `createdb`), connecting to the server's `postgres` database. `tools`:
/// where to look for the client programs first.
pub fn create_database(url: &str, tools: Option<&Tools>) -> Result<()> {
    let name = database_of(url).with_context(|| format!("{} names no database", redacted(url)))?;
    let maintenance = with_database(url, "postgres")?;
    let client = |program: &str| {
        tools
            .and_then(|t| t.client(program))
            .or_else(|| client_on_path(program))
            .with_context(|| {
                format!("`{program}` (PostgreSQL's client) is needed to create the database `{name}`")
            })
    };
    let out = Command::new(client("psql")?)
        .args(["-X", "-A", "-t", "-l", "-d", &maintenance])
        .output()
        .context("running psql -l")?;
    if !out.status.success() {
        bail!(
            "`psql -l` against {} failed: {}",
            redacted(&maintenance),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let listed = String::from_utf8_lossy(&out.stdout);
    if listed.lines().any(|line| line.split('|').next() == Some(name)) {
        return Ok(());
    }
    println!("creating the database `{name}`");
    run_quiet(
        Command::new(client("createdb")?)
            .arg(format!("--maintenance-db={maintenance}"))
            .arg(name),
        &format!("createdb {name}"),
    )
}

/// Set by the signal handler of [`Interrupts`].
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// While held, Ctrl-C (SIGINT) and SIGTERM set a flag instead of ending
/// xtask, so that what it holds (a cluster, servers) is stopped by `Drop`.
/// The children of the terminal's process group still get Ctrl-C
/// themselves. One at a time; dropping it restores the handling before.
#[derive(Debug)]
pub struct Interrupts {
    /// Each signal caught, with the handler it had before.
    #[cfg_attr(not(unix), allow(dead_code))]
    previous: Vec<(i32, usize)>,
}

#[cfg(unix)]
mod signals {
    use std::sync::atomic::Ordering;

    pub const SIGINT: i32 = 2;
    pub const SIGTERM: i32 = 15;
    unsafe extern "C" {
        fn signal(signum: i32, handler: usize) -> usize;
    }

    extern "C" fn on_signal(_: i32) {
        // Only an atomic store: async-signal-safe.
        super::INTERRUPTED.store(true, Ordering::SeqCst);
    }

    pub fn handler() -> usize {
        on_signal as extern "C" fn(i32) as usize
    }

    /// Sets the handler of `signum`; returns the one it replaces.
    pub fn set(signum: i32, handler: usize) -> usize {
        // SAFETY: signal(2) with a valid signal number and either a handler
        // that signal(2) returned before or one that only stores to an atomic.
        unsafe { signal(signum, handler) }
    }
}

impl Interrupts {
    pub fn catch() -> Interrupts {
        INTERRUPTED.store(false, Ordering::SeqCst);
        #[cfg(unix)]
        let previous = [signals::SIGINT, signals::SIGTERM]
            .into_iter()
            .map(|signum| (signum, signals::set(signum, signals::handler())))
            .collect();
        #[cfg(not(unix))]
        let previous = Vec::new();
        Interrupts { previous }
    }

    /// Whether Ctrl-C or SIGTERM came since [`Interrupts::catch`].
    pub fn interrupted(&self) -> bool {
        INTERRUPTED.load(Ordering::SeqCst)
    }

    /// Blocks until Ctrl-C or SIGTERM.
    pub fn wait(&self) {
        while !self.interrupted() {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Interrupts {
    fn drop(&mut self) {
        #[cfg(unix)]
        for &(signum, handler) in &self.previous {
            signals::set(signum, handler);
        }
    }
}

/// `cargo xtask postgres`: a throwaway cluster until Ctrl-C, for running the
/// API tests against PostgreSQL by hand.
pub fn command() -> Result<()> {
    let interrupts = Interrupts::catch();
    step("postgres: a throwaway PostgreSQL cluster");
    let started = Instant::now();
    let cluster = Cluster::throwaway()?;
    println!(
        "started in {:.1?}, in {}",
        started.elapsed(),
        cluster.folder().display()
    );
    println!("{}", cluster.url());
    println!();
    println!(
        "  SOPHIE_TEST_POSTGRES={} cargo test -p sophie-server --test api",
        cluster.url()
    );
    println!("  psql {}", cluster.url());
    println!();
    println!("Ctrl-C stops it and removes its folder");
    interrupts.wait();
    let stopping = Instant::now();
    cluster.stop()?;
    println!("stopped and removed in {:.1?}", stopping.elapsed());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn versioned(names: &[&str]) -> Vec<(String, PathBuf)> {
        names
            .iter()
            .map(|n| {
                (
                    n.to_string(),
                    PathBuf::from(format!("/usr/lib/postgresql/{n}/bin")),
                )
            })
            .collect()
    }

    fn in_dir(dir: &str) -> Tools {
        let dir = Path::new(dir);
        Tools {
            initdb: dir.join("initdb"),
            pg_ctl: dir.join("pg_ctl"),
            postgres: dir.join("postgres"),
        }
    }

    #[test]
    fn all_three_binaries_on_path_come_first() {
        let path = OsString::from("/usr/bin:/opt/pg/bin");
        let present = |p: &Path| p.starts_with("/opt/pg/bin") || p.starts_with("/usr/lib/postgresql/15");
        let found = discover(Some(&path), &versioned(&["15"]), present);
        assert_eq!(found, Some(in_dir("/opt/pg/bin")));
    }

    #[test]
    fn otherwise_the_highest_version_with_all_three() {
        // PATH has the client wrappers and initdb only; 16 lacks `postgres`.
        let path = OsString::from("/usr/bin");
        let present = |p: &Path| {
            p == Path::new("/usr/bin/initdb")
                || (p.starts_with("/usr/lib/postgresql/") && !p.ends_with("16/bin/postgres"))
        };
        let dirs = versioned(&["9.6", "15", "10", "16", "README"]);
        assert_eq!(
            discover(Some(&path), &dirs, present),
            Some(in_dir("/usr/lib/postgresql/15/bin"))
        );
        // Numerically: 10 is above 9.6.
        let dirs = versioned(&["9.6", "10"]);
        assert_eq!(
            discover(None, &dirs, |_| true),
            Some(in_dir("/usr/lib/postgresql/10/bin"))
        );
        assert_eq!(discover(Some(&path), &dirs, |_| false), None);
        assert_eq!(version_key("9.6"), Some(vec![9, 6]));
        assert_eq!(version_key("main"), None);
    }

    #[test]
    fn initdb_and_pg_ctl_get_the_agreed_arguments() {
        let strings = |args: Vec<OsString>| -> Vec<String> {
            args.into_iter()
                .map(|a| a.to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(
            strings(initdb_args(Path::new("/tmp/c/data"))),
            [
                "-D",
                "/tmp/c/data",
                "--auth=trust",
                "-U",
                "postgres",
                "--encoding=UTF8",
                "--locale=C"
            ]
        );
        let options = server_options(5433, Some(Path::new("/tmp/c")));
        assert_eq!(
            options,
            "-c listen_addresses=127.0.0.1 -c port=5433 -c unix_socket_directories='/tmp/c' \
             -c max_connections=300 -c shared_buffers=128MB -c fsync=on"
        );
        assert_eq!(
            strings(start_args(
                Path::new("/tmp/c/data"),
                Path::new("/tmp/c/postgres.log"),
                &options
            )),
            [
                "-D",
                "/tmp/c/data",
                "-l",
                "/tmp/c/postgres.log",
                "-w",
                "-t",
                "60",
                "-s",
                "-o",
                &options,
                "start"
            ]
        );
        assert_eq!(
            strings(stop_args(Path::new("/tmp/c/data"), "fast")),
            ["-D", "/tmp/c/data", "-m", "fast", "-w", "-t", "60", "-s", "stop"]
        );
        // The options go through a shell: a folder with a quote stays one word.
        assert_eq!(shell_quote("/tmp/it's here"), r"'/tmp/it'\''s here'");
        assert!(server_options(5433, None).contains("unix_socket_directories=''"));
        assert!(socket_fits(Path::new("/tmp/c"), 65535));
        assert!(!socket_fits(&Path::new("/").join("x".repeat(100)), 65535));
    }

    #[test]
    fn as_root_the_tools_run_as_the_system_user() {
        let user = RunAs::User {
            name: "postgres".into(),
            uid: 101,
            gid: 104,
        };
        let command = user.command(Path::new("/usr/lib/postgresql/15/bin/pg_ctl"));
        assert_eq!(command.get_program(), "runuser");
        let args: Vec<&OsStr> = command.get_args().collect();
        assert_eq!(
            args,
            ["-u", "postgres", "--", "/usr/lib/postgresql/15/bin/pg_ctl"]
        );
        assert_eq!(
            RunAs::Me.command(Path::new("/bin/initdb")).get_program(),
            "/bin/initdb"
        );
    }

    #[test]
    fn urls_name_their_database() {
        assert_eq!(
            database_of("postgres://postgres@127.0.0.1:5432/postgres"),
            Some("postgres")
        );
        assert_eq!(
            database_of("postgresql://u@h/study?sslmode=disable"),
            Some("study")
        );
        assert_eq!(database_of("postgres://u@h:5432"), None);
        assert_eq!(database_of("postgres://u@h/"), None);
        assert_eq!(database_of("study.db"), None);
        assert_eq!(
            with_database("postgres://postgres@127.0.0.1:5432/postgres", "sophie").unwrap(),
            "postgres://postgres@127.0.0.1:5432/sophie"
        );
        assert_eq!(
            with_database("postgres://u:pw@h?sslmode=disable", "sophie").unwrap(),
            "postgres://u:pw@h/sophie?sslmode=disable"
        );
        assert!(with_database("mysql://h/db", "sophie").is_err());
        assert_eq!(
            redacted("postgres://u:hunter2@h:5432/db"),
            "postgres://u:***@h:5432/db"
        );
        assert_eq!(redacted("postgres://u@h/db"), "postgres://u@h/db");
    }

    /// The cluster tests need PostgreSQL's binaries; they install nothing.
    fn tools_here() -> Option<Tools> {
        let tools = find_tools();
        if tools.is_none() {
            eprintln!("skipped: no PostgreSQL binaries on PATH or in {VERSIONED_DIRS}");
        }
        tools
    }

    fn psql(tools: &Tools, url: &str, args: &[&str]) -> String {
        let out = Command::new(tools.client("psql").expect("psql beside initdb"))
            .args(["-X", "-A", "-t", "-d", url])
            .args(args)
            .output()
            .expect("psql runs");
        assert!(
            out.status.success(),
            "psql {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    #[test]
    fn a_throwaway_cluster_answers_and_leaves_nothing_behind() {
        let Some(tools) = tools_here() else { return };
        let started = Instant::now();
        let cluster = Cluster::throwaway().expect("a throwaway cluster starts");
        eprintln!("throwaway cluster started in {:.1?}", started.elapsed());
        let url = cluster.url();
        assert_eq!(
            url,
            format!("postgres://postgres@127.0.0.1:{}/postgres", cluster.port)
        );
        let ready = Command::new(tools.client("pg_isready").expect("pg_isready"))
            .args([
                "-h",
                "127.0.0.1",
                "-p",
                &cluster.port.to_string(),
                "-U",
                "postgres",
            ])
            .status()
            .unwrap();
        assert!(ready.success());
        assert_eq!(psql(&tools, &url, &["-c", "select 1"]).trim(), "1");
        assert_eq!(psql(&tools, &url, &["-c", "show fsync"]).trim(), "on");
        assert_eq!(psql(&tools, &url, &["-c", "show max_connections"]).trim(), "300");
        let folder = cluster.folder().to_path_buf();
        assert!(
            folder.join(format!(".s.PGSQL.{}", cluster.port)).exists(),
            "the Unix socket"
        );
        let database = with_database(&url, "sophie").unwrap();
        create_database(&database, Some(&tools)).unwrap();
        create_database(&database, Some(&tools)).expect("an existing database is kept");
        assert_eq!(
            psql(&tools, &database, &["-c", "select current_database()"]).trim(),
            "sophie"
        );
        let stopping = Instant::now();
        drop(cluster);
        eprintln!(
            "throwaway cluster stopped and removed in {:.1?}",
            stopping.elapsed()
        );
        assert!(!folder.exists(), "{} is left behind", folder.display());
    }

    #[test]
    fn a_persistent_cluster_keeps_its_data_across_starts() {
        let Some(tools) = tools_here() else { return };
        let nanos = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos();
        let dir = std::env::temp_dir().join(format!(
            "sophie-xtask-persistent-{}-{nanos:x}",
            std::process::id()
        ));
        let result = std::panic::catch_unwind(|| {
            let cluster = Cluster::persistent(&dir).expect("first start (initdb)");
            create_database(&with_database(&cluster.url(), "kept").unwrap(), Some(&tools)).unwrap();
            drop(cluster);
            assert!(dir.join("data/PG_VERSION").exists(), "the data stays");
            let cluster = Cluster::persistent(&dir).expect("second start (no initdb)");
            let listed = psql(&tools, &cluster.url(), &["-l"]);
            assert!(listed.lines().any(|l| l.starts_with("kept|")), "{listed}");
            // As if xtask were killed: the server is left running.
            std::mem::forget(cluster);
            let owner = dir.join("xtask.pid");
            fs::write(&owner, "1").unwrap();
            let refused = Cluster::persistent(&dir).expect_err("a cluster another live xtask uses");
            assert!(refused.to_string().contains("in use by xtask"), "{refused:#}");
            assert_eq!(fs::read_to_string(&owner).unwrap(), "1", "the other's mark stays");
            fs::write(&owner, u32::MAX.to_string()).unwrap();
            let cluster = Cluster::persistent(&dir).expect("a start after a kill stops the old server first");
            assert_eq!(psql(&tools, &cluster.url(), &["-c", "select 1"]).trim(), "1");
            drop(cluster);
            assert!(!owner.exists());
        });
        let _ = fs::remove_dir_all(&dir);
        if let Err(panic) = result {
            std::panic::resume_unwind(panic);
        }
    }
}
