//! A bot participant per condition, through `api_client` (the client and
//! the player that `sophie simulate --into` and the load tool use): the
//! `shared` learner with the expert teacher plays whole sessions through the
//! API, and the exports then hold exactly what it sent.

use std::collections::HashMap;

use api_client::player::plan;
use api_client::{ApiClient, PlayOptions, Player, Session};
use serde_json::{Value, json};
use shared::api::{RaffleEntry, SessionCreated, SessionStage, SurveySubmission};
use shared::simulate::{StopRule, Teacher};
use shared::{Condition, Event, EventKind, Measure, Variant, World};

use crate::helpers::{Csv, answers, spawn_app};

/// A bot's session: as created, and what it sent.
struct Bot {
    created: SessionCreated,
    session: Session,
    condition: Condition,
    variant: Variant,
    log: Vec<Event>,
}

/// Compares a measures.csv row with what `shared` computes from the bot's own log.
fn assert_measures_match(row: &HashMap<String, String>, bot: &Bot) {
    let expected =
        shared::measures(World::get(bot.variant), bot.condition, &bot.log).expect("the bot's log replays");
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
    assert_eq!(row["condition"], bot.condition.name());
    assert_eq!(row["stage"], "surveyed");
    assert_eq!(row["excluded"], "false");
}

fn assert_events_match(events: &Csv, bot: &Bot) {
    let rows = events.rows_where("session_id", &bot.session.id);
    assert_eq!(rows.len(), bot.log.len(), "one row per event");
    for (i, (row, event)) in rows.iter().zip(&bot.log).enumerate() {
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
    let client = ApiClient::new(&app.url);
    // Four consents under balanced assignment cover the four conditions.
    let mut created = Vec::new();
    for _ in 0..4 {
        created.push(client.create_session().await.expect("a session"));
    }
    let mut conditions: Vec<Condition> = created.iter().map(|c| c.condition.parse().unwrap()).collect();
    conditions.sort();
    assert_eq!(conditions, Condition::ALL.to_vec());

    let mut bots = Vec::new();
    for (i, created) in created.into_iter().enumerate() {
        let session = Session::from(&created);
        let (plan, variant) = plan(&created, Teacher::Expert, StopRule::default()).unwrap();
        let log = shared::simulate::play(World::get(variant), &plan);
        assert!(matches!(log.last().unwrap().kind, EventKind::TestEnd { .. }));
        // Not a rehearsal: the server's clock moves on as it would have for
        // a participant playing in real time (it refuses times from the future).
        app.keep_pace(&session.id, &json!({ "events": log })).await;
        let mut player = Player::new(client.clone(), PlayOptions::default());
        let delivered = player
            .send_log(&session, &log, &mut ())
            .await
            .expect("every batch stored");
        assert!(delivered.complete);
        assert_eq!(delivered.batches, log.len().div_ceil(64) as u64);
        assert_eq!(delivered.events, log.len() as u64);
        assert_eq!(delivered.duplicates, 0);
        let survey = SurveySubmission {
            answers: answers(created.config.seed as i64 % 7)
                .into_iter()
                .map(Value::from)
                .collect(),
            comment: Some("a bot was here".into()),
        };
        let stored = player
            .survey(&session, &survey, &mut ())
            .await
            .expect("the survey");
        assert_eq!(stored.stage, SessionStage::Surveyed);
        let entry = RaffleEntry {
            email: format!("Bot{i}@Example.org "),
            token: Some(session.token.clone()),
        };
        assert!(client.enter_raffle(&entry).await.expect("the raffle").entered);

        // Resume sees exactly the log it sent.
        let view = client.session(&session).await.expect("the session");
        assert_eq!(view.stage, SessionStage::Surveyed);
        assert_eq!(view.next_seq, delivered.batches);
        assert_eq!(
            crate::helpers::as_sent(&Value::Array(view.events)),
            serde_json::to_value(&log).unwrap()
        );
        assert_eq!(view.config, created.config);
        bots.push(Bot {
            condition: plan.condition,
            variant,
            created,
            session,
            log,
        });
    }

    let events = app.export("/admin/export/events.csv").await;
    let measures = app.export("/admin/export/measures.csv").await;
    let surveys = app.export("/admin/export/surveys.csv").await;
    let exported = app.export("/admin/export/sessions.csv").await;
    assert_eq!(events.rows.len(), bots.iter().map(|b| b.log.len()).sum::<usize>());
    assert_eq!(measures.rows.len(), 4);
    for bot in &bots {
        let id = &bot.session.id;
        let seed = bot.created.config.seed;
        assert_events_match(&events, bot);
        let rows = measures.rows_where("session_id", id);
        assert_eq!(rows.len(), 1);
        assert_measures_match(&rows[0], bot);
        let survey = &surveys.rows_where("session_id", id)[0];
        let expected = answers(seed as i64 % 7);
        for (q, a) in expected.iter().enumerate() {
            assert_eq!(survey[&format!("q{}", q + 1)], a.to_string());
        }
        assert_eq!(survey["comment"], "a bot was here");
        let row = &exported.rows_where("session_id", id)[0];
        assert_eq!(row["stage"], "surveyed");
        assert_eq!(row["events"], bot.log.len().to_string());
        assert_eq!(row["raffle_entered"], "true");
        assert_eq!(row["seed"], seed.to_string());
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

    let study = client.study().await.expect("the study");
    assert_eq!(study.completed, 4);
}
