//! Recruitment platforms: Prolific, MTurk and another pool. Their ids
//! travel from the study URL through the consent, are stored apart, come
//! out only in `participants.csv`, and go with a withdrawal; each outcome
//! sends the participant back with its code; a platform's participant
//! plays once; missing, malformed and repeated ids are refused with
//! nothing stored.

use reqwest::header::{CONTENT_SECURITY_POLICY, LOCATION};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use sophie_server::config::StudyConfig;
use sophie_server::recruitment::{
    CompletionCodes, MTURK_SITES, MturkSettings, PoolSettings, ProlificSettings, Recruitment,
};

use crate::helpers::{Session, TestApp, attribute, set_cookies, short_plan, spawn_app, spawn_app_with};

const PID: &str = "5f1e2d3c4b5a69788796a5b4";
const STUDY: &str = "60aabbccddeeff0011223344";
const ATTEMPT: &str = "61aabbccddeeff0011223355";
const COMPLETE: &str = "https://app.prolific.com/submissions/complete?cc=";

fn codes() -> CompletionCodes {
    CompletionCodes {
        completed: "C1DONE".into(),
        no_consent: Some("NOCONSENT".into()),
        withdrew: Some("WITHDREW".into()),
        already_took_part: Some("REPEAT".into()),
        unsupported_browser: Some("NOWASM".into()),
    }
}

fn prolific(study: &mut StudyConfig) {
    study.recruitment = Recruitment::Prolific(ProlificSettings { codes: codes() });
}

fn prolific_query(pid: &str) -> String {
    format!("PROLIFIC_PID={pid}&STUDY_ID={STUDY}&SESSION_ID={ATTEMPT}")
}

fn prolific_form<'a>(pid: &'a str, choice: &'a str) -> Vec<(&'a str, &'a str)> {
    vec![
        ("PROLIFIC_PID", pid),
        ("STUDY_ID", STUDY),
        ("SESSION_ID", ATTEMPT),
        ("choice", choice),
    ]
}

async fn sessions_stored(app: &TestApp) -> i64 {
    let counts = app.store.row_counts().await.unwrap();
    counts.iter().find(|(t, _)| *t == "sessions").unwrap().1
}

fn location(response: &reqwest::Response) -> String {
    response.headers()[LOCATION].to_str().unwrap().to_owned()
}

/// `GET path` without cookies.
async fn get(app: &TestApp, path: &str) -> reqwest::Response {
    app.request(Method::GET, path).send().await.unwrap()
}

/// `POST /api/sessions?{query}` with consent given.
async fn api_consent(app: &TestApp, query: &str) -> reqwest::Response {
    app.request(Method::POST, &format!("/api/sessions?{query}"))
        .json(&json!({"consent": true}))
        .send()
        .await
        .unwrap()
}

/// A session created through the JSON API with a platform's ids in the
/// query; its cookie too (the API sets it).
async fn consent_with(app: &TestApp, query: &str) -> (Session, String) {
    let response = api_consent(app, query).await;
    assert_eq!(response.status(), StatusCode::CREATED);
    let cookie = set_cookies(&response).join("; ");
    let body: Value = response.json().await.unwrap();
    let session = Session {
        id: body["session_id"].as_str().unwrap().to_owned(),
        token: body["token"].as_str().unwrap().to_owned(),
        condition: body["condition"].as_str().unwrap().parse().unwrap(),
        variant: body["variant"].as_str().unwrap().parse().unwrap(),
        config: body["config"].clone(),
    };
    (session, cookie)
}

