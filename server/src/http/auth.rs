//! Who is calling: a participant's session (bearer token or cookie) or a
//! researcher (the admin token, or a named researcher's token of
//! `[[server.researchers]]`, as a bearer token or by the cookie of a
//! sign-in). Tokens are compared by hash, in constant time.
//!
//! The admin side is checked in one place, [`admin_gate`], a middleware on
//! every path under `/admin`: a valid credential puts [`Admin`] in the
//! request, which the handlers extract; a wrong one (a bearer token, an
//! unknown, signed-out, expired or revoked cookie) takes a token of the
//! client's sign-in bucket, so guesses on any admin route are rate limited
//! as on the sign-in form. A researcher with the viewer role is refused
//! every request that may change something (any method but GET, HEAD and
//! OPTIONS) there too, with a 403, so no changing route can forget to.

use std::sync::Arc;

use axum::extract::{FromRequestParts, OptionalFromRequestParts, Request, State};
use axum::http::header::{AUTHORIZATION, COOKIE, SET_COOKIE};
use axum::http::request::Parts;
use axum::http::{HeaderMap, HeaderValue, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use secrecy::ExposeSecret;

use crate::config::{ADMIN_TOKEN_NAME, Role};
use crate::domain::{AdminSessionId, SessionId, SessionToken, secrets_equal};
use crate::http::AppState;
use crate::http::client::ClientAddr;
use crate::http::error::ApiError;
use crate::http::security::{self, RateLimiter};
use crate::service::audit::Actor;
use crate::service::participant::Starter;
use crate::store::{SessionKey, SessionRow, StoreError};

/// The participant's session: a random 128-bit token.
pub const SESSION_COOKIE: &str = "sophie_session";
/// Set once a session's game is over; it outlives a withdrawal, so that
/// the browser cannot start a second session. It holds no id.
pub const FINISHED_COOKIE: &str = "sophie_finished";
/// The researcher's login.
pub const ADMIN_COOKIE: &str = "sophie_admin";

/// 90 days: a participant may come back to a half-finished session.
const SESSION_MAX_AGE: u32 = 90 * 24 * 3600;
const FINISHED_MAX_AGE: u32 = 365 * 24 * 3600;

/// The value of a cookie, if the request carries it.
pub fn cookie<'h>(headers: &'h HeaderMap, name: &str) -> Option<&'h str> {
    headers
        .get_all(COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|pair| pair.trim().split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v.trim())
}

