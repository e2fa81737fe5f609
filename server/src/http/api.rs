//! The JSON API of `docs/api.md`: sessions, event batches, survey, withdrawal,
//! raffle, study. Used by the WASM client (cookie) and by bots (bearer).

use axum::extract::{Path, State};
use axum::http::header::SET_COOKIE;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{AppendHeaders, IntoResponse, Response};
use axum::{Extension, Json};
use shared::api::{
    BatchAccepted, CreateSession, EventBatch, QuestionnaireView, RaffleEntered, RaffleEntry, SessionCreated,
    SessionStage, SessionView, StudyInfo, SurveyBody, SurveyStored,
};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::http::AppState;
use crate::http::auth::{self, authorize_session};
use crate::http::error::{ApiError, ErrorBody};
use crate::http::json::{JsonBody, JsonBytes, JsonOrEmpty, QueryFields};
use crate::http::metrics::BatchAcknowledged;
use crate::service::batches;
use crate::service::participant::{self, RaffleError, Starter, SurveyError};
use crate::service::questionnaire::Submission;

pub fn router() -> OpenApiRouter<AppState> {
    [
        routes!(create_session),
        routes!(get_session, delete_session),
        routes!(post_events),
        routes!(post_survey),
        routes!(post_raffle),
        routes!(get_study),
        routes!(get_questionnaire),
    ]
    .into_iter()
    .fold(OpenApiRouter::new(), OpenApiRouter::routes)
}

/// Creates a session after consent and assigns its condition.
#[utoipa::path(post, path = "/api/sessions", tag = "sessions", request_body = CreateSession,
    params(crate::http::participant::RecruitmentIds),
    responses(
        (status = 201, description = "Session created; the session cookie is set too", body = SessionCreated),
        (status = 400, description = "A platform's study: its ids missing (`recruitment_ids_missing`) or malformed (`recruitment_ids_malformed`)", body = ErrorBody),
        (status = 409, description = "A page in a browser that already played or has a session (a script's cookies do not count), or the study is complete, or the platform's participant took part before (`already_took_part`), or an MTurk preview (`hit_not_accepted`)", body = ErrorBody),
        (status = 422, description = "No consent (also: no body at all)", body = ErrorBody),
    ))]
async fn create_session(
    State(state): State<AppState>,
    headers: HeaderMap,
    query: QueryFields,
    JsonOrEmpty(body): JsonOrEmpty<CreateSession>,
) -> Result<Response, ApiError> {
    if body.consent != Some(true) {
        return Err(ApiError::unprocessable(
            "consent_required",
            "a session is created only with consent: send {\"consent\": true}",
        ));
    }
    // A platform's study takes its participants' ids in the query, under
    // the names of its study URL.
    let arrival = state.study.arrival(|name| query.get(name))?;
    let starter = if from_browser_page(&headers) {
        auth::browser(&state, &headers).await?
    } else {
        Starter::Script
    };
    let created =
        participant::create_session(&state, starter, arrival, crate::locale::current().language).await?;
    let body = SessionCreated {
        session_id: created.id.to_string(),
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

/// Whether a request comes from a script on a page in a browser: browsers
/// mark their requests (`Sec-Fetch-*`, and `Origin` on a POST); HTTP
/// libraries and command-line tools send neither.
fn from_browser_page(headers: &HeaderMap) -> bool {
    ["sec-fetch-mode", "sec-fetch-site", "origin"]
        .iter()
        .any(|h| headers.contains_key(*h))
}

/// The session and its stored log (to resume).
#[utoipa::path(get, path = "/api/sessions/{id}", tag = "sessions",
    params(("id" = String, Path, description = "The session id")),
    security(("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 200, body = SessionView),
    ))]
async fn get_session(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<Json<SessionView>, ApiError> {
    let session = authorize_session(&state, &headers, &id).await?;
    Ok(Json(batches::view(&state, session).await?))
}

/// Withdrawal: deletes the session and everything of it.
#[utoipa::path(delete, path = "/api/sessions/{id}", tag = "sessions",
    params(("id" = String, Path, description = "The session id")),
    security(("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 204, description = "Deleted; nothing of the session is left"),
    ))]
async fn delete_session(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let session = authorize_session(&state, &headers, &id).await?;
    participant::withdraw(&state, &session.id).await?;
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
    batches::check_size(&state, bytes.len())?;
    let batch = batches::read(&bytes)?;
    let session = auth::authorize_session_key(&state, &headers, &id).await?;
    let appended = batches::append(&state, &session, batch).await?;
    let finished = appended.stage.finished();
    let acknowledged = BatchAcknowledged {
        events: appended.accepted,
        duplicate: appended.duplicate,
    };
    let answer = (Extension(acknowledged), Json(appended));
    if finished {
        Ok((AppendHeaders([(SET_COOKIE, auth::finished_cookie())]), answer).into_response())
    } else {
        Ok(answer.into_response())
    }
}

/// The questionnaire: answers by item id (`items`), or for the default
/// questionnaire the 18 seven-point answers and an optional comment.
#[utoipa::path(post, path = "/api/sessions/{id}/survey", tag = "sessions",
    params(("id" = String, Path, description = "The session id")),
    request_body = SurveyBody,
    security(("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 201, body = SurveyStored),
        (status = 409, description = "Already answered, or the game is not over", body = ErrorBody),
    ))]
