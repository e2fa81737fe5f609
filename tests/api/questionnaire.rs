//! The researcher's questionnaire (`[questionnaire]`): a questionnaire of
//! every kind of item answered by id through the JSON API and through the
//! page, bad answers refused naming the item with nothing stored, failed
//! attention checks counted, the long and the wide exports, the exclusion
//! rule, and the external questionnaire at the end.

use reqwest::header::LOCATION;
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use sophie_server::config::StudyConfig;

use crate::helpers::{Session, TestApp, browser_at_the_survey, fetch_json, short_plan, spawn_app_with};

/// A study file's questionnaire of every kind of item, on two pages.
const STUDY_FILE: &str = r#"
[questionnaire]
exclude_failed_checks = 1

[[questionnaire.pages]]
title = "About you"
items = [
  { id = "age", kind = "number", text = "Your age", min = 18, max = 99, integer = true },
  { id = "hours", kind = "number", text = "Hours a week at a computer", min = 0, max = 100 },
  { id = "hand", kind = "single", text = "Which hand do you write with?", options = ["left", "right"] },
  { id = "devices", kind = "multiple", text = "Devices you own", options = ["phone", "tablet", "laptop"] },
]

[[questionnaire.pages]]
title = "The game"
items = [
  { id = "fun", kind = "likert", text = "Teaching Sophie was fun.", points = 5, labels = ["not at all", "very much"] },
  { id = "clear", kind = "likert", text = "The task was clear.", points = 3, labels = ["no", "partly", "yes"], direction = "less" },
  { id = "check", kind = "attention", text = "To show you read this, choose blue.", options = ["red", "blue"], answer = "blue" },
  { id = "notes", kind = "text", text = "Anything else?", max_chars = 40 },
]
"#;

fn own_questionnaire(study: &mut StudyConfig) {
    let file = sophie_server::config::Settings::from_toml(STUDY_FILE).expect("the study file reads");
    file.study.validate().expect("the questionnaire is valid");
    study.questionnaire = file.study.questionnaire;
}

/// A tested session of the JSON API.
async fn tested(app: &TestApp) -> Session {
    let session = app.consent().await;
    let log = shared::simulate::play(session.world(), &short_plan(&session));
    app.send_log(&session, &log, 64).await;
    session
}

async fn post_items(app: &TestApp, session: &Session, items: Value) -> (StatusCode, Value) {
    let response = app
        .session_api(Method::POST, session, "/survey")
        .json(&json!({ "items": items }))
        .send()
        .await
        .unwrap();
    (response.status(), response.json().await.unwrap())
}

fn good(check: &str, notes: &str) -> Value {
    json!({
        "age": 42, "hours": 7.5, "hand": "left", "devices": ["laptop", "phone"],
        "fun": 4, "clear": 3, "check": check, "notes": notes,
    })
}

