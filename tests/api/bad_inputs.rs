//! Every bad input of the API table gets its 4xx with a JSON error, and the
//! database is byte-for-byte the same afterwards (compared by a full dump).

use reqwest::header::{AUTHORIZATION, CONTENT_TYPE};
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};

use crate::helpers::{TestApp, answers, short_plan, spawn_app};

/// One bad request and the answer it must get.
struct Case {
    what: &'static str,
    method: Method,
    path: String,
    token: Option<String>,
    body: Body,
    status: StatusCode,
    code: &'static str,
}

enum Body {
    None,
    Json(Value),
    Raw(String),
}

fn case(
    what: &'static str,
    method: Method,
    path: &str,
    token: Option<&str>,
    body: Body,
    status: u16,
    code: &'static str,
) -> Case {
    Case {
        what,
        method,
        path: path.to_owned(),
        token: token.map(str::to_owned),
        body,
        status: StatusCode::from_u16(status).unwrap(),
        code,
    }
}

/// Sends the request; checks the status, the JSON error and the unchanged database.
async fn check(app: &TestApp, case: Case) {
    let before = app.dump().await;
    let mut request = app.request(case.method.clone(), &case.path);
    if let Some(token) = &case.token {
        request = request.header(AUTHORIZATION, format!("Bearer {token}"));
    }
    request = match case.body {
        Body::None => request,
        Body::Json(v) => request.json(&v),
        Body::Raw(s) => request.header(CONTENT_TYPE, "application/json").body(s),
    };
    let response = request.send().await.unwrap();
    let status = response.status();
    let content_type = response
        .headers()
        .get(CONTENT_TYPE)
        .map(|v| v.to_str().unwrap().to_owned());
    let text = response.text().await.unwrap();
    assert_eq!(status, case.status, "{}: {text}", case.what);
    assert_eq!(content_type.as_deref(), Some("application/json"), "{}", case.what);
    let body: Value =
        serde_json::from_str(&text).unwrap_or_else(|_| panic!("{}: not JSON: {text}", case.what));
    assert_eq!(body["error"], case.code, "{}: {body}", case.what);
    assert!(
        body["message"].as_str().is_some_and(|m| !m.is_empty()),
        "{}",
        case.what
    );
    assert_eq!(app.dump().await, before, "{}: the database changed", case.what);
}

fn batch(seq: u64, events: Value) -> Body {
    Body::Json(json!({"seq": seq, "events": events}))
}

