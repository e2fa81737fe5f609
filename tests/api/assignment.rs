//! Condition assignment: balanced under parallel consents, uniform when
//! random, abandoned sessions stop counting, every assignment audited.

use std::collections::HashMap;

use futures_util::StreamExt;
use futures_util::future::join_all;
use reqwest::Method;
use shared::Condition;
use sophie_server::config::AssignmentPolicy;

use crate::helpers::{fetch_json, spawn_app, spawn_app_with, spawn_app_with_server};

fn tally(conditions: impl IntoIterator<Item = Condition>) -> HashMap<Condition, usize> {
    let mut counts: HashMap<Condition, usize> = Condition::ALL.iter().map(|c| (*c, 0)).collect();
    for c in conditions {
        *counts.get_mut(&c).unwrap() += 1;
    }
    counts
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_hundred_parallel_consents_stay_balanced_within_one() {
    let app = spawn_app().await;
    let sessions = join_all((0..200).map(|_| app.consent())).await;
    let counts = tally(sessions.iter().map(|s| s.condition));
    let (min, max) = (counts.values().min().unwrap(), counts.values().max().unwrap());
    assert!(max - min <= 1, "{counts:?}");
    // Every assignment is audited with the counts it saw and its draw.
    let exported = app.export("/admin/export/sessions.csv").await;
    assert_eq!(exported.rows.len(), 200);
    for column in [
        "assignment_policy",
        "assignment_counts",
        "assignment_candidates",
        "assignment_draw",
    ] {
        let i = exported.column(column);
        assert!(exported.rows.iter().all(|r| !r[i].is_empty()), "{column}");
    }
    let i = exported.column("assignment_policy");
    assert!(exported.rows.iter().all(|r| r[i] == "balanced"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_assignment_is_uniform_by_a_chi_square_test() {
    // 2000 consents from one address at once: far more than the consent
    // rate limit lets through, so the limits are off.
    let app = spawn_app_with_server(
        |server| server.rate_limits.enabled = false,
        |s| {
            s.assignment = AssignmentPolicy::Random;
            // A fixed seed makes the draw sequence, and so this test, reproducible.
            s.assignment_seed = Some(20261215);
        },
    )
    .await;
    let n = 2000;
    let sessions: Vec<_> = futures_util::stream::iter(0..n)
        .map(|_| app.consent())
        .buffer_unordered(16)
        .collect()
        .await;
    let counts = tally(sessions.iter().map(|s| s.condition));
    let expected = n as f64 / 4.0;
    let chi2: f64 = counts
        .values()
        .map(|&o| (o as f64 - expected).powi(2) / expected)
        .sum();
    // The 0.999 quantile of chi-square with 3 degrees of freedom (statistical tables: 16.266).
    assert!(chi2 < 16.266, "chi2 = {chi2}, counts {counts:?}");
    let exported = app.export("/admin/export/sessions.csv").await;
    let i = exported.column("assignment_policy");
    assert!(exported.rows.iter().all(|r| r[i] == "random"));
}

#[tokio::test]
async fn abandoned_sessions_stop_counting_for_the_balance() {
    let app = spawn_app_with(|s| s.conditions = vec![Condition::Baseline, Condition::Undo]).await;
    let first: Vec<_> = join_all((0..10).map(|_| app.consent())).await;
    assert_eq!(tally(first.iter().map(|s| s.condition))[&Condition::Baseline], 5);
    // 20 minutes on, only the undo sessions are seen again; 15 minutes later
    // the baseline ones are 35 minutes old: abandoned.
    app.clock.advance(time::Duration::minutes(20));
    for s in first.iter().filter(|s| s.condition == Condition::Undo) {
        app.get_session(s).await;
    }
    app.clock.advance(time::Duration::minutes(15));
    for _ in 0..5 {
        assert_eq!(app.consent().await.condition, Condition::Baseline);
    }
    // The overview reports the drop-off rather than hiding it.
    let overview = fetch_json(app.admin(Method::GET, "/admin/api/overview")).await;
    let baseline = overview["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["condition"] == "baseline")
        .unwrap();
    assert_eq!(baseline["total"], 10);
    assert_eq!(baseline["abandoned"]["consented"], 5);
    assert_eq!(baseline["active"], 5);
}
