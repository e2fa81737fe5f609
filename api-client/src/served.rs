//! `sophie serve` as a child process, as the tests, the load tool and xtask
//! start it: the real binary on a loopback port (0 by default: the kernel
//! picks a free one), its two lines of stdout read (`listening on
//! http://<addr>`, then the admin line), its output drained so that it never
//! blocks on a full pipe, and killed when dropped. Standard library only, so
//! that xtask can use it without an HTTP client.
//!
//! ```no_run
//! use api_client::served::{Output, Served};
//! # fn main() -> Result<(), api_client::served::ServedError> {
//! let server = Served::command("target/debug/sophie", "/tmp/study.db")
//!     .env("SOPHIE_REHEARSAL", "true")
//!     .stderr(Output::Capture)
//!     .start()?;
//! println!("{}", server.url());
//! let stopped = server.stop()?; // SIGTERM, then wait
//! assert!(stopped.status.success());
//! # Ok(())
//! # }
//! ```

use std::ffi::OsString;
use std::io::{self, BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What `sophie serve` prints first, then the address it is bound to.
pub const LISTENING: &str = "listening on ";
/// The start of its second line.
const ADMIN: &str = "admin: ";

/// Why a server did not start (or stop) as asked.
#[derive(Debug, thiserror::Error)]
pub enum ServedError {
    #[error("starting {}: {source}", exe.display())]
    Spawn { exe: PathBuf, source: io::Error },
    #[error("`{} serve` exited before listening ({status}){}", exe.display(), tail(stderr.as_deref()))]
    Exited {
        exe: PathBuf,
        status: ExitStatus,
        /// What it wrote to stderr, when [`Output::Capture`]d.
        stderr: Option<String>,
    },
    #[error("`{} serve` said no `listening on` line within {after:?}", exe.display())]
    Timeout { exe: PathBuf, after: Duration },
    #[error("`{} serve` printed `{line}` where `listening on http://<addr>` was expected", exe.display())]
    Unexpected { exe: PathBuf, line: String },
    #[error("`cargo build` of the server failed ({0})")]
    Build(String),
    #[error(transparent)]
    Io(#[from] io::Error),
}

fn tail(stderr: Option<&str>) -> String {
    match stderr.map(str::trim) {
        Some(text) if !text.is_empty() => {
            let start = text.len().saturating_sub(2000);
            let start = (start..text.len())
                .find(|&i| text.is_char_boundary(i))
                .unwrap_or(0);
            format!("; its stderr:\n{}", &text[start..])
        }
        _ => String::new(),
    }
}

/// Where the server's stderr (its log) goes. Its stdout is always read.
#[derive(Debug, Default)]
pub enum Output {
    /// Discarded.
    #[default]
    Null,
    /// This process's stderr.
    Inherit,
    /// Kept in memory: [`Served::stderr`], [`Served::wait_for_stderr`], [`Stopped::stderr`].
    Capture,
    /// Written to this file.
    File(std::fs::File),
}

/// A signal to send the server (Unix).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGTERM: a graceful shutdown (requests in flight are finished).
    Term,
    /// SIGINT, as Ctrl-C.
    Int,
    /// SIGKILL: no shutdown at all; what was committed must survive.
    Kill,
}

impl Signal {
    /// The signal's number (the same on Linux and macOS).
    pub fn number(self) -> i32 {
        match self {
            Signal::Term => 15,
            Signal::Int => 2,
            Signal::Kill => 9,
        }
    }
}

/// The executable cargo builds for `profile` (`debug`, `release`) in the
/// workspace at `root`: `$CARGO_TARGET_DIR/<profile>/sophie`, or
/// `<root>/target/<profile>/sophie`. Tests of the server's own package have
/// it as `env!("CARGO_BIN_EXE_sophie")` instead.
pub fn target_binary(root: &Path, profile: &str) -> PathBuf {
    let target = match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => root.join("target"),
    };
    target
        .join(profile)
        .join(format!("sophie{}", std::env::consts::EXE_SUFFIX))
}

