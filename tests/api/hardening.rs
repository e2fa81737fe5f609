//! The attacks of the hardening issue, each against the real server, each
//! now harmless: connections that never finish (slow loris, a trickled
//! body, idle keep-alive, too many at once), state-changing requests from
//! another site, and the admin sign-in (a revocable session, failed
//! authentication rate limited everywhere, nothing cached).
//!
//! Time is waited on by events (the server closing a socket) with generous
//! upper bounds, never measured tightly.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use reqwest::header::{ACCEPT, CACHE_CONTROL, CONTENT_TYPE, COOKIE, RETRY_AFTER, SET_COOKIE};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use sophie_server::Application;
use sophie_server::clock::Clock;
use sophie_server::config::{RateLimit, ServerSettings, Settings, StudyConfig};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::helpers::{TestApp, eventually, fetch_status, set_cookies, spawn_app, spawn_app_with_server};

const EVIL: &str = "https://evil.example";
const HOUR: u64 = 3600 * 1000;

fn addr(app: &TestApp) -> String {
    app.url.strip_prefix("http://").unwrap().to_owned()
}

/// Reads until the server closes the connection (or resets it), at most
/// `within`; `None` if it is still open then. Returns what was read.
async fn read_until_closed(stream: &mut (impl AsyncReadExt + Unpin), within: Duration) -> Option<Vec<u8>> {
    let mut answer = Vec::new();
    let read = async {
        let mut chunk = [0u8; 4096];
        loop {
            match stream.read(&mut chunk).await {
                Ok(0) | Err(_) => break,
                Ok(n) => answer.extend_from_slice(&chunk[..n]),
            }
        }
    };
    tokio::time::timeout(within, read).await.ok()?;
    Some(answer)
}

/// Reads one whole answer (headers and a `Content-Length` body) from a
/// connection that stays open.
async fn read_answer(stream: &mut TcpStream) -> String {
    let mut answer = Vec::new();
    let mut chunk = [0u8; 4096];
    let read = async {
        loop {
            let n = stream.read(&mut chunk).await.expect("a readable socket");
            assert!(
                n > 0,
                "closed before a whole answer: {:?}",
                String::from_utf8_lossy(&answer)
            );
            answer.extend_from_slice(&chunk[..n]);
            if let Some(end) = answer.windows(4).position(|w| w == b"\r\n\r\n") {
                let head = String::from_utf8_lossy(&answer[..end]).to_ascii_lowercase();
                let length: usize = head
                    .lines()
                    .find_map(|l| l.strip_prefix("content-length:"))
                    .map(|v| v.trim().parse().unwrap())
                    .unwrap_or(0);
                if answer.len() >= end + 4 + length {
                    return String::from_utf8_lossy(&answer).into_owned();
                }
            }
        }
    };
    tokio::time::timeout(Duration::from_secs(30), read)
        .await
        .expect("an answer")
}

fn status_of(answer: &str) -> u16 {
    answer
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no status line in {answer:?}"))
}

fn get_study(host: &str) -> String {
    format!("GET /api/study HTTP/1.1\r\nHost: {host}\r\n\r\n")
}

// ---- connections ----

