//! Planning a study before it runs, as a researcher does it from the
//! command line: `sophie power`, teacher files, `sophie simulate
//! --compare-source`, and the same results on any number of threads.

use serde_json::Value;

use crate::tools::{run, sophie};

/// `sophie <args>` must fail, with stderr naming `expected`.
fn refused(args: &[&str], expected: &str) {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "sophie {args:?} succeeded");
    assert!(stderr.contains(expected), "sophie {args:?}: {stderr}");
    assert!(out.stdout.is_empty(), "nothing on stdout: {args:?}");
}

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&sophie(args)).unwrap()
}

/// `--from-source` for the source's own t, with the noncentral t's n
/// computed once with SciPy (`1 - nct.cdf(t.ppf(0.95, 2n-2), 2n-2,
/// d*sqrt(n/2))`, the first n whose power reaches 0.8).
struct FromSource {
    reference: &'static str,
    t: f64,
    df: f64,
    /// The source's group sizes (printed, or the equal split of df + 2).
    n: (u64, u64),
    split_assumed: bool,
    printed: &'static str,
    smallest_n: u64,
}

/// Table 5.1 prints t(96) = −3.76 for F: the split of 98 assumed equal, d
/// = 3.76·sqrt(2/49) = 0.75963, power 0.79776 at 22 and 0.81360 at 23.
/// Table 3.1 prints t(18) = 2.48 of A − B for trials with 10 and 10: d =
/// 2.48·sqrt(2/10) = 1.10909, power 0.77043 at 10 and 0.80693 at 11.
/// Table 4.1 prints t(51) = −2.22 for guidance at low uncertainty: 53 split
/// 26/27, d = 0.60999, power 0.79005 at 33 and 0.80074 at 34.
const FROM_SOURCE: [FromSource; 3] = [
    FromSource {
        reference: "5.1.F",
        t: -3.76,
        df: 96.0,
        n: (49, 49),
        split_assumed: true,
        printed: "t(96) = \u{2212}3.76",
        smallest_n: 23,
    },
    FromSource {
        reference: "3.1.trials",
        t: -2.48,
        df: 18.0,
        n: (10, 10),
        split_assumed: false,
        printed: "t(18) = 2.48",
        smallest_n: 11,
    },
    FromSource {
        reference: "4.1.pct_guidance_low",
        t: -2.22,
        df: 51.0,
        n: (26, 27),
        split_assumed: true,
        printed: "t(51) = \u{2212}2.22",
        smallest_n: 34,
    },
];

#[test]
fn from_source_gives_the_n_the_source_t_implies() {
    for case in FROM_SOURCE {
        let doc = json(&["power", "--from-source", case.reference, "--format", "json"]);
        let effect = &doc["effect_size"];
        let what = case.reference;
        assert_eq!(effect["from"], "source", "{what}");
        assert_eq!(effect["source_t"], case.t, "{what}");
        assert_eq!(effect["source_df"], case.df, "{what}");
        assert_eq!(
            (effect["n_a"].as_u64(), effect["n_b"].as_u64()),
            (Some(case.n.0), Some(case.n.1)),
            "{what}"
        );
        assert_eq!(effect["split_assumed"], case.split_assumed, "{what}");
        let d = case.t.abs() * (1.0 / case.n.0 as f64 + 1.0 / case.n.1 as f64).sqrt();
        assert!(
            (effect["d"].as_f64().unwrap() - d).abs() < 1e-12,
            "{what}: {effect}"
        );
        assert!(
            effect["source_printed"]
                .as_str()
                .unwrap()
                .starts_with(case.printed),
            "{what}: {effect}"
        );
        assert_eq!(doc["smallest_n"]["analytic"], case.smallest_n, "{what}");
        let text = sophie(&["power", "--from-source", case.reference]);
        assert!(text.contains(case.printed), "{what}: {text}");
        assert_eq!(text.contains("ASSUMED"), case.split_assumed, "{what}: {text}");
        assert!(
            text.contains(&format!("analytic (noncentral t):    {}", case.smallest_n)),
            "{what}: {text}"
        );
    }
    let doc = json(&["power", "--from-source", "5.1.F", "--format", "json"]);
    assert_eq!(doc["comparison"]["a"], "baseline");
    assert_eq!(doc["comparison"]["b"], "undo");
    assert_eq!(doc["comparison"]["measure"], "failures");
    let at_15 = doc["curve"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["n"] == 15)
        .unwrap();
    // SciPy, the same expression at n = 15.
    let expected = 0.649_813_356_193_312_6;
    assert!(
        (at_15["analytic_power"].as_f64().unwrap() - expected).abs() < 1e-6,
        "{at_15}"
    );
    assert!(at_15["power"].is_null(), "no simulation with --from-source");
}

