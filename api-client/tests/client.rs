//! The client and the player against a scripted HTTP server on loopback:
//! what each call sends (path, bearer token, body), how answers and
//! refusals are read, and which failures a player sends again, and when.
//! The API tests play the same code against the real server.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use api_client::player::{Request, plan};
use api_client::{ApiClient, ClientError, Observer, PlayError, PlayOptions, Player, RetryPolicy, Session};
use serde_json::{Value, json};
use shared::api::{BatchAccepted, EventBatch, RaffleEntry, SessionCreated, SurveySubmission};
use shared::simulate::{StopRule, Teacher};
use shared::{Event, SessionConfig, World};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpListener;

/// A request as the scripted server received it.
#[derive(Debug, Clone)]
struct Received {
    method: String,
    path: String,
    authorization: Option<String>,
    body: Vec<u8>,
    at: Instant,
}

impl Received {
    fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap()
    }
}

/// An answer: status, extra headers, body.
type Answer = (u16, Vec<(&'static str, String)>, String);

/// Serves each request with `answer(request, how many came before)`, one
/// connection per request; returns its URL and what it received.
async fn scripted(
    answer: impl Fn(&Received, usize) -> Answer + Send + Sync + 'static,
) -> (String, Arc<Mutex<Vec<Received>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let received = Arc::new(Mutex::new(Vec::new()));
    let log = received.clone();
    tokio::spawn(async move {
        loop {
            let (mut stream, _) = listener.accept().await.unwrap();
            let mut data = Vec::new();
            let mut buf = [0u8; 8192];
            let head_end = loop {
                let n = stream.read(&mut buf).await.unwrap();
                assert!(n > 0, "the request ended early");
                data.extend_from_slice(&buf[..n]);
                if let Some(i) = data.windows(4).position(|w| w == b"\r\n\r\n") {
                    break i + 4;
                }
            };
            let head = String::from_utf8_lossy(&data[..head_end]).into_owned();
            let header = |name: &str| {
                head.lines()
                    .find_map(|l| l.split_once(':').filter(|(k, _)| k.eq_ignore_ascii_case(name)))
                    .map(|(_, v)| v.trim().to_owned())
            };
            let length: usize = header("content-length").map_or(0, |v| v.parse().unwrap());
            while data.len() < head_end + length {
                let n = stream.read(&mut buf).await.unwrap();
                data.extend_from_slice(&buf[..n]);
            }
            let mut first = head.lines().next().unwrap().split(' ');
            let request = Received {
                method: first.next().unwrap().to_owned(),
                path: first.next().unwrap().to_owned(),
                authorization: header("authorization"),
                body: data[head_end..head_end + length].to_vec(),
                at: Instant::now(),
            };
            let before = log.lock().unwrap().len();
            let (status, headers, body) = answer(&request, before);
            log.lock().unwrap().push(request);
            let mut out = format!(
                "HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n",
                body.len()
            );
            for (name, value) in headers {
                out.push_str(&format!("{name}: {value}\r\n"));
            }
            out.push_str("\r\n");
            out.push_str(&body);
            stream.write_all(out.as_bytes()).await.unwrap();
            let _ = stream.shutdown().await;
        }
    });
    (url, received)
}

fn created() -> SessionCreated {
    SessionCreated {
        session_id: "s1".into(),
        token: "t0k3n".into(),
        condition: "guidance".into(),
        variant: "online".into(),
        config: SessionConfig {
            seed: 77,
            ..SessionConfig::default()
        },
    }
}

fn error(code: &str) -> String {
    json!({"error": code, "message": format!("{code}!")}).to_string()
}

fn accepted(request: &Received) -> Answer {
    let batch = request.json();
    let answer = BatchAccepted {
        accepted: batch["events"].as_array().unwrap().len(),
        duplicate: false,
        next_seq: batch["seq"].as_u64().unwrap() + 1,
        stage: shared::api::SessionStage::Training,
    };
    (200, vec![], serde_json::to_string(&answer).unwrap())
}

/// Consent, then batches; the first attempt of batch 1 meets a 429.
fn study(request: &Received, before: usize) -> Answer {
    match request.path.as_str() {
        "/api/sessions" => (201, vec![], serde_json::to_string(&created()).unwrap()),
        "/api/sessions/s1/events" if before == 2 => {
            (429, vec![("Retry-After", "1".into())], error("too_many_batches"))
        }
        "/api/sessions/s1/events" => accepted(request),
        _ => (404, vec![], error("not_found")),
    }
}

const SHORT: StopRule = StopRule {
    max_actions: 12,
    perfect_checks: 3,
};

#[derive(Default)]
struct Tally {
    retries: Vec<Request>,
    acknowledged: Vec<(usize, BatchAccepted)>,
}

impl Observer for Tally {
    fn retrying(&mut self, request: Request, _: &ClientError) {
        self.retries.push(request);
    }

    fn acknowledged(&mut self, events: &[Event], answer: &BatchAccepted, _: &api_client::player::Delivery) {
        self.acknowledged.push((events.len(), answer.clone()));
    }
}

#[tokio::test]
async fn a_session_is_played_in_numbered_batches_and_a_429_waits_as_told() {
    let (url, received) = scripted(study).await;
    let options = PlayOptions {
        batch_size: 10,
        ..PlayOptions::default()
    };
    let mut player = Player::new(ApiClient::new(&format!("{url}/")), options);
    let mut tally = Tally::default();
    let played = player
        .play_session(Teacher::Expert, SHORT, &mut tally)
        .await
        .unwrap();

    // The log is the one the assigned condition, seed and timing give.
    let (plan, variant) = plan(&created(), Teacher::Expert, SHORT).unwrap();
    assert_eq!(plan.condition, shared::Condition::Guidance);
    assert_eq!(plan.seed, 77);
    let log = shared::simulate::play(World::get(variant), &plan);
    assert_eq!(played.events, log.len());
    let batches = log.len().div_ceil(10) as u64;
    assert_eq!(played.delivered.batches, batches);
    assert_eq!(played.delivered.events, log.len() as u64);
    assert!(played.delivered.complete);
    assert_eq!(played.session(), Session::new("s1", "t0k3n"));

    let received = received.lock().unwrap().clone();
    assert_eq!(received[0].method, "POST");
    assert_eq!(received[0].json(), json!({"consent": true}));
    assert_eq!(received[0].authorization, None);
    let posts = &received[1..];
    assert_eq!(posts.len() as u64, batches + 1, "batch 1 twice");
    assert_eq!(posts[1].body, posts[2].body, "a retry sends the same bytes");
    assert!(
        posts[2].at - posts[1].at >= Duration::from_millis(990),
        "waited the Retry-After"
    );
    let mut sent = Vec::new();
    for (i, post) in posts.iter().enumerate().filter(|&(i, _)| i != 1) {
        assert_eq!(post.authorization.as_deref(), Some("Bearer t0k3n"));
        let batch: EventBatch = shared::api::parse_batch(&post.body).unwrap();
        assert_eq!(batch.seq, i.saturating_sub(1) as u64);
        sent.extend(batch.events);
    }
    assert_eq!(sent, log);
    assert_eq!(tally.retries, [Request::Batch(1)]);
    assert_eq!(tally.acknowledged.len() as u64, batches);
    assert_eq!(tally.acknowledged[0].0, 10);
}

#[tokio::test]
async fn limits_only_stops_at_a_5xx_and_through_outages_sends_it_again() {
    let outage = |request: &Received, before: usize| match before {
        1 => (503, vec![("Retry-After", "5".into())], error("unavailable")),
        _ => study(request, 99),
    };
    let (url, _) = scripted(outage).await;
    let mut player = Player::new(ApiClient::new(&url), PlayOptions::default());
    let error = player
        .play_session(Teacher::None, SHORT, &mut ())
        .await
        .unwrap_err();
    let PlayError::Refused {
        request: Request::Batch(0),
        source,
    } = &error
    else {
        panic!("{error}")
    };
    assert_eq!(source.status(), Some(503));
    assert_eq!(source.code(), Some("unavailable"));
    assert_eq!(source.retry_after(), Some(Duration::from_secs(5)));
    assert!(source.is_transient());

    let (url, received) = scripted(outage).await;
    let options = PlayOptions {
        retry: RetryPolicy::THROUGH_OUTAGES,
        ..PlayOptions::default()
    };
    let mut player = Player::new(ApiClient::new(&url), options);
    let mut tally = Tally::default();
    let began = Instant::now();
    player
        .play_session(Teacher::None, SHORT, &mut tally)
        .await
        .unwrap();
    assert_eq!(tally.retries, [Request::Batch(0)]);
    assert!(
        began.elapsed() < Duration::from_secs(4),
        "a 503 backs off, from 50 ms"
    );
    let received = received.lock().unwrap().clone();
    assert_eq!(received[1].body, received[2].body);
}

#[tokio::test]
async fn with_failover_a_5xx_goes_to_the_next_server_at_once_and_the_session_stays_there() {
    /// Which client answered each acknowledged batch.
    #[derive(Default)]
    struct Answered(Vec<usize>);
    impl Observer for Answered {
        fn acknowledged(&mut self, _: &[Event], _: &BatchAccepted, delivery: &api_client::player::Delivery) {
            self.0.push(delivery.client);
        }
    }
    // The first server takes consents and fails every batch; the second
    // takes everything.
    let failing = |request: &Received, _: usize| match request.path.as_str() {
        "/api/sessions" => (201, vec![], serde_json::to_string(&created()).unwrap()),
        _ => (503, vec![], error("unavailable")),
    };
    let (first, first_log) = scripted(failing).await;
    let (second, second_log) = scripted(|request, _| study(request, 99)).await;
    let options = PlayOptions {
        batch_size: 10,
        retry: RetryPolicy::THROUGH_OUTAGES,
        ..PlayOptions::default()
    };
    let clients = vec![ApiClient::new(&first), ApiClient::new(&second)];
    let mut player = Player::with_failover(clients, options);
    let mut answered = Answered::default();
    let played = player
        .play_session(Teacher::Expert, SHORT, &mut answered)
        .await
        .unwrap();
    assert!(played.delivered.complete);
    assert!(
        answered.0.len() > 1 && answered.0.iter().all(|c| *c == 1),
        "{:?}",
        answered.0
    );
    let received = |log: &Arc<Mutex<Vec<Received>>>| log.lock().unwrap().clone();
    let paths =
        |log: &Arc<Mutex<Vec<Received>>>| received(log).into_iter().map(|r| r.path).collect::<Vec<_>>();
    // The first server saw the consent and batch 0 once; the rest went on.
    assert_eq!(paths(&first_log), ["/api/sessions", "/api/sessions/s1/events"]);
    assert_eq!(paths(&second_log).len(), answered.0.len());
    let (to_first, to_second) = (received(&first_log), received(&second_log));
    assert_eq!(to_first[1].body, to_second[0].body, "the same batch, sent on");
    // A new session starts at the first server again.
    player.consent(&mut ()).await.unwrap();
    assert_eq!(paths(&first_log).len(), 3);
    assert_eq!(paths(&second_log).len(), answered.0.len());
}

#[tokio::test]
async fn a_full_session_is_not_sent_again_nor_a_refused_batch() {
    for code in ["session_full", "seq_conflict"] {
        let status = if code == "session_full" { 429 } else { 409 };
        let (url, received) = scripted(move |request, before| match before {
            0 => study(request, 0),
            _ => (status, vec![("Retry-After", "3600".into())], error(code)),
        })
        .await;
        let options = PlayOptions {
            retry: RetryPolicy::THROUGH_OUTAGES,
            ..PlayOptions::default()
        };
        let mut player = Player::new(ApiClient::new(&url), options);
        let error = player
            .play_session(Teacher::Noisy, SHORT, &mut ())
            .await
            .unwrap_err();
        assert_eq!(error.client_error().unwrap().code(), Some(code), "{error}");
        assert_eq!(error.to_string(), format!("batch 0: {status} {code}: {code}!"));
        assert_eq!(received.lock().unwrap().len(), 2, "{code}: sent once");
    }
}

#[tokio::test]
async fn every_route_sends_its_body_and_reads_its_answer() {
    let (url, received) = scripted(
        |request, _| match (request.method.as_str(), request.path.as_str()) {
            ("GET", "/api/study") => (
                200,
                vec![],
                json!({"title": "T", "completed": 3, "target": 120, "conditions": ["baseline"],
                   "variant": "online", "raffle": true, "rehearsal": false})
                .to_string(),
            ),
            ("GET", "/api/sessions/s1") => (
                200,
                vec![],
                json!({"session_id": "s1", "condition": "undo", "variant": "online", "stage": "tested",
                   "next_seq": 4, "events": [], "config": SessionConfig::default()})
                .to_string(),
            ),
            ("POST", "/api/sessions/s1/survey") => (
                201,
                vec![],
                json!({"session_id": "s1", "stage": "surveyed"}).to_string(),
            ),
            ("POST", "/api/raffle") => (201, vec![], json!({"entered": true, "tickets": 3}).to_string()),
            ("DELETE", "/api/sessions/s1") => (204, vec![], String::new()),
            ("POST", "/api/sessions/s1/events") => (
                422,
                vec![],
                json!({"error": "invalid_event", "message": "no", "event_index": 2, "event_type": "action"})
                    .to_string(),
            ),
            _ => (502, vec![], "<html>bad gateway</html>".into()),
        },
    )
    .await;
    let client = ApiClient::new(&url);
    let session = Session::new("s1", "secret");

    let study = client.study().await.unwrap();
    assert_eq!((study.completed, study.target), (3, 120));
    let view = client.session(&session).await.unwrap();
    assert_eq!(view.next_seq, 4);
    assert!(view.stage.finished());
    let survey = SurveySubmission {
        answers: (1..=18).map(|i| json!(i % 7 + 1)).collect(),
        comment: Some("fine".into()),
    };
    let stored = client.post_survey(&session, &survey).await.unwrap();
    assert_eq!(stored.stage, shared::api::SessionStage::Surveyed);
    let entry = RaffleEntry {
        email: "a@example.org".into(),
        token: Some(session.token.clone()),
    };
    assert_eq!(client.enter_raffle(&entry).await.unwrap().tickets, 3);
    client.withdraw(&session).await.unwrap();

    let batch = EventBatch::<Event> {
        seq: 0,
        events: vec![],
    };
    let refused = client.post_batch(&session, &batch).await.unwrap_err();
    let ClientError::Status { status, body, .. } = &refused else {
        panic!("{refused}")
    };
    assert_eq!(
        (*status, body.event_index, body.event_type.as_deref()),
        (422, Some(2), Some("action"))
    );
    assert!(!refused.is_transient());

    let gateway = client.create_session().await.unwrap_err();
    assert!(
        matches!(gateway, ClientError::Decode { status: 502, .. }),
        "{gateway}"
    );
    assert!(gateway.is_transient());

    let received = received.lock().unwrap().clone();
    let auth: Vec<_> = received.iter().map(|r| r.authorization.as_deref()).collect();
    assert_eq!(
        auth,
        [
            None,
            Some("Bearer secret"),
            Some("Bearer secret"),
            None,
            Some("Bearer secret"),
            Some("Bearer secret"),
            None
        ]
    );
    assert_eq!(received[2].json()["comment"], "fine");
    assert_eq!(
        received[3].json(),
        json!({"email": "a@example.org", "token": "secret"})
    );
    assert_eq!(received[5].json(), json!({"seq": 0, "events": []}));

    // Nothing listens: no answer at all.
    let nobody = ApiClient::new("http://127.0.0.1:9").study().await.unwrap_err();
    assert!(matches!(nobody, ClientError::Transport(_)) && nobody.is_transient());
}
