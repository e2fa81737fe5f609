//! The source study's published comparison tables, as data, exactly as
//! printed: each row's group means, the printed change, t and p, the df
//! the t was printed with, and the group sizes where the source prints
//! them. The repo's own convention (t of mean B − mean A) is derived from
//! the printed t and kept beside it, so a reader can check either.
//! `sophie simulate --compare-source` sets a simulated study beside them,
//! and `sophie power --from-source` takes a replication's effect size from
//! them. A test holds every figure to the published one.
//!
//! The source prints only df for most tables. Where the split between the
//! groups is not printed, the table holds the total (df + 2) and the split
//! is assumed equal, the larger half (for an odd total) in the group the
//! source lists first; every figure that uses the split says so
//! ([`SourceFigures::split_assumed`]).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::stats::Hypothesis;
use shared::learner::Condition;
use shared::measures::{Measure, Measures};
use shared::world::Variant;

/// One of the source's comparison tables: B against A.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceTable {
    /// The table's number in the source, as `3.1`.
    pub id: String,
    pub title: String,
    pub a: Condition,
    pub b: Condition,
    /// The kitchen of the study the table reports.
    pub variant: Variant,
    /// Who taught the agents the table compares.
    pub taught_by: TaughtBy,
    pub groups: GroupSizes,
    /// How the source signs its t.
    pub printed_sign: PrintedSign,
    /// What the source's text adds to the table, or where the two differ.
    #[serde(default)]
    pub note: String,
    #[serde(rename = "row")]
    pub rows: Vec<SourceRow>,
}

/// Who taught in the study a table reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaughtBy {
    /// One expert (the source's author), a strict best-case protocol.
    Expert,
    /// Non-expert people, one agent each.
    People,
}

/// The group sizes of a table, as far as the source prints them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum GroupSizes {
    /// Both sizes printed.
    Printed { n_a: u32, n_b: u32 },
    /// Only df printed: the total is df + 2 (a pooled t), the split unknown.
    Total {
        total: u32,
        /// The group the source lists first, which gets the larger half of
        /// an odd total when the split is assumed equal.
        listed_first: Group,
    },
}

/// One of a comparison's two groups.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Group {
    A,
    B,
}

/// Which difference the source's printed t is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PrintedSign {
    /// t of mean A − mean B: positive where B is lower (Tables 3.1, 3.2).
    AMinusB,
    /// t of mean B − mean A, the repo's own convention (Tables 4.1, 5.1).
    BMinusA,
}

impl GroupSizes {
    /// n of A and n of B: printed, or the equal split of the total.
    pub fn split(self) -> (u32, u32) {
        match self {
            GroupSizes::Printed { n_a, n_b } => (n_a, n_b),
            GroupSizes::Total { total, listed_first } => {
                let (larger, smaller) = (total - total / 2, total / 2);
                match listed_first {
                    Group::A => (larger, smaller),
                    Group::B => (smaller, larger),
                }
            }
        }
    }

    pub fn total(self) -> u32 {
        let (n_a, n_b) = self.split();
        n_a + n_b
    }

    /// Whether [`split`](Self::split) is an assumption rather than printed.
    pub fn split_assumed(self) -> bool {
        matches!(self, GroupSizes::Total { .. })
    }
}

/// One measure of a source table, as printed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceRow {
    pub measure: Measure,
    pub hypothesis: Hypothesis,
    pub mean_a: f64,
    pub mean_b: f64,
    /// The change the table prints, in percent of A, unsigned as printed
    /// (`None` where the table prints none).
    pub printed_change: Option<f64>,
    /// The change the source's text gives more precisely, if it does.
    #[serde(default)]
    pub text_change: Option<f64>,
    /// t as printed, in the table's [`PrintedSign`].
    pub printed_t: f64,
    /// p as printed: `.01`, `<.01`, `=.095`, `<.05 (text: .015)`.
    pub printed_p: String,
}

