//! What goes over the wire compressed: the embedded static files (each
//! compressed once, with its own entity tag), the pages; never an event
//! stream.

use std::io::Read;

use reqwest::header::{ACCEPT_ENCODING, CONTENT_ENCODING, ETAG, IF_NONE_MATCH, VARY};
use reqwest::{Method, StatusCode};

use crate::helpers::{TestApp, spawn_app, spawn_app_with_server};

fn gunzip(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(bytes).read_to_end(&mut out).unwrap();
    out
}

fn unbrotli(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    brotli::Decompressor::new(bytes, 4096)
        .read_to_end(&mut out)
        .unwrap();
    out
}

async fn get(app: &TestApp, path: &str, accept: Option<&str>) -> reqwest::Response {
    let mut request = app.request(Method::GET, path);
    if let Some(accept) = accept {
        request = request.header(ACCEPT_ENCODING, accept);
    }
    request.send().await.unwrap()
}

fn vary_names(response: &reqwest::Response) -> String {
    response
        .headers()
        .get_all(VARY)
        .iter()
        .map(|v| v.to_str().unwrap().to_ascii_lowercase())
        .collect::<Vec<_>>()
        .join(", ")
}

#[tokio::test]
async fn an_embedded_file_goes_as_brotli_or_gzip_to_a_browser_that_takes_it_and_is_the_same_file() {
    let app = spawn_app_with_server(|server| server.static_dir = None, |_| {}).await;
    let plain = get(&app, "/static/game.js", None).await;
    assert_eq!(plain.status(), StatusCode::OK);
    assert!(plain.headers().get(CONTENT_ENCODING).is_none());
    assert!(vary_names(&plain).contains("accept-encoding"));
    let plain_tag = plain.headers()[ETAG].clone();
    let original = plain.bytes().await.unwrap();

    let brotli = get(&app, "/static/game.js", Some("gzip, deflate, br")).await;
    assert_eq!(brotli.headers()[CONTENT_ENCODING], "br");
    assert!(vary_names(&brotli).contains("accept-encoding"));
    let brotli_tag = brotli.headers()[ETAG].clone();
    assert_ne!(brotli_tag, plain_tag, "each representation has its own tag");
    let compressed = brotli.bytes().await.unwrap();
    assert!(compressed.len() < original.len());
    assert_eq!(unbrotli(&compressed), original);

    let gzip = get(&app, "/static/game.js", Some("gzip")).await;
    assert_eq!(gzip.headers()[CONTENT_ENCODING], "gzip");
    assert_eq!(gunzip(&gzip.bytes().await.unwrap()), original);

    // The browser's copy of the Brotli representation is still good.
    let again = app
        .request(Method::GET, "/static/game.js")
        .header(ACCEPT_ENCODING, "br")
        .header(IF_NONE_MATCH, brotli_tag)
        .send()
        .await
        .unwrap();
    assert_eq!(again.status(), StatusCode::NOT_MODIFIED);
}

#[tokio::test]
async fn a_page_goes_compressed_and_an_uncompressing_client_gets_it_plain() {
    let app = spawn_app().await;
    let plain = get(&app, "/", None).await;
    assert!(plain.headers().get(CONTENT_ENCODING).is_none());
    let original = plain.text().await.unwrap();
    assert!(original.contains("<html"), "{original}");

    let compressed = get(&app, "/", Some("gzip")).await;
    assert_eq!(compressed.headers()[CONTENT_ENCODING], "gzip");
    assert!(vary_names(&compressed).contains("accept-encoding"));
    let text = String::from_utf8(gunzip(&compressed.bytes().await.unwrap())).unwrap();
    assert_eq!(text, original);
}

#[tokio::test]
async fn an_event_stream_is_never_compressed() {
    let app = spawn_app().await;
    let response = app
        .admin(Method::GET, "/admin/api/overview/live")
        .header(ACCEPT_ENCODING, "gzip, br")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(response.headers()["content-type"], "text/event-stream");
    assert!(response.headers().get(CONTENT_ENCODING).is_none());
}

/// A streamed export goes compressed whole: the compression polls the body
/// after its end, which a bare `unfold` stream answered with a panic (an
/// empty 200 to a browser or `fetch` that takes gzip).
#[tokio::test]
async fn a_streamed_export_goes_compressed_whole() {
    let app = spawn_app().await;
    let plain = app
        .admin(Method::GET, "/admin/export/events.csv")
        .header(ACCEPT_ENCODING, "identity")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(plain.starts_with("session_id,"), "{plain}");
    let response = app
        .admin(Method::GET, "/admin/export/events.csv")
        .header(ACCEPT_ENCODING, "gzip")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let encoding = response
        .headers()
        .get(CONTENT_ENCODING)
        .map(|v| v.to_str().unwrap().to_owned());
    let bytes = response.bytes().await.unwrap();
    let text = match encoding.as_deref() {
        Some("gzip") => gunzip(&bytes),
        None => bytes.to_vec(),
        Some(other) => panic!("{other}"),
    };
    assert_eq!(String::from_utf8(text).unwrap(), plain);
}
