//! The exports: fixed column orders, the codebook that describes every
//! column, and the row formatting (tidy, UTC ISO-8601 times, undefined
//! values as empty cells). `http::csv` streams them.

use shared::{Event, EventKind, Measure, Measures};

use futures_util::stream::{self, BoxStream, Stream, StreamExt};

use crate::config::questionnaire::Item;
use crate::config::{Amount, BonusRule, Questionnaire, StudyConfig};
use crate::store::StoreError;
use crate::store::annotations::AnnotationExport;
use crate::store::questionnaires::AnswerRow;
use crate::store::{
    AuditRow, EventExport, ParticipantRow, RaffleEntryRow, SessionExport, SessionFlags, SurveyExport,
};
pub use crate::text::text_cell;

/// The version of the exports' layout; it changes whenever a column's
/// meaning, order or type changes. Every export carries it in the
/// `X-Schema-Version` header, and the codebook in a column. Version 2:
/// free-text cells that a spreadsheet would run get a leading `'` ([`text_cell`]).
/// Version 3: `sessions.csv` ends with `rehearsal`. Version 4: then `language`.
/// Version 5: `participants.csv` ends with `score`, `bonus` and
/// `attention_failed`; `survey_answers.csv`.
/// Version 6: every export of sessions' rows (sessions, events, measures,
/// surveys, participants, annotations) ends with `preview`, `pilot`, `period`.
pub const SCHEMA_VERSION: &str = "6";

/// One column of an export, as the codebook describes it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Column {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: &'static str,
    pub unit: &'static str,
    pub meaning: String,
}

fn col(name: &str, kind: &'static str, unit: &'static str, meaning: &str) -> Column {
    Column {
        name: name.to_owned(),
        kind,
        unit,
        meaning: meaning.to_owned(),
    }
}

/// A codebook table, one column a line: `name, type, unit => meaning;`
/// (the meaning a `&str` or a `String`).
macro_rules! columns {
    ($($name:expr, $kind:expr, $unit:expr => $meaning:expr;)*) => {
        vec![$(col($name, $kind, $unit, &$meaning)),*]
    };
}

const TIME: &str = "UTC ISO 8601";

/// The codebook's word on [`text_cell`].
const FORMULA_NOTE: &str = "Text that starts with =, +, -, @, a tab or a carriage return is written \
                            with a leading ' so that a spreadsheet does not run it as a formula; \
                            drop that ' to get the text as written.";

pub fn sessions_columns() -> Vec<Column> {
    let mut cols = columns![
        "session_id", "string", "" => "The session's random id.";
        "condition", "string", "" => "The learner: baseline, guidance, gaze-guide or undo.";
        "variant", "string", "" => "The kitchen: online or lab.";
        "stage", "string", "" => "consented, training, testing, tested or surveyed.";
        "seed", "integer", "" => "The agent's random seed, drawn at consent.";
        "created_at", "datetime", TIME => "Consent (session created), server time.";
        "last_seen_at", "datetime", TIME => "The last request of the session, server time.";
        "started_at", "datetime", TIME => "Receipt of the batch with `start`; empty before.";
        "ready_at", "datetime", TIME => "Receipt of the batch with `ready`; empty before.";
        "tested_at", "datetime", TIME => "Receipt of the batch with `test_end`; empty before.";
        "surveyed_at", "datetime", TIME => "Receipt of the questionnaire; empty before.";
        "events", "integer", "events" => "Events stored.";
        "batches", "integer", "batches" => "Batches stored.";
        "abandoned", "boolean", "" => "Not finished and not seen within the abandonment timeout at export time.";
        "raffle_entered", "boolean", "" => "Whether the participant entered the raffle (the entry itself is unlinkable).";
        "excluded", "boolean", "" => "Excluded from analyses by the researcher.";
        "exclusion_reason", "string", "" => format!("The researcher's reason; empty if not excluded. {FORMULA_NOTE}");
        "excluded_at", "datetime", TIME => "When the exclusion was set; empty if not excluded.";
        "assignment_policy", "string", "" => "balanced or random.";
        "assignment_counts", "json", "sessions" => "The counting sessions per condition the assignment saw.";
        "assignment_candidates", "json", "" => "The conditions the assignment drew from.";
        "assignment_draw", "integer", "" => "The random draw: an index into assignment_candidates (0-based).";
        "rehearsal", "boolean", "" => "Created while the study was a rehearsal: simulated participants whose event times may run ahead of the server's clock. Not data of a real study.";
        "language", "string", "" => "The language the participant saw at consent, and so, unless they chose another with the page's `?lang=`, throughout: a shipped language's tag (`en` English, `de` German; `docs/languages.md`).";
    ];
    cols.extend(flag_columns());
    cols
}

