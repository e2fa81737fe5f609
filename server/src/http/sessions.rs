//! The researcher's sessions: the list (filters), a page per session (its
//! record and the viewer), their JSON, the agent's mind at a step, and the
//! live streams (server-sent events) that the viewer and the overview
//! follow. Behind the admin gate like every `/admin` path; reads only.

use std::collections::VecDeque;
use std::convert::Infallible;

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use futures_util::{Stream, StreamExt, stream};
use minijinja::context;
use shared::Condition;
use shared::api::SessionStage;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::domain::SessionId;
use crate::http::AppState;
use crate::http::admin::not_signed_in;
use crate::http::auth::Admin;
use crate::http::error::{ApiError, ErrorBody};
use crate::http::json::QueryFields;
use crate::http::{openapi, templates};
use crate::service::admin::{self, Overview};
use crate::service::live::{Change, Wake, Watcher};
use crate::service::sessions::{
    self, BatchAppended, MindAt, SessionFilter, SessionList, SessionLog, SessionRecord,
};

pub fn router() -> OpenApiRouter<AppState> {
    [
        routes!(sessions_page),
        routes!(session_page),
        routes!(sessions_json),
        routes!(session_json),
        routes!(session_log),
        routes!(session_live),
        routes!(session_mind),
        routes!(overview_live),
    ]
    .into_iter()
    .fold(OpenApiRouter::new(), OpenApiRouter::routes)
}

/// The list's filters from a query; an empty value is no filter (a form's
/// "any").
fn filter_of(query: &QueryFields) -> Result<SessionFilter, String> {
    let given = |name: &str| query.get(name).map(str::trim).filter(|v| !v.is_empty());
    let day = |name: &str| {
        given(name)
            .map(|v| {
                time::Date::parse(v, time::macros::format_description!("[year]-[month]-[day]"))
                    .map_err(|_| format!("`{name}` must be a day as YYYY-MM-DD, not `{v}`"))
            })
            .transpose()
    };
    Ok(SessionFilter {
        condition: given("condition")
            .map(|v| v.parse::<Condition>().map_err(|e| e.to_string()))
            .transpose()?,
        stage: given("stage")
            .map(|v| v.parse::<SessionStage>().map_err(|e| e.to_string()))
            .transpose()?,
        excluded: given("excluded")
            .map(|v| match v {
                "true" | "yes" => Ok(true),
                "false" | "no" => Ok(false),
                other => Err(format!("`excluded` must be true or false, not `{other}`")),
            })
            .transpose()?,
        from: day("from")?,
        to: day("to")?,
        id: given("id").map(str::to_owned),
    })
}

/// The sessions list's filters as the document gives them: each may be
/// left out or empty ("any", as the page's form sends it), else one of the
/// names the server reads. `filter_of` reads them.
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // the document's description of the query; read by `filter_of`
struct SessionFilterParams {
    /// One condition.
    #[param(schema_with = condition_filter)]
    condition: Option<String>,
    /// One stage.
    #[param(schema_with = stage_filter)]
    stage: Option<String>,
    /// `true` or `false` (`yes`, `no`).
    #[param(schema_with = excluded_filter)]
    excluded: Option<String>,
    /// Consent on or after this day (YYYY-MM-DD, UTC).
    #[param(schema_with = day_filter)]
    from: Option<String>,
    /// Consent on or before this day (YYYY-MM-DD, UTC).
    #[param(schema_with = day_filter)]
    to: Option<String>,
    /// Part of the session id.
    id: Option<String>,
}

/// A text that is empty (any) or one of `names`.
fn names_or_empty(names: impl IntoIterator<Item = &'static str>) -> utoipa::openapi::Object {
    openapi::names(std::iter::once("").chain(names)).build()
}

fn condition_filter() -> utoipa::openapi::Object {
    names_or_empty(Condition::ALL.map(Condition::name))
}

fn stage_filter() -> utoipa::openapi::Object {
    names_or_empty(SessionStage::ALL.map(SessionStage::name))
}

fn excluded_filter() -> utoipa::openapi::Object {
    names_or_empty(["true", "false", "yes", "no"])
}

