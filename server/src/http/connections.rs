//! The accept loop and what a connection may take (`config::ConnectionLimits`):
//! a slow or half-open client is cut instead of holding a connection forever,
//! and a client beyond the bound gets a short 503 instead of a place in the
//! backlog.
//!
//! Every connection has a watchdog that knows its phase:
//! - reading a request's headers (from the accept, or from the first byte of a
//!   later request): cut after `header_read_timeout` (slow loris);
//! - answering: the body has `request_body_timeout` in all from the end of the
//!   headers (a 408 from the extractors, `routes::json`), the answer no limit;
//! - waiting for the next request on a kept-alive connection: closed after
//!   `idle_timeout`.
//!
//! hyper's own `header_read_timeout` is off: it runs from the end of one
//! answer to the end of the next request's headers, so it would cut an idle
//! connection at the header timeout, and there would be no idle timeout of
//! its own.
//!
//! Shutting down stops the accepting, lets every connection finish the
//! request it is answering (hyper's graceful shutdown) and waits for them.

use std::convert::Infallible;
use std::error::Error as StdError;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::ConnectInfo;
use axum::http::Request;
use hyper::body::{Body as HttpBody, Frame, Incoming, SizeHint};
use hyper_util::rt::TokioIo;
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Notify, Semaphore, watch};
use tokio::time::{Instant, Sleep};
use tower::ServiceExt;

use crate::config::ConnectionLimits;
use crate::http::metrics::{ConnectionMetrics, TimeoutPhase};
use crate::http::request_log::{REQUEST_ID, RequestId};

/// Serves `router` on `listener` until `shutdown` resolves, then finishes
/// the requests in flight. The peer's address reaches the handlers as
/// `ConnectInfo<SocketAddr>` (the rate limiter's key; never stored).
/// The connections open, refused and cut by a timeout count in `metrics`.
pub async fn serve(
    listener: TcpListener,
    router: axum::Router,
    limits: ConnectionLimits,
    metrics: ConnectionMetrics,
    shutdown: impl Future<Output = ()>,
) {
    let bound = limits.max_connections.max(1);
    let permits = Arc::new(Semaphore::new(bound as usize));
    let (stop, stopping) = watch::channel(());
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            () = &mut shutdown => break,
            accepted = listener.accept() => accepted,
        };
        let (stream, peer) = match accepted {
            Ok(accepted) => accepted,
            // The client went away before its connection was accepted.
            Err(e) if is_connection_error(&e) => continue,
            Err(e) => {
                // E.g. EMFILE: sockets will be freed, so wait rather than spin.
                tracing::error!(error = %e, "accepting a connection");
                tokio::select! {
                    () = &mut shutdown => break,
                    () = tokio::time::sleep(Duration::from_secs(1)) => continue,
                }
            }
        };
        match permits.clone().try_acquire_owned() {
            Ok(permit) => {
                let open = metrics.opened();
                let connection = Connection {
                    router: router.clone(),
                    limits,
                    peer,
                    stopping: stopping.clone(),
                    metrics: metrics.clone(),
                };
                tokio::spawn(async move {
                    connection.run(stream).await;
                    drop(open);
                    drop(permit);
                });
            }
            Err(_) => {
                metrics.refused();
                let id = RequestId::generate();
                tracing::warn!(
                    request_id = %id,
                    max_connections = bound,
                    status = 503,
                    "connection refused: as many as max_connections are open"
                );
                tokio::spawn(refuse(stream, id));
            }
        }
    }
    drop(listener);
    let _ = stop.send(());
    // Every connection holds a permit until it ends.
    let _ = permits.acquire_many(bound).await;
}

fn is_connection_error(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::{ConnectionAborted, ConnectionRefused, ConnectionReset};
    matches!(e.kind(), ConnectionRefused | ConnectionAborted | ConnectionReset)
}

/// What a connection beyond the bound is told before it is closed.
const TOO_MANY: &str = r#"{"error":"too_many_connections","message":"the server holds as many connections as it can; please try again in a few seconds"}"#;

/// How long a refused connection may take to read its 503.
const REFUSE_WITHIN: Duration = Duration::from_secs(2);

/// Answers a connection beyond the bound with a 503 and closes it. The
/// request is read (and dropped) after the answer, so that closing with
/// unread data does not reset the connection before the client reads it.
/// Its request id is the one its log line names: it is never routed.
async fn refuse(mut stream: TcpStream, id: RequestId) {
    let answer = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\nretry-after: 5\r\n\
         cache-control: no-store\r\nx-content-type-options: nosniff\r\nconnection: close\r\n\
         {REQUEST_ID}: {id}\r\ncontent-length: {}\r\n\r\n{TOO_MANY}",
        TOO_MANY.len()
    );
    let _ = tokio::time::timeout(REFUSE_WITHIN, async {
        stream.write_all(answer.as_bytes()).await?;
        stream.shutdown().await?;
        let mut sink = [0u8; 4096];
        while tokio::io::AsyncReadExt::read(&mut stream, &mut sink).await? > 0 {}
        Ok::<_, std::io::Error>(())
    })
    .await;
}

