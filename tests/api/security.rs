//! Issue 6, bad input and security, from outside: the security headers on
//! every response, pages that run under the Content-Security-Policy, the
//! cookies' attributes, the rate limits, participant text escaped on every
//! page, an admin token that never reaches a log, and the session tokens.

use std::collections::HashSet;
use std::net::IpAddr;
use std::process::Command;
use std::time::Duration;

use api_client::served::{Output, Served};

use reqwest::header::{
    ACCEPT, CONTENT_SECURITY_POLICY, CONTENT_TYPE, COOKIE, REFERRER_POLICY, RETRY_AFTER, SET_COOKIE,
    X_CONTENT_TYPE_OPTIONS, X_FRAME_OPTIONS,
};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use sophie_server::config::RateLimit;

use crate::helpers::{
    Session, TestApp, answers, browser_at_play, browser_at_the_survey, browser_plays, eventually, fetch_text,
    set_cookies, short_plan, spawn_app, spawn_app_with_server,
};

// ---- security headers and the Content-Security-Policy ----

fn check_security_headers(what: &str, response: &reqwest::Response) {
    let header = |name: reqwest::header::HeaderName| {
        response
            .headers()
            .get(&name)
            .map(|v| v.to_str().unwrap().to_owned())
            .unwrap_or_else(|| panic!("{what}: no {name} header"))
    };
    let csp = header(CONTENT_SECURITY_POLICY);
    let directive = |name: &str| {
        csp.split(';')
            .map(str::trim)
            .find(|d| d.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("{what}: no {name} in {csp}"))
            .to_owned()
    };
    assert_eq!(
        directive("script-src"),
        "script-src 'self' 'wasm-unsafe-eval'",
        "{what}"
    );
    assert_eq!(directive("style-src"), "style-src 'self'", "{what}");
    assert_eq!(directive("default-src"), "default-src 'self'", "{what}");
    assert_eq!(directive("object-src"), "object-src 'none'", "{what}");
    assert_eq!(directive("frame-ancestors"), "frame-ancestors 'none'", "{what}");
    assert!(!csp.contains("unsafe-inline"), "{what}: {csp}");
    assert_eq!(header(X_CONTENT_TYPE_OPTIONS), "nosniff", "{what}");
    assert_eq!(header(REFERRER_POLICY), "no-referrer", "{what}");
    assert_eq!(header(X_FRAME_OPTIONS), "DENY", "{what}");
}

#[tokio::test]
async fn every_response_carries_the_security_headers() {
    let app = spawn_app().await;
    std::fs::write(app.static_dir.join("site.css"), "body {}").unwrap();
    let session = app.consent().await;
    let requests = vec![
        ("a page", app.request(Method::GET, "/")),
        ("the consent form", app.request(Method::GET, "/consent")),
        ("a redirect", app.request(Method::GET, "/play")),
        ("the API", app.request(Method::GET, "/api/study")),
        ("a session", app.session_api(Method::GET, &session, "")),
        ("an API 404", app.request(Method::GET, "/api/nothing")),
        ("a page 404", app.request(Method::GET, "/nothing")),
        ("a 405", app.request(Method::PUT, "/api/sessions")),
        (
            "a 400",
            app.request(Method::POST, "/api/sessions")
                .header(CONTENT_TYPE, "application/json")
                .body("{"),
        ),
        (
            "a 415",
            app.request(Method::POST, "/api/sessions")
                .header(CONTENT_TYPE, "text/plain")
                .body("{}"),
        ),
        ("an admin 401", app.request(Method::GET, "/admin/api/overview")),
        ("the admin page", app.admin(Method::GET, "/admin")),
        ("an export", app.admin(Method::GET, "/admin/export/sessions.csv")),
        (
            "the OpenAPI document",
            app.request(Method::GET, "/api/openapi.json"),
        ),
        ("a static file", app.request(Method::GET, "/static/site.css")),
        (
            "a missing static file",
            app.request(Method::GET, "/static/none.js"),
        ),
    ];
    for (what, request) in requests {
        let response = request.send().await.unwrap();
        check_security_headers(what, &response);
    }
}