/// Empty (any day) or a day, `YYYY-MM-DD`.
fn day_filter() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{KnownFormat, ObjectBuilder, SchemaFormat, Type};
    openapi::or_empty(
        ObjectBuilder::new()
            .schema_type(Type::String)
            .format(Some(SchemaFormat::KnownFormat(KnownFormat::Date))),
    )
}

fn invalid_filter(message: String) -> ApiError {
    ApiError::unprocessable("invalid_filter", message)
}

/// The session id of a path: a text that is no session id names no session.
fn session_id(id: &str) -> Result<SessionId, ApiError> {
    id.parse()
        .map_err(|_| ApiError::NotFound(format!("no session `{id}`")))
}

fn page(name: &str, context: minijinja::Value) -> Result<Response, ApiError> {
    templates::render(name, context)
        .map(|html| Html(html).into_response())
        .map_err(|e| ApiError::internal("rendering a session page", e))
}

/// Every session, newest first, filtered by condition, stage, exclusion,
/// the day of consent, and part of the id.
#[utoipa::path(get, path = "/admin/sessions", tag = "admin",
    params(SessionFilterParams),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, description = "The sessions page", content_type = "text/html"),
        (status = 422, description = "A filter that is not a value it can take: the page says which", content_type = "text/html"),
    ))]
async fn sessions_page(
    admin: Option<Admin>,
    State(state): State<AppState>,
    headers: HeaderMap,
    query: QueryFields,
) -> Result<Response, ApiError> {
    if admin.is_none() {
        return Ok(not_signed_in(&state, &headers, None));
    }
    let (filter, problem) = match filter_of(&query) {
        Ok(filter) => (filter, None),
        Err(problem) => (SessionFilter::default(), Some(problem)),
    };
    let list = sessions::list(&state, &filter).await?;
    let mut response = page(
        "sessions.html",
        context! {
            title => "Sessions",
            study_title => &state.study.title,
            conditions => state.study.conditions.iter().map(|c| c.name()).collect::<Vec<_>>(),
            stages => SessionStage::ALL.iter().map(|s| s.name()).collect::<Vec<_>>(),
            chosen => context! {
                condition => query.get("condition"),
                stage => query.get("stage"),
                excluded => query.get("excluded"),
                from => query.get("from"),
                to => query.get("to"),
                id => query.get("id"),
            },
            problem => problem.clone(),
            // After the session page's "Delete": say it was done.
            deleted => query.get("deleted").is_some(),
            list => minijinja::value::Serde(&list),
            limit => sessions::LIST_LIMIT,
        },
    )?;
    if problem.is_some() {
        *response.status_mut() = StatusCode::UNPROCESSABLE_ENTITY;
    }
    Ok(response)
}

/// One session: its record, the viewer (live while it is being played),
/// and `?step=k` opens the viewer at step k (a shared moment).
#[utoipa::path(get, path = "/admin/sessions/{id}", tag = "admin",
    params(
        ("id" = String, Path, description = "The session id"),
        ("step" = Option<u32>, Query, description = "Open the viewer at this step"),
    ),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, description = "The session's page", content_type = "text/html"),
        (status = 404, description = "No such session", body = ErrorBody),
        (status = 422, description = "A `step` that is not a whole number", body = ErrorBody),
    ))]
async fn session_page(
    admin: Option<Admin>,
    State(state): State<AppState>,
    headers: HeaderMap,
    Path(id): Path<String>,
    query: QueryFields,
) -> Result<Response, ApiError> {
    if admin.is_none() {
        return Ok(not_signed_in(&state, &headers, None));
    }
    let id = session_id(&id)?;
    let record = sessions::record(&state, &id).await?;
    // A step as the document declares it (int32, not negative).
    let step = query
        .get("step")
        .map(|v| {
            v.trim()
                .parse::<u32>()
                .ok()
                .filter(|&s| i32::try_from(s).is_ok())
                .ok_or_else(|| {
                    ApiError::unprocessable(
                        "invalid_query",
                        format!("`step` must be a whole number, not `{v}`"),
                    )
                })
        })
        .transpose()?;
    page(
        "session.html",
        context! {
            title => format!("Session {id}"),
            study_title => &state.study.title,
            session => minijinja::value::Serde(&record),
            live => !record.summary.stage.finished(),
            step,
            may_change => admin.as_ref().is_some_and(|a| a.role.may_change()),
            // The viewer's picture in the game's words (the study's default language).
            strings_json => templates::json_attribute(&serde_json::Value::Object(
                state.texts.game_strings(state.texts.default_language())
            )),
        },
    )
}