/// One accepted connection.
struct Connection {
    router: axum::Router,
    limits: ConnectionLimits,
    peer: SocketAddr,
    stopping: watch::Receiver<()>,
    metrics: ConnectionMetrics,
}

impl Connection {
    async fn run(mut self, stream: TcpStream) {
        let watchdog = Arc::new(Watchdog::new());
        let io = TokioIo::new(Watched {
            stream,
            watchdog: watchdog.clone(),
        });
        let (router, peer, body_timeout) = (self.router, self.peer, self.limits.request_body_timeout());
        let requests = watchdog.clone();
        let service = hyper::service::service_fn(move |request: Request<Incoming>| {
            let answering = Answering::begin(requests.clone());
            let mut request = request.map(|body| Body::new(DeadlineBody::new(body, body_timeout)));
            request.extensions_mut().insert(ConnectInfo(peer));
            let router = router.clone();
            async move {
                let response = router.oneshot(request).await.unwrap_or_else(|e| match e {});
                Ok::<_, Infallible>(response.map(|body| Answer {
                    body,
                    _answering: answering,
                }))
            }
        });
        let mut builder = hyper::server::conn::http1::Builder::new();
        builder.header_read_timeout(None);
        let connection = builder.serve_connection(io, service);
        let mut connection = std::pin::pin!(connection);
        let (mut stopping, mut closing) = (false, false);
        loop {
            tokio::select! {
                result = connection.as_mut() => {
                    if let Err(e) = result {
                        tracing::debug!(error = %e, "connection ended");
                    }
                    return;
                }
                _ = self.stopping.changed(), if !stopping => {
                    stopping = true;
                    connection.as_mut().graceful_shutdown();
                }
                expired = watchdog.expired(&self.limits), if !closing => match expired {
                    Expired::Headers => {
                        self.metrics.timed_out(TimeoutPhase::Headers);
                        tracing::debug!(
                            timeout_ms = self.limits.header_read_timeout().as_millis() as u64,
                            "connection cut: a request's headers took too long"
                        );
                        return;
                    }
                    Expired::Idle => {
                        self.metrics.timed_out(TimeoutPhase::Idle);
                        // Idle: hyper closes at once.
                        closing = true;
                        connection.as_mut().graceful_shutdown();
                    }
                },
            }
        }
    }
}

/// Where a connection is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Reading a request's headers since then.
    Headers(Instant),
    /// Answering this many requests (their headers are read, their answers
    /// not yet sent whole).
    Answering(u32),
    /// Waiting for the next request since then.
    Idle(Instant),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expired {
    Headers,
    Idle,
}

/// A connection's phase, moved by its reads and its requests.
struct Watchdog {
    phase: Mutex<Phase>,
    changed: Notify,
}

impl Watchdog {
    fn new() -> Self {
        // The first request's headers are due within the header timeout
        // from the accept: a connection that sends nothing is cut too.
        Watchdog {
            phase: Mutex::new(Phase::Headers(Instant::now())),
            changed: Notify::new(),
        }
    }

    fn update(&self, next: impl FnOnce(Phase) -> Phase) {
        let mut phase = self.phase.lock().expect("the phase lock");
        let before = *phase;
        *phase = next(before);
        if *phase != before {
            // A stored permit if the watchdog is not waiting: it looks again.
            self.changed.notify_one();
        }
    }

    /// Bytes arrived: an idle connection starts a request.
    fn bytes_arrived(&self) {
        self.update(|phase| match phase {
            Phase::Idle(_) => Phase::Headers(Instant::now()),
            other => other,
        });
    }

    fn request_began(&self) {
        self.update(|phase| match phase {
            Phase::Answering(n) => Phase::Answering(n + 1),
            _ => Phase::Answering(1),
        });
    }

    fn request_ended(&self) {
        self.update(|phase| match phase {
            Phase::Answering(n) if n > 1 => Phase::Answering(n - 1),
            _ => Phase::Idle(Instant::now()),
        });
    }

