//! The source's figures beside a simulated study's, row by row: as text,
//! CSV records and JSON, for `sophie simulate --compare-source`.

use std::fmt::Write;

use serde::Serialize;
use serde_json::json;
use shared::Variant;
use study::analysis::Row;
use study::source::SourceTable;
use study::source::{FIRST_STUDY, SourceFigures, SourceRow, TeachingFigures, printed_number};

use study::render::num;

/// A simulated set beside one of the source's tables: the table's kitchen
/// and teachers, and its n, unless the arguments say otherwise.
pub struct Beside<'a> {
    pub table: &'a SourceTable,
    pub variant: Variant,
    pub teacher: String,
    pub sessions_a: u64,
    pub sessions_b: u64,
    pub rows: Vec<Row>,
}

impl Beside<'_> {
    /// "expert teacher, online kitchen, 10/10 sessions (the source's n)".
    pub fn what_was_run(&self, seed: u64, own_n: bool) -> String {
        format!(
            "{} teacher, {} kitchen, {}/{} sessions{}, seeds from {seed}",
            self.teacher,
            self.variant,
            self.sessions_a,
            self.sessions_b,
            if own_n { " (the source's n)" } else { "" }
        )
    }
}

fn change(pct: Option<f64>) -> String {
    pct.map_or("n/a".to_owned(), |p| format!("{p:+.0}%"))
}

/// The source row, its figures and the simulated row of each measure of
/// the set's table.
fn paired<'a>(set: &'a Beside<'_>) -> impl Iterator<Item = (&'a SourceRow, SourceFigures, &'a Row)> + 'a {
    set.table.rows.iter().map(|source| {
        let simulated = set
            .rows
            .iter()
            .find(|r| r.measure == source.measure)
            .expect("the simulated table has the source table's rows");
        (source, set.table.figures(source), simulated)
    })
}

/// The source's group sizes, and whether they are printed or assumed.
fn source_n(set: &Beside<'_>) -> String {
    let (n_a, n_b) = set.table.split();
    if set.table.groups.split_assumed() {
        format!(
            "{n_a}/{n_b} (df + 2 = {}, the equal split ASSUMED: the source prints only df)",
            n_a + n_b
        )
    } else {
        format!("{n_a}/{n_b} (printed)")
    }
}

/// One table as aligned text: the source's figures as printed, then the
/// simulation's; `simulated` says what was simulated.
pub fn side_by_side(set: &Beside<'_>, simulated: &str) -> String {
    let table = set.table;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Table {}: {}\n{} (B) vs {} (A), one-tailed; the source: {} kitchen, n A/B {}\nsimulated: {simulated}",
        table.id,
        table.title,
        table.b,
        table.a,
        table.variant,
        source_n(set)
    );
    let _ = writeln!(
        out,
        "{:<36} | {:>9} {:>9} {:>6} {:>14} {:>18} | {:>9} {:>9} {:>6} {:>14} {:>7} {:>9}",
        "Measure",
        "source A",
        "source B",
        "chg",
        "printed t",
        "printed p",
        "sim A",
        "sim B",
        "chg",
        "t(df)",
        "p",
        "n A/B"
    );
    for (row, source, simulated) in paired(set) {
        let label = format!(
            "{} (B {} A)",
            simulated.measure.label(),
            simulated.hypothesis.symbol()
        );
        let source_cells = format!(
            "{:>9} {:>9} {:>6} {:>14} {:>18}",
            row.mean_a,
            row.mean_b,
            change(source.pct_change),
            format!("{}({})", printed_number(row.printed_t), num(source.df, 0)),
            row.printed_p
        );
        let simulated_cells = match &simulated.comparison {
            Some(c) => format!(
                "{:>9} {:>9} {:>6} {:>14} {:>7}",
                num(c.a.mean, 2),
                num(c.b.mean, 2),
                change(c.pct_change),
                format!("{}({})", num(c.t, 2), num(c.df, 0)),
                num(c.p, 4)
            ),
            None => format!("{:>49}", "(fewer than two values in a group)"),
        };
        let _ = writeln!(
            out,
            "{label:<36} | {source_cells} | {simulated_cells} {:>9}",
            format!("{}/{}", simulated.n_a, simulated.n_b)
        );
    }
    let sign = match table.printed_sign {
        study::source::PrintedSign::AMinusB => {
            "printed t is of A \u{2212} B (positive where B is lower); the simulated t is of B \u{2212} A"
        }
        study::source::PrintedSign::BMinusA => "printed t and the simulated t are both of B \u{2212} A",
    };
    let _ = writeln!(out, "({sign}. {})", table.note);
    out
}