#[tokio::test]
async fn every_bad_input_is_a_json_4xx_and_changes_nothing() {
    let app = spawn_app().await;
    // A session in training (baseline or not), and a finished one.
    let training = app.consent().await;
    let finished = app.consent().await;
    let other = app.consent().await;
    let start = json!([{"type": "start", "step": 0, "t_ms": 0}]);
    let r = app
        .post_events_json(&training, json!({"seq": 0, "events": start}))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    let log = shared::simulate::play(finished.world(), &short_plan(&finished));
    let batches = app.send_log(&finished, &log, 50).await;
    let surveyed = app.surveyed_session(Some("taken@example.org")).await;
    let surveyed_only = app.surveyed_session(None).await;

    let t = Some(training.token.as_str());
    let events = format!("/api/sessions/{}/events", training.id);
    let survey = |id: &str| format!("/api/sessions/{id}/survey");
    let action = |a: &str, step: u32| json!({"type": "action", "step": step, "t_ms": 5, "action": a, "a_star": 1, "chosen_by": "default"});
    let reward = json!({"type": "reward", "step": 0, "t_ms": 5, "value": 1});
    // A legal first action, but not the one the session's agent chooses.
    let not_the_agents = {
        let world = training.world();
        let own = shared::Agent::new(world, training.condition, training.seed())
            .choose_now()
            .expect("a first choice");
        let other = world
            .edges(world.initial())
            .iter()
            .map(|e| world.action(e.action))
            .find(|a| *a != own.action)
            .expect("s0 offers more than one action");
        json!({"type": "action", "step": 0, "t_ms": 5, "action": other.to_string(), "a_star": own.a_star, "chosen_by": "default"})
    };
    use Method as M;
    let mut cases = Vec::new();
    for (what, body, status, code) in [
        ("consent missing", Body::Json(json!({})), 422, "consent_required"),
        ("consent without a body", Body::None, 422, "consent_required"),
        (
            "consent false",
            Body::Json(json!({"consent": false})),
            422,
            "consent_required",
        ),
        (
            "consent not JSON",
            Body::Raw("consent=yes".into()),
            400,
            "invalid_json",
        ),
        (
            "consent wrong type",
            Body::Json(json!({"consent": "yes"})),
            422,
            "invalid_body",
        ),
    ] {
        cases.push(case(what, M::POST, "/api/sessions", None, body, status, code));
    }
    // The session's own route, read and withdrawn, without its token or with another's.
    let wrong_token = Some("0123456789abcdef0123456789abcdef");
    for (what, method, id, token, status, code) in [
        (
            "session without token",
            M::GET,
            &training.id,
            None,
            401,
            "unauthorized",
        ),
        (
            "session with a wrong token",
            M::GET,
            &training.id,
            wrong_token,
            401,
            "unauthorized",
        ),
        ("another session's token", M::GET, &other.id, t, 404, "not_found"),
        (
            "withdraw without token",
            M::DELETE,
            &training.id,
            None,
            401,
            "unauthorized",
        ),
        (
            "withdraw another session",
            M::DELETE,
            &other.id,
            t,
            404,
            "not_found",
        ),
    ] {
        let path = format!("/api/sessions/{id}");
        cases.push(case(what, method, &path, token, Body::None, status, code));
    }
    cases.push(case(
        "events without token",
        M::POST,
        &events,
        None,
        batch(1, json!([])),
        401,
        "unauthorized",
    ));
    // Batches of the session in training that are refused as a whole.
    let beyond_64_bits =
        r#"{"seq": 1, "events": [{"type": "reward", "step": 0, "t_ms": 18446744073709551616, "value": 1}]}"#;
    for (what, body, status, code) in [
        (
            "events not JSON",
            Body::Raw("{\"seq\": 1, ".into()),
            400,
            "invalid_json",
        ),
        (
            "events without seq",
            Body::Json(json!({"events": []})),
            422,
            "invalid_body",
        ),
        (
            "negative seq",
            batch(0, json!([])).with_seq(-1),
            422,
            "invalid_body",
        ),
        (
            "conflicting seq",
            batch(0, json!([{"type": "start", "step": 0, "t_ms": 1}])),
            409,
            "seq_conflict",
        ),
        ("a gap", batch(5, json!([reward])), 409, "seq_gap"),
        ("an empty batch", batch(1, json!([])), 422, "empty_batch"),
        (
            "more events than a batch may hold",
            batch(1, json!(vec![reward.clone(); 2_001])),
            413,
            "batch_too_large",
        ),
        (
            "t_ms beyond 64 bits",
            Body::Raw(beyond_64_bits.into()),
            422,
            "invalid_event",
        ),
        (
            "too large a batch",
            Body::Raw(format!(
                "{{\"seq\": 1, \"events\": [], \"pad\": \"{}\"}}",
                "x".repeat(2 * 1024 * 1024)
            )),
            413,
            "too_large",
        ),
    ] {
        cases.push(case(what, M::POST, &events, t, body, status, code));
    }
    // One event, alone in the next batch, that does not follow.
    for (what, event, code) in [
        (
            "unknown event type",
            json!({"type": "dance", "step": 0, "t_ms": 1}),
            "invalid_event",
        ),
        (
            "reward above 1",
            json!({"type": "reward", "step": 0, "t_ms": 1, "value": 2.0}),
            "invalid_event",
        ),
        (
            "unknown object",
            json!({"type": "reward", "step": 0, "t_ms": 1, "value": 1, "object": "cake"}),
            "invalid_event",
        ),
        (
            "object of the other kitchen",
            json!({"type": "reward", "step": 0, "t_ms": 1, "value": 1, "object": "spoon"}),
            "invalid_event",
        ),
        ("unavailable action", action("put_down:eggs", 0), "invalid_event"),
        ("unknown action", action("fly:away", 0), "invalid_event"),
        ("step out of order", action("go:right", 3), "invalid_event"),
        (
            "a second start",
            json!({"type": "start", "step": 0, "t_ms": 9}),
            "invalid_event",
        ),
        (
            "test_end before the test",
            json!({"type": "test_end", "step": 0, "t_ms": 9, "outcome": "goal", "steps": 16, "score": 100}),
            "invalid_event",
        ),
        (
            "a choice the agent would not make",
            not_the_agents,
            "invalid_event",
        ),
        (
            "a time the server's clock has not reached",
            json!({"type": "reward", "step": 0, "t_ms": 3_600_000, "value": 1}),
            "time_in_future",
        ),
        (
            "t_ms of 2^53",
            json!({"type": "reward", "step": 0, "t_ms": 1u64 << 53, "value": 1}),
            "time_in_future",
        ),
    ] {
        cases.push(case(
            what,
            M::POST,
            &events,
            t,
            batch(1, json!([event])),
            422,
            code,
        ));
    }
    cases.push(case(
        "events after the test",
        M::POST,
        &format!("/api/sessions/{}/events", finished.id),
        Some(&finished.token),
        batch(batches, json!([reward])),
        409,
        "log_complete",
    ));
    // The survey: bad answers of a finished session, then wrong moments.
    for (what, answers) in [
        ("survey with 17 answers", json!(&answers(1)[..17])),
        ("survey answer 8", json!(vec![8; 18])),
        ("survey answer 2.5", json!(vec![2.5; 18])),
        ("survey answer text", json!(vec!["7"; 18])),
    ] {
        let body = Body::Json(json!({ "answers": answers }));
        cases.push(case(
            what,
            M::POST,
            &survey(&finished.id),
            Some(&finished.token),
            body,
            422,
            "invalid_answers",
        ));
    }
    for (what, session, token, answers, status, code) in [
        (
            "survey before the test",
            &training,
            t,
            answers(1),
            409,
            "not_tested",
        ),
        (
            "survey again",
            &surveyed,
            Some(surveyed.token.as_str()),
            answers(2),
            409,
            "survey_exists",
        ),
        (
            "survey without token",
            &finished,
            None,
            answers(2),
            401,
            "unauthorized",
        ),
    ] {
        let body = Body::Json(json!({ "answers": answers }));
        cases.push(case(
            what,
            M::POST,
            &survey(&session.id),
            token,
            body,
            status,
            code,
        ));
    }
    for (what, body, status, code) in [
        (
            "raffle with a bad address",
            json!({"email": "not-an-address", "token": finished.token}),
            422,
            "invalid_email",
        ),
        (
            "raffle with a bad token",
            json!({"email": "a@example.org", "token": "nope"}),
            401,
            "unauthorized",
        ),
        (
            "raffle before the survey",
            json!({"email": "a@example.org", "token": finished.token}),
            409,
            "not_surveyed",
        ),
        (
            "raffle with the same address",
            json!({"email": " TAKEN@example.org", "token": surveyed_only.token}),
            409,
            "email_entered",
        ),
        (
            "raffle with the same session",
            json!({"email": "new@example.org", "token": surveyed.token}),
            409,
            "already_entered",
        ),
        (
            "raffle without a token",
            json!({"email": "new@example.org"}),
            422,
            "invalid_body",
        ),
    ] {
        cases.push(case(
            what,
            M::POST,
            "/api/raffle",
            None,
            Body::Json(body),
            status,
            code,
        ));
    }
    cases.extend([
        case(
            "unknown API path",
            M::GET,
            "/api/nothing",
            None,
            Body::None,
            404,
            "not_found",
        ),
        case(
            "wrong method",
            M::PUT,
            "/api/sessions",
            None,
            Body::None,
            405,
            "method_not_allowed",
        ),
    ]);
    for c in cases {
        check(&app, c).await;
    }

    // The admin routes, with the admin token.
    let admin = Some(app.admin_token.as_str());
    let exclude = format!("/admin/sessions/{}/exclude", training.id);
    let reason = |reason: &str| Body::Json(json!({ "reason": reason }));
    let mut admin_cases = vec![
        case(
            "exclude without token",
            M::POST,
            &exclude,
            None,
            reason("x"),
            401,
            "unauthorized",
        ),
        case(
            "exclude with a session token",
            M::POST,
            &exclude,
            t,
            reason("x"),
            401,
            "unauthorized",
        ),
        case(
            "exclude without reason",
            M::POST,
            &exclude,
            admin,
            reason("  "),
            422,
            "reason_required",
        ),
        case(
            "exclude without a body",
            M::POST,
            &exclude,
            admin,
            Body::None,
            422,
            "reason_required",
        ),
        case(
            "exclude unknown session",
            M::POST,
            "/admin/sessions/nope/exclude",
            admin,
            reason("x"),
            404,
            "not_found",
        ),
    ];
    for (what, winners) in [
        ("draw no winners", 0),
        ("draw more winners than the document allows", 2_147_483_648_u64),
    ] {
        let body = Body::Json(json!({ "winners": winners }));
        admin_cases.push(case(
            what,
            M::POST,
            "/admin/raffle/draw",
            admin,
            body,
            422,
            "invalid_winners",
        ));
    }
    // Queries the analysis and the exports refuse.
    for (what, path, code) in [
        (
            "analysis with a query of the wrong shape",
            "/admin/analysis?include_unfinished=maybe",
            "invalid_query",
        ),
        (
            "codebook with a query of the wrong shape",
            "/admin/export/codebook?format=a&format=b",
            "invalid_query",
        ),
        (
            "analysis of a condition against itself",
            "/admin/analysis?a=baseline&b=Baseline",
            "same_condition",
        ),
        (
            "analysis with half a pair",
            "/admin/analysis?b=undo&format=json",
            "incomplete_pair",
        ),
        (
            "figure of a condition against itself",
            "/admin/analysis/figures/measure-trials.svg?a=undo&b=undo",
            "same_condition",
        ),
        (
            "analysis format",
            "/admin/analysis?format=xml&colour=blue",
            "unknown_format",
        ),
        (
            "codebook format",
            "/admin/export/codebook?format=xml",
            "invalid_format",
        ),
    ] {
        admin_cases.push(case(what, M::GET, path, admin, Body::None, 422, code));
    }
    for c in admin_cases {
        check(&app, c).await;
    }
}

