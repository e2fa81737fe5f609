//! The event log: nothing lost, nothing doubled, nothing false.

use reqwest::header::CONTENT_TYPE;
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use shared::replay::rebuild_agent;

use crate::helpers::{as_sent, attribute, events_json, expert_plan, spawn_app};

#[tokio::test]
async fn the_same_batch_three_times_is_stored_once() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let log = shared::simulate::play(session.world(), &expert_plan(&session));
    let batch = &log[..20];
    let mut answers = Vec::new();
    for _ in 0..3 {
        let response = app.post_events(&session, 0, batch).await;
        assert_eq!(response.status(), StatusCode::OK);
        answers.push(response.json::<Value>().await.unwrap());
    }
    assert_eq!(answers[0]["duplicate"], false);
    assert_eq!(answers[1]["duplicate"], true);
    assert_eq!(answers[2]["duplicate"], true);
    assert!(answers.iter().all(|a| a["accepted"] == 20 && a["next_seq"] == 1));
    let view = app.get_session(&session).await;
    assert_eq!(as_sent(&view["events"]), events_json(batch));
    assert_eq!(view["next_seq"], 1);
    let events = app.export("/admin/export/events.csv").await;
    assert_eq!(events.rows.len(), 20);
}

#[tokio::test]
async fn a_conflicting_seq_and_a_gap_are_409_and_store_nothing() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let log = shared::simulate::play(session.world(), &expert_plan(&session));
    assert_eq!(
        app.post_events(&session, 0, &log[..10]).await.status(),
        StatusCode::OK
    );
    let before = app.dump().await;

    let conflict = app.post_events(&session, 0, &log[..11]).await;
    assert_eq!(conflict.status(), StatusCode::CONFLICT);
    assert_eq!(conflict.json::<Value>().await.unwrap()["error"], "seq_conflict");

    let gap = app.post_events(&session, 2, &log[10..20]).await;
    assert_eq!(gap.status(), StatusCode::CONFLICT);
    assert_eq!(gap.json::<Value>().await.unwrap()["error"], "seq_gap");
    assert_eq!(app.dump().await, before);

    assert_eq!(
        app.post_events(&session, 1, &log[10..20]).await.status(),
        StatusCode::OK
    );
}

#[tokio::test]
async fn resume_returns_the_stored_log_and_rebuilds_the_agent() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let log = shared::simulate::play(session.world(), &expert_plan(&session));
    let sent = &log[..log.len() / 2];
    let batches = app.send_log(&session, sent, 7).await;
    let view = app.get_session(&session).await;
    assert_eq!(view["session_id"], session.id);
    assert_eq!(view["condition"], session.condition.name());
    assert_eq!(view["stage"], "training");
    assert_eq!(view["next_seq"], batches);
    // Each event is what was sent, plus the server's receive time and the
    // state replay gives.
    let (_, replayed) = shared::Replay::log(session.world(), session.condition, sent).unwrap();
    let mut as_sent = Vec::new();
    for (event, r) in view["events"].as_array().unwrap().iter().zip(&replayed) {
        let mut event = event.as_object().unwrap().clone();
        let received_at = event.remove("received_at").expect("a receive time");
        let received_at = received_at.as_str().unwrap();
        assert!(
            time::OffsetDateTime::parse(received_at, &time::format_description::well_known::Rfc3339).is_ok()
                && received_at.ends_with('Z'),
            "{received_at}"
        );
        let state = event.remove("state").expect("the replayed state");
        assert_eq!(state, session.world().state(r.state).describe(session.variant));
        as_sent.push(Value::Object(event));
    }
    assert_eq!(Value::Array(as_sent), events_json(sent));
    // The client rebuilds its agent from the stored log and its seed (the
    // added fields are ignored by the parser).
    let stored: Vec<shared::Event> = serde_json::from_value(view["events"].clone()).unwrap();
    let seed = view["config"]["seed"].as_u64().unwrap();
    let agent = rebuild_agent(session.world(), session.condition, seed, &stored).expect("the log rebuilds");
    let mut replay = shared::Replay::new(session.world(), session.condition);
    replay.check_batch(&stored).unwrap();
    assert_eq!(agent.state(), replay.state());
    // And the rest of the log continues where it stopped.
    let rest = app.post_events(&session, batches, &log[log.len() / 2..]).await;
    assert_eq!(rest.status(), StatusCode::OK);
    assert_eq!(rest.json::<Value>().await.unwrap()["stage"], "tested");
}

#[tokio::test]
async fn a_last_words_batch_is_json_with_the_cookie_and_text_plain_is_refused() {
    // The client's last words on `pagehide` are a `fetch` with `keepalive`:
    // JSON with the cookie. `navigator.sendBeacon`'s text/plain is a 415.
    let app = spawn_app().await;
    let response = app.browser_consent("").await;
    assert_eq!(response.status(), StatusCode::SEE_OTHER);
    let cookie = crate::helpers::set_cookies(&response).join("; ");
    let page = app.browser_get("/play", &cookie).await.text().await.unwrap();
    let id = attribute(&page, "data-session-id", '"');
    let body = json!({"seq": 0, "events": [{"type": "start", "step": 0, "t_ms": 0}]}).to_string();
    let path = format!("/api/sessions/{id}/events");
    let post_as = |content_type: &str| {
        app.with_cookie(Method::POST, &path, &cookie)
            .header(CONTENT_TYPE, content_type)
            .body(body.clone())
            .send()
    };
    let before = app.dump().await;
    let beacon = post_as("text/plain;charset=UTF-8").await.unwrap();
    assert_eq!(beacon.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);
    assert_eq!(
        beacon.json::<Value>().await.unwrap()["error"],
        "unsupported_media_type"
    );
    assert_eq!(app.dump().await, before);
    let response = post_as("application/json").await.unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    assert_eq!(response.json::<Value>().await.unwrap()["stage"], "training");
}

#[tokio::test]
async fn a_bad_event_is_named_and_nothing_of_its_batch_is_stored() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let before = app.dump().await;
    // A valid start, then an action that is not available in s0.
    let body = json!({"seq": 0, "events": [
        {"type": "start", "step": 0, "t_ms": 0},
        {"type": "action", "step": 0, "t_ms": 10, "action": "put_down:tray", "a_star": 1, "chosen_by": "default"},
    ]});
    let response = app.post_events_json(&session, body).await;
    assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let error: Value = response.json().await.unwrap();
    assert_eq!(error["error"], "invalid_event");
    assert_eq!(error["event_index"], 1);
    assert_eq!(error["event_type"], "action");
    assert!(
        error["message"].as_str().unwrap().contains("put_down:tray"),
        "{error}"
    );
    assert_eq!(app.dump().await, before);
}
