//! A mind for every stored log: the agent's mind (`/admin/api/sessions/{id}/mind`)
//! at every step and every event of logs from the simulator, from the game
//! as a browser plays it, and from a rehearsal bot whose choices are its own
//! (`verify_choices = false`), each a 200 equal to `shared::mind` run here,
//! with the session's other admin routes; and a stored log changed behind
//! the server's back, which gets a 409 or a documented field, never a 500.

use std::collections::BTreeSet;

use reqwest::{Method, StatusCode};
use serde_json::Value;
use shared::replay::Replay;
use shared::simulate::{self, Plan, StopRule};
use shared::{Condition, Event, EventKind, Outcome, SessionConfig};

use crate::helpers::{Session, TestApp, browser_at_play, expert_plan, send, spawn_app, spawn_app_with};

const NOT_OWN: &str = "logged choice, not the agent's: the agent would have chosen ";

fn config_of(session: &Session) -> SessionConfig {
    serde_json::from_value(session.config.clone()).unwrap()
}

/// A GET of an admin path: its status and its body as JSON (or as text).
async fn admin_get(app: &TestApp, path: &str) -> (StatusCode, Value) {
    let (status, _, body) = send(app.admin(Method::GET, path)).await;
    let json = serde_json::from_str(&body).unwrap_or(Value::String(body));
    (status, json)
}

/// The mind at `query`, which must be a 200.
async fn mind_at(app: &TestApp, session: &Session, query: &str) -> Value {
    let (status, body) = admin_get(app, &format!("/admin/api/sessions/{}/mind{query}", session.id)).await;
    assert_eq!(
        status,
        StatusCode::OK,
        "{} mind{query}: {body}",
        session.condition
    );
    body
}

/// Asks for the mind at every event and at every step of a stored log (and
/// after its end): each a 200 equal to the moment `shared::mind` gives here.
/// The session's record, log and page answer 200 too, its measures
/// computed. Returns the moments.
async fn the_mind_everywhere(app: &TestApp, session: &Session, log: &[Event]) -> Vec<Value> {
    let condition = session.condition;
    let here: Vec<Value> = shared::mind::moments(session.world(), condition, &config_of(session), log)
        .unwrap()
        .iter()
        .map(|m| serde_json::to_value(m).unwrap())
        .collect();
    assert_eq!(here.len(), log.len());
    for (index, moment) in here.iter().enumerate() {
        let served = mind_at(app, session, &format!("?event={index}")).await;
        assert_eq!(served, *moment, "{condition} event {index}");
        assert_eq!(served["index"], index);
        assert!(served["state"].is_string() && served["actions"].is_array());
    }
    let actions: Vec<usize> = (0..log.len()).filter(|&i| log[i].choice().is_some()).collect();
    assert!(!actions.is_empty());
    assert_eq!(mind_at(app, session, "?step=0").await, here[0]);
    for (k, &index) in (1..).zip(&actions) {
        let served = mind_at(app, session, &format!("?step={k}")).await;
        assert_eq!(served, here[index], "{condition} step {k}");
        assert_eq!(served["step"], k);
        let choice = &served["choice"];
        assert_eq!(choice["index"], index, "{condition} step {k}");
        assert!(!choice["why"].as_str().unwrap().is_empty());
        assert!(served["a_star"].as_array().is_some_and(|a| !a.is_empty()));
    }
    assert_eq!(mind_at(app, session, "").await, *here.last().unwrap());

    let (status, record) = admin_get(app, &format!("/admin/api/sessions/{}", session.id)).await;
    assert_eq!(status, StatusCode::OK, "{record}");
    assert_eq!(record["log_error"], Value::Null);
    let defined = record["measures"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| !m["value"].is_null())
        .count();
    assert!(defined > 5, "{condition}: {defined} measures defined");
    let (status, served_log) = admin_get(app, &format!("/admin/api/sessions/{}/log", session.id)).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(served_log["events"].as_array().unwrap().len(), log.len());
    let (status, page) = admin_get(app, &format!("/admin/sessions/{}", session.id)).await;
    assert_eq!(status, StatusCode::OK);
    assert!(!page.as_str().unwrap().contains("log-error"));
    here
}

