//! The source's comparison tables: which measures each pair of conditions
//! is compared on, and in which direction the hypothesis points.

use serde::{Deserialize, Serialize};

use crate::learner::Condition;
use crate::measures::{Measure, Measures};
use crate::stats::{Comparison, Hypothesis, Summary, compare};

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

/// One session as the analysis sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionInput {
    pub session_id: String,
    pub condition: Condition,
    /// Whether the participant pressed "Sophie is Ready!".
    pub finished_training: bool,
    /// The researcher's reason, if the session is excluded.
    pub exclusion: Option<String>,
    pub measures: Measures,
}

/// One survey as the analysis sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyInput {
    pub session_id: String,
    pub condition: Condition,
    /// Answers 1..7, one per item.
    pub answers: Vec<u8>,
}

/// What to analyse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// Compare these two conditions on every measure (B against A); without
    /// it, the source's three tables.
    pub pair: Option<(Condition, Condition)>,
    /// Count sessions that never finished training too.
    pub include_unfinished: bool,
    /// The study's enabled conditions.
    pub conditions: Vec<Condition>,
    /// Directions chosen by the researcher for a pair's measures, in place
    /// of [`default_hypothesis`].
    #[serde(default)]
    pub directions: Vec<(Measure, Hypothesis)>,
}

/// Sizes of one condition's group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupCount {
    pub condition: Condition,
    pub sessions: usize,
    /// In the comparisons.
    pub included: usize,
    pub excluded: usize,
    /// Left out because training never finished.
    pub unfinished: usize,
}

/// A session left out of the analysis, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeftOut {
    pub session_id: String,
    pub condition: Condition,
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableReport {
    pub a: Condition,
    pub b: Condition,
    pub rows: Vec<Row>,
}

/// The first study's findings for one participant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticipantFindings {
    pub session_id: String,
    pub condition: Condition,
    pub object_rewards: u32,
    pub pct_object_rewards_last_object: Option<f64>,
    pub rewards_empty_container_shelf: u32,
    pub rewards_per_action_by_quarter: [Option<f64>; 4],
    pub object_rewards_first_quarter: u32,
    pub object_rewards_last_quarter: u32,
    pub pct_positive_rewards: Option<f64>,
}

/// Counts of reward values by size, positive and negative apart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// Bin edges of |value|: bin i is (edges[i], edges[i + 1]].
    pub edges: Vec<f64>,
    pub positive: Vec<u32>,
    pub negative: Vec<u32>,
}

impl Histogram {
    const BINS: usize = 5;

    pub fn of(values: impl IntoIterator<Item = f64>) -> Histogram {
        let mut h = Histogram {
            edges: (0..=Self::BINS).map(|i| i as f64 / Self::BINS as f64).collect(),
            positive: vec![0; Self::BINS],
            negative: vec![0; Self::BINS],
        };
        for v in values {
            if v == 0.0 {
                continue;
            }
            let bin = ((v.abs() * Self::BINS as f64).ceil() as usize).clamp(1, Self::BINS) - 1;
            if v > 0.0 {
                h.positive[bin] += 1;
            } else {
                h.negative[bin] += 1;
            }
        }
        h
    }
}

/// The first study's findings over all included participants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OverallFindings {
    pub participants: usize,
    /// Per-participant % of object rewards about the last action's object.
    pub pct_object_rewards_last_object: Option<Summary>,
    pub rewards_empty_container_shelf: u32,
    /// Participants who gave at least one such reward.
    pub participants_rewarding_empty_container: usize,
    pub rewards_per_action_by_quarter: [Option<Summary>; 4],
    /// Object rewards per participant, first against last quarter (hypothesis: fewer later).
    pub object_rewards_first_vs_last: Option<crate::stats::PairedComparison>,
    pub first_quarter_histogram: Histogram,
    pub pct_positive_rewards: Option<Summary>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Findings {
    pub participants: Vec<ParticipantFindings>,
    pub overall: OverallFindings,
}