/// Builds `sophie` with cargo (`cargo build -p sophie-server --bin sophie`,
/// `--release` if asked; `$CARGO` if set, else `cargo`) in the workspace at
/// `root`, and returns [`target_binary`]: for a tool of another package,
/// which must not run a stale server. Nothing to do takes cargo a second.
pub fn build_binary(root: &Path, release: bool) -> Result<PathBuf, ServedError> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut command = Command::new(&cargo);
    command
        .arg("build")
        .arg("--manifest-path")
        .arg(root.join("Cargo.toml"))
        .args(["-p", "sophie-server", "--bin", "sophie"]);
    if release {
        command.arg("--release");
    }
    let status = command
        .status()
        .map_err(|e| ServedError::Build(format!("running {}: {e}", Path::new(&cargo).display())))?;
    if !status.success() {
        return Err(ServedError::Build(status.to_string()));
    }
    Ok(target_binary(root, if release { "release" } else { "debug" }))
}

/// How to start `sophie serve`: [`Served::command`], then options, then [`ServeCommand::start`].
#[derive(Debug)]
pub struct ServeCommand {
    exe: PathBuf,
    db: PathBuf,
    addr: String,
    args: Vec<OsString>,
    envs: Vec<(OsString, OsString)>,
    removed: Vec<OsString>,
    current_dir: Option<PathBuf>,
    stderr: Output,
    startup_timeout: Duration,
}

impl ServeCommand {
    /// Binds `127.0.0.1:<port>` instead of a free port (a restart on the same port).
    pub fn port(mut self, port: u16) -> Self {
        self.addr = format!("127.0.0.1:{port}");
        self
    }

    /// Binds this address (`--addr`).
    pub fn addr(mut self, addr: impl Into<String>) -> Self {
        self.addr = addr.into();
        self
    }

    /// One more argument of `serve` (`--rehearsal`, `--admin-token`, ...).
    pub fn arg(mut self, arg: impl Into<OsString>) -> Self {
        self.args.push(arg.into());
        self
    }

    pub fn args<I, S>(mut self, args: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<OsString>,
    {
        self.args.extend(args.into_iter().map(Into::into));
        self
    }

    /// An environment variable of the server (`SOPHIE_*`).
    pub fn env(mut self, key: impl Into<OsString>, value: impl Into<OsString>) -> Self {
        self.envs.push((key.into(), value.into()));
        self
    }

    pub fn envs<I, K, V>(mut self, vars: I) -> Self
    where
        I: IntoIterator<Item = (K, V)>,
        K: Into<OsString>,
        V: Into<OsString>,
    {
        self.envs
            .extend(vars.into_iter().map(|(k, v)| (k.into(), v.into())));
        self
    }

    /// Not inherited from this process (e.g. `SOPHIE_ADMIN_TOKEN`).
    pub fn env_remove(mut self, key: impl Into<OsString>) -> Self {
        self.removed.push(key.into());
        self
    }

    /// The server's working directory (where a relative `--static-dir` is).
    pub fn current_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.current_dir = Some(dir.into());
        self
    }

    /// Where its stderr (the log) goes; discarded by default.
    pub fn stderr(mut self, output: Output) -> Self {
        self.stderr = output;
        self
    }

    /// How long it may take to say `listening on` (60 s by default).
    pub fn startup_timeout(mut self, timeout: Duration) -> Self {
        self.startup_timeout = timeout;
        self
    }

    /// Starts it and waits for its `listening on` line and its admin line.
    pub fn start(self) -> Result<Served, ServedError> {
        let mut command = Command::new(&self.exe);
        command
            .arg("serve")
            .arg("--addr")
            .arg(&self.addr)
            .arg("--db")
            .arg(&self.db)
            .args(&self.args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped());
        for key in &self.removed {
            command.env_remove(key);
        }
        command.envs(self.envs.iter().map(|(k, v)| (k, v)));
        if let Some(dir) = &self.current_dir {
            command.current_dir(dir);
        }
        let capture_stderr = matches!(self.stderr, Output::Capture);
        command.stderr(match self.stderr {
            Output::Null => Stdio::null(),
            Output::Inherit => Stdio::inherit(),
            Output::Capture => Stdio::piped(),
            Output::File(file) => Stdio::from(file),
        });
        let mut child = command.spawn().map_err(|source| ServedError::Spawn {
            exe: self.exe.clone(),
            source,
        })?;
        let stdout = Capture::new();
        let mut readers = vec![stdout.drain(child.stdout.take().expect("stdout is piped"))];
        let stderr = capture_stderr.then(|| {
            let capture = Capture::new();
            readers.push(capture.drain(child.stderr.take().expect("stderr is piped")));
            capture
        });
        let mut served = Served {
            child,
            exe: self.exe,
            url: String::new(),
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            admin_line: None,
            stdout,
            stderr,
            readers,
            exited: None,
        };
        let deadline = Instant::now() + self.startup_timeout;
        let Some(first) = served.stdout.line(0, deadline) else {
            let after = self.startup_timeout;
            if served.stdout.is_closed() {
                let status = served.wait()?;
                served.join_readers();
                return Err(ServedError::Exited {
                    exe: served.exe.clone(),
                    status,
                    stderr: served.stderr(),
                });
            }
            return Err(ServedError::Timeout {
                exe: served.exe.clone(),
                after,
            });
        };
        let addr = first
            .trim()
            .strip_prefix(LISTENING)
            .and_then(|url| url.strip_prefix("http://"))
            .and_then(|addr| addr.trim_end_matches('/').parse::<SocketAddr>().ok());
        let Some(addr) = addr else {
            return Err(ServedError::Unexpected {
                exe: served.exe.clone(),
                line: first,
            });
        };
        served.addr = addr;
        served.url = format!("http://{addr}");
        // Printed right after the first; absent if stdout closes first.
        served.admin_line = served
            .stdout
            .line(1, deadline)
            .filter(|line| line.starts_with(ADMIN))
            .map(|line| line.trim().to_owned());
        Ok(served)
    }
}

