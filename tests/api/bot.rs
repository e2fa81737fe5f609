//! A bot participant per condition: the `shared` learner with the expert
//! teacher plays whole sessions through the API, and the exports then hold
//! exactly what it sent.

use std::collections::HashMap;

use reqwest::Method;
use shared::{Condition, Event, EventKind, Measure};

use crate::helpers::{Csv, Session, answers, expert_plan, fetch_json, spawn_app};

/// Compares a measures.csv row with what `shared` computes from the bot's own log.
fn assert_measures_match(row: &HashMap<String, String>, session: &Session, log: &[Event]) {
    let expected = shared::measures(session.world(), session.condition, log).expect("the bot's log replays");
    for measure in Measure::ALL {
        let cell = &row[measure.column()];
        match measure.of(&expected) {
            None => assert_eq!(cell, "", "{}: undefined must be an empty cell", measure.column()),
            Some(v) => {
                let got: f64 = cell
                    .parse()
                    .unwrap_or_else(|_| panic!("{} = {cell:?}", measure.column()));
                assert_eq!(got, v, "{}", measure.column());
            }
        }
    }
    let outcome = expected
        .test_outcome
        .map(|o| serde_json::to_value(o).unwrap().as_str().unwrap().to_owned());
    assert_eq!(row["test_outcome"], outcome.unwrap_or_default());
    assert_eq!(row["condition"], session.condition.name());
    assert_eq!(row["stage"], "surveyed");
    assert_eq!(row["excluded"], "false");
}

fn assert_events_match(events: &Csv, session: &Session, log: &[Event]) {
    let rows = events.rows_where("session_id", &session.id);
    assert_eq!(rows.len(), log.len(), "one row per event");
    for (i, (row, event)) in rows.iter().zip(log).enumerate() {
        assert_eq!(row["index"], i.to_string());
        assert_eq!(row["type"], event.kind.name());
        assert_eq!(row["step"], event.step.to_string());
        assert_eq!(row["t_ms"], event.t_ms.to_string());
        assert!(row["received_at"].ends_with('Z'), "UTC: {}", row["received_at"]);
        assert!(row["state"].starts_with("agent="), "{}", row["state"]);
        match &event.kind {
            EventKind::Action { action, a_star, .. } => {
                assert_eq!(row["action"], action.to_string());
                assert_eq!(row["a_star"], a_star.to_string());
                assert!(!row["transition"].is_empty());
            }
            EventKind::Reward { value, .. } => {
                assert_eq!(row["value"].parse::<f64>().unwrap(), value.value())
            }
            EventKind::Guidance { object } => {
                assert_eq!(row["object"], object.name());
                assert!(["true", "false"].contains(&row["seen"].as_str()));
            }
            EventKind::TestEnd { steps, score, .. } => {
                assert_eq!(row["test_steps"], steps.to_string());
                assert_eq!(row["test_score"], score.to_string());
            }
            _ => {}
        }
    }
}

#[tokio::test]
async fn an_expert_bot_plays_every_condition_and_the_exports_hold_what_it_sent() {
    let app = spawn_app().await;
    // Four consents under balanced assignment cover the four conditions.
    let mut sessions = Vec::new();
    for _ in 0..4 {
        sessions.push(app.consent().await);
    }
    let mut conditions: Vec<Condition> = sessions.iter().map(|s| s.condition).collect();
    conditions.sort();
    assert_eq!(conditions, Condition::ALL.to_vec());

    let mut logs = Vec::new();
    for (i, session) in sessions.iter().enumerate() {
        let log = app
            .play_through(
                session,
                &expert_plan(session),
                Some(&format!("Bot{i}@Example.org ")),
            )
            .await;
        assert!(matches!(log.last().unwrap().kind, EventKind::TestEnd { .. }));
        // Resume sees exactly the log it sent.
        let view = app.get_session(session).await;
        assert_eq!(view["stage"], "surveyed");
        assert_eq!(
            crate::helpers::as_sent(&view["events"]),
            serde_json::to_value(&log).unwrap()
        );
        assert_eq!(view["config"], session.config);
        logs.push(log);
    }

    let events = app.export("/admin/export/events.csv").await;
    let measures = app.export("/admin/export/measures.csv").await;
    let surveys = app.export("/admin/export/surveys.csv").await;
    let exported = app.export("/admin/export/sessions.csv").await;
    assert_eq!(events.rows.len(), logs.iter().map(Vec::len).sum::<usize>());
    assert_eq!(measures.rows.len(), 4);
    for (session, log) in sessions.iter().zip(&logs) {
        assert_events_match(&events, session, log);
        let rows = measures.rows_where("session_id", &session.id);
        assert_eq!(rows.len(), 1);
        assert_measures_match(&rows[0], session, log);
        let survey = &surveys.rows_where("session_id", &session.id)[0];
        let expected = answers(session.seed() as i64 % 7);
        for (q, a) in expected.iter().enumerate() {
            assert_eq!(survey[&format!("q{}", q + 1)], a.to_string());
        }
        assert_eq!(survey["comment"], "a bot was here");
        let row = &exported.rows_where("session_id", &session.id)[0];
        assert_eq!(row["stage"], "surveyed");
        assert_eq!(row["events"], log.len().to_string());
        assert_eq!(row["raffle_entered"], "true");
        assert_eq!(row["seed"], session.seed().to_string());
        assert!(!row["assignment_counts"].is_empty());
    }

    let raffle = app.export("/admin/raffle/export.csv").await;
    let mut emails: Vec<&str> = raffle
        .rows
        .iter()
        .map(|r| r[raffle.column("email")].as_str())
        .collect();
    emails.sort();
    assert_eq!(
        emails,
        [
            "bot0@example.org",
            "bot1@example.org",
            "bot2@example.org",
            "bot3@example.org"
        ]
    );
    assert!(raffle.rows.iter().all(|r| r[raffle.column("tickets")] == "3"));

    let study = fetch_json(app.request(Method::GET, "/api/study")).await;
    assert_eq!(study["completed"], 4);
}
