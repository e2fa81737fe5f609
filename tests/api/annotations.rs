//! The researcher's annotations of sessions: the code book, creating,
//! listing, changing and deleting a code at a step of a played session's
//! log (the server computes its `t_ms`), `annotations.csv`, the counts of
//! the analysis; every bad request refused with its code and nothing
//! stored; a withdrawal takes the session's annotations with it.

use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use shared::{Event, EventKind};

use crate::helpers::{Csv, Session, TestApp, send, short_plan, spawn_app};

/// A session played through (log and questionnaire), with its log.
async fn played(app: &TestApp) -> (Session, Vec<Event>) {
    let session = app.consent().await;
    let log = app.play_through(&session, &short_plan(&session), None).await;
    (session, log)
}

/// The `t_ms` of each action of a log, in order.
fn action_times(log: &[Event]) -> Vec<u64> {
    log.iter()
        .filter(|e| matches!(e.kind, EventKind::Action { .. }))
        .map(|e| e.t_ms)
        .collect()
}

/// Sends a request with the admin token; its status and JSON body (null if none).
async fn admin_json(app: &TestApp, method: Method, path: &str, body: Option<Value>) -> (StatusCode, Value) {
    let mut request = app.admin(method, path);
    if let Some(body) = body {
        request = request.json(&body);
    }
    let (status, _, text) = send(request).await;
    let json = if text.is_empty() {
        Value::Null
    } else {
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}: {text}"))
    };
    (status, json)
}

async fn annotate(app: &TestApp, session: &str, body: Value) -> (StatusCode, Value) {
    let path = format!("/admin/api/sessions/{session}/annotations");
    admin_json(app, Method::POST, &path, Some(body)).await
}

/// Annotates, expecting a 201; the annotation.
async fn annotated(app: &TestApp, session: &str, body: Value) -> Value {
    let (status, annotation) = annotate(app, session, body).await;
    assert_eq!(status, StatusCode::CREATED, "{annotation}");
    annotation
}

async fn listed(app: &TestApp, session: &str) -> Vec<Value> {
    let path = format!("/admin/api/sessions/{session}/annotations");
    let (status, body) = admin_json(app, Method::GET, &path, None).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    body["annotations"].as_array().expect("a list").clone()
}

