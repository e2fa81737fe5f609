//! The analysis's outputs for fixed simulated sessions, byte for byte as
//! they were recorded before the statistics, the analysis and its rendering
//! moved out of `shared` and the server into this crate (`recorded/`): the
//! source's tables and a pair as text, CSV and JSON, and three figures. A
//! change that moves a figure of the analysis shows here; re-record on
//! purpose with `SOPHIE_RECORD=1 cargo test -p sophie-study --test recorded`.

use std::path::Path;

use shared::simulate::{Plan, Teacher, play};
use shared::{Condition, Variant, World, measures};
use study::analysis::{Request, SessionInput, SurveyInput, report};
use study::stats::Summary;
use study::{plots, render};

/// Twelve simulated sessions per condition (the noisy preset, seeds 0..12;
/// the last of each excluded, the tenth never finished), by a fixed id.
fn sessions() -> Vec<SessionInput> {
    let world = World::get(Variant::Online);
    let mut out = Vec::new();
    for condition in Condition::ALL {
        for seed in 0..12 {
            let mut plan = Plan::new(condition, Teacher::Noisy, seed);
            plan.stop.max_actions = 300;
            let log = play(world, &plan);
            out.push(SessionInput {
                session_id: format!("{}-{seed:02}", condition.name()),
                condition,
                finished_training: seed != 9,
                exclusion: (seed == 11).then(|| "recorded exclusion".to_owned()),
                measures: measures(world, condition, &log).unwrap(),
            });
        }
    }
    out
}

/// A questionnaire of 18 answers per session, a fixed function of its place.
fn surveys() -> Vec<SurveyInput> {
    let mut out = Vec::new();
    for (c, condition) in Condition::ALL.into_iter().enumerate() {
        for seed in 0..12_usize {
            out.push(SurveyInput {
                session_id: format!("{}-{seed:02}", condition.name()),
                condition,
                answers: (0..18)
                    .map(|i| ((seed * 5 + i * 3 + c * 2) % 7 + 1) as u8)
                    .collect(),
            });
        }
    }
    out
}

fn request(pair: Option<(Condition, Condition)>) -> Request {
    Request {
        pair,
        include_unfinished: false,
        conditions: Condition::ALL.to_vec(),
        directions: Vec::new(),
        resamples: 2000,
        survey_directions: Vec::new(),
    }
}

/// Each output by its file name: the source's tables and a pair, as text,
/// CSV and JSON, and the figures of the report's groups.
fn outputs() -> Vec<(String, String)> {
    let sessions = sessions();
    let surveys = surveys();
    let statements: Vec<String> = (1..=18).map(|i| format!("Statement {i}")).collect();
    let mut out = Vec::new();
    for (name, pair) in [
        ("tables", None),
        ("pair", Some((Condition::Baseline, Condition::Undo))),
    ] {
        let report = report(&sessions, &surveys, &statements, &request(pair));
        out.push((format!("{name}.txt"), render::report_text(&report)));
        out.push((format!("{name}.csv"), render::report_csv(&report).unwrap()));
        out.push((
            format!("{name}.json"),
            serde_json::to_string_pretty(&report).unwrap(),
        ));
    }
    let report = report(&sessions, &surveys, &statements, &request(None));
    let states: Vec<(Condition, Summary)> = Condition::ALL
        .into_iter()
        .filter_map(|c| {
            let values: Vec<f64> = sessions
                .iter()
                .filter(|s| s.condition == c)
                .map(|s| f64::from(s.measures.states))
                .collect();
            Summary::of(&values).map(|s| (c, s))
        })
        .collect();
    let points: Vec<(Condition, f64)> = sessions
        .iter()
        .map(|s| (s.condition, f64::from(s.measures.actions)))
        .collect();
    out.push((
        "states.svg".to_owned(),
        plots::bar_chart("States by condition", &states),
    ));
    out.push((
        "actions.svg".to_owned(),
        plots::participant_marks("Actions, one mark per participant", &Condition::ALL, &points),
    ));
    out.push((
        "rewards.svg".to_owned(),
        plots::reward_histogram("Rewards", &report.findings.overall.first_quarter_histogram),
    ));
    out
}

#[test]
fn the_analysis_renders_as_recorded() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/recorded");
    let record = std::env::var_os("SOPHIE_RECORD").is_some();
    let outputs = outputs();
    assert_eq!(outputs.len(), 9);
    for (name, text) in outputs {
        let path = dir.join(&name);
        if record {
            std::fs::write(&path, &text).unwrap();
            continue;
        }
        let recorded = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(text == recorded, "{name} differs from {}", path.display());
    }
}
