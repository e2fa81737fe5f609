//! The source's comparison tables: which measures each pair of conditions
//! is compared on, and in which direction the hypothesis points. Beside the
//! source's pooled t-test, each row has a rank test and a permutation test
//! (the counts are skewed and capped), and its p adjusted for the other
//! rows of its table (Holm; Benjamini–Hochberg).

use serde::{Deserialize, Serialize};

use crate::adjust::{benjamini_hochberg, holm};
use crate::ranks::{PermutationTest, RankTest, mann_whitney, permutation};
use crate::stats::{Comparison, Hypothesis, Summary, compare};
use shared::learner::Condition;
use shared::measures::{Measure, Measures};

/// The permutation test's random splits per row unless a request says otherwise.
pub const DEFAULT_RESAMPLES: u64 = 10_000;

fn default_resamples() -> u64 {
    DEFAULT_RESAMPLES
}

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
    /// Mann–Whitney U of B against A; `None` when a group has no value.
    pub rank: Option<RankTest>,
    /// Permutation test of mean B − mean A; `None` when a group has no
    /// value, or the table was computed without resamples.
    pub permutation: Option<PermutationTest>,
    /// The pooled test's p, Holm-adjusted within the table (the rows with a
    /// defined p); `None` outside the family.
    pub p_holm: Option<f64>,
    /// The pooled test's p, Benjamini–Hochberg-adjusted within the table.
    pub p_bh: Option<f64>,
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

/// The permutation test's seed for one row of one table: FNV-1a of
/// `<kind>:<a>:<b>:<name>` (`kind` is `measure` or `survey`, `name` the
/// measure's column or `q<i>`), so that the same comparison always draws the
/// same splits and a report is repeatable.
pub fn row_seed(kind: &str, a: Condition, b: Condition, name: &str) -> u64 {
    format!("{kind}:{a}:{b}:{name}")
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325, |h, byte| {
            (h ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3)
        })
}

/// The permutation test with `resamples` random splits; none for 0.
fn permutation_test(
    a: &[f64],
    b: &[f64],
    hypothesis: Hypothesis,
    resamples: u64,
    seed: u64,
) -> Option<PermutationTest> {
    if resamples == 0 {
        return None;
    }
    permutation(a, b, hypothesis, resamples, seed)
}

/// One permutation test a table asks for: a row's two groups (in the
/// sessions' order), its hypothesis, the resamples and the row's seed. Its
/// result is a function of these alone, so [`report_with`] can hand a
/// report's tests to its caller to run as it likes (on several threads, or
/// from results it kept) and the report is the same.
#[derive(Debug, Clone, PartialEq)]
pub struct PermutationJob {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub hypothesis: Hypothesis,
    pub resamples: u64,
    pub seed: u64,
}

impl PermutationJob {
    /// The test, as [`table`] and [`report`] compute it; none without resamples.
    pub fn run(&self) -> Option<PermutationTest> {
        permutation_test(&self.a, &self.b, self.hypothesis, self.resamples, self.seed)
    }
}

/// Runs the jobs one after another, in order.
fn run_each(jobs: &[PermutationJob]) -> Vec<Option<PermutationTest>> {
    jobs.iter().map(PermutationJob::run).collect()
}

/// A row of a family of tests (a measures table, a survey table's items),
/// whose pooled p is adjusted for the others.
trait InFamily {
    fn p(&self) -> Option<f64>;
    fn set_adjusted(&mut self, p_holm: Option<f64>, p_bh: Option<f64>);
}

impl InFamily for Row {
    fn p(&self) -> Option<f64> {
        self.comparison.map(|c| c.p)
    }

    fn set_adjusted(&mut self, p_holm: Option<f64>, p_bh: Option<f64>) {
        (self.p_holm, self.p_bh) = (p_holm, p_bh);
    }
}

impl InFamily for ItemRow {
    fn p(&self) -> Option<f64> {
        self.comparison.map(|c| c.p)
    }

    fn set_adjusted(&mut self, p_holm: Option<f64>, p_bh: Option<f64>) {
        (self.p_holm, self.p_bh) = (p_holm, p_bh);
    }
}

/// Holm and Benjamini–Hochberg adjustments within one family of rows; a row
/// without a p (`None`, or NaN) is not in the family and gets `None`.
fn adjust_within<R: InFamily>(rows: &mut [R]) {
    let family: Vec<f64> = rows.iter().map(|r| r.p().unwrap_or(f64::NAN)).collect();
    let defined = |v: f64| v.is_finite().then_some(v);
    let adjusted = holm(&family).into_iter().zip(benjamini_hochberg(&family));
    for (row, (h, bh)) in rows.iter_mut().zip(adjusted) {
        row.set_adjusted(defined(h), defined(bh));
    }
}

