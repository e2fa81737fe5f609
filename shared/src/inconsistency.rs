//! Why an event does not follow from the log before it: every reason a
//! replay (`replay.rs`) or the re-run of the session's agent (`verify.rs`)
//! refuses an event, each saying what it saw.

use crate::config::T_MS_LIMIT;
use crate::learner::ChosenBy;
use crate::world::Object;

/// Why an event does not follow from the log before it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Inconsistency {
    #[error("training has not started: the first event must be `start`")]
    NotStarted,
    #[error("training has already started")]
    AlreadyStarted,
    #[error("step is {got}, but {expected} actions were taken before this event")]
    StepOutOfOrder { expected: u32, got: u32 },
    #[error("t_ms is {got}, earlier than the previous event's {previous}")]
    TimeWentBack { previous: u64, got: u64 },
    #[error("`{action}` is not available when {state}")]
    ActionNotAvailable { action: String, state: String },
    #[error("`{object}` is not an object of the {variant} kitchen")]
    UnknownObject { object: Object, variant: &'static str },
    #[error("chosen_by is `{got:?}`, but in {stage} it must be {expected}")]
    WrongChooser {
        got: ChosenBy,
        stage: &'static str,
        expected: &'static str,
    },
    #[error("a_star is {got}, but the state offers {available} actions (a_star is 1 to {available})")]
    AStarOutOfRange { got: u32, available: u32 },
    #[error("`{kind}` messages are not part of the {condition} condition")]
    NotInCondition {
        kind: &'static str,
        condition: &'static str,
    },
    #[error("`{kind}` is not possible in the {stage} stage")]
    WrongStage { kind: &'static str, stage: &'static str },
    #[error("the test is not over yet ({steps} steps taken, no goal or disaster)")]
    TestNotOver { steps: u32 },
    #[error("test_end says {field} = {got}, but replay gives {expected}")]
    TestEndMismatch {
        field: &'static str,
        expected: String,
        got: String,
    },
    #[error("`{kind}` does not match replay: {why}")]
    ClaimMismatch { kind: &'static str, why: &'static str },
    #[error("t_ms is {got}; it must be below 2^53 = {}", T_MS_LIMIT)]
    TimeOutOfRange { got: u64 },
    #[error("the agent's own choice here is {own}; the event says {logged}")]
    NotTheAgentsChoice { own: String, logged: String },
    #[error(
        "the agent gazes at {} here (this cycle's gaze: {gaze}), not `{got}`",
        expected.map_or("nothing".to_owned(), |o| format!("`{o}`"))
    )]
    NotTheAgentsGaze {
        got: Object,
        expected: Option<Object>,
        gaze: String,
    },
    #[error("a gaze lasts {expected} ms in this study, not {got}")]
    GazeLength { expected: u32, got: u32 },
    #[error(
        "this action is at t_ms {got}, {} ms after the previous one at {previous}; training actions are at least {least} ms apart",
        got - previous
    )]
    TooSoon { previous: u64, got: u64, least: u64 },
}
