//! The source's comparison tables: which measures each pair of conditions
//! is compared on, and in which direction the hypothesis points.

use serde::{Deserialize, Serialize};

use crate::learner::Condition;
use crate::measures::{Measure, Measures};
use crate::stats::{Comparison, Hypothesis, compare};

/// One table: condition B against condition A on some measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct View {
    pub a: Condition,
    pub b: Condition,
    pub rows: Vec<(Measure, Hypothesis)>,
}

/// The source's three tables.
pub fn default_views() -> Vec<View> {
    use Hypothesis::{Greater, Less};
    use Measure::*;
    vec![
        View {
            a: Condition::Baseline,
            b: Condition::Guidance,
            rows: vec![
                (Trials, Less),
                (Actions, Less),
                (Failures, Less),
                (FailuresBeforeGoal, Less),
                (States, Less),
                (PctGoodStates, Greater),
            ],
        },
        View {
            a: Condition::Guidance,
            b: Condition::GazeGuide,
            rows: vec![(PctGuidanceLow, Less), (PctGuidanceHigh, Greater)],
        },
        View {
            a: Condition::Baseline,
            b: Condition::Undo,
            rows: vec![
                (States, Less),
                (Failures, Less),
                (FailuresBeforeGoal, Less),
                (ActionsToGoal, Less),
                (Actions, Less),
            ],
        },
    ]
}

/// The direction the source hypothesised for a measure when B is the
/// "helped" condition: fewer of everything costly, more good states and
/// more guidance where the agent is uncertain.
pub fn default_hypothesis(measure: Measure) -> Hypothesis {
    match measure {
        Measure::PctGoodStates | Measure::PctGuidanceHigh | Measure::Score => Hypothesis::Greater,
        _ => Hypothesis::Less,
    }
}

/// One row of a comparison table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub measure: Measure,
    pub hypothesis: Hypothesis,
    pub n_a: usize,
    pub n_b: usize,
    /// `None` when a group has fewer than two defined values.
    pub comparison: Option<Comparison>,
}

/// The values of `measure` in the sessions of `condition` (undefined ones left out).
pub fn values<'a>(
    sessions: impl IntoIterator<Item = (Condition, &'a Measures)>,
    condition: Condition,
    measure: Measure,
) -> Vec<f64> {
    sessions
        .into_iter()
        .filter(|(c, _)| *c == condition)
        .filter_map(|(_, m)| measure.of(m))
        .collect()
}

/// Computes one table over sessions given as (condition, measures).
pub fn table(sessions: &[(Condition, &Measures)], view: &View) -> Vec<Row> {
    view.rows
        .iter()
        .map(|&(measure, hypothesis)| {
            let a = values(sessions.iter().copied(), view.a, measure);
            let b = values(sessions.iter().copied(), view.b, measure);
            Row {
                measure,
                hypothesis,
                n_a: a.len(),
                n_b: b.len(),
                comparison: compare(&a, &b, hypothesis),
            }
        })
        .collect()
}
