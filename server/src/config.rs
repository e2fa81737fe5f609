//! The study's configuration: one typed struct, layered defaults -> TOML
//! study file (`--study FILE`) -> `SOPHIE_` environment variables -> flags.
//!
//! Everything a researcher may change about a study lives here (texts,
//! conditions, assignment, timing, raffle); the kitchen's own numbers live in
//! `shared::KitchenConfig`. Secrets are wrapped so that a `{:?}` never prints them.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use secrecy::SecretString;
use serde::{Deserialize, Serialize};
use shared::{Condition, SessionConfig, Variant};

use crate::locale::{Language, Texts, TextsError};
use crate::recruitment::{Arrival, ArrivalError, Recruitment};

mod bonus;
mod proxy;
pub mod questionnaire;
mod quotas;
mod researchers;
pub use bonus::{Amount, BonusRule};
pub use proxy::{ProxyRange, ProxyRangeError, PublicUrl, PublicUrlError, TrustedProxies};
pub use questionnaire::{ExternalQuestionnaire, Questionnaire};
pub use quotas::Targets;
pub use researchers::{ADMIN_TOKEN_NAME, Researcher, ResearcherEntry, Researchers, Role, token_sha256};

/// Everything the server needs to start.
#[derive(Debug, Clone)]
pub struct Settings {
    pub server: ServerSettings,
    pub study: StudyConfig,
}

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
    fn validate(&self) -> Result<(), ConfigError> {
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

    fn validate(&self) -> Result<(), ConfigError> {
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

/// How participants are spread over the conditions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AssignmentPolicy {
    /// To a condition with the fewest finished or active sessions, ties at random.
    #[default]
    Balanced,
    /// Uniformly at random.
    Random,
}

impl AssignmentPolicy {
    pub fn name(self) -> &'static str {
        match self {
            AssignmentPolicy::Balanced => "balanced",
            AssignmentPolicy::Random => "random",
        }
    }
}

impl std::fmt::Display for AssignmentPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl AssignmentPolicy {
    /// The policy of this name, if any.
    pub fn parse(text: &str) -> Option<AssignmentPolicy> {
        [AssignmentPolicy::Balanced, AssignmentPolicy::Random]
            .into_iter()
            .find(|p| p.name() == text)
    }
}

crate::text::from_str_by!(
    AssignmentPolicy,
    "an assignment policy (balanced or random)",
    AssignmentPolicy::parse
);

/// The client's timing, in milliseconds (all timing lives in the client).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Timing {
    /// The animation of one action.
    pub action_ms: u32,
    /// The wait for feedback after an action.
    pub reward_window_ms: u32,
    /// The guidance learners' wait for guidance before they act.
    pub guidance_wait_ms: u32,
    /// The gaze-guide learner's gaze per object.
    pub gaze_ms_per_object: u32,
    /// How often the client sends its log.
    pub batch_interval_ms: u32,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            action_ms: 800,
            reward_window_ms: 1000,
            guidance_wait_ms: 1500,
            gaze_ms_per_object: 1000,
            batch_interval_ms: 1000,
        }
    }
}

/// The optional raffle that compensates participants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RaffleConfig {
    pub enabled: bool,
    pub tickets_per_entry: u32,
}

impl Default for RaffleConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            tickets_per_entry: 3,
        }
    }
}

/// One section of the consent form.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsentSection {
    pub heading: String,
    /// Paragraphs are separated by blank lines.
    pub body: String,
}

/// One seven-point statement of the questionnaire.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurveyItem {
    /// A short machine name of what the item asks about (for the codebook).
    pub topic: String,
    pub text: String,
}

/// The largest logo a study may show: it is on every page.
pub const LOGO_LIMIT: usize = 512 * 1024;

/// The content type of a logo file, by its extension.
pub fn logo_type(path: &std::path::Path) -> Option<&'static str> {
    let extension = path.extension()?.to_str()?.to_ascii_lowercase();
    Some(match extension.as_str() {
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "svg" => "image/svg+xml",
        "webp" => "image/webp",
        "gif" => "image/gif",
        _ => return None,
    })
}

/// The number of questionnaire items; the exports have `q1`..`q18`.
pub use shared::api::SURVEY_ITEMS;

