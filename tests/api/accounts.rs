//! Issue 24, items 3 and 4: researcher accounts with roles, the audit log
//! of every admin change, deletion on a participant's behalf found by their
//! platform id, study periods, previews counted nowhere, pilots flagged.

use std::collections::HashMap;

use reqwest::header::{ACCEPT, AUTHORIZATION, CONTENT_TYPE, LOCATION};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};

use sophie_server::config::{ResearcherEntry, Researchers, Role};
use sophie_server::domain::sha256_hex;
use sophie_server::recruitment::{CompletionCodes, ProlificSettings, Recruitment};

use crate::helpers::{
    Csv, Session, TestApp, attribute, fetch_json, set_cookies, short_plan, spawn_app, spawn_app_with,
    spawn_app_with_server,
};

const VIEWER_TOKEN: &str = "vera-the-viewer-0123456789abcdef0123456789";
const ADMIN_TOKEN: &str = "ada-the-admin-0123456789abcdef0123456789ab";

/// A study with two named researchers beside the admin token: `vera`
/// (viewer) and `ada` (admin).
async fn study_with_researchers() -> TestApp {
    spawn_app_with_server(
        |server| {
            server.researchers = Researchers::parse(vec![
                ResearcherEntry {
                    name: "vera".into(),
                    role: Role::Viewer,
                    token_sha256: sha256_hex(VIEWER_TOKEN.as_bytes()),
                },
                ResearcherEntry {
                    name: "ada".into(),
                    role: Role::Admin,
                    token_sha256: sha256_hex(ADMIN_TOKEN.as_bytes()),
                },
            ])
            .unwrap();
        },
        |_| {},
    )
    .await
}

fn as_researcher(app: &TestApp, token: &str, method: Method, path: &str) -> reqwest::RequestBuilder {
    app.request(method, path)
        .header(AUTHORIZATION, format!("Bearer {token}"))
}

/// Every operation of the served OpenAPI document (which the router is
/// built from: no route is served without being in it) that may change
/// something: under `/admin`, any method but GET, HEAD and OPTIONS.
async fn changing_admin_routes(app: &TestApp) -> Vec<(Method, String)> {
    let doc = fetch_json(app.request(Method::GET, "/api/openapi.json")).await;
    let mut routes = Vec::new();
    for (path, operations) in doc["paths"].as_object().unwrap() {
        // Signing in and out changes no study data, and a viewer may.
        if !path.starts_with("/admin") || path == "/admin/login" || path == "/admin/logout" {
            continue;
        }
        for method in operations.as_object().unwrap().keys() {
            if !["get", "head", "options", "parameters"].contains(&method.as_str()) {
                routes.push((method.to_uppercase().parse().unwrap(), path.clone()));
            }
        }
    }
    routes
}

/// A documented path with its parameters filled in.
fn concrete(path: &str, session: &str) -> String {
    path.replace("{id}", session)
        .replace("{annotation_id}", "1")
        .replace("{condition}", "baseline")
}