#[tokio::test]
async fn a_prolific_participant_goes_from_the_study_url_to_the_completion_code() {
    let app = spawn_app_with(|s| {
        prolific(s);
        s.raffle.enabled = false;
    })
    .await;
    // The introduction carries the ids on to the consent form, whose hidden
    // fields carry them to the consent.
    let intro = get(&app, &format!("/?{}", prolific_query(PID))).await;
    assert_eq!(intro.status(), StatusCode::OK);
    let html = intro.text().await.unwrap();
    assert!(
        html.contains(&format!("/consent?{}", prolific_query(PID).replace('&', "&amp;"))),
        "{html}"
    );
    let consent = get(&app, &format!("/consent?{}", prolific_query(PID))).await;
    assert_eq!(consent.status(), StatusCode::OK);
    let html = consent.text().await.unwrap();
    for (name, value) in [
        ("PROLIFIC_PID", PID),
        ("STUDY_ID", STUDY),
        ("SESSION_ID", ATTEMPT),
    ] {
        assert!(
            html.contains(&format!(r#"<input type="hidden" name="{name}" value="{value}">"#)),
            "{name} is a hidden field of the consent form"
        );
    }
    let agreed = app.post_form("/consent", "", &prolific_form(PID, "agree")).await;
    assert_eq!(agreed.status(), StatusCode::SEE_OTHER);
    assert_eq!(location(&agreed), "/play");
    let cookie = set_cookies(&agreed).join("; ");
    let play = app.browser_get("/play", &cookie).await.text().await.unwrap();
    let id = attribute(&play, "data-session-id", '"').to_owned();

    // The game and the survey, as the game sends them (the cookie).
    let session = app.browser_session(&id, &cookie).await;
    let log = shared::simulate::play(session.world(), &short_plan(&session));
    for (seq, chunk) in (0..).zip(log.chunks(40)) {
        let response = app.post_events_with_cookie(&session, &cookie, seq, chunk).await;
        assert_eq!(response.status(), StatusCode::OK);
    }
    let mut form: Vec<(String, String)> = (1..=18).map(|i| (format!("q{i}"), "4".to_owned())).collect();
    form.push(("comment".into(), String::new()));
    let surveyed = app.post_form("/survey", &cookie, &form).await;
    assert_eq!(surveyed.status(), StatusCode::SEE_OTHER);
    assert_eq!(location(&surveyed), "/thanks");
    let thanks = app.browser_get("/thanks", &cookie).await;
    assert_eq!(thanks.status(), StatusCode::SEE_OTHER);
    assert_eq!(location(&thanks), format!("{COMPLETE}C1DONE"));

    // participants.csv has the ids; no analysis export has any of them.
    let participants = app.export("/admin/export/participants.csv").await;
    assert_eq!(
        participants.header,
        [
            "session_id",
            "platform",
            "participant_id",
            "study_id",
            "attempt_id",
            "condition",
            "stage",
            "completed",
            "created_at",
            "completed_at",
            "excluded",
            "score",
            "bonus",
            "attention_failed",
            "preview",
            "pilot",
            "period"
        ]
    );
    assert_eq!(participants.rows.len(), 1);
    let row = &participants.rows[0];
    assert_eq!(&row[..5], [id.as_str(), "prolific", PID, STUDY, ATTEMPT]);
    assert_eq!(row[6], "surveyed");
    assert_eq!(row[7], "true");
    for export in [
        "/admin/export/sessions.csv",
        "/admin/export/events.csv",
        "/admin/export/measures.csv",
        "/admin/export/surveys.csv",
    ] {
        let text = app.export_response(export).await.text().await.unwrap();
        for secret in [PID, STUDY, ATTEMPT] {
            assert!(!text.contains(secret), "{export} holds a platform id");
        }
    }
    let analysis = app
        .admin(Method::GET, "/admin/analysis?format=csv")
        .send()
        .await
        .unwrap();
    assert!(!analysis.text().await.unwrap().contains(PID));
    // Forms may lead back to Prolific, and nowhere else.
    let csp = thanks.headers()[CONTENT_SECURITY_POLICY]
        .to_str()
        .unwrap()
        .to_owned();
    assert!(
        csp.contains("form-action 'self' https://app.prolific.com;"),
        "{csp}"
    );
}

#[tokio::test]
async fn a_prolific_link_without_its_ids_or_with_malformed_ones_is_a_page_that_says_so_and_stores_nothing() {
    let app = spawn_app_with(prolific).await;
    let cases = [
        (String::new(), "PROLIFIC_PID, STUDY_ID, SESSION_ID"),
        (format!("PROLIFIC_PID={PID}"), "STUDY_ID, SESSION_ID"),
        (prolific_query("not-an-id"), "PROLIFIC_PID"),
        (prolific_query("{{%PROLIFIC_PID%}}"), "placeholder"),
        (
            format!("PROLIFIC_PID={PID}&STUDY_ID=xyz&SESSION_ID={ATTEMPT}"),
            "STUDY_ID",
        ),
    ];
    for (query, named) in &cases {
        for path in ["/", "/consent"] {
            let response = get(&app, &format!("{path}?{query}")).await;
            assert_eq!(response.status(), StatusCode::BAD_REQUEST, "{path}?{query}");
            let page = response.text().await.unwrap();
            assert!(page.contains(named), "{path}?{query} names {named}: {page}");
            assert!(page.contains("Nothing was stored"));
        }
        // The consent form without (or with bad) hidden fields.
        let form: Vec<(String, String)> = serde_urlencoded::from_str(query).unwrap();
        let mut form: Vec<(&str, &str)> = form.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        form.push(("choice", "agree"));
        let response = app.post_form("/consent", "", &form).await;
        assert_eq!(response.status(), StatusCode::BAD_REQUEST, "consent with {query}");
        // The JSON API.
        let response = api_consent(&app, query).await;
        assert_eq!(response.status(), StatusCode::BAD_REQUEST, "api with {query}");
        let body: Value = response.json().await.unwrap();
        let code = body["error"].as_str().unwrap();
        assert!(
            code == "recruitment_ids_missing" || code == "recruitment_ids_malformed",
            "{body}"
        );
        assert!(
            body["message"]
                .as_str()
                .unwrap()
                .contains(named.split(',').next().unwrap())
                || named == &"placeholder"
        );
    }
    assert_eq!(sessions_stored(&app).await, 0, "nothing is stored");
}

#[tokio::test]
async fn the_same_prolific_participant_is_refused_by_the_server_in_any_browser_even_after_withdrawing() {
    let app = spawn_app_with(prolific).await;
    let first = app.post_form("/consent", "", &prolific_form(PID, "agree")).await;
    assert_eq!(first.status(), StatusCode::SEE_OTHER);
    let first_cookie = set_cookies(&first).join("; ");
    // The same browser, back at the study URL: it goes on with its session.
    let again_here = app
        .browser_get(&format!("/?{}", prolific_query(PID)), &first_cookie)
        .await;
    assert_eq!(again_here.status(), StatusCode::OK);
    assert!(
        again_here
            .text()
            .await
            .unwrap()
            .contains("Continue where you left off")
    );

    // Another browser (no cookies): the introduction, the consent form, the
    // consent itself and the JSON API all refuse, with Prolific's code.
    for path in ["/", "/consent"] {
        let response = get(&app, &format!("{path}?{}", prolific_query(PID))).await;
        assert_eq!(response.status(), StatusCode::SEE_OTHER, "{path}");
        assert_eq!(location(&response), format!("{COMPLETE}REPEAT"));
    }
    let second = app.post_form("/consent", "", &prolific_form(PID, "agree")).await;
    assert_eq!(second.status(), StatusCode::SEE_OTHER);
    assert_eq!(location(&second), format!("{COMPLETE}REPEAT"));
    assert!(set_cookies(&second).is_empty(), "no session cookie");
    let api = api_consent(&app, &prolific_query(PID)).await;
    assert_eq!(api.status(), StatusCode::CONFLICT);
    assert_eq!(api.json::<Value>().await.unwrap()["error"], "already_took_part");
    assert_eq!(sessions_stored(&app).await, 1);

    // Withdrawal: back to Prolific with its code, every id deleted; the
    // participant still took part.
    let withdrawn = app
        .with_cookie(Method::POST, "/withdraw", &first_cookie)
        .send()
        .await
        .unwrap();
    assert_eq!(withdrawn.status(), StatusCode::SEE_OTHER);
    assert_eq!(location(&withdrawn), format!("{COMPLETE}WITHDREW"));
    let dump = app.dump().await;
    for id in [PID, STUDY, ATTEMPT] {
        assert!(!dump.contains(id), "a platform id is left after the withdrawal");
    }
    assert!(app.export("/admin/export/participants.csv").await.rows.is_empty());
    let after = app.post_form("/consent", "", &prolific_form(PID, "agree")).await;
    assert_eq!(location(&after), format!("{COMPLETE}REPEAT"));
    assert_eq!(sessions_stored(&app).await, 0);
    // Another participant is welcome.
    let other = app
        .post_form(
            "/consent",
            "",
            &prolific_form("aaaaaaaaaaaaaaaaaaaaaaaa", "agree"),
        )
        .await;
    assert_eq!(location(&other), "/play");
}

#[tokio::test]
async fn declining_consent_and_an_unsupported_browser_go_back_to_prolific_with_their_codes() {
    let app = spawn_app_with(prolific).await;
    let declined = app
        .post_form("/consent", "", &prolific_form(PID, "decline"))
        .await;
    assert_eq!(declined.status(), StatusCode::SEE_OTHER);
    assert_eq!(location(&declined), format!("{COMPLETE}NOCONSENT"));
    let unsupported = get(&app, &format!("/unsupported?{}", prolific_query(PID))).await;
    assert_eq!(location(&unsupported), format!("{COMPLETE}NOWASM"));
    assert_eq!(sessions_stored(&app).await, 0, "declining stores nothing");
    // Not having consented, the participant may still take part.
    let agreed = app.post_form("/consent", "", &prolific_form(PID, "agree")).await;
    assert_eq!(location(&agreed), "/play");
}

#[tokio::test]
async fn an_outcome_without_a_code_shows_a_page_that_says_to_go_back() {
    let app = spawn_app_with(|s| {
        let mut codes = codes();
        codes.no_consent = None;
        s.recruitment = Recruitment::Prolific(ProlificSettings { codes });
    })
    .await;
    let declined = app
        .post_form("/consent", "", &prolific_form(PID, "decline"))
        .await;
    assert_eq!(declined.status(), StatusCode::OK);
    assert!(
        declined
            .text()
            .await
            .unwrap()
            .contains("Please go back to Prolific")
    );
}

fn mturk(study: &mut StudyConfig) {
    study.raffle.enabled = false;
    study.recruitment = Recruitment::Mturk(MturkSettings {
        codes: CompletionCodes {
            completed: "MTDONE".into(),
            no_consent: None,
            withdrew: None,
            already_took_part: None,
            unsupported_browser: None,
        },
        submit_to: MTURK_SITES.map(str::to_owned).to_vec(),
    });
}

fn mturk_query(worker: &str, assignment: &str) -> String {
    format!(
        "assignmentId={assignment}&hitId=3HITXYZ&workerId={worker}&turkSubmitTo=https%3A%2F%2Fworkersandbox.mturk.com"
    )
}

#[tokio::test]
async fn an_mturk_preview_starts_nothing_and_an_accepted_assignment_ends_with_the_external_submit_form() {
    let app = spawn_app_with(mturk).await;
    let preview = app
        .request(
            Method::GET,
            "/?assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE&hitId=3HITXYZ",
        )
        .send()
        .await
        .unwrap();
    assert_eq!(preview.status(), StatusCode::OK);
    let html = preview.text().await.unwrap();
    assert!(html.contains("Accept the HIT to begin"));
    assert!(!html.contains(">Begin<"), "no way in from a preview");
    let consent = app
        .post_form(
            "/consent",
            "",
            &[
                ("assignmentId", "ASSIGNMENT_ID_NOT_AVAILABLE"),
                ("hitId", "3HITXYZ"),
                ("choice", "agree"),
            ],
        )
        .await;
    assert_eq!(consent.status(), StatusCode::CONFLICT);
    let api = api_consent(&app, "assignmentId=ASSIGNMENT_ID_NOT_AVAILABLE").await;
    assert_eq!(api.json::<Value>().await.unwrap()["error"], "hit_not_accepted");
    assert_eq!(sessions_stored(&app).await, 0, "a preview stores nothing");

    let (session, cookie) = consent_with(&app, &mturk_query("A1WORKER", "3ASSIGNONE")).await;
    app.play_through(&session, &short_plan(&session), None).await;
    let thanks = app.browser_get("/thanks", &cookie).await;
    assert_eq!(thanks.status(), StatusCode::OK);
    let csp = thanks.headers()[CONTENT_SECURITY_POLICY]
        .to_str()
        .unwrap()
        .to_owned();
    assert!(csp.contains("https://workersandbox.mturk.com"), "{csp}");
    // minijinja writes `/` as `&#x2f;` in attributes (the browser reads it back).
    let html = thanks.text().await.unwrap().replace("&#x2f;", "/");
    assert!(
        html.contains(r#"action="https://workersandbox.mturk.com/mturk/externalSubmit""#),
        "{html}"
    );
    assert!(html.contains(r#"name="assignmentId" value="3ASSIGNONE""#));
    assert!(html.contains(r#"name="completion_code" value="MTDONE""#));
    let participants = app.export("/admin/export/participants.csv").await;
    assert_eq!(
        &participants.rows[0][1..5],
        ["mturk", "A1WORKER", "3HITXYZ", "3ASSIGNONE"]
    );

    // One play per worker, whatever the assignment.
    let again = api_consent(&app, &mturk_query("A1WORKER", "3ASSIGNTWO")).await;
    assert_eq!(again.status(), StatusCode::CONFLICT);
    let page = app
        .request(
            Method::GET,
            &format!("/?{}", mturk_query("A1WORKER", "3ASSIGNTWO")),
        )
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), StatusCode::CONFLICT);
    assert!(page.text().await.unwrap().contains("already taken part"));
    assert_eq!(sessions_stored(&app).await, 1);
}

#[tokio::test]
async fn mturk_ids_that_are_missing_malformed_or_send_elsewhere_are_refused() {
    let app = spawn_app_with(mturk).await;
    for query in [
        "assignmentId=3A&hitId=3H&workerId=A1".to_owned(),
        "assignmentId=3A&hitId=3H&turkSubmitTo=https%3A%2F%2Fwww.mturk.com".to_owned(),
        "assignmentId=3A&hitId=3H&workerId=a1-lower&turkSubmitTo=https%3A%2F%2Fwww.mturk.com".to_owned(),
        "assignmentId=3A&hitId=3H&workerId=A1&turkSubmitTo=https%3A%2F%2Fevil.example".to_owned(),
        "assignmentId=3A&hitId=3H&workerId=A1&turkSubmitTo=javascript%3Aalert(1)".to_owned(),
    ] {
        let page = get(&app, &format!("/?{query}")).await;
        assert_eq!(page.status(), StatusCode::BAD_REQUEST, "{query}");
        let api = api_consent(&app, &query).await;
        assert_eq!(api.status(), StatusCode::BAD_REQUEST, "{query}");
    }
    assert_eq!(sessions_stored(&app).await, 0);
}

fn pool(study: &mut StudyConfig) {
    study.raffle.enabled = false;
    study.recruitment = Recruitment::Pool(PoolSettings {
        name: "the SONA system".into(),
        redirect: "https://uni.example/credit?survey=7&id={label}&code={code}".into(),
        codes: CompletionCodes {
            completed: "SONAOK".into(),
            no_consent: Some("SONANO".into()),
            withdrew: None,
            already_took_part: None,
            unsupported_browser: None,
        },
    });
}

#[tokio::test]
async fn another_pool_takes_a_label_and_sends_it_back_through_its_template() {
    let app = spawn_app_with(pool).await;
    for bad in [
        "",
        "participant=",
        "participant=a%20b",
        "participant=%3Cscript%3E",
    ] {
        let page = get(&app, &format!("/?{bad}")).await;
        assert_eq!(page.status(), StatusCode::BAD_REQUEST, "{bad}");
    }
    let declined = app
        .post_form(
            "/consent",
            "",
            &[("participant", "s.1234"), ("choice", "decline")],
        )
        .await;
    assert_eq!(
        location(&declined),
        "https://uni.example/credit?survey=7&id=s.1234&code=SONANO"
    );
    let (session, cookie) = consent_with(&app, "participant=s.1234").await;
    app.play_through(&session, &short_plan(&session), None).await;
    let thanks = app.browser_get("/thanks", &cookie).await;
    assert_eq!(
        location(&thanks),
        "https://uni.example/credit?survey=7&id=s.1234&code=SONAOK"
    );
    let again = app
        .post_form("/consent", "", &[("participant", "s.1234"), ("choice", "agree")])
        .await;
    assert_eq!(again.status(), StatusCode::CONFLICT);
    assert!(
        again
            .text()
            .await
            .unwrap()
            .contains("Please go back to the SONA system")
    );
    assert_eq!(sessions_stored(&app).await, 1);
}

#[tokio::test]
async fn an_anonymous_link_ignores_platform_ids_and_stores_none() {
    let app = spawn_app().await;
    let intro = get(&app, &format!("/?{}", prolific_query(PID))).await;
    assert_eq!(intro.status(), StatusCode::OK);
    let (session, _) = consent_with(&app, &prolific_query(PID)).await;
    assert!(!app.dump().await.contains(PID));
    assert!(app.export("/admin/export/participants.csv").await.rows.is_empty());
    assert!(!session.id.is_empty());
    let csp = intro.headers()[CONTENT_SECURITY_POLICY]
        .to_str()
        .unwrap()
        .to_owned();
    assert!(csp.contains("form-action 'self';"), "{csp}");
}

#[tokio::test]
async fn a_rehearsal_of_a_platform_study_takes_simulated_participants_without_ids() {
    let app = spawn_app_with(|s| {
        prolific(s);
        s.rehearsal = true;
    })
    .await;
    let session = app.consent().await;
    assert!(!session.id.is_empty());
    assert!(app.export("/admin/export/participants.csv").await.rows.is_empty());
    // Ids that are given are still checked.
    let bad = api_consent(&app, "PROLIFIC_PID=nope").await;
    assert_eq!(bad.status(), StatusCode::BAD_REQUEST);
}
