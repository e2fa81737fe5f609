//! The participant's use cases, shared by the JSON API and the pages: each
//! returns a domain outcome, and the caller turns it into JSON or a page.

use serde::Serialize;
use shared::{Condition, Variant};

use crate::assign::assign;
use crate::config::StudyConfig;
use crate::domain::{Email, SessionToken, SurveyAnswers, new_random_id, new_seed, new_session_id};
use crate::startup::AppState;
use crate::store::{CreateError, NewSession, RaffleError, SurveyError};

/// What the client needs to run the game (`data-config` and the API).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, utoipa::ToSchema)]
pub struct ClientConfig {
    /// Seeds `shared::Agent::new(world, condition, seed)`; in [0, 2^53).
    pub seed: u64,
    pub action_ms: u32,
    pub reward_window_ms: u32,
    pub guidance_wait_ms: u32,
    pub gaze_ms_per_object: u32,
    /// Whether a reward may name an object.
    pub object_rewards: bool,
    pub batch_interval_ms: u32,
}

impl ClientConfig {
    pub fn new(study: &StudyConfig, seed: u64) -> Self {
        let t = study.timing;
        ClientConfig {
            seed,
            action_ms: t.action_ms,
            reward_window_ms: t.reward_window_ms,
            guidance_wait_ms: t.guidance_wait_ms,
            gaze_ms_per_object: t.gaze_ms_per_object,
            object_rewards: study.object_rewards,
            batch_interval_ms: t.batch_interval_ms,
        }
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("the config serialises")
    }
}

/// A new session, with the only copy of its token.
#[derive(Debug, Clone)]
pub struct Created {
    pub id: String,
    pub token: SessionToken,
    pub condition: Condition,
    pub variant: Variant,
    pub config: ClientConfig,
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
        config: ClientConfig::new(study, seed),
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
