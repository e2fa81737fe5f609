//! The security layer every response passes through: headers that tell the
//! browser what a page may do (a Content-Security-Policy without inline
//! scripts or styles, no MIME sniffing, no referrer, no framing), the
//! `Secure` attribute on every cookie when the server is reached over HTTPS,
//! `Cache-Control: no-store` on everything under `/admin`, the refusal of
//! state-changing requests that a browser sent from another site, and rate
//! limits per client address on the routes that create something (consent,
//! raffle) or check the admin token (sign-in, and any failed admin
//! authentication: `auth::admin_gate`).
//!
//! The rate limits keep one token bucket per client address in memory only
//! (never stored, never logged); a bucket that has filled up again is
//! forgotten. An IPv6 client is counted by its /64 network, which one host
//! usually holds whole.

use crate::locale::{tr, tr_with};
use std::net::{IpAddr, Ipv6Addr};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use axum::extract::{Request, State};
use axum::http::header::{
    CACHE_CONTROL, CONTENT_SECURITY_POLICY, HOST, ORIGIN, REFERRER_POLICY, RETRY_AFTER, SET_COOKIE,
    X_CONTENT_TYPE_OPTIONS, X_FRAME_OPTIONS,
};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use governor::clock::Clock;
use tower_http::set_header::SetResponseHeaderLayer;

use crate::config::RateLimits;
use crate::http::client::ClientAddr;
use crate::http::error::{ApiError, PageError};
use crate::service::rate::{keyed, retry_after_secs};

/// Scripts only from this origin (`static/game.js`, `static/admin.js`, the
/// wasm-bindgen glue), plus `'wasm-unsafe-eval'`, which
/// `WebAssembly.instantiate` needs; styles only from stylesheets of this
/// origin (no `style` attributes or `<style>` blocks in the templates; the
/// game sets styles through the CSSOM, which CSP allows); images from this
/// origin (the analysis' SVG figures) and `data:` (the empty favicon).
/// Forms post to this origin only, and to the recruitment platform's
/// (`form_targets`): MTurk's answer form, and the redirects of the consent,
/// survey, raffle and withdrawal forms back to the platform, which a
/// browser holds to `form-action` too.
pub fn csp(form_targets: &[String]) -> String {
    let form_action = std::iter::once("'self'")
        .chain(form_targets.iter().map(String::as_str))
        .collect::<Vec<_>>()
        .join(" ");
    format!(
        "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; style-src 'self'; \
         img-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'; \
         form-action {form_action}; frame-ancestors 'none'"
    )
}

