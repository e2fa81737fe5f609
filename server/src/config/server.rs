//! Where and how the server runs, apart from the study's design: its
//! address and database, rate limits and connection limits.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use secrecy::SecretString;
use serde::{Deserialize, Serialize};

use super::*;

/// Where and how the server runs (not part of the study's design).
#[derive(Debug, Clone)]
pub struct ServerSettings {
    pub addr: SocketAddr,
    /// The study's database: an SQLite file (its folder is created at
    /// start) or a PostgreSQL server.
    pub db: StudyDb,
    /// What `/static/*` serves: `None` (the default), the files of `static/`
    /// embedded in the binary when it was built (`http::static_files`), so the
    /// binary alone serves a study; a folder, that folder read from disk, for
    /// development (an edit shows without a rebuild).
    pub static_dir: Option<PathBuf>,
    /// `None`: a random token is generated at first start and stored.
    pub admin_token: Option<SecretString>,
    /// Every cookie gets the `Secure` attribute (the server is reached over HTTPS).
    pub secure_cookies: bool,
    /// Where participants reach the server (behind a reverse proxy): its path
    /// prefix is on every link, redirect and cookie, and `https` makes cookies
    /// `Secure`. `None`: the server's own address, no prefix.
    pub public_url: Option<PublicUrl>,
    /// Peers whose `Forwarded` / `X-Forwarded-For` names the client (`http::client`).
    pub trusted_proxies: TrustedProxies,
    /// Per client address, on the routes that create something or check the admin token.
    pub rate_limits: RateLimits,
    /// Timeouts and the bound on open connections (`connections`).
    pub connections: ConnectionLimits,
    /// Named researchers with tokens and roles, beside the admin token.
    pub researchers: Researchers,
}

impl ServerSettings {
    /// Whether cookies are `Secure`: `secure_cookies`, or a `public_url` of `https`.
    pub fn cookies_are_secure(&self) -> bool {
        self.secure_cookies || self.public_url.as_ref().is_some_and(PublicUrl::is_https)
    }

    /// The path prefix of every link, redirect and cookie: `""` without a `public_url`.
    pub fn path_prefix(&self) -> &str {
        self.public_url.as_ref().map_or("", PublicUrl::prefix)
    }
}

impl Default for ServerSettings {
    fn default() -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            db: StudyDb::File(PathBuf::from("data/study.db")),
            static_dir: None,
            admin_token: None,
            secure_cookies: false,
            public_url: None,
            trusted_proxies: TrustedProxies::default(),
            rate_limits: RateLimits::default(),
            connections: ConnectionLimits::default(),
            researchers: Researchers::default(),
        }
    }
}

/// Where a study is stored: the embedded SQLite file (the default, one
/// process), or a PostgreSQL database that several `sophie serve`
/// processes share. Written as a path or a `postgres://` URL (`--db`,
/// `SOPHIE_DB`, `db` in the study file's `[server]`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(try_from = "String")]
pub enum StudyDb {
    File(PathBuf),
    Postgres(PostgresUrl),
}

/// A `postgres://` or `postgresql://` connection URL. It may hold a
/// password, so it is shown (`Display`) with the password replaced.
#[derive(Clone, PartialEq, Eq)]
pub struct PostgresUrl(String);

impl PostgresUrl {
    /// The URL as given, password included: for the driver only.
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for PostgresUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // scheme://user:password@host/... -> scheme://user:***@host/...
        let (scheme, rest) = self.0.split_once("://").unwrap_or(("postgres", &self.0));
        match rest.split_once('@') {
            Some((user_info, host)) if user_info.contains(':') => {
                let user = user_info.split(':').next().unwrap_or_default();
                write!(f, "{scheme}://{user}:***@{host}")
            }
            _ => f.write_str(&self.0),
        }
    }
}

impl std::fmt::Debug for PostgresUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PostgresUrl({self})")
    }
}

impl StudyDb {
    /// Whether several server processes may serve this study at once.
    pub fn shared_by_processes(&self) -> bool {
        matches!(self, StudyDb::Postgres(_))
    }
}

impl std::str::FromStr for StudyDb {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let text = text.trim();
        if text.is_empty() {
            return Err("the study database is empty: give a file or a postgres:// URL".into());
        }
        let lower = text.to_ascii_lowercase();
        if lower.starts_with("postgres://") || lower.starts_with("postgresql://") {
            return Ok(StudyDb::Postgres(PostgresUrl(text.to_owned())));
        }
        if let Some((scheme, _)) = text.split_once("://") {
            return Err(format!(
                "`{scheme}://` is no database this server knows: give an SQLite file or a postgres:// URL"
            ));
        }
        Ok(StudyDb::File(PathBuf::from(text)))
    }
}

