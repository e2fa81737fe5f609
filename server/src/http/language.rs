//! The language of each page: negotiated once per request, then the task
//! local of `crate::locale` while the request is handled, so that every
//! page, error pages included, speaks it.
//!
//! The order: `?lang=` (if the study offers it; remembered in the
//! `sophie_lang` cookie), then that cookie, then `Accept-Language`, then
//! the study's default. A session records the language it consented in.

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::header::{ACCEPT_LANGUAGE, CONTENT_LANGUAGE, CONTENT_TYPE, SET_COOKIE, VARY};
use axum::http::{HeaderMap, HeaderValue};
use axum::middleware::Next;
use axum::response::Response;

use crate::http::{auth, templates};
use crate::locale::{self, Language, PageLanguage, Texts};

/// The cookie that remembers a `?lang=` choice.
pub const LANGUAGE_COOKIE: &str = "sophie_lang";

/// What every page's frame needs besides its language.
#[derive(Debug, Clone)]
pub struct Pages {
    pub texts: Arc<Texts>,
    pub frame: templates::Frame,
}

/// The middleware (see the module's doc).
pub async fn negotiated(State(pages): State<Pages>, request: Request, next: Next) -> Response {
    let Pages { texts, frame } = pages;
    let chosen = request
        .uri()
        .query()
        .and_then(|q| form_value(q, "lang"))
        .and_then(|tag| texts.offered_language(&tag));
    let language = chosen.unwrap_or_else(|| remembered_or_accepted(&texts, request.headers()));
    let page = PageLanguage { texts, language };
    let mut response = locale::scope(page, templates::framed(frame, next.run(request))).await;
    let headers = response.headers_mut();
    let page = headers
        .get(CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|t| t.starts_with("text/html"));
    if page {
        headers.insert(CONTENT_LANGUAGE, HeaderValue::from_static(language.tag()));
        headers.append(VARY, HeaderValue::from_static("accept-language"));
    }
    if let Some(language) = chosen {
        let cookie = format!("{LANGUAGE_COOKIE}={language}; Path=/; SameSite=Lax; Max-Age=2592000");
        if let Ok(value) = HeaderValue::from_str(&cookie) {
            headers.append(SET_COOKIE, value);
        }
    }
    response
}

fn remembered_or_accepted(texts: &Texts, headers: &HeaderMap) -> Language {
    auth::cookie(headers, LANGUAGE_COOKIE)
        .and_then(|tag| texts.offered_language(tag))
        .or_else(|| {
            headers
                .get(ACCEPT_LANGUAGE)
                .and_then(|v| v.to_str().ok())
                .and_then(|header| texts.for_accept_language(header))
        })
        .unwrap_or_else(|| texts.default_language())
}

fn form_value(query: &str, name: &str) -> Option<String> {
    url::form_urlencoded::parse(query.as_bytes())
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.into_owned())
}