/// The inline code of a page that the policy would block: `<script>`
/// without `src`, `<style>`, `style=` and `on...=` attributes.
fn inline_code(html: &str) -> Vec<String> {
    let lower = html.to_ascii_lowercase();
    let mut found = Vec::new();
    for (i, _) in lower.match_indices("<script") {
        let tag = &lower[i..i + lower[i..].find('>').unwrap()];
        if !tag.contains(" src=") {
            found.push(tag.to_owned());
        }
    }
    if lower.contains("<style") {
        found.push("<style>".to_owned());
    }
    // Attributes: inside tags only, preceded by whitespace.
    for tag in lower
        .split('<')
        .skip(1)
        .map(|t| t.split('>').next().unwrap_or(""))
    {
        for word in tag.split_whitespace().skip(1) {
            let name = word.split('=').next().unwrap_or("");
            let is_handler = name.len() > 2 && name.starts_with("on") && word.contains('=');
            if name == "style" || is_handler {
                found.push(format!("<{tag}>"));
            }
        }
    }
    found
}

#[tokio::test]
async fn no_page_has_inline_scripts_styles_or_handlers() {
    let app = spawn_app().await;
    let browser = browser_at_play(&app).await;
    let cookie = browser.cookie.as_str();
    let mut pages = vec![("/play".to_owned(), browser.play.clone())];
    for path in ["/", "/withdraw", "/nothing", "/admin/login"] {
        pages.push((
            path.to_owned(),
            fetch_text(app.with_cookie(Method::GET, path, cookie)).await,
        ));
    }
    for path in ["/consent", "/thanks"] {
        pages.push((path.to_owned(), fetch_text(app.request(Method::GET, path)).await));
    }
    let (_, events) = browser_plays(&app, &browser).await;
    assert_eq!(events.status(), StatusCode::OK);
    for path in ["/survey"] {
        pages.push((
            path.to_owned(),
            fetch_text(app.with_cookie(Method::GET, path, cookie)).await,
        ));
    }
    for path in ["/admin", "/admin/analysis"] {
        pages.push((path.to_owned(), fetch_text(app.admin(Method::GET, path)).await));
    }
    for (path, html) in &pages {
        assert!(html.contains("<html"), "{path} is a page");
        assert_eq!(inline_code(html), Vec::<String>::new(), "{path}");
    }
    // And the figures of the analysis: SVG with presentation attributes only.
    let figures = fetch_text(app.admin(Method::GET, "/admin/analysis")).await;
    for (i, _) in figures.match_indices("/admin/analysis/figures/") {
        let path = figures[i..].split('"').next().unwrap().replace("&amp;", "&");
        let svg = fetch_text(app.admin(Method::GET, &path)).await;
        assert!(svg.contains("<svg"), "{path}");
        assert_eq!(inline_code(&svg), Vec::<String>::new(), "{path}");
    }
}

#[test]
fn the_stylesheets_and_scripts_the_pages_name_are_in_the_static_folder() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut named = HashSet::new();
    for entry in std::fs::read_dir(root.join("server/templates")).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        // Under the path prefix of a public URL (`{{ base }}`, empty without one).
        for (i, _) in text.match_indices("\"{{ base }}/static/") {
            named.insert(text[i + 11..].split('"').next().unwrap().to_owned());
        }
    }
    assert!(
        named.contains("/static/site.css") && named.contains("/static/admin.js"),
        "{named:?}"
    );
    // The study's own logo is the one path not in the folder: the study file names it.
    assert!(named.remove("/static/study-logo"), "{named:?}");
    for path in &named {
        let file = root.join(path.trim_start_matches('/'));
        assert!(
            file.is_file(),
            "{path} is named by a template but {} is missing",
            file.display()
        );
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(!text.contains("eval("), "{path}");
    }
}

// ---- cookies ----