/// The header of the CSV form.
pub const CSV_HEADER: [&str; 27] = [
    "table",
    "a",
    "b",
    "measure",
    "hypothesis",
    "source_variant",
    "source_n_a",
    "source_n_b",
    "source_split_assumed",
    "source_mean_a",
    "source_mean_b",
    "source_pct_change",
    "source_printed_t",
    "source_printed_p",
    "source_t",
    "source_df",
    "source_p",
    "variant",
    "teacher",
    "n_a",
    "n_b",
    "mean_a",
    "mean_b",
    "pct_change",
    "t",
    "df",
    "p",
];

fn cell(v: Option<f64>) -> String {
    v.filter(|v| v.is_finite())
        .map(|v| v.to_string())
        .unwrap_or_default()
}

/// The records of one table, each with [`CSV_HEADER`]'s cells.
pub fn csv_records(set: &Beside<'_>) -> Vec<Vec<String>> {
    let table = set.table;
    paired(set)
        .map(|(row, source, simulated)| {
            let c = simulated.comparison.as_ref();
            vec![
                table.id.clone(),
                table.a.to_string(),
                table.b.to_string(),
                simulated.measure.column().to_owned(),
                format!("b {} a", simulated.hypothesis.symbol()),
                table.variant.to_string(),
                source.n_a.to_string(),
                source.n_b.to_string(),
                source.split_assumed.to_string(),
                cell(Some(source.mean_a)),
                cell(Some(source.mean_b)),
                cell(source.pct_change),
                cell(Some(row.printed_t)),
                row.printed_p.clone(),
                cell(Some(source.t)),
                cell(Some(source.df)),
                cell(Some(source.p)),
                set.variant.to_string(),
                set.teacher.clone(),
                simulated.n_a.to_string(),
                simulated.n_b.to_string(),
                cell(c.map(|c| c.a.mean)),
                cell(c.map(|c| c.b.mean)),
                cell(c.and_then(|c| c.pct_change)),
                cell(c.map(|c| c.t)),
                cell(c.map(|c| c.df)),
                cell(c.map(|c| c.p)),
            ]
        })
        .collect()
}

/// One table as JSON: the source table's facts and, per measure, `source`
/// and `simulated`.
pub fn json(set: &Beside<'_>) -> serde_json::Value {
    let table = set.table;
    let rows: Vec<_> = paired(set)
        .map(|(_, source, simulated)| {
            json!({
                "measure": simulated.measure,
                "hypothesis": simulated.hypothesis,
                "source": source,
                "simulated": simulated,
            })
        })
        .collect();
    let (n_a, n_b) = table.split();
    json!({
        "table": table.id,
        "title": table.title,
        "a": table.a,
        "b": table.b,
        "source_variant": table.variant,
        "source_taught_by": table.taught_by,
        "source_n_a": n_a,
        "source_n_b": n_b,
        "source_split_assumed": table.groups.split_assumed(),
        "source_printed_sign": table.printed_sign,
        "source_note": table.note,
        "variant": set.variant,
        "teacher": set.teacher,
        "sessions_a": set.sessions_a,
        "sessions_b": set.sessions_b,
        "rows": rows,
    })
}

/// The first study's teaching figures beside a simulated population's.
#[derive(Debug, Clone, Serialize)]
pub struct FirstStudyBeside {
    pub teacher: String,
    pub variant: Variant,
    pub simulated: TeachingFigures,
}