/// The sessions list as JSON (the same filters as the page; at most 500 shown).
#[utoipa::path(get, path = "/admin/api/sessions", tag = "admin",
    params(SessionFilterParams),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, body = SessionList),
        (status = 422, description = "A filter that is not a value it can take", body = ErrorBody),
    ))]
async fn sessions_json(
    _: Admin,
    State(state): State<AppState>,
    query: QueryFields,
) -> Result<Json<SessionList>, ApiError> {
    let filter = filter_of(&query).map_err(invalid_filter)?;
    Ok(Json(sessions::list(&state, &filter).await?))
}

/// One session's record: measures, questionnaire, batches with receive
/// times, exclusion.
#[utoipa::path(get, path = "/admin/api/sessions/{id}", tag = "admin",
    params(("id" = String, Path, description = "The session id")),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, body = SessionRecord), (status = 404, body = ErrorBody)))]
async fn session_json(
    _: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<SessionRecord>, ApiError> {
    Ok(Json(sessions::record(&state, &session_id(&id)?).await?))
}

/// A session's game and whole log, for the viewer's replay.
#[utoipa::path(get, path = "/admin/api/sessions/{id}/log", tag = "admin",
    params(("id" = String, Path, description = "The session id")),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, body = SessionLog),
        (status = 404, body = ErrorBody),
        (status = 409, description = "`stored_log_unusable`: a stored event does not read back", body = ErrorBody),
    ))]
async fn session_log(
    _: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<SessionLog>, ApiError> {
    Ok(Json(sessions::log(&state, &session_id(&id)?).await?))
}

/// The agent's mind at a moment, by the server's replay of the stored log
/// with the session's own agent: `step=k` (right after the k-th action;
/// 0 is the first event), or `event=i` (right after event i), or, with
/// neither, after the last event. Every stored log has its mind: a logged
/// choice that is not the agent's own (a rehearsal without verification)
/// is taken as logged, and its `why` says so.
#[utoipa::path(get, path = "/admin/api/sessions/{id}/mind", tag = "admin",
    params(
        ("id" = String, Path, description = "The session id"),
        ("step" = Option<u32>, Query, description = "Right after the step-th action"),
        ("event" = Option<u32>, Query, description = "Right after the event at this position"),
    ),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, body = shared::mind::Moment),
        (status = 404, body = ErrorBody),
        (status = 409, description = "`stored_log_unusable`: the stored log does not replay up to that moment (changed behind the server's back)", body = ErrorBody),
        (status = 422, description = "A step or event beyond the log, or both asked for", body = ErrorBody),
    ))]
async fn session_mind(
    _: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: QueryFields,
) -> Result<Json<shared::mind::Moment>, ApiError> {
    let number = |name: &str| {
        query
            .get(name)
            .map(|v| {
                v.trim().parse::<u32>().map_err(|_| {
                    ApiError::unprocessable(
                        "invalid_query",
                        format!("`{name}` must be a whole number, not `{v}`"),
                    )
                })
            })
            .transpose()
    };
    let at = match (number("step")?, number("event")?) {
        (Some(step), None) => MindAt::Step(step),
        (None, Some(event)) => MindAt::Event(event as usize),
        (None, None) => MindAt::End,
        (Some(_), Some(_)) => {
            return Err(ApiError::unprocessable(
                "invalid_query",
                "ask for a step or an event, not both",
            ));
        }
    };
    let id = session_id(&id)?;
    Ok(Json(sessions::mind(&state, &id, at).await?))
}

type Events = std::pin::Pin<Box<dyn Stream<Item = Result<Event, Infallible>> + Send>>;

/// A stream of server-sent events, with a comment every 15 s so that
/// proxies and the idle timeout leave a quiet stream open.
fn sse(events: Events) -> Response {
    Sse::new(events).keep_alive(KeepAlive::default()).into_response()
}

