//! The participant's use cases, one rule each, shared by the JSON API and
//! the pages: consent (one play per browser, the study's target), the
//! questionnaire (its answers, the comment's length), the raffle and
//! withdrawal. Each returns a domain value or its own error; the caller
//! turns it into JSON or a page.

use shared::api::{COMMENT_LIMIT, SessionStage};
use shared::{Condition, SessionConfig, Variant};

use crate::assign::assign_within;
use crate::domain::{Email, SessionId, SessionToken, new_random_id, new_seed, sha256_hex};
use crate::locale::Language;
use crate::recruitment::{Arrival, Recruit};
use crate::service::Services;
use crate::service::live::Change;
use crate::service::questionnaire::{self, Refused, Submission};
use crate::store::{Creation, NewRecruit, NewSession, RaffleCheck, SessionRow, StoreError};

/// Who asks to start a session. One play per browser is a browser's
/// matter: a script that keeps the cookies it was sent still starts as many
/// sessions as it likes.
#[derive(Debug, Clone)]
pub enum Starter {
    /// An HTTP library or a command-line tool.
    Script,
    /// A page in a browser, with what its cookies say.
    Browser {
        /// It finished a session before.
        finished: bool,
        /// The session its cookie names, if any.
        session: Option<Box<SessionRow>>,
    },
}

impl Starter {
    /// One play per browser: a browser that finished a session may not
    /// start another, and one that has a session goes on with it.
    pub fn may_start(&self) -> Result<(), CreateError> {
        if let Starter::Browser { finished, session } = self {
            if *finished || session.as_ref().is_some_and(|s| s.stage.finished()) {
                return Err(CreateError::AlreadyPlayed);
            }
            if let Some(session) = session {
                return Err(CreateError::HasSession(session.id));
            }
        }
        Ok(())
    }
}

/// A new session, with the only copy of its token.
#[derive(Debug, Clone)]
pub struct Created {
    pub id: SessionId,
    pub token: SessionToken,
    pub condition: Condition,
    pub variant: Variant,
    pub config: SessionConfig,
}

/// Why no session was created.
#[derive(Debug, thiserror::Error)]
pub enum CreateError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("this browser has already played: each person plays once")]
    AlreadyPlayed,
    #[error("this browser already has session {0}: resume it with GET /api/sessions/{0}")]
    HasSession(SessionId),
    #[error("the study has all the participants it needs; thank you for your interest")]
    StudyComplete,
    #[error("this participant of the platform has already taken part: each person plays once")]
    AlreadyTookPart,
    #[error("the HIT is not accepted yet: accept it on MTurk to begin")]
    Preview,
}

/// Consent given: creates the session and assigns its condition atomically.
/// A platform's participant (`arrival`) plays once: a second consent with
/// the same platform id is refused, whatever the browser.
pub async fn create_session(
    services: &Services,
    starter: Starter,
    arrival: Arrival,
    language: Language,
) -> Result<Created, CreateError> {
    let recruit = match arrival {
        Arrival::Anonymous => None,
        Arrival::Preview => return Err(CreateError::Preview),
        Arrival::Recruit(recruit) => Some(recruit),
    };
    match starter.may_start() {
        // For a platform's participant, a browser that played means the
        // platform's outcome of a second attempt.
        Err(CreateError::AlreadyPlayed) if recruit.is_some() => return Err(CreateError::AlreadyTookPart),
        other => other?,
    }
    let study = &services.study;
    let token = SessionToken::generate();
    let seed = new_seed();
    let recruit = match recruit {
        Some(recruit) => Some(NewRecruit {
            participant_hash: participant_hash(services, &recruit).await?,
            recruit,
        }),
        None => None,
    };
    let new = NewSession {
        id: SessionId::new(),
        token_hash: token.hash(),
        variant: study.variant,
        seed,
        now: services.clock.timestamp(),
        rehearsal: study.rehearsal,
        preview: false,
        pilot: study.pilot,
        language,
        recruit,
    };
    let id = new.id;
    let since = services.clock.minutes_ago(study.abandoned_after_minutes);
    let close_at = study.close_at_target.then_some(study.target);
    let creation = services
        .store
        .create_session(new, &study.conditions, since, close_at, |counts| {
            let mut rng = services.assign_rng.lock().expect("assignment rng lock");
            assign_within(study.assignment, counts, &study.targets, &mut *rng)
        })
        .await?;
    let assignment = match creation {
        Creation::Created(assignment) => assignment,
        Creation::StudyComplete => return Err(CreateError::StudyComplete),
        Creation::AlreadyTookPart => return Err(CreateError::AlreadyTookPart),
    };
    tracing::info!(session = %id, condition = %assignment.condition, "session created");
    services.live.publish(Change::Created(id));
    Ok(Created {
        id,
        token,
        condition: assignment.condition,
        variant: study.variant,
        config: study.session_config(seed),
    })
}