/// The design of one study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    pub title: String,
    /// Empty: the catalogue's `study-description`, in the page's language.
    pub description: String,
    /// The languages participants may see, the default first (shipped
    /// ones: `crate::locale::SHIPPED`).
    pub languages: Vec<String>,
    /// Per language, the study's own text of any catalogue message (by id).
    pub texts: BTreeMap<String, BTreeMap<String, String>>,
    /// An image beside the study's name on every page (PNG, JPEG, SVG,
    /// WebP or GIF; at most [`LOGO_LIMIT`] bytes), read at start.
    pub logo: Option<PathBuf>,
    pub variant: Variant,
    /// The enabled conditions.
    pub conditions: Vec<Condition>,
    pub assignment: AssignmentPolicy,
    /// Seeds the assignment draws (reproducible assignment sequences, e.g.
    /// for a pilot or a test); `None` draws from the operating system.
    pub assignment_seed: Option<u64>,
    /// Completed participants (surveyed) needed.
    pub target: u32,
    /// Refuse new consents once `target` participants completed.
    pub close_at_target: bool,
    /// `[targets]`: a cap per condition (`quotas`); when every condition
    /// is full, consents are refused as when the study is complete.
    pub targets: Targets,
    pub timing: Timing,
    /// Whether a reward may name an object.
    pub object_rewards: bool,
    pub raffle: RaffleConfig,
    /// Who to contact about the study (shown in the consent form); empty:
    /// the catalogue's `study-contact`.
    pub contact: String,
    /// Empty: the catalogue's consent form, in the page's language.
    pub consent: Vec<ConsentSection>,
    /// Exactly [`SURVEY_ITEMS`] statements.
    pub survey: Vec<SurveyItem>,
    /// `[questionnaire]`: the researcher's own questionnaire in place of
    /// `survey` and the comment ([`StudyConfig::questionnaire`]).
    pub questionnaire: Option<Questionnaire>,
    /// Where a participant goes after the questionnaire (and the raffle),
    /// instead of the thanks page or the platform's completion.
    pub external_questionnaire: Option<ExternalQuestionnaire>,
    /// A session not seen for this long, and not finished, is abandoned: it
    /// stops counting for the balance.
    pub abandoned_after_minutes: u32,
    /// A session seen within this many minutes is shown as active now.
    pub active_within_minutes: u32,
    /// A rehearsal accepts event times ahead of the server's clock, so that
    /// simulated participants can play faster than real time; its admin
    /// page, codebook and analysis say so. A real study never does.
    pub rehearsal: bool,
    /// Whether each batch is replayed with the session's own agent, so that
    /// every choice must be the agent's. Only a rehearsal may turn it off
    /// (to measure what it costs); a real study always verifies.
    pub verify_choices: bool,
    /// A pilot: every session it creates is marked `pilot` for good, and
    /// the analysis leaves pilot sessions out unless asked to include them.
    pub pilot: bool,
    pub limits: SessionLimits,
    /// How participants arrive (an anonymous link, or a platform that pays
    /// them) and where each is sent back to.
    pub recruitment: Recruitment,
    /// The code book of the researcher's annotations of sessions.
    pub annotations: AnnotationsConfig,
    /// `[bonus]`: how a completed participant's test score becomes a
    /// bonus (`participants.csv`, `bonuses.csv`); `None`: no bonus.
    pub bonus: Option<BonusRule>,
}

/// `[annotations]`: the codes a researcher may mark a session's moments with.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnnotationsConfig {
    pub codes: Vec<AnnotationCode>,
}

/// One code of the code book.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnnotationCode {
    pub code: String,
    #[serde(default)]
    pub description: String,
}

/// The longest code, in characters.
pub const CODE_LIMIT: usize = 60;

fn code(code: &str, description: &str) -> AnnotationCode {
    AnnotationCode {
        code: code.to_owned(),
        description: description.to_owned(),
    }
}

/// The source study's findings about how people teach, as codes.
impl Default for AnnotationsConfig {
    fn default() -> Self {
        Self {
            codes: vec![
                code(
                    "reward as guidance",
                    "A reward about an object, meant to point the agent to it rather than to judge its last action.",
                ),
                code(
                    "anticipatory reward",
                    "A reward for an action the agent has not yet taken.",
                ),
                code("positive bias", "Markedly more positive than negative messages."),
                code("fading reward", "Rewards stop as the agent improves."),
            ],
        }
    }
}

impl AnnotationsConfig {
    /// Each code not empty, at most [`CODE_LIMIT`] characters, without white
    /// space around it, and listed once.
    fn validate(&self) -> Result<(), String> {
        for (i, entry) in self.codes.iter().enumerate() {
            let c = &entry.code;
            if c.trim().is_empty() {
                return Err(format!("annotations.codes: code {} is empty", i + 1));
            }
            if c.trim() != c {
                return Err(format!(
                    "annotations.codes: code `{c}` begins or ends with white space"
                ));
            }
            if c.chars().count() > CODE_LIMIT {
                return Err(format!(
                    "annotations.codes: code `{c}` is longer than {CODE_LIMIT} characters"
                ));
            }
            if self.codes[..i].iter().any(|e| e.code == *c) {
                return Err(format!("annotations.codes: code `{c}` is listed twice"));
            }
        }
        Ok(())
    }

    /// The entry of `code`, if the code book has it.
    pub fn get(&self, code: &str) -> Option<&AnnotationCode> {
        self.codes.iter().find(|e| e.code == code)
    }
}

