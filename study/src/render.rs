//! Comparison tables in the source's layout
//! (Measure | Mean A | Mean B | chg | t(df) | p), then what a reviewer asks
//! for beside it (Welch's p, d and its CI, the rank test, the permutation
//! test, Holm's and Benjamini–Hochberg's adjusted p), as text or CSV rows.

use std::fmt::Write;

use crate::analysis::{ItemRow, Row};
use crate::ranks::{PermutationTest, RankTest};
use crate::stats::{Comparison, Hypothesis};
use shared::Condition;

/// A cell of text that people wrote (a comment, an address, a reason). Text
/// that starts with `=`, `+`, `-`, `@`, a tab or a carriage return would be
/// a formula to a spreadsheet (OWASP's CSV injection), so it gets a leading
/// `'`. Numbers never pass through here: a reward of -0.5 stays -0.5.
pub fn text_cell(text: &str) -> String {
    if text.starts_with(['=', '+', '-', '@', '\t', '\r']) {
        format!("'{text}")
    } else {
        text.to_owned()
    }
}

/// A figure with `decimals` places, or `n/a`.
pub fn num(value: f64, decimals: usize) -> String {
    if value.is_finite() {
        format!("{value:.decimals$}")
    } else {
        "n/a".to_owned()
    }
}

/// The header of the CSV form of comparison rows: the source's columns
/// first, the later ones appended (scripts read them by position too).
pub const CSV_HEADER: [&str; 27] = [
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
    "u",
    "rank_p",
    "rank_exact",
    "permutation_p",
    "permutation_exact",
    "p_holm",
    "p_bh",
    "d_ci_low",
    "d_ci_high",
    "statement",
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
    pub rank: Option<&'a RankTest>,
    pub permutation: Option<&'a PermutationTest>,
    pub p_holm: Option<f64>,
    pub p_bh: Option<f64>,
    /// A survey item's wording; `None` for a measure.
    pub statement: Option<&'a str>,
}

fn defined(v: f64) -> String {
    if v.is_finite() {
        v.to_string()
    } else {
        String::new()
    }
}

fn boolean(b: bool) -> String {
    if b { "true" } else { "false" }.to_owned()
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
        match self.rank {
            Some(r) => cells.extend([defined(r.u), defined(r.p), boolean(r.exact)]),
            None => cells.extend(std::iter::repeat_n(String::new(), 3)),
        }
        match self.permutation {
            Some(t) => cells.extend([defined(t.p), boolean(t.exact)]),
            None => cells.extend(std::iter::repeat_n(String::new(), 2)),
        }
        cells.push(self.p_holm.map(defined).unwrap_or_default());
        cells.push(self.p_bh.map(defined).unwrap_or_default());
        match self.comparison {
            Some(c) => cells.extend([defined(c.d_ci_low), defined(c.d_ci_high)]),
            None => cells.extend(std::iter::repeat_n(String::new(), 2)),
        }
        cells.push(self.statement.map(text_cell).unwrap_or_default());
        cells
    }
}

/// One line of a text table, a measure's or a survey item's.
struct TextRow<'a> {
    label: String,
    n_a: usize,
    n_b: usize,
    comparison: Option<&'a Comparison>,
    rank: Option<&'a RankTest>,
    permutation: Option<&'a PermutationTest>,
    p_holm: Option<f64>,
    p_bh: Option<f64>,
    /// Printed after the line's cells (a survey item's wording).
    after: Option<&'a str>,
}

