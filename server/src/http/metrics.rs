//! What `/metrics` shows (`ops::metrics`), counted in one middleware
//! ([`count_requests`]) around the whole router: requests by route template
//! and status, the batches and events stored, how long a batch took from its
//! arrival to its acknowledgment, and the requests that failed on the
//! database, by kind. The registry is [`Metrics`], in the app state; no global.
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

    fn record(&self, method: &Method, started: Instant, response: &Response) {
        let route = response
            .extensions()
            .get::<RouteTemplate>()
            .map_or_else(|| Arc::from(UNMATCHED), |RouteTemplate(t)| t.clone());
        self.requests
            .get_or_create(&RequestLabels {
                route,
                method: method_label(method),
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

/// The standard methods by name, any other as `other`: a client cannot add
/// label values at will.
fn method_label(method: &Method) -> &'static str {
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
}