#[tokio::test]
async fn the_code_book_is_the_study_files_or_the_source_studys_findings() {
    let app = spawn_app().await;
    let (status, body) = admin_json(&app, Method::GET, "/admin/api/codebook", None).await;
    assert_eq!(status, StatusCode::OK);
    let codes: Vec<&str> = body["codes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["code"].as_str().unwrap())
        .collect();
    assert_eq!(
        codes,
        [
            "reward as guidance",
            "anticipatory reward",
            "positive bias",
            "fading reward"
        ]
    );
    assert!(
        body["codes"][1]["description"]
            .as_str()
            .unwrap()
            .contains("not yet taken")
    );
}

#[tokio::test]
async fn an_annotation_is_created_listed_changed_and_deleted_with_the_logs_time() {
    let app = spawn_app().await;
    let (session, log) = played(&app).await;
    let actions = action_times(&log);
    assert!(actions.len() >= 4, "a log with actions: {}", actions.len());

    let at_start = annotated(
        &app,
        &session.id,
        json!({"step": 0, "code": "positive bias", "coder": " ada "}),
    )
    .await;
    assert_eq!(at_start["step"], 0);
    assert_eq!(at_start["span"], 0);
    assert_eq!(at_start["t_ms"], log[0].t_ms, "step 0 is the log's first event");
    assert_eq!(at_start["note"], "");
    assert_eq!(at_start["coder"], "ada", "the coder is trimmed");
    assert_eq!(at_start["session_id"], session.id.as_str());
    let keys: Vec<&str> = at_start.as_object().unwrap().keys().map(String::as_str).collect();
    let mut expected = [
        "id",
        "session_id",
        "step",
        "span",
        "t_ms",
        "code",
        "note",
        "coder",
        "created_at",
        "updated_at",
    ];
    expected.sort();
    let mut keys = keys;
    keys.sort();
    assert_eq!(keys, expected);

    // Step 3: right after the third action, whose own `step` is 2. Written
    // as decimals, as JSON Schema's integers may be.
    let later = annotated(
        &app,
        &session.id,
        json!({"step": 3.0, "span": 1.0, "code": "reward as guidance", "note": "points at the flour", "coder": "ada"}),
    )
    .await;
    assert_eq!(later["t_ms"], actions[2]);
    let third = log
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Action { .. }))
        .nth(2)
        .unwrap();
    assert_eq!(third.step, 2);
    let last = annotated(
        &app,
        &session.id,
        json!({"step": actions.len(), "code": "fading reward", "coder": "bo"}),
    )
    .await;
    assert_eq!(last["t_ms"], *actions.last().unwrap());
    // Another at step 0: listed by step, then id.
    let again = annotated(
        &app,
        &session.id,
        json!({"step": 0, "code": "anticipatory reward", "coder": "bo"}),
    )
    .await;
    let ids = |list: &[Value]| list.iter().map(|a| a["id"].as_i64().unwrap()).collect::<Vec<_>>();
    let list = listed(&app, &session.id).await;
    assert_eq!(
        ids(&list),
        [&at_start, &again, &later, &last].map(|a| a["id"].as_i64().unwrap())
    );
    assert_eq!(list[2], later);

    // A change is checked again against the log; t_ms follows the step.
    let path = format!("/admin/api/annotations/{}", later["id"]);
    let (status, changed) = admin_json(
        &app,
        Method::PATCH,
        &path,
        Some(json!({"step": 1.0, "note": "=after all, the bowl", "code": "anticipatory reward"})),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{changed}");
    assert_eq!(changed["id"], later["id"]);
    assert_eq!(changed["step"], 1);
    assert_eq!(changed["span"], 1, "what the change leaves out stays");
    assert_eq!(changed["t_ms"], actions[0]);
    assert_eq!(changed["code"], "anticipatory reward");
    assert_eq!(changed["note"], "=after all, the bowl");
    assert_eq!(changed["coder"], "ada");
    assert_eq!(changed["created_at"], later["created_at"]);
    app.clock.advance(time::Duration::seconds(5));
    let (status, again_changed) = admin_json(&app, Method::PATCH, &path, Some(json!({"coder": "cy"}))).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(again_changed["coder"], "cy");
    assert_ne!(again_changed["updated_at"], changed["updated_at"]);

    let (status, body) = admin_json(&app, Method::DELETE, &path, None).await;
    assert_eq!(status, StatusCode::NO_CONTENT, "{body}");
    assert_eq!(body, Value::Null);
    let list = listed(&app, &session.id).await;
    assert_eq!(ids(&list).len(), 3);
    assert!(!ids(&list).contains(&later["id"].as_i64().unwrap()));
    let (status, body) = admin_json(&app, Method::DELETE, &path, None).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(body["error"], "annotation_not_found");
}

#[tokio::test]
async fn the_export_has_its_columns_and_a_row_per_annotation_with_text_guarded() {
    let app = spawn_app().await;
    let (session, log) = played(&app).await;
    let actions = action_times(&log);
    annotated(
        &app,
        &session.id,
        json!({"step": 2, "span": 1, "code": "positive bias", "note": "=HYPERLINK(\"x\")", "coder": "@ada"}),
    )
    .await;
    annotated(
        &app,
        &session.id,
        json!({"step": 0, "code": "fading reward", "note": "calm, then quiet", "coder": "bo"}),
    )
    .await;
    let response = app.export_response("/admin/export/annotations.csv").await;
    let text = response.text().await.unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "session,step,t_ms,span,code,note,coder,preview,pilot,period"
    );
    let csv = Csv::parse(&text);
    assert_eq!(csv.rows.len(), 2);
    assert_eq!(
        csv.rows[0],
        [
            session.id.clone(),
            "0".into(),
            log[0].t_ms.to_string(),
            "0".into(),
            "fading reward".into(),
            "calm, then quiet".into(),
            "bo".into(),
            "false".into(),
            "false".into(),
            "1".into(),
        ]
    );
    assert_eq!(
        csv.rows[1],
        [
            session.id.clone(),
            "2".into(),
            actions[1].to_string(),
            "1".into(),
            "positive bias".into(),
            "'=HYPERLINK(\"x\")".into(),
            "'@ada".into(),
            "false".into(),
            "false".into(),
            "1".into(),
        ]
    );
    // The codebook describes the file, column by column.
    let codebook = app.export("/admin/export/codebook").await;
    let columns: Vec<String> = codebook
        .rows_where("file", "annotations.csv")
        .iter()
        .map(|r| r["column"].clone())
        .collect();
    assert_eq!(
        columns,
        [
            "session", "step", "t_ms", "span", "code", "note", "coder", "preview", "pilot", "period"
        ]
    );
}

