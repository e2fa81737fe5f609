//! The security layer every response passes through: headers that tell the
//! browser what a page may do (a Content-Security-Policy without inline
//! scripts or styles, no MIME sniffing, no referrer, no framing), the
//! `Secure` attribute on every cookie when the server is reached over HTTPS,
//! and rate limits per client address on the routes that create something
//! (consent, raffle) or check the admin token (sign-in).
//!
//! The rate limits keep one token bucket per client address in memory only
//! (never stored, never logged); a bucket that has filled up again is
//! forgotten. An IPv6 client is counted by its /64 network, which one host
//! usually holds whole.

use std::net::{IpAddr, Ipv6Addr, SocketAddr};
use std::num::NonZeroU32;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use axum::extract::{ConnectInfo, Request, State};
use axum::http::header::{
    CONTENT_SECURITY_POLICY, REFERRER_POLICY, RETRY_AFTER, SET_COOKIE, X_CONTENT_TYPE_OPTIONS,
    X_FRAME_OPTIONS,
};
use axum::http::{HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use governor::clock::Clock;
use tower_http::set_header::SetResponseHeaderLayer;

use crate::config::{RateLimit, RateLimits};
use crate::error::{ApiError, PageError};

/// Scripts only from this origin (`static/game.js`, `static/admin.js`, the
/// wasm-bindgen glue), plus `'wasm-unsafe-eval'`, which
/// `WebAssembly.instantiate` needs; styles only from stylesheets of this
/// origin (no `style` attributes or `<style>` blocks in the templates; the
/// game sets styles through the CSSOM, which CSP allows); images from this
/// origin (the analysis' SVG figures) and `data:` (the empty favicon).
pub const CSP: &str = "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; style-src 'self'; \
                       img-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'; \
                       form-action 'self'; frame-ancestors 'none'";

/// The security headers on every response that does not set its own.
pub fn with_headers(router: axum::Router) -> axum::Router {
    router
        .layer(SetResponseHeaderLayer::if_not_present(
            CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(CSP),
        ))
        .layer(SetResponseHeaderLayer::if_not_present(
            X_CONTENT_TYPE_OPTIONS,
            HeaderValue::from_static("nosniff"),
        ))
        .layer(SetResponseHeaderLayer::if_not_present(
            REFERRER_POLICY,
            HeaderValue::from_static("no-referrer"),
        ))
        .layer(SetResponseHeaderLayer::if_not_present(
            X_FRAME_OPTIONS,
            HeaderValue::from_static("DENY"),
        ))
}

/// Adds `Secure` to every cookie a response sets (the `secure_cookies`
/// setting): in one place, so that no cookie can be forgotten.
pub async fn secure_cookies(mut response: Response) -> Response {
    let cookies: Vec<HeaderValue> = response.headers().get_all(SET_COOKIE).iter().cloned().collect();
    if cookies.is_empty() {
        return response;
    }
    let headers = response.headers_mut();
    headers.remove(SET_COOKIE);
    for cookie in cookies {
        headers.append(SET_COOKIE, with_secure(cookie));
    }
    response
}

fn with_secure(cookie: HeaderValue) -> HeaderValue {
    let Ok(text) = cookie.to_str() else {
        return cookie;
    };
    let has_secure = text
        .split(';')
        .skip(1)
        .any(|attribute| attribute.trim().eq_ignore_ascii_case("secure"));
    if has_secure {
        return cookie;
    }
    HeaderValue::from_str(&format!("{text}; Secure")).unwrap_or(cookie)
}

/// The routes that share a bucket.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bucket {
    /// `POST /consent` and `POST /api/sessions`: a new session.
    Consent,
    /// `POST /raffle` and `POST /api/raffle`.
    Raffle,
    /// `POST /admin/login`.
    AdminLogin,
}

