//! Wiring only: open the store (migrations run here), settle the admin
//! token, start the batch writer, bind the listener (port 0 works: the
//! bound port is reported), and hand the state to the router.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use rand::SeedableRng;
use rand::rngs::StdRng;
use secrecy::ExposeSecret;
use shared::World;
use tokio::net::TcpListener;

use crate::clock::Clock;
use crate::config::{ConnectionLimits, Settings};
use crate::http::AppState;
use crate::ingest::BatchWriter;
use crate::service::Services;
pub use crate::service::admin::AdminTokenSource;
use crate::service::admin::settle_admin_token;
use crate::service::caps::BatchRate;
use crate::service::live::Live;
use crate::store::{Store, StoreError};

/// Why the server did not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Texts(#[from] crate::locale::TextsError),
    #[error(transparent)]
    Logo(#[from] crate::http::static_files::LogoError),
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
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
        let (admin_token, admin_token_source) =
            settle_admin_token(&store, server.admin_token.clone(), clock.timestamp()).await?;
        let assign_rng = match study.assignment_seed {
            Some(seed) => StdRng::seed_from_u64(seed),
            None => StdRng::from_os_rng(),
        };
        let texts = Arc::new(study.texts()?);
        let logo = study
            .logo
            .as_deref()
            .map(crate::http::static_files::StudyLogo::read)
            .transpose()?;
        let metrics = Arc::new(crate::http::metrics::Metrics::new());
        let services = Services {
            texts,
            batches: BatchWriter::start(&store, metrics.commit_sizes())?,
            live: Live::new(store.shared_by_processes()),
            store,
            world: World::get(study.variant),
            batch_rate: server
                .rate_limits
                .enabled
                .then(|| Arc::new(BatchRate::new(&study.limits))),
            study: Arc::new(study),
            clock,
            assign_rng: Arc::new(Mutex::new(assign_rng)),
            analyses: Default::default(),
        };
        let state = AppState {
            services,
            admin_token: Arc::new(admin_token),
            researchers: Arc::new(server.researchers.clone()),
            metrics,
            public_url: server.public_url.clone(),
            logo,
        };
        let listener = listen(server.addr).map_err(|source| StartError::Bind {
            addr: server.addr,
            source,
        })?;
        let addr = listener.local_addr().map_err(|source| StartError::Bind {
            addr: server.addr,
            source,
        })?;
        let router = crate::http::router(state.clone(), &server);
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
        let live = self.state.live.clone();
        // The live streams end first: the graceful shutdown waits for every answer.
        let shutdown = async move {
            shutdown.await;
            live.close();
        };
        let counts = self.state.metrics.connections();
        crate::http::connections::serve(self.listener, self.router, self.connections, counts, shutdown).await;
        store.close().await;
        Ok(())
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

/// Ctrl-C or SIGTERM. The handlers are installed when this is called, not
/// when it is first awaited: a stop that comes right after `listening on`
/// is printed is a clean stop, never the default death by signal.
pub fn shutdown_signal() -> std::io::Result<impl Future<Output = ()> + Send + 'static> {
    #[cfg(unix)]
    let mut terminate = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
    #[cfg(unix)]
    let mut interrupt = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())?;
    Ok(async move {
        #[cfg(unix)]
        tokio::select! {
            _ = terminate.recv() => {},
            _ = interrupt.recv() => {},
        }
        #[cfg(not(unix))]
        let _ = tokio::signal::ctrl_c().await;
    })
}