impl Body {
    /// The same batch with a seq that no u64 can hold.
    fn with_seq(self, seq: i64) -> Body {
        match self {
            Body::Json(mut v) => {
                v["seq"] = json!(seq);
                Body::Json(v)
            }
            other => other,
        }
    }
}

/// Sends a request; checks the status, the JSON error and the unchanged database.
async fn check_request(app: &TestApp, what: &str, request: reqwest::RequestBuilder, status: u16, code: &str) {
    let before = app.dump().await;
    let response = request.send().await.unwrap();
    assert_eq!(response.status().as_u16(), status, "{what}");
    assert_eq!(response.headers()[CONTENT_TYPE], "application/json", "{what}");
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["error"], code, "{what}: {body}");
    assert!(body["message"].as_str().is_some_and(|m| !m.is_empty()), "{what}");
    assert_eq!(app.dump().await, before, "{what}: the database changed");
}

#[tokio::test]
async fn a_json_body_declared_as_another_type_is_415_and_changes_nothing() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let token = Some(session.token.as_str());
    let admin = Some(app.admin_token.as_str());
    let routes = [
        (
            "/api/sessions".to_owned(),
            None,
            r#"{"consent": true}"#.to_owned(),
        ),
        (
            format!("/api/sessions/{}/events", session.id),
            token,
            r#"{"seq": 0, "events": [{"type": "start", "step": 0, "t_ms": 0}]}"#.to_owned(),
        ),
        (
            format!("/api/sessions/{}/survey", session.id),
            token,
            json!({"answers": answers(1)}).to_string(),
        ),
        (
            "/api/raffle".to_owned(),
            None,
            json!({"email": "a@example.org", "token": session.token}).to_string(),
        ),
        (
            format!("/admin/sessions/{}/exclude", session.id),
            admin,
            r#"{"reason": "test"}"#.to_owned(),
        ),
        (
            "/admin/raffle/draw".to_owned(),
            admin,
            r#"{"winners": 1}"#.to_owned(),
        ),
    ];
    let types = [
        "text/plain;charset=UTF-8",
        "application/x-www-form-urlencoded",
        "application/xml",
        "multipart/form-data; boundary=x",
        "application/json-seq",
        "text/json",
    ];
    for (path, token, body) in &routes {
        for content_type in types {
            let mut request = app
                .request(Method::POST, path)
                .header(CONTENT_TYPE, content_type)
                .body(body.clone());
            if let Some(token) = token {
                request = request.header(AUTHORIZATION, format!("Bearer {token}"));
            }
            let what = format!("{path} as {content_type}");
            check_request(&app, &what, request, 415, "unsupported_media_type").await;
        }
    }
    // The message says what is accepted.
    let response = app
        .request(Method::POST, "/api/sessions")
        .header(CONTENT_TYPE, "text/plain")
        .body(r#"{"consent": true}"#)
        .send()
        .await
        .unwrap();
    let body: Value = response.json().await.unwrap();
    let message = body["message"].as_str().unwrap();
    assert!(
        message.contains("application/json") && message.contains("text/plain"),
        "{message}"
    );
}