/// The token of `Authorization: Bearer <token>`.
pub fn bearer(headers: &HeaderMap) -> Option<&str> {
    let value = headers.get(AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = value.trim().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

fn set_cookie(name: &str, value: &str, max_age: u32, path: &str, same_site: &str) -> HeaderValue {
    HeaderValue::from_str(&format!(
        "{name}={value}; Path={path}; Max-Age={max_age}; HttpOnly; SameSite={same_site}"
    ))
    .expect("cookie values are ASCII")
}

pub fn session_cookie(token: &SessionToken) -> HeaderValue {
    set_cookie(SESSION_COOKIE, token.as_str(), SESSION_MAX_AGE, "/", "Lax")
}

pub fn clear_session_cookie() -> HeaderValue {
    set_cookie(SESSION_COOKIE, "", 0, "/", "Lax")
}

pub fn finished_cookie() -> HeaderValue {
    set_cookie(FINISHED_COOKIE, "1", FINISHED_MAX_AGE, "/", "Lax")
}

/// How long a sign-in lasts (the cookie's `Max-Age`; the server refuses it
/// after this too): a working day.
pub const ADMIN_SESSION_SECS: u32 = 12 * 3600;

pub fn admin_cookie(id: &AdminSessionId) -> HeaderValue {
    set_cookie(ADMIN_COOKIE, id.as_str(), ADMIN_SESSION_SECS, "/admin", "Strict")
}

pub fn clear_admin_cookie() -> HeaderValue {
    set_cookie(ADMIN_COOKIE, "", 0, "/admin", "Strict")
}

/// The session of a token, if it is one.
pub async fn session_of_token(state: &AppState, token: &str) -> Result<Option<SessionRow>, StoreError> {
    match SessionToken::parse(token) {
        Some(token) => state.store.session_by_token_hash(&token.hash()).await,
        None => Ok(None),
    }
}

/// The session this browser's cookie names (pages).
pub async fn cookie_session(state: &AppState, headers: &HeaderMap) -> Result<Option<SessionRow>, StoreError> {
    match cookie(headers, SESSION_COOKIE) {
        Some(token) => session_of_token(state, token).await,
        None => Ok(None),
    }
}

/// A browser's page, as its cookies describe it: the mark of a finished
/// session, and the session its cookie names.
pub async fn browser(state: &AppState, headers: &HeaderMap) -> Result<Starter, StoreError> {
    Ok(Starter::Browser {
        finished: cookie(headers, FINISHED_COOKIE).is_some(),
        session: cookie_session(state, headers).await?.map(Box::new),
    })
}

/// The session `id` (the path's text, as sent), if the caller holds its
/// token (bearer first, then the cookie). Another session's token gets the
/// same 404 as no session at all, and so does a text that is no session id.
pub async fn authorize_session(
    state: &AppState,
    headers: &HeaderMap,
    id: &str,
) -> Result<SessionRow, ApiError> {
    let session = session_of_token(state, presented_token(headers)?)
        .await?
        .ok_or_else(ApiError::unauthorized)?;
    same_session(session.id, id)?;
    Ok(session)
}

/// The session token the request carries: bearer first, then the cookie.
fn presented_token(headers: &HeaderMap) -> Result<&str, ApiError> {
    bearer(headers)
        .or_else(|| cookie(headers, SESSION_COOKIE))
        .ok_or_else(ApiError::unauthorized)
}

/// Another session's token gets the same 404 as no session at all; the
/// path's text is parsed here, at the edge, and one that is no session id
/// is just another session's.
fn same_session(token_session: SessionId, id: &str) -> Result<(), ApiError> {
    if id.parse::<SessionId>() == Ok(token_session) {
        Ok(())
    } else {
        Err(ApiError::NotFound(format!("no session `{id}` for this token")))
    }
}

/// As [`authorize_session`], for the batch route: only the session's
/// unchanging facts, from memory after the first batch.
pub async fn authorize_session_key(
    state: &AppState,
    headers: &HeaderMap,
    id: &str,
) -> Result<SessionKey, ApiError> {
    let key = match SessionToken::parse(presented_token(headers)?) {
        Some(token) => state.store.session_key_by_token_hash(&token.hash()).await?,
        None => None,
    }
    .ok_or_else(ApiError::unauthorized)?;
    same_session(key.id, id)?;
    Ok(key)
}

/// What a 401 of the admin side says.
pub const ADMIN_NEEDED: &str =
    "the admin token is needed: `Authorization: Bearer <admin token>` or sign in at /admin/login";

/// How the researcher presented their credential.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Credential {
    Bearer,
    SignedIn,
}

/// The researcher, as [`admin_gate`] found them: who (the admin token is
/// [`ADMIN_TOKEN_NAME`]), with which role, by the bearer token or by the
/// cookie of a sign-in. As an extractor, it lets only a researcher through
/// (401 otherwise); `Option<Admin>` tells whether they are. A viewer reaches
/// no changing route: the gate answers 403 first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Admin {
    pub name: String,
    pub role: Role,
    pub credential: Credential,
}

impl Admin {
    /// Who made a change, for the audit log.
    pub fn actor(&self) -> Actor {
        Actor {
            researcher: self.name.clone(),
            role: self.role,
        }
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Admin {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        parts
            .extensions
            .get::<Admin>()
            .cloned()
            .ok_or_else(|| ApiError::Unauthorized(ADMIN_NEEDED.into()))
    }
}

impl<S: Send + Sync> OptionalFromRequestParts<S> for Admin {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Option<Self>, Self::Rejection> {
        Ok(parts.extensions.get::<Admin>().cloned())
    }
}

/// Everyone who may sign in, with the key their sign-ins are bound to:
/// the admin token first, then each configured researcher.
pub fn sign_in_holders(state: &AppState) -> Vec<(String, Role, String)> {
    let admin_token = state.admin_token.expose_secret();
    std::iter::once((ADMIN_TOKEN_NAME.to_owned(), Role::Admin, admin_token.to_owned()))
        .chain(
            state
                .researchers
                .iter()
                .map(|r| (r.name().to_owned(), r.role(), r.sign_in_key())),
        )
        .collect()
}

/// Whom a token signs in as: the admin token, else the configured
/// researcher holding it. Returns the name, the role and the key their
/// sign-ins are bound to.
pub fn token_holder(state: &AppState, token: &str) -> Option<(String, Role, String)> {
    let admin_token = state.admin_token.expose_secret();
    if !token.is_empty() && secrets_equal(token, admin_token) {
        return Some((ADMIN_TOKEN_NAME.to_owned(), Role::Admin, admin_token.to_owned()));
    }
    state
        .researchers
        .holding(token)
        .map(|r| (r.name().to_owned(), r.role(), r.sign_in_key()))
}

/// What the admin credentials of a request are worth.
#[derive(Debug, Clone, PartialEq, Eq)]
enum AdminCheck {
    Valid(Admin),
    /// Neither a bearer token nor the admin cookie.
    Missing,
    /// Something was presented and none of it is valid; `cookie`: the
    /// admin cookie was among it (it is then cleared).
    Failed {
        cookie: bool,
    },
}

async fn check_admin(state: &AppState, headers: &HeaderMap) -> Result<AdminCheck, StoreError> {
    let bearer = bearer(headers);
    if let Some((name, role, _)) = bearer.and_then(|presented| token_holder(state, presented)) {
        return Ok(AdminCheck::Valid(Admin {
            name,
            role,
            credential: Credential::Bearer,
        }));
    }
    let cookie = cookie(headers, ADMIN_COOKIE).filter(|value| !value.is_empty());
    if let Some(id) = cookie.and_then(AdminSessionId::parse) {
        // A sign-in is bound to the key of whoever signed in: the admin
        // token's first, then each researcher's (a handful at most).
        let candidates = sign_in_holders(state);
        for (name, role, key) in candidates {
            if state
                .store
                .admin_session_valid(&id.hash(&key), state.clock.timestamp())
                .await?
            {
                return Ok(AdminCheck::Valid(Admin {
                    name,
                    role,
                    credential: Credential::SignedIn,
                }));
            }
        }
    }
    Ok(match (bearer, cookie) {
        (None, None) => AdminCheck::Missing,
        (_, cookie) => AdminCheck::Failed {
            cookie: cookie.is_some(),
        },
    })
}

/// Whether [`admin_gate`] guards `path`: everything under `/admin` but the
/// sign-in form and the sign-out, which need no credential (the sign-in
/// has a rate limit of its own; signing out only ends what the cookie names),
/// and `/metrics`, which takes the admin token too (guesses there are limited
/// as everywhere).
fn gated(path: &str) -> bool {
    (security::is_admin_path(path) && !matches!(path, "/admin/login" | "/admin/logout")) || path == "/metrics"
}

/// Whether a request of this method may change something: every method
/// but GET, HEAD and OPTIONS (as the cross-site refusal reads them), so a
/// changing route added later is refused to a viewer without a word of its own.
fn changes(method: &Method) -> bool {
    !matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS)
}

