//! Comparison tables in the source's layout
//! (Measure | Mean A | Mean B | chg | t(df) | p), as text or CSV rows.

use std::fmt::Write;

use shared::Condition;
use shared::analysis::Row;
use shared::stats::{Comparison, Hypothesis};

fn num(value: f64, decimals: usize) -> String {
    if value.is_finite() {
        format!("{value:.decimals$}")
    } else {
        "n/a".to_owned()
    }
}

/// The header of the CSV form of comparison rows.
pub const CSV_HEADER: [&str; 17] = [
    "a",
    "b",
    "measure",
    "hypothesis",
    "n_a",
    "n_b",
    "mean_a",
    "mean_b",
    "pct_change",
    "t",
    "df",
    "p",
    "welch_p",
    "cohens_d",
    "ci_low",
    "ci_high",
    "welch_df",
];

/// One comparison row of the CSV: a measure or a survey item.
pub struct CsvRow<'a> {
    pub a: Condition,
    pub b: Condition,
    /// The measure column or `q<i>`.
    pub name: &'a str,
    pub hypothesis: Hypothesis,
    pub n_a: usize,
    pub n_b: usize,
    pub comparison: Option<&'a Comparison>,
}

impl CsvRow<'_> {
    /// The cells of [`CSV_HEADER`] (empty where undefined).
    pub fn cells(&self) -> Vec<String> {
        let mut cells = vec![
            self.a.to_string(),
            self.b.to_string(),
            self.name.to_owned(),
            format!("b {} a", self.hypothesis.symbol()),
            self.n_a.to_string(),
            self.n_b.to_string(),
        ];
        let defined = |v: f64| {
            if v.is_finite() {
                v.to_string()
            } else {
                String::new()
            }
        };
        match self.comparison {
            Some(c) => cells.extend([
                defined(c.a.mean),
                defined(c.b.mean),
                c.pct_change.map(defined).unwrap_or_default(),
                defined(c.t),
                defined(c.df),
                defined(c.p),
                defined(c.welch_p),
                defined(c.cohens_d),
                defined(c.ci_low),
                defined(c.ci_high),
                defined(c.welch_df),
            ]),
            None => cells.extend(std::iter::repeat_n(String::new(), 11)),
        }
        cells
    }
}

/// A table as aligned text.
pub fn render(a: Condition, b: Condition, rows: &[Row]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "{b} (B) vs {a} (A), one-tailed");
    let _ = writeln!(
        out,
        "{:<40} {:>9} {:>9} {:>8} {:>14} {:>8} {:>8} {:>7} {:>20} {:>9}",
        "Measure", "Mean A", "Mean B", "chg", "t(df)", "p", "Welch p", "d", "95% CI of B-A", "n A/B"
    );
    for row in rows {
        let label = format!("{} (B {} A)", row.measure.label(), row.hypothesis.symbol());
        let n = format!("{}/{}", row.n_a, row.n_b);
        match &row.comparison {
            Some(c) => {
                let chg = c.pct_change.map_or("n/a".to_owned(), |p| format!("{p:+.0}%"));
                let _ = writeln!(
                    out,
                    "{:<40} {:>9} {:>9} {:>8} {:>14} {:>8} {:>8} {:>7} {:>20} {:>9}",
                    label,
                    num(c.a.mean, 2),
                    num(c.b.mean, 2),
                    chg,
                    format!("{}({})", num(c.t, 2), num(c.df, 0)),
                    num(c.p, 4),
                    num(c.welch_p, 4),
                    num(c.cohens_d, 2),
                    format!("[{}, {}]", num(c.ci_low, 2), num(c.ci_high, 2)),
                    n
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "{label:<40} {:>9} (fewer than two values in a group) {n:>9}",
                    ""
                );
            }
        }
    }
    out
}