/// What every export of sessions ends with: whether the session is a
/// researcher's preview or a pilot, and its study period.
fn flag_columns() -> Vec<Column> {
    columns![
        "preview", "boolean", "" => "A researcher's preview of a condition (from the admin page's preview links): counted nowhere (not in the counts, the balance, the target, the analysis or the raffle). Not data of a participant.";
        "pilot", "boolean", "" => "Created while the study was a pilot (`pilot = true`); left out of the analysis.";
        "period", "integer", "" => "The study period the session belongs to: 1, then one more at each \"start a new study period\". Sessions of an earlier period are archived: kept and exported, out of the counts, the balance and the analysis.";
    ]
}

/// The cells of [`flag_columns`].
pub fn flag_cells(flags: SessionFlags) -> [String; 3] {
    [
        boolean(flags.preview),
        boolean(flags.pilot),
        flags.period.to_string(),
    ]
}

pub fn events_columns() -> Vec<Column> {
    let mut cols = columns![
        "session_id", "string", "" => "The session's random id.";
        "condition", "string", "" => "The session's condition.";
        "index", "integer", "" => "Position of the event in the session's log (0-based).";
        "seq", "integer", "" => "The batch that brought the event.";
        "type", "string", "" => "start, action, reward, guidance, gaze, ready, test_end, goal, disaster or trial_start.";
        "step", "integer", "actions" => "Actions taken in the session before the event.";
        "t_ms", "integer", "ms" => "Client time since the session began.";
        "received_at", "datetime", TIME => "Server receive time of the event's batch.";
        "action", "string", "" => "action: go:left, go:right, pick_up:<o>, put_down:<o>, use:<o>:<t>.";
        "a_star", "integer", "actions" => "action: the size of A* when chosen.";
        "chosen_by", "string", "" => "action: default, guidance, undo or greedy.";
        "value", "number", "" => "reward: the human reward, -1 to 1.";
        "object", "string", "" => "reward (optional), guidance, gaze: the object named.";
        "ms", "integer", "ms" => "gaze: the gaze's duration.";
        "test_outcome", "string", "" => "test_end: goal, disaster or truncated (checked by replay).";
        "test_steps", "integer", "actions" => "test_end: the test's actions (checked by replay).";
        "test_score", "integer", "points" => "test_end: the score (checked by replay).";
        "trial", "integer", "" => "Replay: the training trial the event belongs to (1-based; 0 before start).";
        "transition", "string", "" => "Replay, action: continue, goal or disaster.";
        "seen", "boolean", "" => "Replay, guidance: whether the agent could see the object.";
        "state", "string", "" => "Replay: the world's state after the event (State::describe).";
        "stage", "string", "" => "Replay: the log's stage after the event.";
    ];
    cols.extend(flag_columns());
    cols
}

/// The measures of `shared`, in `docs/api.md`'s order.
fn measure_columns() -> Vec<(Option<Measure>, Column)> {
    let m = |measure: Measure, kind: &'static str, unit: &'static str, meaning: &str| {
        (Some(measure), col(measure.column(), kind, unit, meaning))
    };
    use Measure::*;
    vec![
        m(
            Trials,
            "integer",
            "trials",
            "Training trials with at least one action.",
        ),
        m(Actions, "integer", "actions", "Training actions."),
        m(Failures, "integer", "trials", "F: trials ended by a disaster."),
        m(
            FailuresBeforeGoal,
            "integer",
            "trials",
            "Disasters before the first goal (all of F without a goal).",
        ),
        m(
            ActionsToGoal,
            "integer",
            "actions",
            "Actions up to and including the first goal; empty without a goal.",
        ),
        m(
            States,
            "integer",
            "states",
            "Distinct states occupied (s0 and every state after an action).",
        ),
        m(
            PctGoodStates,
            "number",
            "%",
            "Share of actions whose resulting state is Good; empty without actions.",
        ),
        m(
            PctGuidanceLow,
            "number",
            "%",
            "Share of pre-action phases with |A*| <= 3 with seen guidance; empty outside guidance conditions.",
        ),
        m(
            PctGuidanceHigh,
            "number",
            "%",
            "Share of pre-action phases with |A*| >= 3 with seen guidance; empty outside guidance conditions.",
        ),
        m(
            RewardsPerAction,
            "number",
            "rewards/action",
            "Human rewards per training action; empty without actions.",
        ),
        m(
            PctPositiveRewards,
            "number",
            "%",
            "Share of human rewards above 0; empty without rewards.",
        ),
        m(
            ObjectRewards,
            "integer",
            "rewards",
            "Rewards that named an object.",
        ),
        m(
            PctObjectRewardsLastObject,
            "number",
            "%",
            "Share of object rewards about an object the last action involved; empty without any.",
        ),
        m(
            RewardsEmptyContainerShelf,
            "integer",
            "rewards",
            "Object rewards to an empty bowl or tray on the shelf while the agent is at the shelf.",
        ),
        (
            None,
            col(
                "test_outcome",
                "string",
                "",
                "goal, disaster or truncated; empty before the test ended.",
            ),
        ),
        m(
            TestSteps,
            "integer",
            "actions",
            "Actions of the test; empty before it ended.",
        ),
        m(
            Score,
            "integer",
            "points",
            "The test's score; empty before it ended.",
        ),
        m(
            TrainingSeconds,
            "number",
            "s",
            "Client time from Start to Ready; empty before Ready.",
        ),
    ]
}