/// Every Set-Cookie of a participant's and a researcher's whole way, in full.
async fn every_cookie(app: &TestApp) -> Vec<(String, String)> {
    let mut cookies = Vec::new();
    let mut keep = |what: &str, response: &reqwest::Response| {
        let found: Vec<String> = response
            .headers()
            .get_all(SET_COOKIE)
            .iter()
            .map(|v| v.to_str().unwrap().to_owned())
            .collect();
        assert!(!found.is_empty(), "{what} sets a cookie");
        cookies.extend(found.into_iter().map(|c| (what.to_owned(), c)));
    };
    // A browser: consent form, play, questionnaire, withdrawal.
    let browser = browser_at_play(app).await;
    keep("POST /consent", &browser.consent);
    let cookie = browser.cookie.as_str();
    let (_, events) = browser_plays(app, &browser).await;
    keep("the last batch", &events);
    let mut form: Vec<(String, String)> = (1..=18).map(|i| (format!("q{i}"), "4".to_owned())).collect();
    form.push(("comment".into(), "fine".into()));
    let survey = app.post_form("/survey", cookie, &form).await;
    keep("POST /survey", &survey);
    let withdraw = app.post_form("/withdraw", cookie, &[("x", "")]).await;
    keep("POST /withdraw", &withdraw);
    // A bot: the API.
    let created = app.new_session().send().await.unwrap();
    keep("POST /api/sessions", &created);
    let bot = app.consent().await;
    let log = shared::simulate::play(bot.world(), &short_plan(&bot));
    app.send_log(&bot, &log, 64).await;
    let survey = app.survey(&bot, &answers(1)).await;
    keep("POST /api/sessions/{id}/survey", &survey);
    let delete = app.session_api(Method::DELETE, &bot, "").send().await.unwrap();
    keep("DELETE /api/sessions/{id}", &delete);
    // The researcher: sign in, the overview, sign out.
    let login = app
        .post_form("/admin/login", "", &[("token", app.admin_token.as_str())])
        .await;
    keep("POST /admin/login", &login);
    let admin_cookie = set_cookies(&login).join("; ");
    let overview = app.browser_get("/admin", &admin_cookie).await;
    keep("GET /admin", &overview);
    let logout = app.post_form("/admin/logout", &admin_cookie, &[("x", "")]).await;
    keep("POST /admin/logout", &logout);
    cookies
}

fn attributes(cookie: &str) -> Vec<String> {
    cookie
        .split(';')
        .skip(1)
        .map(|a| a.trim().to_ascii_lowercase())
        .collect()
}

fn check_cookies(cookies: &[(String, String)], secure: bool) {
    let names: HashSet<&str> = cookies
        .iter()
        .map(|(_, c)| c.split('=').next().unwrap())
        .collect();
    assert_eq!(
        names,
        HashSet::from(["sophie_session", "sophie_finished", "sophie_admin"]),
        "every cookie the server sets is checked"
    );
    for (what, cookie) in cookies {
        let attributes = attributes(cookie);
        let has = |a: &str| attributes.iter().any(|x| x == a);
        assert!(has("httponly"), "{what}: {cookie}");
        if cookie.starts_with("sophie_admin=") {
            // The admin cookie goes to the admin pages only, never to a participant's.
            assert!(has("samesite=strict"), "{what}: {cookie}");
            assert!(has("path=/admin"), "{what}: {cookie}");
        } else {
            assert!(has("samesite=lax"), "{what}: {cookie}");
            assert!(has("path=/"), "{what}: {cookie}");
        }
        assert_eq!(has("secure"), secure, "{what}: {cookie}");
    }
}

#[tokio::test]
async fn every_cookie_is_http_only_same_site_with_a_path_and_not_secure_by_default() {
    let app = spawn_app().await;
    check_cookies(&every_cookie(&app).await, false);
}

#[tokio::test]
async fn with_secure_cookies_every_cookie_is_secure() {
    let app = spawn_app_with_server(|server| server.secure_cookies = true, |_| {}).await;
    check_cookies(&every_cookie(&app).await, true);
}

// ---- rate limits ----

/// A client whose requests come from another loopback address (Linux
/// routes all of 127.0.0.0/8 to the loopback interface).
fn client_from(ip: &str) -> reqwest::Client {
    reqwest::Client::builder()
        .local_address(ip.parse::<IpAddr>().unwrap())
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap()
}

async fn api_consent(client: &reqwest::Client, app: &TestApp) -> reqwest::Response {
    client
        .post(format!("{}/api/sessions", app.url))
        .json(&json!({"consent": true}))
        .send()
        .await
        .unwrap()
}

fn retry_after(response: &reqwest::Response) -> u64 {
    response.headers()[RETRY_AFTER].to_str().unwrap().parse().unwrap()
}