/// The settings key of the study's secret that hashes platform ids.
const RECRUITMENT_KEY: &str = "recruitment_key";

/// A platform participant's one-play key: a hash of the id under the
/// study's own secret, so that the database keeps no id after a withdrawal
/// and a list of ids cannot be matched against it without the secret.
async fn participant_hash(services: &Services, recruit: &Recruit) -> Result<String, StoreError> {
    let key = match services.store.setting(RECRUITMENT_KEY).await? {
        Some(key) => key,
        None => {
            services
                .store
                .setting_or_insert(RECRUITMENT_KEY, new_random_id)
                .await?
        }
    };
    Ok(sha256_hex(
        format!("{key}:{}:{}", recruit.platform(), recruit.participant()).as_bytes(),
    ))
}

/// Whether a platform's participant has consented before (a session, kept
/// or withdrawn).
pub async fn took_part(services: &Services, recruit: &Recruit) -> Result<bool, StoreError> {
    let hash = participant_hash(services, recruit).await?;
    services.store.recruit_seen(recruit.platform(), &hash).await
}

/// The platform ids of a session, if it came through a platform.
pub async fn recruit_of(services: &Services, session_id: &SessionId) -> Result<Option<Recruit>, StoreError> {
    Ok(services
        .store
        .recruit(session_id)
        .await?
        .and_then(|row| row.recruit()))
}

/// Why a questionnaire was not stored.
#[derive(Debug, thiserror::Error)]
pub enum SurveyError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("{}", .0.message())]
    InvalidAnswers(Refused),
    #[error("the comment is longer than {COMMENT_LIMIT} characters")]
    CommentTooLong,
    #[error("no such session")]
    NoSession,
    #[error("the questionnaire opens once the game is over and its log is complete")]
    NotTested,
    #[error("the questionnaire was already answered")]
    AlreadyAnswered,
}

/// Where a session belongs in the participant's flow: the one rule the
/// pages follow and the questionnaire's and the raffle's writes check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// The game is not over.
    Game,
    /// Tested: the questionnaire is next.
    Questionnaire,
    /// Surveyed, with a raffle it has not entered.
    Raffle,
    /// Nothing more to do.
    Done,
}

impl Step {
    /// The step of a session at `stage`; `raffle_open`: the study has a
    /// raffle and this session has not entered it.
    pub fn of(stage: SessionStage, raffle_open: bool) -> Step {
        match stage {
            stage if !stage.finished() => Step::Game,
            SessionStage::Tested => Step::Questionnaire,
            _ if raffle_open => Step::Raffle,
            _ => Step::Done,
        }
    }

    /// The page of this step.
    pub fn page(self) -> &'static str {
        match self {
            Step::Game => "/play",
            Step::Questionnaire => "/survey",
            Step::Raffle => "/raffle",
            Step::Done => "/thanks",
        }
    }
}