pub fn measures_columns() -> Vec<Column> {
    let mut cols = columns![
        "session_id", "string", "" => "The session's random id.";
        "condition", "string", "" => "The session's condition.";
        "variant", "string", "" => "The kitchen: online or lab.";
        "stage", "string", "" => "The session's stage at export time.";
        "excluded", "boolean", "" => "Excluded from analyses by the researcher (see sessions.csv for the reason).";
    ];
    cols.extend(measure_columns().into_iter().map(|(_, c)| c));
    for q in 1..=4 {
        cols.push(col(
            &format!("rewards_per_action_q{q}"),
            "number",
            "rewards/action",
            &format!("Human rewards per action in quarter {q} of training (by action count); empty without actions there."),
        ));
    }
    cols.push(col(
        "object_rewards_first_quarter",
        "integer",
        "rewards",
        "Object rewards in the first quarter of training.",
    ));
    cols.push(col(
        "object_rewards_last_quarter",
        "integer",
        "rewards",
        "Object rewards in the last quarter of training.",
    ));
    cols.extend(flag_columns());
    cols
}

pub fn surveys_columns(study: &StudyConfig) -> Vec<Column> {
    if let Some(q) = &study.questionnaire {
        return own_surveys_columns(q);
    }
    let mut cols = columns![
        "session_id", "string", "" => "The session's random id.";
        "condition", "string", "" => "The session's condition.";
        "submitted_at", "datetime", TIME => "Receipt of the questionnaire.";
    ];
    for (i, item) in study.survey.iter().enumerate() {
        cols.push(col(
            &format!("q{}", i + 1),
            "integer",
            "1-7",
            &format!(
                "[{}] \"{}\" 1 = strongly disagree, 7 = strongly agree.",
                item.topic, item.text
            ),
        ));
    }
    cols.push(col(
        "comment",
        "string",
        "",
        &format!("The optional free comment. {FORMULA_NOTE}"),
    ));
    cols.extend(flag_columns());
    cols
}

/// `surveys.csv` of a study's own questionnaire: one column per item id,
/// in the questionnaire's order, then `attention_failed` if it has checks.
fn own_surveys_columns(q: &Questionnaire) -> Vec<Column> {
    let mut cols = columns![
        "session_id", "string", "" => "The session's random id.";
        "condition", "string", "" => "The session's condition.";
        "submitted_at", "datetime", TIME => "Receipt of the questionnaire.";
    ];
    for (page, item) in q.items() {
        let (kind, unit, what) = match item {
            Item::Likert { points, labels, .. } => (
                "integer",
                "points",
                format!("1 to {points}; labels: {}.", labels.join(" / ")),
            ),
            Item::Single { options, .. } => ("string", "", format!("One of: {}.", options.join(" / "))),
            Item::Multiple { options, .. } => (
                "string",
                "",
                format!(
                    "The options chosen, in this order, separated by `;`: {}.",
                    options.join(" / ")
                ),
            ),
            Item::Text {
                max_chars, required, ..
            } => (
                "string",
                "",
                format!(
                    "Free text, at most {max_chars} characters{}. {FORMULA_NOTE}",
                    if *required { "" } else { "; empty if not answered" }
                ),
            ),
            Item::Number {
                min, max, integer, ..
            } => (
                if *integer { "integer" } else { "number" },
                "",
                format!("From {min} to {max}."),
            ),
            Item::Attention { options, answer, .. } => (
                "string",
                "",
                format!(
                    "Attention check: one of {}; the right answer is `{answer}`.",
                    options.join(" / ")
                ),
            ),
        };
        cols.push(col(
            item.id(),
            kind,
            unit,
            &format!("[{}, page {page}] \"{}\" {what}", item.kind(), item.text()),
        ));
    }
    if q.has_checks() {
        cols.push(col(
            "attention_failed",
            "integer",
            "checks",
            "Attention checks answered other than their right answer.",
        ));
    }
    cols
}

