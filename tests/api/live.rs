//! The researcher's one-way mirror: the sessions list and its filters, a
//! session's record and log, the agent's mind at a step (the server's
//! replay equals `shared::mind` run here), and the live streams of a session
//! and of the overview, which push each stored batch and change nothing.

use std::time::Duration;

use reqwest::{Method, StatusCode};
use serde_json::Value;
use shared::{Event, SessionConfig};

use crate::helpers::{Session, TestApp, fetch_json, short_plan, spawn_app, spawn_app_with};

/// A server-sent events stream, read message by message.
struct EventStream {
    response: reqwest::Response,
    buffer: String,
}

/// One message of a stream: its `event:` name and its `data:` as JSON.
#[derive(Debug)]
struct Message {
    event: String,
    data: Value,
}

impl EventStream {
    async fn open(app: &TestApp, path: &str) -> EventStream {
        let response = app.admin(Method::GET, path).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{path}");
        let kind = response.headers()["content-type"].to_str().unwrap().to_owned();
        assert!(kind.starts_with("text/event-stream"), "{path}: {kind}");
        EventStream {
            response,
            buffer: String::new(),
        }
    }

    /// The next message (keep-alive comments skipped); `None` once the
    /// stream has ended.
    async fn next(&mut self) -> Option<Message> {
        loop {
            if let Some(end) = self.buffer.find("\n\n") {
                let block: String = self.buffer.drain(..end + 2).collect();
                let mut event = String::from("message");
                let mut data = String::new();
                for line in block.lines() {
                    if let Some(name) = line.strip_prefix("event:") {
                        event = name.trim().to_owned();
                    } else if let Some(text) = line.strip_prefix("data:") {
                        data.push_str(text.trim_start());
                    }
                }
                if data.is_empty() && event == "message" {
                    continue;
                }
                return Some(Message {
                    event,
                    data: serde_json::from_str(&data).unwrap_or(Value::String(data)),
                });
            }
            let chunk = tokio::time::timeout(Duration::from_secs(30), self.response.chunk())
                .await
                .expect("a message within 30 s")
                .unwrap()?;
            self.buffer.push_str(std::str::from_utf8(&chunk).unwrap());
        }
    }

    /// The next message with this name (others skipped).
    async fn next_named(&mut self, name: &str) -> Message {
        loop {
            let message = self.next().await.expect("the stream is open");
            if message.event == name {
                return message;
            }
        }
    }
}

/// A short session's log, simulated (not sent).
fn log_of(session: &Session) -> Vec<Event> {
    shared::simulate::play(session.world(), &short_plan(session))
}

/// The moments `shared::mind` gives for a log, here.
fn moments_here(session: &Session, log: &[Event]) -> Vec<Value> {
    let config: SessionConfig = serde_json::from_value(session.config.clone()).unwrap();
    shared::mind::moments(session.world(), session.condition, &config, log)
        .unwrap()
        .iter()
        .map(|m| serde_json::to_value(m).unwrap())
        .collect()
}

