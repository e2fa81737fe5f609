//! What an operator follows (issue 25, item 5): a request id on every
//! answer and in every log line of its request, one structured log line per
//! request (method, route template, status, latency) in text or JSON, and
//! `/metrics` with request durations by route, the connections open,
//! refused and cut, and the batch writer's commit sizes.

use std::collections::{HashMap, HashSet};
use std::time::Duration;

use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use sophie_server::config::TrustedProxies;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::helpers::{
    Output, TestApp, eventually, serve_command, short_plan, spawn_app, spawn_app_with_server,
};
use crate::ops::samples;

const REQUEST_ID: &str = "x-request-id";

fn request_id(response: &reqwest::Response) -> String {
    response
        .headers()
        .get(REQUEST_ID)
        .unwrap_or_else(|| panic!("no {REQUEST_ID} on {} {}", response.status(), response.url()))
        .to_str()
        .unwrap()
        .to_owned()
}

/// `/metrics` as this machine reads it; `None` if it was not a 200 (a
/// connection refused at the bound).
async fn metrics(app: &TestApp) -> Option<HashMap<String, f64>> {
    let response = app.request(Method::GET, "/metrics").send().await.ok()?;
    if response.status() != StatusCode::OK {
        return None;
    }
    Some(samples(&response.text().await.ok()?))
}

fn sample(samples: &HashMap<String, f64>, series: &str) -> f64 {
    samples.get(series).copied().unwrap_or(0.0)
}

#[tokio::test]
async fn every_answer_carries_a_request_id_of_its_own() {
    let app = spawn_app().await;
    let mut ids = HashSet::new();
    let requests = [
        app.request(Method::GET, "/api/study"),
        app.request(Method::GET, "/api/study"),
        app.request(Method::GET, "/api/no-such-route"),
        app.request(Method::POST, "/api/sessions")
            .json(&json!({"consent": false})),
        app.request(Method::GET, "/"),
        app.request(Method::GET, "/admin/overview"),
    ];
    let count = requests.len();
    for request in requests {
        let response = request.send().await.unwrap();
        let id = request_id(&response);
        assert!(
            !id.is_empty() && id.bytes().all(|b| b.is_ascii_hexdigit() || b == b'-'),
            "{id}"
        );
        ids.insert(id);
    }
    assert_eq!(ids.len(), count, "one id per request: {ids:?}");
}

#[tokio::test]
async fn a_client_s_own_request_id_is_not_echoed() {
    let app = spawn_app().await;
    let response = app
        .request(Method::GET, "/api/study")
        .header(REQUEST_ID, "chosen-by-the-client")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    let id = request_id(&response);
    assert_ne!(id, "chosen-by-the-client");
}

#[tokio::test]
async fn a_trusted_proxy_s_well_formed_request_id_is_kept() {
    let app = spawn_app_with_server(
        |s| s.trusted_proxies = TrustedProxies::parse_list("127.0.0.1").unwrap(),
        |_| {},
    )
    .await;
    let sent = |id: &'static str| {
        app.request(Method::GET, "/api/study")
            .header(REQUEST_ID, id)
            .send()
    };
    let kept = sent("0af7651916cd43dd8448eb211c80319c").await.unwrap();
    assert_eq!(request_id(&kept), "0af7651916cd43dd8448eb211c80319c");
    // A value that could break a log line is replaced.
    let replaced = sent("two words").await.unwrap();
    assert_ne!(request_id(&replaced), "two words");
}

