//! The JSON API of `api.md`: sessions, event batches, survey, withdrawal,
//! raffle, study. Used by the WASM client (cookie) and by bots (bearer).

use axum::Json;
use axum::extract::{Path, State};
use axum::http::header::SET_COOKIE;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{AppendHeaders, IntoResponse, Response};
use serde::{Deserialize, Serialize};
use shared::{Event, SessionConfig, World};
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::auth::{self, authorize_session};
use crate::caps;
use crate::domain::{COMMENT_LIMIT, Email, SessionStage, SurveyAnswers};
use crate::error::{ApiError, ErrorBody};
use crate::ingest::{Append, AppendError};
use crate::log::{Batch, LogError};
use crate::routes::json::{self, JsonBody, JsonBytes, JsonOrEmpty};
use crate::service;
use crate::startup::AppState;
use crate::store::{CreateError, RaffleError, SurveyError};

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(create_session))
        .routes(routes!(get_session, delete_session))
        .routes(routes!(post_events))
        .routes(routes!(post_survey))
        .routes(routes!(post_raffle))
        .routes(routes!(get_study))
}

#[derive(Debug, Default, Deserialize, ToSchema)]
pub struct CreateSession {
    /// Must be `true`: the participant agreed to the consent form.
    #[schema(required = true, schema_with = consent_true)]
    pub consent: Option<bool>,
}

/// `consent`: `true` and nothing else (without it, or `false`: 422).
fn consent_true() -> utoipa::openapi::Object {
    utoipa::openapi::ObjectBuilder::new()
        .schema_type(utoipa::openapi::schema::Type::Boolean)
        .enum_values(Some([true]))
        .description(Some(
            "Must be `true`: the participant agreed to the consent form.",
        ))
        .build()
}

#[derive(Debug, Serialize, ToSchema)]
pub struct SessionCreated {
    pub session_id: String,
    /// The session's secret; send it as `Authorization: Bearer <token>`.
    pub token: String,
    pub condition: String,
    pub variant: String,
    pub config: SessionConfig,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct SessionView {
    pub session_id: String,
    pub condition: String,
    pub variant: String,
    pub stage: SessionStage,
    /// The `seq` the next batch must carry.
    pub next_seq: i64,
    /// The stored log, in order, as sent (in `shared`'s canonical form), each
    /// event with the server's `received_at` (UTC, ISO 8601) and the replayed `state`.
    #[schema(value_type = Vec<Object>)]
    pub events: Vec<serde_json::Value>,
    pub config: SessionConfig,
}

/// The documented shape of a batch (the handler reads it as [`SentBatch`]).
#[derive(Debug, ToSchema)]
pub struct EventBatch {
    /// 0, 1, 2, ...: the batch's number in the session.
    pub seq: u64,
    /// Events as in `api.md` (`type`, `step`, `t_ms`, ...).
    #[schema(value_type = Vec<Object>)]
    pub events: Vec<serde_json::Value>,
}

/// [`EventBatch`] as the handler reads it: each event kept as its JSON
/// text and parsed straight into an [`Event`] (no tree of values between).
#[derive(Debug, Deserialize)]
struct SentBatch<'a> {
    #[serde(deserialize_with = "crate::routes::json::whole")]
    seq: u64,
    #[serde(borrow)]
    events: Vec<&'a serde_json::value::RawValue>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct BatchAccepted {
    /// Events of the batch stored (for a duplicate: stored the first time).
    pub accepted: usize,
    /// The batch had already been stored; nothing was added.
    pub duplicate: bool,
    pub next_seq: i64,
    pub stage: SessionStage,
}

#[derive(Debug, Deserialize, ToSchema)]
pub struct SurveySubmission {
    /// 18 integers, 1 (strongly disagree) to 7 (strongly agree).
    #[schema(schema_with = survey_answers_schema)]
    pub answers: Vec<serde_json::Value>,
    /// Optional; at most 5000 characters.
    #[serde(default)]
    #[schema(max_length = 5000)]
    pub comment: Option<String>,
}

