//! The researcher's analysis (issue 5): on a study filled by the simulator
//! through the real API, the tables equal a computation done here, from the
//! exported CSV alone; the figures are valid SVG with one mark per
//! participant or one bar per condition; exclusions and unfinished sessions
//! are stated.

use std::collections::HashMap;

use reqwest::{Method, StatusCode};
use serde_json::{Value, json};
use shared::simulate::Teacher;
use sophie_server::cli::fill;
use statrs::distribution::{ContinuousCDF, StudentsT};
use study::plots::{BAR, MARK, fill_of};

use crate::helpers::{Csv, TestApp, short_plan, spawn_app, spawn_app_with};

/// A study of 24 simulated participants (noisy teacher, object rewards
/// included), one of them excluded, one that never finished training.
async fn filled_study() -> (TestApp, String, String) {
    // The bots play faster than real time: a rehearsal.
    let app = spawn_app_with(|study| study.rehearsal = true).await;
    let players = fill::fill(&app.url, Teacher::Noisy, 24, 500)
        .await
        .expect("the bots play");
    let excluded = players[3].created.session_id.clone();
    let response = app
        .admin(Method::POST, &format!("/admin/sessions/{excluded}/exclude"))
        .json(&json!({"reason": "played twice"}))
        .send()
        .await
        .unwrap();
    assert!(
        response.status().is_success(),
        "{}",
        response.text().await.unwrap()
    );
    let unfinished = app.consent().await;
    let start = json!({"seq": 0, "events": [{"type": "start", "step": 0, "t_ms": 0}]});
    assert_eq!(
        app.post_events_json(&unfinished, start).await.status(),
        StatusCode::OK
    );
    (app, excluded, unfinished.id)
}

/// `GET path` with the admin token.
async fn admin_get(app: &TestApp, path: &str) -> reqwest::Response {
    app.admin(Method::GET, path).send().await.unwrap()
}

async fn analysis_json(app: &TestApp, query: &str) -> Value {
    let response = admin_get(app, &format!("/admin/analysis?format=json&{query}")).await;
    assert_eq!(response.status(), StatusCode::OK);
    response.json().await.unwrap()
}

/// Mean, sample variance and n, computed here from the CSV's cells.
fn moments(values: &[f64]) -> (f64, f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (mean, var, n)
}