fn json_event(name: &str, data: &impl serde::Serialize) -> Event {
    Event::default()
        .event(name)
        .json_data(data)
        .unwrap_or_else(|e| Event::default().event("error").data(e.to_string()))
}

/// Follows a session as its batches arrive (server-sent events): first
/// `log` (the same JSON as `/log`), then a `batch` for each stored batch,
/// `gone` when it is withdrawn. Watching changes nothing.
#[utoipa::path(get, path = "/admin/api/sessions/{id}/live", tag = "admin",
    params(("id" = String, Path, description = "The session id")),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, description = "`text/event-stream`: `log` (a SessionLog), then `batch` (a BatchAppended) per batch, `gone` on withdrawal",
            content_type = "text/event-stream", body = String),
        (status = 404, body = ErrorBody),
        (status = 409, description = "`stored_log_unusable`: a stored event does not read back", body = ErrorBody),
    ))]
async fn session_live(
    _: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let id = session_id(&id)?;
    // Subscribed before the log is read: a batch stored in between is
    // signalled, and read from the store after what the log held.
    let watcher = state.live.subscribe();
    let log = sessions::log(&state, &id).await?;
    let first = json_event("log", &log);
    let tail = Tail {
        held: log.events.len() as i64,
        state,
        id,
        watcher,
        queued: VecDeque::new(),
        gone: false,
    };
    let rest = stream::unfold(tail, |mut tail| async move {
        let event = tail.next().await?;
        Some((Ok(event), tail))
    });
    Ok(sse(stream::once(async { Ok(first) }).chain(rest).boxed()))
}

/// A live viewer's side of the stream: what it holds, what is queued.
struct Tail {
    state: AppState,
    id: SessionId,
    /// Events the viewer has been sent.
    held: i64,
    watcher: Watcher,
    queued: VecDeque<BatchAppended>,
    gone: bool,
}

impl Tail {
    async fn next(&mut self) -> Option<Event> {
        loop {
            if let Some(batch) = self.queued.pop_front() {
                self.held = batch.first_event + batch.events.len() as i64;
                return Some(json_event("batch", &batch));
            }
            if self.gone {
                return None;
            }
            match self.watcher.next().await {
                Wake::Closed => return None,
                Wake::Changed(change) if change.session() != self.id => continue,
                Wake::Changed(Change::Created(_) | Change::Surveyed(_)) => continue,
                Wake::Changed(Change::Withdrawn(_)) => {
                    self.gone = true;
                    return Some(Event::default().event("gone").data("{}"));
                }
                Wake::Changed(Change::Batch(_)) | Wake::LookAgain => {}
            }
            match sessions::appended_since(&self.state, &self.id, self.held).await {
                Ok(Some(batches)) => self.queued.extend(batches),
                Ok(None) => {
                    self.gone = true;
                    return Some(Event::default().event("gone").data("{}"));
                }
                // The next signal or tick tries again.
                Err(e) => {
                    tracing::warn!(session = %self.id, error = %e, "a live viewer could not read the session")
                }
            }
        }
    }
}

/// The overview as it changes (server-sent events): `overview` (the JSON
/// of `/admin/api/overview`) at once, then again after changes, at most
/// once a second.
#[utoipa::path(get, path = "/admin/api/overview/live", tag = "admin",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "`text/event-stream`: `overview` events, each an Overview",
        content_type = "text/event-stream", body = String)))]
async fn overview_live(_: Admin, State(state): State<AppState>) -> Result<Response, ApiError> {
    let watcher = state.live.subscribe();
    let first: Overview = admin::overview(&state).await?;
    let first = json_event("overview", &first);
    let rest = stream::unfold((state, watcher), |(state, mut watcher)| async move {
        loop {
            if watcher.next().await == Wake::Closed {
                return None;
            }
            // Changes come in bursts: one overview for each second of them.
            tokio::time::sleep(std::time::Duration::from_secs(1)).await;
            watcher.skip_queued();
            match admin::overview(&state).await {
                Ok(overview) => return Some((Ok(json_event("overview", &overview)), (state, watcher))),
                Err(e) => tracing::warn!(error = %e, "the live overview could not be made"),
            }
        }
    });
    Ok(sse(stream::once(async { Ok(first) }).chain(rest).boxed()))
}
