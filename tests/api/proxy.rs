//! The server behind a reverse proxy (issue 13): a trusted proxy's
//! `X-Forwarded-For` names the client the rate limits count, an untrusted
//! peer's is ignored; a `public_url`'s path prefix is on every link,
//! redirect and cookie, and `https` makes cookies `Secure`.

use std::path::{Path, PathBuf};

use reqwest::header::{LOCATION, SET_COOKIE};
use reqwest::{Method, StatusCode};
use serde_json::json;
use sophie_server::config::PublicUrl;

use crate::helpers::{Served, TestApp, serve_command, spawn_app_with_server};

/// A study file that lets each client consent once an hour.
fn one_consent_per_client(dir: &Path) -> PathBuf {
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        "[server.rate_limits]\nconsent = { burst = 1, replenish_ms = 3600000 }\n",
    )
    .unwrap();
    study
}

/// `sophie serve` with that study file and these flags.
fn serve_with(dir: &Path, flags: &[&str]) -> Served {
    let study = one_consent_per_client(dir);
    serve_command(&dir.join("study.db"))
        .arg("--study")
        .arg(study)
        .args(flags.iter().copied())
        .start()
        .expect("sophie serve starts")
}

/// The statuses of `POST /api/sessions` from each of these forwarded clients, in turn.
async fn consents_forwarded_for(served: &Served, clients: &[&str]) -> Vec<StatusCode> {
    let http = reqwest::Client::new();
    let mut statuses = Vec::new();
    for client in clients {
        let response = http
            .post(format!("{}/api/sessions", served.url()))
            .header("x-forwarded-for", *client)
            .json(&json!({"consent": true}))
            .send()
            .await
            .unwrap();
        statuses.push(response.status());
    }
    statuses
}

#[tokio::test]
async fn behind_a_trusted_proxy_each_forwarded_client_has_its_own_bucket() {
    let dir = tempfile::tempdir().unwrap();
    let served = serve_with(dir.path(), &["--trusted-proxy", "127.0.0.1"]);
    let statuses = consents_forwarded_for(
        &served,
        &["192.0.2.1", "192.0.2.1", "192.0.2.2", "198.51.100.7, 192.0.2.3"],
    )
    .await;
    assert_eq!(
        statuses,
        [
            StatusCode::CREATED,
            StatusCode::TOO_MANY_REQUESTS,
            StatusCode::CREATED,
            StatusCode::CREATED
        ],
        "one bucket per forwarded client"
    );
}

#[tokio::test]
async fn without_a_trusted_proxy_x_forwarded_for_is_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let served = serve_with(dir.path(), &[]);
    let statuses = consents_forwarded_for(&served, &["192.0.2.1", "192.0.2.2"]).await;
    assert_eq!(
        statuses,
        [StatusCode::CREATED, StatusCode::TOO_MANY_REQUESTS],
        "one bucket: the peer's"
    );
    // A proxy on another address is not this one.
    let dir = tempfile::tempdir().unwrap();
    let served = serve_with(dir.path(), &["--trusted-proxy", "10.0.0.0/8"]);
    let statuses = consents_forwarded_for(&served, &["192.0.2.1", "192.0.2.2"]).await;
    assert_eq!(statuses, [StatusCode::CREATED, StatusCode::TOO_MANY_REQUESTS]);
}

/// A loopback port free a moment ago, for a server whose public URL names its port.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn cookie_named<'r>(response: &'r reqwest::Response, name: &str) -> &'r str {
    response
        .headers()
        .get_all(SET_COOKIE)
        .iter()
        .map(|v| v.to_str().unwrap())
        .find(|c| c.starts_with(&format!("{name}=")))
        .unwrap_or_else(|| panic!("no {name} cookie"))
}

fn no_redirects() -> reqwest::Client {
    reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap()
}