/// A request refused with `status` and `code`, the database unchanged.
async fn refused(
    app: &TestApp,
    what: &str,
    method: Method,
    path: &str,
    body: Option<Value>,
    status: u16,
    code: &str,
) {
    let before = app.dump().await;
    let (got, answer) = admin_json(app, method, path, body).await;
    assert_eq!(got.as_u16(), status, "{what}: {answer}");
    assert_eq!(answer["error"], code, "{what}: {answer}");
    assert!(
        answer["message"].as_str().is_some_and(|m| !m.is_empty()),
        "{what}: {answer}"
    );
    assert_eq!(app.dump().await, before, "{what}: the database changed");
}

#[tokio::test]
async fn a_bad_annotation_is_refused_with_its_code_and_nothing_is_stored() {
    let app = spawn_app().await;
    let (session, log) = played(&app).await;
    let actions = action_times(&log).len();
    let stored = annotated(
        &app,
        &session.id,
        json!({"step": 1, "code": "positive bias", "coder": "ada"}),
    )
    .await;
    let on = format!("/admin/api/sessions/{}/annotations", session.id);
    let post = |body: Value| Some(body);
    let cases: Vec<(&str, Value, u16, &str)> = vec![
        (
            "an unknown code",
            json!({"step": 1, "code": "telepathy", "coder": "ada"}),
            422,
            "unknown_code",
        ),
        (
            "a step beyond the log",
            json!({"step": actions + 1, "code": "positive bias", "coder": "ada"}),
            422,
            "step_beyond_log",
        ),
        (
            "a span beyond the log",
            json!({"step": actions - 1, "span": 2, "code": "positive bias", "coder": "ada"}),
            422,
            "span_beyond_log",
        ),
        (
            "the largest step and span",
            json!({"step": u32::MAX, "span": u32::MAX, "code": "positive bias", "coder": "ada"}),
            422,
            "step_beyond_log",
        ),
        (
            "a note over 2,000 characters",
            json!({"step": 1, "code": "positive bias", "coder": "ada", "note": "n".repeat(2001)}),
            400,
            "note_too_long",
        ),
        (
            "no coder",
            json!({"step": 1, "code": "positive bias", "coder": "   "}),
            400,
            "invalid_coder",
        ),
        (
            "a coder over 100 characters",
            json!({"step": 1, "code": "positive bias", "coder": "c".repeat(101)}),
            400,
            "invalid_coder",
        ),
        (
            "a negative step",
            json!({"step": -1, "code": "positive bias", "coder": "ada"}),
            422,
            "invalid_body",
        ),
        (
            "a field of no annotation",
            json!({"step": 1, "code": "positive bias", "coder": "ada", "t_ms": 5}),
            422,
            "invalid_body",
        ),
    ];
    for (what, body, status, code) in cases {
        refused(&app, what, Method::POST, &on, post(body), status, code).await;
    }
    let good = json!({"step": 0, "code": "positive bias", "coder": "ada"});
    // A session of another study (a second server, its own database), a
    // made-up id, a text that is no id.
    let other = spawn_app().await;
    let elsewhere = other.consent().await;
    for (what, id) in [
        ("a session of another study", elsewhere.id.as_str()),
        ("a random session id", "0123456789abcdef"),
        ("a malformed session id", "not-an-id"),
    ] {
        let path = format!("/admin/api/sessions/{id}/annotations");
        refused(
            &app,
            what,
            Method::POST,
            &path,
            Some(good.clone()),
            404,
            "session_not_found",
        )
        .await;
        refused(&app, what, Method::GET, &path, None, 404, "session_not_found").await;
    }
    // A session with an empty log has no step to code.
    let fresh = app.consent().await;
    let path = format!("/admin/api/sessions/{}/annotations", fresh.id);
    refused(
        &app,
        "an empty log",
        Method::POST,
        &path,
        Some(good.clone()),
        422,
        "step_beyond_log",
    )
    .await;
    // A change is checked as a new annotation is.
    let at = format!("/admin/api/annotations/{}", stored["id"]);
    for (what, body, status, code) in [
        (
            "a change to an unknown code",
            json!({"code": "telepathy"}),
            422,
            "unknown_code",
        ),
        (
            "a change beyond the log",
            json!({"step": actions + 1}),
            422,
            "step_beyond_log",
        ),
        (
            "a span beyond the log",
            json!({"span": actions}),
            422,
            "span_beyond_log",
        ),
        ("a change to no coder", json!({"coder": ""}), 400, "invalid_coder"),
        ("a change that is not JSON", Value::Null, 422, "invalid_body"),
    ] {
        refused(&app, what, Method::PATCH, &at, Some(body), status, code).await;
    }
    for id in ["999", "0", "x"] {
        let path = format!("/admin/api/annotations/{id}");
        refused(
            &app,
            "an unknown annotation",
            Method::PATCH,
            &path,
            Some(json!({"note": "n"})),
            404,
            "annotation_not_found",
        )
        .await;
        refused(
            &app,
            "an unknown annotation",
            Method::DELETE,
            &path,
            None,
            404,
            "annotation_not_found",
        )
        .await;
    }
    // Without the admin token: 401 on every route, nothing else.
    let before = app.dump().await;
    for (method, path) in [
        (Method::GET, "/admin/api/codebook".to_owned()),
        (Method::GET, on.clone()),
        (Method::POST, on.clone()),
        (Method::PATCH, at.clone()),
        (Method::DELETE, at.clone()),
        (Method::GET, "/admin/export/annotations.csv".to_owned()),
    ] {
        let (status, _, text) = send(app.request(method.clone(), &path).json(&good)).await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{method} {path}: {text}");
        assert!(text.contains("\"unauthorized\""), "{text}");
    }
    assert_eq!(
        app.dump().await,
        before,
        "without the token: the database changed"
    );
    assert_eq!(listed(&app, &session.id).await, [stored]);
}