/// What one session may send. The defaults are far above what an honest
/// session produces (`docs/verification.md` gives the measured largest);
/// they bound what a script can make the server store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SessionLimits {
    /// Events a session stores at most.
    pub events_per_session: u32,
    /// Events in one batch at most.
    pub events_per_batch: u32,
    /// Bytes of one batch's body at most.
    pub batch_bytes: u32,
    /// Batches of one session at once, then one more every `batch_replenish_ms`.
    pub batch_burst: u32,
    pub batch_replenish_ms: u64,
    /// How far a session's latest `t_ms` may run ahead of the time the
    /// server's clock has seen pass since the session was created.
    pub clock_slack_ms: u64,
}

impl Default for SessionLimits {
    fn default() -> Self {
        Self {
            events_per_session: 200_000,
            events_per_batch: 2_000,
            batch_bytes: 512 * 1024,
            // 60 at once, then 10 a second: the game sends about one a second.
            batch_burst: 60,
            batch_replenish_ms: 100,
            clock_slack_ms: 10_000,
        }
    }
}

impl Default for StudyConfig {
    fn default() -> Self {
        Self {
            title: "Sophie's Kitchen".to_owned(),
            description: String::new(),
            languages: vec![Language::En.tag().to_owned()],
            texts: BTreeMap::new(),
            logo: None,
            variant: Variant::Online,
            conditions: Condition::ALL.to_vec(),
            assignment: AssignmentPolicy::Balanced,
            assignment_seed: None,
            target: 80,
            close_at_target: true,
            targets: Targets::default(),
            timing: Timing::default(),
            object_rewards: false,
            raffle: RaffleConfig::default(),
            contact: String::new(),
            consent: Vec::new(),
            survey: default_survey(),
            questionnaire: None,
            external_questionnaire: None,
            abandoned_after_minutes: 30,
            active_within_minutes: 5,
            rehearsal: false,
            verify_choices: true,
            pilot: false,
            limits: SessionLimits::default(),
            recruitment: Recruitment::Link,
            annotations: AnnotationsConfig::default(),
            bonus: None,
        }
    }
}

/// A configuration that cannot run a study.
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
struct ServerFile {
    addr: Option<SocketAddr>,
    db: Option<StudyDb>,
    static_dir: Option<PathBuf>,
    admin_token: Option<String>,
    secure_cookies: Option<bool>,
    public_url: Option<PublicUrl>,
    trusted_proxies: Option<TrustedProxies>,
    rate_limits: Option<RateLimits>,
    connections: Option<ConnectionLimits>,
    researchers: Option<Vec<ResearcherEntry>>,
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

impl StudyConfig {
    /// Refuses a configuration that cannot run a study.
    /// The study's texts: the shipped catalogues of its `languages` with its `texts`.
    pub fn texts(&self) -> Result<Texts, TextsError> {
        Texts::new(&self.languages, &self.texts)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |m: String| Err(ConfigError::Invalid(m));
        if self.conditions.is_empty() {
            return invalid("at least one condition must be enabled".into());
        }
        for (i, c) in self.conditions.iter().enumerate() {
            if self.conditions[..i].contains(c) {
                return invalid(format!("condition `{c}` is listed twice"));
            }
        }
        if self.target == 0 {
            return invalid("target must be at least 1".into());
        }
        self.targets
            .validate(&self.conditions)
            .map_err(ConfigError::Invalid)?;
        if self.survey.len() != SURVEY_ITEMS {
            return invalid(format!(
                "the survey has {} items; it must have exactly {SURVEY_ITEMS}",
                self.survey.len()
            ));
        }
        if let Err(e) = self.texts() {
            return invalid(e.to_string());
        }
        if let Some(logo) = &self.logo
            && logo_type(logo).is_none()
        {
            return invalid(format!(
                "logo {}: not an image this server sends (.png, .jpg, .jpeg, .svg, .webp, .gif)",
                logo.display()
            ));
        }
        if let Some(questionnaire) = &self.questionnaire {
            if self.survey != default_survey() {
                return invalid(
                    "give either [[survey]] (the 18 statements) or [questionnaire], not both".into(),
                );
            }
            questionnaire.validate().map_err(ConfigError::Invalid)?;
        }
        if self.raffle.enabled && self.raffle.tickets_per_entry == 0 {
            return invalid("raffle.tickets_per_entry must be at least 1".into());
        }
        let t = self.timing;
        if [t.action_ms, t.reward_window_ms, t.batch_interval_ms].contains(&0) {
            return invalid(
                "timing.action_ms, reward_window_ms and batch_interval_ms must be positive".into(),
            );
        }
        if self.abandoned_after_minutes == 0 {
            return invalid("abandoned_after_minutes must be at least 1".into());
        }
        self.recruitment.validate().map_err(ConfigError::Invalid)?;
        self.annotations.validate().map_err(ConfigError::Invalid)?;
        if !self.verify_choices && !self.rehearsal {
            return invalid("verify_choices = false is only for a rehearsal (rehearsal = true)".into());
        }
        let l = self.limits;
        if [
            l.events_per_session,
            l.events_per_batch,
            l.batch_bytes,
            l.batch_burst,
        ]
        .contains(&0)
            || l.batch_replenish_ms == 0
        {
            return invalid(
                "limits.events_per_session, events_per_batch, batch_bytes, batch_burst and batch_replenish_ms must be at least 1"
                    .into(),
            );
        }
        Ok(())
    }