async fn post_survey(
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
    JsonBody(body): JsonBody<SurveyBody>,
) -> Result<Response, ApiError> {
    let session = authorize_session(&state, &headers, &id).await?;
    let submission = match body {
        SurveyBody::ByItem(by_item) => {
            Submission::from_json(&by_item.items).map_err(SurveyError::InvalidAnswers)?
        }
        SurveyBody::Source(source) => Submission::Source {
            // A number, `null` (missing), or anything else (out of range).
            answers: source
                .answers
                .iter()
                .map(|v| match v {
                    serde_json::Value::Null => None,
                    serde_json::Value::Number(n) => n.as_f64(),
                    _ => Some(f64::NAN),
                })
                .collect(),
            comment: source.comment.unwrap_or_default(),
        },
    };
    participant::submit_survey(&state, &session.id, &submission).await?;
    Ok((
        StatusCode::CREATED,
        AppendHeaders([(SET_COOKIE, auth::finished_cookie())]),
        Json(SurveyStored {
            session_id: session.id.to_string(),
            stage: SessionStage::Surveyed,
        }),
    )
        .into_response())
}

/// Enters the raffle; stored apart from everything else.
#[utoipa::path(post, path = "/api/raffle", tag = "raffle", request_body = RaffleEntry,
    // The session's token in the body, or else the session's bearer or cookie.
    security((), ("bearer" = []), ("session_cookie" = [])),
    responses(
        (status = 201, body = RaffleEntered),
        (status = 401, description = "Not the token of a session", body = ErrorBody),
        (status = 409, description = "Same address or session again, not surveyed, or no raffle", body = ErrorBody),
    ))]
async fn post_raffle(
    State(state): State<AppState>,
    headers: HeaderMap,
    JsonBody(body): JsonBody<RaffleEntry>,
) -> Result<(StatusCode, Json<RaffleEntered>), ApiError> {
    if !state.study.raffle.enabled {
        return Err(RaffleError::Disabled.into());
    }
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
    let tickets = participant::enter_raffle(&state, &session.id, &body.email).await?;
    Ok((
        StatusCode::CREATED,
        Json(RaffleEntered {
            entered: true,
            tickets,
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

/// The questionnaire participants answer, in the study's wording: what
/// `POST /api/sessions/{id}/survey` takes, for bots answering any study's.
#[utoipa::path(get, path = "/api/questionnaire", tag = "study", responses((status = 200, body = QuestionnaireView)))]
async fn get_questionnaire(State(state): State<AppState>) -> Json<QuestionnaireView> {
    let study = &state.study;
    Json(study.questionnaire().view(study.questionnaire.is_none()))
}
