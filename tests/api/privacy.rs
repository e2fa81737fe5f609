//! Withdrawal, the unlinkable raffle, the admin guard, one play per browser,
//! exclusions, and no IP address or user agent anywhere.

use reqwest::header::{CONTENT_TYPE, LOCATION};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};

use crate::helpers::{attribute, set_cookies, short_plan, spawn_app, spawn_app_with_server};

/// Sends a request that must get an answer (of any status).
async fn send(request: reqwest::RequestBuilder) -> reqwest::Response {
    request.send().await.unwrap()
}

#[tokio::test]
async fn withdrawal_leaves_no_row_of_the_session_anywhere() {
    let app = spawn_app().await;
    let keep = app.surveyed_session(Some("keep@example.org")).await;
    let gone = app.surveyed_session(None).await;
    let token_hash = sophie_server::domain::SessionToken::parse(&gone.token)
        .unwrap()
        .hash();
    assert!(app.dump().await.contains(&gone.id));

    let response = send(app.session_api(Method::DELETE, &gone, "")).await;
    assert_eq!(response.status(), StatusCode::NO_CONTENT);
    let dump = app.dump().await;
    assert!(!dump.contains(&gone.id), "a row of the withdrawn session is left");
    assert!(!dump.contains(&token_hash));
    assert!(dump.contains(&keep.id), "other sessions stay");
    // The token is worthless now.
    let response = send(app.session_api(Method::GET, &gone, "")).await;
    assert_eq!(response.status(), StatusCode::UNAUTHORIZED);
}

#[tokio::test]
async fn the_raffle_table_has_no_column_or_order_relating_an_entry_to_a_session() {
    let app = spawn_app().await;
    let mut ids = Vec::new();
    for i in 0..6 {
        let s = app.surveyed_session(Some(&format!("p{i}@example.org"))).await;
        ids.push((s.id, s.token));
    }
    let columns = app.store.table_columns("raffle_entries").await.unwrap();
    assert_eq!(columns, ["id", "email", "tickets", "entered_on"]);
    assert!(
        !app.store.has_rowid("raffle_entries").await.unwrap(),
        "a rowid keeps the insertion order"
    );
    let raffle = app.export("/admin/raffle/export.csv").await;
    assert_eq!(raffle.header, ["id", "email", "tickets", "entered_on"]);
    let entry_ids: Vec<&String> = raffle.rows.iter().map(|r| &r[0]).collect();
    let mut sorted = entry_ids.clone();
    sorted.sort();
    assert_eq!(
        entry_ids, sorted,
        "entries are exported in the order of their random ids"
    );
    // The day only: no time of day.
    assert!(raffle.rows.iter().all(|r| r[3].len() == "2026-12-15".len()));
    let dump = app.dump().await;
    for line in dump.lines().filter(|l| l.starts_with("raffle_entries: ")) {
        for (id, token) in &ids {
            assert!(!line.contains(id) && !line.contains(token));
        }
    }
    // A draw is weighted, seeded, stored, shown and repeatable.
    let draw = |seed: Option<u64>| {
        app.admin(Method::POST, "/admin/raffle/draw")
            .json(&json!({"winners": 2, "seed": seed}))
            .send()
    };
    let first: Value = draw(None).await.unwrap().json().await.unwrap();
    let seed = first["seed"].as_u64().expect("the seed is shown");
    let again: Value = draw(Some(seed)).await.unwrap().json().await.unwrap();
    assert_eq!(first["winners"], again["winners"]);
    assert_eq!(first["winners"].as_array().unwrap().len(), 2);
    assert!(
        app.dump().await.contains(&seed.to_string()),
        "the draw's seed is stored"
    );
}

#[tokio::test]
async fn admin_routes_without_the_token_are_401() {
    // Every wrong token takes the sign-in bucket (`hardening.rs`): room for
    // all of this test's.
    let app = spawn_app_with_server(
        |s| s.rate_limits.admin_login = sophie_server::config::RateLimit::new(100, 1000),
        |_| {},
    )
    .await;
    let session = app.consent().await;
    let routes = [
        (Method::GET, "/admin".to_owned()),
        (Method::GET, "/admin/api/overview".to_owned()),
        (Method::GET, "/admin/export/sessions.csv".to_owned()),
        (Method::GET, "/admin/export/events.csv".to_owned()),
        (Method::GET, "/admin/export/measures.csv".to_owned()),
        (Method::GET, "/admin/export/surveys.csv".to_owned()),
        (Method::GET, "/admin/export/codebook".to_owned()),
        (Method::GET, "/admin/raffle/export.csv".to_owned()),
        (Method::POST, "/admin/raffle/draw".to_owned()),
        (Method::POST, format!("/admin/sessions/{}/exclude", session.id)),
        (Method::DELETE, format!("/admin/sessions/{}/exclude", session.id)),
    ];
    let body = json!({"reason": "x", "winners": 1});
    for (method, path) in &routes {
        for auth in [None, Some("wrong-token".to_owned()), Some(session.token.clone())] {
            let mut request = app.request(method.clone(), path).json(&body);
            if let Some(token) = &auth {
                request = request.bearer_auth(token);
            }
            let response = send(request).await;
            assert_eq!(
                response.status(),
                StatusCode::UNAUTHORIZED,
                "{method} {path} with {auth:?}"
            );
            let text = response.text().await.unwrap();
            assert!(!text.contains(&session.id), "{path} leaks data without the token");
        }
        let status = send(app.admin(method.clone(), path).json(&body)).await.status();
        assert!(status.is_success(), "{method} {path}: {status}");
    }
    // The login form sets a cookie that works instead of the bearer token.
    let response = app
        .post_form("/admin/login", "", &[("token", app.admin_token.as_str())])
        .await;
    assert_eq!(response.status(), StatusCode::SEE_OTHER);
    let cookie = set_cookies(&response).join("; ");
    let overview = app.browser_get("/admin", &cookie).await;
    assert_eq!(overview.status(), StatusCode::OK);
    let wrong = app.post_form("/admin/login", "", &[("token", "guess")]).await;
    assert_eq!(wrong.status(), StatusCode::UNAUTHORIZED);
    assert!(set_cookies(&wrong).is_empty());
}