#[tokio::test]
async fn metrics_time_each_route_and_count_the_batch_writer_s_commits() {
    let app = spawn_app().await;
    let before = metrics(&app).await.expect("the metrics");
    let study = r#"sophie_http_request_duration_seconds_count{route="/api/study",method="GET",status="2xx"}"#;
    let missing =
        r#"sophie_http_request_duration_seconds_count{route="unmatched",method="GET",status="4xx"}"#;
    let commits = "sophie_batch_commit_size_count";
    for _ in 0..3 {
        let response = app.request(Method::GET, "/api/study").send().await.unwrap();
        assert_eq!(response.status(), StatusCode::OK);
    }
    let response = app
        .request(Method::GET, "/api/no-such-route")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::NOT_FOUND);
    let session = app.consent().await;
    app.play_through(&session, &short_plan(&session), None).await;

    let after = metrics(&app).await.expect("the metrics");
    assert_eq!(sample(&after, study) - sample(&before, study), 3.0, "{after:?}");
    assert_eq!(
        sample(&after, missing) - sample(&before, missing),
        1.0,
        "{after:?}"
    );
    let bucket = r#"sophie_http_request_duration_seconds_bucket{le="+Inf",route="/api/study",method="GET",status="2xx"}"#;
    assert_eq!(sample(&after, bucket), sample(&after, study));
    assert!(sample(&after, commits) > sample(&before, commits), "{after:?}");
    assert!(
        sample(&after, "sophie_batch_commit_size_sum") >= sample(&after, commits),
        "a commit writes one batch at least: {after:?}"
    );
    // This request's own connection is open.
    assert!(sample(&after, "sophie_connections_open") >= 1.0, "{after:?}");
    assert!(after.contains_key("sophie_batch_queue"), "{after:?}");
}

async fn read_to_close(stream: &mut TcpStream) -> String {
    let mut answer = Vec::new();
    tokio::time::timeout(Duration::from_secs(30), stream.read_to_end(&mut answer))
        .await
        .expect("closed within 30 s")
        .ok();
    String::from_utf8_lossy(&answer).into_owned()
}

#[tokio::test]
async fn a_refused_connection_and_one_cut_at_the_header_timeout_are_counted() {
    let app = spawn_app_with_server(
        |s| {
            s.connections.max_connections = 1;
            s.connections.header_read_timeout_ms = 300;
        },
        |_| {},
    )
    .await;
    let host = app.url.strip_prefix("http://").unwrap().to_owned();
    let get_study = format!("GET /api/study HTTP/1.1\r\nHost: {host}\r\n\r\n");

    // One kept-alive connection holds the only place: the next is refused.
    let mut held = TcpStream::connect(&host).await.unwrap();
    held.write_all(get_study.as_bytes()).await.unwrap();
    let mut chunk = [0u8; 4096];
    let n = held.read(&mut chunk).await.unwrap();
    assert!(chunk[..n].starts_with(b"HTTP/1.1 200"));
    let mut refused = TcpStream::connect(&host).await.unwrap();
    refused.write_all(get_study.as_bytes()).await.unwrap();
    let answer = read_to_close(&mut refused).await;
    assert!(answer.starts_with("HTTP/1.1 503"), "{answer}");
    assert!(
        answer.to_ascii_lowercase().contains("\r\nx-request-id: "),
        "the refusal has a request id too: {answer}"
    );
    drop(held);

    // A connection that sends nothing is cut at the header timeout.
    let app = &app;
    eventually(
        "a silent connection is let in",
        Duration::from_secs(30),
        || async move {
            let mut silent = TcpStream::connect(app.url.strip_prefix("http://").unwrap())
                .await
                .unwrap();
            !read_to_close(&mut silent).await.starts_with("HTTP/1.1 503")
        },
    )
    .await;
    let refused = "sophie_connections_refused_total";
    let cut = r#"sophie_connections_timed_out_total{phase="headers"}"#;
    eventually("the metrics count both", Duration::from_secs(30), || async move {
        metrics(app)
            .await
            .is_some_and(|m| sample(&m, refused) >= 1.0 && sample(&m, cut) >= 1.0)
    })
    .await;
}

/// The JSON line of stderr that satisfies `wanted`, within 30 s.
fn json_line(served: &crate::helpers::Served, what: &str, wanted: impl Fn(&Value) -> bool) -> Value {
    let line = served
        .wait_for_stderr(
            |line| serde_json::from_str::<Value>(line).is_ok_and(|v| wanted(&v)),
            Duration::from_secs(30),
        )
        .unwrap_or_else(|| panic!("no log line {what} in\n{}", served.stderr().unwrap_or_default()));
    serde_json::from_str(&line).unwrap()
}

