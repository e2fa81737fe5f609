//! Comparison tables in the source's layout
//! (Measure | Mean A | Mean B | chg | t(df) | p), as text or CSV rows.

use std::fmt::Write;

use shared::analysis::{Row, View};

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

/// One row as CSV cells (empty where undefined).
pub fn csv_cells(view: &View, row: &Row) -> Vec<String> {
    let mut cells = vec![
        view.a.to_string(),
        view.b.to_string(),
        row.measure.column().to_owned(),
        format!("b {} a", row.hypothesis.symbol()),
        row.n_a.to_string(),
        row.n_b.to_string(),
    ];
    let defined = |v: f64| if v.is_finite() { v.to_string() } else { String::new() };
    match &row.comparison {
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

/// A table as aligned text.
pub fn render(view: &View, rows: &[Row]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "{} (B) vs {} (A), one-tailed", view.b, view.a);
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
                let _ = writeln!(out, "{label:<40} {:>9} (fewer than two values in a group) {n:>9}", "");
            }
        }
    }
    out
}