#[tokio::test]
async fn a_withdrawal_deletes_the_sessions_annotations() {
    let app = spawn_app().await;
    let (keep, _) = played(&app).await;
    let (gone, _) = played(&app).await;
    let kept = annotated(
        &app,
        &keep.id,
        json!({"step": 1, "code": "positive bias", "coder": "ada"}),
    )
    .await;
    for step in [0, 2] {
        annotated(
            &app,
            &gone.id,
            json!({"step": step, "code": "fading reward", "note": "gone soon", "coder": "ada"}),
        )
        .await;
    }
    // On SQLite, the files themselves (the WAL too) hold the note until then, not after.
    let raw = |app: &TestApp| -> Option<String> {
        crate::helpers::postgres_server().is_none().then(|| {
            let mut bytes = std::fs::read(app.db_path()).unwrap();
            bytes.extend(std::fs::read(app.db_path().with_file_name("study.db-wal")).unwrap_or_default());
            String::from_utf8_lossy(&bytes).into_owned()
        })
    };
    if let Some(files) = raw(&app) {
        assert!(
            files.contains("gone soon"),
            "before the withdrawal, the note is in the files"
        );
    }
    let (status, _, _) = send(app.session_api(Method::DELETE, &gone, "")).await;
    assert_eq!(status, StatusCode::NO_CONTENT);
    let dump = app.dump().await;
    assert!(!dump.contains(&gone.id), "a row of the withdrawn session is left");
    assert!(!dump.contains("gone soon"));
    if let Some(files) = raw(&app) {
        assert!(!files.contains("gone soon"), "the note is left in the files");
    }
    let counts = app.store.row_counts().await.unwrap();
    assert_eq!(counts.iter().find(|(t, _)| *t == "annotations").unwrap().1, 1);
    let (status, body) = admin_json(
        &app,
        Method::GET,
        &format!("/admin/api/sessions/{}/annotations", gone.id),
        None,
    )
    .await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(body["error"], "session_not_found");
    assert_eq!(listed(&app, &keep.id).await, [kept]);
    let csv = app.export("/admin/export/annotations.csv").await;
    assert_eq!(csv.rows.len(), 1);
    assert_eq!(csv.rows[0][0], keep.id);
}