/// `answers`: exactly `SURVEY_ITEMS` integers from 1 to 7.
fn survey_answers_schema() -> utoipa::openapi::Array {
    use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};
    let items = crate::config::SURVEY_ITEMS;
    ArrayBuilder::new()
        .items(
            ObjectBuilder::new()
                .schema_type(Type::Integer)
                .minimum(Some(1))
                .maximum(Some(7)),
        )
        .min_items(Some(items))
        .max_items(Some(items))
        .description(Some("18 integers, 1 (strongly disagree) to 7 (strongly agree)."))
        .build()
}

#[derive(Debug, Serialize, ToSchema)]
pub struct SurveyStored {
    pub session_id: String,
    pub stage: SessionStage,
}

#[derive(Debug, Deserialize, ToSchema)]
pub struct RaffleEntry {
    #[schema(format = Email, max_length = 254)]
    pub email: String,
    /// The token of a surveyed session; without it, the session of
    /// `Authorization: Bearer <token>` or of the session cookie.
    pub token: Option<String>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct RaffleEntered {
    pub entered: bool,
    pub tickets: u32,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct StudyInfo {
    pub title: String,
    /// Participants who completed the study (answered the questionnaire).
    pub completed: i64,
    pub target: u32,
    pub conditions: Vec<String>,
    pub variant: String,
    pub raffle: bool,
    /// A rehearsal accepts event times ahead of the server's clock (simulated
    /// participants); a real study does not.
    pub rehearsal: bool,
}

pub(crate) fn create_error(e: CreateError) -> ApiError {
    match e {
        CreateError::Store(e) => e.into(),
        CreateError::StudyComplete => ApiError::conflict(
            "study_complete",
            "the study has all the participants it needs; thank you for your interest",
        ),
    }
}

/// Creates a session after consent and assigns its condition.
#[utoipa::path(post, path = "/api/sessions", tag = "sessions", request_body = CreateSession,
    responses(
        (status = 201, description = "Session created; the session cookie is set too", body = SessionCreated),
        (status = 409, description = "A page in a browser that already played or has a session (a script's cookies do not count), or the study is complete", body = ErrorBody),
        (status = 422, description = "No consent (also: no body at all)", body = ErrorBody),
    ))]
async fn create_session(
    State(state): State<AppState>,
    headers: HeaderMap,
    JsonOrEmpty(body): JsonOrEmpty<CreateSession>,
) -> Result<Response, ApiError> {
    if body.consent != Some(true) {
        return Err(ApiError::unprocessable(
            "consent_required",
            "a session is created only with consent: send {\"consent\": true}",
        ));
    }
    // One play per browser is a browser's matter: a bot that keeps the
    // cookies it was sent still starts as many sessions as it likes.
    if !from_browser_page(&headers) {
        return created(&state).await;
    }
    if auth::has_finished(&state, &headers).await? {
        return Err(ApiError::conflict(
            "already_played",
            "this browser has already played: each person plays once",
        ));
    }
    if let Some(s) = auth::cookie_session(&state, &headers).await? {
        return Err(ApiError::conflict(
            "session_exists",
            format!(
                "this browser already has session {}: resume it with GET /api/sessions/{}",
                s.id, s.id
            ),
        ));
    }
    created(&state).await
}

/// Whether a request comes from a script on a page in a browser: browsers
/// mark their requests (`Sec-Fetch-*`, and `Origin` on a POST); HTTP
/// libraries and command-line tools send neither.
fn from_browser_page(headers: &HeaderMap) -> bool {
    ["sec-fetch-mode", "sec-fetch-site", "origin"]
        .iter()
        .any(|h| headers.contains_key(*h))
}

async fn created(state: &AppState) -> Result<Response, ApiError> {
    let created = service::create_session(state).await.map_err(create_error)?;
    let body = SessionCreated {
        session_id: created.id,
        token: created.token.as_str().to_owned(),
        condition: created.condition.name().to_owned(),
        variant: created.variant.name().to_owned(),
        config: created.config,
    };
    Ok((
        StatusCode::CREATED,
        AppendHeaders([(SET_COOKIE, auth::session_cookie(&created.token))]),
        Json(body),
    )
        .into_response())
}