#[tokio::test]
async fn json_of_any_json_type_is_accepted_and_a_body_of_no_declared_type_is_415() {
    let app = spawn_app().await;
    for content_type in [
        "application/json",
        "application/json; charset=utf-8",
        "APPLICATION/JSON;charset=UTF-8",
        "application/vnd.sophie+json",
    ] {
        let response = app
            .request(Method::POST, "/api/sessions")
            .header(CONTENT_TYPE, content_type)
            .body(r#"{"consent": true}"#)
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::CREATED, "{content_type}");
    }
    // A body that does not say it is JSON is refused: a page of another site
    // can send one without asking (the hardening issue).
    for body in [r#"{"consent": true}"#, "{\"consent\": tru"] {
        let untyped = app.request(Method::POST, "/api/sessions").body(body);
        check_request(&app, "a body of no type", untyped, 415, "unsupported_media_type").await;
    }
    // No body is no body, whatever the header says: `{}`, so no consent.
    let empty = app
        .request(Method::POST, "/api/sessions")
        .header(CONTENT_TYPE, "text/plain");
    check_request(&app, "no body as text/plain", empty, 422, "consent_required").await;
    // Malformed JSON that says it is JSON is a 400.
    let malformed = app
        .request(Method::POST, "/api/sessions")
        .header(CONTENT_TYPE, "application/json")
        .body("{\"consent\": tru");
    check_request(&app, "malformed JSON", malformed, 400, "invalid_json").await;
}