/// A 429 of the API: JSON, `Retry-After`, nothing stored.
async fn check_limited_json(app: &TestApp, what: &str, request: reqwest::RequestBuilder) -> u64 {
    let before = app.dump().await;
    let response = request.send().await.unwrap();
    assert_eq!(response.status(), StatusCode::TOO_MANY_REQUESTS, "{what}");
    let wait = retry_after(&response);
    assert!(wait >= 1, "{what}");
    assert_eq!(response.headers()[CONTENT_TYPE], "application/json", "{what}");
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["error"], "rate_limited", "{what}: {body}");
    assert!(body["message"].as_str().is_some_and(|m| !m.is_empty()), "{what}");
    assert_eq!(app.dump().await, before, "{what}: the database changed");
    wait
}

/// A 429 of a page: readable HTML, `Retry-After`, nothing stored.
async fn check_limited_page(app: &TestApp, what: &str, request: reqwest::RequestBuilder) {
    let before = app.dump().await;
    let response = request.send().await.unwrap();
    assert_eq!(response.status(), StatusCode::TOO_MANY_REQUESTS, "{what}");
    assert!(retry_after(&response) >= 1, "{what}");
    let html = response.text().await.unwrap();
    assert!(
        html.contains("<html") && html.contains("Please wait"),
        "{what}: {html}"
    );
    assert_eq!(app.dump().await, before, "{what}: the database changed");
}

const HOUR: u64 = 3_600_000;

#[tokio::test]
async fn the_consent_form_and_the_api_share_one_bucket_per_address() {
    let app = spawn_app_with_server(
        |server| server.rate_limits.consent = RateLimit::new(3, HOUR),
        |_| {},
    )
    .await;
    let local = client_from("127.0.0.1");
    assert_eq!(api_consent(&local, &app).await.status(), StatusCode::CREATED);
    assert_eq!(app.browser_consent("").await.status(), StatusCode::SEE_OTHER);
    assert_eq!(api_consent(&local, &app).await.status(), StatusCode::CREATED);
    // The fourth, by either way in, is refused and stores nothing.
    let wait = check_limited_json(
        &app,
        "the fourth consent (API)",
        local
            .post(format!("{}/api/sessions", app.url))
            .json(&json!({"consent": true})),
    )
    .await;
    assert!(wait > 3500, "a token comes back in an hour: {wait}");
    check_limited_page(
        &app,
        "the fourth consent (form)",
        app.request(Method::POST, "/consent").form(&[("choice", "agree")]),
    )
    .await;
    // A trailing slash is the same route.
    check_limited_json(
        &app,
        "the fourth consent (API, trailing slash)",
        app.request(Method::POST, "/api/sessions/")
            .json(&json!({"consent": true})),
    )
    .await;
    // Another address has its own bucket; other routes are not limited.
    let other = client_from("127.0.0.2");
    assert_eq!(api_consent(&other, &app).await.status(), StatusCode::CREATED);
    assert_eq!(
        app.request(Method::GET, "/api/study")
            .send()
            .await
            .unwrap()
            .status(),
        StatusCode::OK
    );
    let raffle = app
        .raffle("0123456789abcdef0123456789abcdef", "a@example.org")
        .await;
    assert_eq!(
        raffle.status(),
        StatusCode::UNAUTHORIZED,
        "the raffle has its own bucket"
    );
}