/// One survey item by condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemReport {
    /// 1-based, as `q1`..`q18`.
    pub item: usize,
    pub by_condition: Vec<(Condition, Summary)>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemRow {
    pub item: usize,
    pub hypothesis: Hypothesis,
    pub n_a: usize,
    pub n_b: usize,
    pub comparison: Option<Comparison>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyTable {
    pub a: Condition,
    pub b: Condition,
    pub rows: Vec<ItemRow>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyReport {
    pub items: Vec<ItemReport>,
    pub tables: Vec<SurveyTable>,
}

/// Everything the researcher's analysis shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub request: Request,
    pub groups: Vec<GroupCount>,
    pub left_out: Vec<LeftOut>,
    pub tables: Vec<TableReport>,
    pub findings: Findings,
    pub survey: SurveyReport,
}

/// The survey item on useless actions is the one where the helped
/// condition should score lower; every other item asks for more.
pub fn survey_hypothesis(item: usize) -> Hypothesis {
    if item == 8 {
        Hypothesis::Less
    } else {
        Hypothesis::Greater
    }
}

/// The views a request asks for: one pair on every measure, or the source's
/// tables whose conditions are both enabled.
pub fn views(request: &Request) -> Vec<View> {
    match request.pair {
        Some((a, b)) => vec![View {
            a,
            b,
            rows: Measure::ALL
                .into_iter()
                .filter(|m| {
                    !matches!(m, Measure::PctGuidanceLow | Measure::PctGuidanceHigh)
                        || (a.has_guidance() && b.has_guidance())
                })
                .map(|m| {
                    let chosen = request.directions.iter().find(|(d, _)| *d == m).map(|(_, h)| *h);
                    (m, chosen.unwrap_or_else(|| default_hypothesis(m)))
                })
                .collect(),
        }],
        None => default_views()
            .into_iter()
            .filter(|v| request.conditions.contains(&v.a) && request.conditions.contains(&v.b))
            .collect(),
    }
}

/// Computes the whole analysis.
pub fn report(sessions: &[SessionInput], surveys: &[SurveyInput], request: &Request) -> Report {
    let mut left_out = Vec::new();
    let mut included: Vec<&SessionInput> = Vec::new();
    for s in sessions {
        let reason = match (&s.exclusion, s.finished_training || request.include_unfinished) {
            (Some(reason), _) => Some(format!("excluded: {reason}")),
            (None, false) => Some("did not finish training".to_owned()),
            (None, true) => None,
        };
        match reason {
            Some(reason) => left_out.push(LeftOut {
                session_id: s.session_id.clone(),
                condition: s.condition,
                reason,
            }),
            None => included.push(s),
        }
    }
    let groups = request
        .conditions
        .iter()
        .map(|&condition| {
            let all: Vec<&SessionInput> = sessions.iter().filter(|s| s.condition == condition).collect();
            GroupCount {
                condition,
                sessions: all.len(),
                included: included.iter().filter(|s| s.condition == condition).count(),
                excluded: all.iter().filter(|s| s.exclusion.is_some()).count(),
                unfinished: all
                    .iter()
                    .filter(|s| s.exclusion.is_none() && !s.finished_training && !request.include_unfinished)
                    .count(),
            }
        })
        .collect();
    let pairs: Vec<(Condition, &Measures)> = included.iter().map(|s| (s.condition, &s.measures)).collect();
    let views = views(request);
    let tables = views
        .iter()
        .map(|view| TableReport {
            a: view.a,
            b: view.b,
            rows: table(&pairs, view),
        })
        .collect();
    let included_ids: std::collections::HashSet<&str> =
        included.iter().map(|s| s.session_id.as_str()).collect();
    let surveys: Vec<&SurveyInput> = surveys
        .iter()
        .filter(|s| included_ids.contains(s.session_id.as_str()))
        .collect();
    Report {
        request: request.clone(),
        groups,
        left_out,
        tables,
        findings: findings(&included),
        survey: survey_report(&surveys, request, &views),
    }
}

fn findings(included: &[&SessionInput]) -> Findings {
    let participants: Vec<ParticipantFindings> = included
        .iter()
        .map(|s| {
            let m = &s.measures;
            ParticipantFindings {
                session_id: s.session_id.clone(),
                condition: s.condition,
                object_rewards: m.object_rewards,
                pct_object_rewards_last_object: m.pct_object_rewards_last_object,
                rewards_empty_container_shelf: m.rewards_empty_container_shelf,
                rewards_per_action_by_quarter: m.rewards_per_action_by_quarter,
                object_rewards_first_quarter: m.object_rewards_first_quarter,
                object_rewards_last_quarter: m.object_rewards_last_quarter,
                pct_positive_rewards: m.pct_positive_rewards,
            }
        })
        .collect();
    let summary = |values: Vec<f64>| Summary::of(&values);
    let first: Vec<f64> = participants
        .iter()
        .map(|p| f64::from(p.object_rewards_first_quarter))
        .collect();
    let last: Vec<f64> = participants
        .iter()
        .map(|p| f64::from(p.object_rewards_last_quarter))
        .collect();
    let overall = OverallFindings {
        participants: participants.len(),
        pct_object_rewards_last_object: summary(
            participants
                .iter()
                .filter_map(|p| p.pct_object_rewards_last_object)
                .collect(),
        ),
        rewards_empty_container_shelf: participants.iter().map(|p| p.rewards_empty_container_shelf).sum(),
        participants_rewarding_empty_container: participants
            .iter()
            .filter(|p| p.rewards_empty_container_shelf > 0)
            .count(),
        rewards_per_action_by_quarter: std::array::from_fn(|q| {
            summary(
                participants
                    .iter()
                    .filter_map(|p| p.rewards_per_action_by_quarter[q])
                    .collect(),
            )
        }),
        object_rewards_first_vs_last: crate::stats::paired(&first, &last, Hypothesis::Less),
        first_quarter_histogram: Histogram::of(
            included
                .iter()
                .flat_map(|s| s.measures.first_quarter_rewards.iter().copied()),
        ),
        pct_positive_rewards: summary(
            participants
                .iter()
                .filter_map(|p| p.pct_positive_rewards)
                .collect(),
        ),
    };
    Findings {
        participants,
        overall,
    }
}

fn survey_report(surveys: &[&SurveyInput], request: &Request, views: &[View]) -> SurveyReport {
    let items = surveys.iter().map(|s| s.answers.len()).max().unwrap_or(0);
    let answers = |condition: Condition, item: usize| -> Vec<f64> {
        surveys
            .iter()
            .filter(|s| s.condition == condition)
            .filter_map(|s| s.answers.get(item).map(|&a| f64::from(a)))
            .collect()
    };
    let item_reports = (0..items)
        .map(|i| ItemReport {
            item: i + 1,
            by_condition: request
                .conditions
                .iter()
                .filter_map(|&c| Summary::of(&answers(c, i)).map(|s| (c, s)))
                .collect(),
        })
        .collect();
    let tables = views
        .iter()
        .map(|view| SurveyTable {
            a: view.a,
            b: view.b,
            rows: (0..items)
                .map(|i| {
                    let (a, b) = (answers(view.a, i), answers(view.b, i));
                    let hypothesis = survey_hypothesis(i + 1);
                    ItemRow {
                        item: i + 1,
                        hypothesis,
                        n_a: a.len(),
                        n_b: b.len(),
                        comparison: compare(&a, &b, hypothesis),
                    }
                })
                .collect(),
        })
        .collect();
    SurveyReport {
        items: item_reports,
        tables,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_sizes_fall_into_their_bins() {
        let h = Histogram::of([1.0, 0.1, -0.2, -0.21, 0.0, -1.0, 0.5]);
        assert_eq!(h.positive, vec![1, 0, 1, 0, 1]);
        assert_eq!(h.negative, vec![1, 1, 0, 0, 1]);
    }

    #[test]
    fn a_pair_is_compared_on_every_measure_that_applies_to_it() {
        let request = Request {
            pair: Some((Condition::Baseline, Condition::Undo)),
            include_unfinished: false,
            conditions: Condition::ALL.to_vec(),
            directions: vec![(Measure::Actions, Hypothesis::Greater)],
        };
        let view = &views(&request)[0];
        assert!(view.rows.iter().all(|(m, _)| *m != Measure::PctGuidanceLow));
        assert!(view.rows.iter().any(|(m, _)| *m == Measure::ActionsToGoal));
        assert!(view.rows.contains(&(Measure::Actions, Hypothesis::Greater)));
        assert!(view.rows.contains(&(Measure::Trials, Hypothesis::Less)));
    }
}