impl Bucket {
    /// The bucket of a request, by its path after the trailing slash is trimmed.
    fn of(method: &Method, path: &str) -> Option<Bucket> {
        if method != Method::POST {
            return None;
        }
        match path {
            "/consent" | "/api/sessions" => Some(Bucket::Consent),
            "/raffle" | "/api/raffle" => Some(Bucket::Raffle),
            "/admin/login" => Some(Bucket::AdminLogin),
            _ => None,
        }
    }
}

type Keyed = governor::DefaultKeyedRateLimiter<IpAddr>;

/// After this many checks, the buckets that filled up again are dropped.
const FORGET_EVERY: u64 = 1024;

/// One keyed limiter per bucket.
pub struct RateLimiter {
    consent: Keyed,
    raffle: Keyed,
    admin_login: Keyed,
    checks: AtomicU64,
}

fn keyed(limit: RateLimit) -> Keyed {
    // `RateLimits::validate` made both at least 1.
    let burst = NonZeroU32::new(limit.burst.max(1)).expect("at least 1");
    let quota = governor::Quota::with_period(Duration::from_millis(limit.replenish_ms.max(1)))
        .expect("a positive period")
        .allow_burst(burst);
    governor::RateLimiter::keyed(quota)
}

impl RateLimiter {
    pub fn new(limits: &RateLimits) -> Self {
        RateLimiter {
            consent: keyed(limits.consent),
            raffle: keyed(limits.raffle),
            admin_login: keyed(limits.admin_login),
            checks: AtomicU64::new(0),
        }
    }

    fn limiter(&self, bucket: Bucket) -> &Keyed {
        match bucket {
            Bucket::Consent => &self.consent,
            Bucket::Raffle => &self.raffle,
            Bucket::AdminLogin => &self.admin_login,
        }
    }

    /// Takes a token of `client`'s bucket; `Err` with the wait until the
    /// next one when the bucket is empty.
    fn check(&self, bucket: Bucket, client: IpAddr) -> Result<(), Duration> {
        let limiter = self.limiter(bucket);
        let result = limiter
            .check_key(&client_key(client))
            .map_err(|not_until| not_until.wait_time_from(limiter.clock().now()));
        if self.checks.fetch_add(1, Ordering::Relaxed) % FORGET_EVERY == FORGET_EVERY - 1 {
            for limiter in [&self.consent, &self.raffle, &self.admin_login] {
                limiter.retain_recent();
                limiter.shrink_to_fit();
            }
        }
        result
    }
}

/// Whom a bucket belongs to: an IPv4 address (also when mapped into IPv6),
/// or the /64 network of an IPv6 address.
fn client_key(ip: IpAddr) -> IpAddr {
    match ip {
        IpAddr::V4(v4) => IpAddr::V4(v4),
        IpAddr::V6(v6) => match v6.to_ipv4_mapped() {
            Some(v4) => IpAddr::V4(v4),
            None => IpAddr::V6(Ipv6Addr::from(u128::from(v6) & !(u64::MAX as u128))),
        },
    }
}

/// The middleware: a request of a limited route from a client whose bucket
/// is empty gets a 429 with `Retry-After` (JSON under `/api/`, a page
/// elsewhere) and reaches no handler, so nothing of it is stored. Without
/// the peer's address (a server not started by `Application::run_until`)
/// nothing is limited.
pub async fn rate_limit(State(limiter): State<Arc<RateLimiter>>, request: Request, next: Next) -> Response {
    let Some(bucket) = Bucket::of(request.method(), request.uri().path()) else {
        return next.run(request).await;
    };
    let Some(ConnectInfo(peer)) = request.extensions().get::<ConnectInfo<SocketAddr>>().copied() else {
        return next.run(request).await;
    };
    match limiter.check(bucket, peer.ip()) {
        Ok(()) => next.run(request).await,
        Err(wait) => {
            tracing::info!(?bucket, "rate limited");
            too_many(request.uri().path(), wait)
        }
    }
}

/// The wait in whole seconds, rounded up and at least 1 (`Retry-After: 0`
/// would invite an immediate retry).
fn retry_after_secs(wait: Duration) -> u64 {
    (wait.as_secs() + u64::from(wait.subsec_nanos() > 0)).max(1)
}

