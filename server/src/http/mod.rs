//! The HTTP surface: each area has its own `router()`, merged here into one,
//! with the OpenAPI document collected from the same handlers (so a route
//! cannot be served without being documented), the static files, and the
//! JSON or HTML fallbacks.

pub mod admin;
pub mod admin_actions;
pub mod analysis;
pub mod annotations;
pub mod api;
pub mod auth;
pub mod client;
pub mod connections;
pub mod csv;
pub mod error;
pub mod json;
pub mod language;
pub mod metrics;
pub mod openapi;
pub mod ops;
pub mod participant;
pub mod prefix;
pub mod request_log;
pub mod security;
pub mod sessions;
pub mod state;
pub mod static_files;
pub mod templates;

pub use state::AppState;

use std::sync::{Arc, LazyLock};

use axum::Json;
use axum::extract::{DefaultBodyLimit, Request};
use axum::http::{StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::config::ServerSettings;
use crate::http::error::{ApiError, PageError};

#[derive(OpenApi)]
#[openapi(
    info(
        title = "Sophie's Kitchen study server",
        description = "The participant pages, the JSON API of the WASM client and of researchers' bots, \
                       and the admin side. Errors are `{\"error\": \"<code>\", \"message\": \"...\"}` with a 4xx status; \
                       nothing of a refused request is stored."
    ),
    modifiers(&Security),
    tags(
        (name = "participant", description = "Server-rendered pages of the participant flow"),
        (name = "sessions", description = "A participant's session: cookie or bearer token"),
        (name = "raffle", description = "Raffle entries, stored apart from everything else"),
        (name = "study", description = "The study's public facts"),
        (name = "admin", description = "The researcher's side: admin token or login cookie"),
        (name = "exports", description = "Streamed CSV exports and their codebook"),
        (name = "operations", description = "Health, readiness and metrics, for the people who run the server"),
    )
)]
struct ApiDoc;

struct Security;

impl Modify for Security {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        let bearer = || SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build());
        components.add_security_scheme("bearer", bearer());
        components.add_security_scheme(
            "session_cookie",
            SecurityScheme::ApiKey(ApiKey::Cookie(ApiKeyValue::new(
                crate::http::auth::SESSION_COOKIE,
            ))),
        );
        components.add_security_scheme("admin_bearer", bearer());
        components.add_security_scheme(
            "admin_cookie",
            SecurityScheme::ApiKey(ApiKey::Cookie(ApiKeyValue::new(crate::http::auth::ADMIN_COOKIE))),
        );
    }
}

fn areas() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .merge(participant::router())
        .merge(api::router())
        .merge(admin::router())
        .merge(admin_actions::router())
        .merge(sessions::router())
        .merge(analysis::router())
        .merge(annotations::router())
        .merge(ops::router())
        .routes(routes!(openapi_json))
}

/// The OpenAPI 3 document of every route, with the error answers common to
/// operations of a kind (`openapi::CommonErrors`).
pub fn openapi() -> utoipa::openapi::OpenApi {
    let mut doc = areas().into_openapi();
    openapi::CommonErrors.modify(&mut doc);
    doc
}

static OPENAPI: LazyLock<serde_json::Value> = LazyLock::new(|| {
    let mut doc = serde_json::to_value(openapi()).expect("the OpenAPI document serialises");
    openapi::document_streams(&mut doc);
    doc
});

/// This document.
#[utoipa::path(get, path = "/api/openapi.json", tag = "study",
    responses((status = 200, description = "The OpenAPI 3 document", content_type = "application/json")))]
async fn openapi_json() -> Json<serde_json::Value> {
    Json(OPENAPI.clone())
}

/// Unknown paths: JSON under the API and admin prefixes, a page elsewhere.
/// Under `/admin` without the admin token the answer is the 401 of every
/// admin route: nothing about which paths exist.
async fn fallback(admin: Option<crate::http::auth::Admin>, uri: Uri) -> Response {
    let path = uri.path();
    if path.starts_with("/admin/") && admin.is_none() {
        return ApiError::Unauthorized(crate::http::auth::ADMIN_NEEDED.into()).into_response();
    }
    if path.starts_with("/api/") || path.starts_with("/admin/") {
        ApiError::NotFound(format!("no route {path}")).into_response()
    } else {
        PageError::not_found().into_response()
    }
}