#[tokio::test]
async fn a_slow_loris_is_cut_at_the_header_timeout_while_others_get_answers() {
    let timeout = Duration::from_millis(1000);
    let app = spawn_app_with_server(|s| s.connections.header_read_timeout_ms = 1000, |_| {}).await;
    let host = addr(&app);
    let stream = TcpStream::connect(&host).await.unwrap();
    let (mut reader, mut writer) = stream.into_split();
    // The request line, one byte a second, for as long as the socket takes it.
    let request = get_study(&host).into_bytes();
    let trickle = tokio::spawn(async move {
        for byte in request {
            if writer.write_all(&[byte]).await.is_err() {
                return;
            }
            // The behaviour under test: a client this slow is cut.
            tokio::time::sleep(Duration::from_secs(1)).await;
        }
    });
    let started = Instant::now();
    let closed = read_until_closed(&mut reader, 30 * timeout);
    let others = async {
        let mut answered = 0;
        while answered < 3 {
            let response = app.request(Method::GET, "/api/study").send().await.unwrap();
            assert_eq!(response.status(), StatusCode::OK);
            answered += 1;
        }
        answered
    };
    let (closed, answered) = tokio::join!(closed, others);
    let answer = closed.expect("the slow client is cut");
    assert!(answer.is_empty(), "no answer to half a request: {answer:?}");
    assert!(
        started.elapsed() < 10 * timeout,
        "cut within the timeout (generously): {:?}",
        started.elapsed()
    );
    assert_eq!(answered, 3, "another client got its answers meanwhile");
    trickle.abort();
}