/// `survey_answers.csv`: every questionnaire in long form, one row per
/// value answered.
pub fn survey_answers_columns() -> Vec<Column> {
    columns![
        "session_id", "string", "" => "The session's random id.";
        "condition", "string", "" => "The session's condition.";
        "page", "integer", "" => "The item's page of the questionnaire (1-based).";
        "item", "string", "" => "The item's id: its column in surveys.csv (q1..q18 and comment by default).";
        "kind", "string", "" => "likert, single, multiple, text, number or attention.";
        "answer", "string", "" => format!("The value answered: a scale's point, an option as written (a multiple choice has a row per option chosen, in the options' order), the text, the number. An item not answered (optional text) has no row. {FORMULA_NOTE}");
    ]
}

/// A cell of an answer: numbers as they are, text with the formula guard.
fn answer_cell(kind: &str, answer: &str) -> String {
    match kind {
        "likert" | "number" => answer.to_owned(),
        _ => text_cell(answer),
    }
}

pub fn survey_answer_row(row: &AnswerRow) -> Vec<String> {
    vec![
        row.session_id.clone(),
        row.condition.clone(),
        row.page.to_string(),
        row.item.clone(),
        row.kind.clone(),
        answer_cell(&row.kind, &row.answer),
    ]
}

/// The wide rows of a study's own questionnaire from its answers (by
/// session, in order): one row per session, one cell per item.
pub fn own_survey_rows<'a>(
    questionnaire: Questionnaire,
    rows: BoxStream<'a, Result<AnswerRow, StoreError>>,
) -> impl Stream<Item = Result<Vec<String>, String>> + 'a {
    struct Reading<'a> {
        rows: BoxStream<'a, Result<AnswerRow, StoreError>>,
        next: Option<AnswerRow>,
        questionnaire: Questionnaire,
    }
    let start = Reading {
        rows,
        next: None,
        questionnaire,
    };
    stream::unfold(start, |mut reading| async move {
        let first = match reading.next.take() {
            Some(row) => row,
            None => match reading.rows.next().await? {
                Ok(row) => row,
                Err(e) => return Some((Err(e.to_string()), reading)),
            },
        };
        let mut group = vec![first];
        while let Some(row) = reading.rows.next().await {
            match row {
                Err(e) => return Some((Err(e.to_string()), reading)),
                Ok(row) if row.session_id == group[0].session_id => group.push(row),
                Ok(row) => {
                    reading.next = Some(row);
                    break;
                }
            }
        }
        let row = own_survey_row(&reading.questionnaire, &group);
        Some((Ok(row), reading))
    })
}

fn own_survey_row(q: &Questionnaire, group: &[AnswerRow]) -> Vec<String> {
    let head = &group[0];
    let mut out = vec![
        head.session_id.clone(),
        head.condition.clone(),
        head.submitted_at.clone(),
    ];
    for (_, item) in q.items() {
        let values: Vec<&str> = group
            .iter()
            .filter(|a| a.item == item.id())
            .map(|a| a.answer.as_str())
            .collect();
        out.push(answer_cell(item.kind(), &values.join(";")));
    }
    if q.has_checks() {
        out.push(head.attention_failed.to_string());
    }
    out
}

pub fn raffle_columns() -> Vec<Column> {
    columns![
        "id", "string", "" => "The entry's random id (no relation to any session).";
        "email", "string", "" => format!("The address, trimmed and lower-cased. {FORMULA_NOTE}");
        "tickets", "integer", "tickets" => "The entry's weight in the draw.";
        "entered_on", "date", "UTC date" => "The day of entry (no finer time is kept).";
    ]
}

