//! The operator's routes: `/healthz` (the process answers), `/readyz` (the
//! database takes a write now) and `/metrics` (`http::metrics`, for the
//! admin token or a client on this machine). None is rate limited; the
//! request log writes them, as every request, at debug level only.

use std::net::IpAddr;
use std::time::Duration;

use axum::Json;
use axum::extract::{Request, State};
use axum::http::HeaderMap;
use axum::http::header::CONTENT_TYPE;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::http::AppState;
use crate::http::auth::Admin;
use crate::http::client::ClientAddr;
use crate::http::error::{ApiError, ErrorBody};
use crate::store::Unavailable;

/// The content type of the OpenMetrics text, which Prometheus reads.
pub const OPENMETRICS: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// What a 401 of `/metrics` says.
pub const METRICS_NEEDED: &str =
    "the metrics are for this machine or the admin token: `Authorization: Bearer <admin token>`";

/// The longest `/readyz` waits for its write: a probe that waits longer
/// than a monitor's timeout tells it nothing.
const READY_WITHIN: Duration = Duration::from_secs(5);

/// Headers a proxy adds: a request that carries one came through a proxy,
/// so its peer on this machine is not its client.
const FORWARDING_HEADERS: &[&str] = &["forwarded", "x-forwarded-for", "x-real-ip"];

pub fn router() -> OpenApiRouter<AppState> {
    [routes!(healthz), routes!(readyz), routes!(metrics)]
        .into_iter()
        .fold(OpenApiRouter::new(), OpenApiRouter::routes)
}

/// The answer of `/healthz` (`alive`) and `/readyz` (`ready`).
#[derive(Debug, Serialize, ToSchema)]
pub struct Status {
    #[schema(example = "ready")]
    pub status: &'static str,
}

/// The process answers (it reads nothing: a liveness probe).
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "The server is running", body = Status)))]
async fn healthz() -> Json<Status> {
    Json(Status { status: "alive" })
}

/// The database takes a write now: a one-row upsert, committed (a readiness
/// probe). Else the 503 of every operation (`unavailable`, `Retry-After`),
/// whose message says why: full, read-only, busy, I/O, or a failure the
/// server's log names.
#[utoipa::path(get, path = "/readyz", tag = "operations",
    responses((status = 200, description = "The database took a write just now", body = Status)))]
async fn readyz(State(state): State<AppState>) -> Result<Json<Status>, ApiError> {
    match tokio::time::timeout(READY_WITHIN, state.store.probe_write(state.clock.timestamp())).await {
        Ok(Ok(())) => Ok(Json(Status { status: "ready" })),
        Ok(Err(e)) => Err(ApiError::not_ready(e)),
        Err(_) => Err(ApiError::Unavailable(Unavailable::Busy)),
    }
}

/// The server's metrics (`http::metrics`) in the OpenMetrics text format,
/// for the admin token or a client on this machine (loopback, not through a proxy).
#[utoipa::path(get, path = "/metrics", tag = "operations",
    security((), ("admin_bearer" = [])),
    responses(
        (status = 200, description = "The metrics", content_type = "application/openmetrics-text", body = String),
        (status = 401, description = "`unauthorized`: neither the admin token nor a client on this machine",
            body = ErrorBody),
    ))]
async fn metrics(
    State(state): State<AppState>,
    admin: Option<Admin>,
    request: Request,
) -> Result<Response, ApiError> {
    if admin.is_none() && !from_this_machine(ClientAddr::of(&request), request.headers()) {
        return Err(ApiError::Unauthorized(METRICS_NEEDED.into()));
    }
    let text = state.metrics.render(state.batches.queued());
    Ok(([(CONTENT_TYPE, OPENMETRICS)], text).into_response())
}

/// A client on this machine: a loopback address, and no proxy's headers
/// (a proxy on this machine would make every client look local).
fn from_this_machine(client: Option<IpAddr>, headers: &HeaderMap) -> bool {
    client.is_some_and(|ip| ip.to_canonical().is_loopback())
        && !FORWARDING_HEADERS.iter().any(|h| headers.contains_key(*h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loopback_client_is_on_this_machine_unless_a_proxy_sent_it() {
        let none = HeaderMap::new();
        let v4: IpAddr = "127.0.0.1".parse().unwrap();
        let mapped: IpAddr = "::ffff:127.0.0.1".parse().unwrap();
        assert!(from_this_machine(Some(v4), &none));
        assert!(from_this_machine(Some("::1".parse().unwrap()), &none));
        assert!(from_this_machine(Some(mapped), &none));
        assert!(!from_this_machine(Some("192.0.2.7".parse().unwrap()), &none));
        assert!(!from_this_machine(None, &none));
        let mut proxied = HeaderMap::new();
        proxied.insert("x-forwarded-for", "203.0.113.9".parse().unwrap());
        assert!(!from_this_machine(Some(v4), &proxied));
    }
}