/// One request over a raw connection: `head` (with its blank line), then
/// `body` written beside the reading (the server may stop reading it).
/// Returns the status and the response's body.
async fn raw_request(app: &TestApp, head: String, body: Vec<u8>) -> (u16, String) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let addr = app.url.strip_prefix("http://").unwrap();
    let stream = tokio::net::TcpStream::connect(addr).await.unwrap();
    let (mut reader, mut writer) = stream.into_split();
    let write = tokio::spawn(async move {
        let _ = writer.write_all(head.as_bytes()).await;
        let _ = writer.write_all(&body).await;
        writer
    });
    let mut answer = Vec::new();
    let read = async {
        let mut chunk = vec![0u8; 16 * 1024];
        loop {
            match reader.read(&mut chunk).await {
                Ok(0) | Err(_) => break,
                Ok(n) => answer.extend_from_slice(&chunk[..n]),
            }
            if let Some(end) = answer.windows(4).position(|w| w == b"\r\n\r\n") {
                let head = String::from_utf8_lossy(&answer[..end]).to_ascii_lowercase();
                let length = head
                    .lines()
                    .find_map(|l| l.strip_prefix("content-length:"))
                    .and_then(|v| v.trim().parse::<usize>().ok());
                if length.is_some_and(|n| answer.len() >= end + 4 + n) {
                    break;
                }
            }
        }
    };
    tokio::time::timeout(std::time::Duration::from_secs(30), read)
        .await
        .expect("an answer before the body is sent");
    write.abort();
    let text = String::from_utf8_lossy(&answer).into_owned();
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no status line in {text:?}"));
    let body = text
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_owned())
        .unwrap_or_default();
    (status, body)
}