/// `participants.csv`: the platform's ids of each session that came
/// through a recruitment platform, to pay its participants. The only export
/// with them (and `bonuses.csv`); a withdrawal deletes a session's row.
pub fn participants_columns(study: &StudyConfig) -> Vec<Column> {
    let bonus = match &study.bonus {
        Some(rule) => format!(
            "The bonus by the study file's [bonus] rule, in {}, with two decimals; empty until the questionnaire is answered.",
            rule.currency()
        ),
        None => {
            "The bonus by the study file's [bonus] rule; this study has none, so always empty.".to_owned()
        }
    };
    let mut cols = participants_base_columns();
    cols.extend(columns![
        "score", "integer", "points" => "The test's score as the server checked it by replay (measures.csv's score); empty before the test ended.";
        "bonus", "number", "currency" => bonus;
        "attention_failed", "integer", "checks" => "Attention checks of the questionnaire answered other than their right answer; empty until the questionnaire is answered.";
    ]);
    cols.extend(flag_columns());
    cols
}

fn participants_base_columns() -> Vec<Column> {
    columns![
        "session_id", "string", "" => "The session (as in sessions.csv).";
        "platform", "string", "" => "prolific, mturk or pool.";
        "participant_id", "string", "" => "The platform's participant: Prolific's PROLIFIC_PID, MTurk's workerId, the pool's participant label.";
        "study_id", "string", "" => "Prolific's STUDY_ID or MTurk's hitId; empty for a pool.";
        "attempt_id", "string", "" => "Prolific's SESSION_ID or MTurk's assignmentId; empty for a pool.";
        "condition", "string", "" => "The assigned condition.";
        "stage", "string", "" => "consented, started, ready, tested or surveyed (as in sessions.csv).";
        "completed", "boolean", "" => "Whether the questionnaire was answered: the participant was sent back with the completion code.";
        "created_at", "datetime", TIME => "Consent.";
        "completed_at", "datetime", TIME => "When the questionnaire was answered; empty if not.";
        "excluded", "boolean", "" => "Whether the researcher excluded the session from analyses.";
    ]
}

/// `annotations.csv`: the researcher's coding of sessions, one row per
/// annotation, by session, step and id.
pub fn annotations_columns() -> Vec<Column> {
    let mut cols = columns![
        "session", "string", "" => "The annotated session (session_id of sessions.csv).";
        "step", "integer", "actions" => "Where: 0 is the log's first event; k is right after the session's k-th action (the event of events.csv of type action with step k - 1).";
        "t_ms", "integer", "ms" => "The log's client time at the step (that event's t_ms), computed by the server.";
        "span", "integer", "actions" => "Steps after step that the code covers (0: the moment only).";
        "code", "string", "" => format!("A code of the study file's [annotations] code book. {FORMULA_NOTE}");
        "note", "string", "" => format!("The coder's note; may be empty. {FORMULA_NOTE}");
        "coder", "string", "" => format!("Who coded. {FORMULA_NOTE}");
    ];
    cols.extend(flag_columns());
    cols
}

pub fn annotation_row(export: &AnnotationExport) -> Vec<String> {
    let row = &export.annotation;
    vec![
        row.session_id.to_string(),
        row.step.to_string(),
        row.t_ms.to_string(),
        row.span.to_string(),
        text_cell(&row.code),
        text_cell(&row.note),
        text_cell(&row.coder),
    ]
    .into_iter()
    .chain(flag_cells(export.flags))
    .collect()
}