/// The session and its stored log (to resume).
#[utoipa::path(get, path = "/api/sessions/{id}", tag = "sessions",
    params(("id" = String, Path, description = "The session id")),
    security(("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 200, body = SessionView),
        (status = 401, body = ErrorBody),
        (status = 404, body = ErrorBody),
    ))]
async fn get_session(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<Json<SessionView>, ApiError> {
    let session = authorize_session(&state, &headers, &id).await?;
    // Each event as the client sent it, plus the server's receive time and
    // the replayed state (extra fields a client's parser ignores).
    let events = state
        .store
        .stored_events(&id)
        .await?
        .into_iter()
        .map(|stored| {
            let mut event: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&stored.body)?;
            event.insert("received_at".into(), stored.received_at.into());
            event.insert("state".into(), stored.state.into());
            Ok(serde_json::Value::Object(event))
        })
        .collect::<Result<Vec<serde_json::Value>, serde_json::Error>>()
        .map_err(|e| ApiError::internal("stored event", e))?;
    state.store.touch(&id, &state.clock.timestamp()).await?;
    Ok(Json(SessionView {
        condition: session.condition.clone(),
        variant: session.variant.clone(),
        stage: session.stage()?,
        next_seq: session.next_seq,
        config: state.study.session_config(session.seed()),
        session_id: session.id,
        events,
    }))
}

/// Withdrawal: deletes the session and everything of it.
#[utoipa::path(delete, path = "/api/sessions/{id}", tag = "sessions",
    params(("id" = String, Path, description = "The session id")),
    security(("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 204, description = "Deleted; nothing of the session is left"),
        (status = 401, body = ErrorBody),
        (status = 404, body = ErrorBody),
    ))]
async fn delete_session(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    authorize_session(&state, &headers, &id).await?;
    state.store.delete_session(&id).await?;
    tracing::info!(session = %id, "session withdrawn");
    Ok((
        StatusCode::NO_CONTENT,
        AppendHeaders([(SET_COOKIE, auth::clear_session_cookie())]),
    )
        .into_response())
}

/// Appends a batch of events: idempotent per (session, seq), stored whole or
/// not at all, replayed against the stored log first, with the session's
/// own agent re-run so that every logged choice is the agent's. The body is
/// JSON (`Content-Type: application/json`); another declared type is a 415.
#[utoipa::path(post, path = "/api/sessions/{id}/events", tag = "sessions",
    params(("id" = String, Path, description = "The session id")),
    request_body = EventBatch,
    security(("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 200, description = "Stored, or recognised as stored (`duplicate: true`)", body = BatchAccepted),
        (status = 400, body = ErrorBody),
        (status = 401, body = ErrorBody),
        (status = 404, body = ErrorBody),
        (status = 409, description = "`seq_conflict`: same seq, other content; `seq_gap`: a batch is missing; `log_complete`", body = ErrorBody),
        (status = 413, description = "`batch_too_large`: more events or bytes than a batch may hold (the study's `[limits]`); `too_large`: a body over 1 MiB", body = ErrorBody),
        (status = 422, description = "`invalid_event`: the first event that does not follow from the log: not the world's, or not the choice, gaze or test step of the session's own agent (re-run from its seed), or a training action sooner than `action_ms` after the previous one (`event_index`, `event_type`); `time_in_future`: a `t_ms` later than the server's clock allows since the session began (plus the slack), refused but in a rehearsal; `empty_batch`; `invalid_body`", body = ErrorBody),
        (status = 429, description = "`too_many_batches`: the session sent batches faster than its cap allows; `session_full`: the session has stored the most events it may", body = ErrorBody,
            headers(("Retry-After" = u64, description = "Seconds to wait before sending the batch again"))),
    ))]