fn text_table(out: &mut String, a: Condition, b: Condition, first: &str, rows: &[TextRow]) {
    let _ = writeln!(out, "{b} (B) vs {a} (A), one-tailed");
    let _ = writeln!(
        out,
        "{:<40} {:>9} {:>9} {:>8} {:>14} {:>8} {:>8} {:>7} {:>20} {:>16} {:>8} {:>8} {:>8} {:>8} {:>9}",
        first,
        "Mean A",
        "Mean B",
        "chg",
        "t(df)",
        "p",
        "Welch p",
        "d",
        "95% CI of B-A",
        "95% CI of d",
        "rank p",
        "perm p",
        "Holm p",
        "BH p",
        "n A/B"
    );
    let optional = |v: Option<f64>| v.map_or("-".to_owned(), |v| num(v, 4));
    for row in rows {
        let n = format!("{}/{}", row.n_a, row.n_b);
        let after = row.after.map(|s| format!("  {s}")).unwrap_or_default();
        match row.comparison {
            Some(c) => {
                let chg = c.pct_change.map_or("n/a".to_owned(), |p| format!("{p:+.0}%"));
                let _ = writeln!(
                    out,
                    "{:<40} {:>9} {:>9} {:>8} {:>14} {:>8} {:>8} {:>7} {:>20} {:>16} {:>8} {:>8} {:>8} {:>8} {:>9}{}",
                    row.label,
                    num(c.a.mean, 2),
                    num(c.b.mean, 2),
                    chg,
                    format!("{}({})", num(c.t, 2), num(c.df, 0)),
                    num(c.p, 4),
                    num(c.welch_p, 4),
                    num(c.cohens_d, 2),
                    format!("[{}, {}]", num(c.ci_low, 2), num(c.ci_high, 2)),
                    format!("[{}, {}]", num(c.d_ci_low, 2), num(c.d_ci_high, 2)),
                    optional(row.rank.map(|r| r.p)),
                    optional(row.permutation.map(|t| t.p)),
                    optional(row.p_holm),
                    optional(row.p_bh),
                    n,
                    after
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "{:<40} {:>9} (fewer than two values in a group) {n:>9}{after}",
                    row.label, ""
                );
            }
        }
    }
    let _ = writeln!(out, "{}", notes(rows));
}

/// What the later columns are, under a table.
fn notes(rows: &[TextRow]) -> String {
    let splits = rows.iter().filter_map(|r| r.permutation).find(|t| !t.exact);
    let permutation = match (splits, rows.iter().any(|r| r.permutation.is_some())) {
        (Some(t), _) => format!(
            "permutation test of mean B - mean A, {} random splits (every split when fewer)",
            t.resamples
        ),
        (None, true) => "permutation test of mean B - mean A over every split".to_owned(),
        (None, false) => "permutation test, not computed (-)".to_owned(),
    };
    format!(
        "rank p: Mann-Whitney U (exact for small groups without ties); perm p: {permutation}.\n\
         Holm p, BH p: p adjusted (Holm; Benjamini-Hochberg) over this table's rows with a p."
    )
}

/// A table as aligned text: the source's columns first, then the later ones.
pub fn render(a: Condition, b: Condition, rows: &[Row]) -> String {
    let rows: Vec<TextRow> = rows
        .iter()
        .map(|row| TextRow {
            label: format!("{} (B {} A)", row.measure.label(), row.hypothesis.symbol()),
            n_a: row.n_a,
            n_b: row.n_b,
            comparison: row.comparison.as_ref(),
            rank: row.rank.as_ref(),
            permutation: row.permutation.as_ref(),
            p_holm: row.p_holm,
            p_bh: row.p_bh,
            after: None,
        })
        .collect();
    let mut out = String::new();
    text_table(&mut out, a, b, "Measure", &rows);
    out
}

/// A survey table as aligned text, each item's wording after its line.
pub fn render_survey(a: Condition, b: Condition, rows: &[ItemRow]) -> String {
    let rows: Vec<TextRow> = rows
        .iter()
        .map(|row| TextRow {
            label: format!("q{} (B {} A)", row.item, row.hypothesis.symbol()),
            n_a: row.n_a,
            n_b: row.n_b,
            comparison: row.comparison.as_ref(),
            rank: row.rank.as_ref(),
            permutation: row.permutation.as_ref(),
            p_holm: row.p_holm,
            p_bh: row.p_bh,
            after: row.statement.as_deref(),
        })
        .collect();
    let mut out = String::new();
    text_table(&mut out, a, b, "Item", &rows);
    out
}

/// The CSV of a whole report: every comparison row (measures and survey
/// items) in one tidy table, `kind` telling which.
pub fn report_csv(report: &crate::analysis::Report) -> Result<String, csv::Error> {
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
                rank: row.rank.as_ref(),
                permutation: row.permutation.as_ref(),
                p_holm: row.p_holm,
                p_bh: row.p_bh,
                statement: None,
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
                rank: item.rank.as_ref(),
                permutation: item.permutation.as_ref(),
                p_holm: item.p_holm,
                p_bh: item.p_bh,
                statement: item.statement.as_deref(),
            }
            .cells();
            writer.write_record(std::iter::once("survey".to_owned()).chain(cells))?;
        }
    }
    let bytes = writer.into_inner().map_err(|e| e.into_error())?;
    // Every cell was a `String`: the bytes are UTF-8.
    Ok(String::from_utf8(bytes).expect("CSV of strings is UTF-8"))
}

