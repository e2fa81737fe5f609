//! What `/metrics` shows (`ops::metrics`), counted in one middleware
//! ([`count_requests`]) around the whole router: requests by route template
//! and status, their duration by route, method and status class, the batches
//! and events stored, how long a batch took from its arrival to its
//! acknowledgment, and the requests that failed on the database, by kind.
//! The accept loop counts the connections ([`ConnectionMetrics`]) and the
//! batch writer the size of its commits (`Metrics::commit_sizes`). The
//! registry is [`Metrics`], in the app state; no global.
//!
//! The route's template is known only inside the router (`MatchedPath`), so
//! [`mark_route`], a layer of the router, copies it into the response, where
//! the middleware outside reads it. A request answered before routing (a rate
//! limit, the admin gate, a cross-site refusal) or by no route is `unmatched`.

use std::sync::Arc;
use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::Response;
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

use crate::store::Unavailable;

/// The route label of a request that no route answered.
const UNMATCHED: &str = "unmatched";

/// The server's metrics and the registry that names them.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    requests: Family<RequestLabels, Counter>,
    durations: Family<DurationLabels, Histogram, fn() -> Histogram>,
    connections: ConnectionMetrics,
    commit_sizes: Histogram,
    batches_stored: Counter,
    events_stored: Counter,
    batch_seconds: Histogram,
    batch_queue: Gauge,
    database_errors: Family<DatabaseLabels, Counter>,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RequestLabels {
    route: Arc<str>,
    method: &'static str,
    status: u16,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct DurationLabels {
    route: Arc<str>,
    method: &'static str,
    /// `2xx` … `5xx`: five series a route at most, whatever the statuses.
    status: &'static str,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct TimeoutLabels {
    phase: &'static str,
}

/// Which limit of `connections` cut a connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeoutPhase {
    /// Its request's headers took longer than `header_read_timeout` (a slow loris).
    Headers,
    /// It waited longer than `idle_timeout` for its next request.
    Idle,
}

impl TimeoutPhase {
    pub fn label(self) -> &'static str {
        match self {
            TimeoutPhase::Headers => "headers",
            TimeoutPhase::Idle => "idle",
        }
    }
}

/// The accept loop's counts (`connections::serve`); cheap to clone, every
/// clone counts into the same series.
#[derive(Debug, Clone, Default)]
pub struct ConnectionMetrics {
    open: Gauge,
    refused: Counter,
    timed_out: Family<TimeoutLabels, Counter>,
}

impl ConnectionMetrics {
    /// A connection was accepted; it counts as open until the guard is dropped.
    pub fn opened(&self) -> OpenConnection {
        self.open.inc();
        OpenConnection(self.open.clone())
    }

    /// A connection beyond `max_connections` got the 503.
    pub fn refused(&self) {
        self.refused.inc();
    }

    pub fn timed_out(&self, phase: TimeoutPhase) {
        self.timed_out
            .get_or_create(&TimeoutLabels { phase: phase.label() })
            .inc();
    }
}

/// An open connection, counted by `sophie_connections_open` while it lives.
#[derive(Debug)]
pub struct OpenConnection(Gauge);

impl Drop for OpenConnection {
    fn drop(&mut self) {
        self.0.dec();
    }
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct DatabaseLabels {
    kind: &'static str,
}

/// The route template of a response (`MatchedPath`), put there by [`mark_route`].
#[derive(Debug, Clone)]
struct RouteTemplate(Arc<str>);

/// Put on the response of a batch that was acknowledged: how many events it
/// holds, and whether it was already stored (a re-send).
#[derive(Debug, Clone, Copy)]
pub struct BatchAcknowledged {
    pub events: usize,
    pub duplicate: bool,
}

/// Put on a response that failed on the database: which way it failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DatabaseFailure {
    Unavailable(Unavailable),
    /// Not the database's state: a bug or a value it cannot read (a 500).
    Other,
}

impl DatabaseFailure {
    fn kind(self) -> &'static str {
        match self {
            DatabaseFailure::Unavailable(Unavailable::Full) => "full",
            DatabaseFailure::Unavailable(Unavailable::ReadOnly) => "read_only",
            DatabaseFailure::Unavailable(Unavailable::Busy) => "busy",
            DatabaseFailure::Unavailable(Unavailable::Io) => "io",
            DatabaseFailure::Other => "other",
        }
    }
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics::new()
    }
}