#[tokio::test]
async fn a_body_sent_a_byte_a_second_is_cut_at_the_body_timeout() {
    let timeout = Duration::from_millis(1000);
    let app = spawn_app_with_server(|s| s.connections.request_body_timeout_ms = 1000, |_| {}).await;
    let before = app.dump().await;
    let host = addr(&app);
    let body = r#"{"consent": true}"#;
    let stream = TcpStream::connect(&host).await.unwrap();
    let (mut reader, mut writer) = stream.into_split();
    let head = format!(
        "POST /api/sessions HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    writer.write_all(head.as_bytes()).await.unwrap();
    let trickle = tokio::spawn(async move {
        for byte in body.bytes() {
            if writer.write_all(&[byte]).await.is_err() {
                return;
            }
            // The behaviour under test: a body this slow is cut.
            tokio::time::sleep(Duration::from_secs(1)).await;
        }
    });
    let started = Instant::now();
    let answer = read_until_closed(&mut reader, 30 * timeout)
        .await
        .expect("the slow body is cut");
    let answer = String::from_utf8_lossy(&answer);
    assert!(started.elapsed() < 10 * timeout, "{:?}", started.elapsed());
    assert_eq!(status_of(&answer), 408, "{answer}");
    assert!(answer.contains(r#""error":"body_timeout""#), "{answer}");
    assert_eq!(app.dump().await, before, "nothing of it is stored");
    trickle.abort();
}

#[tokio::test]
async fn an_idle_kept_alive_connection_is_closed_after_the_idle_timeout() {
    let idle = Duration::from_millis(1000);
    let app = spawn_app_with_server(
        |s| {
            s.connections.idle_timeout_ms = 1000;
            s.connections.header_read_timeout_ms = 60_000;
        },
        |_| {},
    )
    .await;
    let host = addr(&app);
    let mut stream = TcpStream::connect(&host).await.unwrap();
    // Kept alive: a second request on the same connection is answered.
    for _ in 0..2 {
        stream.write_all(get_study(&host).as_bytes()).await.unwrap();
        assert_eq!(status_of(&read_answer(&mut stream).await), 200);
    }
    let idle_since = Instant::now();
    let rest = read_until_closed(&mut stream, Duration::from_secs(60))
        .await
        .expect("the idle connection is closed");
    assert!(rest.is_empty());
    assert!(
        idle_since.elapsed() < 20 * idle,
        "closed by the idle timeout, long before the header timeout: {:?}",
        idle_since.elapsed()
    );
}

#[tokio::test]
async fn a_connection_beyond_the_bound_gets_a_503_and_is_closed() {
    let app = spawn_app_with_server(|s| s.connections.max_connections = 2, |_| {}).await;
    let host = addr(&app);
    let mut open = Vec::new();
    for _ in 0..2 {
        let mut stream = TcpStream::connect(&host).await.unwrap();
        stream.write_all(get_study(&host).as_bytes()).await.unwrap();
        assert_eq!(status_of(&read_answer(&mut stream).await), 200);
        open.push(stream);
    }
    let mut third = TcpStream::connect(&host).await.unwrap();
    third.write_all(get_study(&host).as_bytes()).await.unwrap();
    let answer = read_until_closed(&mut third, Duration::from_secs(30))
        .await
        .expect("the refused connection is closed");
    let answer = String::from_utf8_lossy(&answer).into_owned();
    assert_eq!(status_of(&answer), 503, "{answer}");
    let lower = answer.to_ascii_lowercase();
    assert!(lower.contains("retry-after:"), "{answer}");
    assert!(lower.contains("content-type: application/json"), "{answer}");
    let body: Value = serde_json::from_str(answer.split_once("\r\n\r\n").unwrap().1).unwrap();
    assert_eq!(body["error"], "too_many_connections");
    // The bound counts open connections: once one closes, a new one is served.
    drop(open.pop());
    let host = &host;
    eventually(
        "a place frees up once a connection closes",
        Duration::from_secs(30),
        || async move {
            let mut stream = TcpStream::connect(host).await.unwrap();
            stream.write_all(get_study(host).as_bytes()).await.unwrap();
            status_of(&read_until_closed_or_answer(&mut stream).await) == 200
        },
    )
    .await;
}

/// One answer, whether the connection stays open (200) or is closed (503).
async fn read_until_closed_or_answer(stream: &mut TcpStream) -> String {
    let mut answer = Vec::new();
    let mut chunk = [0u8; 4096];
    loop {
        match stream.read(&mut chunk).await {
            Ok(0) | Err(_) => break,
            Ok(n) => answer.extend_from_slice(&chunk[..n]),
        }
        let text = String::from_utf8_lossy(&answer);
        if let Some((head, body)) = text.split_once("\r\n\r\n") {
            let length: usize = head
                .to_ascii_lowercase()
                .lines()
                .find_map(|l| {
                    l.strip_prefix("content-length:")
                        .map(|v| v.trim().parse().unwrap())
                })
                .unwrap_or(0);
            if body.len() >= length {
                break;
            }
        }
    }
    String::from_utf8_lossy(&answer).into_owned()
}

// ---- cross-site requests ----

/// Signs in by the form; returns the admin cookie (`name=value`).
async fn sign_in(app: &TestApp) -> String {
    let response = app
        .post_form("/admin/login", "", &[("token", app.admin_token.as_str())])
        .await;
    assert_eq!(response.status(), StatusCode::SEE_OTHER);
    let cookie = set_cookies(&response).join("; ");
    assert!(cookie.starts_with("sophie_admin="), "{cookie}");
    cookie
}

/// What a browser on another site adds (each alone, and both).
fn from_another_site() -> Vec<Vec<(&'static str, &'static str)>> {
    vec![
        vec![("origin", EVIL), ("sec-fetch-site", "cross-site")],
        vec![("origin", EVIL)],
        vec![("sec-fetch-site", "cross-site")],
        vec![("sec-fetch-site", "same-site")],
        vec![("origin", "null")],
    ]
}

/// `request` with `headers` added.
fn with_headers(mut request: reqwest::RequestBuilder, headers: &[(&str, &str)]) -> reqwest::RequestBuilder {
    for (name, value) in headers {
        request = request.header(*name, *value);
    }
    request
}

/// Makes a request afresh, for each time it is sent.
type MakeRequest<'a> = Box<dyn Fn() -> reqwest::RequestBuilder + 'a>;

/// Sends `request` with each of [`from_another_site`]'s headers: 403 (a
/// page or JSON), and the database unchanged.
async fn check_refused(app: &TestApp, what: &str, make: impl Fn() -> reqwest::RequestBuilder, page: bool) {
    let before = app.dump().await;
    for headers in from_another_site() {
        let response = with_headers(make(), &headers).send().await.unwrap();
        assert_eq!(
            response.status(),
            StatusCode::FORBIDDEN,
            "{what} with {headers:?}"
        );
        let content_type = response.headers()[CONTENT_TYPE].to_str().unwrap().to_owned();
        if page {
            assert!(content_type.starts_with("text/html"), "{what}: {content_type}");
        } else {
            assert_eq!(content_type, "application/json", "{what}");
            let body: Value = response.json().await.unwrap();
            assert_eq!(body["error"], "cross_site", "{what}: {body}");
        }
        assert_eq!(
            app.dump().await,
            before,
            "{what} with {headers:?}: the database changed"
        );
    }
}

#[tokio::test]
async fn cross_site_posts_are_refused_and_change_nothing() {
    let app = spawn_app().await;
    // A participant's browser, and a session of the API.
    let consent = app.browser_consent("").await;
    let participant = set_cookies(&consent).join("; ");
    let session = app.surveyed_session(Some("winner@example.org")).await;
    let admin = sign_in(&app).await;
    let exclude = format!("/admin/sessions/{}/exclude", session.id);
    // Each attack: what it is, how to make its request, and whether the
    // refusal is a page (else JSON).
    let attacks: Vec<(&str, MakeRequest<'_>, bool)> = vec![
        // The attacks of the issue: no Content-Type, the browser's cookie.
        (
            "POST /withdraw",
            Box::new(|| app.with_cookie(Method::POST, "/withdraw", &participant).body("")),
            true,
        ),
        (
            "POST /admin/sessions/{id}/exclude",
            Box::new(|| {
                app.with_cookie(Method::POST, &exclude, &admin)
                    .body(r#"{"reason": "a click on another site"}"#)
            }),
            false,
        ),
        (
            "POST /admin/raffle/draw",
            Box::new(|| {
                app.with_cookie(Method::POST, "/admin/raffle/draw", &admin)
                    .body(r#"{"winners": 1}"#)
            }),
            false,
        ),
        // The other state-changing kinds: JSON with its type, a DELETE, the forms.
        (
            "POST /admin/raffle/draw as JSON",
            Box::new(|| {
                app.with_cookie(Method::POST, "/admin/raffle/draw", &admin)
                    .json(&json!({"winners": 1}))
            }),
            false,
        ),
        (
            "DELETE /admin/sessions/{id}/exclude",
            Box::new(|| app.with_cookie(Method::DELETE, &exclude, &admin)),
            false,
        ),
        (
            "DELETE /api/sessions/{id}",
            Box::new(|| app.session_api(Method::DELETE, &session, "")),
            false,
        ),
        ("POST /api/sessions", Box::new(|| app.new_session()), false),
        (
            "POST /consent",
            Box::new(|| app.request(Method::POST, "/consent").form(&[("choice", "agree")])),
            true,
        ),
        (
            "POST /admin/logout",
            Box::new(|| app.with_cookie(Method::POST, "/admin/logout", &admin)),
            true,
        ),
        (
            "POST /admin/login",
            Box::new(|| {
                app.request(Method::POST, "/admin/login")
                    .form(&[("token", app.admin_token.as_str())])
            }),
            true,
        ),
    ];
    for (what, make, page) in attacks {
        check_refused(&app, what, make, page).await;
    }
    // Still signed in, still there.
    assert_eq!(overview_status(&app, &admin).await, StatusCode::OK);
    // Reading from another site is not changing anything: it passes.
    let page = app
        .with_cookie(Method::GET, "/withdraw", &participant)
        .header("origin", EVIL)
        .header("sec-fetch-site", "cross-site");
    assert_eq!(fetch_status(page).await, StatusCode::OK);
}

#[tokio::test]
async fn same_origin_requests_and_requests_without_origin_still_work() {
    let app = spawn_app().await;
    let admin = sign_in(&app).await;
    let own_origin = app.url.clone();
    for (i, headers) in [
        vec![("origin", own_origin.as_str())],
        vec![("sec-fetch-site", "same-origin"), ("origin", own_origin.as_str())],
        vec![("sec-fetch-site", "none")],
        vec![],
    ]
    .into_iter()
    .enumerate()
    {
        let session = app.consent().await;
        let exclude = app
            .with_cookie(
                Method::POST,
                &format!("/admin/sessions/{}/exclude", session.id),
                &admin,
            )
            .json(&json!({"reason": "a test"}));
        assert_eq!(
            fetch_status(with_headers(exclude, &headers)).await,
            StatusCode::OK,
            "{headers:?}"
        );
        // The participant's withdrawal by the form, from the page itself.
        let consent = app.browser_consent("").await;
        let cookie = set_cookies(&consent).join("; ");
        let withdraw = app.with_cookie(Method::POST, "/withdraw", &cookie).body("");
        let response = with_headers(withdraw, &headers).send().await.unwrap();
        assert!(
            response.status().is_redirection() || response.status().is_success(),
            "{i}: {}",
            response.status()
        );
        let html = app.browser_get("/withdraw", &cookie).await.text().await.unwrap();
        assert!(!html.contains("Delete my data"), "{i}: withdrawn");
    }
    // A bot with a bearer token and no Origin: the raffle draw.
    let draw = app
        .admin(Method::POST, "/admin/raffle/draw")
        .json(&json!({"winners": 1}));
    assert_eq!(fetch_status(draw).await, StatusCode::OK);
}

#[tokio::test]
async fn a_json_body_without_a_content_type_is_415_and_no_body_stays_fine() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let before = app.dump().await;
    let exclude = format!("/admin/sessions/{}/exclude", session.id);
    for (method, path, body) in [
        (Method::POST, "/api/sessions".to_owned(), r#"{"consent": true}"#),
        (Method::POST, exclude.clone(), r#"{"reason": "untyped"}"#),
        (Method::POST, "/admin/raffle/draw".to_owned(), r#"{"winners": 1}"#),
    ] {
        let response = app.admin(method, &path).body(body).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE, "{path}");
        let answer: Value = response.json().await.unwrap();
        assert_eq!(answer["error"], "unsupported_media_type", "{path}");
        assert!(answer["message"].as_str().unwrap().contains("application/json"));
        assert_eq!(app.dump().await, before, "{path}");
    }
    // No body at all is no body: `{}` (a missing reason), an undone exclusion.
    let no_reason = app.admin(Method::POST, &exclude).send().await.unwrap();
    assert_eq!(no_reason.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let include = app.admin(Method::DELETE, &exclude).send().await.unwrap();
    assert_eq!(include.status(), StatusCode::OK);
}

// ---- the admin's sign-in ----

#[tokio::test]
async fn a_signed_out_cookie_is_401() {
    let app = spawn_app().await;
    let cookie = sign_in(&app).await;
    assert!(!cookie.contains(&app.admin_token), "the cookie is not the token");
    let overview = || app.with_cookie(Method::GET, "/admin/api/overview", &cookie);
    assert_eq!(overview().send().await.unwrap().status(), StatusCode::OK);
    let logout = app
        .with_cookie(Method::POST, "/admin/logout", &cookie)
        .send()
        .await
        .unwrap();
    assert_eq!(logout.status(), StatusCode::SEE_OTHER);
    assert_eq!(set_cookies(&logout), ["sophie_admin="], "the cookie is cleared");
    // The same cookie, kept by someone: refused everywhere.
    let after = overview().send().await.unwrap();
    assert_eq!(after.status(), StatusCode::UNAUTHORIZED);
    assert_eq!(after.json::<Value>().await.unwrap()["error"], "unauthorized");
    let export = app.browser_get("/admin/export/sessions.csv", &cookie).await;
    assert_eq!(export.status(), StatusCode::UNAUTHORIZED);
    let page = app
        .with_cookie(Method::GET, "/admin", &cookie)
        .header(ACCEPT, "text/html")
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), StatusCode::UNAUTHORIZED);
    assert_eq!(
        set_cookies(&page),
        ["sophie_admin="],
        "a refused cookie is cleared"
    );
    assert!(page.text().await.unwrap().contains("action=\"/admin/login\""));
    // Another sign-in is not touched by this one's end.
    let other = sign_in(&app).await;
    let again = sign_in(&app).await;
    app.with_cookie(Method::POST, "/admin/logout", &again)
        .send()
        .await
        .unwrap();
    assert_eq!(overview_status(&app, &other).await, StatusCode::OK);
}

#[tokio::test]
async fn a_sign_in_ends_after_twelve_hours() {
    let app = spawn_app().await;
    let cookie = sign_in(&app).await;
    app.clock.advance(time::Duration::hours(11));
    let overview = || app.with_cookie(Method::GET, "/admin/api/overview", &cookie);
    assert_eq!(overview().send().await.unwrap().status(), StatusCode::OK);
    app.clock.advance(time::Duration::hours(1));
    assert_eq!(
        overview().send().await.unwrap().status(),
        StatusCode::UNAUTHORIZED
    );
}

/// A server on `db` with the admin token `token`, stopped by the sender.
async fn serve_with_token(
    db: &std::path::Path,
    token: &str,
) -> (
    String,
    tokio::sync::oneshot::Sender<()>,
    tokio::task::JoinHandle<()>,
) {
    let server = ServerSettings {
        addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        db: crate::helpers::study_db(db),
        admin_token: Some(token.to_owned().into()),
        ..ServerSettings::default()
    };
    let settings = Settings {
        server,
        study: StudyConfig::default(),
    };
    let app = Application::build_with_clock(settings, Clock::System)
        .await
        .unwrap();
    let url = app.url();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let running = tokio::spawn(async move {
        app.run_until(async {
            let _ = stopped.await;
        })
        .await
        .unwrap();
    });
    (url, stop, running)
}

#[tokio::test]
async fn a_sign_in_from_before_the_admin_token_changed_is_401() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    let client = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let (url, stop, running) = serve_with_token(&db, "the-first-admin-token-0123456789").await;
    let login = client
        .post(format!("{url}/admin/login"))
        .form(&[("token", "the-first-admin-token-0123456789")])
        .send()
        .await
        .unwrap();
    let cookie = set_cookies(&login).join("; ");
    let overview = |url: &str| {
        client
            .get(format!("{url}/admin/api/overview"))
            .header(COOKIE, &cookie)
            .send()
    };
    assert_eq!(overview(&url).await.unwrap().status(), StatusCode::OK);
    stop.send(()).unwrap();
    running.await.unwrap();
    // The same database, a new token: every earlier sign-in is revoked.
    let (url, stop, running) = serve_with_token(&db, "the-second-admin-token-987654321").await;
    assert_eq!(overview(&url).await.unwrap().status(), StatusCode::UNAUTHORIZED);
    stop.send(()).unwrap();
    running.await.unwrap();
    // Revoked for good: the first token again does not bring it back.
    let (url, stop, running) = serve_with_token(&db, "the-first-admin-token-0123456789").await;
    assert_eq!(overview(&url).await.unwrap().status(), StatusCode::UNAUTHORIZED);
    stop.send(()).unwrap();
    running.await.unwrap();
}

#[tokio::test]
async fn wrong_admin_credentials_on_any_admin_route_run_into_the_sign_in_limit() {
    let app = spawn_app_with_server(|s| s.rate_limits.admin_login = RateLimit::new(5, HOUR), |_| {}).await;
    let session = app.consent().await;
    let exclude = format!("/admin/sessions/{}/exclude", session.id);
    let wrong = |method: Method, path: &str| app.request(method, path).bearer_auth("not-the-admin-token");
    let before = app.dump().await;
    let guesses = [
        wrong(Method::GET, "/admin/api/overview"),
        wrong(Method::GET, "/admin/export/sessions.csv"),
        wrong(Method::POST, "/admin/raffle/draw").json(&json!({"winners": 1})),
        wrong(Method::DELETE, &exclude),
        wrong(Method::GET, "/admin/analysis"),
    ];
    for guess in guesses {
        assert_eq!(guess.send().await.unwrap().status(), StatusCode::UNAUTHORIZED);
    }
    for (what, request, page) in [
        (
            "a script's guess",
            wrong(Method::GET, "/admin/export/events.csv"),
            false,
        ),
        (
            "a browser's guess",
            wrong(Method::GET, "/admin").header(ACCEPT, "text/html"),
            true,
        ),
        (
            "a wrong cookie",
            app.with_cookie(
                Method::GET,
                "/admin/api/overview",
                "sophie_admin=0123456789abcdef0123456789abcdef",
            ),
            false,
        ),
        (
            "the sign-in form, even with the right token",
            app.request(Method::POST, "/admin/login")
                .form(&[("token", app.admin_token.as_str())]),
            true,
        ),
    ] {
        let response = request.send().await.unwrap();
        assert_eq!(response.status(), StatusCode::TOO_MANY_REQUESTS, "{what}");
        let wait: u64 = response.headers()[RETRY_AFTER].to_str().unwrap().parse().unwrap();
        assert!(wait >= 1, "{what}");
        let content_type = response.headers()[CONTENT_TYPE].to_str().unwrap().to_owned();
        if page {
            assert!(content_type.starts_with("text/html"), "{what}: {content_type}");
        } else {
            assert_eq!(content_type, "application/json", "{what}");
            assert_eq!(response.json::<Value>().await.unwrap()["error"], "rate_limited");
        }
    }
    assert_eq!(app.dump().await, before, "nothing of the guesses is stored");
    // The right bearer token is never limited.
    let right = app.admin(Method::GET, "/admin/api/overview");
    assert_eq!(fetch_status(right).await, StatusCode::OK);
}

#[tokio::test]
async fn every_admin_answer_is_no_store() {
    let app = spawn_app().await;
    app.surveyed_session(None).await;
    let cookie = sign_in(&app).await;
    let no_store = |what: &str, response: &reqwest::Response| {
        assert_eq!(
            response.headers().get(CACHE_CONTROL).map(|v| v.to_str().unwrap()),
            Some("no-store"),
            "{what}"
        );
    };
    for path in [
        "/admin",
        "/admin/",
        "/admin/api/overview",
        "/admin/export/sessions.csv",
        "/admin/export/measures.csv",
        "/admin/export/codebook?format=json",
        "/admin/raffle/export.csv",
        "/admin/analysis",
        "/admin/analysis?format=csv",
        "/admin/analysis/figures/measure-trials.svg",
        "/admin/nothing-here",
    ] {
        let response = app.admin(Method::GET, path).send().await.unwrap();
        assert!(
            response.status().is_success() || response.status() == StatusCode::NOT_FOUND,
            "{path}"
        );
        no_store(path, &response);
        no_store(path, &app.browser_get(path, &cookie).await);
    }
    no_store(
        "the sign-in form",
        &app.request(Method::GET, "/admin/login").send().await.unwrap(),
    );
    no_store(
        "a 401",
        &app.request(Method::GET, "/admin/api/overview")
            .send()
            .await
            .unwrap(),
    );
    let login = app
        .post_form("/admin/login", "", &[("token", app.admin_token.as_str())])
        .await;
    no_store("the sign-in", &login);
    assert!(login.headers().get_all(SET_COOKIE).iter().count() == 1);
}

/// What the admin overview answers to this cookie.
async fn overview_status(app: &TestApp, cookie: &str) -> StatusCode {
    app.with_cookie(Method::GET, "/admin/api/overview", cookie)
        .send()
        .await
        .unwrap()
        .status()
}