/// A running `sophie serve`; SIGKILLed when dropped.
#[derive(Debug)]
pub struct Served {
    child: Child,
    exe: PathBuf,
    url: String,
    addr: SocketAddr,
    admin_line: Option<String>,
    stdout: Arc<Capture>,
    stderr: Option<Arc<Capture>>,
    readers: Vec<JoinHandle<()>>,
    exited: Option<ExitStatus>,
}

/// A server that has stopped, and all it wrote.
#[derive(Debug, Clone)]
pub struct Stopped {
    pub status: ExitStatus,
    /// Its whole stdout, the listening and admin lines included.
    pub stdout: String,
    /// Its whole stderr, when [`Output::Capture`]d.
    pub stderr: Option<String>,
}

impl Served {
    /// `exe serve --addr 127.0.0.1:0 --db <db>`, to be configured and started.
    pub fn command(exe: impl Into<PathBuf>, db: impl Into<PathBuf>) -> ServeCommand {
        ServeCommand {
            exe: exe.into(),
            db: db.into(),
            addr: "127.0.0.1:0".to_owned(),
            args: Vec::new(),
            envs: Vec::new(),
            removed: Vec::new(),
            current_dir: None,
            stderr: Output::Null,
            startup_timeout: Duration::from_secs(60),
        }
    }

    /// Its base URL, `http://127.0.0.1:<port>` (no trailing slash).
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The address it is bound to.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn port(&self) -> u16 {
        self.addr.port()
    }

    /// The child's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Its second line, `admin: <url>/admin  token: ...`, if it printed one.
    pub fn admin_line(&self) -> Option<&str> {
        self.admin_line.as_deref()
    }

    /// The admin token, when this start generated it (the only time it is printed).
    pub fn generated_admin_token(&self) -> Option<&str> {
        let rest = self.admin_line()?.split("token: ").nth(1)?;
        let (token, note) = rest.split_once(' ')?;
        note.starts_with("(generated").then_some(token)
    }

    /// Everything it wrote to stdout so far.
    pub fn stdout(&self) -> String {
        self.stdout.text()
    }

    /// Everything it wrote to stderr so far, when [`Output::Capture`]d.
    pub fn stderr(&self) -> Option<String> {
        self.stderr.as_ref().map(|c| c.text())
    }

    /// Waits until a line of its captured stderr (one written before the
    /// call counts too) satisfies `wanted`, and returns it; `None` after
    /// `within`, when stderr closes first, or when it is not captured.
    pub fn wait_for_stderr(&self, wanted: impl Fn(&str) -> bool, within: Duration) -> Option<String> {
        self.stderr.as_ref()?.find(wanted, Instant::now() + within)
    }

    /// Sends `signal` without waiting for anything.
    pub fn signal(&mut self, signal: Signal) -> io::Result<()> {
        if self.try_exited()?.is_some() {
            // Its pid may name another process by now.
            return Err(io::Error::other("the server has already exited"));
        }
        send_signal(&mut self.child, signal)
    }

    /// Its exit status if it has exited, without waiting.
    pub fn try_exited(&mut self) -> io::Result<Option<ExitStatus>> {
        if self.exited.is_none() {
            self.exited = self.child.try_wait()?;
        }
        Ok(self.exited)
    }