#[test]
fn the_power_curve_is_a_table_csv_and_an_svg() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("power.svg");
    let args = [
        "power",
        "--comparison",
        "3.1.states",
        "--n",
        "4,8",
        "--studies",
        "40",
        "--format",
        "csv",
        "--svg",
        svg.to_str().unwrap(),
    ];
    let csv = sophie(&args);
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("n,studies,significant,untestable,power,ci_low,ci_high,analytic_power")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2);
    for row in &rows {
        let (studies, significant): (u64, u64) = (row[1].parse().unwrap(), row[2].parse().unwrap());
        assert_eq!(studies, 40);
        let power: f64 = row[4].parse().unwrap();
        assert!((power - significant as f64 / 40.0).abs() < 1e-12);
        let (low, high): (f64, f64) = (row[5].parse().unwrap(), row[6].parse().unwrap());
        assert!(low <= power && power <= high);
    }
    let figure = std::fs::read_to_string(&svg).unwrap();
    assert!(figure.starts_with("<svg"), "{figure}");
    assert!(figure.contains("participants per group"));
    let text = sophie(&[
        "power",
        "--comparison",
        "3.1.states",
        "--n",
        "4,8",
        "--studies",
        "40",
    ]);
    assert!(text.contains("guidance (B) vs baseline (A)"), "{text}");
    assert!(text.contains("Smallest n per group for power 0.8"), "{text}");
}

#[test]
fn results_are_the_same_on_one_thread_and_on_two() {
    let power = |threads| {
        sophie(&[
            "power",
            "--a",
            "baseline",
            "--b",
            "guidance",
            "--measure",
            "actions",
            "--teacher",
            "noisy",
            "--n",
            "3,6",
            "--studies",
            "30",
            "--format",
            "json",
            "--threads",
            threads,
        ])
    };
    assert_eq!(power("1"), power("2"));
    let simulate = |threads| {
        sophie(&[
            "simulate",
            "--teacher",
            "noisy",
            "--sessions",
            "12",
            "--format",
            "json",
            "--threads",
            threads,
        ])
    };
    assert_eq!(simulate("1"), simulate("2"));
}

#[test]
fn bad_planning_input_is_refused_by_name() {
    refused(&["power", "--comparison", "9.9.F"], "no table \"9.9\"");
    refused(
        &["power", "--comparison", "5.1.score"],
        "table 5.1 has no measure \"score\"",
    );
    refused(&["power", "--from-source", "5.1"], "is not TABLE.MEASURE");
    refused(
        &["power", "--comparison", "3.1.trials", "--n", "1:10"],
        "1 is below 2",
    );
    refused(
        &["power", "--comparison", "3.1.trials", "--studies", "0"],
        "--studies must be at least 1",
    );
    refused(
        &["power", "--a", "baseline", "--b", "undo", "--measure", "speed"],
        "\"speed\" is not a measure",
    );
    refused(
        &["power", "--comparison", "3.1.trials", "--alpha", "1.5"],
        "--alpha 1.5",
    );
    let dir = tempfile::tempdir().unwrap();
    let teacher = dir.path().join("odd.toml");
    std::fs::write(
        &teacher,
        "name = \"odd\"\n[teacher]\nfeedback_rate = 1.5\naccuracy = 1\npositive_bias = 0\nreward_size = 1\n\
         delay_ms = 0\nguidance_rate = 0\nguidance_accuracy = 1\nobject_reward_rate = 0\n",
    )
    .unwrap();
    let path = teacher.to_str().unwrap();
    refused(
        &["power", "--comparison", "3.1.trials", "--teacher", path],
        "feedback_rate",
    );
    refused(&["simulate", "--teacher", path], "feedback_rate");
}

/// A teacher file whose parameters are distributions: every participant
/// draws its own, and a run is repeatable.
#[test]
fn a_population_file_teaches_and_repeats() {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../teachers/people.toml");
    let args = [
        "simulate",
        "--teacher",
        file,
        "--conditions",
        "baseline,guidance",
        "--sessions",
        "8",
        "--format",
        "json",
    ];
    let doc = json(&args);
    assert_eq!(doc["teacher"], "people");
    assert_eq!(doc["sessions"].as_array().unwrap().len(), 16);
    assert_eq!(sophie(&args), sophie(&args));
}