/// Stores the questionnaire of a tested session, once, and only whole:
/// every answer is checked against its item first.
pub async fn submit_survey(
    services: &Services,
    session_id: &SessionId,
    submission: &Submission,
) -> Result<(), SurveyError> {
    let questionnaire =
        questionnaire::check(&services.study, submission).map_err(|refused| match refused {
            Refused::CommentTooLong => SurveyError::CommentTooLong,
            other => SurveyError::InvalidAnswers(other),
        })?;
    let now = services.clock.timestamp();
    services
        .store
        .submit_survey(session_id, &questionnaire, now, |stage| {
            match stage.map(|s| Step::of(s, false)) {
                None => Err(SurveyError::NoSession),
                Some(Step::Questionnaire) => Ok(()),
                Some(Step::Game) => Err(SurveyError::NotTested),
                Some(Step::Raffle | Step::Done) => Err(SurveyError::AlreadyAnswered),
            }
        })
        .await?;
    services.live.publish(Change::Surveyed(*session_id));
    Ok(())
}

/// Why a raffle entry was not stored.
#[derive(Debug, thiserror::Error)]
pub enum RaffleError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("this study has no raffle")]
    Disabled,
    #[error("{0}")]
    InvalidEmail(String),
    #[error("no such session")]
    NoSession,
    #[error("the raffle opens once the questionnaire is answered")]
    NotSurveyed,
    #[error("this session has already entered the raffle")]
    SessionEntered,
    #[error("this address has already entered the raffle")]
    EmailEntered,
    #[error("a researcher's preview does not enter the raffle")]
    Preview,
}

/// Enters a surveyed session's participant into the raffle, once per
/// session and once per address.
pub async fn enter_raffle(
    services: &Services,
    session_id: &SessionId,
    email: &str,
) -> Result<u32, RaffleError> {
    let raffle = &services.study.raffle;
    if !raffle.enabled {
        return Err(RaffleError::Disabled);
    }
    let email = Email::parse(email).map_err(RaffleError::InvalidEmail)?;
    // A researcher's preview is counted nowhere, the raffle included.
    if services
        .store
        .session(session_id)
        .await?
        .is_some_and(|s| s.preview)
    {
        return Err(RaffleError::Preview);
    }
    let today = services.clock.today();
    services
        .store
        .enter_raffle(
            session_id,
            &email,
            &new_random_id(),
            raffle.tickets_per_entry,
            &today,
            |check: RaffleCheck| match check.session {
                None => Err(RaffleError::NoSession),
                Some((_, true)) => Err(RaffleError::SessionEntered),
                Some((stage, false)) if Step::of(stage, true) != Step::Raffle => {
                    Err(RaffleError::NotSurveyed)
                }
                Some(_) if check.email_taken => Err(RaffleError::EmailEntered),
                Some(_) => Ok(()),
            },
        )
        .await?;
    Ok(raffle.tickets_per_entry)
}

/// Withdrawal: the session and everything of it are deleted, its platform
/// ids too. Returns the platform's participant, to send back with the
/// platform's code (`None`: an anonymous session, or none).
pub async fn withdraw(services: &Services, session_id: &SessionId) -> Result<Option<Recruit>, StoreError> {
    let recruit = recruit_of(services, session_id).await?;
    services.store.delete_session(session_id).await?;
    services.live.publish(Change::Withdrawn(*session_id));
    tracing::info!("a session was withdrawn");
    Ok(recruit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_stage_has_one_step_and_the_raffle_only_once_surveyed() {
        use SessionStage::*;
        for (stage, closed, open) in [
            (Consented, Step::Game, Step::Game),
            (Training, Step::Game, Step::Game),
            (Testing, Step::Game, Step::Game),
            (Tested, Step::Questionnaire, Step::Questionnaire),
            (Surveyed, Step::Done, Step::Raffle),
        ] {
            assert_eq!(Step::of(stage, false), closed, "{stage}");
            assert_eq!(Step::of(stage, true), open, "{stage}");
        }
        assert_eq!(
            [Step::Game, Step::Questionnaire, Step::Raffle, Step::Done].map(Step::page),
            ["/play", "/survey", "/raffle", "/thanks"]
        );
    }
}