#[tokio::test]
async fn a_second_play_from_the_same_browser_is_refused() {
    let app = spawn_app().await;
    let response = app.browser_consent("").await;
    assert_eq!(response.status(), StatusCode::SEE_OTHER);
    assert_eq!(response.headers()[LOCATION], "/play");
    let mut cookie = set_cookies(&response).join("; ");
    assert!(cookie.starts_with("sophie_session="));
    // The game talks to the API with the cookie alone.
    let html = app.browser_get("/play", &cookie).await.text().await.unwrap();
    let id = attribute(&html, "data-session-id", '"').to_owned();
    let session = app.browser_session(&id, &cookie).await;
    let log = shared::simulate::play(session.world(), &short_plan(&session));
    let mut finished_cookie = None;
    for (seq, chunk) in (0..).zip(log.chunks(40)) {
        let response = app.post_events_with_cookie(&session, &cookie, seq, chunk).await;
        assert_eq!(response.status(), StatusCode::OK);
        finished_cookie = set_cookies(&response)
            .into_iter()
            .find(|c| c.starts_with("sophie_finished="));
    }
    let finished_cookie = finished_cookie.expect("the end of the game marks the browser");
    cookie = format!("{cookie}; {finished_cookie}");
    // The game is over: /play moves on, and a new consent is refused.
    let play = app.browser_get("/play", &cookie).await;
    assert_eq!(play.headers()[LOCATION], "/survey");
    let again = app.browser_consent(&cookie).await;
    assert_eq!(again.status(), StatusCode::CONFLICT);
    assert!(again.text().await.unwrap().contains("plays only once"));
    // The game's page calling the API, as a browser marks it.
    let from_the_page = app
        .with_cookie(Method::POST, "/api/sessions", &cookie)
        .header("sec-fetch-mode", "cors");
    let api = send(from_the_page.json(&json!({"consent": true}))).await;
    assert_eq!(api.status(), StatusCode::CONFLICT);
    assert_eq!(api.json::<Value>().await.unwrap()["error"], "already_played");
    // Withdrawal deletes the session, but the browser still played once.
    let withdraw = send(app.with_cookie(Method::POST, "/withdraw", &cookie)).await;
    assert_eq!(withdraw.status(), StatusCode::OK);
    assert!(!app.dump().await.contains(&id));
    let after = app.browser_consent(&finished_cookie).await;
    assert_eq!(after.status(), StatusCode::CONFLICT);
}

#[tokio::test]
async fn no_ip_address_or_user_agent_is_stored() {
    let app = spawn_app().await;
    let telltale = app
        .request(Method::POST, "/api/sessions")
        .header("user-agent", "Mozilla/5.0 (TellTale Browser 99)")
        .header("x-forwarded-for", "203.0.113.77");
    let response = send(telltale.json(&json!({"consent": true}))).await;
    assert_eq!(response.status(), StatusCode::CREATED);
    let dump = app.dump().await;
    for needle in ["TellTale", "203.0.113.77", "127.0.0.1"] {
        assert!(!dump.contains(needle), "{needle} is stored");
    }
}

#[tokio::test]
async fn an_exclusion_shows_in_measures_and_can_be_undone() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let path = format!("/admin/sessions/{}/exclude", session.id);
    let reason = json!({"reason": "played with a script"});
    let response = send(app.admin(Method::POST, &path).json(&reason)).await;
    assert_eq!(response.status(), StatusCode::OK);
    let measures = app.export("/admin/export/measures.csv").await;
    let row = &measures.rows_where("session_id", &session.id)[0];
    assert_eq!(row["excluded"], "true");
    // A session without events: undefined measures are empty cells, never 0.
    assert_eq!(row["trials"], "0");
    for undefined in [
        "actions_to_goal",
        "pct_good_states",
        "rewards_per_action",
        "test_steps",
        "score",
        "training_seconds",
    ] {
        assert_eq!(row[undefined], "", "{undefined}");
    }
    let sessions = app.export("/admin/export/sessions.csv").await;
    assert_eq!(
        sessions.rows_where("session_id", &session.id)[0]["exclusion_reason"],
        "played with a script"
    );
    let response = send(app.admin(Method::DELETE, &path)).await;
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(response.headers()[CONTENT_TYPE], "application/json");
    let measures = app.export("/admin/export/measures.csv").await;
    assert_eq!(
        measures.rows_where("session_id", &session.id)[0]["excluded"],
        "false"
    );
}
