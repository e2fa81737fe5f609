//! Loading and layering: the defaults, then the study file (TOML), then
//! the `SOPHIE_` environment variables, then the command line's flags.

use std::net::SocketAddr;
use std::path::PathBuf;

use secrecy::SecretString;
use serde::Deserialize;
use shared::Condition;

use super::*;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read the study file {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("the study file {path} is not valid: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("environment variable {name}: {message}")]
    Env { name: String, message: String },
    #[error("invalid study configuration: {0}")]
    Invalid(String),
}

/// The `[server]` table of a study file.
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct ServerFile {
    pub(super) addr: Option<SocketAddr>,
    pub(super) db: Option<StudyDb>,
    pub(super) static_dir: Option<PathBuf>,
    pub(super) admin_token: Option<String>,
    pub(super) secure_cookies: Option<bool>,
    pub(super) public_url: Option<PublicUrl>,
    pub(super) trusted_proxies: Option<TrustedProxies>,
    pub(super) rate_limits: Option<RateLimits>,
    pub(super) connections: Option<ConnectionLimits>,
    pub(super) researchers: Option<Vec<ResearcherEntry>>,
}

/// What the command line gives (all optional: the layers below fill in).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub study: Option<PathBuf>,
    pub addr: Option<SocketAddr>,
    pub db: Option<StudyDb>,
    pub static_dir: Option<PathBuf>,
    pub admin_token: Option<SecretString>,
    pub secure_cookies: Option<bool>,
    pub public_url: Option<PublicUrl>,
    /// `None`: as the layers below say (an empty list given is `None` too).
    pub trusted_proxies: Option<TrustedProxies>,
    /// `Some(false)` turns the rate limits off.
    pub rate_limits: Option<bool>,
    /// `Some(true)`: the study is a rehearsal ([`StudyConfig::rehearsal`]).
    pub rehearsal: Option<bool>,
    pub header_read_timeout_ms: Option<u64>,
    pub request_body_timeout_ms: Option<u64>,
    pub idle_timeout_ms: Option<u64>,
    pub max_connections: Option<u32>,
}

impl Settings {
    /// Layers the defaults, the study file, the environment and the flags.
    pub fn load(
        flags: Overrides,
        env: impl IntoIterator<Item = (String, String)>,
    ) -> Result<Settings, ConfigError> {
        let env: Vec<(String, String)> = env
            .into_iter()
            .filter(|(k, _)| k.starts_with("SOPHIE_"))
            .collect();
        let env_study = env
            .iter()
            .find(|(k, _)| k == "SOPHIE_STUDY")
            .map(|(_, v)| PathBuf::from(v));
        let mut settings = match flags.study.clone().or(env_study) {
            Some(path) => {
                let text = std::fs::read_to_string(&path).map_err(|source| ConfigError::Read {
                    path: path.clone(),
                    source,
                })?;
                Settings::from_toml(&text).map_err(|message| ConfigError::Parse { path, message })?
            }
            None => Settings {
                server: ServerSettings::default(),
                study: StudyConfig::default(),
            },
        };
        for (name, value) in &env {
            settings
                .apply_env(name, value)
                .map_err(|message| ConfigError::Env {
                    name: name.clone(),
                    message,
                })?;
        }
        let server = &mut settings.server;
        if let Some(addr) = flags.addr {
            server.addr = addr;
        }
        if let Some(db) = flags.db {
            server.db = db;
        }
        if let Some(dir) = flags.static_dir {
            server.static_dir = Some(dir);
        }
        if let Some(token) = flags.admin_token {
            server.admin_token = Some(token);
        }
        if let Some(secure) = flags.secure_cookies {
            server.secure_cookies = secure;
        }
        if let Some(url) = flags.public_url {
            server.public_url = Some(url);
        }
        if let Some(proxies) = flags.trusted_proxies {
            server.trusted_proxies = proxies;
        }
        if let Some(enabled) = flags.rate_limits {
            server.rate_limits.enabled = enabled;
        }
        if let Some(rehearsal) = flags.rehearsal {
            settings.study.rehearsal = rehearsal;
        }
        let connections = &mut server.connections;
        if let Some(ms) = flags.header_read_timeout_ms {
            connections.header_read_timeout_ms = ms;
        }
        if let Some(ms) = flags.request_body_timeout_ms {
            connections.request_body_timeout_ms = ms;
        }
        if let Some(ms) = flags.idle_timeout_ms {
            connections.idle_timeout_ms = ms;
        }
        if let Some(n) = flags.max_connections {
            connections.max_connections = n;
        }
        settings.server.rate_limits.validate()?;
        settings.server.connections.validate()?;
        settings.study.validate()?;
        Ok(settings)
    }