/// The action events whose `why` says that the logged choice was not the agent's.
fn not_own(moments: &[Value]) -> usize {
    moments
        .iter()
        .filter(|m| m["event"] == "action")
        .filter(|m| m["choice"]["why"].as_str().unwrap().starts_with(NOT_OWN))
        .count()
}

/// Consents until the study has given every condition once: a session of each.
async fn one_of_each(mut consent: impl AsyncFnMut() -> Session) -> Vec<Session> {
    let mut seen = BTreeSet::new();
    let mut sessions = Vec::new();
    for _ in 0..40 {
        let session = consent().await;
        if seen.insert(session.condition) {
            sessions.push(session);
        }
        if seen.len() == Condition::ALL.len() {
            return sessions;
        }
    }
    panic!("balanced assignment gave only {seen:?}");
}

#[tokio::test]
async fn a_rehearsal_without_verification_has_a_mind_at_every_step_of_a_bot_whose_choices_are_its_own() {
    let app = spawn_app_with(|study| {
        study.rehearsal = true;
        study.verify_choices = false;
    })
    .await;
    for session in one_of_each(async || app.consent().await).await {
        let (world, condition) = (session.world(), session.condition);
        let log = simulate::own_choices(world, condition, session.seed(), 40);
        // Legal in the world, but not the agent's: a study that verifies
        // choices would refuse it.
        Replay::log(world, condition, &log).unwrap();
        assert!(Replay::verified_log(world, condition, &config_of(&session), &log).is_err());
        app.send_log(&session, &log, 25).await;
        let moments = the_mind_everywhere(&app, &session, &log).await;
        let actions = log.iter().filter(|e| e.choice().is_some()).count();
        let said = not_own(&moments);
        assert!(
            said * 2 > actions,
            "{condition}: {said} of {actions} said not the agent's"
        );
        assert_eq!(moments.last().unwrap()["stage"], "tested");
    }
    let measures = app.export("/admin/export/measures.csv").await;
    assert_eq!(measures.rows.len(), Condition::ALL.len());
}

#[tokio::test]
async fn a_simulated_session_has_its_own_agents_mind_at_every_step() {
    let app = spawn_app().await;
    for session in one_of_each(async || app.consent().await).await {
        let plan = Plan {
            stop: StopRule {
                max_actions: 40,
                perfect_checks: 3,
            },
            ..expert_plan(&session)
        };
        let log = simulate::play(session.world(), &plan);
        app.send_log(&session, &log, 50).await;
        let moments = the_mind_everywhere(&app, &session, &log).await;
        assert_eq!(not_own(&moments), 0, "{}", session.condition);
    }
}

/// A simulated log as the game in a browser writes it: the optional claims
/// after a training trial's last action (`goal` or `disaster`, then
/// `trial_start` before the next trial's first event), and in the
/// gaze-guide condition one cycle's gaze begun again, as after a reload.
fn like_the_game(session: &Session, log: &[Event]) -> Vec<Event> {
    let (_, replayed) = Replay::log(session.world(), session.condition, log).unwrap();
    let mut out = Vec::with_capacity(log.len() * 2);
    let mut trial_over = false;
    let mut reloaded = false;
    for (i, (event, r)) in log.iter().zip(&replayed).enumerate() {
        let reward = matches!(event.kind, EventKind::Reward { .. });
        if trial_over && !reward {
            out.push(Event::new(event.step, event.t_ms, EventKind::TrialStart));
            trial_over = false;
        }
        out.push(event.clone());
        if let EventKind::Gaze { .. } = event.kind
            && !reloaded
            && let Some(
                next @ Event {
                    kind: EventKind::Gaze { .. },
                    ..
                },
            ) = log.get(i + 1)
        {
            out.push(next.clone());
            out.push(Event {
                t_ms: next.t_ms,
                ..event.clone()
            });
            reloaded = true;
        }
        if r.stage == shared::LogStage::Training
            && let Some(outcome @ (Outcome::Goal | Outcome::Disaster)) = r.outcome
        {
            let claim = if outcome == Outcome::Goal {
                EventKind::Goal
            } else {
                EventKind::Disaster
            };
            out.push(Event::new(event.step + 1, event.t_ms, claim));
            trial_over = true;
        }
    }
    assert!(
        reloaded || session.condition != Condition::GazeGuide,
        "a gaze begun again"
    );
    let claims = out.len() - log.len();
    assert!(
        claims >= 2,
        "{}: {claims} events of the game's own",
        session.condition
    );
    out
}