/// The security headers on every response that does not set its own;
/// `form_targets` as [`csp`] takes them.
pub fn with_headers(router: axum::Router, form_targets: &[String]) -> axum::Router {
    let csp = HeaderValue::from_str(&csp(form_targets)).expect("origins are header-safe text");
    router
        .layer(SetResponseHeaderLayer::if_not_present(
            CONTENT_SECURITY_POLICY,
            csp,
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

/// Whether `path` is the admin side's (after the trailing slash is trimmed).
pub fn is_admin_path(path: &str) -> bool {
    path == "/admin" || path.starts_with("/admin/")
}

/// `Cache-Control: no-store` on every answer under `/admin` (pages, JSON,
/// exports, figures, refusals): what the researcher sees stays out of
/// browser and proxy caches. By path, so the fallback's answers get it too.
pub async fn no_store_under_admin(request: Request, next: Next) -> Response {
    let admin = is_admin_path(request.uri().path());
    let mut response = next.run(request).await;
    if admin {
        response
            .headers_mut()
            .insert(CACHE_CONTROL, HeaderValue::from_static("no-store"));
    }
    response
}

/// Whether a browser says this request came from another site, as Go
/// 1.25's `http.CrossOriginProtection` decides: safe methods (GET, HEAD,
/// OPTIONS) always pass; else `Sec-Fetch-Site` (every current browser sends
/// it) must be `same-origin` or `none` (typed in, a bookmark); without it,
/// an `Origin` must name this host (the `Host` header, port included; the
/// scheme is not compared, since behind a TLS proxy the server sees
/// `http`). Neither header (scripts, bots, curl) passes: they carry no
/// browser's cookies, and their credentials are their own.
fn cross_site(method: &Method, headers: &HeaderMap, uri: &Uri) -> bool {
    if matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS) {
        return false;
    }
    if let Some(site) = headers.get("sec-fetch-site").filter(|v| !v.is_empty()) {
        return !matches!(site.as_bytes(), b"same-origin" | b"none");
    }
    let Some(origin) = headers.get(ORIGIN) else {
        return false;
    };
    let origin_host = origin
        .to_str()
        .ok()
        .and_then(|origin| origin.split_once("://"))
        .map(|(_, host)| host);
    let host = headers
        .get(HOST)
        .and_then(|host| host.to_str().ok())
        .or_else(|| uri.authority().map(|authority| authority.as_str()));
    match (origin_host, host) {
        (Some(origin_host), Some(host)) => !origin_host.eq_ignore_ascii_case(host),
        _ => true,
    }
}

/// Whether a refusal on `path` is a page rather than JSON: the
/// participant's pages and the admin's sign-in and sign-out forms.
pub fn refusal_is_a_page(path: &str) -> bool {
    !(path.starts_with("/api/") || path.starts_with("/admin/"))
        || matches!(path, "/admin/login" | "/admin/logout")
}

/// The middleware: a state-changing request that a browser sent from
/// another site gets a 403 (a page or JSON, `refusal_is_a_page`) and reaches
/// no handler, so nothing of it is stored.
pub async fn refuse_cross_site(request: Request, next: Next) -> Response {
    if !cross_site(request.method(), request.headers(), request.uri()) {
        return next.run(request).await;
    }
    tracing::info!(method = %request.method(), path = %request.uri().path(), "cross-site request refused");
    if refusal_is_a_page(request.uri().path()) {
        PageError::new(StatusCode::FORBIDDEN, tr("cross-site-title"), tr("cross-site"))
            .with_link("/", &tr("to-start"))
            .into_response()
    } else {
        ApiError::CrossSite(
            "a browser sent this request from another site (`Origin`, `Sec-Fetch-Site`); nothing was done"
                .into(),
        )
        .into_response()
    }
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

    /// A failed admin authentication takes a token of the client's sign-in
    /// bucket: guessing the token is as slow on any admin route as on the form.
    pub fn check_admin_failure(&self, client: IpAddr) -> Result<(), Duration> {
        self.check(Bucket::AdminLogin, client)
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
/// elsewhere) and reaches no handler, so nothing of it is stored. The
/// client is `ClientAddr`'s (behind a trusted proxy, the one it names);
/// without one (a server not started by `Application::run_until`) nothing
/// is limited.
pub async fn rate_limit(State(limiter): State<Arc<RateLimiter>>, request: Request, next: Next) -> Response {
    let Some(bucket) = Bucket::of(request.method(), request.uri().path()) else {
        return next.run(request).await;
    };
    let Some(client) = ClientAddr::of(&request) else {
        return next.run(request).await;
    };
    match limiter.check(bucket, client) {
        Ok(()) => next.run(request).await,
        Err(wait) => {
            tracing::info!(?bucket, "rate limited");
            too_many(!request.uri().path().starts_with("/api/"), wait)
        }
    }
}

/// A 429 with `Retry-After`: a page, or JSON.
pub fn too_many(page: bool, wait: Duration) -> Response {
    let secs = retry_after_secs(wait);
    let mut response = if !page {
        ApiError::TooManyRequests {
            retry_after_secs: secs,
        }
        .into_response()
    } else {
        PageError::new(
            StatusCode::TOO_MANY_REQUESTS,
            tr("too-many-title"),
            tr_with("too-many", &[("seconds", secs.into())]),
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
            consent: crate::config::RateLimit::new(2, 60_000),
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

    fn headers(pairs: &[(&str, &str)]) -> HeaderMap {
        pairs
            .iter()
            .map(|(k, v)| (k.parse().unwrap(), v.parse().unwrap()))
            .collect()
    }

    #[test]
    fn a_request_from_another_site_is_told_by_sec_fetch_site_then_by_origin() {
        let uri: Uri = "/withdraw".parse().unwrap();
        let post = |pairs: &[(&str, &str)]| cross_site(&Method::POST, &headers(pairs), &uri);
        let host = ("host", "study.example:8080");
        assert!(!post(&[host]), "neither header: a script");
        assert!(!post(&[host, ("sec-fetch-site", "same-origin")]));
        assert!(!post(&[host, ("sec-fetch-site", "none")]));
        assert!(post(&[host, ("sec-fetch-site", "cross-site")]));
        assert!(post(&[host, ("sec-fetch-site", "same-site")]));
        assert!(
            !post(&[
                host,
                ("sec-fetch-site", "same-origin"),
                ("origin", "https://evil.example")
            ]),
            "Sec-Fetch-Site decides"
        );
        assert!(!post(&[host, ("origin", "http://study.example:8080")]));
        assert!(
            !post(&[host, ("origin", "https://STUDY.example:8080")]),
            "any scheme and case"
        );
        assert!(post(&[host, ("origin", "https://evil.example")]));
        assert!(
            post(&[host, ("origin", "http://study.example:9090")]),
            "another port"
        );
        assert!(post(&[host, ("origin", "null")]));
        assert!(
            post(&[("origin", "http://study.example:8080")]),
            "no host to match"
        );
        let evil = headers(&[host, ("sec-fetch-site", "cross-site")]);
        assert!(!cross_site(&Method::GET, &evil, &uri), "a safe method");
        assert!(cross_site(&Method::DELETE, &evil, &uri));
    }

    #[test]
    fn a_cross_site_refusal_is_a_page_for_the_forms_and_json_for_the_api() {
        for page in ["/withdraw", "/consent", "/admin/login", "/admin/logout"] {
            assert!(refusal_is_a_page(page), "{page}");
        }
        for json in ["/api/sessions", "/admin/raffle/draw", "/admin/sessions/x/exclude"] {
            assert!(!refusal_is_a_page(json), "{json}");
        }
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