/// The columns of `GET /admin/analysis?format=csv` (`analysis.csv`): one
/// row per comparison of B against A.
pub fn analysis_columns() -> Vec<Column> {
    columns![
        "kind", "string", "" => "measure (a measure of measures.csv) or survey (an item of surveys.csv).";
        "a", "string", "" => "Condition A, the reference.";
        "b", "string", "" => "Condition B, compared against A.";
        "measure", "string", "" => "The measure's column in measures.csv, or the item (q1..q18).";
        "hypothesis", "string", "" => "The one-tailed hypothesis: `b < a` or `b > a`.";
        "n_a", "integer", "sessions" => "Sessions of A in the comparison.";
        "n_b", "integer", "sessions" => "Sessions of B in the comparison.";
        "mean_a", "number", "the measure's" => "Mean of A; empty without two values.";
        "mean_b", "number", "the measure's" => "Mean of B; empty without two values.";
        "pct_change", "number", "%" => "(mean B - mean A) / mean A; empty when mean A is 0.";
        "t", "number", "" => "Pooled-variance t of B - A.";
        "df", "number", "" => "Degrees of freedom of the pooled test: n_a + n_b - 2.";
        "p", "number", "" => "One-tailed p of the pooled test, in the hypothesis' direction.";
        "welch_p", "number", "" => "One-tailed p of Welch's test.";
        "cohens_d", "number", "" => "Cohen's d of B - A (pooled standard deviation).";
        "ci_low", "number", "the measure's" => "Lower end of the 95% confidence interval of mean B - mean A.";
        "ci_high", "number", "the measure's" => "Upper end of the 95% confidence interval of mean B - mean A.";
        "welch_df", "number", "" => "Degrees of freedom of Welch's test.";
        "u", "number", "" => "Mann-Whitney U of B: pairs (a, b) with b > a, ties counting half; empty when a group has no value.";
        "rank_p", "number", "" => "One-tailed p of the Mann-Whitney test, in the hypothesis' direction.";
        "rank_exact", "boolean", "" => "Whether rank_p is exact (small groups without ties) or from the normal approximation.";
        "permutation_p", "number", "" => "One-tailed p of a permutation test of mean B - mean A (seeded per table and row).";
        "permutation_exact", "boolean", "" => "Whether every split was enumerated.";
        "p_holm", "number", "" => "p adjusted by Holm's method within the table (a survey table's items); empty without p.";
        "p_bh", "number", "" => "p adjusted by Benjamini-Hochberg within the same family; empty without p.";
        "d_ci_low", "number", "" => "Lower end of the 95% confidence interval of Cohen's d.";
        "d_ci_high", "number", "" => "Upper end of the 95% confidence interval of Cohen's d.";
        "statement", "string", "" => format!("The survey item's wording, as the study asked it; empty for a measure. {FORMULA_NOTE}");
    ]
}

/// Every export with its columns.
pub fn codebook(study: &StudyConfig) -> Vec<(&'static str, Vec<Column>)> {
    vec![
        ("sessions.csv", sessions_columns()),
        ("events.csv", events_columns()),
        ("measures.csv", measures_columns()),
        ("surveys.csv", surveys_columns(study)),
        ("survey_answers.csv", survey_answers_columns()),
        ("raffle/export.csv", raffle_columns()),
        ("participants.csv", participants_columns(study)),
        ("annotations.csv", annotations_columns()),
        ("audit.csv", audit_columns()),
        ("analysis.csv", analysis_columns()),
    ]
}