    /// A study file: the study's fields at the top level, and a `[server]` table.
    pub fn from_toml(text: &str) -> Result<Settings, String> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let server_file: ServerFile = match table.remove("server") {
            Some(value) => value
                .try_into()
                .map_err(|e: toml::de::Error| format!("[server]: {e}"))?,
            None => ServerFile::default(),
        };
        let study: StudyConfig = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| e.to_string())?;
        let defaults = ServerSettings::default();
        Ok(Settings {
            server: ServerSettings {
                addr: server_file.addr.unwrap_or(defaults.addr),
                db: server_file.db.unwrap_or(defaults.db),
                static_dir: server_file.static_dir.or(defaults.static_dir),
                admin_token: server_file.admin_token.map(SecretString::from),
                secure_cookies: server_file.secure_cookies.unwrap_or(defaults.secure_cookies),
                public_url: server_file.public_url,
                trusted_proxies: server_file.trusted_proxies.unwrap_or_default(),
                rate_limits: server_file.rate_limits.unwrap_or(defaults.rate_limits),
                connections: server_file.connections.unwrap_or(defaults.connections),
                researchers: Researchers::parse(server_file.researchers.unwrap_or_default())
                    .map_err(|e| format!("[[server.researchers]]: {e}"))?,
            },
            study,
        })
    }

    fn apply_env(&mut self, name: &str, value: &str) -> Result<(), String> {
        fn parse<T: std::str::FromStr>(value: &str) -> Result<T, String>
        where
            T::Err: std::fmt::Display,
        {
            value.trim().parse().map_err(|e: T::Err| e.to_string())
        }
        fn boolean(value: &str) -> Result<bool, String> {
            match value.trim().to_ascii_lowercase().as_str() {
                "1" | "true" | "yes" | "on" => Ok(true),
                "0" | "false" | "no" | "off" => Ok(false),
                other => Err(format!("`{other}` is not true or false")),
            }
        }
        let study = &mut self.study;
        match name {
            "SOPHIE_STUDY" => {}
            "SOPHIE_ADDR" => self.server.addr = parse(value)?,
            "SOPHIE_DB" => self.server.db = parse(value)?,
            "SOPHIE_STATIC_DIR" => {
                // Empty: the embedded files, as when the variable is unset.
                self.server.static_dir = Some(PathBuf::from(value)).filter(|dir| !dir.as_os_str().is_empty())
            }
            "SOPHIE_ADMIN_TOKEN" => self.server.admin_token = Some(SecretString::from(value)),
            "SOPHIE_SECURE_COOKIES" => self.server.secure_cookies = boolean(value)?,
            "SOPHIE_PUBLIC_URL" => self.server.public_url = Some(parse(value)?),
            "SOPHIE_TRUSTED_PROXIES" => {
                self.server.trusted_proxies = TrustedProxies::parse_list(value).map_err(|e| e.to_string())?
            }
            "SOPHIE_RATE_LIMITS" => self.server.rate_limits.enabled = boolean(value)?,
            "SOPHIE_HEADER_READ_TIMEOUT_MS" => self.server.connections.header_read_timeout_ms = parse(value)?,
            "SOPHIE_REQUEST_BODY_TIMEOUT_MS" => {
                self.server.connections.request_body_timeout_ms = parse(value)?
            }
            "SOPHIE_IDLE_TIMEOUT_MS" => self.server.connections.idle_timeout_ms = parse(value)?,
            "SOPHIE_MAX_CONNECTIONS" => self.server.connections.max_connections = parse(value)?,
            "SOPHIE_TITLE" => study.title = value.to_owned(),
            "SOPHIE_DESCRIPTION" => study.description = value.to_owned(),
            "SOPHIE_VARIANT" => study.variant = parse(value)?,
            "SOPHIE_CONDITIONS" => {
                study.conditions = value
                    .split(',')
                    .map(|c| c.trim().parse::<Condition>().map_err(|e| e.to_string()))
                    .collect::<Result<_, _>>()?
            }
            "SOPHIE_ASSIGNMENT" => {
                study.assignment = match value.trim() {
                    "balanced" => AssignmentPolicy::Balanced,
                    "random" => AssignmentPolicy::Random,
                    other => return Err(format!("`{other}` is not balanced or random")),
                }
            }
            "SOPHIE_ASSIGNMENT_SEED" => study.assignment_seed = Some(parse(value)?),
            "SOPHIE_TARGET" => study.target = parse(value)?,
            "SOPHIE_OBJECT_REWARDS" => study.object_rewards = boolean(value)?,
            "SOPHIE_RAFFLE" => study.raffle.enabled = boolean(value)?,
            "SOPHIE_TICKETS_PER_ENTRY" => study.raffle.tickets_per_entry = parse(value)?,
            "SOPHIE_ABANDONED_AFTER_MINUTES" => study.abandoned_after_minutes = parse(value)?,
            "SOPHIE_REHEARSAL" => study.rehearsal = boolean(value)?,
            "SOPHIE_VERIFY_CHOICES" => study.verify_choices = boolean(value)?,
            // Other tools of the project may use their own SOPHIE_ variables.
            // Read by `cli::logging`, before the settings.
            "SOPHIE_LOG" | "SOPHIE_LOG_FORMAT" => {}
            other => tracing::debug!(variable = other, "ignoring an environment variable"),
        }
        Ok(())
    }
}