/// The CSV of a whole report: every comparison row (measures and survey
/// items) in one tidy table, `kind` telling which.
pub fn report_csv(report: &shared::analysis::Report) -> Result<String, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(std::iter::once("kind").chain(CSV_HEADER))?;
    for table in &report.tables {
        for row in &table.rows {
            let cells = CsvRow {
                a: table.a,
                b: table.b,
                name: row.measure.column(),
                hypothesis: row.hypothesis,
                n_a: row.n_a,
                n_b: row.n_b,
                comparison: row.comparison.as_ref(),
            }
            .cells();
            writer.write_record(std::iter::once("measure".to_owned()).chain(cells))?;
        }
    }
    for table in &report.survey.tables {
        for item in &table.rows {
            let name = format!("q{}", item.item);
            let cells = CsvRow {
                a: table.a,
                b: table.b,
                name: &name,
                hypothesis: item.hypothesis,
                n_a: item.n_a,
                n_b: item.n_b,
                comparison: item.comparison.as_ref(),
            }
            .cells();
            writer.write_record(std::iter::once("survey".to_owned()).chain(cells))?;
        }
    }
    let bytes = writer.into_inner().map_err(|e| e.into_error())?;
    // Every cell was a `String`: the bytes are UTF-8.
    Ok(String::from_utf8(bytes).expect("CSV of strings is UTF-8"))
}

fn summary_text(s: &Option<shared::stats::Summary>) -> String {
    match s {
        Some(s) => format!(
            "{:.2} (sd {}, n {})",
            s.mean,
            s.sd.map_or("n/a".to_owned(), |sd| format!("{sd:.2}")),
            s.n
        ),
        None => "n/a".to_owned(),
    }
}

/// A whole report as text, for `sophie analyze --format table`.
pub fn report_text(report: &shared::analysis::Report) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "Groups (n in the comparisons):");
    for g in &report.groups {
        let _ = writeln!(
            out,
            "  {:<11} sessions {:>4}  included {:>4}  excluded {:>3}  unfinished {:>3}",
            g.condition.name(),
            g.sessions,
            g.included,
            g.excluded,
            g.unfinished
        );
    }
    if report.left_out.is_empty() {
        let _ = writeln!(out, "Left out: none");
    } else {
        let _ = writeln!(out, "Left out ({}):", report.left_out.len());
        for l in &report.left_out {
            let _ = writeln!(out, "  {} ({}): {}", l.session_id, l.condition, l.reason);
        }
    }
    for table in &report.tables {
        let _ = writeln!(out, "\n{}", render(table.a, table.b, &table.rows));
    }
    let o = &report.findings.overall;
    let _ = writeln!(out, "First study's findings ({} participants):", o.participants);
    let _ = writeln!(
        out,
        "  % object rewards about the last action's object: {}",
        summary_text(&o.pct_object_rewards_last_object)
    );
    let _ = writeln!(
        out,
        "  rewards to an empty container on the shelf while Sophie is there: {} (from {} participants)",
        o.rewards_empty_container_shelf, o.participants_rewarding_empty_container
    );
    for (q, s) in o.rewards_per_action_by_quarter.iter().enumerate() {
        let _ = writeln!(
            out,
            "  rewards per action, quarter {}: {}",
            q + 1,
            summary_text(s)
        );
    }
    match &o.object_rewards_first_vs_last {
        Some(p) => {
            let _ = writeln!(
                out,
                "  object rewards, first vs last quarter: {:.2} -> {:.2}, t({}) = {:.2}, p = {:.4} (paired, last < first)",
                p.mean_first, p.mean_second, p.df, p.t, p.p
            );
        }
        None => {
            let _ = writeln!(out, "  object rewards, first vs last quarter: n/a");
        }
    }
    let _ = writeln!(
        out,
        "  % positive rewards: {}",
        summary_text(&o.pct_positive_rewards)
    );
    let h = &o.first_quarter_histogram;
    let _ = writeln!(
        out,
        "  first-quarter rewards by size (|value| bins of 0.2): positive {:?}, negative {:?}",
        h.positive, h.negative
    );
    if !report.survey.items.is_empty() {
        let _ = writeln!(out, "\nSurvey, mean (sd) by condition:");
        for item in &report.survey.items {
            let cells: Vec<String> = item
                .by_condition
                .iter()
                .map(|(c, s)| {
                    format!(
                        "{} {:.2} ({})",
                        c.name(),
                        s.mean,
                        s.sd.map_or("n/a".to_owned(), |sd| format!("{sd:.2}"))
                    )
                })
                .collect();
            let _ = writeln!(out, "  q{:<3} {}", item.item, cells.join("  "));
        }
    }
    out
}