fn close(got: &Value, expected: f64, what: &str) {
    let got = got
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: not a number: {got}"));
    assert!(
        (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
        "{what}: {got} != {expected}"
    );
}

#[tokio::test]
async fn the_tables_equal_a_computation_from_the_exported_csv() {
    let (app, excluded, unfinished) = filled_study().await;
    let measures = app.export("/admin/export/measures.csv").await;
    let report = analysis_json(&app, "").await;

    // What was left out, and why, is stated.
    let left_out: HashMap<String, String> = report["left_out"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            (
                l["session_id"].as_str().unwrap().to_owned(),
                l["reason"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    assert_eq!(left_out.len(), 2);
    assert!(left_out[&excluded].contains("played twice"));
    assert!(left_out[&unfinished].contains("did not finish training"));

    // The sessions in the comparisons, from the CSV: not excluded, and past training.
    let (c_id, c_cond, c_excl, c_stage) = (
        measures.column("session_id"),
        measures.column("condition"),
        measures.column("excluded"),
        measures.column("stage"),
    );
    let included: Vec<&Vec<String>> = measures
        .rows
        .iter()
        .filter(|r| r[c_excl] == "false" && !["consented", "training"].contains(&r[c_stage].as_str()))
        .collect();
    assert_eq!(included.len(), 23);
    assert!(
        included
            .iter()
            .all(|r| r[c_id] != excluded && r[c_id] != unfinished)
    );
    for group in report["groups"].as_array().unwrap() {
        let condition = group["condition"].as_str().unwrap();
        let n = included.iter().filter(|r| r[c_cond] == condition).count();
        assert_eq!(group["included"], n, "n of {condition}");
    }

    let tables = report["tables"].as_array().unwrap();
    assert_eq!(tables.len(), 3, "the source's three tables");
    let mut checked = 0;
    for table in tables {
        let (a, b) = (table["a"].as_str().unwrap(), table["b"].as_str().unwrap());
        for row in table["rows"].as_array().unwrap() {
            let measure = row["measure"].as_str().unwrap();
            let column = measures.column(measure);
            let values = |condition: &str| -> Vec<f64> {
                included
                    .iter()
                    .filter(|r| r[c_cond] == condition && !r[column].is_empty())
                    .map(|r| r[column].parse::<f64>().unwrap())
                    .collect()
            };
            let (xa, xb) = (values(a), values(b));
            assert_eq!(row["n_a"], xa.len(), "{measure}");
            assert_eq!(row["n_b"], xb.len(), "{measure}");
            let c = &row["comparison"];
            let ((ma, va, na), (mb, vb, nb)) = (moments(&xa), moments(&xb));
            if va + vb == 0.0 {
                continue; // no spread in either group: t is undefined
            }
            let df = na + nb - 2.0;
            let pooled = ((na - 1.0) * va + (nb - 1.0) * vb) / df;
            let t = (mb - ma) / (pooled * (1.0 / na + 1.0 / nb)).sqrt();
            let dist = StudentsT::new(0.0, 1.0, df).unwrap();
            let p = if row["hypothesis"] == "less" {
                dist.cdf(t)
            } else {
                1.0 - dist.cdf(t)
            };
            close(&c["a"]["mean"], ma, "mean A");
            close(&c["b"]["mean"], mb, "mean B");
            close(&c["t"], t, &format!("t of {measure}"));
            close(&c["df"], df, "df");
            close(&c["p"], p, &format!("p of {measure}"));
            close(&c["cohens_d"], (mb - ma) / pooled.sqrt(), "d");
            close(
                &row["rank"]["u"],
                mann_whitney_u(&xa, &xb),
                &format!("U of {measure}"),
            );
            let rank_p = row["rank"]["p"].as_f64().unwrap();
            let permutation_p = row["permutation"]["p"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&rank_p) && (0.0..=1.0).contains(&permutation_p));
            if ma != 0.0 {
                close(&c["pct_change"], 100.0 * (mb - ma) / ma, "chg");
            }
            checked += 1;
        }
    }
    assert!(checked >= 10, "only {checked} rows were comparable");

    // The same numbers as CSV, and from `sophie analyze` on the same file.
    let text = admin_get(&app, "/admin/analysis?format=csv")
        .await
        .text()
        .await
        .unwrap();
    let csv = Csv::parse(&text);
    let first = &tables[0]["rows"][0];
    let row = csv.rows_where("measure", first["measure"].as_str().unwrap());
    close(
        &json!(row[0]["t"].parse::<f64>().unwrap()),
        first["comparison"]["t"].as_f64().unwrap(),
        "csv t",
    );
    the_later_columns_follow_from_the_csv(&csv);
    // The permutation test's splits are seeded: the same data, the same CSV.
    let again = admin_get(&app, "/admin/analysis?format=csv")
        .await
        .text()
        .await
        .unwrap();
    assert_eq!(text, again, "the analysis is repeatable");
}

/// Mann–Whitney U of B: pairs with b > a, ties counting half.
fn mann_whitney_u(a: &[f64], b: &[f64]) -> f64 {
    b.iter()
        .map(|&y| {
            a.iter()
                .map(|&x| match y.partial_cmp(&x) {
                    Some(std::cmp::Ordering::Greater) => 1.0,
                    Some(std::cmp::Ordering::Equal) => 0.5,
                    _ => 0.0,
                })
                .sum::<f64>()
        })
        .sum()
}

/// Holm's step-down adjustment, in the order given.
fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut out = vec![0.0; m];
    let mut running = 0.0f64;
    for (k, &i) in order.iter().enumerate() {
        running = running.max(((m - k) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

/// Benjamini–Hochberg's step-up adjustment, in the order given.
fn benjamini_hochberg(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut out = vec![0.0; m];
    let mut running = 1.0f64;
    for (k, &i) in order.iter().enumerate().rev() {
        running = running.min(p[i] * m as f64 / (k + 1) as f64);
        out[i] = running;
    }
    out
}

fn cell(row: &HashMap<String, String>, column: &str) -> Option<f64> {
    let text = &row[column];
    (!text.is_empty()).then(|| {
        text.parse::<f64>()
            .unwrap_or_else(|e| panic!("{column} `{text}`: {e}"))
    })
}

/// The columns after the source's: appended in place, in [0, 1] where they
/// are p's, and the adjustments those of the table's `p` column.
fn the_later_columns_follow_from_the_csv(csv: &Csv) {
    let source = "kind,a,b,measure,hypothesis,n_a,n_b,mean_a,mean_b,pct_change,t,df,p,welch_p,\
                  cohens_d,ci_low,ci_high,welch_df";
    let later =
        "u,rank_p,rank_exact,permutation_p,permutation_exact,p_holm,p_bh,d_ci_low,d_ci_high,statement";
    assert_eq!(csv.header.join(","), format!("{source},{later}"));

    let rows: Vec<HashMap<String, String>> = csv
        .rows
        .iter()
        .map(|r| csv.header.iter().cloned().zip(r.iter().cloned()).collect())
        .collect();
    let mut families: Vec<(String, String, String)> = Vec::new();
    for row in &rows {
        let key = (row["kind"].clone(), row["a"].clone(), row["b"].clone());
        if !families.contains(&key) {
            families.push(key);
        }
        for column in ["rank_p", "permutation_p", "p_holm", "p_bh"] {
            if let Some(p) = cell(row, column) {
                assert!((0.0..=1.0).contains(&p), "{column} {p} of {}", row["measure"]);
            }
        }
        for column in ["rank_exact", "permutation_exact"] {
            assert!(["", "true", "false"].contains(&row[column].as_str()), "{column}");
        }
        let n = |column: &str| row[column].parse::<f64>().unwrap();
        if let Some(u) = cell(row, "u") {
            assert!(
                (0.0..=n("n_a") * n("n_b")).contains(&u),
                "U of {}",
                row["measure"]
            );
        }
        if let (Some(d), Some(low), Some(high)) = (
            cell(row, "cohens_d"),
            cell(row, "d_ci_low"),
            cell(row, "d_ci_high"),
        ) {
            assert!(low <= d && d <= high, "d {d} outside [{low}, {high}]");
        }
        // A row outside the family (no p) has no adjusted p.
        if cell(row, "p").is_none() {
            assert!(row["p_holm"].is_empty() && row["p_bh"].is_empty());
        }
        match row["kind"].as_str() {
            "measure" => assert_eq!(row["statement"], "", "{}", row["measure"]),
            _ => {
                let item: usize = row["measure"][1..].parse().unwrap();
                let survey = sophie_server::config::default_survey();
                assert_eq!(row["statement"], survey[item - 1].text, "q{item}");
            }
        }
    }
    // Each table (and each survey table's items) is one family.
    let mut adjusted = 0;
    for (kind, a, b) in &families {
        let family: Vec<&HashMap<String, String>> = rows
            .iter()
            .filter(|r| &r["kind"] == kind && &r["a"] == a && &r["b"] == b)
            .filter(|r| cell(r, "p").is_some())
            .collect();
        let p: Vec<f64> = family.iter().map(|r| cell(r, "p").unwrap()).collect();
        for (i, (h, bh)) in holm(&p).into_iter().zip(benjamini_hochberg(&p)).enumerate() {
            let what = format!("{kind} {b} vs {a}: {}", family[i]["measure"]);
            close(
                &json!(cell(family[i], "p_holm").unwrap()),
                h,
                &format!("Holm p of {what}"),
            );
            close(
                &json!(cell(family[i], "p_bh").unwrap()),
                bh,
                &format!("BH p of {what}"),
            );
            adjusted += 1;
        }
    }
    assert!(adjusted >= 10, "only {adjusted} adjusted p's");
    assert!(
        rows.iter().any(|r| r["kind"] == "survey"),
        "the bots answer the survey"
    );
}

#[tokio::test]
async fn a_chosen_pair_is_compared_on_every_measure_and_unfinished_sessions_can_be_counted() {
    let (app, _, unfinished) = filled_study().await;
    let pair = analysis_json(&app, "a=baseline&b=undo").await;
    let tables = pair["tables"].as_array().unwrap();
    assert_eq!(tables.len(), 1);
    assert!(tables[0]["rows"].as_array().unwrap().len() >= 10);
    let all = analysis_json(&app, "include_unfinished=true").await;
    assert!(
        all["left_out"]
            .as_array()
            .unwrap()
            .iter()
            .all(|l| l["session_id"] != unfinished.as_str())
    );
    for bad in [
        "a=baseline",
        "a=baseline&b=baseline",
        "a=moon&b=undo",
        "format=xls",
    ] {
        let response = admin_get(&app, &format!("/admin/analysis?{bad}")).await;
        assert_eq!(response.status(), StatusCode::UNPROCESSABLE_ENTITY, "{bad}");
        let body: Value = response.json().await.unwrap();
        assert!(
            body["error"].is_string() && body["message"].is_string(),
            "{bad}: {body}"
        );
    }
    let response = app.request(Method::GET, "/admin/analysis").send().await.unwrap();
    assert_eq!(response.status(), StatusCode::UNAUTHORIZED);
}

fn svg_elements(doc: &roxmltree::Document, tag: &str, fill: &str) -> usize {
    doc.descendants()
        .filter(|n| n.has_tag_name(tag) && n.attribute("fill").is_some_and(|f| f.eq_ignore_ascii_case(fill)))
        .count()
}

#[tokio::test]
async fn the_figures_are_svg_with_a_bar_per_condition_and_a_mark_per_participant() {
    let (app, _, _) = filled_study().await;
    let report = analysis_json(&app, "").await;
    let participants = report["findings"]["participants"].as_array().unwrap();
    let page = admin_get(&app, "/admin/analysis").await;
    assert_eq!(page.status(), StatusCode::OK);
    let html = page.text().await.unwrap();
    assert!(html.contains("/admin/analysis/figures/measure-trials.svg"));
    // The survey's items stand beside their wording.
    let q1 = &sophie_server::config::default_survey()[0].text;
    assert!(
        html.contains(&format!("<td>q1</td><td>{q1}</td>")),
        "q1's statement"
    );

    let figure = |name: &str| {
        let name = name.to_owned();
        let app = &app;
        async move {
            let response = admin_get(app, &format!("/admin/analysis/figures/{name}.svg")).await;
            assert_eq!(response.status(), StatusCode::OK, "{name}");
            assert_eq!(response.headers()["content-type"], "image/svg+xml");
            response.text().await.unwrap()
        }
    };
    let bars = figure("measure-trials").await;
    let doc = roxmltree::Document::parse(&bars).expect("valid SVG");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let conditions = report["groups"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|g| g["included"].as_u64() > Some(0))
        .count();
    assert_eq!(svg_elements(&doc, "rect", &fill_of(BAR)), conditions);

    let marks = figure("participants-rewards_per_action").await;
    let doc = roxmltree::Document::parse(&marks).expect("valid SVG");
    let defined = participants
        .iter()
        .filter(|p| p["rewards_per_action_by_quarter"][0].is_number())
        .count();
    assert_eq!(svg_elements(&doc, "circle", &fill_of(MARK)), participants.len());
    assert!(defined > 0);

    let histogram = figure("first-quarter-rewards").await;
    roxmltree::Document::parse(&histogram).expect("valid SVG");
    let missing = admin_get(&app, "/admin/analysis/figures/nothing.svg").await;
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn the_analysis_ignores_query_parameters_it_does_not_know() {
    let app = spawn_app().await;
    let response = admin_get(&app, "/admin/analysis?format=json&colour=blue&a=&b=").await;
    assert_eq!(response.status(), StatusCode::OK);
    let report: Value = response.json().await.unwrap();
    assert!(report.is_object());
}

/// The analysis as served: HTML, JSON and CSV, and one figure, as text.
async fn served(app: &TestApp) -> [String; 4] {
    let mut out: [String; 4] = Default::default();
    for (i, path) in [
        "/admin/analysis",
        "/admin/analysis?format=json",
        "/admin/analysis?format=csv",
        "/admin/analysis/figures/participants-rewards_per_action.svg",
    ]
    .into_iter()
    .enumerate()
    {
        let response = admin_get(app, path).await;
        assert_eq!(response.status(), StatusCode::OK, "{path}");
        out[i] = response.text().await.unwrap();
    }
    out
}

/// The JSON and the CSV of the analysis computed here from the stored data,
/// without the server's cache: the same computation as the server's, on
/// the same rows. The JSON's annotations are the served ones.
async fn uncached(app: &TestApp, served_json: &str) -> (String, String) {
    let (sessions, surveys) = sophie_server::service::analysis::load(&app.store, false)
        .await
        .expect("the study loads");
    let study = sophie_server::config::StudyConfig::default();
    let statements: Vec<String> = study.survey.iter().map(|item| item.text.clone()).collect();
    let request = study::analysis::Request {
        pair: None,
        include_unfinished: false,
        conditions: study.conditions.clone(),
        directions: Vec::new(),
        resamples: study::analysis::DEFAULT_RESAMPLES,
        survey_directions: Vec::new(),
    };
    let report = study::analysis::report(&sessions, &surveys, &statements, &request);
    let served: Value = serde_json::from_str(served_json).unwrap();
    let mut json = serde_json::to_value(&report).unwrap();
    json["annotations"] = served["annotations"].clone();
    let csv = study::render::report_csv(&report).unwrap();
    (serde_json::to_string(&json).unwrap(), csv)
}

/// The analysis as served now, differing from `before` where `changes`
/// says (HTML, JSON, CSV, the figure) and the same elsewhere; its JSON and
/// CSV are those of a computation without the cache. (Compared with
/// `assert!`: the bodies are too long to print.)
async fn changed(app: &TestApp, before: &[String; 4], what: &str, changes: [bool; 4]) -> [String; 4] {
    let now = served(app).await;
    for (i, format) in ["HTML", "JSON", "CSV", "figure"].into_iter().enumerate() {
        if changes[i] {
            assert!(now[i] != before[i], "{what}: the {format} did not change");
        } else {
            assert!(now[i] == before[i], "{what}: the {format} changed");
        }
    }
    let (json, csv) = uncached(app, &now[1]).await;
    assert!(
        now[1] == json,
        "{what}: the JSON is not that of the data as stored"
    );
    assert!(now[2] == csv, "{what}: the CSV is not that of the data as stored");
    assert!(served(app).await == now, "{what}: asked again, other bytes");
    now
}

/// The analysis is computed once per version of the stored data (issue 16):
/// asked twice, the same bytes in every format, equal to a computation
/// without the cache; after each change of the data, through the admin API
/// or a participant's, the figures of the data as it is now; and back to
/// the same data, the same bytes as before.
#[tokio::test]
async fn the_analysis_is_the_same_until_the_data_changes_and_follows_every_change() {
    let (app, excluded, unfinished) = filled_study().await;
    let first = served(&app).await;
    assert!(served(&app).await == first, "asked twice, other bytes");
    let (json, csv) = uncached(&app, &first[1]).await;
    assert!(first[1] == json, "the cached JSON is not the uncached one");
    assert!(first[2] == csv, "the cached CSV is not the uncached one");

    // Other requests are other analyses, also when this one is cached.
    let all = analysis_json(&app, "include_unfinished=true").await;
    assert!(
        all["left_out"]
            .as_array()
            .unwrap()
            .iter()
            .all(|l| l["session_id"] != unfinished.as_str())
    );
    let pair = analysis_json(&app, "a=baseline&b=undo").await;
    assert_eq!(pair["tables"].as_array().unwrap().len(), 1);

    // An exclusion, through the admin API.
    let report: Value = serde_json::from_str(&first[1]).unwrap();
    let included = report["findings"]["participants"][0]["session_id"]
        .as_str()
        .unwrap()
        .to_owned();
    let exclude = app
        .admin(Method::POST, &format!("/admin/sessions/{included}/exclude"))
        .json(&json!({"reason": "tested the game"}))
        .send()
        .await
        .unwrap();
    assert!(exclude.status().is_success());
    let without = changed(&app, &first, "an exclusion", [true; 4]).await;
    assert!(without[1].contains("excluded: tested the game"));

    // Included again: the data as it was, the figures as they were.
    let include = app
        .admin(Method::DELETE, &format!("/admin/sessions/{included}/exclude"))
        .send()
        .await
        .unwrap();
    assert!(include.status().is_success());
    assert!(served(&app).await == first, "the same data, other bytes");

    // Another reason for an exclusion is another analysis too.
    let again = app
        .admin(Method::POST, &format!("/admin/sessions/{excluded}/exclude"))
        .json(&json!({"reason": "played twice, really"}))
        .send()
        .await
        .unwrap();
    assert!(again.status().is_success());
    // (The CSV and the figures do not show the reasons.)
    let reason = changed(&app, &first, "another reason", [true, true, false, false]).await;

    // A participant's whole session, then their questionnaire.
    let session = app.consent().await;
    let log = shared::simulate::play(session.world(), &short_plan(&session));
    app.send_log(&session, &log, 64).await;
    let played = changed(&app, &reason, "a new session", [true; 4]).await;
    app.submit_survey(&session, 3, "").await;
    let surveyed = changed(&app, &played, "a questionnaire", [true, true, true, false]).await;

    let answered = |json: &str| -> u64 {
        let report: Value = serde_json::from_str(json).unwrap();
        report["survey"]["items"][0]["by_condition"]
            .as_array()
            .unwrap()
            .iter()
            .map(|pair| pair[1]["n"].as_u64().unwrap())
            .sum()
    };
    assert_eq!(answered(&surveyed[1]), answered(&played[1]) + 1);
}