    /// Resolves when the phase has lasted longer than its limit.
    async fn expired(&self, limits: &ConnectionLimits) -> Expired {
        loop {
            let phase = *self.phase.lock().expect("the phase lock");
            let deadline = match phase {
                Phase::Headers(since) => Some((since + limits.header_read_timeout(), Expired::Headers)),
                Phase::Idle(since) => Some((since + limits.idle_timeout(), Expired::Idle)),
                Phase::Answering(_) => None,
            };
            match deadline {
                Some((at, expired)) => tokio::select! {
                    () = tokio::time::sleep_until(at) => {
                        if *self.phase.lock().expect("the phase lock") == phase {
                            return expired;
                        }
                    }
                    () = self.changed.notified() => {}
                },
                None => self.changed.notified().await,
            }
        }
    }
}

/// The socket, telling the watchdog when bytes arrive.
struct Watched {
    stream: TcpStream,
    watchdog: Arc<Watchdog>,
}

impl AsyncRead for Watched {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let this = self.get_mut();
        let before = buf.filled().len();
        let result = Pin::new(&mut this.stream).poll_read(cx, buf);
        if matches!(result, Poll::Ready(Ok(()))) && buf.filled().len() > before {
            this.watchdog.bytes_arrived();
        }
        result
    }
}

impl AsyncWrite for Watched {
    fn poll_write(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.get_mut().stream).poll_write(cx, buf)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.get_mut().stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_shutdown(cx)
    }
}

/// A request being answered: from its headers until its answer's body is
/// sent whole (or dropped).
struct Answering(Arc<Watchdog>);

impl Answering {
    fn begin(watchdog: Arc<Watchdog>) -> Self {
        watchdog.request_began();
        Answering(watchdog)
    }
}

impl Drop for Answering {
    fn drop(&mut self) {
        self.0.request_ended();
    }
}

/// An answer's body; hyper drops it once it is sent.
struct Answer {
    body: Body,
    _answering: Answering,
}

impl HttpBody for Answer {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        Pin::new(&mut self.get_mut().body).poll_frame(cx)
    }

    fn is_end_stream(&self) -> bool {
        self.body.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.body.size_hint()
    }
}

/// The error of a request body not received whole within
/// `request_body_timeout` of its headers.
#[derive(Debug, thiserror::Error)]
#[error("the request body was not received within {0:?}")]
pub struct BodyTimedOut(Duration);

/// Whether `error` (or what caused it) is a [`BodyTimedOut`].
pub fn is_body_timeout(error: &(dyn StdError + 'static)) -> bool {
    let mut cause = Some(error);
    while let Some(e) = cause {
        if e.is::<BodyTimedOut>() {
            return true;
        }
        cause = e.source();
    }
    false
}

/// A request body with a deadline for all of it.
struct DeadlineBody {
    body: Incoming,
    timeout: Duration,
    deadline: Instant,
    /// Made at the first wait: a body read at once needs no timer.
    sleep: Option<Pin<Box<Sleep>>>,
}

impl DeadlineBody {
    fn new(body: Incoming, timeout: Duration) -> Self {
        DeadlineBody {
            body,
            timeout,
            deadline: Instant::now() + timeout,
            sleep: None,
        }
    }
}

impl HttpBody for DeadlineBody {
    type Data = Bytes;
    type Error = Box<dyn StdError + Send + Sync>;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, Self::Error>>> {
        let this = self.get_mut();
        if let Poll::Ready(frame) = Pin::new(&mut this.body).poll_frame(cx) {
            return Poll::Ready(frame.map(|f| f.map_err(Into::into)));
        }
        let deadline = this.deadline;
        let sleep = this
            .sleep
            .get_or_insert_with(|| Box::pin(tokio::time::sleep_until(deadline)));
        match sleep.as_mut().poll(cx) {
            Poll::Ready(()) => Poll::Ready(Some(Err(Box::new(BodyTimedOut(this.timeout))))),
            Poll::Pending => Poll::Pending,
        }
    }

    fn is_end_stream(&self) -> bool {
        self.body.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.body.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_moves_the_phase_to_answering_and_back_to_idle() {
        let watchdog = Watchdog::new();
        assert!(matches!(*watchdog.phase.lock().unwrap(), Phase::Headers(_)));
        watchdog.request_began();
        watchdog.bytes_arrived();
        assert_eq!(
            *watchdog.phase.lock().unwrap(),
            Phase::Answering(1),
            "bytes of a body"
        );
        watchdog.request_ended();
        assert!(matches!(*watchdog.phase.lock().unwrap(), Phase::Idle(_)));
        watchdog.bytes_arrived();
        assert!(matches!(*watchdog.phase.lock().unwrap(), Phase::Headers(_)));
    }

    #[test]
    fn a_body_timeout_is_found_behind_the_errors_that_wrap_it() {
        let wrapped = axum::Error::new(BodyTimedOut(Duration::from_secs(1)));
        assert!(is_body_timeout(&wrapped));
        assert!(!is_body_timeout(&std::io::Error::other("other")));
    }
}
