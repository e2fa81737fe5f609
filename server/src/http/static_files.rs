//! `/static/*`: by default the files of the repository's `static/` folder as
//! they were when the server was built, embedded in the binary (so that the
//! binary alone serves a whole study, game included); with `--static-dir` a
//! folder read from disk instead (for development: edits show at once).

use std::path::Path;

use axum::Router;
use axum::extract::Path as UrlPath;
use axum::handler::HandlerWithoutStateExt;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use rust_embed::RustEmbed;
use tower_http::services::ServeDir;

use crate::http::error::PageError;

/// `static/` at build time; `build.rs` makes cargo rebuild when it changes,
/// so a freshly built game client is embedded by the next build.
#[derive(RustEmbed)]
#[folder = "../static/"]
struct Embedded;

/// The game client's WebAssembly, written by `cargo xtask build-wasm`.
pub const GAME_CLIENT_WASM: &str = "pkg/sophie_client_bg.wasm";

/// Whether this binary holds the game client (it was built after the client).
pub fn has_game_client() -> bool {
    Embedded::get(GAME_CLIENT_WASM).is_some()
}

/// The router to nest at `/static`: the embedded files, or those of `dir`.
/// Either way an unknown file is the 404 page of every unknown path.
pub fn router(dir: Option<&Path>) -> Router {
    match dir {
        None => {
            if !has_game_client() {
                tracing::warn!(
                    "this binary was built without the game client (static/pkg): /play cannot start the game"
                );
            }
            Router::new().route("/{*path}", get(embedded)).fallback(not_found)
        }
        Some(dir) => Router::new().fallback_service(ServeDir::new(dir).fallback(not_found.into_service())),
    }
}

/// The page `http::fallback` gives any other path that names nothing.
async fn not_found() -> Response {
    PageError::not_found().into_response()
}

/// One embedded file, with its type and an entity tag from its content:
/// browsers revalidate (`no-cache`, since the names carry no version) and a
/// file they already hold costs a 304 without a body.
async fn embedded(UrlPath(path): UrlPath<String>, request: HeaderMap) -> Response {
    let Some(file) = Embedded::get(&path) else {
        return not_found().await;
    };
    let etag = entity_tag(&file.metadata.sha256_hash());
    let held = request
        .get(header::IF_NONE_MATCH)
        .and_then(|value| value.to_str().ok())
        .is_some_and(|tags| matches_any(tags, &etag));
    let validators = [
        (
            header::ETAG,
            HeaderValue::from_str(&etag).expect("hex in quotes is a header value"),
        ),
        (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
    ];
    if held {
        return (StatusCode::NOT_MODIFIED, validators).into_response();
    }
    let content_type = HeaderValue::from_str(file.metadata.mimetype())
        .unwrap_or(HeaderValue::from_static("application/octet-stream"));
    (validators, [(header::CONTENT_TYPE, content_type)], file.data).into_response()
}

/// A strong entity tag: the first 128 bits of the content's SHA-256, in hex.
fn entity_tag(sha256: &[u8; 32]) -> String {
    format!("\"{}\"", crate::domain::hex(&sha256[..16]))
}

/// `If-None-Match`: `*`, or a list of tags compared weakly (RFC 9110 §13.1.2).
fn matches_any(tags: &str, etag: &str) -> bool {
    tags.split(',')
        .map(str::trim)
        .any(|tag| tag == "*" || tag.strip_prefix("W/").unwrap_or(tag) == etag)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_files_have_the_types_browsers_require() {
        let type_of = |path: &str| Embedded::get(path).map(|file| file.metadata.mimetype().to_owned());
        assert_eq!(type_of("game.js").as_deref(), Some("text/javascript"));
        assert_eq!(type_of("site.css").as_deref(), Some("text/css"));
        assert_eq!(type_of("game.css").as_deref(), Some("text/css"));
        if has_game_client() {
            assert_eq!(type_of(GAME_CLIENT_WASM).as_deref(), Some("application/wasm"));
        }
    }

    #[test]
    fn a_tag_the_browser_holds_matches_weak_or_strong_in_a_list() {
        let etag = entity_tag(&[0xab; 32]);
        assert_eq!(etag, format!("\"{}\"", "ab".repeat(16)));
        assert!(matches_any(&etag, &etag));
        assert!(matches_any(&format!("\"other\", W/{etag}"), &etag));
        assert!(matches_any("*", &etag));
        assert!(!matches_any("\"other\"", &etag));
        assert!(!matches_any("", &etag));
    }
}