impl TryFrom<String> for StudyDb {
    type Error = String;
    fn try_from(text: String) -> Result<Self, Self::Error> {
        text.parse()
    }
}

impl From<PathBuf> for StudyDb {
    fn from(path: PathBuf) -> Self {
        StudyDb::File(path)
    }
}

impl std::fmt::Display for StudyDb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StudyDb::File(path) => write!(f, "{}", path.display()),
            StudyDb::Postgres(url) => url.fmt(f),
        }
    }
}

/// A token bucket per client address: `burst` requests at once, then one
/// more every `replenish_ms` milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateLimit {
    pub burst: u32,
    pub replenish_ms: u64,
}

impl RateLimit {
    pub const fn new(burst: u32, replenish_ms: u64) -> Self {
        RateLimit { burst, replenish_ms }
    }
}

/// The rate limits of the routes that create something, each group one
/// bucket per client address. The defaults are generous: a classroom behind
/// one address (NAT) all consenting at once stays under them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RateLimits {
    /// `false` turns every limit off (load tests).
    pub enabled: bool,
    /// `POST /consent` and `POST /api/sessions`, one bucket for both.
    pub consent: RateLimit,
    /// `POST /raffle` and `POST /api/raffle`.
    pub raffle: RateLimit,
    /// `POST /admin/login`: slows down guessing the admin token.
    pub admin_login: RateLimit,
}

impl Default for RateLimits {
    fn default() -> Self {
        Self {
            enabled: true,
            // 300 at once, then 5 a second.
            consent: RateLimit::new(300, 200),
            // 30 at once, then 1 a second.
            raffle: RateLimit::new(30, 1000),
            // 10 at once, then 1 every 6 seconds.
            admin_login: RateLimit::new(10, 6000),
        }
    }
}

impl RateLimits {
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        for (name, limit) in [
            ("consent", self.consent),
            ("raffle", self.raffle),
            ("admin_login", self.admin_login),
        ] {
            if limit.burst == 0 || limit.replenish_ms == 0 {
                return Err(ConfigError::Invalid(format!(
                    "server.rate_limits.{name}: burst and replenish_ms must be at least 1"
                )));
            }
        }
        Ok(())
    }
}

/// How long a client may take, and how many may be connected at once: a
/// slow or half-open client is cut instead of holding a connection forever.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConnectionLimits {
    /// From the accept (or the first byte of a later request on a kept-alive
    /// connection) to the end of the request's headers. 10 s: a browser sends
    /// its headers in one packet; only a slow-loris client needs longer.
    pub header_read_timeout_ms: u64,
    /// From the end of the headers to the end of the body, in all (not
    /// between bytes, so a body trickled a byte at a time is cut too); then a
    /// 408. 30 s: a batch is a few kB, the largest body 1 MiB (35 kB/s).
    pub request_body_timeout_ms: u64,
    /// How long a kept-alive connection may wait for its next request. 60 s:
    /// the game sends a batch every second; a browser that went away should
    /// not hold a connection for minutes.
    pub idle_timeout_ms: u64,
    /// Open connections at most; one more is answered with a 503 (JSON,
    /// `Retry-After`) and closed. 10,000: far above a class playing at once
    /// (a browser opens up to 6), well below what a small server can hold.
    /// The process's open-file limit (`ulimit -n`) must be higher, or the
    /// accept fails before the bound is reached.
    pub max_connections: u32,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        Self {
            header_read_timeout_ms: 10_000,
            request_body_timeout_ms: 30_000,
            idle_timeout_ms: 60_000,
            max_connections: 10_000,
        }
    }
}

impl ConnectionLimits {
    pub fn header_read_timeout(&self) -> Duration {
        Duration::from_millis(self.header_read_timeout_ms)
    }

    pub fn request_body_timeout(&self) -> Duration {
        Duration::from_millis(self.request_body_timeout_ms)
    }

    pub fn idle_timeout(&self) -> Duration {
        Duration::from_millis(self.idle_timeout_ms)
    }

    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        let all_positive = [
            self.header_read_timeout_ms,
            self.request_body_timeout_ms,
            self.idle_timeout_ms,
            u64::from(self.max_connections),
        ]
        .iter()
        .all(|&v| v > 0);
        if all_positive {
            Ok(())
        } else {
            Err(ConfigError::Invalid(
                "server.connections: every timeout and max_connections must be at least 1".into(),
            ))
        }
    }
}