fn too_many(path: &str, wait: Duration) -> Response {
    let secs = retry_after_secs(wait);
    let mut response = if path.starts_with("/api/") {
        ApiError::TooManyRequests {
            retry_after_secs: secs,
        }
        .into_response()
    } else {
        PageError::new(
            StatusCode::TOO_MANY_REQUESTS,
            "Please wait a moment",
            format!(
                "Many requests came from your network in a short time. Please wait {secs} seconds, then try again."
            ),
        )
        .into_response()
    };
    response
        .headers_mut()
        .insert(RETRY_AFTER, HeaderValue::from(secs));
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limited_routes_are_the_posts_that_create_or_sign_in() {
        assert_eq!(Bucket::of(&Method::POST, "/consent"), Some(Bucket::Consent));
        assert_eq!(Bucket::of(&Method::POST, "/api/sessions"), Some(Bucket::Consent));
        assert_eq!(Bucket::of(&Method::POST, "/raffle"), Some(Bucket::Raffle));
        assert_eq!(Bucket::of(&Method::POST, "/api/raffle"), Some(Bucket::Raffle));
        assert_eq!(
            Bucket::of(&Method::POST, "/admin/login"),
            Some(Bucket::AdminLogin)
        );
        assert_eq!(Bucket::of(&Method::GET, "/consent"), None);
        assert_eq!(Bucket::of(&Method::POST, "/api/sessions/abc/events"), None);
    }

    #[test]
    fn an_ipv6_client_is_counted_by_its_network() {
        let a: IpAddr = "2001:db8:1:2:aaaa::1".parse().unwrap();
        let b: IpAddr = "2001:db8:1:2:bbbb::2".parse().unwrap();
        let other: IpAddr = "2001:db8:1:3::1".parse().unwrap();
        assert_eq!(client_key(a), client_key(b));
        assert_ne!(client_key(a), client_key(other));
        let mapped: IpAddr = "::ffff:192.0.2.7".parse().unwrap();
        assert_eq!(client_key(mapped), "192.0.2.7".parse::<IpAddr>().unwrap());
    }

    #[test]
    fn a_bucket_allows_its_burst_then_refuses_with_the_wait() {
        let limits = RateLimits {
            consent: RateLimit::new(2, 60_000),
            ..RateLimits::default()
        };
        let limiter = RateLimiter::new(&limits);
        let ip: IpAddr = "192.0.2.1".parse().unwrap();
        assert!(limiter.check(Bucket::Consent, ip).is_ok());
        assert!(limiter.check(Bucket::Consent, ip).is_ok());
        let wait = limiter.check(Bucket::Consent, ip).unwrap_err();
        assert!(wait > Duration::from_secs(50), "{wait:?}");
        assert!(limiter.check(Bucket::Raffle, ip).is_ok(), "another bucket");
        assert!(
            limiter
                .check(Bucket::Consent, "192.0.2.2".parse().unwrap())
                .is_ok(),
            "another client"
        );
    }

    #[test]
    fn retry_after_is_rounded_up_to_a_whole_second() {
        assert_eq!(retry_after_secs(Duration::from_millis(1)), 1);
        assert_eq!(retry_after_secs(Duration::ZERO), 1);
        assert_eq!(retry_after_secs(Duration::from_millis(5200)), 6);
        assert_eq!(retry_after_secs(Duration::from_secs(6)), 6);
    }

    #[test]
    fn secure_is_added_once() {
        let plain = HeaderValue::from_static("a=1; Path=/; HttpOnly; SameSite=Lax");
        assert_eq!(
            with_secure(plain).to_str().unwrap(),
            "a=1; Path=/; HttpOnly; SameSite=Lax; Secure"
        );
        let secure = HeaderValue::from_static("a=1; Secure; Path=/");
        assert_eq!(with_secure(secure.clone()), secure);
    }
}