#[tokio::test]
async fn a_viewer_is_refused_every_change_and_every_admin_change_is_in_the_audit_export() {
    let app = study_with_researchers().await;
    let session = app.surveyed_session(Some("entrant@example.org")).await;
    let other = app.surveyed_session(None).await;

    // The viewer reads.
    for path in [
        "/admin",
        "/admin/sessions",
        "/admin/audit",
        "/admin/export/sessions.csv",
    ] {
        let response = as_researcher(&app, VIEWER_TOKEN, Method::GET, path)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{path}");
    }
    // ... and changes nothing, on every changing route, whatever the body.
    let routes = changing_admin_routes(&app).await;
    for expected in [
        "/admin/sessions/{id}/exclude",
        "/admin/sessions/{id}",
        "/admin/sessions/{id}/actions",
        "/admin/raffle/draw",
        "/admin/raffle",
        "/admin/period",
        "/admin/api/sessions/{id}/annotations",
        "/admin/api/annotations/{annotation_id}",
    ] {
        assert!(
            routes.iter().any(|(_, path)| path == expected),
            "{expected} is among the changing routes: {routes:?}"
        );
    }
    // Signed in through the form, the same.
    let signed_in = app
        .post_form("/admin/login", "", &[("token", VIEWER_TOKEN)])
        .await;
    assert_eq!(signed_in.status(), StatusCode::SEE_OTHER);
    let cookie = set_cookies(&signed_in).join("; ");
    let overview = app.browser_get("/admin", &cookie).await.text().await.unwrap();
    assert!(overview.contains(r#"<strong id="researcher">vera</strong>"#));
    assert!(
        !overview.contains(r#"id="new-period""#),
        "no button a viewer cannot use"
    );
    let before = app.dump().await;
    let body = json!({"reason": "a viewer tries", "winners": 1, "action": "delete", "step": 0, "code": "positive bias", "coder": "vera"});
    for (method, path) in &routes {
        let path = concrete(path, &session.id);
        let response = as_researcher(&app, VIEWER_TOKEN, method.clone(), &path)
            .json(&body)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::FORBIDDEN, "{method} {path}");
        let error: Value = response.json().await.unwrap();
        assert_eq!(error["error"], "read_only", "{method} {path}");
        assert!(
            error["message"].as_str().unwrap().contains("viewer"),
            "the body says why: {error}"
        );
    }
    let by_form = app
        .post_form(
            &format!("/admin/sessions/{}/actions", session.id),
            &cookie,
            &[("action", "exclude"), ("reason", "x")],
        )
        .await;
    assert_eq!(by_form.status(), StatusCode::FORBIDDEN);
    assert_eq!(
        app.dump().await,
        before,
        "a viewer's refused changes store nothing"
    );

    // Every change of an admin is in the audit log: ada's by bearer token,
    // the admin token's, and ada's through the forms of the pages.
    let ok = |response: reqwest::Response| {
        assert!(
            response.status().is_success() || response.status() == StatusCode::SEE_OTHER,
            "{response:?}"
        );
    };
    ok(as_researcher(
        &app,
        ADMIN_TOKEN,
        Method::POST,
        &format!("/admin/sessions/{}/exclude", session.id),
    )
    .json(&json!({"reason": "played twice"}))
    .send()
    .await
    .unwrap());
    ok(app
        .admin(Method::DELETE, &format!("/admin/sessions/{}/exclude", session.id))
        .json(&json!({"reason": "it was another person"}))
        .send()
        .await
        .unwrap());
    let annotation = fetch_json(
        as_researcher(
            &app,
            ADMIN_TOKEN,
            Method::POST,
            &format!("/admin/api/sessions/{}/annotations", other.id),
        )
        .json(&json!({"step": 0, "code": "positive bias", "coder": "ada"})),
    )
    .await;
    let annotation_id = annotation["id"].to_string();
    ok(as_researcher(
        &app,
        ADMIN_TOKEN,
        Method::PATCH,
        &format!("/admin/api/annotations/{annotation_id}"),
    )
    .json(&json!({"note": "on second look"}))
    .send()
    .await
    .unwrap());
    ok(as_researcher(
        &app,
        ADMIN_TOKEN,
        Method::DELETE,
        &format!("/admin/api/annotations/{annotation_id}"),
    )
    .send()
    .await
    .unwrap());
    let draw = fetch_json(
        as_researcher(&app, ADMIN_TOKEN, Method::POST, "/admin/raffle/draw")
            .json(&json!({"winners": 1, "seed": 42})),
    )
    .await;
    let ada = app.post_form("/admin/login", "", &[("token", ADMIN_TOKEN)]).await;
    let ada = set_cookies(&ada).join("; ");
    let drawn_page = app
        .post_form("/admin/raffle", &ada, &[("winners", "1"), ("seed", "42")])
        .await;
    assert_eq!(drawn_page.status(), StatusCode::OK);
    let drawn_page = drawn_page.text().await.unwrap();
    assert!(
        drawn_page.contains("entrant@example.org"),
        "the page shows the winner"
    );
    let excluded = app
        .post_form(
            &format!("/admin/sessions/{}/actions", other.id),
            &ada,
            &[("action", "exclude"), ("reason", "a bot")],
        )
        .await;
    assert_eq!(excluded.status(), StatusCode::SEE_OTHER);
    assert_eq!(
        excluded.headers()[LOCATION],
        format!("/admin/sessions/{}", other.id).as_str()
    );
    let period = fetch_json(
        app.admin(Method::POST, "/admin/period")
            .json(&json!({"reason": "the pilot is over"})),
    )
    .await;
    assert_eq!(period["period"], 2);
    let deleted = app
        .post_form(
            &format!("/admin/sessions/{}/actions", other.id),
            &ada,
            &[("action", "delete"), ("reason", "asked by e-mail")],
        )
        .await;
    assert_eq!(deleted.status(), StatusCode::SEE_OTHER);

    let audit = app.export("/admin/export/audit.csv").await;
    assert_eq!(
        audit.header,
        [
            "id",
            "at",
            "researcher",
            "role",
            "action",
            "session_id",
            "reason",
            "detail"
        ]
    );
    let column = |name: &str| audit.column(name);
    let rows: Vec<[&str; 4]> = audit
        .rows
        .iter()
        .map(|r| {
            [
                r[column("researcher")].as_str(),
                r[column("action")].as_str(),
                r[column("session_id")].as_str(),
                r[column("reason")].as_str(),
            ]
        })
        .collect();
    let s = session.id.as_str();
    assert_eq!(
        rows,
        [
            ["ada", "exclude", s, "played twice"],
            ["admin", "restore", s, "it was another person"],
            // The deleted session's id is cleared from every row.
            ["ada", "annotation_add", "", ""],
            ["ada", "annotation_edit", "", ""],
            ["ada", "annotation_delete", "", ""],
            ["ada", "raffle_draw", "", ""],
            ["ada", "raffle_draw", "", ""],
            ["ada", "exclude", "", "a bot"],
            ["admin", "new_period", "", "the pilot is over"],
            ["ada", "delete", "", "asked by e-mail"],
        ]
    );
    assert!(audit.rows.iter().all(|r| r[column("role")] == "admin"));
    let ids: Vec<&str> = audit.rows.iter().map(|r| r[column("id")].as_str()).collect();
    assert_eq!(ids, ["1", "2", "3", "4", "5", "6", "7", "8", "9", "10"]);
    let draw_detail = &audit.rows[5][column("detail")];
    assert!(
        draw_detail.contains(draw["draw_id"].as_str().unwrap()) && draw_detail.contains("seed 42"),
        "{draw_detail}"
    );
    // The audit page shows them, newest first, with local-time markup.
    let page = as_researcher(&app, VIEWER_TOKEN, Method::GET, "/admin/audit")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(page.contains("asked by e-mail") && page.contains("<time datetime=\"2026-12-15T"));
    assert!(
        page.find("asked by e-mail") < page.find("played twice"),
        "newest first"
    );
    // And the codebook describes the export.
    let codebook = app.export("/admin/export/codebook").await;
    let described: Vec<&str> = codebook
        .rows
        .iter()
        .filter(|r| r[1] == "audit.csv")
        .map(|r| r[2].as_str())
        .collect();
    assert_eq!(described, audit.header);
}

#[tokio::test]
async fn a_wrong_researchers_token_signs_nobody_in_and_a_bad_reason_changes_nothing() {
    let app = study_with_researchers().await;
    let session = app.consent().await;
    let wrong = as_researcher(&app, &format!("{ADMIN_TOKEN}x"), Method::GET, "/admin/audit")
        .send()
        .await
        .unwrap();
    assert_eq!(wrong.status(), StatusCode::UNAUTHORIZED);
    // The hash itself is no token.
    let hash = sha256_hex(ADMIN_TOKEN.as_bytes());
    let by_hash = as_researcher(&app, &hash, Method::GET, "/admin")
        .send()
        .await
        .unwrap();
    assert_eq!(by_hash.status(), StatusCode::UNAUTHORIZED);

    let ada = app.post_form("/admin/login", "", &[("token", ADMIN_TOKEN)]).await;
    let ada = set_cookies(&ada).join("; ");
    let before = app.dump().await;
    let path = format!("/admin/sessions/{}", session.id);
    for body in [
        json!({}),
        json!({"reason": "  "}),
        json!({"reason": "x".repeat(1001)}),
    ] {
        let response = as_researcher(&app, ADMIN_TOKEN, Method::DELETE, &path)
            .json(&body)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY, "{body}");
        let error: Value = response.json().await.unwrap();
        assert_eq!(error["error"], "reason_required");
    }
    let unknown = as_researcher(
        &app,
        ADMIN_TOKEN,
        Method::DELETE,
        "/admin/sessions/00000000000000000000000000000000",
    )
    .json(&json!({"reason": "asked"}))
    .send()
    .await
    .unwrap();
    assert_eq!(unknown.status(), StatusCode::NOT_FOUND);
    let no_action = app
        .post_form(
            &format!("/admin/sessions/{}/actions", session.id),
            &ada,
            &[("action", "shred"), ("reason", "x")],
        )
        .await;
    assert_eq!(no_action.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        no_action
            .text()
            .await
            .unwrap()
            .contains("exclude, restore or delete")
    );
    assert_eq!(
        app.dump().await,
        before,
        "refused changes store nothing, audit rows neither"
    );
}

const PID: &str = "5f1e2d3c4b5a69788796a5b4";
const STUDY: &str = "60aabbccddeeff0011223344";
const ATTEMPT: &str = "61aabbccddeeff0011223355";

fn prolific(study: &mut sophie_server::config::StudyConfig) {
    study.recruitment = Recruitment::Prolific(ProlificSettings {
        codes: CompletionCodes {
            completed: "C1DONE".into(),
            no_consent: None,
            withdrew: Some("WITHDREW".into()),
            already_took_part: None,
            unsupported_browser: None,
        },
    });
}

/// The raw bytes of the database file and its WAL, as text where ASCII
/// (on PostgreSQL, whose files are the server's, the dump instead).
async fn raw_files(app: &TestApp) -> String {
    if crate::helpers::postgres_server().is_some() {
        return app.dump().await;
    }
    let db = app.db_path();
    let mut bytes = std::fs::read(&db).unwrap();
    bytes.extend(std::fs::read(db.with_file_name("study.db-wal")).unwrap_or_default());
    bytes
        .iter()
        .map(|&b| if b.is_ascii() { char::from(b) } else { '\0' })
        .collect()
}

/// A Prolific participant through the consent form, the game and the
/// questionnaire, with a comment; returns the session and its cookie.
async fn prolific_participant(app: &TestApp, pid: &str, comment: &str) -> (Session, String) {
    let form = [
        ("PROLIFIC_PID", pid),
        ("STUDY_ID", STUDY),
        ("SESSION_ID", ATTEMPT),
        ("choice", "agree"),
    ];
    let agreed = app.post_form("/consent", "", &form).await;
    assert_eq!(agreed.status(), StatusCode::SEE_OTHER);
    let cookie = set_cookies(&agreed).join("; ");
    let play = app.browser_get("/play", &cookie).await.text().await.unwrap();
    let id = attribute(&play, "data-session-id", '"').to_owned();
    let session = app.browser_session(&id, &cookie).await;
    let log = shared::simulate::play(session.world(), &short_plan(&session));
    for (seq, chunk) in (0..).zip(log.chunks(40)) {
        let response = app.post_events_with_cookie(&session, &cookie, seq, chunk).await;
        assert_eq!(response.status(), StatusCode::OK);
    }
    let mut answers: Vec<(String, String)> = (1..=18).map(|i| (format!("q{i}"), "4".to_owned())).collect();
    answers.push(("comment".into(), comment.into()));
    let surveyed = app.post_form("/survey", &cookie, &answers).await;
    assert!(surveyed.status().is_redirection(), "{:?}", surveyed.status());
    (session, cookie)
}

#[tokio::test]
async fn deletion_by_prolific_id_removes_the_session_everywhere() {
    let app = spawn_app_with(prolific).await;
    let comment = "only mine, 7d2e: forget this";
    let (gone, cookie) = prolific_participant(&app, PID, comment).await;
    let (keep, _) = prolific_participant(&app, "6a1e2d3c4b5a69788796a5b4", "").await;
    let token = cookie
        .split("; ")
        .find_map(|c| c.strip_prefix("sophie_session="))
        .unwrap();
    let token_hash = sophie_server::domain::SessionToken::parse(token).unwrap().hash();
    // A researcher's code on it, and an exclusion: rows of the audit log name it.
    app.admin(Method::POST, &format!("/admin/sessions/{}/exclude", gone.id))
        .json(&json!({"reason": "checking"}))
        .send()
        .await
        .unwrap();
    let traces = [gone.id.as_str(), PID, token_hash.as_str(), comment];
    let files = raw_files(&app).await;
    for trace in traces {
        assert!(files.contains(trace), "before, `{trace}` is in the files");
    }

    // The participant writes in with their Prolific id: the search finds them.
    let found = fetch_json(app.admin(Method::GET, &format!("/admin/api/search?q={PID}"))).await;
    assert_eq!(found["sessions"], json!([gone.id]));
    let page = app
        .admin(Method::GET, &format!("/admin/search?q={PID}"))
        .header(ACCEPT, "text/html")
        .send()
        .await
        .unwrap();
    assert_eq!(page.status(), StatusCode::SEE_OTHER);
    assert_eq!(
        page.headers()[LOCATION],
        format!("/admin/sessions/{}", gone.id).as_str()
    );
    // By its id's first characters too.
    let by_prefix =
        fetch_json(app.admin(Method::GET, &format!("/admin/api/search?q={}", &gone.id[..8]))).await;
    assert!(
        by_prefix["sessions"]
            .as_array()
            .unwrap()
            .contains(&json!(gone.id))
    );

    // The session page's button.
    let session_page = app
        .admin(Method::GET, &format!("/admin/sessions/{}", gone.id))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(session_page.contains(r#"id="delete-form""#) && session_page.contains("/actions"));
    let response = app
        .admin(Method::POST, &format!("/admin/sessions/{}/actions", gone.id))
        .form(&[("action", "delete"), ("reason", "asked by e-mail")])
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::SEE_OTHER);
    assert_eq!(response.headers()[LOCATION], "/admin/sessions?deleted=1");
    let listed = app
        .admin(Method::GET, "/admin/sessions?deleted=1")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(listed.contains(r#"id="deleted""#) && !listed.contains(&gone.id));

    let files = raw_files(&app).await;
    for trace in traces {
        assert!(!files.contains(trace), "the files still hold `{trace}`");
    }
    let dump = app.dump().await;
    assert!(!dump.contains(&gone.id) && !dump.contains(PID));
    assert!(dump.contains(&keep.id), "the other participant stays");
    let participants = app.export("/admin/export/participants.csv").await;
    assert_eq!(participants.rows.len(), 1);
    assert_eq!(column_of(&participants, &keep.id, "preview"), "false");
    let found = fetch_json(app.admin(Method::GET, &format!("/admin/api/search?q={PID}"))).await;
    assert_eq!(found["sessions"], json!([]));
    // The browser's cookie is worthless now; the audit keeps who and why.
    let gone_view = app
        .with_cookie(Method::GET, &format!("/api/sessions/{}", gone.id), &cookie)
        .send()
        .await
        .unwrap();
    assert_eq!(gone_view.status(), StatusCode::UNAUTHORIZED);
    let audit = app.export("/admin/export/audit.csv").await;
    let actions: Vec<(&str, &str)> = audit
        .rows
        .iter()
        .map(|r| {
            (
                r[audit.column("action")].as_str(),
                r[audit.column("session_id")].as_str(),
            )
        })
        .collect();
    assert_eq!(actions, [("exclude", ""), ("delete", "")]);
    // A preview of this platform's study asks for no Prolific id, and keeps none.
    let link = app
        .admin(Method::GET, "/admin/preview/guidance")
        .send()
        .await
        .unwrap();
    let preview_cookie = set_cookies(&link).join("; ");
    assert_eq!(
        app.browser_get("/consent", &preview_cookie).await.status(),
        StatusCode::OK
    );
    let agreed = app.browser_consent(&preview_cookie).await;
    assert_eq!(agreed.status(), StatusCode::SEE_OTHER);
    assert_eq!(agreed.headers()[LOCATION], "/play");
    assert_eq!(app.export("/admin/export/participants.csv").await.rows.len(), 1);
    // Again: nothing left to delete.
    let again = app
        .admin(Method::DELETE, &format!("/admin/sessions/{}", gone.id))
        .json(&json!({"reason": "asked twice"}))
        .send()
        .await
        .unwrap();
    assert_eq!(again.status(), StatusCode::NOT_FOUND);
}

fn column_of<'a>(csv: &'a Csv, id: &str, name: &str) -> &'a str {
    let row = csv
        .rows
        .iter()
        .find(|r| r[csv.column("session_id")] == id)
        .unwrap_or_else(|| panic!("{id} is exported"));
    &row[csv.column(name)]
}

/// The sessions counted in the analysis's groups.
async fn analysed(app: &TestApp) -> u64 {
    analysed_with(app, "").await
}

/// The same, with more of the analysis's query (`&include_pilots=true`).
async fn analysed_with(app: &TestApp, query: &str) -> u64 {
    let report = fetch_json(app.admin(Method::GET, &format!("/admin/analysis?format=json{query}"))).await;
    report["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["included"].as_u64().unwrap())
        .sum()
}

#[tokio::test]
async fn preview_sessions_are_counted_nowhere() {
    let app = spawn_app_with(|s| {
        s.raffle.enabled = true;
        s.target = 1;
    })
    .await;
    let overview = app
        .admin(Method::GET, "/admin")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    for condition in ["baseline", "guidance", "gaze-guide", "undo"] {
        assert!(
            overview.contains(&format!("/admin/preview/{condition}\"")),
            "a link for {condition}"
        );
    }
    // A preview's link sets its cookie and leads to the consent form.
    let link = app
        .admin(Method::GET, "/admin/preview/undo")
        .send()
        .await
        .unwrap();
    assert_eq!(link.status(), StatusCode::SEE_OTHER);
    assert_eq!(link.headers()[LOCATION], "/consent");
    let preview_cookie = set_cookies(&link).join("; ");
    assert!(preview_cookie.starts_with("sophie_preview=undo."));

    // Twice, played to the end as a participant plays, the raffle entered.
    let mut previews = Vec::new();
    for _ in 0..2 {
        let consent = app.browser_get("/consent", &preview_cookie).await;
        assert_eq!(consent.status(), StatusCode::OK);
        let agreed = app.browser_consent(&preview_cookie).await;
        assert_eq!(agreed.status(), StatusCode::SEE_OTHER);
        let cookies = set_cookies(&agreed);
        assert!(
            cookies.iter().any(|c| c == "sophie_preview="),
            "the preview's cookie is cleared"
        );
        let cookie = cookies
            .into_iter()
            .find(|c| c.starts_with("sophie_session="))
            .unwrap();
        let play = app.browser_get("/play", &cookie).await.text().await.unwrap();
        let id = attribute(&play, "data-session-id", '"').to_owned();
        let session = app.browser_session(&id, &cookie).await;
        assert_eq!(session.condition.to_string(), "undo");
        let log = shared::simulate::play(session.world(), &short_plan(&session));
        let response = app.post_events_with_cookie(&session, &cookie, 0, &log).await;
        assert_eq!(response.status(), StatusCode::OK);
        let mut answers: Vec<(String, String)> =
            (1..=18).map(|i| (format!("q{i}"), "5".to_owned())).collect();
        answers.push(("comment".into(), String::new()));
        assert!(
            app.post_form("/survey", &cookie, &answers)
                .await
                .status()
                .is_redirection()
        );
        let entered = app
            .post_form("/raffle", &cookie, &[("email", "me@example.org")])
            .await;
        assert_eq!(entered.headers()[LOCATION], "/thanks", "the participant's way on");
        previews.push(id);
    }

    // Counted nowhere: not completed, not in the overview, not the target
    // (which is 1), not the analysis, not the raffle.
    let study = fetch_json(app.request(Method::GET, "/api/study")).await;
    assert_eq!(study["completed"], 0);
    let overview = fetch_json(app.admin(Method::GET, "/admin/api/overview")).await;
    assert_eq!(overview["completed"], 0);
    assert!(
        overview["conditions"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["total"] == 0)
    );
    assert_eq!(analysed(&app).await, 0);
    assert!(app.export("/admin/raffle/export.csv").await.rows.is_empty());
    // Not the balance: the next participant's assignment saw no session.
    let real = app.consent().await;
    let sessions = app.export("/admin/export/sessions.csv").await;
    assert_eq!(
        column_of(&sessions, &real.id, "assignment_counts"),
        r#"{"baseline":0,"gaze-guide":0,"guidance":0,"undo":0}"#
    );
    // Flagged in every export of sessions' rows.
    app.admin(
        Method::POST,
        &format!("/admin/api/sessions/{}/annotations", previews[0]),
    )
    .json(&json!({"step": 0, "code": "positive bias", "coder": "ada"}))
    .send()
    .await
    .unwrap();
    for path in [
        "/admin/export/measures.csv",
        "/admin/export/events.csv",
        "/admin/export/surveys.csv",
    ] {
        let export = app.export(path).await;
        for id in &previews {
            assert_eq!(column_of(&export, id, "preview"), "true", "{path}");
        }
    }
    let annotations = app.export("/admin/export/annotations.csv").await;
    assert_eq!(annotations.rows[0][annotations.column("session")], previews[0]);
    assert_eq!(annotations.rows[0][annotations.column("preview")], "true");
    for id in &previews {
        assert_eq!(column_of(&sessions, id, "preview"), "true");
    }
    assert_eq!(column_of(&sessions, &real.id, "preview"), "false");
    let page = app
        .admin(Method::GET, &format!("/admin/sessions/{}", previews[0]))
        .send()
        .await
        .unwrap();
    assert!(page.text().await.unwrap().contains(r#"id="preview-flag""#));
    // Not a condition of the study: no preview.
    let unknown = app
        .admin(Method::GET, "/admin/preview/telepathy")
        .send()
        .await
        .unwrap();
    assert_eq!(unknown.status(), StatusCode::NOT_FOUND);
    let without = app
        .request(Method::GET, "/admin/preview/undo")
        .send()
        .await
        .unwrap();
    assert_eq!(without.status(), StatusCode::UNAUTHORIZED);
    // A made-up preview cookie is no preview: the ordinary consent.
    let forged = app.browser_consent("sophie_preview=undo.0123").await;
    let cookie = set_cookies(&forged)
        .into_iter()
        .find(|c| c.starts_with("sophie_session="))
        .unwrap();
    let play = app.browser_get("/play", &cookie).await.text().await.unwrap();
    let id = attribute(&play, "data-session-id", '"').to_owned();
    let sessions = app.export("/admin/export/sessions.csv").await;
    assert_eq!(column_of(&sessions, &id, "preview"), "false");
}

/// The sessions `sophie analyze --db` counts in its groups, on the test's
/// database (its SQLite file, or its PostgreSQL database).
fn analysed_by_the_command(app: &TestApp, flags: &[&str]) -> u64 {
    let db = crate::helpers::db_arg(&app.db_path());
    let mut args = vec!["analyze", "--db", db.to_str().unwrap(), "--format", "json"];
    args.extend(flags);
    let report: Value = serde_json::from_str(&crate::tools::sophie(&args)).unwrap();
    report["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["sessions"].as_u64().unwrap())
        .sum()
}

#[tokio::test]
async fn a_pilot_is_flagged_and_left_out_of_the_analysis() {
    let app = spawn_app_with(|s| s.pilot = true).await;
    let pilot = app.surveyed_session(None).await;
    let sessions = app.export("/admin/export/sessions.csv").await;
    assert_eq!(column_of(&sessions, &pilot.id, "pilot"), "true");
    for path in [
        "/admin/export/measures.csv",
        "/admin/export/events.csv",
        "/admin/export/surveys.csv",
    ] {
        assert_eq!(
            column_of(&app.export(path).await, &pilot.id, "pilot"),
            "true",
            "{path}"
        );
    }
    assert_eq!(analysed(&app).await, 0, "a pilot's sessions are not analysed");
    // Nor by `sophie analyze`, which gives the page's numbers.
    assert_eq!(analysed_by_the_command(&app, &[]), 0);
    // Unless asked for.
    assert_eq!(analysed_with(&app, "&include_pilots=true").await, 1);
    assert_eq!(analysed_by_the_command(&app, &["--include-pilots"]), 1);
    let bad = app
        .admin(Method::GET, "/admin/analysis?format=json&include_pilots=maybe")
        .send()
        .await
        .unwrap();
    assert_eq!(bad.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let page = app
        .admin(Method::GET, "/admin/analysis")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        page.contains(r#"name="include_pilots""#),
        "the analysis page offers the pilot's sessions"
    );
    let overview = app
        .admin(Method::GET, "/admin")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        overview.contains(r#"id="pilot""#),
        "the overview says it is a pilot"
    );

    let real = spawn_app().await;
    let session = real.surveyed_session(None).await;
    let sessions = real.export("/admin/export/sessions.csv").await;
    assert_eq!(column_of(&sessions, &session.id, "pilot"), "false");
    assert_eq!(
        analysed(&real).await,
        1,
        "the same session outside a pilot is analysed"
    );
    assert_eq!(analysed_by_the_command(&real, &[]), 1);
}

#[tokio::test]
async fn a_new_study_period_archives_the_sessions_so_far_without_losing_them() {
    let app = spawn_app().await;
    let first = app.surveyed_session(None).await;
    assert_eq!(
        fetch_json(app.request(Method::GET, "/api/study")).await["completed"],
        1
    );
    assert_eq!(analysed(&app).await, 1);
    let events_before = app.export("/admin/export/events.csv").await.rows.len();

    // By the overview's form, as a browser sends it.
    let response = app
        .admin(Method::POST, "/admin/period")
        .header(ACCEPT, "text/html")
        .form(&[("reason", "the pilot is over")])
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::SEE_OTHER);
    assert_eq!(response.headers()[LOCATION], "/admin");

    // Out of the counts and the analysis; kept in every export, marked.
    assert_eq!(
        fetch_json(app.request(Method::GET, "/api/study")).await["completed"],
        0
    );
    assert_eq!(analysed(&app).await, 0);
    let second = app.consent().await;
    let sessions = app.export("/admin/export/sessions.csv").await;
    assert_eq!(column_of(&sessions, &first.id, "period"), "1");
    assert_eq!(column_of(&sessions, &second.id, "period"), "2");
    assert_eq!(
        column_of(&sessions, &second.id, "assignment_counts"),
        r#"{"baseline":0,"gaze-guide":0,"guidance":0,"undo":0}"#,
        "the archived session is out of the balance"
    );
    assert_eq!(
        app.export("/admin/export/events.csv").await.rows.len(),
        events_before
    );
    let surveys = app.export("/admin/export/surveys.csv").await;
    assert_eq!(surveys.rows.len(), 1, "the archived questionnaire is kept");
    let overview = app
        .admin(Method::GET, "/admin")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(overview.contains(r#"<strong id="period">2</strong>"#));
    let audit = app.export("/admin/export/audit.csv").await;
    let row: HashMap<&str, &str> = audit
        .header
        .iter()
        .map(String::as_str)
        .zip(audit.rows[0].iter().map(String::as_str))
        .collect();
    assert_eq!(
        (row["action"], row["reason"]),
        ("new_period", "the pilot is over")
    );
    assert!(row["detail"].contains("period 2 begins"));
}

/// A new period takes a body, which may be empty: a bare POST (no body, no
/// type) archives nothing; an empty form or `{}` starts one.
#[tokio::test]
async fn a_new_period_takes_a_body_and_a_bare_post_archives_nothing() {
    let app = spawn_app().await;
    app.surveyed_session(None).await;
    let completed =
        || async { fetch_json(app.request(Method::GET, "/api/study")).await["completed"].clone() };
    let bare = app.admin(Method::POST, "/admin/period").send().await.unwrap();
    assert_eq!(bare.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let refusal: serde_json::Value = bare.json().await.unwrap();
    assert_eq!(refusal["error"], "body_required", "{refusal}");
    assert_eq!(completed().await, 1);
    assert!(app.export("/admin/export/audit.csv").await.rows.is_empty());

    let empty_form = app
        .admin(Method::POST, "/admin/period")
        .header(CONTENT_TYPE, "application/x-www-form-urlencoded")
        .send()
        .await
        .unwrap();
    assert_eq!(empty_form.status(), StatusCode::OK);
    assert_eq!(empty_form.json::<serde_json::Value>().await.unwrap()["period"], 2);
    assert_eq!(completed().await, 0);
    let empty_object = fetch_json(
        app.admin(Method::POST, "/admin/period")
            .json(&serde_json::json!({})),
    )
    .await;
    assert_eq!(empty_object["period"], 3);
    assert_eq!(app.export("/admin/export/audit.csv").await.rows.len(), 2);
}

/// The guide's way to give a colleague an account: `sophie researcher-token`
/// prints a token and the study file's lines (its hash, not the token); the
/// server started with that file signs the token in with its role.
#[tokio::test]
async fn a_researcher_token_made_by_the_command_signs_in_with_its_role() {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(["researcher-token", "--name", "vera", "--role", "viewer"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let printed = String::from_utf8(output.stdout).unwrap();
    let token = printed
        .lines()
        .filter_map(|l| l.strip_prefix("# "))
        .find(|l| l.len() == 48 && l.bytes().all(|b| b.is_ascii_hexdigit()))
        .expect("the token is printed")
        .to_owned();
    let lines: String = printed
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(
        !lines.contains(&token),
        "the study file's lines hold no token:\n{lines}"
    );
    assert!(lines.contains(&sha256_hex(token.as_bytes())));
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("study.toml");
    std::fs::write(&study, format!("[server]\n\n{lines}")).unwrap();
    let served = crate::helpers::serve_command(&dir.path().join("study.db"))
        .arg("--study")
        .arg(&study)
        .start()
        .expect("the server starts with the researcher");
    let client = reqwest::Client::new();
    let overview = client
        .get(format!("{}/admin/api/overview", served.url()))
        .bearer_auth(&token)
        .send()
        .await
        .unwrap();
    assert_eq!(overview.status(), StatusCode::OK);
    let change = client
        .post(format!("{}/admin/period", served.url()))
        .bearer_auth(&token)
        .json(&json!({}))
        .send()
        .await
        .unwrap();
    assert_eq!(change.status(), StatusCode::FORBIDDEN, "a viewer");
    let refused = client
        .get(format!("{}/admin/api/overview", served.url()))
        .bearer_auth(sha256_hex(token.as_bytes()))
        .send()
        .await
        .unwrap();
    assert_eq!(refused.status(), StatusCode::UNAUTHORIZED, "the hash is no token");
    served.stop().unwrap();

    // A name the command refuses, as the study file would.
    let admin = std::process::Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(["researcher-token", "--name", "admin"])
        .output()
        .unwrap();
    assert!(!admin.status.success());
    assert!(String::from_utf8_lossy(&admin.stderr).contains("admin token"));
}