impl Metrics {
    pub fn new() -> Metrics {
        let mut registry = Registry::with_prefix("sophie");
        let requests = Family::<RequestLabels, Counter>::default();
        registry.register(
            "http_requests",
            "HTTP requests answered, by route template, method and status",
            requests.clone(),
        );
        // 1 ms to about 16 s: a page, a batch's group commit, a long export's first bytes.
        let durations = Family::<DurationLabels, Histogram, fn() -> Histogram>::new_with_constructor(|| {
            Histogram::new(exponential_buckets(0.001, 2.0, 15))
        });
        registry.register(
            "http_request_duration_seconds",
            "Seconds from a request's arrival to its answer's headers, by route template, method and status class",
            durations.clone(),
        );
        let connections = ConnectionMetrics::default();
        // Both series from the start: a rate over a series that appears late misses its first count.
        for phase in [TimeoutPhase::Headers, TimeoutPhase::Idle] {
            let _ = connections
                .timed_out
                .get_or_create(&TimeoutLabels { phase: phase.label() });
        }
        registry.register(
            "connections_open",
            "TCP connections open now (beyond connections.max_connections, one is refused)",
            connections.open.clone(),
        );
        registry.register(
            "connections_refused",
            "Connections refused with a 503 because connections.max_connections were open",
            connections.refused.clone(),
        );
        registry.register(
            "connections_timed_out",
            "Connections cut by a timeout, by phase: headers (header_read_timeout, a slow client) or idle (idle_timeout)",
            connections.timed_out.clone(),
        );
        // 1 to 256 batches: the batch writer's group (`ingest::MAX_GROUP`).
        let commit_sizes = Histogram::new(exponential_buckets(1.0, 2.0, 9));
        registry.register(
            "batch_commit_size",
            "Batches written by each transaction the batch writer committed (its group commit)",
            commit_sizes.clone(),
        );
        let batches_stored = Counter::default();
        registry.register(
            "batches_stored",
            "Event batches stored (re-sends of a stored batch not counted)",
            batches_stored.clone(),
        );
        let events_stored = Counter::default();
        registry.register(
            "events_stored",
            "Events stored, in the batches counted by sophie_batches_stored",
            events_stored.clone(),
        );
        // 1 ms to about 8 s: a batch waits for its group's commit.
        let batch_seconds = Histogram::new(exponential_buckets(0.001, 2.0, 14));
        registry.register(
            "batch_seconds",
            "Seconds from a batch's arrival to its acknowledgment (re-sends too)",
            batch_seconds.clone(),
        );
        let batch_queue = Gauge::default();
        registry.register(
            "batch_queue",
            "Batches waiting for the batch writer (not those in the transaction being written)",
            batch_queue.clone(),
        );
        let database_errors = Family::<DatabaseLabels, Counter>::default();
        registry.register(
            "database_errors",
            "Requests that failed on the database, by kind (full, read_only, busy, io, other)",
            database_errors.clone(),
        );
        Metrics {
            registry,
            requests,
            durations,
            connections,
            commit_sizes,
            batches_stored,
            events_stored,
            batch_seconds,
            batch_queue,
            database_errors,
        }
    }

    /// The OpenMetrics text of every metric, with the batch writer's queue
    /// as it is now.
    pub fn render(&self, batch_queue: usize) -> String {
        self.batch_queue
            .set(i64::try_from(batch_queue).unwrap_or(i64::MAX));
        let mut text = String::new();
        prometheus_client::encoding::text::encode(&mut text, &self.registry)
            .expect("writing to a String does not fail");
        text
    }

    /// What the accept loop counts into.
    pub fn connections(&self) -> ConnectionMetrics {
        self.connections.clone()
    }

    /// What the batch writer observes each commit's size into.
    pub fn commit_sizes(&self) -> Histogram {
        self.commit_sizes.clone()
    }

    fn record(&self, method: &Method, started: Instant, response: &Response) {
        let route = route_of(response);
        let method = method_label(method);
        self.durations
            .get_or_create(&DurationLabels {
                route: route.clone(),
                method,
                status: status_class(response.status()),
            })
            .observe(started.elapsed().as_secs_f64());
        self.requests
            .get_or_create(&RequestLabels {
                route,
                method,
                status: response.status().as_u16(),
            })
            .inc();
        if let Some(batch) = response.extensions().get::<BatchAcknowledged>() {
            self.batch_seconds.observe(started.elapsed().as_secs_f64());
            if !batch.duplicate {
                self.batches_stored.inc();
                self.events_stored.inc_by(batch.events as u64);
            }
        }
        if let Some(failure) = response.extensions().get::<DatabaseFailure>() {
            self.database_errors
                .get_or_create(&DatabaseLabels { kind: failure.kind() })
                .inc();
        }
    }
}

/// The route template that answered `response` (`/api/sessions/{id}/events`,
/// never the path with its ids), or `unmatched`.
pub fn route_of(response: &Response) -> Arc<str> {
    response
        .extensions()
        .get::<RouteTemplate>()
        .map_or_else(|| Arc::from(UNMATCHED), |RouteTemplate(t)| t.clone())
}

fn status_class(status: axum::http::StatusCode) -> &'static str {
    match status.as_u16() {
        100..=199 => "1xx",
        200..=299 => "2xx",
        300..=399 => "3xx",
        400..=499 => "4xx",
        _ => "5xx",
    }
}

/// The standard methods by name, any other as `other`: a client cannot add
/// label values at will.
pub fn method_label(method: &Method) -> &'static str {
    const KNOWN: &[Method] = &[
        Method::GET,
        Method::HEAD,
        Method::POST,
        Method::PUT,
        Method::DELETE,
        Method::PATCH,
        Method::OPTIONS,
    ];
    KNOWN
        .iter()
        .find(|known| *known == method)
        .map_or("other", Method::as_str)
}