#[tokio::test]
async fn the_sessions_list_filters_by_condition_stage_exclusion_day_and_id() {
    let app = spawn_app().await;
    let surveyed = app.surveyed_session(None).await;
    app.clock.advance(time::Duration::seconds(1));
    let fresh = app.consent().await;
    app.clock.advance(time::Duration::seconds(1));
    let excluded = app.consent().await;
    let response = app
        .admin(Method::POST, &format!("/admin/sessions/{}/exclude", excluded.id))
        .json(&serde_json::json!({"reason": "a test"}))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let ids = |list: &Value| -> Vec<String> {
        list["sessions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["session_id"].as_str().unwrap().to_owned())
            .collect()
    };
    let list = |query: &str| {
        let request = app.admin(Method::GET, &format!("/admin/api/sessions{query}"));
        async move { fetch_json(request).await }
    };
    let all = list("").await;
    assert_eq!(all["matched"], 3);
    // Newest first.
    assert_eq!(
        ids(&all),
        vec![excluded.id.clone(), fresh.id.clone(), surveyed.id.clone()]
    );
    assert_eq!(ids(&list("?stage=surveyed").await), vec![surveyed.id.clone()]);
    assert_eq!(ids(&list("?excluded=true").await), vec![excluded.id.clone()]);
    assert_eq!(list("?excluded=false").await["matched"], 2);
    let condition = surveyed.condition.to_string();
    let of_condition = list(&format!("?condition={condition}")).await;
    assert!(ids(&of_condition).contains(&surveyed.id));
    assert!(
        of_condition["sessions"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["condition"] == condition.as_str())
    );
    assert_eq!(
        ids(&list(&format!("?id={}", &fresh.id[..8])).await),
        vec![fresh.id.clone()]
    );
    let day = |s: &Value| s["created_at"].as_str().unwrap()[..10].to_owned();
    let (oldest, newest) = (day(&all["sessions"][2]), day(&all["sessions"][0]));
    assert_eq!(list(&format!("?from={oldest}&to={newest}")).await["matched"], 3);
    assert_eq!(list("?to=2000-01-01").await["matched"], 0);
    // An empty value is no filter (a form's "any").
    assert_eq!(list("?condition=&stage=").await["matched"], 3);
    assert_eq!(all["sessions"][2]["stage"], "surveyed");
    assert_eq!(all["sessions"][0]["excluded"], true);

    for bad in [
        "?condition=teaching",
        "?stage=done",
        "?excluded=maybe",
        "?from=yesterday",
    ] {
        let response = app
            .admin(Method::GET, &format!("/admin/api/sessions{bad}"))
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY, "{bad}");
        let body: Value = response.json().await.unwrap();
        assert_eq!(body["error"], "invalid_filter", "{bad}: {body}");
    }

    // The page: a row per session, each a link to its page.
    let page = app
        .admin(Method::GET, "/admin/sessions?stage=surveyed")
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), StatusCode::OK);
    let html = page.text().await.unwrap();
    assert!(
        html.contains(&format!("/admin/sessions/{}", surveyed.id)),
        "{html}"
    );
    assert!(!html.contains(&fresh.id));
    let page = app
        .admin(Method::GET, "/admin/sessions?stage=done")
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert!(page.text().await.unwrap().contains("filter-problem"));
}

