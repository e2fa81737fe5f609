//! The server under a path prefix (`public_url = "https://study.example.org/kitchen"`):
//! routes stay un-prefixed, and one layer, [`behind_prefix`], translates.
//!
//! A request's path loses the prefix when it has it (so the reverse proxy
//! may strip it or pass it on); an answer's `Location` that starts with `/`
//! and every cookie's `Path` gain it; and while the request is handled, the
//! templates' `{{ base }}` is the prefix ([`current`]). The prefix is a task
//! local, not a global: one process may serve several routers (the tests),
//! and error pages are rendered where no state is at hand.

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::header::{LOCATION, SET_COOKIE};
use axum::http::{HeaderValue, Uri};
use axum::middleware::Next;
use axum::response::Response;

/// A path prefix: `/` and segments, no trailing slash (`config::PublicUrl::prefix`).
#[derive(Debug, Clone)]
pub struct PathPrefix(Arc<str>);

impl PathPrefix {
    /// `None` for the empty prefix, which needs no layer.
    pub fn new(prefix: &str) -> Option<PathPrefix> {
        (!prefix.is_empty()).then(|| PathPrefix(prefix.into()))
    }
}

tokio::task_local! {
    static CURRENT: PathPrefix;
}

/// The prefix of the request being handled: `""` outside [`behind_prefix`].
pub fn current() -> Arc<str> {
    CURRENT
        .try_with(|prefix| prefix.0.clone())
        .unwrap_or_else(|_| "".into())
}

/// The middleware (see the module's doc).
pub async fn behind_prefix(State(prefix): State<PathPrefix>, mut request: Request, next: Next) -> Response {
    if let Some(uri) = without_prefix(&prefix.0, request.uri()) {
        *request.uri_mut() = uri;
    }
    let mut response = CURRENT.scope(prefix.clone(), next.run(request)).await;
    let headers = response.headers_mut();
    if let Some(location) = headers
        .get(LOCATION)
        .and_then(|l| prefixed_location(&prefix.0, l))
    {
        headers.insert(LOCATION, location);
    }
    let cookies: Vec<HeaderValue> = headers.get_all(SET_COOKIE).iter().cloned().collect();
    if !cookies.is_empty() {
        headers.remove(SET_COOKIE);
        for cookie in cookies {
            headers.append(SET_COOKIE, prefixed_cookie_path(&prefix.0, cookie));
        }
    }
    response
}

/// The request's URI without the prefix: `/kitchen/play?x` → `/play?x`,
/// `/kitchen` → `/`; `None` when it does not start with the prefix (not
/// `/kitchenette`).
fn without_prefix(prefix: &str, uri: &Uri) -> Option<Uri> {
    let rest = uri.path().strip_prefix(prefix)?;
    if !(rest.is_empty() || rest.starts_with('/')) {
        return None;
    }
    let path = if rest.is_empty() { "/" } else { rest };
    let path_and_query = match uri.query() {
        Some(query) => format!("{path}?{query}"),
        None => path.to_owned(),
    };
    Uri::builder().path_and_query(path_and_query).build().ok()
}

/// A redirect to one of our paths (`/play`) goes under the prefix; one to
/// another site (`https://…`, `//host`) is left alone.
fn prefixed_location(prefix: &str, location: &HeaderValue) -> Option<HeaderValue> {
    let text = location.to_str().ok()?;
    if !text.starts_with('/') || text.starts_with("//") {
        return None;
    }
    HeaderValue::from_str(&format!("{prefix}{text}")).ok()
}

/// A cookie's `Path=/admin` becomes `Path=/kitchen/admin`.
fn prefixed_cookie_path(prefix: &str, cookie: HeaderValue) -> HeaderValue {
    let Ok(text) = cookie.to_str() else {
        return cookie;
    };
    let rewritten: Vec<String> = text
        .split(';')
        .enumerate()
        .map(|(i, part)| {
            let attribute = part.trim();
            match attribute.split_once('=') {
                Some((name, path)) if i > 0 && name.eq_ignore_ascii_case("path") && path.starts_with('/') => {
                    let path = path.trim_end_matches('/');
                    format!(" Path={prefix}{path}")
                }
                _ => part.to_owned(),
            }
        })
        .collect();
    HeaderValue::from_str(&rewritten.join(";")).unwrap_or(cookie)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_path_loses_the_prefix_only_when_it_has_it() {
        let strip = |uri: &str| without_prefix("/kitchen", &uri.parse().unwrap()).map(|u| u.to_string());
        assert_eq!(strip("/kitchen/play").as_deref(), Some("/play"));
        assert_eq!(strip("/kitchen").as_deref(), Some("/"));
        assert_eq!(strip("/kitchen/").as_deref(), Some("/"));
        assert_eq!(
            strip("/kitchen/admin/analysis?a=x&b=y").as_deref(),
            Some("/admin/analysis?a=x&b=y")
        );
        assert_eq!(strip("/kitchenette"), None);
        assert_eq!(strip("/play"), None, "a proxy that stripped it already");
    }

    #[test]
    fn a_redirect_to_our_own_path_gains_the_prefix() {
        let location = |l: &str| prefixed_location("/kitchen", &HeaderValue::from_str(l).unwrap());
        assert_eq!(location("/play").unwrap(), "/kitchen/play");
        assert_eq!(location("/"), Some(HeaderValue::from_static("/kitchen/")));
        assert_eq!(location("https://elsewhere.example/"), None);
        assert_eq!(location("//elsewhere.example/"), None);
    }

    #[test]
    fn a_cookie_path_gains_the_prefix() {
        let cookie = |c: &'static str| prefixed_cookie_path("/kitchen", HeaderValue::from_static(c));
        assert_eq!(
            cookie("sophie_session=abc; Path=/; HttpOnly; SameSite=Lax"),
            "sophie_session=abc; Path=/kitchen; HttpOnly; SameSite=Lax"
        );
        assert_eq!(
            cookie("sophie_admin=x; Max-Age=0; path=/admin; SameSite=Strict"),
            "sophie_admin=x; Max-Age=0; Path=/kitchen/admin; SameSite=Strict"
        );
        assert_eq!(
            cookie("path=/; HttpOnly"),
            "path=/; HttpOnly",
            "a value, not an attribute"
        );
    }
}
