//! `docs/api.md` as an outsider reads it: the other readings of the contract that a
//! script, a researcher's pipeline or a form without JavaScript may take
//! (a missing body, a trailing slash, a forgotten content type, a cookie jar,
//! other words for yes) get the answer the contract gives.

use reqwest::header::{ACCEPT, COOKIE, LOCATION};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};

use crate::helpers::{Csv, TestApp, send, set_cookies, spawn_app};

/// Checks a JSON error: status, `application/json`, `{"error", "message"}`.
fn check_error(
    (status, content_type, text): &(StatusCode, String, String),
    expected: StatusCode,
    what: &str,
) {
    assert_eq!(*status, expected, "{what}: {text}");
    assert_eq!(content_type, "application/json", "{what}");
    let body: Value = serde_json::from_str(text).unwrap_or_else(|_| panic!("{what}: not JSON: {text}"));
    assert!(
        body["error"].is_string() && body["message"].is_string(),
        "{what}: {body}"
    );
}

#[tokio::test]
async fn a_trailing_slash_names_the_same_route() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let (status, _, text) = send(app.request(Method::GET, "/api/study/")).await;
    assert_eq!(status, StatusCode::OK, "{text}");
    let study: Value = serde_json::from_str(&text).unwrap();
    assert!(study["conditions"].is_array());
    let (status, _, text) = send(app.session_api(Method::GET, &session, "/")).await;
    assert_eq!(status, StatusCode::OK, "{text}");
    let (status, _, _) = send(
        app.request(Method::POST, "/api/sessions/")
            .json(&json!({"consent": true})),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED);
    // The admin's start page with a slash is still the admin's: 401 without the token.
    check_error(
        &send(app.request(Method::GET, "/admin/")).await,
        StatusCode::UNAUTHORIZED,
        "/admin/",
    );
    let (status, _, _) = send(app.admin(Method::GET, "/admin/export/sessions.csv/")).await;
    assert_eq!(status, StatusCode::OK);
    // No path under /admin is told apart without the token.
    check_error(
        &send(app.request(Method::GET, "/admin/export/nothing.csv")).await,
        StatusCode::UNAUTHORIZED,
        "an unknown admin path without the token",
    );
    check_error(
        &send(app.admin(Method::GET, "/admin/export/nothing.csv")).await,
        StatusCode::NOT_FOUND,
        "an unknown admin path with the token",
    );
}

#[tokio::test]
async fn a_bot_that_keeps_its_cookies_starts_as_many_sessions_as_it_likes() {
    let app = spawn_app().await;
    // A cookie jar: every Set-Cookie is sent back, as `requests.Session` does.
    let mut jar: Vec<String> = Vec::new();
    let mut ids = Vec::new();
    for _ in 0..3 {
        let mut request = app
            .request(Method::POST, "/api/sessions")
            .json(&json!({"consent": true}));
        if !jar.is_empty() {
            request = request.header(COOKIE, jar.join("; "));
        }
        let response = request.send().await.unwrap();
        assert_eq!(response.status(), StatusCode::CREATED);
        for cookie in set_cookies(&response) {
            let name = cookie.split('=').next().unwrap().to_owned();
            jar.retain(|c| !c.starts_with(&format!("{name}=")));
            jar.push(cookie);
        }
        let body: Value = response.json().await.unwrap();
        ids.push(body["session_id"].as_str().unwrap().to_owned());
    }
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 3);
    // The game's page in a browser, with a session already, is sent back to it.
    let response = app
        .with_cookie(Method::POST, "/api/sessions", &jar.join("; "))
        .header("sec-fetch-mode", "cors")
        .json(&json!({"consent": true}))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::CONFLICT);
    assert_eq!(response.json::<Value>().await.unwrap()["error"], "session_exists");
}

#[tokio::test]
async fn the_raffle_takes_the_token_from_the_body_or_the_authorization_header() {
    let app = spawn_app().await;
    // `play_through` enters the raffle with the token in the body.
    app.surveyed_session(Some("body@example.org")).await;
    let by_header = app.surveyed_session(None).await;
    let entry = |email: &str| {
        app.request(Method::POST, "/api/raffle")
            .bearer_auth(&by_header.token)
            .json(&json!({ "email": email }))
    };
    let (status, _, text) = send(entry("header@example.org")).await;
    assert_eq!(status, StatusCode::CREATED, "{text}");
    check_error(
        &send(entry("again@example.org")).await,
        StatusCode::CONFLICT,
        "the same session again",
    );
    let raffle = app.export("/admin/raffle/export.csv").await;
    assert_eq!(raffle.rows.len(), 2);
}

/// The admin's start page without a token, as a script and as a browser sees it.
#[tokio::test]
async fn the_admin_page_without_a_token_is_401_in_json_for_a_script_and_a_form_for_a_browser() {
    let app = spawn_app().await;
    check_error(
        &send(app.request(Method::GET, "/admin")).await,
        StatusCode::UNAUTHORIZED,
        "/admin for a script",
    );
    let (status, content_type, html) = send(
        app.request(Method::GET, "/admin")
            .header(ACCEPT, "text/html,application/xhtml+xml,*/*;q=0.8"),
    )
    .await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    assert!(content_type.starts_with("text/html"));
    assert!(html.contains("action=\"/admin/login\""));
}