#[tokio::test]
async fn a_session_record_has_its_measures_answers_batches_and_exclusion() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let log = log_of(&session);
    let batches = app.send_log(&session, &log, 40).await;
    assert_eq!(
        app.survey(&session, &crate::helpers::answers(5)).await.status(),
        StatusCode::CREATED
    );
    app.admin(Method::POST, &format!("/admin/sessions/{}/exclude", session.id))
        .json(&serde_json::json!({"reason": "talked to the experimenter"}))
        .send()
        .await
        .unwrap();

    let record = fetch_json(app.admin(Method::GET, &format!("/admin/api/sessions/{}", session.id))).await;
    assert_eq!(record["session_id"], session.id.as_str());
    assert_eq!(record["stage"], "surveyed");
    assert_eq!(record["events"], log.len());
    assert_eq!(record["excluded"], true);
    assert_eq!(record["exclusion_reason"], "talked to the experimenter");
    let survey = &record["survey"];
    assert_eq!(
        survey["answers"].as_array().unwrap().len(),
        shared::api::SURVEY_ITEMS
    );
    let given: Vec<Value> = crate::helpers::answers(5).into_iter().map(Value::from).collect();
    let stored: Vec<Value> = survey["answers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["answer"].clone())
        .collect();
    assert_eq!(stored, given);
    assert!(
        survey["answers"][0]["text"]
            .as_str()
            .is_some_and(|t| !t.is_empty())
    );
    assert_eq!(survey["comment"], "a bot was here");
    let lines = record["batches"].as_array().unwrap();
    assert_eq!(lines.len() as u64, batches);
    let mut first = 0;
    for (seq, line) in lines.iter().enumerate() {
        assert_eq!(line["seq"], seq);
        assert_eq!(line["first_event"], first);
        first += line["events"].as_u64().unwrap();
        assert!(line["received_at"].as_str().unwrap().ends_with('Z'));
    }
    assert_eq!(first as usize, log.len());
    // The measures are measures.csv's, by name.
    let measures = app.export("/admin/export/measures.csv").await;
    let row = &measures.rows_where("session_id", &session.id)[0];
    for m in record["measures"].as_array().unwrap() {
        let name = m["name"].as_str().unwrap();
        let cell = &row[name];
        match &m["value"] {
            Value::Number(v) => assert_eq!(cell.parse::<f64>().unwrap(), v.as_f64().unwrap(), "{name}"),
            Value::String(word) => assert_eq!(cell, word, "{name}"),
            other => assert_eq!((cell.as_str(), other), ("", &Value::Null), "{name}"),
        }
    }

    let page = app
        .admin(Method::GET, &format!("/admin/sessions/{}?step=3", session.id))
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), StatusCode::OK);
    let html = page.text().await.unwrap();
    assert!(html.contains(r#"data-step="3""#), "{html}");
    assert!(html.contains(r#"data-live="false""#));
    assert!(html.contains("talked to the experimenter"));
    assert!(html.contains("/static/viewer.js"));
    for bad in ["?step=two", "?step=-1", "?step=2147483648"] {
        let response = app
            .admin(Method::GET, &format!("/admin/sessions/{}{bad}", session.id))
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY, "{bad}");
    }

    let unknown = uuid_like();
    for path in [
        format!("/admin/api/sessions/{unknown}"),
        format!("/admin/api/sessions/{unknown}/log"),
        format!("/admin/api/sessions/{unknown}/mind"),
        format!("/admin/api/sessions/{unknown}/live"),
        format!("/admin/sessions/{unknown}"),
        "/admin/api/sessions/not-an-id/log".to_owned(),
    ] {
        let response = app.admin(Method::GET, &path).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::NOT_FOUND, "{path}");
    }
    for path in [
        format!("/admin/api/sessions/{}", session.id),
        format!("/admin/api/sessions/{}/log", session.id),
        format!("/admin/api/sessions/{}/live", session.id),
        format!("/admin/api/sessions/{}/mind", session.id),
        "/admin/api/overview/live".to_owned(),
        "/admin/api/sessions".to_owned(),
    ] {
        let response = app.request(Method::GET, &path).send().await.unwrap();
        assert_eq!(response.status(), StatusCode::UNAUTHORIZED, "{path}");
    }
}

/// A random session id that names no session.
fn uuid_like() -> String {
    "00000000-0000-4000-8000-000000000000".to_owned()
}

#[tokio::test]
async fn the_mind_at_each_step_is_the_replay_of_shared() {
    let app = spawn_app_with(|study| study.conditions = vec![shared::Condition::GazeGuide]).await;
    let session = app.consent().await;
    let log = log_of(&session);
    app.send_log(&session, &log, 50).await;
    let here = moments_here(&session, &log);
    let mind = |query: String| {
        let request = app.admin(
            Method::GET,
            &format!("/admin/api/sessions/{}/mind{query}", session.id),
        );
        async move { fetch_json(request).await }
    };
    // After the last event.
    assert_eq!(mind(String::new()).await, *here.last().unwrap());
    // Each event's moment; its state is the one the server stored for it.
    let stored = app.get_session(&session).await;
    for index in [0, log.len() / 2, log.len() - 1] {
        let moment = mind(format!("?event={index}")).await;
        assert_eq!(moment, here[index], "event {index}");
        assert_eq!(moment["state"], stored["events"][index]["state"], "event {index}");
    }
    // Step k is right after the k-th action; step 0 the first event.
    let actions: Vec<usize> = log
        .iter()
        .enumerate()
        .filter(|(_, e)| matches!(e.kind, shared::EventKind::Action { .. }))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(mind("?step=0".into()).await, here[0]);
    for k in [1, actions.len() / 2, actions.len()] {
        let moment = mind(format!("?step={k}")).await;
        assert_eq!(moment, here[actions[k - 1]], "step {k}");
        assert_eq!(moment["step"], k);
    }
    for (query, code) in [
        (format!("?step={}", actions.len() + 1), "step_beyond_log"),
        (format!("?event={}", log.len()), "event_beyond_log"),
        ("?step=1&event=1".to_owned(), "invalid_query"),
        ("?step=-1".to_owned(), "invalid_query"),
    ] {
        let response = app
            .admin(
                Method::GET,
                &format!("/admin/api/sessions/{}/mind{query}", session.id),
            )
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY, "{query}");
        let body: Value = response.json().await.unwrap();
        assert_eq!(body["error"], code, "{query}: {body}");
    }
}