/// Computes one table over sessions given as (condition, measures).
/// `resamples` random splits for each row's permutation test (an exact test
/// when there are fewer splits than that); 0 skips the permutation test (a
/// simulation of thousands of sessions per group does not need it).
pub fn table(sessions: &[(Condition, &Measures)], view: &View, resamples: u64) -> Vec<Row> {
    let mut jobs = Vec::new();
    let mut rows = table_rows(sessions, view, resamples, &mut jobs);
    for (row, test) in rows.iter_mut().zip(run_each(&jobs)) {
        row.permutation = test;
    }
    rows
}

/// A table without its permutation tests, which are pushed onto `jobs`,
/// one per row in the rows' order.
fn table_rows(
    sessions: &[(Condition, &Measures)],
    view: &View,
    resamples: u64,
    jobs: &mut Vec<PermutationJob>,
) -> Vec<Row> {
    let mut rows: Vec<Row> = view
        .rows
        .iter()
        .map(|&(measure, hypothesis)| {
            let a = values(sessions.iter().copied(), view.a, measure);
            let b = values(sessions.iter().copied(), view.b, measure);
            let seed = row_seed("measure", view.a, view.b, measure.column());
            let row = Row {
                measure,
                hypothesis,
                n_a: a.len(),
                n_b: b.len(),
                comparison: compare(&a, &b, hypothesis),
                rank: mann_whitney(&a, &b, hypothesis),
                permutation: None,
                p_holm: None,
                p_bh: None,
            };
            jobs.push(PermutationJob {
                a,
                b,
                hypothesis,
                resamples,
                seed,
            });
            row
        })
        .collect();
    adjust_within(&mut rows);
    rows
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
    /// Random splits of each row's permutation test (exact when there are
    /// fewer splits); 0 skips it.
    #[serde(default = "default_resamples")]
    pub resamples: u64,
    /// The one-tailed hypothesis of each survey item, in order (a study's
    /// own questionnaire's Likert items); empty: the source's
    /// ([`survey_hypothesis`]).
    #[serde(default)]
    pub survey_directions: Vec<Hypothesis>,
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
    /// The item's wording, as the study asked it; `None` when the caller
    /// had no statement for it.
    pub statement: Option<String>,
    pub by_condition: Vec<(Condition, Summary)>,
}

/// One survey item of a table; the adjustments are within the table's items.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemRow {
    pub item: usize,
    pub statement: Option<String>,
    pub hypothesis: Hypothesis,
    pub n_a: usize,
    pub n_b: usize,
    pub comparison: Option<Comparison>,
    pub rank: Option<RankTest>,
    pub permutation: Option<PermutationTest>,
    pub p_holm: Option<f64>,
    pub p_bh: Option<f64>,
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

/// Computes the whole analysis. `statements` are the questionnaire's
/// statements in the order of the answers (item i's is `statements[i - 1]`);
/// an item without one has no `statement`.
pub fn report(
    sessions: &[SessionInput],
    surveys: &[SurveyInput],
    statements: &[String],
    request: &Request,
) -> Report {
    report_with(sessions, surveys, statements, request, run_each)
}

