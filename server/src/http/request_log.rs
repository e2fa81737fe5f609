//! The request log: every request has an id ([`RequestId`]), sent back in
//! `x-request-id` and named by every log line of the request (they are
//! written inside its `request` span), and one info line when it is
//! answered, with its method, route template, status and latency.
//!
//! The id is the server's own, unless the request came from a trusted proxy
//! (`trusted_proxies`, as `client` decides who the client is) with a
//! well-formed `x-request-id`: then the proxy's log and this one share it.
//! Anyone else could pick an id to confuse the log with, so theirs is
//! ignored.
//!
//! The log names the method and the route template only: never the path
//! with its ids, a header (tokens, cookies), a query or a body.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;

use axum::extract::{ConnectInfo, Request, State};
use axum::http::{HeaderMap, HeaderName, HeaderValue};
use axum::middleware::Next;
use axum::response::Response;
use tracing::Instrument;

use crate::config::TrustedProxies;
use crate::http::metrics::route_of;

/// The header that carries a request's id, both ways.
pub const REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

/// The longest id taken from a proxy (a UUID has 36 characters).
const MAX_LEN: usize = 64;

/// A request's id: letters, digits, `-`, `_`, `.` and `:`, 1 to 64 of
/// them, so that it cannot break a log line or a header. Built by
/// [`RequestId::parse`] or [`RequestId::generate`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RequestId(Arc<str>);

impl RequestId {
    /// A new id: a random UUID (version 4), unique in practice.
    pub fn generate() -> RequestId {
        RequestId(Arc::from(uuid::Uuid::new_v4().to_string()))
    }

    /// `text` as an id, if it is well-formed (see the type's doc).
    pub fn parse(text: &str) -> Option<RequestId> {
        let well_formed = (1..=MAX_LEN).contains(&text.len())
            && text
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-_.:".contains(&b));
        well_formed.then(|| RequestId(Arc::from(text)))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    fn header_value(&self) -> HeaderValue {
        HeaderValue::from_str(&self.0).expect("a request id is a valid header value by construction")
    }
}

impl std::fmt::Display for RequestId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The id of a request from `peer` with these headers: a trusted proxy's
/// if it sent exactly one well-formed id, else a new one.
fn request_id(proxies: &TrustedProxies, peer: Option<std::net::IpAddr>, headers: &HeaderMap) -> RequestId {
    let trusted = peer.is_some_and(|peer| proxies.contains(peer));
    let mut sent = headers.get_all(&REQUEST_ID).iter();
    let forwarded = match (sent.next(), sent.next()) {
        (Some(one), None) if trusted => one.to_str().ok().and_then(RequestId::parse),
        _ => None,
    };
    forwarded.unwrap_or_else(RequestId::generate)
}

/// The middleware around the whole application (see the module's doc).
pub async fn log_request(
    State(proxies): State<Arc<TrustedProxies>>,
    mut request: Request,
    next: Next,
) -> Response {
    let started = Instant::now();
    let peer = request
        .extensions()
        .get::<ConnectInfo<SocketAddr>>()
        .map(|ConnectInfo(peer)| peer.ip());
    let id = request_id(&proxies, peer, request.headers());
    let method = request.method().clone();
    request.extensions_mut().insert(id.clone());
    // `route` is recorded once the router has matched (`metrics::mark_route`).
    let span = tracing::info_span!(
        "request",
        request_id = %id,
        method = %method,
        route = tracing::field::Empty,
    );
    let mut response = next.run(request).instrument(span).await;
    let latency_ms = started.elapsed().as_micros() as f64 / 1000.0;
    response.headers_mut().insert(REQUEST_ID, id.header_value());
    // Outside the span, so that a text line names each field once.
    tracing::info!(
        request_id = %id,
        method = %method,
        route = %route_of(&response),
        status = response.status().as_u16(),
        latency_ms,
        "answered"
    );
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(ids: &[&str]) -> HeaderMap {
        let mut headers = HeaderMap::new();
        for id in ids {
            headers.append(REQUEST_ID, HeaderValue::from_str(id).unwrap());
        }
        headers
    }

    #[test]
    fn an_id_with_a_space_a_quote_or_an_equals_sign_is_not_well_formed() {
        for bad in ["", "a b", "a\"b", "a=b", "a\tb", "é", &"x".repeat(MAX_LEN + 1)] {
            assert_eq!(RequestId::parse(bad), None, "{bad:?}");
        }
        for good in [
            "0af7651916cd43dd8448eb211c80319c",
            "req-1.2_3:4",
            &"x".repeat(MAX_LEN),
        ] {
            assert_eq!(RequestId::parse(good).unwrap().as_str(), good);
        }
    }

    #[test]
    fn a_generated_id_is_well_formed_and_new_each_time() {
        let (a, b) = (RequestId::generate(), RequestId::generate());
        assert_ne!(a, b);
        assert_eq!(RequestId::parse(a.as_str()), Some(a));
    }

    #[test]
    fn only_a_trusted_proxy_s_single_well_formed_id_is_taken() {
        let proxies = TrustedProxies::parse_list("10.0.0.0/8").unwrap();
        let proxy = Some("10.1.2.3".parse().unwrap());
        let stranger = Some("192.0.2.7".parse().unwrap());
        let taken = |peer, ids: &[&str]| request_id(&proxies, peer, &headers(ids));
        assert_eq!(taken(proxy, &["from-the-proxy"]).as_str(), "from-the-proxy");
        assert_ne!(taken(stranger, &["from-the-proxy"]).as_str(), "from-the-proxy");
        assert_ne!(taken(None, &["from-the-proxy"]).as_str(), "from-the-proxy");
        assert_ne!(taken(proxy, &["a=b"]).as_str(), "a=b");
        let two = taken(proxy, &["one", "two"]);
        assert!(two.as_str() != "one" && two.as_str() != "two", "{two}");
        assert!(RequestId::parse(taken(proxy, &[]).as_str()).is_some());
    }
}