#[tokio::test]
async fn the_raffle_and_the_sign_in_have_their_own_buckets() {
    let app = spawn_app_with_server(
        |server| {
            server.rate_limits.raffle = RateLimit::new(2, HOUR);
            server.rate_limits.admin_login = RateLimit::new(2, HOUR);
        },
        |_| {},
    )
    .await;
    let surveyed = app.surveyed_session(None).await;
    assert_eq!(
        app.raffle("0123456789abcdef0123456789abcdef", "a@example.org")
            .await
            .status(),
        StatusCode::UNAUTHORIZED
    );
    assert_eq!(
        app.raffle(&surveyed.token, "b@example.org").await.status(),
        StatusCode::CREATED
    );
    check_limited_json(
        &app,
        "the third raffle entry",
        app.request(Method::POST, "/api/raffle")
            .json(&json!({"email": "c@example.org", "token": surveyed.token})),
    )
    .await;
    check_limited_page(
        &app,
        "the raffle form after two entries",
        app.request(Method::POST, "/raffle")
            .form(&[("email", "d@example.org")]),
    )
    .await;
    // Two sign-ins, then even the right token waits.
    for token in ["wrong", app.admin_token.as_str()] {
        let response = app.post_form("/admin/login", "", &[("token", token)]).await;
        assert_ne!(response.status(), StatusCode::TOO_MANY_REQUESTS);
    }
    check_limited_page(
        &app,
        "the third sign-in",
        app.request(Method::POST, "/admin/login")
            .header(ACCEPT, "text/html")
            .form(&[("token", app.admin_token.as_str())]),
    )
    .await;
    // The bearer token is not limited, and consent has its own bucket.
    assert_eq!(
        app.admin(Method::GET, "/admin").send().await.unwrap().status(),
        StatusCode::OK
    );
    app.consent().await;
}

#[tokio::test]
async fn an_empty_bucket_fills_up_again() {
    let app = spawn_app_with_server(
        |server| server.rate_limits.consent = RateLimit::new(1, 200),
        |_| {},
    )
    .await;
    let client = client_from("127.0.0.1");
    assert_eq!(api_consent(&client, &app).await.status(), StatusCode::CREATED);
    let refused = api_consent(&client, &app).await;
    assert_eq!(refused.status(), StatusCode::TOO_MANY_REQUESTS);
    assert_eq!(retry_after(&refused), 1, "200 ms, rounded up");
    let (client, app) = (&client, &app);
    eventually(
        "the bucket fills up again",
        Duration::from_secs(10),
        || async move {
            let response = api_consent(client, app).await;
            if response.status() == StatusCode::CREATED {
                return true;
            }
            assert_eq!(response.status(), StatusCode::TOO_MANY_REQUESTS);
            false
        },
    )
    .await;
}

#[tokio::test]
async fn with_the_limits_off_nothing_is_limited() {
    let app = spawn_app_with_server(
        |server| {
            server.rate_limits.enabled = false;
            server.rate_limits.consent = RateLimit::new(1, HOUR);
        },
        |_| {},
    )
    .await;
    for _ in 0..5 {
        app.consent().await;
    }
}

// ---- participant text on the pages ----

const SCRIPT: &str = "<script>alert(1)</script>";
const ESCAPED_SCRIPT: &str = "&lt;script&gt;alert(1)&lt;&#x2f;script&gt;";
const IMG: &str = "<img src=x onerror=alert(1)>";
const ESCAPED_IMG: &str = "&lt;img src=x onerror=alert(1)&gt;";
const QUOTE: &str = "\"><script>alert(2)</script>@example.org";

