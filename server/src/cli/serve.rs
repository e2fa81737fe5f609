//! `sophie serve`: the study server.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;

use secrecy::SecretString;

use crate::config::{Overrides, Settings};
use crate::startup::{AdminTokenSource, Application, shutdown_signal};

/// Runs the study server (participant pages, JSON API, admin).
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on [default: 127.0.0.1:8080; env SOPHIE_ADDR]. Port 0 picks a free port.
    #[arg(long)]
    pub addr: Option<SocketAddr>,
    /// The study's database: an SQLite file, created with its folder, or a postgres:// URL that
    /// several `sophie serve` processes may share [default: data/study.db; env SOPHIE_DB].
    #[arg(long)]
    pub db: Option<crate::config::StudyDb>,
    /// A TOML study file (title, conditions, assignment, texts, ...) [env SOPHIE_STUDY].
    #[arg(long)]
    pub study: Option<PathBuf>,
    /// The admin token [env SOPHIE_ADMIN_TOKEN]; without one, a random token is generated at first start and stored.
    #[arg(long)]
    pub admin_token: Option<String>,
    /// Serve /static from this folder, read from disk, for development [env SOPHIE_STATIC_DIR];
    /// without one, the files of static/ built into this binary (the game client included).
    #[arg(long)]
    pub static_dir: Option<PathBuf>,
    /// Mark every cookie `Secure`: the server is reached over HTTPS [env SOPHIE_SECURE_COOKIES].
    #[arg(long)]
    pub secure_cookies: bool,
    /// Where participants reach the study, behind a reverse proxy: http(s), host, optional port and
    /// path prefix (https://study.example.org/kitchen); links, redirects and cookies carry the prefix,
    /// https makes cookies Secure [env SOPHIE_PUBLIC_URL].
    #[arg(long)]
    pub public_url: Option<crate::config::PublicUrl>,
    /// A reverse proxy (an address or a CIDR range) whose Forwarded / X-Forwarded-For header names
    /// the client; repeatable [env SOPHIE_TRUSTED_PROXIES, comma-separated].
    #[arg(long = "trusted-proxy", value_name = "ADDR_OR_CIDR")]
    pub trusted_proxies: Vec<crate::config::ProxyRange>,
    /// Turn the rate limits off, e.g. for a load test [env SOPHIE_RATE_LIMITS=false].
    #[arg(long)]
    pub no_rate_limits: bool,
    /// A rehearsal: event times may run ahead of the server's clock, for simulated
    /// participants (`simulate --into`, load tests); shown on the admin page and in the
    /// codebook [env SOPHIE_REHEARSAL].
    #[arg(long)]
    pub rehearsal: bool,
    /// Time for a request's headers, in ms [default: 10000; env SOPHIE_HEADER_READ_TIMEOUT_MS].
    #[arg(long)]
    pub header_read_timeout_ms: Option<u64>,
    /// Time for a whole request body after its headers, in ms [default: 30000; env SOPHIE_REQUEST_BODY_TIMEOUT_MS].
    #[arg(long)]
    pub request_body_timeout_ms: Option<u64>,
    /// How long a kept-alive connection may wait for its next request, in ms [default: 60000; env SOPHIE_IDLE_TIMEOUT_MS].
    #[arg(long)]
    pub idle_timeout_ms: Option<u64>,
    /// Open connections at most; beyond, a 503 [default: 10000; env SOPHIE_MAX_CONNECTIONS].
    #[arg(long)]
    pub max_connections: Option<u32>,
}

/// Starts the server and serves until Ctrl-C or SIGTERM. Prints exactly
/// two lines to stdout: `listening on http://<addr>` and the admin URL with
/// where its token comes from (the token itself only at the start that
/// generated it); logs go to stderr and never hold the token.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    crate::cli::logging::init()?;
    let overrides = Overrides {
        study: args.study,
        addr: args.addr,
        db: args.db,
        static_dir: args.static_dir,
        admin_token: args.admin_token.map(SecretString::from),
        secure_cookies: args.secure_cookies.then_some(true),
        public_url: args.public_url,
        trusted_proxies: (!args.trusted_proxies.is_empty()).then(|| args.trusted_proxies.into()),
        rate_limits: args.no_rate_limits.then_some(false),
        rehearsal: args.rehearsal.then_some(true),
        header_read_timeout_ms: args.header_read_timeout_ms,
        request_body_timeout_ms: args.request_body_timeout_ms,
        idle_timeout_ms: args.idle_timeout_ms,
        max_connections: args.max_connections,
    };
    let settings = Settings::load(overrides, std::env::vars())?;
    let db = settings.server.db.to_string();
    // Behind a reverse proxy, the researcher opens the admin side at the public address.
    let public_admin = settings.server.public_url.as_ref().map(|url| url.join("/admin"));
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async move {
        let app = Application::build(settings).await?;
        // Before the address is announced: whoever reads it may stop us at once.
        let stop = shutdown_signal()?;
        let url = app.url();
        {
            let mut out = std::io::stdout().lock();
            writeln!(out, "listening on {url}")?;
            let token = match app.admin_token_source() {
                AdminTokenSource::Generated => format!(
                    "{} (generated and stored in {db}; shown once, `sophie admin-token --db {db}` prints it again)",
                    app.admin_token()
                ),
                AdminTokenSource::Stored => {
                    format!("stored in {db} (`sophie admin-token --db {db}` prints it)")
                }
                AdminTokenSource::Configured => {
                    "as configured (--admin-token, SOPHIE_ADMIN_TOKEN or the study file)".to_owned()
                }
            };
            let admin = public_admin.unwrap_or_else(|| format!("{url}/admin"));
            writeln!(out, "admin: {admin}  token: {token}")?;
            out.flush()?;
        }
        app.run_until(stop).await?;
        Ok(())
    })
}