#[test]
fn compare_source_sets_the_source_beside_the_simulation() {
    let doc = json(&[
        "simulate",
        "--compare-source",
        "--sessions",
        "15",
        "--format",
        "json",
    ]);
    let tables = doc["tables"].as_array().unwrap();
    let ids: Vec<&str> = tables.iter().map(|t| t["table"].as_str().unwrap()).collect();
    assert_eq!(ids, ["3.1", "3.2", "4.1", "5.1"]);
    let kitchens: Vec<&str> = tables.iter().map(|t| t["variant"].as_str().unwrap()).collect();
    assert_eq!(
        kitchens,
        ["online", "lab", "online", "online"],
        "each table in its study's kitchen"
    );
    let teachers: Vec<&str> = tables.iter().map(|t| t["teacher"].as_str().unwrap()).collect();
    assert_eq!(teachers, ["expert", "people", "people", "people"]);
    let guidance = &tables[0];
    assert_eq!(
        (guidance["a"].as_str(), guidance["b"].as_str()),
        (Some("baseline"), Some("guidance"))
    );
    let first = &guidance["rows"][0]["source"];
    assert_eq!(
        (first["mean_a"].as_f64(), first["mean_b"].as_f64()),
        (Some(6.4), Some(4.5))
    );
    assert_eq!(
        (first["printed_t"].as_f64(), first["t"].as_f64()),
        (Some(2.48), Some(-2.48))
    );
    assert_eq!(first["printed_p"], ".01");
    for row in guidance["rows"].as_array().unwrap() {
        let source = &row["source"];
        let (a, b) = (
            source["mean_a"].as_f64().unwrap(),
            source["mean_b"].as_f64().unwrap(),
        );
        let change = source["pct_change"].as_f64().unwrap();
        assert!((change - 100.0 * (b - a) / a).abs() < 1e-9, "{row}");
        assert_eq!(row["simulated"]["n_a"], 15);
        assert!(row["simulated"]["comparison"]["t"].is_number(), "{row}");
    }
    assert_eq!(doc["first_study"]["simulated"]["players"], 15);
    let text = sophie(&[
        "simulate",
        "--compare-source",
        "--sessions",
        "10",
        "--conditions",
        "baseline,undo",
    ]);
    assert!(text.contains("Table 5.1"), "{text}");
    assert!(text.contains("ASSUMED"), "5.1 prints only df: {text}");
    assert!(
        !text.contains("Table 3.1"),
        "only tables whose conditions were simulated: {text}"
    );
    assert!(text.contains("The first study"), "{text}");
    refused(
        &["simulate", "--compare-source", "--conditions", "baseline"],
        "none of the source's tables",
    );
}

/// Without --sessions, each table is set beside the source's own n: 10
/// and 10 expert-taught agents for 3.1, the equal split of df + 2 otherwise.
#[test]
fn compare_source_plays_the_source_s_n() {
    let doc = json(&[
        "simulate",
        "--compare-source",
        "--conditions",
        "baseline,guidance",
        "--format",
        "json",
    ]);
    let sizes: Vec<(u64, u64)> = doc["tables"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["sessions_a"].as_u64().unwrap(),
                t["sessions_b"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(sizes, [(10, 10), (14, 14)]);
    assert_eq!(doc["tables"][0]["rows"][0]["simulated"]["n_a"], 10);
    assert_eq!(doc["first_study"]["simulated"]["players"], 18);
    assert_eq!(doc["first_study"]["variant"], "lab");
}

/// The researcher's guide's table of every teacher beside the source is
/// what `simulate --compare-source --format markdown` prints.
#[test]
fn the_guide_s_table_of_teachers_is_the_command_s() {
    let guide = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/researchers-guide.md"
    ))
    .unwrap();
    let (begin, end) = ("<!-- compare-source:begin -->\n", "<!-- compare-source:end -->");
    let start = guide.find(begin).expect("the guide marks the table's start") + begin.len();
    let stop = guide.find(end).expect("the guide marks the table's end");
    let printed = sophie(&["simulate", "--compare-source", "--format", "markdown"]);
    assert!(
        printed.contains("| measure | source | expert | noisy | none | people |"),
        "{printed}"
    );
    assert_eq!(
        &guide[start..stop],
        printed,
        "regenerate the guide's table: sophie simulate --compare-source --format markdown"
    );
}

/// `--source FILE`: a table of one's own, in the documented form; a t
/// signed against its means is refused.
#[test]
fn a_source_file_of_one_s_own_is_read_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mine.toml");
    let table = |printed_t: f64| {
        format!(
            r#"[[table]]
id = "9.1"
title = "A pilot of our own"
a = "baseline"
b = "undo"
variant = "online"
taught_by = "people"
groups = {{ printed = {{ n_a = 6, n_b = 7 }} }}
printed_sign = "b_minus_a"
note = "our pilot"

[[table.row]]
measure = "failures"
hypothesis = "less"
mean_a = 5.0
mean_b = 3.0
printed_change = 40.0
printed_t = {printed_t}
printed_p = ".04"
"#
        )
    };
    std::fs::write(&file, table(-1.9)).unwrap();
    let path = file.to_str().unwrap();
    let doc = json(&[
        "simulate",
        "--compare-source",
        "--source",
        path,
        "--conditions",
        "baseline,undo",
        "--format",
        "json",
    ]);
    let mine = &doc["tables"][0];
    assert_eq!(mine["table"], "9.1");
    assert_eq!(
        (mine["sessions_a"].as_u64(), mine["sessions_b"].as_u64()),
        (Some(6), Some(7))
    );
    assert_eq!(mine["rows"][0]["source"]["t"], -1.9);
    let power = json(&[
        "power",
        "--from-source",
        "9.1.F",
        "--source",
        path,
        "--format",
        "json",
    ]);
    assert_eq!(power["effect_size"]["split_assumed"], false);
    std::fs::write(&file, table(1.9)).unwrap();
    refused(&["simulate", "--compare-source", "--source", path], "other sign");
}