#[tokio::test]
async fn the_analysis_counts_annotations_and_sessions_coded_per_code_and_condition() {
    let app = spawn_app().await;
    // Balanced assignment: four sessions, one in each condition.
    let mut sessions = Vec::new();
    for _ in 0..4 {
        sessions.push(played(&app).await.0);
    }
    let (a, b, excluded) = (&sessions[0], &sessions[1], &sessions[2]);
    assert_ne!(a.condition, b.condition);
    for step in [0, 1] {
        annotated(
            &app,
            &a.id,
            json!({"step": step, "code": "positive bias", "coder": "ada"}),
        )
        .await;
    }
    annotated(
        &app,
        &b.id,
        json!({"step": 1, "code": "positive bias", "coder": "bo"}),
    )
    .await;
    annotated(
        &app,
        &b.id,
        json!({"step": 2, "code": "fading reward", "coder": "bo"}),
    )
    .await;
    annotated(
        &app,
        &excluded.id,
        json!({"step": 1, "code": "fading reward", "coder": "bo"}),
    )
    .await;
    let (status, body) = admin_json(
        &app,
        Method::POST,
        &format!("/admin/sessions/{}/exclude", excluded.id),
        Some(json!({"reason": "a test of the counts"})),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{body}");

    let (status, report) = admin_json(&app, Method::GET, "/admin/analysis?format=json", None).await;
    assert_eq!(status, StatusCode::OK);
    let table = &report["annotations"];
    let codes: Vec<&str> = table["codes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["code"].as_str().unwrap())
        .collect();
    assert_eq!(
        codes,
        [
            "reward as guidance",
            "anticipatory reward",
            "positive bias",
            "fading reward"
        ]
    );
    let count = |code: &str, condition: &Session| -> (i64, i64) {
        let row = table["codes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["code"] == code)
            .unwrap();
        let cell = row["by_condition"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["condition"] == condition.condition.name())
            .unwrap();
        (
            cell["annotations"].as_i64().unwrap(),
            cell["sessions"].as_i64().unwrap(),
        )
    };
    assert_eq!(count("positive bias", a), (2, 1));
    assert_eq!(count("positive bias", b), (1, 1));
    assert_eq!(count("fading reward", b), (1, 1));
    assert_eq!(count("fading reward", a), (0, 0));
    assert_eq!(
        count("fading reward", excluded),
        (0, 0),
        "excluded sessions are left out"
    );
    assert_eq!(count("reward as guidance", a), (0, 0));
    assert_eq!(table["conditions"].as_array().unwrap().len(), 4);

    let (status, _, html) = send(app.admin(Method::GET, "/admin/analysis")).await;
    assert_eq!(status, StatusCode::OK);
    let table = html
        .split("<table id=\"annotations\">")
        .nth(1)
        .expect("the annotations table")
        .split("</table>")
        .next()
        .unwrap();
    assert!(
        table.contains("<td title=\"Markedly more positive than negative messages.\">positive bias</td>"),
        "{table}"
    );
    assert!(
        table.contains(&format!("<th>{} annotations</th>", a.condition.name())),
        "{table}"
    );
}

#[test]
fn a_study_file_with_a_bad_code_book_does_not_start() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("study.toml");
    std::fs::write(
        &study,
        "[annotations]\ncodes = [{ code = \"echo\" }, { code = \"echo\", description = \"again\" }]\n",
    )
    .unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sophie"))
        .arg("serve")
        .arg("--study")
        .arg(&study)
        .arg("--db")
        .arg(dir.path().join("study.db"))
        .arg("--addr")
        .arg("127.0.0.1:0")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            child.kill().unwrap();
            panic!("the server started with a bad code book");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!status.success());
    assert!(
        stderr.contains("annotations.codes: code `echo` is listed twice"),
        "{stderr}"
    );
    assert!(
        !dir.path().join("study.db").exists(),
        "refused before the database"
    );
}

#[tokio::test]
async fn a_copied_study_keeps_its_annotations_and_numbers_the_next_one_after_them() {
    use sophie_server::store::Store;
    use sophie_server::store::StoreError;
    use sophie_server::store::annotations::AnnotationFields;

    let app = spawn_app().await;
    let (session, _) = played(&app).await;
    for step in [2, 0, 1] {
        annotated(
            &app,
            &session.id,
            json!({"step": step, "code": "positive bias", "coder": "ada"}),
        )
        .await;
    }
    let deleted = annotated(
        &app,
        &session.id,
        json!({"step": 3, "code": "positive bias", "coder": "ada"}),
    )
    .await;
    let path = format!("/admin/api/annotations/{}", deleted["id"]);
    assert_eq!(
        admin_json(&app, Method::DELETE, &path, None).await.0,
        StatusCode::NO_CONTENT
    );
    let dir = tempfile::tempdir().unwrap();
    let target = Store::open(&crate::helpers::study_db(&dir.path().join("copy.db")))
        .await
        .unwrap();
    app.store.copy_into(&target).await.unwrap();
    let id = session.id.parse().unwrap();
    let stored = app.store.session_annotations(&id).await.unwrap();
    assert_eq!(stored.len(), 3);
    assert_eq!(target.session_annotations(&id).await.unwrap(), stored);
    let next = target
        .insert_annotation(&id, app.clock.timestamp(), |log| {
            assert!(log.is_some_and(|log| !log.action_t_ms.is_empty()));
            Ok::<_, StoreError>(AnnotationFields {
                step: 0,
                span: 0,
                t_ms: 0,
                code: "fading reward".into(),
                note: String::new(),
                coder: "bo".into(),
            })
        })
        .await
        .unwrap();
    // After the largest id ever given, the deleted one's too.
    assert_eq!(next.id, deleted["id"].as_i64().unwrap() + 1);
}

#[tokio::test]
async fn a_code_the_code_book_dropped_stays_editable_and_counted() {
    use sophie_server::store::StoreError;
    use sophie_server::store::annotations::AnnotationFields;

    let app = spawn_app().await;
    let (session, log) = played(&app).await;
    let id = session.id.parse().unwrap();
    // Stored under an earlier study file's code book.
    let old = app
        .store
        .insert_annotation(&id, app.clock.timestamp(), |_| {
            Ok::<_, StoreError>(AnnotationFields {
                step: 0,
                span: 0,
                t_ms: log[0].t_ms as i64,
                code: "hesitation".into(),
                note: String::new(),
                coder: "ada".into(),
            })
        })
        .await
        .unwrap();
    let path = format!("/admin/api/annotations/{}", old.id);
    let (status, changed) = admin_json(&app, Method::PATCH, &path, Some(json!({"note": "still so"}))).await;
    assert_eq!(status, StatusCode::OK, "{changed}");
    assert_eq!(changed["code"], "hesitation");
    refused(
        &app,
        "naming the dropped code",
        Method::PATCH,
        &path,
        Some(json!({"code": "hesitation"})),
        422,
        "unknown_code",
    )
    .await;
    let (_, report) = admin_json(&app, Method::GET, "/admin/analysis?format=json", None).await;
    let codes = report["annotations"]["codes"].as_array().unwrap();
    let last = codes.last().unwrap();
    assert_eq!(codes.len(), 5);
    assert_eq!(last["code"], "hesitation");
    assert_eq!(last["description"], "");
    let cell = last["by_condition"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["condition"] == session.condition.name())
        .unwrap();
    assert_eq!((&cell["annotations"], &cell["sessions"]), (&json!(1), &json!(1)));
}
