//! The participant pages: the contracts with the client (`/play`'s mount
//! point, the static files) and the flow's guards.

use reqwest::header::{CONTENT_TYPE, LOCATION};
use reqwest::{Method, StatusCode};
use serde_json::Value;
use shared::Condition;

use crate::helpers::{TestApp, attribute, fetch_text, set_cookies, short_plan, spawn_app, spawn_app_with};

/// `GET path`, answered.
async fn get(app: &TestApp, path: &str) -> reqwest::Response {
    app.request(Method::GET, path).send().await.unwrap()
}

/// A browser session through the consent form: (cookie, /play's HTML).
async fn browser_play(app: &TestApp) -> (String, String) {
    let response = app.browser_consent("").await;
    assert_eq!(response.status(), StatusCode::SEE_OTHER);
    let cookie = set_cookies(&response).join("; ");
    let page = app.browser_get("/play", &cookie).await;
    assert_eq!(page.status(), StatusCode::OK);
    (cookie, page.text().await.unwrap())
}

#[tokio::test]
async fn play_renders_the_conditions_instructions_and_the_mount_point() {
    for object_rewards in [false, true] {
        let app = spawn_app_with(|s| s.object_rewards = object_rewards).await;
        let mut seen = Vec::new();
        for _ in 0..4 {
            let (_, html) = browser_play(&app).await;
            let id = attribute(&html, "data-session-id", '"');
            let condition: Condition = attribute(&html, "data-condition", '"').parse().unwrap();
            let config_text = attribute(&html, "data-config", '\'');
            let config: Value = serde_json::from_str(config_text).unwrap();
            let strings_text = attribute(&html, "data-strings", '\'');
            let strings: Value = serde_json::from_str(strings_text).unwrap();
            assert!(strings.is_object(), "the game's strings: {strings_text}");
            let game = strings.as_object().unwrap();
            assert_eq!(game["game-start"], "Start", "the game's own words are there");
            assert!(game.keys().all(|id| id.starts_with("game-")));
            let expected = format!(
                "<div id=\"game\" data-base=\"\" data-session-id=\"{id}\" data-condition=\"{}\" data-variant=\"online\" data-config='{config_text}' data-strings='{strings_text}'></div>\n<script type=\"module\" src=\"/static/game.js\"></script>",
                condition.name()
            );
            assert!(html.contains(&expected), "{html}");
            assert!(html.contains("<link rel=\"icon\" href=\"data:,\">"));
            let mut keys: Vec<&str> = config.as_object().unwrap().keys().map(String::as_str).collect();
            keys.sort();
            assert_eq!(
                keys,
                [
                    "action_ms",
                    "batch_interval_ms",
                    "gaze_ms_per_object",
                    "guidance_wait_ms",
                    "object_rewards",
                    "reward_window_ms",
                    "seed"
                ]
            );
            assert_eq!(config["action_ms"], 800);
            assert_eq!(config["reward_window_ms"], 1000);
            assert_eq!(config["guidance_wait_ms"], 1500);
            assert_eq!(config["gaze_ms_per_object"], 1000);
            assert_eq!(config["batch_interval_ms"], 1000);
            assert_eq!(config["object_rewards"], object_rewards);
            assert!(config["seed"].as_u64().unwrap() < 1 << 53);
            assert!(html.contains("id=\"instructions-game\""));
            assert!(html.contains("id=\"instructions-feedback\""));
            assert_eq!(
                html.contains("id=\"instructions-guidance\""),
                condition.has_guidance(),
                "{condition}"
            );
            assert_eq!(
                html.contains("id=\"instructions-object-rewards\""),
                object_rewards
            );
            assert!(
                html.contains("href=\"/withdraw\""),
                "withdrawal is linked after consent"
            );
            seen.push(condition);
        }
        seen.sort();
        assert_eq!(seen, Condition::ALL.to_vec());
    }
}

#[tokio::test]
async fn a_reload_of_play_resumes_the_same_session() {
    let app = spawn_app().await;
    let (cookie, first) = browser_play(&app).await;
    let again = app.browser_get("/play", &cookie).await.text().await.unwrap();
    assert_eq!(
        attribute(&first, "data-session-id", '"'),
        attribute(&again, "data-session-id", '"')
    );
    assert_eq!(
        attribute(&first, "data-config", '\''),
        attribute(&again, "data-config", '\'')
    );
    // Going back to the consent form resumes too.
    let consent = app.browser_get("/consent", &cookie).await;
    assert_eq!(consent.headers()[LOCATION], "/play");
}