async fn post_events(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
    JsonBytes(bytes): JsonBytes,
) -> Result<Response, ApiError> {
    let limits = &state.study.limits;
    caps::check_bytes(limits, bytes.len())?;
    let body: SentBatch = json::parse(&bytes)?;
    let session = auth::authorize_session_key(&state, &headers, &id).await?;
    if let Some(rate) = &state.batch_rate {
        rate.check(&session.id)?;
    }
    caps::check_events(limits, body.events.len())?;
    let seq =
        i64::try_from(body.seq).map_err(|_| ApiError::unprocessable("invalid_body", "seq is too large"))?;
    let events = body
        .events
        .iter()
        .enumerate()
        .map(|(index, raw)| {
            serde_json::from_str::<Event>(raw.get()).map_err(|e| ApiError::BadEvent {
                code: "invalid_event",
                message: format!("event {index} of the batch is not a valid event: {e}"),
                index,
                event_type: serde_json::from_str::<serde_json::Value>(raw.get())
                    .ok()
                    .and_then(|v| v.get("type")?.as_str().map(str::to_owned)),
            })
        })
        .collect::<Result<Vec<Event>, ApiError>>()?;
    let now = state.clock.now();
    if !state.study.rehearsal {
        caps::check_clock(&events, now - session.created_at, limits.clock_slack_ms)?;
    }
    let append = Append {
        world: World::get(session.variant),
        condition: session.condition,
        config: state.study.session_config(session.seed),
        verify_choices: state.study.verify_choices,
        session_id: id,
        seq,
        batch: Batch::new(events),
        events_per_session: limits.events_per_session,
        now: crate::clock::timestamp(now),
    };
    let id = append.session_id.clone();
    let appended = state.batches.append(append).await.map_err(|e| match e {
        AppendError::Store(e) => e.into(),
        AppendError::NoSession => ApiError::NotFound(format!("no session `{id}`")),
        AppendError::Conflict { seq } => ApiError::conflict(
            "seq_conflict",
            format!("batch {seq} was already stored with other content"),
        ),
        AppendError::Gap { expected, got } => ApiError::conflict(
            "seq_gap",
            format!("the next batch must have seq {expected}, not {got}: send the missing batches first"),
        ),
        AppendError::Closed => ApiError::conflict(
            "log_complete",
            "the session's log is complete: the test has ended",
        ),
        e @ AppendError::SessionFull { .. } => ApiError::SessionLimit {
            code: "session_full",
            message: e.to_string(),
            // It will not take more later either; a client should stop sending.
            retry_after_secs: 3600,
        },
        AppendError::Rejected(LogError::Rejected(e)) => ApiError::BadEvent {
            code: "invalid_event",
            message: format!(
                "event {} of the batch does not follow from the log: {}",
                e.index, e.reason
            ),
            index: e.index,
            event_type: Some(e.event_type.to_owned()),
        },
        AppendError::Rejected(LogError::Corrupt(e)) => ApiError::internal("stored log", e),
    })?;
    let answer = Json(BatchAccepted {
        accepted: appended.accepted,
        duplicate: appended.duplicate,
        next_seq: appended.next_seq,
        stage: appended.stage,
    });
    if appended.stage.finished() {
        Ok((AppendHeaders([(SET_COOKIE, auth::finished_cookie())]), answer).into_response())
    } else {
        Ok(answer.into_response())
    }
}

/// Parses the survey's answers (numbers 1..7, exactly 18).
pub(crate) fn survey_answers(values: &[serde_json::Value]) -> Result<SurveyAnswers, ApiError> {
    let answers: Vec<Option<f64>> = values
        .iter()
        .map(|v| match v {
            serde_json::Value::Null => None,
            serde_json::Value::Number(n) => n.as_f64(),
            _ => Some(f64::NAN),
        })
        .collect();
    SurveyAnswers::parse(&answers).map_err(|p| ApiError::unprocessable("invalid_answers", p.message()))
}

pub(crate) fn survey_error(e: SurveyError) -> ApiError {
    match e {
        SurveyError::Store(e) => e.into(),
        SurveyError::NoSession => ApiError::NotFound("no such session".into()),
        SurveyError::NotTested => ApiError::conflict(
            "not_tested",
            "the questionnaire opens once the game is over and its log is complete",
        ),
        SurveyError::AlreadyAnswered => {
            ApiError::conflict("survey_exists", "the questionnaire was already answered")
        }
    }
}