#[tokio::test]
async fn under_a_public_url_every_link_redirect_and_cookie_carries_its_prefix() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let public = format!("http://127.0.0.1:{port}/study");
    let served = serve_command(&dir.path().join("study.db"))
        .port(port)
        .args(["--public-url", &public])
        .start()
        .expect("sophie serve starts");
    assert!(
        served
            .admin_line()
            .is_some_and(|line| line.starts_with(&format!("admin: {public}/admin "))),
        "{:?}",
        served.admin_line()
    );
    let http = no_redirects();
    let base = served.url();
    // The proxy may pass the prefix on or strip it.
    for start in [
        format!("{base}/study/"),
        format!("{base}/study"),
        format!("{base}/"),
    ] {
        let intro = http.get(&start).send().await.unwrap();
        assert_eq!(intro.status(), StatusCode::OK, "{start}");
        let html = intro.text().await.unwrap();
        for link in [
            "href=\"/study/consent\"",
            "href=\"/study/static/site.css\"",
            "href=\"/study/withdraw\"",
            "href=\"/study/\"",
            "<meta name=\"sophie-base\" content=\"/study\">",
        ] {
            assert!(html.contains(link), "{start}: {link} in {html}");
        }
        assert!(!html.contains("href=\"/consent\""), "{html}");
    }

    let consent = http
        .post(format!("{base}/study/consent"))
        .form(&[("choice", "agree")])
        .send()
        .await
        .unwrap();
    assert_eq!(consent.status(), StatusCode::SEE_OTHER);
    assert_eq!(consent.headers()[LOCATION], "/study/play");
    let session = cookie_named(&consent, "sophie_session");
    assert!(session.contains("; Path=/study;"), "{session}");
    assert!(
        !session.to_ascii_lowercase().contains("secure"),
        "http: {session}"
    );
    let cookie = session.split(';').next().unwrap().to_owned();

    let play = http
        .get(format!("{base}/study/play"))
        .header("cookie", &cookie)
        .send()
        .await
        .unwrap();
    assert_eq!(play.status(), StatusCode::OK);
    let html = play.text().await.unwrap();
    assert!(html.contains("data-base=\"/study\""), "{html}");
    assert!(html.contains("src=\"/study/static/game.js\""), "{html}");

    // A page of the flow it is not yet at sends it back under the prefix.
    let survey = http
        .get(format!("{base}/study/survey"))
        .header("cookie", &cookie)
        .send()
        .await
        .unwrap();
    if survey.status().is_redirection() {
        assert!(
            survey.headers()[LOCATION]
                .to_str()
                .unwrap()
                .starts_with("/study/")
        );
    }
    // The error page's link, too.
    let missing = http.get(format!("{base}/study/nowhere")).send().await.unwrap();
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
    assert!(missing.text().await.unwrap().contains("href=\"/study/\""));
}

async fn https_app() -> TestApp {
    spawn_app_with_server(
        |server| {
            server.public_url = Some(PublicUrl::parse("https://study.example.org/kitchen").unwrap());
        },
        |_| {},
    )
    .await
}

#[tokio::test]
async fn an_https_public_url_makes_every_cookie_secure_under_the_prefix() {
    let app = https_app().await;
    let consent = app
        .request(Method::POST, "/kitchen/consent")
        .form(&[("choice", "agree")])
        .send()
        .await
        .unwrap();
    assert_eq!(consent.status(), StatusCode::SEE_OTHER);
    assert_eq!(consent.headers()[LOCATION], "/kitchen/play");
    let session = cookie_named(&consent, "sophie_session");
    assert!(session.contains("; Path=/kitchen;"), "{session}");
    assert!(session.ends_with("; Secure"), "{session}");

    let login = app
        .request(Method::POST, "/kitchen/admin/login")
        .form(&[("token", app.admin_token.as_str())])
        .send()
        .await
        .unwrap();
    assert_eq!(login.status(), StatusCode::SEE_OTHER);
    assert_eq!(login.headers()[LOCATION], "/kitchen/admin");
    let admin = cookie_named(&login, "sophie_admin");
    assert!(admin.contains("; Path=/kitchen/admin;"), "{admin}");
    assert!(admin.ends_with("; Secure"), "{admin}");

    let overview = app
        .request(Method::GET, "/kitchen/admin")
        .bearer_auth(&app.admin_token)
        .send()
        .await
        .unwrap();
    let html = overview.text().await.unwrap();
    for link in [
        "href=\"/kitchen/admin/export/sessions.csv\"",
        "action=\"/kitchen/admin/logout\"",
        "src=\"/kitchen/static/admin.js\"",
    ] {
        assert!(html.contains(link), "{link} in {html}");
    }
}

#[tokio::test]
async fn without_a_public_url_nothing_has_a_prefix() {
    let app = spawn_app_with_server(|_| {}, |_| {}).await;
    let html = app
        .request(Method::GET, "/")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains("href=\"/consent\""), "{html}");
    assert!(
        html.contains("<meta name=\"sophie-base\" content=\"\">"),
        "{html}"
    );
    let consent = app
        .request(Method::POST, "/consent")
        .form(&[("choice", "agree")])
        .send()
        .await
        .unwrap();
    assert_eq!(consent.headers()[LOCATION], "/play");
    assert!(cookie_named(&consent, "sophie_session").contains("; Path=/;"));
    assert_eq!(
        app.request(Method::GET, "/study/").send().await.unwrap().status(),
        StatusCode::NOT_FOUND
    );
}