    /// Waits for it to exit (after a [`Served::signal`], or on its own).
    pub fn wait(&mut self) -> io::Result<ExitStatus> {
        match self.exited {
            Some(status) => Ok(status),
            None => {
                let status = self.child.wait()?;
                self.exited = Some(status);
                Ok(status)
            }
        }
    }

    /// SIGKILL, then waits: no shutdown, no checkpoint.
    pub fn kill(&mut self) -> io::Result<ExitStatus> {
        if self.try_exited()?.is_none() {
            self.child.kill()?;
        }
        self.wait()
    }

    /// SIGTERM, then waits for the graceful shutdown (SIGKILL after 30 s);
    /// returns the exit status and all the server wrote.
    pub fn stop(mut self) -> io::Result<Stopped> {
        if self.try_exited()?.is_none() {
            send_signal(&mut self.child, Signal::Term)?;
            let deadline = Instant::now() + Duration::from_secs(30);
            while self.try_exited()?.is_none() {
                if Instant::now() > deadline {
                    self.child.kill()?;
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        let status = self.wait()?;
        self.join_readers();
        Ok(Stopped {
            status,
            stdout: self.stdout(),
            stderr: self.stderr(),
        })
    }

    fn join_readers(&mut self) {
        for reader in self.readers.drain(..) {
            let _ = reader.join();
        }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        if self.exited.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(unix)]
fn send_signal(child: &mut Child, signal: Signal) -> io::Result<()> {
    unsafe extern "C" {
        fn kill(pid: i32, sig: i32) -> i32;
    }
    let pid = i32::try_from(child.id()).map_err(io::Error::other)?;
    // SAFETY: kill(2) reads two integers and no memory of ours. The pid is
    // our child's, which has not been waited for, so it names no other process.
    match unsafe { kill(pid, signal.number()) } {
        0 => Ok(()),
        _ => Err(io::Error::last_os_error()),
    }
}

#[cfg(not(unix))]
fn send_signal(child: &mut Child, signal: Signal) -> io::Result<()> {
    match signal {
        Signal::Kill => child.kill(),
        _ => Err(io::Error::new(
            io::ErrorKind::Unsupported,
            "only SIGKILL outside Unix",
        )),
    }
}

/// The text a reader thread has read from a pipe so far.
#[derive(Debug)]
struct Capture {
    state: Mutex<CaptureState>,
    grew: Condvar,
}

#[derive(Debug, Default)]
struct CaptureState {
    text: String,
    closed: bool,
}

impl Capture {
    fn new() -> Arc<Capture> {
        Arc::new(Capture {
            state: Mutex::new(CaptureState::default()),
            grew: Condvar::new(),
        })
    }

    /// Reads `from` line by line into this capture until it closes.
    fn drain(self: &Arc<Self>, from: impl Read + Send + 'static) -> JoinHandle<()> {
        let capture = self.clone();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(from);
            let mut line = Vec::new();
            loop {
                line.clear();
                match reader.read_until(b'\n', &mut line) {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {
                        let mut state = capture.lock();
                        state.text.push_str(&String::from_utf8_lossy(&line));
                        if !state.text.ends_with('\n') {
                            state.text.push('\n');
                        }
                        capture.grew.notify_all();
                    }
                }
            }
            capture.lock().closed = true;
            capture.grew.notify_all();
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, CaptureState> {
        self.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn text(&self) -> String {
        self.lock().text.clone()
    }

    fn is_closed(&self) -> bool {
        self.lock().closed
    }

    /// Line `index` (0-based), once it is whole; `None` at `deadline` or if the pipe closes first.
    fn line(&self, index: usize, deadline: Instant) -> Option<String> {
        self.wait_until(deadline, |text| text.lines().nth(index).map(str::to_owned))
    }

    /// The first line that satisfies `wanted`.
    fn find(&self, wanted: impl Fn(&str) -> bool, deadline: Instant) -> Option<String> {
        self.wait_until(deadline, |text| {
            text.lines().find(|line| wanted(line)).map(str::to_owned)
        })
    }

    fn wait_until(&self, deadline: Instant, found: impl Fn(&str) -> Option<String>) -> Option<String> {
        let mut state = self.lock();
        loop {
            // Only whole lines: every line pushed ends with '\n'.
            if let Some(hit) = found(&state.text) {
                return Some(hit);
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            if state.closed {
                return None;
            }
            state = self
                .grew
                .wait_timeout(state, left)
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .0;
        }
    }
}