/// The questionnaire: 18 seven-point answers and an optional comment.
#[utoipa::path(post, path = "/api/sessions/{id}/survey", tag = "sessions",
    params(("id" = String, Path, description = "The session id")),
    request_body = SurveySubmission,
    security(("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 201, body = SurveyStored),
        (status = 401, body = ErrorBody),
        (status = 409, description = "Already answered, or the game is not over", body = ErrorBody),
        (status = 422, body = ErrorBody),
    ))]
async fn post_survey(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
    JsonBody(body): JsonBody<SurveySubmission>,
) -> Result<Response, ApiError> {
    let session = authorize_session(&state, &headers, &id).await?;
    let answers = survey_answers(&body.answers)?;
    let comment = body.comment.unwrap_or_default();
    if comment.chars().count() > COMMENT_LIMIT {
        return Err(ApiError::unprocessable(
            "comment_too_long",
            format!("the comment is longer than {COMMENT_LIMIT} characters"),
        ));
    }
    service::submit_survey(&state, &session.id, &answers, &comment)
        .await
        .map_err(survey_error)?;
    Ok((
        StatusCode::CREATED,
        AppendHeaders([(SET_COOKIE, auth::finished_cookie())]),
        Json(SurveyStored {
            session_id: session.id,
            stage: SessionStage::Surveyed,
        }),
    )
        .into_response())
}

pub(crate) fn raffle_error(e: RaffleError) -> ApiError {
    match e {
        RaffleError::Store(e) => e.into(),
        RaffleError::NoSession => ApiError::unauthorized(),
        RaffleError::NotSurveyed => ApiError::conflict(
            "not_surveyed",
            "the raffle opens once the questionnaire is answered",
        ),
        RaffleError::SessionEntered => {
            ApiError::conflict("already_entered", "this session has already entered the raffle")
        }
        RaffleError::EmailEntered => {
            ApiError::conflict("email_entered", "this address has already entered the raffle")
        }
    }
}

/// Enters the raffle; stored apart from everything else.
#[utoipa::path(post, path = "/api/raffle", tag = "raffle", request_body = RaffleEntry,
    // The session's token in the body, or else the session's bearer or cookie.
    security((), ("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 201, body = RaffleEntered),
        (status = 401, description = "Not the token of a session", body = ErrorBody),
        (status = 409, description = "Same address or session again, not surveyed, or no raffle", body = ErrorBody),
        (status = 422, body = ErrorBody),
    ))]
async fn post_raffle(
    State(state): State<AppState>,
    headers: HeaderMap,
    JsonBody(body): JsonBody<RaffleEntry>,
) -> Result<(StatusCode, Json<RaffleEntered>), ApiError> {
    if !state.study.raffle.enabled {
        return Err(ApiError::conflict("raffle_disabled", "this study has no raffle"));
    }
    let email = Email::parse(&body.email).map_err(|m| ApiError::unprocessable("invalid_email", m))?;
    let token = body
        .token
        .as_deref()
        .or_else(|| auth::bearer(&headers))
        .or_else(|| auth::cookie(&headers, auth::SESSION_COOKIE))
        .ok_or_else(|| {
            ApiError::unprocessable(
                "invalid_body",
                "send the session's token: {\"email\": \"...\", \"token\": \"...\"}",
            )
        })?;
    let session = auth::session_of_token(&state, token)
        .await?
        .ok_or_else(ApiError::unauthorized)?;
    service::enter_raffle(&state, &session.id, &email)
        .await
        .map_err(raffle_error)?;
    Ok((
        StatusCode::CREATED,
        Json(RaffleEntered {
            entered: true,
            tickets: state.study.raffle.tickets_per_entry,
        }),
    ))
}

/// The study at a glance, for participants and bots.
#[utoipa::path(get, path = "/api/study", tag = "study", responses((status = 200, body = StudyInfo)))]
async fn get_study(State(state): State<AppState>) -> Result<Json<StudyInfo>, ApiError> {
    let study = &state.study;
    Ok(Json(StudyInfo {
        title: study.title.clone(),
        completed: state.store.completed().await?,
        target: study.target,
        conditions: study.conditions.iter().map(|c| c.name().to_owned()).collect(),
        variant: study.variant.name().to_owned(),
        raffle: study.raffle.enabled,
        rehearsal: study.rehearsal,
    }))
}