/// What the source's figures imply for one row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceFigures {
    pub mean_a: f64,
    pub mean_b: f64,
    /// (mean B − mean A) / mean A, in percent, from the printed means.
    pub pct_change: Option<f64>,
    /// The change the table prints (unsigned percent), if any.
    pub printed_change: Option<f64>,
    /// The pooled t of mean B − mean A (negative when B is lower).
    pub t: f64,
    /// t as the source prints it.
    pub printed_t: f64,
    pub printed_p: String,
    pub df: f64,
    /// One-tailed p of t in the hypothesis' direction, from t and df.
    pub p: f64,
    /// The group sizes d is computed with.
    pub n_a: u32,
    pub n_b: u32,
    /// True when the source prints no split and n_a, n_b are the equal
    /// split of df + 2 (an assumption, not the source's).
    pub split_assumed: bool,
    /// Cohen's d of B − A implied by t: t·sqrt(1/n_A + 1/n_B).
    pub cohens_d: f64,
    /// d signed so that an effect in the hypothesis' direction is positive
    /// (what a power analysis takes).
    pub effect: f64,
}

impl SourceRow {
    /// The printed t in the repo's convention (t of mean B − mean A).
    pub fn t(&self, sign: PrintedSign) -> f64 {
        match sign {
            PrintedSign::AMinusB => -self.printed_t,
            PrintedSign::BMinusA => self.printed_t,
        }
    }
}

impl SourceTable {
    /// The degrees of freedom the source's t were printed with.
    pub fn df(&self) -> f64 {
        f64::from(self.groups.total()) - 2.0
    }

    /// n of A and n of B (see [`GroupSizes::split`]).
    pub fn split(&self) -> (u32, u32) {
        self.groups.split()
    }

    /// The figures of `row`, one of this table's.
    pub fn figures(&self, row: &SourceRow) -> SourceFigures {
        let df = self.df();
        let (n_a, n_b) = self.split();
        let t = row.t(self.printed_sign);
        let dist = StudentsT::new(0.0, 1.0, df).expect("a source table has df > 0");
        let p = match row.hypothesis {
            Hypothesis::Less => dist.cdf(t),
            Hypothesis::Greater => dist.sf(t),
        };
        let cohens_d = t * (1.0 / f64::from(n_a) + 1.0 / f64::from(n_b)).sqrt();
        SourceFigures {
            mean_a: row.mean_a,
            mean_b: row.mean_b,
            pct_change: (row.mean_a != 0.0).then(|| 100.0 * (row.mean_b - row.mean_a) / row.mean_a),
            printed_change: row.printed_change,
            t,
            printed_t: row.printed_t,
            printed_p: row.printed_p.clone(),
            df,
            p,
            n_a,
            n_b,
            split_assumed: self.groups.split_assumed(),
            cohens_d,
            effect: match row.hypothesis {
                Hypothesis::Less => -cohens_d,
                Hypothesis::Greater => cohens_d,
            },
        }
    }

    pub fn row(&self, measure: Measure) -> Option<&SourceRow> {
        self.rows.iter().find(|r| r.measure == measure)
    }

    /// "t(96) = −3.76", as the source prints a row's t.
    pub fn printed_t(&self, row: &SourceRow) -> String {
        format!("t({}) = {}", self.df(), printed_number(row.printed_t))
    }
}

/// A number with the source's typographic minus (U+2212).
pub fn printed_number(x: f64) -> String {
    if x < 0.0 {
        format!("\u{2212}{}", -x)
    } else {
        x.to_string()
    }
}

/// Why a set of source tables or a `TABLE.MEASURE` reference was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SourceError {
    #[error("{0:?} is not TABLE.MEASURE (say 5.1.F or 3.1.trials)")]
    Malformed(String),
    #[error("the source has no table {table:?}; its tables are {known}")]
    UnknownTable { table: String, known: String },
    #[error("table {table} has no measure {measure:?}; its measures are {known}")]
    UnknownMeasure {
        table: String,
        measure: String,
        known: String,
    },
    #[error("table {table}: {problem}")]
    Invalid { table: String, problem: String },
}

