//! Building the application: open the store (migrations run here), settle
//! the admin token, bind the listener (port 0 works: the bound port is
//! reported), and assemble the router.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use rand::SeedableRng;
use rand::rngs::StdRng;
use secrecy::{ExposeSecret, SecretString};
use shared::World;
use tokio::net::TcpListener;

use crate::caps::BatchRate;
use crate::clock::Clock;
use crate::config::{ConnectionLimits, Settings, StudyConfig};
use crate::domain::{admin_token_tag, new_admin_token};
use crate::ingest::BatchWriter;
use crate::store::{Store, StoreError};

/// What every handler can reach.
#[derive(Clone)]
pub struct AppState {
    pub store: Store,
    /// Appends every event batch (group commit, replays kept in memory).
    pub batches: BatchWriter,
    pub study: Arc<StudyConfig>,
    pub world: &'static World,
    pub clock: Clock,
    pub admin_token: Arc<SecretString>,
    /// The assignment draws (seeded by `assignment_seed`, else by the OS).
    pub assign_rng: Arc<Mutex<StdRng>>,
    /// Batches per second per session (off with the rate limits).
    pub batch_rate: Option<Arc<BatchRate>>,
}

/// Why the server did not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
}

/// Where the admin token in use came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdminTokenSource {
    /// `--admin-token`, `SOPHIE_ADMIN_TOKEN` or the study file.
    Configured,
    /// Generated at this start and stored in the database.
    Generated,
    /// Generated at an earlier start, read from the database.
    Stored,
}

/// A built, bound, not yet running server.
pub struct Application {
    listener: TcpListener,
    addr: SocketAddr,
    router: axum::Router,
    state: AppState,
    admin_token_source: AdminTokenSource,
    connections: ConnectionLimits,
}

impl Application {
    pub async fn build(settings: Settings) -> Result<Application, StartError> {
        Application::build_with_clock(settings, Clock::System).await
    }

    /// As [`Application::build`], with a clock that tests can move.
    pub async fn build_with_clock(settings: Settings, clock: Clock) -> Result<Application, StartError> {
        let Settings { server, study } = settings;
        let store = Store::open(&server.db).await?;
        let (admin_token, admin_token_source) = match server.admin_token.clone() {
            Some(token) => (token, AdminTokenSource::Configured),
            None => {
                let fresh = new_admin_token();
                let stored = store.setting_or_insert("admin_token", || fresh.clone()).await?;
                // 192 random bits: the stored token is the fresh one only if it was stored now.
                let source = if stored == fresh {
                    AdminTokenSource::Generated
                } else {
                    AdminTokenSource::Stored
                };
                (SecretString::from(stored), source)
            }
        };
        // A new admin token revokes every sign-in; old ones expire here too.
        let tag = admin_token_tag(admin_token.expose_secret());
        match store.settle_admin_sessions(&tag, &clock.timestamp()).await {
            Ok((deleted, true)) => tracing::info!("the admin token changed: {deleted} sign-ins revoked"),
            Ok(_) => {}
            // Not fatal (a read-only database still serves); a sign-in of
            // another token is refused anyway (`AdminSessionId::hash`).
            Err(e) => tracing::warn!("cannot tidy the admin sign-ins: {e}"),
        }
        let assign_rng = match study.assignment_seed {
            Some(seed) => StdRng::seed_from_u64(seed),
            None => StdRng::from_os_rng(),
        };
        let state = AppState {
            batches: BatchWriter::start(&store)?,
            store,
            world: World::get(study.variant),
            batch_rate: server
                .rate_limits
                .enabled
                .then(|| Arc::new(BatchRate::new(&study.limits))),
            study: Arc::new(study),
            clock,
            admin_token: Arc::new(admin_token),
            assign_rng: Arc::new(Mutex::new(assign_rng)),
        };
        let listener = listen(server.addr).map_err(|source| StartError::Bind {
            addr: server.addr,
            source,
        })?;
        let addr = listener.local_addr().map_err(|source| StartError::Bind {
            addr: server.addr,
            source,
        })?;
        let router = crate::routes::router(state.clone(), &server);
        Ok(Application {
            listener,
            addr,
            router,
            state,
            admin_token_source,
            connections: server.connections,
        })
    }

    /// The address actually bound.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    pub fn admin_token(&self) -> &str {
        self.state.admin_token.expose_secret()
    }

    pub fn admin_token_source(&self) -> AdminTokenSource {
        self.admin_token_source
    }

    pub fn store(&self) -> Store {
        self.state.store.clone()
    }

    pub fn clock(&self) -> Clock {
        self.state.clock.clone()
    }

    /// Serves until `shutdown` resolves, then finishes the open requests
    /// (`connections`: timeouts and the bound on open connections).
    pub async fn run_until(self, shutdown: impl Future<Output = ()> + Send + 'static) -> std::io::Result<()> {
        let store = self.state.store.clone();
        crate::connections::serve(self.listener, self.router, self.connections, shutdown).await;
        store.close().await;
        Ok(())
    }

    /// Serves until the process is stopped (Ctrl-C or SIGTERM).
    pub async fn run_until_stopped(self) -> std::io::Result<()> {
        self.run_until(shutdown_signal()).await
    }
}

/// Connections waiting to be accepted at most: a study announced to a
/// class arrives at once, and a full queue makes a browser wait a second
/// before it tries again.
const LISTEN_BACKLOG: u32 = 4096;

/// Binds `addr` (port 0: a free port) with a deep accept queue.
fn listen(addr: SocketAddr) -> std::io::Result<TcpListener> {
    let socket = match addr {
        SocketAddr::V4(_) => tokio::net::TcpSocket::new_v4()?,
        SocketAddr::V6(_) => tokio::net::TcpSocket::new_v6()?,
    };
    socket.set_reuseaddr(true)?;
    socket.bind(addr)?;
    socket.listen(LISTEN_BACKLOG)
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = terminate => {},
    }
}