#[tokio::test]
async fn in_json_each_request_is_one_line_with_its_fields_and_every_line_names_its_request() {
    let dir = tempfile::tempdir().unwrap();
    let served = serve_command(&dir.path().join("study.db"))
        .env("SOPHIE_LOG_FORMAT", "json")
        .env_remove("SOPHIE_LOG")
        .stderr(Output::Capture)
        .start()
        .expect("sophie serve starts");
    let http = reqwest::Client::new();
    let url = served.url().to_owned();

    let study = http.get(format!("{url}/api/study")).send().await.unwrap();
    assert_eq!(study.status(), StatusCode::OK);
    let id = request_id(&study);
    let line = json_line(&served, "answering /api/study", |v| {
        v["request_id"] == id.as_str()
    });
    assert_eq!(line["level"], "INFO", "{line}");
    assert_eq!(line["message"], "answered", "{line}");
    assert_eq!(line["method"], "GET", "{line}");
    assert_eq!(line["route"], "/api/study", "{line}");
    assert_eq!(line["status"], 200, "{line}");
    assert!(line["latency_ms"].as_f64().is_some_and(|ms| ms >= 0.0), "{line}");

    // A line written while answering carries the request's span: its id and route.
    let consent = http
        .post(format!("{url}/api/sessions"))
        .json(&json!({"consent": true}))
        .send()
        .await
        .unwrap();
    assert_eq!(consent.status(), StatusCode::CREATED);
    let id = request_id(&consent);
    let session = consent.json::<Value>().await.unwrap()["session_id"]
        .as_str()
        .unwrap()
        .to_owned();
    let created = json_line(&served, "of the session created", |v| {
        v["message"] == "session created"
    });
    assert_eq!(created["span"]["request_id"], id.as_str(), "{created}");
    assert_eq!(created["span"]["route"], "/api/sessions", "{created}");

    // The route is its template: the session's id is in no line of the request.
    let get = http
        .get(format!("{url}/api/sessions/{session}"))
        .send()
        .await
        .unwrap();
    let id = request_id(&get);
    let line = json_line(&served, "answering the session", |v| {
        v["request_id"] == id.as_str()
    });
    assert_eq!(line["route"], "/api/sessions/{id}", "{line}");
    assert_eq!(line["status"], get.status().as_u16(), "{line}");
    let log = served.stderr().unwrap();
    for line in log.lines().filter(|line| line.contains(&id)) {
        assert!(!line.contains(&session), "{line}");
    }
}

#[tokio::test]
async fn in_text_the_answered_line_names_each_field() {
    let dir = tempfile::tempdir().unwrap();
    let served = serve_command(&dir.path().join("study.db"))
        .env_remove("SOPHIE_LOG_FORMAT")
        .env_remove("SOPHIE_LOG")
        .env("NO_COLOR", "1")
        .stderr(Output::Capture)
        .start()
        .expect("sophie serve starts");
    let response = reqwest::get(format!("{}/api/study", served.url())).await.unwrap();
    let id = request_id(&response);
    let line = served
        .wait_for_stderr(
            |line| line.contains("answered") && line.contains(&id),
            Duration::from_secs(30),
        )
        .unwrap_or_else(|| panic!("no answered line in\n{}", served.stderr().unwrap_or_default()));
    for field in [
        format!("request_id={id}"),
        "method=GET".to_owned(),
        "route=/api/study".to_owned(),
        "status=200".to_owned(),
        "latency_ms=".to_owned(),
    ] {
        assert!(line.contains(&field), "{field} in {line}");
    }
    assert!(line.contains(" INFO "), "{line}");
}

#[test]
fn a_log_format_other_than_text_or_json_stops_the_server_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_sophie"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db"])
        .arg(dir.path().join("study.db"))
        .env("SOPHIE_LOG_FORMAT", "xml")
        .output()
        .expect("sophie runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{stderr}");
    assert!(stderr.contains("SOPHIE_LOG_FORMAT is `xml`"), "{stderr}");
    assert!(
        !dir.path().join("study.db").exists(),
        "it stops before opening the database"
    );
}