#[tokio::test]
async fn bad_answers_are_refused_naming_the_item_and_nothing_is_stored() {
    let app = spawn_app_with(own_questionnaire).await;
    let session = tested(&app).await;
    let mut cases: Vec<(&str, Value, &str)> = Vec::new();
    for (id, value, says) in [
        ("age", json!(17), "age: give a whole number from 18 to 99"),
        ("age", json!(40.5), "age: give a whole number"),
        ("hours", json!("many"), "hours: give a number from 0 to 100"),
        ("hand", json!("both"), "hand: choose one of the options"),
        (
            "devices",
            json!(["phone", "watch"]),
            "devices: `watch` is not one of the options",
        ),
        ("devices", json!([]), "please answer devices"),
        ("fun", json!(6), "fun: choose a whole number from 1 to 5"),
        ("check", json!("green"), "check: choose one of the options"),
        ("notes", json!("x".repeat(41)), "notes: at most 40 characters"),
        (
            "age",
            json!({"years": 40}),
            "item `age`: give a number, a text, or a list",
        ),
        ("age", Value::Null, "please answer age"),
    ] {
        let mut body = good("blue", "");
        body[id] = value;
        cases.push((id, body, says));
    }
    let mut unknown = good("blue", "");
    unknown["colour"] = json!("blue");
    cases.push(("colour", unknown, "the questionnaire has no item colour"));
    let before = app.dump().await;
    for (id, body, says) in cases {
        let (status, answer) = post_items(&app, &session, body).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{id}: {answer}");
        assert_eq!(answer["error"], "invalid_answers", "{answer}");
        let message = answer["message"].as_str().unwrap();
        assert!(message.contains(says), "{id}: {message}");
    }
    // The source's 18 answers are not this study's questionnaire.
    let source = app.survey(&session, &crate::helpers::answers(1)).await;
    assert_eq!(source.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(app.dump().await, before, "nothing stored");
    // Once every answer is valid, it is stored.
    let (status, answer) = post_items(&app, &session, good("blue", "")).await;
    assert_eq!(status, StatusCode::CREATED, "{answer}");
    assert_eq!(answer["stage"], "surveyed");
}

#[tokio::test]
async fn the_long_and_wide_exports_hold_every_answer_and_the_failed_checks() {
    let app = spawn_app_with(own_questionnaire).await;
    let attentive = tested(&app).await;
    let (status, _) = post_items(&app, &attentive, good("blue", "=SUM(A1)")).await;
    assert_eq!(status, StatusCode::CREATED);
    let careless = tested(&app).await;
    let (status, _) = post_items(&app, &careless, good("red", "")).await;
    assert_eq!(status, StatusCode::CREATED);

    let wide = app.export("/admin/export/surveys.csv").await;
    assert_eq!(
        wide.header,
        [
            "session_id",
            "condition",
            "submitted_at",
            "age",
            "hours",
            "hand",
            "devices",
            "fun",
            "clear",
            "check",
            "notes",
            "attention_failed"
        ]
    );
    assert_eq!(wide.rows.len(), 2);
    let row = &wide.rows_where("session_id", &attentive.id)[0];
    assert_eq!(row["age"], "42");
    assert_eq!(row["hours"], "7.5");
    assert_eq!(row["devices"], "phone;laptop", "in the options' order");
    assert_eq!(row["notes"], "'=SUM(A1)", "the formula guard");
    assert_eq!(row["attention_failed"], "0");
    let row = &wide.rows_where("session_id", &careless.id)[0];
    assert_eq!(row["check"], "red");
    assert_eq!(row["notes"], "", "an optional item left empty");
    assert_eq!(row["attention_failed"], "1", "the failed check is flagged");

    let long = app.export("/admin/export/survey_answers.csv").await;
    assert_eq!(
        long.header,
        ["session_id", "condition", "page", "item", "kind", "answer"]
    );
    let mine: Vec<Vec<String>> = long
        .rows
        .iter()
        .filter(|r| r[0] == careless.id)
        .map(|r| r[2..].to_vec())
        .collect();
    let expected: Vec<Vec<String>> = [
        ["1", "age", "number", "42"],
        ["1", "hours", "number", "7.5"],
        ["1", "hand", "single", "left"],
        ["1", "devices", "multiple", "phone"],
        ["1", "devices", "multiple", "laptop"],
        ["2", "fun", "likert", "4"],
        ["2", "clear", "likert", "3"],
        ["2", "check", "attention", "red"],
    ]
    .iter()
    .map(|r| r.iter().map(|c| c.to_string()).collect())
    .collect();
    assert_eq!(mine, expected);

    // The codebook describes the wide file's columns, the check's right answer too.
    let codebook = app.export("/admin/export/codebook").await;
    let described: Vec<String> = codebook
        .rows_where("file", "surveys.csv")
        .iter()
        .map(|r| r["column"].clone())
        .collect();
    assert_eq!(described, wide.header);
    let check = codebook
        .rows_where("column", "check")
        .into_iter()
        .find(|r| r["file"] == "surveys.csv")
        .unwrap();
    assert!(
        check["meaning"].contains("the right answer is `blue`"),
        "{check:?}"
    );

    // The exclusion rule: a session that failed a check is left out of the
    // analysis, and the analysis says why; the Likert items are compared
    // with their wording.
    let analysis = fetch_json(app.admin(Method::GET, "/admin/analysis?format=json")).await;
    let left_out = analysis["left_out"].as_array().unwrap();
    let reason = left_out
        .iter()
        .find(|l| l["session_id"] == careless.id)
        .unwrap_or_else(|| panic!("{left_out:?}"));
    assert!(
        reason["reason"].as_str().unwrap().contains("attention check"),
        "{reason}"
    );
    assert!(!left_out.iter().any(|l| l["session_id"] == attentive.id));
    let items = analysis["survey"]["items"].as_array().unwrap();
    let statements: Vec<&str> = items.iter().map(|i| i["statement"].as_str().unwrap()).collect();
    assert_eq!(statements, ["Teaching Sophie was fun.", "The task was clear."]);

    // `sophie analyze` with the study file reads the same.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.toml");
    std::fs::write(&file, STUDY_FILE).unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_sophie"))
        .arg("analyze")
        .arg("--db")
        .arg(crate::helpers::db_arg(&app.db_path()))
        .arg("--study")
        .arg(&file)
        .args(["--format", "json"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(report["left_out"], analysis["left_out"]);
    assert_eq!(report["survey"]["items"], analysis["survey"]["items"]);
    // Each item's hypothesis is its own (`clear` has `direction = "less"`).
    let hypotheses: Vec<&str> = analysis["survey"]["tables"][0]["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["hypothesis"].as_str().unwrap())
        .collect();
    assert_eq!(hypotheses.len(), 2, "{analysis}");
    assert_ne!(hypotheses[0], hypotheses[1], "`clear` has direction = \"less\"");
}

#[tokio::test]
async fn the_page_shows_every_page_with_its_progress_and_keeps_what_was_typed() {
    let app = spawn_app_with(|s| {
        own_questionnaire(s);
        s.raffle.enabled = false;
        s.external_questionnaire = Some(
            "https://x.qualtrics.com/jfe/form/SV_1?session={session}&pid={participant}"
                .to_owned()
                .try_into()
                .unwrap(),
        );
    })
    .await;
    let (session, cookie) = browser_at_the_survey(&app).await;
    let page = app.browser_get("/survey", &cookie).await.text().await.unwrap();
    assert!(page.contains("Page 1 of 2: About you"), "{page}");
    assert!(page.contains("Page 2 of 2: The game"));
    assert_eq!(page.matches("<progress").count(), 2);
    assert!(
        page.contains(r#"type="checkbox" name="devices[2]" value="laptop""#),
        "{page}"
    );
    assert!(
        page.contains(r#"type="number" id="age" name="age" min="18" max="99" step="1""#),
        "{page}"
    );

    // A refused answer: the page again, 422, the item named, what was typed kept.
    let mut form: Vec<(&str, &str)> = vec![
        ("age", "120"),
        ("hours", "3"),
        ("hand", "right"),
        ("devices[0]", "phone"),
        ("devices[2]", "laptop"),
        ("fun", "5"),
        ("clear", "2"),
        ("check", "blue"),
        ("notes", "typed <b>notes</b>"),
    ];
    let before = app.dump().await;
    let refused = app.post_form("/survey", &cookie, &form).await;
    assert_eq!(refused.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let text = refused.text().await.unwrap();
    assert!(text.contains("age: give a whole number from 18 to 99"), "{text}");
    assert!(text.contains(r#"class="item missing" id="item-age""#), "{text}");
    assert!(
        text.contains(r#"value="120""#),
        "the refused value is shown again"
    );
    assert!(text.contains(r#"value="laptop" checked"#));
    assert!(text.contains(r#"value="right" checked"#));
    assert!(
        text.contains("typed &lt;b&gt;notes&lt;&#x2f;b&gt;</textarea>"),
        "{text}"
    );
    assert_eq!(app.dump().await, before, "nothing stored");

    form[0] = ("age", "30");
    let stored = app.post_form("/survey", &cookie, &form).await;
    assert_eq!(stored.status(), StatusCode::SEE_OTHER);
    assert_eq!(stored.headers()[LOCATION], "/thanks");
    // The end: on to the external questionnaire with the session's id.
    let thanks = app.browser_get("/thanks", &cookie).await;
    assert_eq!(thanks.status(), StatusCode::SEE_OTHER);
    assert_eq!(
        thanks.headers()[LOCATION],
        format!(
            "https://x.qualtrics.com/jfe/form/SV_1?session={}&pid=",
            session.id
        )
        .as_str()
    );
    let long = app.export("/admin/export/survey_answers.csv").await;
    let devices: Vec<&str> = long
        .rows
        .iter()
        .filter(|r| r[3] == "devices")
        .map(|r| r[5].as_str())
        .collect();
    assert_eq!(devices, ["phone", "laptop"]);
}

#[tokio::test]
async fn the_default_questionnaire_is_answered_by_id_too_and_exports_as_before() {
    let app = crate::helpers::spawn_app().await;
    let by_source = tested(&app).await;
    app.submit_survey(&by_source, 2, "same").await;
    let by_id = tested(&app).await;
    let mut items = serde_json::Map::new();
    for (i, v) in crate::helpers::answers(2).iter().enumerate() {
        items.insert(format!("q{}", i + 1), json!(v));
    }
    items.insert("comment".into(), json!("same"));
    let (status, answer) = post_items(&app, &by_id, Value::Object(items)).await;
    assert_eq!(status, StatusCode::CREATED, "{answer}");
    let wide = app.export("/admin/export/surveys.csv").await;
    let cells = |s: &Session| wide.rows_where("session_id", &s.id)[0].clone();
    let (a, b) = (cells(&by_source), cells(&by_id));
    for column in (1..=18).map(|i| format!("q{i}")).chain(["comment".to_owned()]) {
        assert_eq!(a[&column], b[&column], "{column}");
    }
    let long = app.export("/admin/export/survey_answers.csv").await;
    assert_eq!(
        long.rows_where("session_id", &by_id.id).len(),
        19,
        "18 statements and the comment"
    );
}

#[tokio::test]
async fn the_questionnaire_speaks_the_participants_language() {
    let app = spawn_app_with(|s| {
        own_questionnaire(s);
        s.languages = vec!["en".into(), "de".into()];
    })
    .await;
    let (_, cookie) = browser_at_the_survey(&app).await;
    let german = format!("{cookie}; sophie_lang=de");
    let page = app.browser_get("/survey", &german).await.text().await.unwrap();
    assert!(page.contains("Seite 1 von 2: About you"), "{page}");
    assert!(page.contains("Meine Antworten senden"));
    let refused = app
        .post_form("/survey", &german, &[("age", "120"), ("hours", "3")])
        .await;
    assert_eq!(refused.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let text = refused.text().await.unwrap();
    assert!(text.contains("bitte beantworten Sie hand, devices"), "{text}");
    assert!(
        text.contains("age: geben Sie eine ganze Zahl von 18 bis 99 an"),
        "{text}"
    );
    assert!(
        text.contains("Bitte wählen Sie mindestens eine Antwort."),
        "{text}"
    );
}

#[tokio::test]
async fn the_source_s_statements_speak_the_participants_language_and_are_stored_as_the_study_s() {
    let app = spawn_app_with(|s| s.languages = vec!["en".into(), "de".into()]).await;
    let (_, cookie) = browser_at_the_survey(&app).await;
    let german = format!("{cookie}; sophie_lang=de");
    let page = app.browser_get("/survey", &german).await.text().await.unwrap();
    assert!(
        page.contains("Es hat mir Spaß gemacht, Sophie zu unterrichten."),
        "{page}"
    );
    assert!(page.contains("stimme voll und ganz zu"), "{page}");
    assert!(!page.contains("I enjoyed teaching Sophie."), "{page}");
    let english = app.browser_get("/survey", &cookie).await.text().await.unwrap();
    assert!(english.contains("I enjoyed teaching Sophie."), "{english}");

    let mut form: Vec<(String, String)> = (1..=18).map(|i| (format!("q{i}"), "5".to_owned())).collect();
    form.push(("comment".into(), "Danke".into()));
    let sent = app.post_form("/survey", &german, &form).await;
    assert_eq!(sent.status(), StatusCode::SEE_OTHER);
    let surveys = app.export("/admin/export/surveys.csv").await;
    assert_eq!(surveys.rows.len(), 1);
    assert_eq!(surveys.rows[0][surveys.column("q1")], "5");
    let codebook = app.export("/admin/export/codebook").await;
    let meanings: Vec<&String> = codebook
        .rows
        .iter()
        .map(|r| &r[codebook.column("meaning")])
        .collect();
    assert!(
        meanings.iter().any(|m| m.contains("I enjoyed teaching Sophie.")),
        "the codebook gives the study's wording: {meanings:?}"
    );
}

#[test]
fn the_source_s_wording_is_the_english_catalogue_s() {
    let statements = sophie_server::config::default_survey();
    assert_eq!(statements.len(), 18);
    assert_eq!(statements[0].text, "I enjoyed teaching Sophie.");
    assert_eq!(statements[17].text, "I have experience with machine learning.");
    assert!(
        statements
            .iter()
            .all(|s| !s.text.starts_with("survey-statement-"))
    );
}

#[tokio::test]
async fn the_api_shows_the_questionnaire_as_asked_with_no_attention_answer() {
    let app = spawn_app_with(own_questionnaire).await;
    let shown = fetch_json(reqwest::Client::new().get(format!("{}/api/questionnaire", app.url))).await;
    assert_eq!(shown["source"], json!(false));
    let pages = shown["pages"].as_array().unwrap();
    assert_eq!(pages.len(), 2);
    assert_eq!(pages[0]["title"], "About you");
    assert_eq!(
        pages[0]["items"][0],
        json!({"kind": "number", "id": "age", "text": "Your age", "min": 18.0, "max": 99.0, "integer": true})
    );
    assert_eq!(
        pages[1]["items"][0],
        json!({"kind": "likert", "id": "fun", "text": "Teaching Sophie was fun.", "points": 5,
               "labels": ["not at all", "very much"]})
    );
    // The attention check looks like the single choice the page shows.
    let check = &pages[1]["items"][2];
    assert_eq!(
        check,
        &json!({"kind": "single", "id": "check", "text": "To show you read this, choose blue.",
                "options": ["red", "blue"]})
    );
    assert!(!shown.to_string().contains("\"answer\""), "{shown}");

    let default = crate::helpers::spawn_app().await;
    let source = fetch_json(reqwest::Client::new().get(format!("{}/api/questionnaire", default.url))).await;
    assert_eq!(source["source"], json!(true));
    let items = source["pages"][0]["items"].as_array().unwrap();
    assert_eq!(items.len(), 19, "18 statements and the comment");
    assert_eq!(items[0]["points"], 7);
    assert_eq!(items[18]["id"], "comment");
    assert_eq!(items[18]["required"], json!(false));
}

#[tokio::test]
async fn simulated_participants_answer_the_study_s_own_questionnaire() {
    let app = spawn_app_with(|study| {
        own_questionnaire(study);
        study.rehearsal = true;
    })
    .await;
    let players = sophie_server::cli::fill::fill(&app.url, shared::simulate::Teacher::Noisy, 6, 11)
        .await
        .expect("the bots answer the study's questionnaire");
    assert_eq!(players.len(), 6);
    let wide = app.export("/admin/export/surveys.csv").await;
    assert_eq!(wide.rows.len(), 6);
    for row in &wide.rows {
        let cell = |column: &str| row[wide.column(column)].clone();
        let age: i64 = cell("age").parse().expect("a whole age");
        assert!((18..=99).contains(&age), "{age}");
        assert!(["left", "right"].contains(&cell("hand").as_str()));
        assert!(!cell("devices").is_empty());
        let fun: u8 = cell("fun").parse().unwrap();
        assert!((1..=5).contains(&fun));
        assert!(["red", "blue"].contains(&cell("check").as_str()));
    }
}
