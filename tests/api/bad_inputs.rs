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
    use Method as M;
    let cases = vec![
        case(
            "consent missing",
            M::POST,
            "/api/sessions",
            None,
            Body::Json(json!({})),
            422,
            "consent_required",
        ),
        case(
            "consent without a body",
            M::POST,
            "/api/sessions",
            None,
            Body::None,
            422,
            "consent_required",
        ),
        case(
            "consent false",
            M::POST,
            "/api/sessions",
            None,
            Body::Json(json!({"consent": false})),
            422,
            "consent_required",
        ),
        case(
            "consent not JSON",
            M::POST,
            "/api/sessions",
            None,
            Body::Raw("consent=yes".into()),
            400,
            "invalid_json",
        ),
        case(
            "consent wrong type",
            M::POST,
            "/api/sessions",
            None,
            Body::Json(json!({"consent": "yes"})),
            422,
            "invalid_body",
        ),
        case(
            "session without token",
            M::GET,
            &format!("/api/sessions/{}", training.id),
            None,
            Body::None,
            401,
            "unauthorized",
        ),
        case(
            "session with a wrong token",
            M::GET,
            &format!("/api/sessions/{}", training.id),
            Some("0123456789abcdef0123456789abcdef"),
            Body::None,
            401,
            "unauthorized",
        ),
        case(
            "another session's token",
            M::GET,
            &format!("/api/sessions/{}", other.id),
            t,
            Body::None,
            404,
            "not_found",
        ),
        case(
            "events without token",
            M::POST,
            &events,
            None,
            batch(1, json!([])),
            401,
            "unauthorized",
        ),
        case(
            "events not JSON",
            M::POST,
            &events,
            t,
            Body::Raw("{\"seq\": 1, ".into()),
            400,
            "invalid_json",
        ),
        case(
            "events without seq",
            M::POST,
            &events,
            t,
            Body::Json(json!({"events": []})),
            422,
            "invalid_body",
        ),
        case(
            "negative seq",
            M::POST,
            &events,
            t,
            batch(0, json!([])).with_seq(-1),
            422,
            "invalid_body",
        ),
        case(
            "unknown event type",
            M::POST,
            &events,
            t,
            batch(1, json!([{"type": "dance", "step": 0, "t_ms": 1}])),
            422,
            "invalid_event",
        ),
        case(
            "reward above 1",
            M::POST,
            &events,
            t,
            batch(1, json!([{"type": "reward", "step": 0, "t_ms": 1, "value": 2.0}])),
            422,
            "invalid_event",
        ),
        case(
            "unknown object",
            M::POST,
            &events,
            t,
            batch(
                1,
                json!([{"type": "reward", "step": 0, "t_ms": 1, "value": 1, "object": "cake"}]),
            ),
            422,
            "invalid_event",
        ),
        case(
            "object of the other kitchen",
            M::POST,
            &events,
            t,
            batch(
                1,
                json!([{"type": "reward", "step": 0, "t_ms": 1, "value": 1, "object": "spoon"}]),
            ),
            422,
            "invalid_event",
        ),
        case(
            "unavailable action",
            M::POST,
            &events,
            t,
            batch(1, json!([action("put_down:eggs", 0)])),
            422,
            "invalid_event",
        ),
        case(
            "unknown action",
            M::POST,
            &events,
            t,
            batch(1, json!([action("fly:away", 0)])),
            422,
            "invalid_event",
        ),
        case(
            "step out of order",
            M::POST,
            &events,
            t,
            batch(1, json!([action("go:right", 3)])),
            422,
            "invalid_event",
        ),
        case(
            "a second start",
            M::POST,
            &events,
            t,
            batch(1, json!([{"type": "start", "step": 0, "t_ms": 9}])),
            422,
            "invalid_event",
        ),
        case(
            "test_end before the test",
            M::POST,
            &events,
            t,
            batch(
                1,
                json!([{"type": "test_end", "step": 0, "t_ms": 9, "outcome": "goal", "steps": 16, "score": 100}]),
            ),
            422,
            "invalid_event",
        ),
        case(
            "conflicting seq",
            M::POST,
            &events,
            t,
            batch(0, json!([{"type": "start", "step": 0, "t_ms": 1}])),
            409,
            "seq_conflict",
        ),
        case("a gap", M::POST, &events, t, batch(5, json!([])), 409, "seq_gap"),
        case(
            "events after the test",
            M::POST,
            &format!("/api/sessions/{}/events", finished.id),
            Some(&finished.token),
            batch(batches, json!([])),
            409,
            "log_complete",
        ),
        case(
            "too large a batch",
            M::POST,
            &events,
            t,
            Body::Raw(format!(
                "{{\"seq\": 1, \"events\": [], \"pad\": \"{}\"}}",
                "x".repeat(2 * 1024 * 1024)
            )),
            413,
            "too_large",
        ),
        case(
            "survey before the test",
            M::POST,
            &survey(&training.id),
            t,
            Body::Json(json!({"answers": answers(1)})),
            409,
            "not_tested",
        ),
        case(
            "survey with 17 answers",
            M::POST,
            &survey(&finished.id),
            Some(&finished.token),
            Body::Json(json!({"answers": &answers(1)[..17]})),
            422,
            "invalid_answers",
        ),
        case(
            "survey answer 8",
            M::POST,
            &survey(&finished.id),
            Some(&finished.token),
            Body::Json(json!({"answers": vec![8; 18]})),
            422,
            "invalid_answers",
        ),
        case(
            "survey answer 2.5",
            M::POST,
            &survey(&finished.id),
            Some(&finished.token),
            Body::Json(json!({"answers": vec![2.5; 18]})),
            422,
            "invalid_answers",
        ),
        case(
            "survey answer text",
            M::POST,
            &survey(&finished.id),
            Some(&finished.token),
            Body::Json(json!({"answers": vec!["7"; 18]})),
            422,
            "invalid_answers",
        ),
        case(
            "survey again",
            M::POST,
            &survey(&surveyed.id),
            Some(&surveyed.token),
            Body::Json(json!({"answers": answers(2)})),
            409,
            "survey_exists",
        ),
        case(
            "survey without token",
            M::POST,
            &survey(&finished.id),
            None,
            Body::Json(json!({"answers": answers(2)})),
            401,
            "unauthorized",
        ),
        case(
            "withdraw without token",
            M::DELETE,
            &format!("/api/sessions/{}", training.id),
            None,
            Body::None,
            401,
            "unauthorized",
        ),
        case(
            "withdraw another session",
            M::DELETE,
            &format!("/api/sessions/{}", other.id),
            t,
            Body::None,
            404,
            "not_found",
        ),
        case(
            "raffle with a bad address",
            M::POST,
            "/api/raffle",
            None,
            Body::Json(json!({"email": "not-an-address", "token": finished.token})),
            422,
            "invalid_email",
        ),
        case(
            "raffle with a bad token",
            M::POST,
            "/api/raffle",
            None,
            Body::Json(json!({"email": "a@example.org", "token": "nope"})),
            401,
            "unauthorized",
        ),
        case(
            "raffle before the survey",
            M::POST,
            "/api/raffle",
            None,
            Body::Json(json!({"email": "a@example.org", "token": finished.token})),
            409,
            "not_surveyed",
        ),
        case(
            "raffle with the same address",
            M::POST,
            "/api/raffle",
            None,
            Body::Json(json!({"email": " TAKEN@example.org", "token": surveyed_only.token})),
            409,
            "email_entered",
        ),
        case(
            "raffle with the same session",
            M::POST,
            "/api/raffle",
            None,
            Body::Json(json!({"email": "new@example.org", "token": surveyed.token})),
            409,
            "already_entered",
        ),
        case(
            "raffle without a token",
            M::POST,
            "/api/raffle",
            None,
            Body::Json(json!({"email": "new@example.org"})),
            422,
            "invalid_body",
        ),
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
    ];
    for c in cases {
        check(&app, c).await;
    }

    // The admin routes, with the admin token.
    let admin = Some(app.admin_token.as_str());
    let exclude = format!("/admin/sessions/{}/exclude", training.id);
    let admin_cases = vec![
        case(
            "exclude without token",
            M::POST,
            &exclude,
            None,
            Body::Json(json!({"reason": "x"})),
            401,
            "unauthorized",
        ),
        case(
            "exclude with a session token",
            M::POST,
            &exclude,
            t,
            Body::Json(json!({"reason": "x"})),
            401,
            "unauthorized",
        ),
        case(
            "exclude without reason",
            M::POST,
            &exclude,
            admin,
            Body::Json(json!({"reason": "  "})),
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
            "analysis with a query of the wrong shape",
            M::GET,
            "/admin/analysis?include_unfinished=maybe",
            admin,
            Body::None,
            422,
            "invalid_query",
        ),
        case(
            "codebook with a query of the wrong shape",
            M::GET,
            "/admin/export/codebook?format=a&format=b",
            admin,
            Body::None,
            422,
            "invalid_query",
        ),
        case(
            "exclude unknown session",
            M::POST,
            "/admin/sessions/nope/exclude",
            admin,
            Body::Json(json!({"reason": "x"})),
            404,
            "not_found",
        ),
        case(
            "draw no winners",
            M::POST,
            "/admin/raffle/draw",
            admin,
            Body::Json(json!({"winners": 0})),
            422,
            "invalid_winners",
        ),
        case(
            "codebook format",
            M::GET,
            "/admin/export/codebook?format=xml",
            admin,
            Body::None,
            422,
            "invalid_format",
        ),
    ];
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