fn summary_text(s: &Option<crate::stats::Summary>) -> String {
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
pub fn report_text(report: &crate::analysis::Report) -> String {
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
            match &item.statement {
                Some(statement) => {
                    let _ = writeln!(
                        out,
                        "  q{:<3} {statement}\n       {}",
                        item.item,
                        cells.join("  ")
                    );
                }
                None => {
                    let _ = writeln!(out, "  q{:<3} {}", item.item, cells.join("  "));
                }
            }
        }
        for table in &report.survey.tables {
            let _ = writeln!(out, "\nSurvey: {}", render_survey(table.a, table.b, &table.rows));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn comparison() -> Comparison {
        crate::stats::compare(&[1.0, 2.0, 4.0], &[2.0, 3.0, 6.0], Hypothesis::Greater).expect("two groups")
    }

    #[test]
    fn a_csv_row_has_a_cell_per_column_the_later_ones_appended() {
        let source = "a,b,measure,hypothesis,n_a,n_b,mean_a,mean_b,pct_change,t,df,p,welch_p,cohens_d,ci_low,\
                      ci_high,welch_df";
        assert_eq!(CSV_HEADER[..17].join(","), source);
        let c = comparison();
        let rank = RankTest {
            u: 6.5,
            p: 0.3,
            exact: false,
        };
        let permutation = PermutationTest {
            p: 0.35,
            exact: true,
            resamples: 20,
        };
        let row = CsvRow {
            a: Condition::Baseline,
            b: Condition::Guidance,
            name: "q1",
            hypothesis: Hypothesis::Greater,
            n_a: 3,
            n_b: 3,
            comparison: Some(&c),
            rank: Some(&rank),
            permutation: Some(&permutation),
            p_holm: Some(0.6),
            p_bh: Some(0.4),
            statement: Some("=I enjoyed it"),
        };
        let cells = row.cells();
        assert_eq!(cells.len(), CSV_HEADER.len());
        let at = |name: &str| &cells[CSV_HEADER.iter().position(|h| *h == name).unwrap()];
        assert_eq!(at("p"), &c.p.to_string());
        assert_eq!(
            (at("u").as_str(), at("rank_p").as_str(), at("rank_exact").as_str()),
            ("6.5", "0.3", "false")
        );
        assert_eq!(
            (at("permutation_p").as_str(), at("permutation_exact").as_str()),
            ("0.35", "true")
        );
        assert_eq!((at("p_holm").as_str(), at("p_bh").as_str()), ("0.6", "0.4"));
        assert_eq!(at("d_ci_low"), &c.d_ci_low.to_string());
        assert_eq!(at("d_ci_high"), &c.d_ci_high.to_string());
        // A statement is text from the study file: no formula for a spreadsheet.
        assert_eq!(at("statement"), "'=I enjoyed it");

        let bare = CsvRow {
            comparison: None,
            rank: None,
            permutation: None,
            p_holm: None,
            p_bh: None,
            statement: None,
            ..row
        }
        .cells();
        assert_eq!(bare.len(), CSV_HEADER.len());
        assert!(bare[6..].iter().all(String::is_empty), "{bare:?}");
    }

    #[test]
    fn the_text_table_keeps_the_sources_columns_first_and_says_which_is_a() {
        let row = Row {
            measure: shared::Measure::Trials,
            hypothesis: Hypothesis::Less,
            n_a: 3,
            n_b: 3,
            comparison: Some(comparison()),
            rank: None,
            permutation: None,
            p_holm: Some(0.5),
            p_bh: Some(0.25),
        };
        let text = render(Condition::Baseline, Condition::Guidance, &[row]);
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("guidance (B) vs baseline (A), one-tailed"));
        let header: Vec<&str> = lines
            .next()
            .unwrap()
            .split("  ")
            .map(str::trim)
            .filter(|c| !c.is_empty())
            .collect();
        assert_eq!(&header[..6], ["Measure", "Mean A", "Mean B", "chg", "t(df)", "p"]);
        for later in ["95% CI of d", "rank p", "perm p", "Holm p", "BH p"] {
            assert!(header.contains(&later), "{later} in {header:?}");
        }
        let line = lines.next().unwrap();
        assert!(line.contains("0.5000") && line.contains("0.2500"), "{line}");
        assert!(text.contains("not computed"), "{text}");
    }
}
