//! Per-condition targets (`[targets]`): under many consents at once no
//! condition is assigned more sessions than its target, the study closes
//! when every condition is full, and an abandoned session frees its place.

use std::collections::HashMap;

use futures_util::future::join_all;
use reqwest::StatusCode;
use serde_json::Value;
use shared::Condition;

use crate::helpers::spawn_app_with_server;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_consents_never_exceed_a_conditions_target() {
    let app = spawn_app_with_server(
        |server| server.rate_limits.enabled = false,
        |s| {
            s.conditions = vec![Condition::Baseline, Condition::Guidance, Condition::Undo];
            s.targets = toml::from_str("baseline = 5\nguidance = 7\nundo = 3").unwrap();
        },
    )
    .await;
    // 60 consents at once for 15 places: the store's write turn must
    // serialise the count and the insert, or several see a place free.
    let answers = join_all((0..60).map(|_| async {
        let response = app.new_session().send().await.unwrap();
        let status = response.status();
        (status, response.json::<Value>().await.unwrap())
    }))
    .await;
    let mut assigned: HashMap<String, usize> = HashMap::new();
    for (status, body) in &answers {
        match *status {
            StatusCode::CREATED => {
                *assigned
                    .entry(body["condition"].as_str().unwrap().to_owned())
                    .or_default() += 1
            }
            StatusCode::CONFLICT => assert_eq!(body["error"], "study_complete", "{body}"),
            other => panic!("{other}: {body}"),
        }
    }
    let expected: HashMap<String, usize> = [("baseline", 5), ("guidance", 7), ("undo", 3)]
        .into_iter()
        .map(|(c, n)| (c.to_owned(), n))
        .collect();
    assert_eq!(
        assigned, expected,
        "every condition filled to its target, none beyond"
    );
    // The store agrees with the answers.
    let sessions = app.export("/admin/export/sessions.csv").await;
    assert_eq!(sessions.rows.len(), 15);
    for (condition, n) in &expected {
        assert_eq!(
            sessions.rows_where("condition", condition).len(),
            *n,
            "{condition}"
        );
    }
    // Every condition is full: the study is closed...
    let response = app.new_session().send().await.unwrap();
    assert_eq!(response.status(), StatusCode::CONFLICT);
    // ...until sessions are abandoned (never seen again for longer than
    // `abandoned_after_minutes`): their places are free again.
    app.clock.advance(time::Duration::minutes(31));
    let again: Vec<_> = join_all((0..20).map(|_| app.new_session().send())).await;
    let created = again
        .iter()
        .filter(|r| r.as_ref().unwrap().status() == StatusCode::CREATED)
        .count();
    assert_eq!(created, 15);
}