#[tokio::test]
async fn a_live_viewer_gets_the_log_then_each_batch_then_gone_and_changes_nothing() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let log = shared::simulate::play(session.world(), &crate::helpers::expert_plan(&session));
    assert!(log.len() > 60, "a log long enough for four batches");
    let (first, rest) = log.split_at(10);
    assert_eq!(app.post_events(&session, 0, first).await.status(), StatusCode::OK);

    let before = app.dump().await;
    let mut stream = EventStream::open(&app, &format!("/admin/api/sessions/{}/live", session.id)).await;
    let opening = stream.next().await.unwrap();
    assert_eq!(opening.event, "log");
    assert_eq!(opening.data["session_id"], session.id.as_str());
    assert_eq!(opening.data["events"], crate::helpers::events_json(first));
    assert_eq!(opening.data["config"], session.config);
    assert_eq!(opening.data["batches"][0]["events"], first.len());
    // Watching stored nothing, not even that the session was seen.
    assert_eq!(app.dump().await, before);
    // A second watcher of the same session.
    let mut second = EventStream::open(&app, &format!("/admin/api/sessions/{}/live", session.id)).await;
    assert_eq!(second.next().await.unwrap().event, "log");

    let mut held = first.len();
    for (seq, chunk) in (1u64..).zip(rest.chunks(15).take(3)) {
        assert_eq!(
            app.post_events(&session, seq, chunk).await.status(),
            StatusCode::OK
        );
        for watcher in [&mut stream, &mut second] {
            let batch = watcher.next_named("batch").await;
            assert_eq!(batch.data["seq"], seq);
            assert_eq!(batch.data["first_event"], held);
            assert_eq!(batch.data["events"], crate::helpers::events_json(chunk));
            assert!(batch.data["received_at"].as_str().unwrap().ends_with('Z'));
        }
        held += chunk.len();
    }
    // A re-sent batch is no new batch: nothing is pushed for it.
    let resent = &rest[30..45];
    assert_eq!(
        app.post_events(&session, 3, resent).await.status(),
        StatusCode::OK
    );

    let response = app
        .session_api(Method::DELETE, &session, "")
        .send()
        .await
        .unwrap();
    assert!(response.status().is_success(), "{}", response.status());
    let gone = stream.next().await.unwrap();
    assert_eq!(gone.event, "gone", "{gone:?}");
    // The stream ends after `gone`.
    assert!(stream.next().await.is_none());
}

#[tokio::test]
async fn the_overview_stream_follows_consents_and_lists_sessions_being_played() {
    let app = spawn_app().await;
    let mut stream = EventStream::open(&app, "/admin/api/overview/live").await;
    let first = stream.next_named("overview").await;
    assert_eq!(first.data["conditions"].as_array().unwrap().len(), 4);
    assert_eq!(first.data["playing_now"], Value::Array(vec![]));
    let session = app.consent().await;
    let next = stream.next_named("overview").await;
    let consented: i64 = next.data["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["funnel"]["consented"].as_i64().unwrap())
        .sum();
    assert_eq!(consented, 1);
    assert_eq!(next.data["playing_now"][0]["session_id"], session.id.as_str());
    assert_eq!(next.data["playing_now"][0]["playing"], true);
    // The overview page lists it with a link to its viewer.
    let html = app
        .admin(Method::GET, "/admin")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(html.contains(&format!("/admin/sessions/{}", session.id)));
}

#[tokio::test]
async fn open_streams_end_when_the_server_shuts_down_gracefully() {
    let dir = tempfile::tempdir().unwrap();
    let served = crate::helpers::serve(&dir.path().join("study.db"), &[]);
    let client = reqwest::Client::new();
    let token = format!("Bearer {}", crate::helpers::ADMIN_TOKEN);
    let created: Value = client
        .post(format!("{}/api/sessions", served.url()))
        .json(&serde_json::json!({"consent": true}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = created["session_id"].as_str().unwrap();
    let mut streams = Vec::new();
    for path in [
        format!("/admin/api/sessions/{id}/live"),
        "/admin/api/overview/live".to_owned(),
    ] {
        let mut response = client
            .get(format!("{}{path}", served.url()))
            .header("Authorization", &token)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{path}");
        // The first message has come: the stream is open.
        assert!(response.chunk().await.unwrap().is_some(), "{path}");
        streams.push(response);
    }
    let stopped = tokio::task::spawn_blocking(move || served.stop().unwrap())
        .await
        .unwrap();
    // SIGTERM, not the SIGKILL that `stop` sends after 30 s of waiting.
    assert!(
        stopped.status.success(),
        "{:?}: {:?}",
        stopped.status,
        stopped.stderr
    );
    for mut stream in streams {
        while let Ok(Some(_)) = stream.chunk().await {}
    }
}
