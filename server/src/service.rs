//! The participant's use cases, shared by the JSON API and the pages: each
//! returns a domain outcome, and the caller turns it into JSON or a page.

use shared::{Condition, SessionConfig, Variant};

use crate::assign::assign;
use crate::domain::{Email, SessionToken, SurveyAnswers, new_random_id, new_seed, new_session_id};
use crate::startup::AppState;
use crate::store::{CreateError, NewSession, RaffleError, SurveyError};

/// A new session, with the only copy of its token.
#[derive(Debug, Clone)]
pub struct Created {
    pub id: String,
    pub token: SessionToken,
    pub condition: Condition,
    pub variant: Variant,
    pub config: SessionConfig,
}

/// Consent given: creates the session and assigns its condition atomically.
pub async fn create_session(state: &AppState) -> Result<Created, CreateError> {
    let study = &state.study;
    let token = SessionToken::generate();
    let seed = new_seed();
    let new = NewSession {
        id: new_session_id(),
        token_hash: token.hash(),
        variant: study.variant,
        seed,
        now: state.clock.timestamp(),
        rehearsal: study.rehearsal,
    };
    let id = new.id.clone();
    let since = state.clock.minutes_ago(study.abandoned_after_minutes);
    let close_at = study.close_at_target.then_some(study.target);
    let assignment = state
        .store
        .create_session(new, &study.conditions, &since, close_at, |counts| {
            let mut rng = state.assign_rng.lock().expect("assignment rng lock");
            assign(study.assignment, counts, &mut *rng)
        })
        .await?;
    tracing::info!(session = %id, condition = %assignment.condition, "session created");
    Ok(Created {
        id,
        token,
        condition: assignment.condition,
        variant: study.variant,
        config: study.session_config(seed),
    })
}

/// Stores the questionnaire of a tested session.
pub async fn submit_survey(
    state: &AppState,
    session_id: &str,
    answers: &SurveyAnswers,
    comment: &str,
) -> Result<(), SurveyError> {
    let now = state.clock.timestamp();
    state
        .store
        .submit_survey(session_id, answers, comment.trim(), &now)
        .await
}

/// Enters a surveyed session's participant into the raffle.
pub async fn enter_raffle(state: &AppState, session_id: &str, email: &Email) -> Result<(), RaffleError> {
    let tickets = state.study.raffle.tickets_per_entry;
    let today = state.clock.today();
    state
        .store
        .enter_raffle(session_id, email, &new_random_id(), tickets, &today)
        .await
}