pub fn header(columns: &[Column]) -> Vec<String> {
    columns.iter().map(|c| c.name.clone()).collect()
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// A unit variant's name as the log writes it (`goal`, `guidance`); empty
/// for anything that does not serialise to a string.
fn serde_name(value: &impl serde::Serialize) -> String {
    serde_json::to_value(value)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

fn boolean(b: bool) -> String {
    if b { "true" } else { "false" }.to_owned()
}

pub fn session_row(row: &SessionExport, abandoned: bool) -> Vec<String> {
    let s = &row.session;
    vec![
        s.id.to_string(),
        s.condition.name().to_owned(),
        s.variant.name().to_owned(),
        s.stage.name().to_owned(),
        s.seed.to_string(),
        s.created_at.to_string(),
        s.last_seen_at.to_string(),
        opt(s.started_at.as_ref()),
        opt(s.ready_at.as_ref()),
        opt(s.tested_at.as_ref()),
        opt(s.surveyed_at.as_ref()),
        s.event_count.to_string(),
        row.batches.to_string(),
        boolean(abandoned),
        boolean(s.raffle_entered),
        boolean(s.excluded),
        s.exclusion_reason.as_deref().map(text_cell).unwrap_or_default(),
        opt(s.excluded_at.as_ref()),
        opt(row.policy.as_ref()),
        opt(row.counts.as_ref()),
        opt(row.candidates.as_ref()),
        opt(row.draw),
        boolean(s.rehearsal),
        s.language.clone(),
    ]
    .into_iter()
    .chain(flag_cells(s.flags()))
    .collect()
}

pub fn event_row(row: &EventExport) -> Result<Vec<String>, String> {
    let event: Event =
        serde_json::from_str(&row.body).map_err(|e| format!("event {}/{}: {e}", row.session_id, row.idx))?;
    let mut fields: [String; 9] = Default::default();
    let [
        action,
        a_star,
        chosen_by,
        value,
        object,
        ms,
        outcome,
        steps,
        score,
    ] = &mut fields;
    match &event.kind {
        EventKind::Action {
            action: a,
            a_star: n,
            chosen_by: by,
        } => {
            *action = a.to_string();
            *a_star = n.to_string();
            *chosen_by = serde_name(by);
        }
        EventKind::Reward { value: v, object: o } => {
            *value = v.value().to_string();
            *object = opt(o.map(|o| o.name()));
        }
        EventKind::Guidance { object: o } => *object = o.name().to_owned(),
        EventKind::Gaze { object: o, ms: m } => {
            *object = o.name().to_owned();
            *ms = m.to_string();
        }
        EventKind::TestEnd {
            outcome: o,
            steps: n,
            score: s,
        } => {
            *outcome = serde_name(o);
            *steps = n.to_string();
            *score = s.to_string();
        }
        _ => {}
    }
    let mut out = vec![
        row.session_id.to_string(),
        row.condition.name().to_owned(),
        row.idx.to_string(),
        row.seq.to_string(),
        event.kind.name().to_owned(),
        event.step.to_string(),
        event.t_ms.to_string(),
        row.received_at.to_string(),
    ];
    out.extend(fields);
    out.extend([
        row.trial.to_string(),
        opt(row.transition.as_ref()),
        opt(row.seen.map(boolean)),
        row.state.clone(),
        row.stage.name().to_owned(),
    ]);
    out.extend(flag_cells(row.flags));
    Ok(out)
}

/// A number as the exports write it: Rust's shortest round-trip form.
pub fn number(v: Option<f64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// The measure cells (after the five identifying columns).
pub fn measure_cells(m: Option<&Measures>) -> Vec<String> {
    match m {
        Some(m) => {
            let mut out = m.cells();
            out.extend(m.rewards_per_action_by_quarter.iter().map(|v| number(*v)));
            out.push(m.object_rewards_first_quarter.to_string());
            out.push(m.object_rewards_last_quarter.to_string());
            out
        }
        None => vec![String::new(); shared::measures::MEASURE_COLUMNS.len() + 6],
    }
}

pub fn survey_row(row: &SurveyExport) -> Vec<String> {
    let mut out = vec![
        row.session_id.to_string(),
        row.condition.name().to_owned(),
        row.submitted_at.to_string(),
    ];
    out.extend(row.answers.iter().map(|a| a.to_string()));
    out.push(text_cell(&row.comment));
    out.extend(flag_cells(row.flags));
    out
}

pub fn raffle_row(row: &RaffleEntryRow) -> Vec<String> {
    vec![
        row.id.clone(),
        text_cell(&row.email),
        row.tickets.to_string(),
        row.entered_on.clone(),
    ]
}

/// The score of a stored `test_end` event, if any.
fn test_score(test_end: Option<&str>) -> Result<Option<u32>, String> {
    let Some(body) = test_end else {
        return Ok(None);
    };
    let event: Event = serde_json::from_str(body).map_err(|e| format!("a test_end event: {e}"))?;
    match event.kind {
        EventKind::TestEnd { score, .. } => Ok(Some(score)),
        other => Err(format!("a {} event stored as test_end", other.name())),
    }
}

/// A completed participant's bonus under `rule`: `None` without a rule,
/// before the questionnaire, or without a score.
fn bonus_of(row: &ParticipantRow, score: Option<u32>, rule: Option<&BonusRule>) -> Option<Amount> {
    let rule = rule?;
    row.surveyed_at.as_ref()?;
    Some(rule.amount(score?))
}

pub fn participant_row(row: &ParticipantRow, rule: Option<&BonusRule>) -> Result<Vec<String>, String> {
    let score = test_score(row.test_end.as_deref())?;
    let bonus = bonus_of(row, score, rule);
    let mut out = participant_base_row(row);
    out.push(opt(score));
    out.push(bonus.map(Amount::to_cents_string).unwrap_or_default());
    out.push(opt(row.attention_failed));
    out.extend(flag_cells(row.flags));
    Ok(out)
}

/// `bonuses.csv`'s line of a participant, as Prolific's bulk bonus payment
/// takes it (`<participant_id>,<amount>`, no header): only a completed
/// participant with a bonus above zero.
pub fn bonus_line(row: &ParticipantRow, rule: &BonusRule) -> Result<Option<Vec<String>>, String> {
    let score = test_score(row.test_end.as_deref())?;
    Ok(bonus_of(row, score, Some(rule))
        .map(Amount::to_cents_string)
        .filter(|amount| amount != "0.00")
        .map(|amount| vec![row.participant.clone(), amount]))
}

fn participant_base_row(row: &ParticipantRow) -> Vec<String> {
    let optional = |v: &Option<String>| v.clone().unwrap_or_default();
    vec![
        row.session_id.clone(),
        row.platform.clone(),
        text_cell(&row.participant),
        optional(&row.study),
        optional(&row.attempt),
        row.condition.clone(),
        row.stage.clone(),
        boolean(row.surveyed_at.is_some()),
        row.created_at.clone(),
        optional(&row.surveyed_at),
        boolean(row.excluded),
    ]
}

/// The columns of `audit.csv`, as the codebook describes them.
pub fn audit_columns() -> Vec<Column> {
    let column =
        |name: &str, kind: &'static str, unit: &'static str, meaning: String| col(name, kind, unit, &meaning);
    vec![
        column("id", "integer", "", "The change's number: 1, 2, ... in the order the changes were made.".into()),
        column("at", "datetime", TIME, "When the change was made, server time.".into()),
        column(
            "researcher",
            "string",
            "",
            format!("Who made it: a researcher's name of `[[server.researchers]]`, or `admin` for the admin token. {FORMULA_NOTE}"),
        ),
        column("role", "string", "", "Their role: admin (a viewer changes nothing).".into()),
        column(
            "action",
            "string",
            "",
            format!(
                "What changed: {}.",
                crate::service::audit::Action::ALL.iter().map(|a| a.name()).collect::<Vec<_>>().join(", ")
            ),
        ),
        column(
            "session_id",
            "string",
            "",
            "The session changed; empty for a change of no session (a draw, a new period), and for a session deleted since (a deletion leaves nothing that names the session).".into(),
        ),
        column("reason", "string", "", format!("The reason the researcher gave; may be empty. {FORMULA_NOTE}")),
        column("detail", "string", "", format!("What the server adds: a draw's id and seed, an annotation's id, the period begun. {FORMULA_NOTE}")),
    ]
}

/// A row of `audit.csv`.
pub fn audit_row(row: &AuditRow) -> Vec<String> {
    vec![
        row.id.to_string(),
        row.at.to_string(),
        text_cell(&row.researcher),
        row.role.clone(),
        row.action.clone(),
        row.session_id.clone().unwrap_or_default(),
        text_cell(&row.reason),
        text_cell(&row.detail),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measures_csv_has_the_columns_of_the_api_in_order() {
        let names = header(&measures_columns());
        let listed = "session_id, condition, variant, stage, excluded, trials, actions, failures, \
            failures_before_goal, actions_to_goal, states, pct_good_states, pct_guidance_low, pct_guidance_high, \
            rewards_per_action, pct_positive_rewards, object_rewards, pct_object_rewards_last_object, \
            rewards_empty_container_shelf, test_outcome, test_steps, score, training_seconds";
        let listed: Vec<&str> = listed.split(',').map(str::trim).collect();
        assert_eq!(&names[..listed.len()], &listed[..]);
        assert_eq!(names.len(), 5 + measure_cells(None).len() + flag_columns().len());
        assert_eq!(&names[names.len() - 3..], ["preview", "pilot", "period"]);
        // The cells come from `shared`'s column list: the codebook must name them in that order.
        let documented: Vec<String> = measure_columns()
            .into_iter()
            .map(|(_, c)| c.name.to_string())
            .collect();
        assert_eq!(documented, shared::measures::MEASURE_COLUMNS);
    }

    #[test]
    fn the_codebook_describes_the_analysis_csv_in_order() {
        let names = header(&analysis_columns());
        let written: Vec<&str> = std::iter::once("kind").chain(study::render::CSV_HEADER).collect();
        assert_eq!(names, written);
    }

    #[test]
    fn text_that_a_spreadsheet_would_run_gets_a_leading_quote() {
        for formula in [
            "=1+1",
            "+1",
            "-1+2",
            "@SUM(A1)",
            "\tx",
            "\rx",
            "=HYPERLINK(\"http://x\",\"y\")",
        ] {
            assert_eq!(text_cell(formula), format!("'{formula}"), "{formula:?}");
        }
        for plain in ["", "a bot was here", "it's fine = ok", " =x", "'quoted", "1-2"] {
            assert_eq!(text_cell(plain), plain, "{plain:?}");
        }
    }

    #[test]
    fn an_undefined_measure_is_an_empty_cell_never_zero() {
        assert_eq!(number(None), "");
        assert_eq!(number(Some(0.0)), "0");
        assert_eq!(number(Some(12.5)), "12.5");
    }
}
