//! Who is calling: a participant's session (bearer token or cookie) or the
//! researcher (admin bearer token or login cookie). Tokens are compared by
//! hash, the admin token in constant time.

use axum::extract::FromRequestParts;
use axum::http::header::{AUTHORIZATION, COOKIE};
use axum::http::request::Parts;
use axum::http::{HeaderMap, HeaderValue};
use secrecy::ExposeSecret;

use crate::domain::{SessionToken, secrets_equal};
use crate::error::ApiError;
use crate::startup::AppState;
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

pub fn admin_cookie(token: &str) -> HeaderValue {
    set_cookie(ADMIN_COOKIE, token, 12 * 3600, "/admin", "Strict")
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

/// Whether this browser has finished a session before.
pub async fn has_finished(state: &AppState, headers: &HeaderMap) -> Result<bool, StoreError> {
    if cookie(headers, FINISHED_COOKIE).is_some() {
        return Ok(true);
    }
    Ok(match cookie_session(state, headers).await? {
        Some(session) => session.stage()?.finished(),
        None => false,
    })
}

/// The session `id`, if the caller holds its token (bearer first, then the
/// cookie). Another session's token gets the same 404 as no session at all.
pub async fn authorize_session(
    state: &AppState,
    headers: &HeaderMap,
    id: &str,
) -> Result<SessionRow, ApiError> {
    let session = session_of_token(state, presented_token(headers)?)
        .await?
        .ok_or_else(ApiError::unauthorized)?;
    same_session(&session.id, id)?;
    Ok(session)
}

/// The session token the request carries: bearer first, then the cookie.
fn presented_token(headers: &HeaderMap) -> Result<&str, ApiError> {
    bearer(headers)
        .or_else(|| cookie(headers, SESSION_COOKIE))
        .ok_or_else(ApiError::unauthorized)
}

/// Another session's token gets the same 404 as no session at all.
fn same_session(token_session: &str, id: &str) -> Result<(), ApiError> {
    if token_session == id {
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
    same_session(&key.id, id)?;
    Ok(key)
}

/// Whether the request carries the admin token (bearer or login cookie).
pub fn is_admin(state: &AppState, headers: &HeaderMap) -> bool {
    let expected = state.admin_token.expose_secret();
    bearer(headers)
        .into_iter()
        .chain(cookie(headers, ADMIN_COOKIE))
        .any(|token| secrets_equal(token, expected))
}

/// What a 401 of the admin side says.
pub const ADMIN_NEEDED: &str =
    "the admin token is needed: `Authorization: Bearer <admin token>` or sign in at /admin/login";

/// An extractor that lets only the researcher through (401 otherwise).
#[derive(Debug, Clone, Copy)]
pub struct Admin;

impl FromRequestParts<AppState> for Admin {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, Self::Rejection> {
        if is_admin(state, &parts.headers) {
            Ok(Admin)
        } else {
            Err(ApiError::Unauthorized(ADMIN_NEEDED.into()))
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