    /// Who arrives with these parameters (a study URL's query, a consent
    /// form's fields). A rehearsal of a platform's study also takes
    /// participants with none of the platform's ids (`sophie simulate
    /// --into`'s bots, a researcher trying the flow), as anonymous ones.
    pub fn arrival<'a>(&self, get: impl Fn(&str) -> Option<&'a str>) -> Result<Arrival, ArrivalError> {
        let none_given = self
            .recruitment
            .parameter_names()
            .iter()
            .all(|name| get(name).is_none());
        if self.rehearsal && none_given {
            return Ok(Arrival::Anonymous);
        }
        self.recruitment.arrival(get)
    }

    /// The questionnaire participants answer: the study file's
    /// `[questionnaire]`, or the source's 18 statements and the comment.
    pub fn questionnaire(&self) -> std::borrow::Cow<'_, Questionnaire> {
        match &self.questionnaire {
            Some(q) => std::borrow::Cow::Borrowed(q),
            None => std::borrow::Cow::Owned(Questionnaire::default_of(
                self.survey.iter().map(|item| item.text.as_str()),
            )),
        }
    }

    /// What the game of a session with this seed runs on (`data-config` and
    /// the `config` of the API).
    pub fn session_config(&self, seed: u64) -> SessionConfig {
        let t = self.timing;
        SessionConfig {
            seed,
            action_ms: t.action_ms,
            reward_window_ms: t.reward_window_ms,
            guidance_wait_ms: t.guidance_wait_ms,
            gaze_ms_per_object: t.gaze_ms_per_object,
            object_rewards: self.object_rewards,
            batch_interval_ms: t.batch_interval_ms,
        }
    }
}

/// The source questionnaire's 18 topics, in its order.
pub const SOURCE_TOPICS: [&str; SURVEY_ITEMS] = [
    "enjoyment",
    "play_again",
    "interface_clarity",
    "interface_responsiveness",
    "character_responsiveness",
    "understood_intentions",
    "improvement",
    "useless_actions",
    "understood_doing",
    "understood_goals",
    "understood_errors",
    "told_undecided",
    "teacher_effect",
    "understood_direction",
    "investment_paid_off",
    "reward_aboutness",
    "needed_less",
    "ml_experience",
];

/// The catalogue's id of a source statement (`server/locales/<language>/survey.ftl`).
pub fn statement_id(topic: &str) -> String {
    format!("survey-statement-{topic}")
}