#[tokio::test]
async fn the_admin_signs_in_with_a_form_or_json_and_the_cookie_works() {
    let app = spawn_app().await;
    let token = app.admin_token.clone();
    let sign_ins = [
        app.request(Method::POST, "/admin/login")
            .form(&[("token", token.as_str())]),
        app.request(Method::POST, "/admin/login")
            .form(&[("password", token.as_str())]),
        app.request(Method::POST, "/admin/login")
            .json(&json!({ "token": token })),
        // A form whose content type was forgotten.
        app.request(Method::POST, "/admin/login")
            .body(format!("token={token}")),
    ];
    for (i, sign_in) in sign_ins.into_iter().enumerate() {
        let response = sign_in.send().await.unwrap();
        assert_eq!(response.status(), StatusCode::SEE_OTHER, "sign-in {i}");
        assert_eq!(response.headers()[LOCATION], "/admin");
        let cookie = set_cookies(&response).join("; ");
        assert!(cookie.starts_with("sophie_admin="), "sign-in {i}");
        let export = app.browser_get("/admin/export/measures.csv", &cookie).await;
        assert_eq!(export.status(), StatusCode::OK, "sign-in {i}");
        // The page a sign-in leads to renews the cookie, so a client that
        // follows the redirect holds it on the last answer too.
        let overview = app.browser_get("/admin", &cookie).await;
        assert_eq!(overview.status(), StatusCode::OK);
        assert_eq!(set_cookies(&overview), std::slice::from_ref(&cookie));
    }
    let wrong = send(
        app.request(Method::POST, "/admin/login")
            .json(&json!({"token": "guess"})),
    )
    .await;
    check_error(&wrong, StatusCode::UNAUTHORIZED, "a wrong token");
}

#[tokio::test]
async fn the_consent_form_takes_other_words_for_yes_and_no() {
    let app = spawn_app().await;
    for agree in [
        vec![("choice", "agree")],
        vec![("consent", "yes")],
        vec![("consent", "true")],
        vec![("agree", "on")],
        vec![("choice", "I agree")],
    ] {
        let response = app.post_form("/consent", "", &agree).await;
        assert_eq!(response.status(), StatusCode::SEE_OTHER, "{agree:?}");
        assert_eq!(response.headers()[LOCATION], "/play");
        assert!(set_cookies(&response)[0].starts_with("sophie_session="));
    }
    let before = app.dump().await;
    for decline in [
        vec![("choice", "decline")],
        vec![("consent", "no")],
        vec![("choice", "No thanks")],
    ] {
        let response = app.post_form("/consent", "", &decline).await;
        assert_eq!(response.status(), StatusCode::OK, "{decline:?}");
        assert!(set_cookies(&response).is_empty());
        assert!(
            response
                .text()
                .await
                .unwrap()
                .contains("Nothing about you was stored")
        );
    }
    // Without a content type the form is still read.
    let response = app
        .request(Method::POST, "/consent")
        .body("choice=decline")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    // Neither: the form again, saying what to do.
    let response = app.post_form("/consent", "", &[("choice", "maybe")]).await;
    assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert!(response.text().await.unwrap().contains("Please choose"));
    assert_eq!(app.dump().await, before, "declining stores nothing");
}

async fn analysis(app: &TestApp, query: &str) -> (StatusCode, String, String) {
    send(app.admin(Method::GET, &format!("/admin/analysis?{query}"))).await
}

#[tokio::test]
async fn the_analysis_reads_its_query_as_a_form_or_a_person_writes_it() {
    let app = spawn_app().await;
    for _ in 0..2 {
        app.surveyed_session(None).await;
    }
    // The page's own form sends empty selects for "the source's tables".
    let (status, content_type, _) = analysis(&app, "a=&b=&include_unfinished=true").await;
    assert_eq!(status, StatusCode::OK);
    assert!(content_type.starts_with("text/html"));
    for (query, pair) in [
        (
            "a=Baseline&b=GUIDANCE&format=JSON",
            json!(["baseline", "guidance"]),
        ),
        (
            "a=gaze_guide&b=guidance&format=json&include_unfinished=1",
            json!(["gaze-guide", "guidance"]),
        ),
        (
            "a=undo&b=baseline&format=json&include_unfinished=no",
            json!(["undo", "baseline"]),
        ),
    ] {
        let (status, _, text) = analysis(&app, query).await;
        assert_eq!(status, StatusCode::OK, "{query}: {text}");
        let report: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(report["request"]["pair"], pair, "{query}");
    }
    let (_, _, text) = analysis(&app, "a=undo&b=baseline&format=json&include_unfinished=yes").await;
    let report: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(report["request"]["include_unfinished"], true);
    let (status, content_type, _) = analysis(&app, "a=undo&b=baseline&format=CSV").await;
    assert_eq!(status, StatusCode::OK);
    assert!(content_type.starts_with("text/csv"));
    for bad in ["include_unfinished=maybe", "a=baseline&b=baseline&format=json"] {
        check_error(&analysis(&app, bad).await, StatusCode::UNPROCESSABLE_ENTITY, bad);
    }
    let (status, content_type, _) = send(app.admin(Method::GET, "/admin/export/codebook?format=JSON")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(content_type, "application/json");
}

#[tokio::test]
async fn the_codebook_describes_the_analysis_csv_too() {
    let app = spawn_app().await;
    for _ in 0..2 {
        app.surveyed_session(None).await;
    }
    let codebook = app.export("/admin/export/codebook").await;
    let (status, _, text) = analysis(&app, "a=baseline&b=undo&format=csv").await;
    assert_eq!(status, StatusCode::OK);
    let export = Csv::parse(&text);
    let documented: Vec<String> = codebook
        .rows_where("file", "analysis.csv")
        .iter()
        .map(|r| r["column"].clone())
        .collect();
    assert_eq!(export.header, documented);
}