#[tokio::test]
async fn a_session_played_like_the_real_game_has_a_mind_at_every_step() {
    let app = spawn_app().await;
    let mut cookies = Vec::new();
    let sessions = one_of_each(async || {
        let browser = browser_at_play(&app).await;
        let id = crate::helpers::attribute(&browser.play, "data-session-id", '"').to_owned();
        let session = app.browser_session(&id, &browser.cookie).await;
        cookies.push((id, browser.cookie));
        session
    })
    .await;
    for session in sessions {
        let cookie = &cookies.iter().find(|(id, _)| *id == session.id).unwrap().1;
        let plan = Plan {
            stop: StopRule {
                max_actions: 100,
                perfect_checks: 1,
            },
            ..expert_plan(&session)
        };
        let log = like_the_game(&session, &simulate::play(session.world(), &plan));
        // The game's outbox: small batches, each answered before the next.
        for (seq, batch) in (0..).zip(log.chunks(7)) {
            let response = app.post_events_with_cookie(&session, cookie, seq, batch).await;
            let status = response.status();
            assert_eq!(
                status,
                StatusCode::OK,
                "batch {seq}: {}",
                response.text().await.unwrap()
            );
        }
        let moments = the_mind_everywhere(&app, &session, &log).await;
        assert_eq!(not_own(&moments), 0, "{}", session.condition);
    }
}

#[tokio::test]
async fn a_stored_log_that_does_not_replay_gets_a_409_or_a_documented_field_never_a_500() {
    if crate::helpers::postgres_server().is_some() {
        // The log is changed in the SQLite file itself.
        return;
    }
    let app = spawn_app().await;
    let session = app.consent().await;
    let log = simulate::play(session.world(), &crate::helpers::short_plan(&session));
    app.send_log(&session, &log, 50).await;
    // Behind the server's back: a second `start` where an action was.
    let bad = log.iter().position(|e| e.choice().is_some()).unwrap() + 1;
    let second_start =
        serde_json::to_string(&Event::new(log[bad].step, log[bad].t_ms, EventKind::Start)).unwrap();
    let db = rusqlite::Connection::open(app.db_path()).unwrap();
    let changed = db
        .execute(
            "UPDATE events SET body = ?1 WHERE session_id = ?2 AND idx = ?3",
            rusqlite::params![second_start, session.id, bad as i64],
        )
        .unwrap();
    assert_eq!(changed, 1);

    // The moments before it are served; from it on, a 409 that names it.
    let before = mind_at(&app, &session, &format!("?event={}", bad - 1)).await;
    assert_eq!(before["index"], bad - 1);
    for query in [
        format!("?event={bad}"),
        format!("?event={}", log.len() - 1),
        String::new(),
        "?step=1000".into(),
    ] {
        let (status, body) =
            admin_get(&app, &format!("/admin/api/sessions/{}/mind{query}", session.id)).await;
        assert_eq!(status, StatusCode::CONFLICT, "mind{query}: {body}");
        assert_eq!(body["error"], "stored_log_unusable", "{body}");
        let message = body["message"].as_str().unwrap();
        assert!(message.contains(&format!("event {bad} (`start`)")), "{message}");
    }
    // The record says why it has no measures; the page shows it.
    let (status, record) = admin_get(&app, &format!("/admin/api/sessions/{}", session.id)).await;
    assert_eq!(status, StatusCode::OK, "{record}");
    let why = record["log_error"].as_str().unwrap();
    assert!(why.contains("does not replay") && why.contains("start"), "{why}");
    assert!(
        record["measures"]
            .as_array()
            .unwrap()
            .iter()
            .all(|m| m["value"].is_null())
    );
    let (status, page) = admin_get(&app, &format!("/admin/sessions/{}", session.id)).await;
    assert_eq!(status, StatusCode::OK);
    assert!(page.as_str().unwrap().contains("id=\"log-error\""));
    // The log itself is served as stored.
    let (status, _) = admin_get(&app, &format!("/admin/api/sessions/{}/log", session.id)).await;
    assert_eq!(status, StatusCode::OK);
}