/// [`report`], with its permutation tests (most of its work) run by `run`:
/// it gets every test the report needs and returns their results in the
/// same order, each `job.run()`, computed however it likes.
pub fn report_with(
    sessions: &[SessionInput],
    surveys: &[SurveyInput],
    statements: &[String],
    request: &Request,
    run: impl FnOnce(&[PermutationJob]) -> Vec<Option<PermutationTest>>,
) -> Report {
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
    let mut jobs = Vec::new();
    let mut tables: Vec<TableReport> = views
        .iter()
        .map(|view| TableReport {
            a: view.a,
            b: view.b,
            rows: table_rows(&pairs, view, request.resamples, &mut jobs),
        })
        .collect();
    let included_ids: std::collections::HashSet<&str> =
        included.iter().map(|s| s.session_id.as_str()).collect();
    let surveys: Vec<&SurveyInput> = surveys
        .iter()
        .filter(|s| included_ids.contains(s.session_id.as_str()))
        .collect();
    let mut survey = survey_report(&surveys, statements, request, &views, &mut jobs);
    // The tests, in the order they were asked for: the tables' rows, then
    // the survey tables' items.
    let tests = run(&jobs);
    assert_eq!(tests.len(), jobs.len(), "one result per permutation test");
    let slots = tables
        .iter_mut()
        .flat_map(|t| t.rows.iter_mut().map(|r| &mut r.permutation))
        .chain(
            survey
                .tables
                .iter_mut()
                .flat_map(|t| t.rows.iter_mut().map(|r| &mut r.permutation)),
        );
    for (slot, test) in slots.zip(tests) {
        *slot = test;
    }
    Report {
        request: request.clone(),
        groups,
        left_out,
        tables,
        findings: findings(&included),
        survey,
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

fn survey_report(
    surveys: &[&SurveyInput],
    statements: &[String],
    request: &Request,
    views: &[View],
    jobs: &mut Vec<PermutationJob>,
) -> SurveyReport {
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
            statement: statements.get(i).cloned(),
            by_condition: request
                .conditions
                .iter()
                .filter_map(|&c| Summary::of(&answers(c, i)).map(|s| (c, s)))
                .collect(),
        })
        .collect();
    let tables = views
        .iter()
        .map(|view| {
            let mut rows: Vec<ItemRow> = (0..items)
                .map(|i| {
                    let (a, b) = (answers(view.a, i), answers(view.b, i));
                    let hypothesis = if request.survey_directions.is_empty() {
                        survey_hypothesis(i + 1)
                    } else {
                        request
                            .survey_directions
                            .get(i)
                            .copied()
                            .unwrap_or(Hypothesis::Greater)
                    };
                    let seed = row_seed("survey", view.a, view.b, &format!("q{}", i + 1));
                    let row = ItemRow {
                        item: i + 1,
                        statement: statements.get(i).cloned(),
                        hypothesis,
                        n_a: a.len(),
                        n_b: b.len(),
                        comparison: compare(&a, &b, hypothesis),
                        rank: mann_whitney(&a, &b, hypothesis),
                        permutation: None,
                        p_holm: None,
                        p_bh: None,
                    };
                    jobs.push(PermutationJob {
                        a,
                        b,
                        hypothesis,
                        resamples: request.resamples,
                        seed,
                    });
                    row
                })
                .collect();
            adjust_within(&mut rows);
            SurveyTable {
                a: view.a,
                b: view.b,
                rows,
            }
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
            resamples: DEFAULT_RESAMPLES,
            survey_directions: Vec::new(),
        };
        let view = &views(&request)[0];
        assert!(view.rows.iter().all(|(m, _)| *m != Measure::PctGuidanceLow));
        assert!(view.rows.iter().any(|(m, _)| *m == Measure::ActionsToGoal));
        assert!(view.rows.contains(&(Measure::Actions, Hypothesis::Greater)));
        assert!(view.rows.contains(&(Measure::Trials, Hypothesis::Less)));
    }

    /// A tested session with these counts (everything else undefined or 0).
    fn session(trials: u32, actions: u32, failures: u32, actions_to_goal: Option<u32>) -> Measures {
        Measures {
            stage: shared::LogStage::Tested,
            trials,
            actions,
            failures,
            failures_before_goal: failures,
            actions_to_goal,
            states: actions / 2 + 1,
            pct_good_states: None,
            pct_guidance_low: None,
            pct_guidance_high: None,
            rewards_per_action: None,
            pct_positive_rewards: None,
            object_rewards: 0,
            pct_object_rewards_last_object: None,
            rewards_empty_container_shelf: 0,
            test_outcome: None,
            test_steps: None,
            score: None,
            training_seconds: None,
            rewards_per_action_by_quarter: [None; 4],
            object_rewards_first_quarter: 0,
            object_rewards_last_quarter: 0,
            first_quarter_rewards: Vec::new(),
        }
    }

    /// Baseline sessions reach the goal; guidance sessions never do, so
    /// their `actions_to_goal` row has no comparison.
    /// The sessions of [`groups`], every one finished and kept, as `s0`, `s1`, ….
    fn finished_sessions() -> Vec<SessionInput> {
        groups()
            .into_iter()
            .enumerate()
            .map(|(i, (condition, measures))| SessionInput {
                session_id: format!("s{i}"),
                condition,
                finished_training: true,
                exclusion: None,
                measures,
            })
            .collect()
    }

    fn groups() -> Vec<(Condition, Measures)> {
        let baseline = [(9, 120, 4), (7, 95, 3), (11, 140, 6), (8, 101, 2), (10, 133, 5)];
        let guidance = [(6, 80, 1), (8, 99, 3), (5, 71, 2), (7, 90, 2), (6, 77, 0)];
        baseline
            .iter()
            .map(|&(t, a, f)| (Condition::Baseline, session(t, a, f, Some(a / 2))))
            .chain(
                guidance
                    .iter()
                    .map(|&(t, a, f)| (Condition::Guidance, session(t, a, f, None))),
            )
            .collect()
    }

    fn view() -> View {
        use Measure::*;
        View {
            a: Condition::Baseline,
            b: Condition::Guidance,
            rows: vec![
                (Trials, Hypothesis::Less),
                (ActionsToGoal, Hypothesis::Less),
                (Actions, Hypothesis::Less),
                (Failures, Hypothesis::Less),
                (States, Hypothesis::Greater),
            ],
        }
    }

    #[test]
    fn adjusted_p_values_are_those_of_the_tables_p_column_without_the_rows_lacking_a_comparison() {
        let groups = groups();
        let pairs: Vec<(Condition, &Measures)> = groups.iter().map(|(c, m)| (*c, m)).collect();
        let rows = table(&pairs, &view(), 1000);
        let without = &rows[1];
        assert_eq!((without.measure, without.n_b), (Measure::ActionsToGoal, 0));
        assert!(without.comparison.is_none() && without.rank.is_none() && without.permutation.is_none());
        assert_eq!((without.p_holm, without.p_bh), (None, None));

        // The family: the p column of the four rows with a comparison.
        let compared: Vec<&Row> = rows.iter().filter(|r| r.comparison.is_some()).collect();
        assert_eq!(compared.len(), 4);
        let p: Vec<f64> = compared.iter().map(|r| r.comparison.unwrap().p).collect();
        assert!(p.iter().all(|p| p.is_finite()));
        let (expected_holm, expected_bh) = (holm(&p), benjamini_hochberg(&p));
        for (i, row) in compared.iter().enumerate() {
            assert_eq!(row.p_holm, Some(expected_holm[i]), "Holm of {:?}", row.measure);
            assert_eq!(row.p_bh, Some(expected_bh[i]), "BH of {:?}", row.measure);
            assert!(row.p_holm.unwrap() >= p[i] && row.p_bh.unwrap() >= p[i]);
            assert!(row.rank.is_some() && row.permutation.is_some());
        }
        // Had the row without a comparison counted, Holm's smallest p would be
        // multiplied by five, not four.
        let smallest = p.iter().copied().fold(f64::INFINITY, f64::min);
        let adjusted = compared
            .iter()
            .find(|r| r.comparison.unwrap().p == smallest)
            .and_then(|r| r.p_holm)
            .unwrap();
        assert!(
            (adjusted - (4.0 * smallest).min(1.0)).abs() < 1e-12,
            "{adjusted} for {smallest}"
        );
    }

    #[test]
    fn the_permutation_p_is_repeatable_and_skipped_without_resamples() {
        let groups = groups();
        let pairs: Vec<(Condition, &Measures)> = groups.iter().map(|(c, m)| (*c, m)).collect();
        let first = table(&pairs, &view(), 200);
        let again = table(&pairs, &view(), 200);
        assert_eq!(first, again);
        for row in first.iter().filter(|r| r.n_a > 0 && r.n_b > 0) {
            let test = row.permutation.expect("a permutation test");
            assert!((0.0..=1.0).contains(&test.p), "{:?}", row.measure);
        }
        assert!(table(&pairs, &view(), 0).iter().all(|r| r.permutation.is_none()));
        // Each row draws its own splits, and the same comparison the same ones.
        let seeds: std::collections::HashSet<u64> = Measure::ALL
            .iter()
            .map(|m| row_seed("measure", Condition::Baseline, Condition::Guidance, m.column()))
            .collect();
        assert_eq!(seeds.len(), Measure::ALL.len());
        assert_ne!(
            row_seed("measure", Condition::Baseline, Condition::Guidance, "trials"),
            row_seed("measure", Condition::Baseline, Condition::Undo, "trials")
        );
    }

    #[test]
    fn a_survey_table_is_one_family_of_items_with_their_statements() {
        let sessions = finished_sessions();
        let items = shared::api::SURVEY_ITEMS;
        let surveys: Vec<SurveyInput> = sessions
            .iter()
            .enumerate()
            .map(|(i, s)| SurveyInput {
                session_id: s.session_id.clone(),
                condition: s.condition,
                answers: (0..items)
                    .map(|q| 1 + ((i * 3 + q * (i % 4 + 1)) % 7) as u8)
                    .collect(),
            })
            .collect();
        let statements: Vec<String> = (1..=items).map(|q| format!("Statement {q}.")).collect();
        let request = Request {
            pair: Some((Condition::Baseline, Condition::Guidance)),
            include_unfinished: false,
            conditions: vec![Condition::Baseline, Condition::Guidance],
            directions: Vec::new(),
            resamples: 500,
            survey_directions: Vec::new(),
        };
        let report = report(&sessions, &surveys, &statements, &request);
        // Repeatable (NaN, where a group has no spread, is never `==`: compare the text).
        let again = super::report(&sessions, &surveys, &statements, &request);
        assert_eq!(format!("{report:?}"), format!("{again:?}"));
        assert_eq!(report.survey.items.len(), items);
        assert_eq!(report.survey.items[4].statement.as_deref(), Some("Statement 5."));
        let table = &report.survey.tables[0];
        assert_eq!(table.rows.len(), items);
        assert_eq!(table.rows[17].statement.as_deref(), Some("Statement 18."));
        let p: Vec<Option<f64>> = table.rows.iter().map(|r| r.comparison.map(|c| c.p)).collect();
        let family: Vec<f64> = p.iter().map(|p| p.unwrap_or(f64::NAN)).collect();
        let (expected_holm, expected_bh) = (holm(&family), benjamini_hochberg(&family));
        for (i, row) in table.rows.iter().enumerate() {
            assert_eq!(
                row.p_holm,
                expected_holm[i].is_finite().then_some(expected_holm[i])
            );
            assert_eq!(row.p_bh, expected_bh[i].is_finite().then_some(expected_bh[i]));
        }
        // Without statements, the items have none.
        let bare = super::report(&sessions, &surveys, &[], &request);
        assert!(bare.survey.items.iter().all(|i| i.statement.is_none()));
    }

    #[test]
    fn a_report_whose_tests_run_elsewhere_is_the_same_report() {
        let sessions = finished_sessions();
        let surveys: Vec<SurveyInput> = sessions
            .iter()
            .enumerate()
            .map(|(i, s)| SurveyInput {
                session_id: s.session_id.clone(),
                condition: s.condition,
                answers: (0..shared::api::SURVEY_ITEMS)
                    .map(|q| 1 + ((i * 5 + q) % 7) as u8)
                    .collect(),
            })
            .collect();
        let request = Request {
            pair: Some((Condition::Baseline, Condition::Guidance)),
            include_unfinished: false,
            conditions: vec![Condition::Baseline, Condition::Guidance],
            directions: Vec::new(),
            // More splits than these groups have: random ones.
            resamples: 100,
            survey_directions: Vec::new(),
        };
        let expected = report(&sessions, &surveys, &[], &request);
        let mut asked = Vec::new();
        // Run last to first, as another thread might finish them.
        let elsewhere = report_with(&sessions, &surveys, &[], &request, |jobs| {
            asked = jobs.to_vec();
            let mut tests: Vec<_> = jobs.iter().rev().map(PermutationJob::run).collect();
            tests.reverse();
            tests
        });
        assert_eq!(format!("{elsewhere:?}"), format!("{expected:?}"));
        let rows = expected.tables[0].rows.len() + expected.survey.tables[0].rows.len();
        assert_eq!(asked.len(), rows, "one test per row and item");
        assert!(
            expected.tables[0]
                .rows
                .iter()
                .any(|r| r.permutation.is_some_and(|p| !p.exact))
        );
        // Each job is its row's test: the first a measure's, the last an item's.
        let first = &expected.tables[0].rows[0];
        assert_eq!(
            (asked[0].hypothesis, asked[0].a.len()),
            (first.hypothesis, first.n_a)
        );
        assert_eq!(asked[0].run(), first.permutation);
        let last = expected.survey.tables[0].rows.last().unwrap();
        assert_eq!(asked[rows - 1].run(), last.permutation);
        assert_eq!(
            asked[rows - 1].seed,
            row_seed("survey", Condition::Baseline, Condition::Guidance, "q18")
        );
    }

    #[test]
    fn a_request_without_resamples_gets_the_default() {
        let request: Request = serde_json::from_value(serde_json::json!({
            "pair": null,
            "include_unfinished": false,
            "conditions": ["baseline"],
        }))
        .unwrap();
        assert_eq!(request.resamples, DEFAULT_RESAMPLES);
    }
}