/// The first study's figures and the simulated ones, line by line.
pub fn first_study_text(first: &FirstStudyBeside) -> String {
    let (s, m) = (FIRST_STUDY, &first.simulated);
    let opt = |v: Option<f64>, d: usize| v.map_or("n/a".to_owned(), |v| num(v, d));
    let quarters = m.rewards_per_action_by_quarter.map(|q| opt(q, 2)).join(" / ");
    let mut out = String::new();
    let _ = writeln!(
        out,
        "The first study (Chapter 2): how {} people taught (lab kitchen, baseline, feedback and object rewards)\nsimulated: {} players, {} teacher, {} kitchen",
        s.players, m.players, first.teacher, first.variant
    );
    let _ = writeln!(out, "{:<58} | {:<22} | simulated", "finding", "source");
    let mut line = |finding: &str, source: String, simulated: String| {
        let _ = writeln!(out, "{finding:<58} | {source:<22} | {simulated}");
    };
    line(
        "rewards per action, mean (sd) across players",
        format!("{} ({})", s.rewards_per_action_mean, s.rewards_per_action_sd),
        format!(
            "{} ({})",
            opt(m.rewards_per_action_mean, 2),
            opt(m.rewards_per_action_sd, 2)
        ),
    );
    line(
        "rewards per action by quarter (rise over the first three)",
        "rises".into(),
        format!("{quarters}; rising for {} of {}", m.players_rising, m.players),
    );
    line(
        "% positive rewards, mean",
        format!("{}", s.pct_positive_mean),
        opt(m.pct_positive_mean, 1),
    );
    line(
        "players mostly positive in the first quarter",
        "most".into(),
        format!("{} of {}", m.players_positive_first_quarter, m.players),
    );
    line(
        "players: object rewards about the last object below 50%",
        format!("{} of {}", s.players_last_object_below_half, s.players),
        format!(
            "{} of {} ({} gave object rewards)",
            m.players_last_object_below_half, m.players, m.players_with_object_rewards
        ),
    );
    line(
        "players rewarding an empty Bowl/Tray on the Shelf",
        format!(
            "{} of {}",
            s.players_rewarding_empty_container_on_shelf, s.players
        ),
        format!(
            "{} of {}",
            m.players_rewarding_empty_container_on_shelf, m.players
        ),
    );
    line(
        "object rewards, first quarter -> last quarter (mean)",
        "fade".into(),
        format!(
            "{} -> {}",
            opt(m.object_rewards_first_quarter_mean, 2),
            opt(m.object_rewards_last_quarter_mean, 2)
        ),
    );
    out
}

