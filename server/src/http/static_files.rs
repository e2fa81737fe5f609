//! `/static/*`: by default the files of the repository's `static/` folder as
//! they were when the server was built, embedded in the binary (so that the
//! binary alone serves a whole study, game included); with `--static-dir` a
//! folder read from disk instead (for development: edits show at once).

use std::path::Path;

use axum::Router;
use axum::body::Bytes;
use axum::extract::Path as UrlPath;
use axum::handler::HandlerWithoutStateExt;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use rust_embed::RustEmbed;
use tower_http::services::ServeDir;

use crate::http::error::PageError;

mod compression;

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

/// The study's logo (`logo` in the study file), read at start and served
/// at `/static/study-logo`.
#[derive(Debug, Clone)]
pub struct StudyLogo {
    pub bytes: Bytes,
    pub content_type: &'static str,
}

/// Why a study's logo cannot be shown.
#[derive(Debug, thiserror::Error)]
pub enum LogoError {
    #[error("logo {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("logo {path}: {size} bytes; a logo may have at most {limit}", limit = crate::config::LOGO_LIMIT)]
    TooLarge { path: String, size: usize },
    #[error("logo {path}: not an image this server sends (.png, .jpg, .jpeg, .svg, .webp, .gif)")]
    Type { path: String },
}

impl StudyLogo {
    pub fn read(path: &Path) -> Result<StudyLogo, LogoError> {
        let shown = path.display().to_string();
        let content_type =
            crate::config::logo_type(path).ok_or_else(|| LogoError::Type { path: shown.clone() })?;
        let bytes = std::fs::read(path).map_err(|source| LogoError::Read {
            path: shown.clone(),
            source,
        })?;
        if bytes.len() > crate::config::LOGO_LIMIT {
            return Err(LogoError::TooLarge {
                path: shown,
                size: bytes.len(),
            });
        }
        Ok(StudyLogo {
            bytes: bytes.into(),
            content_type,
        })
    }
}

/// Where the pages find the study's logo, under `/static`.
pub const LOGO_PATH: &str = "/study-logo";

/// The router to nest at `/static`: the embedded files, or those of `dir`,
/// and the study's logo if it has one. Either way an unknown file is the
/// 404 page of every unknown path.
pub fn router(dir: Option<&Path>, logo: Option<StudyLogo>) -> Router {
    let files = files(dir);
    match logo {
        Some(logo) => Router::new()
            .route(
                LOGO_PATH,
                get(move || async move {
                    (
                        [
                            (header::CONTENT_TYPE, HeaderValue::from_static(logo.content_type)),
                            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
                        ],
                        logo.bytes.clone(),
                    )
                }),
            )
            .merge(files),
        None => files,
    }
}

fn files(dir: Option<&Path>) -> Router {
    match dir {
        None => {
            if !has_game_client() {
                tracing::warn!(
                    "this binary was built without the game client (static/pkg): /play cannot start the game"
                );
            }
            warm_once();
            Router::new().route("/{*path}", get(embedded)).fallback(not_found)
        }
        Some(dir) => Router::new().fallback_service(ServeDir::new(dir).fallback(not_found.into_service())),
    }
}

/// Compresses every embedded file that shrinks, in both encodings, once per
/// process and in the background: the first participant need not wait for
/// the WASM's Brotli (about a second).
fn warm_once() {
    static WARMED: std::sync::Once = std::sync::Once::new();
    WARMED.call_once(|| {
        if tokio::runtime::Handle::try_current().is_err() {
            return;
        }
        tokio::task::spawn_blocking(|| {
            for path in Embedded::iter() {
                let Some(file) = Embedded::get(&path) else {
                    continue;
                };
                if compression::worth_compressing(file.metadata.mimetype()) {
                    for encoding in [compression::Encoding::Brotli, compression::Encoding::Gzip] {
                        compression::cached((path.to_string(), encoding), &file.data);
                    }
                }
            }
        });
    });
}

/// The page `http::fallback` gives any other path that names nothing.
async fn not_found() -> Response {
    PageError::not_found().into_response()
}

/// One embedded file, with its type and an entity tag from its content:
/// browsers revalidate (`no-cache`, since the names carry no version) and a
/// file they already hold costs a 304 without a body. A text or WASM file
/// goes compressed when the browser takes it (Brotli, else gzip), each
/// compressed once per process and kept: the game's WASM is most of what a
/// participant downloads.
async fn embedded(UrlPath(path): UrlPath<String>, request: HeaderMap) -> Response {
    let Some(file) = Embedded::get(&path) else {
        return not_found().await;
    };
    let mimetype = file.metadata.mimetype();
    let compressible = compression::worth_compressing(mimetype);
    let encoding = compressible.then(|| compression::preferred(&request)).flatten();
    let body = match encoding {
        Some(encoding) => {
            let key = (path.clone(), encoding);
            let data = file.data.clone();
            tokio::task::spawn_blocking(move || compression::cached(key, &data))
                .await
                .expect("compressing does not panic")
        }
        None => Bytes::from(file.data.into_owned()),
    };
    let etag = entity_tag(&file.metadata.sha256_hash(), encoding);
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
    let content_type =
        HeaderValue::from_str(mimetype).unwrap_or(HeaderValue::from_static("application/octet-stream"));
    let mut response = (validators, [(header::CONTENT_TYPE, content_type)], body).into_response();
    let headers = response.headers_mut();
    if compressible {
        headers.append(header::VARY, HeaderValue::from_static("accept-encoding"));
    }
    if let Some(encoding) = encoding {
        headers.insert(
            header::CONTENT_ENCODING,
            HeaderValue::from_static(encoding.token()),
        );
    }
    response
}

/// A strong entity tag: the first 128 bits of the content's SHA-256, in
/// hex, and the encoding: each representation has its own tag.
fn entity_tag(sha256: &[u8; 32], encoding: Option<compression::Encoding>) -> String {
    let suffix = encoding.map(|e| format!("-{}", e.token())).unwrap_or_default();
    format!("\"{}{suffix}\"", crate::domain::hex(&sha256[..16]))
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
        let etag = entity_tag(&[0xab; 32], None);
        assert_eq!(etag, format!("\"{}\"", "ab".repeat(16)));
        let brotli = entity_tag(&[0xab; 32], Some(compression::Encoding::Brotli));
        assert_eq!(brotli, format!("\"{}-br\"", "ab".repeat(16)));
        assert!(!matches_any(&etag, &brotli));
        assert!(matches_any(&etag, &etag));
        assert!(matches_any(&format!("\"other\", W/{etag}"), &etag));
        assert!(matches_any("*", &etag));
        assert!(!matches_any("\"other\"", &etag));
        assert!(!matches_any("", &etag));
    }
}
