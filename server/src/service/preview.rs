//! A researcher's preview of a condition: a session like a participant's in
//! every way the participant sees (the same consent, instructions, game,
//! questionnaire and end), of the condition the researcher chose, flagged
//! `preview` for good and counted nowhere. The store leaves previews out
//! of the counts, the target and the balance; the analysis reads none; the
//! raffle refuses them. No platform id is asked for or kept, and the
//! browser's one-play rule does not apply (a researcher previews often).

use shared::Condition;

use crate::assign::Assignment;
use crate::domain::{SessionId, SessionToken, new_seed};
use crate::locale::Language;
use crate::service::Services;
use crate::service::live::Change;
use crate::service::participant::{CreateError, Created};
use crate::store::{Creation, NewSession};

/// Creates a preview session of `condition`, in the page's language (as a
/// participant's consent records it).
pub async fn create_preview(
    services: &Services,
    condition: Condition,
    language: Language,
) -> Result<Created, CreateError> {
    let study = &services.study;
    let token = SessionToken::generate();
    let seed = new_seed();
    let new = NewSession {
        id: SessionId::new(),
        token_hash: token.hash(),
        variant: study.variant,
        seed,
        now: services.clock.timestamp(),
        rehearsal: study.rehearsal,
        preview: true,
        pilot: study.pilot,
        language,
        recruit: None,
    };
    let id = new.id;
    let since = services.clock.minutes_ago(study.abandoned_after_minutes);
    // No target: a full study can still be previewed.
    let creation = services
        .store
        .create_session(new, &study.conditions, since, None, |counts| Assignment {
            policy: study.assignment,
            counts,
            candidates: vec![condition],
            draw: 0,
            condition,
        })
        .await?;
    let Creation::Created(assignment) = creation else {
        // Neither a target nor a platform participant was given.
        return Err(CreateError::StudyComplete);
    };
    tracing::info!(session = %id, condition = %assignment.condition, "preview session created");
    services.live.publish(Change::Created(id));
    Ok(Created {
        id,
        token,
        condition: assignment.condition,
        variant: study.variant,
        config: study.session_config(seed),
    })
}