/// Each teacher's simulated sets beside every table and the first study,
/// as the Markdown tables of the researcher's guide: one column per teacher,
/// each cell "mean A → mean B (change, t)".
pub fn markdown(by_teacher: &[(Vec<Beside<'_>>, FirstStudyBeside)], seed: u64) -> String {
    let mut out = String::new();
    let Some((first_sets, _)) = by_teacher.first() else {
        return out;
    };
    let teachers: Vec<&str> = by_teacher.iter().map(|(_, f)| f.teacher.as_str()).collect();
    let header = |out: &mut String, first: &str| {
        let _ = writeln!(out, "| {first} | source | {} |", teachers.join(" | "));
        let _ = writeln!(out, "|---|---|{}", "---|".repeat(teachers.len()));
    };
    // "+31", "−30" and "0": the sign always, with the typographic minus.
    let signed = |x: f64, decimals: usize| {
        let text = num(x, decimals);
        match text.strip_prefix('-') {
            Some(rest) => format!("\u{2212}{rest}"),
            None if x > 0.0 && text.chars().any(|c| c != '0' && c != '.') => format!("+{text}"),
            None => text,
        }
    };
    let cell = |a: f64, b: f64, change: Option<f64>, t: f64| {
        let change = change.map_or("n/a".to_owned(), |c| format!("{}%", signed(c, 0)));
        format!("{} → {} ({change}, t {})", num(a, 1), num(b, 1), signed(t, 2))
    };
    for (i, set) in first_sets.iter().enumerate() {
        let table = set.table;
        let (n_a, n_b) = table.split();
        let _ = writeln!(
            out,
            "**Table {}** ({} vs {}; the source: {} kitchen, n {n_a}/{n_b}{}; simulated: the same kitchen and n, seed {seed})\n",
            table.id,
            table.b,
            table.a,
            table.variant,
            if table.groups.split_assumed() {
                ", split assumed"
            } else {
                ""
            },
        );
        header(&mut out, "measure");
        for (row, source) in table.rows.iter().map(|r| (r, table.figures(r))) {
            let mut cells = vec![cell(row.mean_a, row.mean_b, source.pct_change, source.t)];
            for (sets, _) in by_teacher {
                let simulated = sets[i]
                    .rows
                    .iter()
                    .find(|r| r.measure == row.measure)
                    .and_then(|r| r.comparison.as_ref());
                cells.push(
                    simulated.map_or("n/a".to_owned(), |c| cell(c.a.mean, c.b.mean, c.pct_change, c.t)),
                );
            }
            let _ = writeln!(
                out,
                "| {} (B {} A) | {} |",
                row.measure.label(),
                row.hypothesis.symbol(),
                cells.join(" | ")
            );
        }
        out.push('\n');
    }
    let s = FIRST_STUDY;
    let _ = writeln!(
        out,
        "**The first study** ({} players, lab kitchen, baseline; simulated: as many baseline sessions, seed {seed})\n",
        s.players
    );
    header(&mut out, "finding");
    type Finding = (&'static str, String, fn(&TeachingFigures) -> String);
    let findings: [Finding; 7] = [
        (
            "rewards per action, mean (sd)",
            format!("{} ({})", s.rewards_per_action_mean, s.rewards_per_action_sd),
            |m| {
                let opt = |v: Option<f64>| v.map_or("n/a".to_owned(), |v| num(v, 2));
                format!(
                    "{} ({})",
                    opt(m.rewards_per_action_mean),
                    opt(m.rewards_per_action_sd)
                )
            },
        ),
        (
            "rewards per action by quarter",
            "rise over the first three".to_owned(),
            |m| {
                m.rewards_per_action_by_quarter
                    .map(|q| q.map_or("n/a".to_owned(), |q| num(q, 2)))
                    .join(" / ")
            },
        ),
        ("% positive rewards, mean", s.pct_positive_mean.to_string(), |m| {
            m.pct_positive_mean.map_or("n/a".to_owned(), |v| num(v, 1))
        }),
        (
            "players mostly positive in the first quarter",
            "most".to_owned(),
            |m| format!("{} of {}", m.players_positive_first_quarter, m.players),
        ),
        (
            "players: object rewards about the last object below 50%",
            format!("{} of {}", s.players_last_object_below_half, s.players),
            |m| format!("{} of {}", m.players_last_object_below_half, m.players),
        ),
        (
            "players rewarding an empty Bowl or Tray on the Shelf",
            format!(
                "{} of {}",
                s.players_rewarding_empty_container_on_shelf, s.players
            ),
            |m| {
                format!(
                    "{} of {}",
                    m.players_rewarding_empty_container_on_shelf, m.players
                )
            },
        ),
        (
            "object rewards, first → last quarter (mean)",
            "fade".to_owned(),
            |m| {
                let opt = |v: Option<f64>| v.map_or("n/a".to_owned(), |v| num(v, 1));
                format!(
                    "{} → {}",
                    opt(m.object_rewards_first_quarter_mean),
                    opt(m.object_rewards_last_quarter_mean)
                )
            },
        ),
    ];
    for (finding, source, simulated) in findings {
        let cells: Vec<String> = by_teacher.iter().map(|(_, f)| simulated(&f.simulated)).collect();
        let _ = writeln!(out, "| {finding} | {source} | {} |", cells.join(" | "));
    }
    out
}