#[tokio::test]
async fn pages_guard_the_flow_and_explain_refusals() {
    let app = spawn_app().await;
    let intro = fetch_text(app.request(Method::GET, "/")).await;
    assert!(intro.contains("Please play only once"));
    assert!(intro.contains("0 of 80 participants"));
    let play = get(&app, "/play").await;
    assert_eq!(play.status(), StatusCode::SEE_OTHER);
    assert_eq!(play.headers()[LOCATION], "/consent");

    // Declining stores nothing.
    let before = app.dump().await;
    let decline = app.post_form("/consent", "", &[("choice", "decline")]).await;
    assert_eq!(decline.status(), StatusCode::OK);
    assert!(set_cookies(&decline).is_empty());
    let nothing = app.post_form("/consent", "", &[("x", "y")]).await;
    assert_eq!(nothing.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(app.dump().await, before);

    let (cookie, _) = browser_play(&app).await;
    for path in ["/survey", "/raffle"] {
        let early = app.browser_get(path, &cookie).await;
        assert_eq!(early.status(), StatusCode::CONFLICT, "{path} before the test");
    }
    let thanks = app.browser_get("/thanks", &cookie).await;
    assert_eq!(thanks.headers()[LOCATION], "/play");
    let unknown = get(&app, "/nowhere").await;
    assert_eq!(unknown.status(), StatusCode::NOT_FOUND);
    assert!(
        unknown.headers()[CONTENT_TYPE]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
}

#[tokio::test]
async fn the_survey_form_names_missing_answers_and_keeps_the_others() {
    let app = spawn_app().await;
    let (cookie, html) = browser_play(&app).await;
    let id = attribute(&html, "data-session-id", '"').to_owned();
    let session = app.browser_session(&id, &cookie).await;
    let log = shared::simulate::play(session.world(), &short_plan(&session));
    let response = app.post_events_with_cookie(&session, &cookie, 0, &log).await;
    assert_eq!(response.status(), StatusCode::OK);
    let page = app.browser_get("/survey", &cookie).await.text().await.unwrap();
    assert_eq!(page.matches("type=\"radio\"").count(), 18 * 7);

    let mut form: Vec<(String, String)> = (1..=18)
        .filter(|q| *q != 3)
        .map(|q| (format!("q{q}"), "5".to_owned()))
        .collect();
    form.push(("comment".into(), "fun".into()));
    let before = app.dump().await;
    let missing = app.post_form("/survey", &cookie, &form).await;
    assert_eq!(missing.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let text = missing.text().await.unwrap();
    assert!(text.contains("please answer q3"), "{text}");
    assert!(text.contains("class=\"item missing\" id=\"item-q3\""));
    assert!(text.contains("value=\"5\" checked"), "given answers are kept");
    assert_eq!(app.dump().await, before);

    form.push(("q3".into(), "2".into()));
    let done = app.post_form("/survey", &cookie, &form).await;
    assert_eq!(done.status(), StatusCode::SEE_OTHER);
    assert_eq!(done.headers()[LOCATION], "/raffle");
    let raffle = app
        .post_form("/raffle", &cookie, &[("email", "not an address")])
        .await;
    assert_eq!(raffle.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let raffle = app
        .post_form("/raffle", &cookie, &[("email", "me@example.org")])
        .await;
    assert_eq!(raffle.headers()[LOCATION], "/thanks");
    let surveys = app.export("/admin/export/surveys.csv").await;
    let row = &surveys.rows_where("session_id", &id)[0];
    assert_eq!(row["q3"], "2");
    assert_eq!(row["q1"], "5");
    assert_eq!(row["comment"], "fun");
}

#[tokio::test]
async fn static_files_are_served_with_the_wasm_type() {
    let app = spawn_app().await;
    std::fs::create_dir_all(app.static_dir.join("pkg")).unwrap();
    std::fs::write(
        app.static_dir.join("pkg").join("client_bg.wasm"),
        b"\0asm\x01\0\0\0",
    )
    .unwrap();
    std::fs::write(app.static_dir.join("game.js"), b"export {};").unwrap();
    let wasm = get(&app, "/static/pkg/client_bg.wasm").await;
    assert_eq!(wasm.status(), StatusCode::OK);
    assert_eq!(wasm.headers()[CONTENT_TYPE], "application/wasm");
    let js = get(&app, "/static/game.js").await;
    assert!(
        js.headers()[CONTENT_TYPE]
            .to_str()
            .unwrap()
            .contains("javascript")
    );
}