/// The middleware around the whole application (see the module's doc).
pub async fn count_requests(State(metrics): State<Arc<Metrics>>, request: Request, next: Next) -> Response {
    let started = Instant::now();
    let method = request.method().clone();
    let response = next.run(request).await;
    metrics.record(&method, started, &response);
    response
}

/// The route label of the static files: axum gives a nested service no
/// `MatchedPath`, and `/static` is the router's one nested service.
const STATIC_FILES: &str = "/static/{*path}";

/// A layer of the router: the matched route's template onto the response.
pub async fn mark_route(request: Request, next: Next) -> Response {
    let path = request.uri().path();
    let template = match request.extensions().get::<MatchedPath>() {
        Some(matched) => Some(RouteTemplate(Arc::from(matched.as_str()))),
        None if path == "/static" || path.starts_with("/static/") => {
            Some(RouteTemplate(Arc::from(STATIC_FILES)))
        }
        None => None,
    };
    if let Some(RouteTemplate(route)) = &template {
        // Every later line of the request's log names its route too.
        tracing::Span::current().record("route", tracing::field::display(route));
    }
    tracing::debug!("started processing request");
    let mut response = next.run(request).await;
    if let Some(template) = template {
        response.extensions_mut().insert(template);
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_method_no_standard_names_is_other() {
        assert_eq!(method_label(&Method::POST), "POST");
        assert_eq!(method_label(&Method::from_bytes(b"BREW").unwrap()), "other");
    }

    #[test]
    fn the_text_names_every_metric_and_a_family_once_it_has_a_series() {
        let metrics = Metrics::new();
        let mut failed = Response::new(axum::body::Body::empty());
        *failed.status_mut() = axum::http::StatusCode::SERVICE_UNAVAILABLE;
        failed
            .extensions_mut()
            .insert(DatabaseFailure::Unavailable(Unavailable::Full));
        metrics.record(&Method::GET, Instant::now(), &failed);
        let text = metrics.render(3);
        for name in [
            "sophie_http_requests",
            "sophie_http_request_duration_seconds",
            "sophie_connections_open",
            "sophie_connections_refused",
            "sophie_connections_timed_out",
            "sophie_batch_commit_size",
            "sophie_batches_stored",
            "sophie_events_stored",
            "sophie_batch_seconds",
            "sophie_batch_queue",
            "sophie_database_errors",
        ] {
            assert!(text.contains(&format!("# TYPE {name} ")), "{name} in\n{text}");
        }
        for sample in [
            "sophie_http_requests_total{route=\"unmatched\",method=\"GET\",status=\"503\"} 1\n",
            "sophie_database_errors_total{kind=\"full\"} 1\n",
            "sophie_batch_seconds_count 0\n",
            "sophie_batch_queue 3\n",
        ] {
            assert!(text.contains(sample), "{sample} in\n{text}");
        }
        assert!(text.ends_with("# EOF\n"), "{text}");
    }

    #[test]
    fn a_request_s_duration_is_counted_by_its_status_class() {
        let metrics = Metrics::new();
        for status in [404, 422, 200] {
            let mut response = Response::new(axum::body::Body::empty());
            *response.status_mut() = axum::http::StatusCode::from_u16(status).unwrap();
            response
                .extensions_mut()
                .insert(RouteTemplate(Arc::from("/api/sessions/{id}")));
            metrics.record(&Method::GET, Instant::now(), &response);
        }
        let text = metrics.render(0);
        for sample in [
            "sophie_http_request_duration_seconds_count{route=\"/api/sessions/{id}\",method=\"GET\",status=\"4xx\"} 2\n",
            "sophie_http_request_duration_seconds_count{route=\"/api/sessions/{id}\",method=\"GET\",status=\"2xx\"} 1\n",
        ] {
            assert!(text.contains(sample), "{sample} in\n{text}");
        }
    }

    #[test]
    fn an_open_connection_counts_until_it_is_dropped() {
        let metrics = Metrics::new();
        let connections = metrics.connections();
        let first = connections.opened();
        let second = connections.opened();
        connections.refused();
        connections.timed_out(TimeoutPhase::Headers);
        drop(first);
        metrics.commit_sizes().observe(3.0);
        let text = metrics.render(0);
        for sample in [
            "sophie_connections_open 1\n",
            "sophie_connections_refused_total 1\n",
            "sophie_connections_timed_out_total{phase=\"headers\"} 1\n",
            "sophie_connections_timed_out_total{phase=\"idle\"} 0\n",
            "sophie_batch_commit_size_count 1\n",
            "sophie_batch_commit_size_sum 3.0\n",
        ] {
            assert!(text.contains(sample), "{sample} in\n{text}");
        }
        drop(second);
        assert!(metrics.render(0).contains("sophie_connections_open 0\n"));
    }
}