/// Our wording of the source questionnaire's 18 topics, in its order: the
/// English catalogue's, which is what the study stores and analyses (a
/// page in another language shows the same statements in it).
pub fn default_survey() -> Vec<SurveyItem> {
    let texts = Texts::shipped();
    SOURCE_TOPICS
        .iter()
        .map(|topic| SurveyItem {
            topic: (*topic).to_owned(),
            text: texts.message(Language::En, &statement_id(topic), &[]),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use secrecy::ExposeSecret;

    fn env(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn the_defaults_are_a_valid_study() {
        let s = Settings::load(Overrides::default(), Vec::new()).unwrap();
        assert_eq!(s.server.addr.to_string(), "127.0.0.1:8080");
        assert_eq!(s.study.conditions.len(), 4);
        assert_eq!(s.study.survey.len(), SURVEY_ITEMS);
        assert_eq!(s.study.raffle.tickets_per_entry, 3);
        assert!(s.server.admin_token.is_none(), "no built-in admin token");
    }

    #[test]
    fn a_study_file_sets_only_what_it_names() {
        let s = Settings::from_toml(
            "title = \"Pilot\"\nassignment = \"random\"\n[timing]\naction_ms = 500\n[server]\naddr = \"127.0.0.1:9000\"\n",
        )
        .unwrap();
        assert_eq!(s.study.title, "Pilot");
        assert_eq!(s.study.assignment, AssignmentPolicy::Random);
        assert_eq!(s.study.timing.action_ms, 500);
        assert_eq!(s.study.timing.guidance_wait_ms, 1500);
        assert_eq!(s.server.addr.port(), 9000);
        assert!(Settings::from_toml("titel = \"typo\"").is_err());
    }

    #[test]
    fn flags_win_over_the_environment_which_wins_over_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("study.toml");
        std::fs::write(&file, "target = 10\n[server]\ndb = \"file.db\"\n").unwrap();
        let flags = Overrides {
            study: Some(file),
            db: Some(PathBuf::from("flag.db").into()),
            ..Default::default()
        };
        let s = Settings::load(
            flags,
            env(&[
                ("SOPHIE_DB", "env.db"),
                ("SOPHIE_TARGET", "20"),
                ("SOPHIE_ADMIN_TOKEN", "s3cret"),
            ]),
        )
        .unwrap();
        assert_eq!(s.server.db, StudyDb::File(PathBuf::from("flag.db")));
        assert_eq!(s.study.target, 20);
        assert_eq!(s.server.admin_token.as_ref().unwrap().expose_secret(), "s3cret");
    }

    #[test]
    fn the_static_files_are_the_embedded_ones_unless_a_folder_is_named() {
        let defaults = Settings::load(Overrides::default(), Vec::new()).unwrap();
        assert_eq!(defaults.server.static_dir, None);
        let from_file = Settings::from_toml("[server]\nstatic_dir = \"file-static\"\n").unwrap();
        assert_eq!(from_file.server.static_dir, Some(PathBuf::from("file-static")));
        let from_env =
            Settings::load(Overrides::default(), env(&[("SOPHIE_STATIC_DIR", "env-static")])).unwrap();
        assert_eq!(from_env.server.static_dir, Some(PathBuf::from("env-static")));
        let emptied = Settings::load(Overrides::default(), env(&[("SOPHIE_STATIC_DIR", "")])).unwrap();
        assert_eq!(emptied.server.static_dir, None);
        let flags = Overrides {
            static_dir: Some(PathBuf::from("flag-static")),
            ..Default::default()
        };
        let from_flag = Settings::load(flags, env(&[("SOPHIE_STATIC_DIR", "env-static")])).unwrap();
        assert_eq!(from_flag.server.static_dir, Some(PathBuf::from("flag-static")));
    }

    #[test]
    fn a_study_database_is_a_file_or_a_postgres_url_and_its_password_is_never_shown() {
        assert_eq!("data/x.db".parse(), Ok(StudyDb::File(PathBuf::from("data/x.db"))));
        let db: StudyDb = "postgres://sophie:hunter2@db.lab:5432/study".parse().unwrap();
        assert!(db.shared_by_processes());
        assert_eq!(db.to_string(), "postgres://sophie:***@db.lab:5432/study");
        assert!(!format!("{db:?}").contains("hunter2"));
        let StudyDb::Postgres(url) = &db else {
            panic!("{db:?}")
        };
        assert_eq!(url.expose(), "postgres://sophie:hunter2@db.lab:5432/study");
        let plain: StudyDb = "postgresql:///study?host=/run/pg".parse().unwrap();
        assert_eq!(plain.to_string(), "postgresql:///study?host=/run/pg");
        let wrong = "mysql://x/y".parse::<StudyDb>().unwrap_err();
        assert!(wrong.contains("mysql://"), "{wrong}");
        assert!("  ".parse::<StudyDb>().is_err());
        let from_env = Settings::load(Overrides::default(), env(&[("SOPHIE_DB", "postgres://h/s")])).unwrap();
        assert!(from_env.server.db.shared_by_processes());
    }

    #[test]
    fn the_example_study_file_is_the_defaults() {
        let s = Settings::from_toml(include_str!("../study.example.toml")).unwrap();
        assert_eq!(s.study, StudyConfig::default());
        assert_eq!(s.server.addr, ServerSettings::default().addr);
        assert_eq!(s.server.db, ServerSettings::default().db);
        assert_eq!(s.server.static_dir, ServerSettings::default().static_dir);
        assert_eq!(s.server.secure_cookies, ServerSettings::default().secure_cookies);
        assert_eq!(s.server.rate_limits, RateLimits::default());
        assert_eq!(s.server.connections, ConnectionLimits::default());
    }

    #[test]
    fn secure_cookies_come_from_the_file_the_environment_or_the_flag() {
        let load = |env_pairs: &[(&str, &str)], flag: Option<bool>| {
            let flags = Overrides {
                secure_cookies: flag,
                ..Default::default()
            };
            Settings::load(flags, env(env_pairs))
                .unwrap()
                .server
                .secure_cookies
        };
        assert!(!load(&[], None), "off by default");
        assert!(load(&[("SOPHIE_SECURE_COOKIES", "true")], None));
        assert!(load(&[], Some(true)));
        assert!(!load(&[("SOPHIE_SECURE_COOKIES", "yes")], Some(false)));
        let file = Settings::from_toml("[server]\nsecure_cookies = true\n").unwrap();
        assert!(file.server.secure_cookies);
    }

    #[test]
    fn rate_limits_are_set_per_group_and_can_be_turned_off() {
        let s = Settings::from_toml(
            "[server.rate_limits]\nenabled = false\n[server.rate_limits.raffle]\nburst = 5\nreplenish_ms = 100\n",
        )
        .unwrap();
        let limits = s.server.rate_limits;
        assert!(!limits.enabled);
        assert_eq!(limits.raffle, RateLimit::new(5, 100));
        assert_eq!(limits.consent, RateLimits::default().consent);
        let off = Settings::load(Overrides::default(), env(&[("SOPHIE_RATE_LIMITS", "off")])).unwrap();
        assert!(!off.server.rate_limits.enabled);
        let flags = Overrides {
            rate_limits: Some(false),
            ..Default::default()
        };
        assert!(
            !Settings::load(flags, Vec::new())
                .unwrap()
                .server
                .rate_limits
                .enabled
        );
    }

    #[test]
    fn a_rate_limit_without_a_burst_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("study.toml");
        std::fs::write(
            &file,
            "[server.rate_limits.consent]\nburst = 0\nreplenish_ms = 10\n",
        )
        .unwrap();
        let flags = Overrides {
            study: Some(file),
            ..Default::default()
        };
        let err = Settings::load(flags, Vec::new()).unwrap_err();
        assert!(err.to_string().contains("consent"), "{err}");
    }

    #[test]
    fn connection_limits_come_from_the_file_the_environment_or_the_flags() {
        let file = Settings::from_toml("[server.connections]\nidle_timeout_ms = 5000\n").unwrap();
        assert_eq!(file.server.connections.idle_timeout_ms, 5000);
        assert_eq!(file.server.connections.max_connections, 10_000);
        let flags = Overrides {
            max_connections: Some(7),
            ..Default::default()
        };
        let s = Settings::load(
            flags,
            env(&[
                ("SOPHIE_HEADER_READ_TIMEOUT_MS", "250"),
                ("SOPHIE_MAX_CONNECTIONS", "9"),
            ]),
        )
        .unwrap();
        assert_eq!(
            s.server.connections.header_read_timeout(),
            Duration::from_millis(250)
        );
        assert_eq!(s.server.connections.max_connections, 7, "the flag wins");
        let zero = Settings::load(Overrides::default(), env(&[("SOPHIE_IDLE_TIMEOUT_MS", "0")]));
        assert!(zero.unwrap_err().to_string().contains("server.connections"));
    }

    #[test]
    fn the_admin_token_never_prints() {
        let s = Settings::load(Overrides::default(), env(&[("SOPHIE_ADMIN_TOKEN", "s3cret")])).unwrap();
        assert!(!format!("{s:?}").contains("s3cret"));
    }

    #[test]
    fn a_bad_code_book_is_refused_with_the_code_named() {
        let s =
            Settings::from_toml("[annotations]\ncodes = [{ code = \"echo\", description = \"Repeats.\" }]\n")
                .unwrap();
        assert_eq!(s.study.annotations.codes.len(), 1);
        assert!(s.study.validate().is_ok());
        assert_eq!(StudyConfig::default().annotations.codes.len(), 4);
        for (codes, says) in [
            ("[{ code = \"\" }]", "empty"),
            ("[{ code = \" echo\" }]", "white space"),
            (
                &format!("[{{ code = \"{}\" }}]", "x".repeat(61))[..],
                "longer than 60",
            ),
            ("[{ code = \"echo\" }, { code = \"echo\" }]", "twice"),
        ] {
            let s = Settings::from_toml(&format!("[annotations]\ncodes = {codes}\n")).unwrap();
            let err = s.study.validate().unwrap_err().to_string();
            assert!(
                err.contains("annotations.codes") && err.contains(says),
                "{codes}: {err}"
            );
        }
    }

    #[test]
    fn a_survey_without_eighteen_items_is_refused() {
        let mut study = StudyConfig::default();
        study.survey.pop();
        assert!(study.validate().is_err());
    }

    #[test]
    fn an_unknown_condition_in_the_environment_is_refused() {
        let err = Settings::load(
            Overrides::default(),
            env(&[("SOPHIE_CONDITIONS", "baseline,dance")]),
        )
        .unwrap_err();
        assert!(err.to_string().contains("dance"), "{err}");
    }

    /// Every key of a study file, as `(path, name, is_table)`: the study's from
    /// its defaults (every optional value set, each platform of
    /// `[recruitment]` once), the server's from `ServerFile`.
    fn every_study_file_key() -> std::collections::BTreeSet<(String, String, bool)> {
        use crate::recruitment::{CompletionCodes, MturkSettings, PoolSettings, ProlificSettings};
        fn walk(
            prefix: &str,
            table: &toml::Table,
            out: &mut std::collections::BTreeSet<(String, String, bool)>,
        ) {
            for (name, value) in table {
                let path = if prefix.is_empty() {
                    name.clone()
                } else {
                    format!("{prefix}.{name}")
                };
                match value {
                    toml::Value::Table(inner) => {
                        out.insert((path.clone(), name.clone(), true));
                        walk(&path, inner, out);
                    }
                    toml::Value::Array(items)
                        if items.iter().all(toml::Value::is_table) && !items.is_empty() =>
                    {
                        out.insert((path.clone(), name.clone(), true));
                        for item in items {
                            walk(&path, item.as_table().expect("a table"), out);
                        }
                    }
                    _ => {
                        out.insert((path, name.clone(), false));
                    }
                }
            }
        }
        let codes = CompletionCodes {
            completed: "C1".into(),
            no_consent: Some("C2".into()),
            withdrew: Some("C3".into()),
            already_took_part: Some("C4".into()),
            unsupported_browser: Some("C5".into()),
        };
        let platforms = [
            Recruitment::Link,
            Recruitment::Prolific(ProlificSettings { codes: codes.clone() }),
            Recruitment::Mturk(MturkSettings {
                codes: codes.clone(),
                submit_to: vec!["https://www.mturk.com".into()],
            }),
            Recruitment::Pool(PoolSettings {
                name: "the SONA system".into(),
                redirect: "https://pool.example.org/?id={label}&code={code}".into(),
                codes,
            }),
        ];
        let mut keys = std::collections::BTreeSet::new();
        for recruitment in platforms {
            let study = StudyConfig {
                assignment_seed: Some(1),
                recruitment,
                bonus: Some(
                    toml::from_str("currency = \"USD\"\nbase = 5.0\nper_point = 0.1\nmax = 10.0").unwrap(),
                ),
                questionnaire: Some(toml::from_str(questionnaire::tests::EVERY_KIND).unwrap()),
                external_questionnaire: Some(
                    "https://x.qualtrics.com/jfe/form/SV_1?session={session}&pid={participant}"
                        .to_owned()
                        .try_into()
                        .unwrap(),
                ),
                ..StudyConfig::default()
            };
            let table = toml::Table::try_from(&study).expect("the study serialises to TOML");
            walk("", &table, &mut keys);
        }
        // `ServerFile` is read only, so its keys are listed here; the
        // destructuring stops compiling when a field is added or renamed.
        let ServerFile {
            addr: _,
            db: _,
            static_dir: _,
            admin_token: _,
            secure_cookies: _,
            public_url: _,
            trusted_proxies: _,
            rate_limits: _,
            connections: _,
            researchers: _,
        } = ServerFile::default();
        let server_keys = [
            ("addr", "\"127.0.0.1:8080\""),
            ("db", "\"data/study.db\""),
            ("static_dir", "\"static\""),
            ("admin_token", "\"t\""),
            ("secure_cookies", "false"),
            ("public_url", "\"https://study.example.org/kitchen\""),
            ("trusted_proxies", "[\"127.0.0.1\"]"),
        ];
        let mut server: toml::Table = toml::from_str(
            &server_keys
                .iter()
                .map(|(key, value)| format!("{key} = {value}\n"))
                .collect::<String>(),
        )
        .unwrap();
        server.insert(
            "rate_limits".into(),
            toml::Value::try_from(RateLimits::default()).unwrap(),
        );
        server.insert(
            "connections".into(),
            toml::Value::try_from(ConnectionLimits::default()).unwrap(),
        );
        let researcher = ResearcherEntry {
            name: "ada".into(),
            role: Role::Viewer,
            token_sha256: "0".repeat(64),
        };
        server.insert(
            "researchers".into(),
            toml::Value::try_from(vec![researcher]).unwrap(),
        );
        let mut file = toml::Table::new();
        file.insert("server".into(), toml::Value::Table(server));
        Settings::from_toml(&toml::to_string(&file).unwrap())
            .expect("every listed server key is one the file accepts");
        walk("", &file, &mut keys);
        keys
    }

    #[test]
    fn the_study_file_holds_researchers_by_hash_and_a_bad_one_stops_the_start() {
        let hash = token_sha256("t");
        let file =
            format!("[[server.researchers]]\nname = \"ada\"\nrole = \"admin\"\ntoken_sha256 = \"{hash}\"\n");
        let settings = Settings::from_toml(&file).unwrap();
        let ada = settings.server.researchers.holding("t").unwrap();
        assert_eq!((ada.name(), ada.role()), ("ada", Role::Admin));
        let twice = format!("{file}{file}");
        let message = Settings::from_toml(&twice).unwrap_err();
        assert!(
            message.contains("[[server.researchers]]") && message.contains("twice"),
            "{message}"
        );
        let plain = file.replace(&hash, "t");
        assert!(Settings::from_toml(&plain).unwrap_err().contains("SHA-256"));
        let no_role = file.replace("role = \"admin\"\n", "role = \"owner\"\n");
        assert!(Settings::from_toml(&no_role).is_err());
    }

    #[test]
    fn the_study_file_reference_names_every_key_and_environment_variable() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/study-file.md");
        let doc = std::fs::read_to_string(path).unwrap();
        let keys = every_study_file_key();
        for (path, name) in [
            ("recruitment.platform", "platform"),
            ("recruitment.codes.completed", "completed"),
            ("recruitment.submit_to", "submit_to"),
            ("recruitment.redirect", "redirect"),
            ("server.rate_limits.consent.burst", "burst"),
        ] {
            assert!(
                keys.contains(&(path.into(), name.into(), false)),
                "the walk found {path}: {keys:?}"
            );
        }
        let mut missing: Vec<String> = keys
            .iter()
            .filter(|(path, name, table)| {
                let named = doc.contains(&format!("`{name}`"));
                let headed = *table
                    && (doc.contains(&format!("`[{path}]`")) || doc.contains(&format!("`[[{path}]]`")));
                !named && !headed
            })
            .map(|(path, _, _)| path.clone())
            .collect();
        // Every environment variable that `apply_env` reads.
        let source = include_str!("config.rs");
        let source = &source[..source.find("#[cfg(test)]").unwrap()];
        for piece in source.split('"').skip(1).step_by(2) {
            if piece.starts_with("SOPHIE_")
                && piece.len() > "SOPHIE_".len()
                && piece.chars().all(|c| c.is_ascii_uppercase() || c == '_')
                && !doc.contains(&format!("`{piece}`"))
            {
                missing.push(piece.to_owned());
            }
        }
        missing.dedup();
        assert!(
            missing.is_empty(),
            "docs/study-file.md does not name (as `key` in backticks) these keys of the study file: {missing:?}"
        );
    }

    fn load(file: &str, env: &[(&str, &str)], flags: Overrides) -> Result<Settings, ConfigError> {
        let dir = tempfile::tempdir().unwrap();
        let study = dir.path().join("study.toml");
        std::fs::write(&study, file).unwrap();
        let flags = Overrides {
            study: Some(study),
            ..flags
        };
        let env = env.iter().map(|(k, v)| (k.to_string(), v.to_string()));
        Settings::load(flags, env)
    }

    #[test]
    fn the_public_url_and_the_proxies_come_from_the_file_the_environment_or_the_flags() {
        let file = "[server]\npublic_url = \"https://a.example/x\"\ntrusted_proxies = [\"10.0.0.0/8\"]\n";
        let from_file = load(file, &[], Default::default()).unwrap().server;
        assert_eq!(from_file.path_prefix(), "/x");
        assert!(from_file.cookies_are_secure(), "https");
        assert!(from_file.trusted_proxies.contains("10.1.1.1".parse().unwrap()));

        let env = [
            ("SOPHIE_PUBLIC_URL", "http://b.example/y/"),
            ("SOPHIE_TRUSTED_PROXIES", "127.0.0.1,::1"),
        ];
        let from_env = load(file, &env, Default::default()).unwrap().server;
        assert_eq!(from_env.path_prefix(), "/y");
        assert!(!from_env.cookies_are_secure(), "http");
        assert!(from_env.trusted_proxies.contains("::1".parse().unwrap()));
        assert!(!from_env.trusted_proxies.contains("10.1.1.1".parse().unwrap()));

        let flags = Overrides {
            public_url: Some(PublicUrl::parse("http://c.example").unwrap()),
            trusted_proxies: Some(vec![ProxyRange::parse("192.0.2.0/24").unwrap()].into()),
            ..Default::default()
        };
        let from_flags = load(file, &env, flags).unwrap().server;
        assert_eq!(from_flags.path_prefix(), "");
        assert!(from_flags.trusted_proxies.contains("192.0.2.7".parse().unwrap()));
        assert!(!from_flags.trusted_proxies.contains("127.0.0.1".parse().unwrap()));

        let defaults = load("", &[], Default::default()).unwrap().server;
        assert_eq!(defaults.public_url, None);
        assert!(defaults.trusted_proxies.is_empty());
    }

    #[test]
    fn a_bad_public_url_or_proxy_is_a_configuration_error_that_says_why() {
        let bad_file = load(
            "[server]\npublic_url = \"https://a.example/?q\"\n",
            &[],
            Default::default(),
        );
        let message = bad_file.unwrap_err().to_string();
        assert!(message.contains("query"), "{message}");
        let bad_env = load(
            "",
            &[("SOPHIE_TRUSTED_PROXIES", "127.0.0.1,proxy.lan")],
            Default::default(),
        );
        let message = bad_env.unwrap_err().to_string();
        assert!(
            message.contains("SOPHIE_TRUSTED_PROXIES") && message.contains("proxy.lan"),
            "{message}"
        );
        let bad_scheme = load(
            "",
            &[("SOPHIE_PUBLIC_URL", "ftp://a.example")],
            Default::default(),
        );
        assert!(bad_scheme.unwrap_err().to_string().contains("http or https"));
    }
}