/// What [`admin_gate`] needs: the state and the rate limiter (`None`: the
/// limits are off).
#[derive(Clone)]
pub struct AdminGate {
    pub state: AppState,
    pub limiter: Option<Arc<RateLimiter>>,
}

/// The middleware of the admin side (see the module's documentation). A
/// failed authentication past the sign-in bucket is a 429 with
/// `Retry-After` (a page for a browser, else JSON) and reaches no handler;
/// below it, the handler gives its 401. A cookie that failed is cleared, so
/// a browser holding a revoked one stops sending it.
pub async fn admin_gate(State(gate): State<AdminGate>, mut request: Request, next: Next) -> Response {
    if !gated(request.uri().path()) {
        return next.run(request).await;
    }
    let check = match check_admin(&gate.state, request.headers()).await {
        Ok(check) => check,
        Err(e) => return ApiError::from(e).into_response(),
    };
    match check {
        AdminCheck::Valid(admin) => {
            if !admin.role.may_change() && changes(request.method()) {
                tracing::info!("a viewer's change refused");
                return ApiError::ReadOnly(format!(
                    "`{}` has the viewer role, which reads but changes nothing; an admin can make this change",
                    admin.name
                ))
                .into_response();
            }
            request.extensions_mut().insert(admin);
            next.run(request).await
        }
        AdminCheck::Missing => next.run(request).await,
        AdminCheck::Failed { cookie } => {
            let peer = ClientAddr::of(&request);
            let refused = match (&gate.limiter, peer) {
                (Some(limiter), Some(ip)) => limiter.check_admin_failure(ip).err(),
                _ => None,
            };
            let mut response = match refused {
                Some(wait) => {
                    tracing::info!("failed admin authentication: rate limited");
                    let page = crate::http::json::accepts_html(request.headers());
                    security::too_many(page, wait)
                }
                None => next.run(request).await,
            };
            if cookie {
                response.headers_mut().append(SET_COOKIE, clear_admin_cookie());
            }
            response
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cookie_is_found_among_others() {
        let mut headers = HeaderMap::new();
        headers.insert(COOKIE, HeaderValue::from_static("a=1; sophie_session=abc ; b=2"));
        assert_eq!(cookie(&headers, SESSION_COOKIE), Some("abc"));
        assert_eq!(cookie(&headers, "c"), None);
    }

    #[test]
    fn a_bearer_token_is_read_whatever_the_scheme_case() {
        let mut headers = HeaderMap::new();
        headers.insert(AUTHORIZATION, HeaderValue::from_static("bearer  xyz"));
        assert_eq!(bearer(&headers), Some("xyz"));
        headers.insert(AUTHORIZATION, HeaderValue::from_static("Basic xyz"));
        assert_eq!(bearer(&headers), None);
    }
}