async fn method_not_allowed() -> Response {
    (
        StatusCode::METHOD_NOT_ALLOWED,
        Json(crate::http::error::ErrorBody {
            error: "method_not_allowed".into(),
            message: "this path does not take this method".into(),
            event_index: None,
            event_type: None,
        }),
    )
        .into_response()
}

/// `/api/study/` is `/api/study`: a trailing slash is dropped before routing
/// (not under `/static`, where it names a folder).
async fn trim_trailing_slash(mut request: Request) -> Request {
    let path = request.uri().path();
    if path.len() > 1 && path.ends_with('/') && !path.starts_with("/static/") {
        let trimmed = path.trim_end_matches('/');
        let trimmed = if trimmed.is_empty() { "/" } else { trimmed };
        let path_and_query = match request.uri().query() {
            Some(query) => format!("{trimmed}?{query}"),
            None => trimmed.to_owned(),
        };
        if let Ok(uri) = Uri::builder().path_and_query(path_and_query).build() {
            *request.uri_mut() = uri;
        }
    }
    request
}

/// The whole application's router: the areas, then (from the inside out)
/// the rate limits, the admin side's gate (`auth::admin_gate`), the refusal
/// of cross-site requests, `Cache-Control: no-store` under `/admin` (these
/// on the trimmed path), the trailing-slash trim, the client's address
/// (`client::client_addr`, which the limits read), the path prefix of a
/// `public_url` (`prefix::behind_prefix`), `Secure` cookies if configured
/// or over https, the security headers (`routes::security`), compression
/// and the request log with the request's id (`request_log`).
pub fn router(state: AppState, server: &ServerSettings) -> axum::Router {
    let (router, _) = areas().split_for_parts();
    let routes = router
        .nest_service(
            "/static",
            static_files::router(server.static_dir.as_deref(), state.logo.clone()),
        )
        .fallback(fallback)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::from_fn(metrics::mark_route))
        .layer(DefaultBodyLimit::max(json::BODY_LIMIT))
        .with_state(state.clone());
    // A layer of the outer router runs before the inner one routes.
    let mut app = axum::Router::new().fallback_service(routes);
    let limiter = server
        .rate_limits
        .enabled
        .then(|| Arc::new(security::RateLimiter::new(&server.rate_limits)));
    if let Some(limiter) = &limiter {
        app = app.layer(axum::middleware::from_fn_with_state(
            limiter.clone(),
            security::rate_limit,
        ));
    }
    let request_metrics = state.metrics.clone();
    let trusted_proxies = Arc::new(server.trusted_proxies.clone());
    let form_targets = state.study.recruitment.form_targets();
    let pages = language::Pages {
        texts: state.texts.clone(),
        frame: templates::Frame {
            study_name: state.study.title.as_str().into(),
            logo: state.logo.is_some(),
        },
    };
    let gate = crate::http::auth::AdminGate { state, limiter };
    app = app
        .layer(axum::middleware::from_fn_with_state(
            gate,
            crate::http::auth::admin_gate,
        ))
        .layer(axum::middleware::from_fn(security::refuse_cross_site))
        .layer(axum::middleware::from_fn(security::no_store_under_admin))
        .layer(axum::middleware::map_request(trim_trailing_slash))
        .layer(axum::middleware::from_fn_with_state(
            trusted_proxies.clone(),
            client::client_addr,
        ))
        .layer(axum::middleware::from_fn_with_state(pages, language::negotiated));
    if let Some(prefix) = prefix::PathPrefix::new(server.path_prefix()) {
        app = app.layer(axum::middleware::from_fn_with_state(
            prefix,
            prefix::behind_prefix,
        ));
    }
    if server.cookies_are_secure() {
        app = app.layer(axum::middleware::map_response(security::secure_cookies));
    }
    // Counted around everything, so refusals before routing count too.
    app = app.layer(axum::middleware::from_fn_with_state(
        request_metrics,
        metrics::count_requests,
    ));
    // Pages, JSON and CSV go compressed to a browser that takes it (never an
    // event stream: `DefaultPredicate`); the embedded static files come
    // compressed already (`static_files`), so they pass through.
    let compression = tower_http::compression::CompressionLayer::new()
        .quality(tower_http::compression::CompressionLevel::Default);
    security::with_headers(app, &form_targets)
        .layer(compression)
        .layer(axum::middleware::from_fn_with_state(
            trusted_proxies,
            request_log::log_request,
        ))
}