/// The source's tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceTables {
    #[serde(rename = "table")]
    pub tables: Vec<SourceTable>,
}

/// A measure named as the source's tables name it: its column
/// (`failures_before_goal`) or its label without the `#` (`F before G`),
/// in any case.
pub fn measure_named(name: &str) -> Option<Measure> {
    let wanted = name.trim().to_lowercase().replace(['_', '-'], " ");
    Measure::ALL.into_iter().find(|m| {
        m.column().replace('_', " ") == wanted || m.label().trim_start_matches("# ").to_lowercase() == wanted
    })
}

impl SourceTables {
    /// The source's four tables, as printed.
    pub fn published() -> SourceTables {
        published()
    }

    /// Checks what a file of tables must hold: known groups, at least two
    /// per group, finite figures, each measure once per table, ids unique,
    /// and each printed t signed as its means differ.
    pub fn validate(&self) -> Result<(), SourceError> {
        let invalid = |table: &SourceTable, problem: String| SourceError::Invalid {
            table: table.id.clone(),
            problem,
        };
        for (i, table) in self.tables.iter().enumerate() {
            if self.tables[..i].iter().any(|t| t.id == table.id) {
                return Err(invalid(table, "appears twice".into()));
            }
            let (n_a, n_b) = table.split();
            if n_a < 2 || n_b < 2 {
                return Err(invalid(table, "each group needs at least 2 participants".into()));
            }
            if table.a == table.b {
                return Err(invalid(table, "compares a condition with itself".into()));
            }
            for (j, row) in table.rows.iter().enumerate() {
                let column = row.measure.column();
                let figures = [row.mean_a, row.mean_b, row.printed_t];
                if !figures.iter().chain(&row.printed_change).all(|v| v.is_finite()) {
                    return Err(invalid(
                        table,
                        format!("{column} has a figure that is not a number"),
                    ));
                }
                if table.rows[..j].iter().any(|r| r.measure == row.measure) {
                    return Err(invalid(table, format!("{column} appears twice")));
                }
                let t = row.t(table.printed_sign);
                let difference = row.mean_b - row.mean_a;
                if t != 0.0 && difference != 0.0 && t.signum() != difference.signum() {
                    return Err(invalid(
                        table,
                        format!(
                            "{column}: the printed t {} ({:?}) has the other sign than mean B − mean A ({difference})",
                            row.printed_t, table.printed_sign
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    pub fn table(&self, id: &str) -> Result<&SourceTable, SourceError> {
        self.tables
            .iter()
            .find(|t| t.id == id)
            .ok_or_else(|| SourceError::UnknownTable {
                table: id.to_owned(),
                known: self
                    .tables
                    .iter()
                    .map(|t| t.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The row a `TABLE.MEASURE` reference names: `5.1.F`, `3.1.trials`.
    pub fn find(&self, reference: &str) -> Result<(&SourceTable, &SourceRow), SourceError> {
        let malformed = || SourceError::Malformed(reference.to_owned());
        // The table id has one dot (`5.1`); the measure is the rest.
        let mut parts = reference.splitn(3, '.');
        let (major, minor, measure) = match (parts.next(), parts.next(), parts.next()) {
            (Some(major), Some(minor), Some(measure)) if !measure.trim().is_empty() => {
                (major, minor, measure)
            }
            _ => return Err(malformed()),
        };
        let table = self.table(&format!("{major}.{minor}"))?;
        let unknown = || SourceError::UnknownMeasure {
            table: table.id.clone(),
            measure: measure.to_owned(),
            known: table
                .rows
                .iter()
                .map(|r| r.measure.label().trim_start_matches("# "))
                .collect::<Vec<_>>()
                .join(", "),
        };
        let measure = measure_named(measure).ok_or_else(unknown)?;
        let row = table.row(measure).ok_or_else(unknown)?;
        Ok((table, row))
    }
}

/// How the 18 people of the source's first study (in the lab, feedback
/// channel only: general and object rewards) taught: the figures a
/// population of simulated people should reproduce.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FirstStudy {
    pub players: u32,
    pub variant: Variant,
    /// Rewards per action over the whole session, across players.
    pub rewards_per_action_mean: f64,
    pub rewards_per_action_sd: f64,
    /// Rewards per action rise quarter by quarter over the first three.
    pub rewards_per_action_rise: bool,
    /// The mean share of positive rewards, in percent.
    pub pct_positive_mean: f64,
    /// Most players are positive even in the first quarter.
    pub positive_in_first_quarter: bool,
    /// Players whose object rewards are about the last object used less
    /// than half of the time.
    pub players_last_object_below_half: u32,
    /// Players who rewarded the empty Bowl or Tray on the Shelf (guidance
    /// through the reward channel).
    pub players_rewarding_empty_container_on_shelf: u32,
    /// Many tried object rewards in the first quarter and stopped by the last.
    pub object_rewards_fade: bool,
}

/// The source's first study, as reported.
pub const FIRST_STUDY: FirstStudy = FirstStudy {
    players: 18,
    variant: Variant::Lab,
    rewards_per_action_mean: 0.77,
    rewards_per_action_sd: 0.18,
    rewards_per_action_rise: true,
    pct_positive_mean: 69.8,
    positive_in_first_quarter: true,
    players_last_object_below_half: 8,
    players_rewarding_empty_container_on_shelf: 15,
    object_rewards_fade: true,
};

/// A set of sessions' teaching, in the terms of [`FIRST_STUDY`]: what a
/// population of simulated people is held to.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TeachingFigures {
    pub players: u32,
    pub rewards_per_action_mean: Option<f64>,
    /// Sample standard deviation across players.
    pub rewards_per_action_sd: Option<f64>,
    /// Mean rewards per action of each quarter of training, across players.
    pub rewards_per_action_by_quarter: [Option<f64>; 4],
    /// Players whose rewards per action rise from the first quarter to the
    /// second and from the second to the third.
    pub players_rising: u32,
    pub pct_positive_mean: Option<f64>,
    /// Players more than half of whose first quarter's rewards are positive.
    pub players_positive_first_quarter: u32,
    /// Players who gave object rewards, and those of them whose object
    /// rewards were about the last object used less than half of the time.
    pub players_with_object_rewards: u32,
    pub players_last_object_below_half: u32,
    pub players_rewarding_empty_container_on_shelf: u32,
    /// Mean object rewards in the first and the last quarter of training.
    pub object_rewards_first_quarter_mean: Option<f64>,
    pub object_rewards_last_quarter_mean: Option<f64>,
}

impl TeachingFigures {
    pub fn of(sessions: &[&Measures]) -> TeachingFigures {
        fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
            let (sum, n) = values.fold((0.0, 0u32), |(s, n), v| (s + v, n + 1));
            (n > 0).then(|| sum / f64::from(n))
        }
        let count = |keep: &dyn Fn(&Measures) -> bool| sessions.iter().filter(|m| keep(m)).count() as u32;
        let per_action: Vec<f64> = sessions.iter().filter_map(|m| m.rewards_per_action).collect();
        let rewards_per_action_mean = mean(per_action.iter().copied());
        let rewards_per_action_sd = rewards_per_action_mean
            .filter(|_| per_action.len() >= 2)
            .map(|m| {
                let squares: f64 = per_action.iter().map(|v| (v - m) * (v - m)).sum();
                (squares / (per_action.len() - 1) as f64).sqrt()
            });
        let quarter = |q: usize| mean(sessions.iter().filter_map(|m| m.rewards_per_action_by_quarter[q]));
        TeachingFigures {
            players: sessions.len() as u32,
            rewards_per_action_mean,
            rewards_per_action_sd,
            rewards_per_action_by_quarter: [quarter(0), quarter(1), quarter(2), quarter(3)],
            players_rising: count(&|m| match m.rewards_per_action_by_quarter {
                [Some(q1), Some(q2), Some(q3), _] => q1 < q2 && q2 < q3,
                _ => false,
            }),
            pct_positive_mean: mean(sessions.iter().filter_map(|m| m.pct_positive_rewards)),
            players_positive_first_quarter: count(&|m| {
                let positive = m.first_quarter_rewards.iter().filter(|&&r| r > 0.0).count();
                2 * positive > m.first_quarter_rewards.len()
            }),
            players_with_object_rewards: count(&|m| m.object_rewards > 0),
            players_last_object_below_half: count(&|m| {
                m.pct_object_rewards_last_object.is_some_and(|p| p < 50.0)
            }),
            players_rewarding_empty_container_on_shelf: count(&|m| m.rewards_empty_container_shelf > 0),
            object_rewards_first_quarter_mean: mean(
                sessions.iter().map(|m| f64::from(m.object_rewards_first_quarter)),
            ),
            object_rewards_last_quarter_mean: mean(
                sessions.iter().map(|m| f64::from(m.object_rewards_last_quarter)),
            ),
        }
    }
}

fn published() -> SourceTables {
    use Condition::{Baseline, GazeGuide, Guidance, Undo};
    use Hypothesis::{Greater, Less};
    use Measure::*;
    let row = |measure, hypothesis, (mean_a, mean_b), printed_change, printed_t, printed_p: &str| SourceRow {
        measure,
        hypothesis,
        mean_a,
        mean_b,
        printed_change,
        text_change: None,
        printed_t,
        printed_p: printed_p.to_owned(),
    };
    let with_text = |row: SourceRow, change| SourceRow {
        text_change: Some(change),
        ..row
    };
    SourceTables {
        tables: vec![
            SourceTable {
                id: "3.1".into(),
                title: "One expert teacher: guidance against no guidance".into(),
                a: Baseline,
                b: Guidance,
                variant: Variant::Online,
                taught_by: TaughtBy::Expert,
                groups: GroupSizes::Printed { n_a: 10, n_b: 10 },
                printed_sign: PrintedSign::AMinusB,
                note: "One expert trained 20 agents, 10 per condition, in a kitchen limited for the \
                       test (the spoon and stirring step taken out, among other things); the online \
                       kitchen is the closest."
                    .into(),
                rows: vec![
                    row(Trials, Less, (6.4, 4.5), Some(30.0), 2.48, ".01"),
                    row(Actions, Less, (151.5, 92.6), Some(39.0), 4.9, "<.01"),
                    row(Failures, Less, (4.4, 2.3), Some(48.0), 2.65, "<.01"),
                    row(FailuresBeforeGoal, Less, (4.2, 2.3), Some(45.0), 2.37, ".01"),
                    row(States, Less, (43.5, 25.9), Some(40.0), 6.27, "<.01"),
                ],
            },
            SourceTable {
                id: "3.2".into(),
                title: "Non-expert players in the lab: guidance against no guidance".into(),
                a: Baseline,
                b: Guidance,
                variant: Variant::Lab,
                taught_by: TaughtBy::People,
                groups: GroupSizes::Total {
                    total: 28,
                    listed_first: Group::A,
                },
                printed_sign: PrintedSign::AMinusB,
                note: "28 players in all; the split is not printed. The text gives the changes \
                       more precisely (text_change)."
                    .into(),
                rows: vec![
                    with_text(row(Trials, Less, (28.52, 14.6), Some(49.0), 2.68, "<.01"), 48.8),
                    with_text(
                        row(Actions, Less, (816.44, 368.0), Some(55.0), 2.91, "<.01"),
                        54.9,
                    ),
                    with_text(row(Failures, Less, (18.89, 11.8), Some(38.0), 2.61, "<.01"), 37.5),
                    with_text(
                        row(FailuresBeforeGoal, Less, (18.7, 11.0), Some(41.0), 2.82, "<.01"),
                        41.2,
                    ),
                    with_text(row(States, Less, (124.44, 62.7), Some(50.0), 5.64, "<.001"), 49.6),
                    row(PctGoodStates, Greater, (60.3, 72.4), None, -5.02, "<.001"),
                ],
            },
            SourceTable {
                id: "4.1".into(),
                title:
                    "Online: gaze against guidance alone, the share of guidance by the agent's uncertainty"
                        .into(),
                a: Guidance,
                b: GazeGuide,
                variant: Variant::Online,
                taught_by: TaughtBy::People,
                groups: GroupSizes::Total {
                    total: 53,
                    listed_first: Group::B,
                },
                printed_sign: PrintedSign::BMinusA,
                note: "53 players in all; the split is not printed, and the table lists gaze-guide \
                       first. The text gives p = .015 (low) and .027 (high). The classes overlap at \
                       3 on purpose."
                    .into(),
                rows: vec![
                    row(
                        PctGuidanceLow,
                        Less,
                        (85.0, 79.0),
                        None,
                        -2.22,
                        "<.05 (text: .015)",
                    ),
                    row(
                        PctGuidanceHigh,
                        Greater,
                        (36.0, 48.0),
                        None,
                        1.96,
                        "<.05 (text: .027)",
                    ),
                ],
            },
            SourceTable {
                id: "5.1".into(),
                title: "Online: undo against no undo".into(),
                a: Baseline,
                b: Undo,
                variant: Variant::Online,
                taught_by: TaughtBy::People,
                groups: GroupSizes::Total {
                    total: 98,
                    listed_first: Group::A,
                },
                printed_sign: PrintedSign::BMinusA,
                note: "The text says 97 participants, while t(96) implies 98 for a pooled t; the \
                       prose gives F as t(96) = \u{2212}3.77. The table's figures are stored."
                    .into(),
                rows: vec![
                    row(States, Less, (48.3, 42.0), Some(13.0), -2.26, "=.01"),
                    row(Failures, Less, (6.94, 4.37), Some(37.0), -3.76, "<.001"),
                    row(FailuresBeforeGoal, Less, (6.4, 3.87), Some(40.0), -3.7, "<.001"),
                    row(ActionsToGoal, Less, (208.86, 164.93), Some(21.0), -2.25, "=.01"),
                    row(Actions, Less, (255.68, 224.2), Some(12.0), -1.32, "=.095"),
                ],
            },
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four tables as the source prints them, row for row (the table
    /// id, then the cells: measure, mean A, mean B, [change,] t, p).
    const PRINTED: &str = "\
3.1 | trials | 6.4 | 4.5 | 30% | 2.48 | .01 |
3.1 | actions | 151.5 | 92.6 | 39% | 4.9 | <.01 |
3.1 | F | 4.4 | 2.3 | 48% | 2.65 | <.01 |
3.1 | F before G | 4.2 | 2.3 | 45% | 2.37 | .01 |
3.1 | states | 43.5 | 25.9 | 40% | 6.27 | <.01 |
3.2 | trials | 28.52 | 14.6 | 49% | 2.68 | <.01 |
3.2 | actions | 816.44 | 368 | 55% | 2.91 | <.01 |
3.2 | F | 18.89 | 11.8 | 38% | 2.61 | <.01 |
3.2 | F before G | 18.7 | 11 | 41% | 2.82 | <.01 |
3.2 | states | 124.44 | 62.7 | 50% | 5.64 | <.001 |
3.2 | % good states | 60.3 | 72.4 | (none printed) | \u{2212}5.02 | <.001 |
4.1 | % guidance when uncertainty low (choices ≤ 3) | 85 | 79 | \u{2212}2.22 | <.05 (text: .015) |
4.1 | % guidance when uncertainty high (choices ≥ 3) | 36 | 48 | 1.96 | <.05 (text: .027) |
5.1 | states | 48.3 | 42 | 13% | \u{2212}2.26 | =.01 |
5.1 | F | 6.94 | 4.37 | 37% | \u{2212}3.76 | <.001 |
5.1 | F before G | 6.4 | 3.87 | 40% | \u{2212}3.7 | <.001 |
5.1 | actions to G | 208.86 | 164.93 | 21% | \u{2212}2.25 | =.01 |
5.1 | actions | 255.68 | 224.2 | 12% | \u{2212}1.32 | =.095 |
";

    fn number(cell: &str) -> f64 {
        cell.replace('\u{2212}', "-")
            .trim_end_matches('%')
            .parse()
            .unwrap_or_else(|e| panic!("{cell:?}: {e}"))
    }

    #[test]
    fn every_figure_is_the_published_one() {
        let tables = SourceTables::published();
        let stored: Vec<(&str, &SourceRow)> = tables
            .tables
            .iter()
            .flat_map(|t| t.rows.iter().map(move |r| (t.id.as_str(), r)))
            .collect();
        let printed: Vec<Vec<&str>> = PRINTED
            .lines()
            .map(|line| line.split('|').map(str::trim).filter(|c| !c.is_empty()).collect())
            .collect();
        assert_eq!(stored.len(), printed.len(), "one stored row per printed row");
        for ((id, row), cells) in stored.iter().zip(&printed) {
            let what = format!("table {id}, {}", cells[1]);
            assert_eq!(*id, cells[0], "{what}");
            let (change, t, p) = match cells.len() {
                7 => (Some(cells[4]), cells[5], cells[6]),
                6 => (None, cells[4], cells[5]),
                n => panic!("{what}: {n} cells"),
            };
            assert_eq!(row.mean_a, number(cells[2]), "{what}: mean A");
            assert_eq!(row.mean_b, number(cells[3]), "{what}: mean B");
            let printed_change = change.filter(|c| c.ends_with('%')).map(number);
            assert_eq!(row.printed_change, printed_change, "{what}: change");
            assert_eq!(row.printed_t, number(t), "{what}: t");
            assert_eq!(row.printed_p, p, "{what}: p");
        }
        let by_id = |id| tables.table(id).unwrap();
        let df: Vec<f64> = ["3.1", "3.2", "4.1", "5.1"].map(|id| by_id(id).df()).into();
        assert_eq!(df, [18.0, 26.0, 51.0, 96.0], "the printed degrees of freedom");
        assert_eq!(by_id("3.1").groups, GroupSizes::Printed { n_a: 10, n_b: 10 });
        let text_changes: Vec<Option<f64>> = by_id("3.2").rows.iter().map(|r| r.text_change).collect();
        assert_eq!(
            text_changes,
            [Some(48.8), Some(54.9), Some(37.5), Some(41.2), Some(49.6), None]
        );
    }

    #[test]
    fn each_table_is_in_its_study_s_kitchen_and_setting() {
        let tables = SourceTables::published();
        let settings: Vec<(&str, Condition, Condition, Variant, TaughtBy)> = tables
            .tables
            .iter()
            .map(|t| (t.id.as_str(), t.a, t.b, t.variant, t.taught_by))
            .collect();
        use Condition::*;
        assert_eq!(
            settings,
            [
                ("3.1", Baseline, Guidance, Variant::Online, TaughtBy::Expert),
                ("3.2", Baseline, Guidance, Variant::Lab, TaughtBy::People),
                ("4.1", Guidance, GazeGuide, Variant::Online, TaughtBy::People),
                ("5.1", Baseline, Undo, Variant::Online, TaughtBy::People),
            ]
        );
    }

    /// Tables 3.1 and 3.2 print t of A − B, 4.1 and 5.1 of B − A; the repo
    /// keeps B − A, and every t then has the sign of its means' difference.
    #[test]
    fn the_repo_s_t_is_of_b_minus_a() {
        let tables = SourceTables::published();
        tables.validate().unwrap();
        let t = |reference: &str| {
            let (table, row) = tables.find(reference).unwrap();
            (row.t(table.printed_sign), table.figures(row).t)
        };
        assert_eq!(t("3.1.trials"), (-2.48, -2.48));
        assert_eq!(t("3.2.pct_good_states"), (5.02, 5.02));
        assert_eq!(t("4.1.pct_guidance_high"), (1.96, 1.96));
        assert_eq!(t("5.1.F"), (-3.76, -3.76));
        let mut flipped = tables.clone();
        flipped.tables[3].printed_sign = PrintedSign::AMinusB;
        let refused = flipped.validate().unwrap_err().to_string();
        assert!(
            refused.contains("5.1") && refused.contains("other sign"),
            "{refused}"
        );
    }

    /// Where only df is printed, the split is equal, the larger half of an
    /// odd total in the group listed first (4.1 lists gaze-guide, B, first).
    #[test]
    fn an_unprinted_split_is_equal_and_said_to_be_assumed() {
        let tables = SourceTables::published();
        let split = |id| {
            let t = tables.table(id).unwrap();
            (t.split(), t.groups.split_assumed())
        };
        assert_eq!(split("3.1"), ((10, 10), false));
        assert_eq!(split("3.2"), ((14, 14), true));
        assert_eq!(split("4.1"), ((26, 27), true));
        assert_eq!(split("5.1"), ((49, 49), true));
    }

    #[test]
    fn a_reference_names_a_table_and_a_measure() {
        let tables = SourceTables::published();
        let (table, row) = tables.find("5.1.F").unwrap();
        assert_eq!((table.id.as_str(), row.measure), ("5.1", Measure::Failures));
        let (_, row) = tables.find("5.1.f before g").unwrap();
        assert_eq!(row.measure, Measure::FailuresBeforeGoal);
        let (table, row) = tables.find("3.2.pct_good_states").unwrap();
        assert_eq!((table.id.as_str(), row.measure), ("3.2", Measure::PctGoodStates));
        assert!(
            tables.find("3.1.pct_good_states").is_err(),
            "3.1 has no % good states"
        );
    }

    #[test]
    fn a_bad_reference_says_what_is_wrong() {
        let tables = SourceTables::published();
        assert!(matches!(tables.find("5.1"), Err(SourceError::Malformed(_))));
        let unknown_table = tables.find("9.9.F").unwrap_err();
        assert!(
            unknown_table.to_string().contains("no table \"9.9\""),
            "{unknown_table}"
        );
        let unknown_measure = tables.find("4.1.F").unwrap_err();
        assert!(matches!(unknown_measure, SourceError::UnknownMeasure { .. }));
        assert!(
            unknown_measure.to_string().contains("uncertainty low"),
            "{unknown_measure}"
        );
    }

    /// d = t·sqrt(1/n1 + 1/n2), the effect signed towards the hypothesis,
    /// p one-tailed from t and df, and the printed forms kept.
    #[test]
    fn figures_follow_from_t_and_the_group_sizes() {
        let tables = SourceTables::published();
        let (table, row) = tables.find("5.1.F").unwrap();
        let f = table.figures(row);
        assert_eq!((f.df, f.n_a, f.n_b, f.split_assumed), (96.0, 49, 49, true));
        assert!((f.cohens_d - (-3.76 * (2.0f64 / 49.0).sqrt())).abs() < 1e-12);
        assert!(f.effect > 0.0 && f.p < 0.001);
        assert!((f.pct_change.unwrap() - 100.0 * (4.37 - 6.94) / 6.94).abs() < 1e-12);
        assert_eq!(f.printed_change, Some(37.0));
        assert_eq!(table.printed_t(row), "t(96) = \u{2212}3.76");
        let (table, row) = tables.find("3.1.trials").unwrap();
        assert_eq!(table.printed_t(row), "t(18) = 2.48");
        assert!(!table.figures(row).split_assumed);
    }

    #[test]
    fn the_first_study_is_as_reported() {
        let s = FIRST_STUDY;
        assert_eq!((s.players, s.variant), (18, Variant::Lab));
        assert_eq!((s.rewards_per_action_mean, s.rewards_per_action_sd), (0.77, 0.18));
        assert_eq!(s.pct_positive_mean, 69.8);
        assert_eq!(s.players_last_object_below_half, 8);
        assert_eq!(s.players_rewarding_empty_container_on_shelf, 15);
        assert!(s.rewards_per_action_rise && s.positive_in_first_quarter && s.object_rewards_fade);
    }
}