#[tokio::test]
async fn participant_text_is_escaped_on_every_page() {
    let app = spawn_app().await;
    let (session, cookie) = browser_at_the_survey(&app).await;
    // The questionnaire with an answer missing shows the comment again.
    let mut form: Vec<(String, String)> = (1..=17).map(|i| (format!("q{i}"), "5".to_owned())).collect();
    form.push(("comment".into(), SCRIPT.into()));
    let again = app.post_form("/survey", &cookie, &form).await;
    assert_eq!(again.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let again = again.text().await.unwrap();
    assert!(
        !again.contains(SCRIPT) && again.contains(ESCAPED_SCRIPT),
        "{again}"
    );
    form.push(("q18".into(), "5".into()));
    assert_eq!(
        app.post_form("/survey", &cookie, &form).await.status(),
        StatusCode::SEE_OTHER
    );
    // A refused address is shown again in the raffle form.
    let raffle = app.post_form("/raffle", &cookie, &[("email", QUOTE)]).await;
    assert_eq!(raffle.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let raffle = raffle.text().await.unwrap();
    assert!(
        !raffle.contains(QUOTE) && !raffle.contains("<script>alert(2)"),
        "{raffle}"
    );
    assert!(raffle.contains("&quot;&gt;&lt;script&gt;alert(2)"), "{raffle}");
    // The researcher excludes the session with a reason of markup.
    let excluded = app
        .admin(Method::POST, &format!("/admin/sessions/{}/exclude", session.id))
        .json(&json!({"reason": IMG}))
        .send()
        .await
        .unwrap();
    assert_eq!(excluded.status(), StatusCode::OK);

    let mut pages = Vec::new();
    for path in [
        "/",
        "/consent",
        "/play",
        "/survey",
        "/raffle",
        "/thanks",
        "/withdraw",
        "/nothing",
    ] {
        let response = app.browser_get(path, &cookie).await;
        pages.push((path.to_owned(), response.text().await.unwrap()));
    }
    for path in [
        "/admin",
        "/admin/login",
        "/admin/analysis",
        "/admin/analysis?a=baseline&b=undo",
    ] {
        let response = app.admin(Method::GET, path).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{path}");
        pages.push((path.to_owned(), response.text().await.unwrap()));
    }
    for (path, html) in &pages {
        for raw in [SCRIPT, IMG, "<script>alert(2)"] {
            assert!(!html.contains(raw), "{path} shows {raw} unescaped");
        }
    }
    let page = |path: &str| &pages.iter().find(|(p, _)| p == path).unwrap().1;
    let overview = page("/admin");
    assert!(
        overview.contains(ESCAPED_SCRIPT),
        "the comments list shows the comment"
    );
    assert!(overview.contains(&session.id), "with its session");
    assert!(
        page("/admin/analysis").contains(ESCAPED_IMG),
        "the analysis names the reason"
    );
}

#[tokio::test]
async fn the_overview_lists_the_latest_comments_with_session_and_condition() {
    let app = spawn_app().await;
    let mut sessions = Vec::new();
    for (answer, comment) in [(2, "Sophie & me: \"great\""), (3, "  ")] {
        let session = app.consent().await;
        let log = shared::simulate::play(session.world(), &short_plan(&session));
        app.send_log(&session, &log, 64).await;
        app.submit_survey(&session, answer, comment).await;
        sessions.push(session);
    }
    let [session, silent] = <[Session; 2]>::try_from(sessions).unwrap();
    let html = fetch_admin(&app, "/admin").await;
    let table = html
        .split("<table id=\"comments\">")
        .nth(1)
        .expect("a comments table");
    let table = table.split("</table>").next().unwrap();
    assert!(table.contains("Sophie &amp; me: &quot;great&quot;"), "{table}");
    assert!(
        table.contains(&session.id) && table.contains(session.condition.name()),
        "{table}"
    );
    assert!(!table.contains(&silent.id), "an empty comment is not listed");
}

async fn fetch_admin(app: &TestApp, path: &str) -> String {
    app.admin(Method::GET, path)
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap()
}

// ---- CSV formula injection ----

#[tokio::test]
async fn free_text_that_a_spreadsheet_would_run_is_quoted_in_the_exports() {
    let app = spawn_app().await;
    let comments = [
        "=HYPERLINK(\"http://x\",\"y\")",
        "-1+2",
        "+1",
        "@SUM(A1)",
        // (A leading tab or carriage return is trimmed when the comment is
        // stored; `exports::text_cell`'s unit test covers them.)
        "a normal comment",
    ];
    let mut ids = Vec::new();
    for comment in comments {
        let session = app.consent().await;
        let log = shared::simulate::play(session.world(), &short_plan(&session));
        app.send_log(&session, &log, 64).await;
        app.submit_survey(&session, 1, comment).await;
        ids.push(session);
    }
    // A raffle address and an exclusion reason that start like formulas.
    assert_eq!(
        app.raffle(&ids[0].token, "=cmd@example.org").await.status(),
        StatusCode::CREATED
    );
    let excluded = app
        .admin(Method::POST, &format!("/admin/sessions/{}/exclude", ids[1].id))
        .json(&json!({"reason": "+cmd|' /C calc'!A0"}))
        .send()
        .await
        .unwrap();
    assert_eq!(excluded.status(), StatusCode::OK);

    let surveys = app.export("/admin/export/surveys.csv").await;
    for (session, comment) in ids.iter().zip(comments) {
        let row = &surveys.rows_where("session_id", &session.id)[0];
        let expected = if comment == "a normal comment" {
            comment.to_owned()
        } else {
            format!("'{comment}")
        };
        assert_eq!(row["comment"], expected, "{comment:?}");
    }
    let raffle = app.export("/admin/raffle/export.csv").await;
    assert_eq!(raffle.rows[0][raffle.column("email")], "'=cmd@example.org");
    let sessions = app.export("/admin/export/sessions.csv").await;
    let row = &sessions.rows_where("session_id", &ids[1].id)[0];
    assert_eq!(row["exclusion_reason"], "'+cmd|' /C calc'!A0");

    // The analysis' numbers (a t can be negative) are never quoted.
    let analysis = app.export("/admin/analysis?format=csv").await;
    assert!(!analysis.rows.is_empty());
    for row in &analysis.rows {
        assert!(row.iter().all(|cell| !cell.starts_with('\'')), "{row:?}");
    }
    // The codebook says so for each of these columns.
    let codebook = app.export("/admin/export/codebook").await;
    for (file, column) in [
        ("surveys.csv", "comment"),
        ("raffle/export.csv", "email"),
        ("sessions.csv", "exclusion_reason"),
    ] {
        let entry = codebook
            .rows_where("column", column)
            .into_iter()
            .find(|r| r["file"] == file)
            .unwrap();
        assert!(
            entry["meaning"].contains("leading '"),
            "{file} {column}: {}",
            entry["meaning"]
        );
    }
}

#[tokio::test]
async fn a_negative_reward_stays_a_number_in_the_export() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let world = session.world();
    let log = shared::simulate::play(world, &short_plan(&session));
    let negative = log
        .iter()
        .filter(|e| matches!(e.kind, shared::EventKind::Reward { value, .. } if value.value() < 0.0))
        .count();
    assert!(negative > 0, "the expert punishes some actions");
    app.send_log(&session, &log, 64).await;
    let events = app.export("/admin/export/events.csv").await;
    let cells: Vec<&String> = events
        .rows
        .iter()
        .map(|r| &r[events.column("value")])
        .filter(|v| v.starts_with('-'))
        .collect();
    assert_eq!(
        cells.len(),
        negative,
        "every negative reward is a plain negative number"
    );
    assert!(cells.iter().all(|v| v.parse::<f64>().is_ok()));
}

// ---- the admin token never reaches a log ----

/// `sophie serve` on `db` with its log at trace level, its stdout and
/// stderr kept (`api_client::served`), and the admin token `token` if given.
fn serve(db: &std::path::Path, static_dir: &std::path::Path, token: Option<&str>) -> Served {
    let mut command = Served::command(env!("CARGO_BIN_EXE_sophie"), crate::helpers::db_arg(db))
        .arg("--static-dir")
        .arg(static_dir)
        .env("SOPHIE_LOG", "trace")
        .env_remove("SOPHIE_ADMIN_TOKEN")
        .stderr(Output::Capture);
    if let Some(token) = token {
        command = command.env("SOPHIE_ADMIN_TOKEN", token);
    }
    command.start().expect("the binary starts")
}

/// Its second line, the admin line.
fn admin_line(served: &Served) -> &str {
    served.admin_line().expect("the admin line")
}

/// Stops the server (SIGTERM: its shutdown is logged too); its whole stdout and stderr.
fn stop(served: Served) -> (String, String) {
    let stopped = served.stop().expect("the server stops");
    (stopped.stdout, stopped.stderr.unwrap_or_default())
}

/// The token with its last character changed.
fn near_miss(token: &str) -> String {
    let (head, last) = token.split_at(token.len() - 1);
    format!("{head}{}", if last == "0" { "1" } else { "0" })
}

#[tokio::test]
async fn the_admin_token_reaches_no_log_and_a_given_one_is_never_printed() {
    let dir = tempfile::tempdir().unwrap();
    let token = "s3cret-admin-token-0123456789abcdef";
    let served = serve(&dir.path().join("study.db"), dir.path(), Some(token));
    assert!(!admin_line(&served).contains(token), "{}", admin_line(&served));
    assert!(
        admin_line(&served).contains("as configured"),
        "{}",
        admin_line(&served)
    );
    let client = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let url = |path: &str| format!("{}{path}", served.url());
    // Sign in by the form and by JSON, use the token as bearer and as cookie.
    let login = client
        .post(url("/admin/login"))
        .form(&[("token", token)])
        .send()
        .await
        .unwrap();
    assert_eq!(login.status(), StatusCode::SEE_OTHER);
    let cookie = set_cookies(&login).join("; ");
    assert!(
        !cookie.contains(token),
        "the login cookie holds a random id, not the token"
    );
    let json_login = client
        .post(url("/admin/login"))
        .json(&json!({"token": token}))
        .send()
        .await
        .unwrap();
    assert_eq!(json_login.status(), StatusCode::SEE_OTHER);
    for request in [
        client.get(url("/admin")).bearer_auth(token),
        client.get(url("/admin")).header(COOKIE, &cookie),
        client.get(url("/admin/export/sessions.csv")).bearer_auth(token),
        client.get(url("/admin/api/overview")).header(COOKIE, &cookie),
    ] {
        assert_eq!(request.send().await.unwrap().status(), StatusCode::OK);
    }
    // And fail with near misses.
    let wrong = near_miss(token);
    for request in [
        client
            .post(url("/admin/login"))
            .form(&[("token", wrong.as_str())]),
        client.get(url("/admin/api/overview")).bearer_auth(&wrong),
        client
            .get(url("/admin/api/overview"))
            .header(COOKIE, format!("sophie_admin={wrong}")),
    ] {
        assert_eq!(request.send().await.unwrap().status(), StatusCode::UNAUTHORIZED);
    }
    let (stdout, stderr) = stop(served);
    assert!(
        stderr.contains("/admin/login"),
        "the requests were logged:\n{stderr}"
    );
    for secret in [token, wrong.as_str()] {
        assert!(!stderr.contains(secret), "the log holds a token:\n{stderr}");
        assert!(!stdout.contains(secret), "stdout holds a token:\n{stdout}");
    }
}

#[tokio::test]
async fn a_generated_token_is_printed_once_and_the_admin_token_command_prints_it() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.db");
    let first = serve(&db, dir.path(), None);
    let token = first
        .generated_admin_token()
        .expect("a generated token is printed")
        .to_owned();
    assert!(token.len() >= 32, "{}", admin_line(&first));
    assert!(
        admin_line(&first).contains("shown once"),
        "{}",
        admin_line(&first)
    );
    let client = reqwest::Client::new();
    let overview = client
        .get(format!("{}/admin/api/overview", first.url()))
        .bearer_auth(&token)
        .send()
        .await
        .unwrap();
    assert_eq!(
        overview.status(),
        StatusCode::OK,
        "the printed token is the admin token"
    );
    let (_, stderr) = stop(first);
    assert!(!stderr.contains(&token), "the log holds the token:\n{stderr}");

    let second = serve(&db, dir.path(), None);
    assert!(!admin_line(&second).contains(&token), "{}", admin_line(&second));
    assert!(
        admin_line(&second).contains("admin-token --db"),
        "{}",
        admin_line(&second)
    );
    let (stdout, stderr) = stop(second);
    assert!(!stdout.contains(&token) && !stderr.contains(&token));

    let printed = Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(["admin-token", "--db"])
        .arg(crate::helpers::db_arg(&db))
        .output()
        .unwrap();
    assert!(printed.status.success());
    assert_eq!(String::from_utf8(printed.stdout).unwrap().trim(), token);
    let missing = Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(["admin-token", "--db"])
        .arg(dir.path().join("none.db"))
        .output()
        .unwrap();
    assert!(!missing.status.success());
}

// ---- tokens ----

#[tokio::test]
async fn session_tokens_are_distinct_and_carry_128_bits() {
    let app = spawn_app().await;
    let mut tokens = HashSet::new();
    for _ in 0..100 {
        let response = app.new_session().send().await.unwrap();
        let cookie = set_cookies(&response).join("; ");
        let body: Value = response.json().await.unwrap();
        let token = body["token"].as_str().unwrap().to_owned();
        assert_eq!(token.len(), 32, "128 bits in hex: {token}");
        assert!(
            token.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')),
            "{token}"
        );
        assert_eq!(
            cookie,
            format!("sophie_session={token}"),
            "the cookie holds the same token"
        );
        assert!(tokens.insert(token), "a token came twice");
    }
}
