//! The bonus: `participants.csv` carries each platform participant's
//! checked test score and the bonus the study file's `[bonus]` rule gives
//! it, and `bonuses.csv` is the list Prolific's bulk bonus payment takes
//! (`participant_id,amount` a line, no header).

use reqwest::StatusCode;
use serde_json::{Value, json};
use sophie_server::recruitment::{CompletionCodes, ProlificSettings, Recruitment};

use crate::helpers::{Session, TestApp, expert_plan, short_plan, spawn_app_with};

fn prolific_bonus_study(study: &mut sophie_server::config::StudyConfig) {
    study.recruitment = Recruitment::Prolific(ProlificSettings {
        codes: CompletionCodes {
            completed: "C1DONE".into(),
            no_consent: None,
            withdrew: None,
            already_took_part: None,
            unsupported_browser: None,
        },
    });
    study.raffle.enabled = false;
    // The lab study's shape: $5, plus up to $10 by the test's score.
    study.bonus =
        Some(toml::from_str("currency = \"USD\"\nbase = 5.0\nper_point = 0.15\nmax = 10.0").unwrap());
}

async fn prolific_consent(app: &TestApp, pid: &str) -> Session {
    let response = app
        .request(
            reqwest::Method::POST,
            &format!(
                "/api/sessions?PROLIFIC_PID={pid}&STUDY_ID=60aabbccddeeff0011223344&SESSION_ID=61{}",
                &pid[2..]
            ),
        )
        .json(&json!({"consent": true}))
        .send()
        .await
        .unwrap();
    let status = response.status();
    let body: Value = response.json().await.unwrap();
    assert_eq!(status, StatusCode::CREATED, "{body}");
    Session {
        id: body["session_id"].as_str().unwrap().to_owned(),
        token: body["token"].as_str().unwrap().to_owned(),
        condition: body["condition"].as_str().unwrap().parse().unwrap(),
        variant: body["variant"].as_str().unwrap().parse().unwrap(),
        config: body["config"].clone(),
    }
}

/// The rule of [`prolific_bonus_study`], computed here in cents on its own.
fn expected_bonus(score: u64) -> String {
    let cents = 500 + (15 * score).min(1000);
    format!("{}.{:02}", cents / 100, cents % 100)
}

#[tokio::test]
async fn participants_csv_has_the_score_and_the_bonus_and_bonuses_csv_is_prolifics_list() {
    let app = spawn_app_with(prolific_bonus_study).await;
    let expert = prolific_consent(&app, "5f00000000000000000000a1").await;
    app.play_through(&expert, &expert_plan(&expert), None).await;
    let short = prolific_consent(&app, "5f00000000000000000000b2").await;
    app.play_through(&short, &short_plan(&short), None).await;
    // Tested, but the questionnaire is not answered: a score, no bonus.
    let unfinished = prolific_consent(&app, "5f00000000000000000000c3").await;
    let log = shared::simulate::play(unfinished.world(), &short_plan(&unfinished));
    app.send_log(&unfinished, &log, 64).await;
    // Consented only: neither.
    let started = prolific_consent(&app, "5f00000000000000000000d4").await;

    // The scores the server checked, from measures.csv.
    let measures = app.export("/admin/export/measures.csv").await;
    let score_of = |session: &Session| measures.rows_where("session_id", &session.id)[0]["score"].clone();
    let participants = app.export("/admin/export/participants.csv").await;
    // Before the session flags that end every export of sessions' rows.
    assert_eq!(
        &participants.header[participants.header.len() - 6..participants.header.len() - 3],
        ["score", "bonus", "attention_failed"]
    );
    let mut paid = Vec::new();
    for (session, completed) in [
        (&expert, true),
        (&short, true),
        (&unfinished, false),
        (&started, false),
    ] {
        let row = &participants.rows_where("session_id", &session.id)[0];
        assert_eq!(row["score"], score_of(session), "{}", session.id);
        if completed {
            let score: u64 = row["score"].parse().expect("a completed session has a score");
            assert_eq!(row["bonus"], expected_bonus(score));
            paid.push(format!("{},{}", row["participant_id"], row["bonus"]));
        } else {
            assert_eq!(row["bonus"], "", "no bonus before the questionnaire");
        }
    }
    assert!(!score_of(&unfinished).is_empty(), "tested: it has a score");
    assert_eq!(score_of(&started), "");
    let expert_score: u64 = score_of(&expert).parse().unwrap();
    assert!(expert_score > 0, "the expert teaches the agent to score");

    // /admin links it.
    let overview = crate::helpers::fetch_text(app.admin(reqwest::Method::GET, "/admin")).await;
    assert!(overview.contains("/admin/export/bonuses.csv"), "{overview}");
    // bonuses.csv: no header, one line per completed participant.
    let response = app.export_response("/admin/export/bonuses.csv").await;
    let text = response.text().await.unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines,
        paid.iter().map(String::as_str).collect::<Vec<_>>(),
        "{text}"
    );
}

#[tokio::test]
async fn without_a_bonus_rule_the_bonus_is_empty_and_bonuses_csv_has_no_line() {
    let app = spawn_app_with(|s| {
        prolific_bonus_study(s);
        s.bonus = None;
    })
    .await;
    let session = prolific_consent(&app, "5f00000000000000000000e5").await;
    app.play_through(&session, &short_plan(&session), None).await;
    let participants = app.export("/admin/export/participants.csv").await;
    let row = &participants.rows_where("session_id", &session.id)[0];
    assert!(!row["score"].is_empty());
    assert_eq!(row["bonus"], "");
    let text = app
        .export_response("/admin/export/bonuses.csv")
        .await
        .text()
        .await
        .unwrap();
    assert_eq!(text, "");
}