#[tokio::test]
async fn a_body_over_the_limit_is_413_however_it_is_sent() {
    let app = spawn_app().await;
    let session = app.consent().await;
    let host = app.url.strip_prefix("http://").unwrap().to_owned();
    let before = app.dump().await;
    let events = format!("/api/sessions/{}/events", session.id);
    let head = |path: &str, framing: &str, content_type: &str| {
        format!(
            "POST {path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {}\r\nContent-Type: {content_type}\r\n\
             {framing}\r\nConnection: close\r\n\r\n",
            session.token
        )
    };
    // Announced by Content-Length, refused before it is sent.
    for path in ["/api/sessions", events.as_str()] {
        let (status, body) = raw_request(
            &app,
            head(path, "Content-Length: 2097152", "application/json"),
            b"{".to_vec(),
        )
        .await;
        assert_eq!(status, 413, "{path} announced: {body}");
        let body: Value = serde_json::from_str(&body).unwrap();
        assert_eq!(body["error"], "too_large", "{path}");
    }
    // Sent in chunks with no length announced.
    let chunk = format!("{:x}\r\n{}\r\n", 64 * 1024, "x".repeat(64 * 1024));
    let mut chunked = b"{\"seq\": 1, \"pad\": \"".to_vec();
    chunked.splice(0..0, format!("{:x}\r\n", chunked.len()).into_bytes());
    chunked.extend_from_slice(b"\r\n");
    for _ in 0..20 {
        chunked.extend_from_slice(chunk.as_bytes());
    }
    chunked.extend_from_slice(b"0\r\n\r\n");
    let (status, body) = raw_request(
        &app,
        head(&events, "Transfer-Encoding: chunked", "application/json"),
        chunked.clone(),
    )
    .await;
    assert_eq!(status, 413, "chunked: {body}");
    let body: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(body["error"], "too_large");
    // A page's form gets a page.
    let (status, body) = raw_request(
        &app,
        head(
            "/consent",
            "Content-Length: 2097152",
            "application/x-www-form-urlencoded",
        ),
        b"choice=agree&".to_vec(),
    )
    .await;
    assert_eq!(status, 413, "a form announced too large: {body}");
    assert!(body.contains("<html"), "{body}");
    let (status, body) = raw_request(
        &app,
        head(
            "/consent",
            "Transfer-Encoding: chunked",
            "application/x-www-form-urlencoded",
        ),
        chunked,
    )
    .await;
    assert_eq!(status, 413, "a chunked form: {body}");
    assert_eq!(app.dump().await, before, "the database changed");
}

#[tokio::test]
async fn a_form_of_another_type_is_a_415_page_and_changes_nothing() {
    let app = spawn_app().await;
    for path in ["/consent", "/survey", "/raffle", "/withdraw", "/admin/login"] {
        for content_type in ["text/plain", "application/xml", "multipart/form-data; boundary=x"] {
            let before = app.dump().await;
            let response = app
                .request(Method::POST, path)
                .header(CONTENT_TYPE, content_type)
                .body("choice=agree&token=x&email=a%40example.org")
                .send()
                .await
                .unwrap();
            let what = format!("{path} as {content_type}");
            assert_eq!(response.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE, "{what}");
            let content_type = response.headers()[CONTENT_TYPE].to_str().unwrap().to_owned();
            assert!(content_type.starts_with("text/html"), "{what}: {content_type}");
            let html = response.text().await.unwrap();
            // The page names the types it takes (a `/` is `&#x2f;` in HTML).
            assert!(html.contains("x-www-form-urlencoded"), "{what}: {html}");
            assert_eq!(app.dump().await, before, "{what}: the database changed");
        }
    }
    // What a browser sends, JSON, and no type at all are read.
    for (content_type, body) in [
        (
            Some("application/x-www-form-urlencoded; charset=UTF-8"),
            "choice=agree",
        ),
        (Some("application/json"), r#"{"choice": "agree"}"#),
        (None, "choice=agree"),
        (None, r#"{"choice": "agree"}"#),
    ] {
        let mut request = app.request(Method::POST, "/consent").body(body);
        if let Some(content_type) = content_type {
            request = request.header(CONTENT_TYPE, content_type);
        }
        let response = request.send().await.unwrap();
        assert_eq!(
            response.status(),
            StatusCode::SEE_OTHER,
            "{content_type:?} {body}"
        );
    }
}
