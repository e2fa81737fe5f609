//! The researcher's side: overview, login, exclusions, exports, raffle.
//! Every route needs the admin token or a named researcher's (bearer, or
//! the cookie of a sign-in; checked by `auth::admin_gate`, which also
//! refuses a viewer's changes); without it the answer is 401 and nothing
//! else. Every answer under `/admin` is `Cache-Control: no-store`.

use axum::Json;
use axum::extract::{Path, State};
use axum::http::header::SET_COOKIE;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{AppendHeaders, Html, IntoResponse, Redirect, Response};
use futures_util::{Stream, StreamExt, stream};
use minijinja::context;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::clock::Timestamp;
use crate::domain::{AdminSessionId, SessionId, SessionStage};
use crate::http::AppState;
use crate::http::auth::{self, Admin, Credential};
use crate::http::csv::{self, CsvSink};
use crate::http::error::{ApiError, ErrorBody};
use crate::http::json::accepts_html;
use crate::http::json::{FormFields, JsonBody, JsonOrEmpty, QueryParams, whole_or_null};
use crate::http::templates;
use crate::recruitment::Outcome;
use crate::service::admin::{self, DrawResult, Overview};
use crate::service::audit;
use crate::service::exports;
use crate::store::{SessionRow, Store, StoreError};

pub fn router() -> OpenApiRouter<AppState> {
    [
        routes!(overview_page),
        routes!(login_page, login),
        routes!(logout),
        routes!(overview_json),
        routes!(exclude, include),
        routes!(export_sessions),
        routes!(export_events),
        routes!(export_measures),
        routes!(export_surveys),
        routes!(export_survey_answers),
        routes!(export_participants),
        routes!(export_bonuses),
        routes!(export_codebook),
        routes!(raffle_export),
        routes!(raffle_draw),
    ]
    .into_iter()
    .fold(OpenApiRouter::new(), OpenApiRouter::routes)
}

fn login_form(state: &AppState, status: StatusCode, error: Option<&str>) -> Response {
    match templates::render(
        "admin_login.html",
        context! { title => "Researchers", study_title => &state.study.title, error },
    ) {
        Ok(html) => (status, Html(html)).into_response(),
        Err(e) => ApiError::internal("rendering the login page", e).into_response(),
    }
}

/// The 401 of the admin's pages: the sign-in form for a browser, the JSON
/// error of every other admin route for a script.
pub(crate) fn not_signed_in(state: &AppState, headers: &HeaderMap, error: Option<&str>) -> Response {
    if accepts_html(headers) {
        login_form(state, StatusCode::UNAUTHORIZED, error)
    } else {
        ApiError::Unauthorized(match error {
            Some(_) => "that is not the admin token".into(),
            None => auth::ADMIN_NEEDED.into(),
        })
        .into_response()
    }
}

/// How many of the latest questionnaire comments the overview lists.
const COMMENTS_SHOWN: i64 = 50;

/// The study at a glance: sessions by condition and stage, the funnel and
/// drop-off per condition, live activity (polling `/admin/api/overview`),
/// and the latest questionnaire comments.
#[utoipa::path(get, path = "/admin", tag = "admin",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, description = "The overview page (a login cookie is renewed)", content_type = "text/html"),
        (status = 401, description = "No admin token: a sign-in form for a browser, else the JSON error; nothing else",
            content((ErrorBody = "application/json"), ("text/html"))),
    ))]
async fn overview_page(
    admin: Option<Admin>,
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let Some(admin) = admin else {
        return Ok(not_signed_in(&state, &headers, None));
    };
    let overview = admin::overview(&state).await?;
    let comments = state.store.recent_comments(COMMENTS_SHOWN).await?;
    let study = &state.study;
    let html = templates::render(
        "admin.html",
        context! {
            title => "Overview",
            study_title => &study.title,
            variant => study.variant.name(),
            policy => study.assignment.name(),
            target => study.target,
            abandoned_after => study.abandoned_after_minutes,
            now => overview.now.to_string(),
            stages => SessionStage::ALL.iter().map(|s| s.name()).collect::<Vec<_>>(),
            overview => minijinja::value::Serde(&overview),
            comments => minijinja::value::Serde(&comments),
            comments_shown => COMMENTS_SHOWN,
            rehearsal => study.rehearsal,
            verify_choices => study.verify_choices,
            recruitment => recruitment_view(&state, &headers),
            researcher => &admin.name,
            role => admin.role.name(),
            may_change => admin.role.may_change(),
            pilot => study.pilot,
            period => state.store.current_period().await?,
            conditions => study.conditions.iter().map(|c| c.name()).collect::<Vec<_>>(),
            bonus => study.bonus.is_some(),
        },
    )
    .map_err(|e| ApiError::internal("rendering the overview", e))?;
    let signed_in = auth::cookie(&headers, auth::ADMIN_COOKIE).and_then(AdminSessionId::parse);
    if let (Credential::SignedIn, Some(id)) = (admin.credential, signed_in) {
        // Sent again, so that the page a sign-in leads to carries the cookie
        // too; the sign-in still ends when it was stored to end.
        let cookie = auth::admin_cookie(&id);
        return Ok((AppendHeaders([(SET_COOKIE, cookie)]), Html(html)).into_response());
    }
    Ok(Html(html).into_response())
}

/// The overview's recruitment: the study URL to paste into the platform,
/// and the completion codes.
fn recruitment_view(state: &AppState, headers: &HeaderMap) -> minijinja::Value {
    let recruitment = &state.study.recruitment;
    let base = match &state.public_url {
        Some(url) => url.join(""),
        // Without a public_url: the address the researcher reached.
        None => {
            let host = headers
                .get(axum::http::header::HOST)
                .and_then(|h| h.to_str().ok())
                .unwrap_or("localhost");
            format!("http://{host}")
        }
    };
    let codes: Option<Vec<minijinja::Value>> = recruitment.codes().map(|codes| {
        Outcome::ALL
            .iter()
            .map(|&o| context! { outcome => o.name(), code => codes.of(o) })
            .collect()
    });
    context! {
        platform => recruitment.name(),
        name => recruitment.display_name(),
        study_url => recruitment.study_url(&base),
        codes,
    }
}

/// The sign-in form.
#[utoipa::path(get, path = "/admin/login", tag = "admin",
    responses((status = 200, description = "The sign-in form", content_type = "text/html")))]
async fn login_page(State(state): State<AppState>) -> Response {
    login_form(&state, StatusCode::OK, None)
}

/// The sign-in form's field (documentation: the handler reads [`FormFields`]).
#[derive(ToSchema)]
pub struct LoginForm {
    /// The admin token.
    pub token: String,
}

/// Signs in with the admin token: stores a sign-in and sets an HttpOnly
/// cookie for `/admin` holding its random id (12 hours).
#[utoipa::path(post, path = "/admin/login", tag = "admin",
    request_body(content = LoginForm, content_type = "application/x-www-form-urlencoded",
        description = "`token` (also `admin_token` or `password`); a JSON object `{\"token\": \"...\"}` works too"),
    responses(
        (status = 303, description = "Signed in: the cookie (a random id, not the token) is set; on to /admin"),
        (status = 401, description = "Wrong token: the form again for a browser, else the JSON error",
            content((ErrorBody = "application/json"), ("text/html"))),
    ))]
async fn login(State(state): State<AppState>, headers: HeaderMap, form: FormFields) -> Response {
    let token = form
        .first(&["token", "admin_token", "password"])
        .unwrap_or_default()
        .trim();
    let Some((_, _, key)) = auth::token_holder(&state, token) else {
        return not_signed_in(
            &state,
            &headers,
            Some("That is not the admin token or a researcher's token."),
        );
    };
    let id = AdminSessionId::generate();
    let now = state.clock.now();
    let expires = now + time::Duration::seconds(i64::from(auth::ADMIN_SESSION_SECS));
    let stored = state
        .store
        .create_admin_session(&id.hash(&key), Timestamp::new(now), Timestamp::new(expires))
        .await;
    if let Err(e) = stored {
        return ApiError::from(e).into_response();
    }
    (
        AppendHeaders([(SET_COOKIE, auth::admin_cookie(&id))]),
        Redirect::to("/admin"),
    )
        .into_response()
}

/// Signs out: the sign-in the cookie names is deleted (that cookie is then
/// refused everywhere) and the cookie cleared.
#[utoipa::path(post, path = "/admin/logout", tag = "admin",
    responses((status = 303, description = "Signed out: on to the sign-in form")))]
async fn logout(State(state): State<AppState>, headers: HeaderMap) -> Response {
    if let Some(id) = auth::cookie(&headers, auth::ADMIN_COOKIE).and_then(AdminSessionId::parse) {
        // Whoever signed in: only their sign-in's hash matches a row.
        for (_, _, key) in auth::sign_in_holders(&state) {
            if let Err(e) = state.store.delete_admin_session(&id.hash(&key)).await {
                // Not signed out: the answer must not say so.
                return ApiError::from(e).into_response();
            }
        }
    }
    (
        AppendHeaders([(SET_COOKIE, auth::clear_admin_cookie())]),
        Redirect::to("/admin/login"),
    )
        .into_response()
}

/// The overview as JSON (the overview page polls it).
#[utoipa::path(get, path = "/admin/api/overview", tag = "admin",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, body = Overview)))]
async fn overview_json(_: Admin, State(state): State<AppState>) -> Result<Json<Overview>, ApiError> {
    Ok(Json(admin::overview(&state).await?))
}

#[derive(Debug, Default, Deserialize, ToSchema)]
pub struct Exclusion {
    /// Why the session is excluded from analyses (required, not blank; at
    /// most 1000 characters once trimmed). The pattern: some character that
    /// is not white space as `str::trim` sees it.
    #[serde(default)]
    #[schema(
        required = true,
        min_length = 1,
        max_length = 1000,
        pattern = r"[^\t\n\u000b\f\r \u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub reason: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ExclusionState {
    #[schema(value_type = String)]
    pub session_id: SessionId,
    pub excluded: bool,
    pub reason: Option<String>,
}

/// Excludes a session from analyses; it stays in the exports with the flag.
#[utoipa::path(post, path = "/admin/sessions/{id}/exclude", tag = "admin",
    params(("id" = String, Path, description = "The session id")),
    request_body = Exclusion,
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, body = ExclusionState),
        (status = 422, description = "No reason", body = ErrorBody),
    ))]
async fn exclude(
    admin: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonOrEmpty(body): JsonOrEmpty<Exclusion>,
) -> Result<Json<ExclusionState>, ApiError> {
    let (session_id, reason) = audit::exclude(&state, &admin.actor(), &id, &body.reason).await?;
    Ok(Json(ExclusionState {
        session_id,
        excluded: true,
        reason: Some(reason.as_str().to_owned()),
    }))
}

/// Why an exclusion is undone, or a session deleted (for the audit log).
#[derive(Debug, Default, Deserialize, ToSchema)]
pub struct Restoration {
    /// Optional when undoing an exclusion; at most 1000 characters.
    #[serde(default)]
    #[schema(max_length = 1000)]
    pub reason: String,
}

/// Undoes an exclusion (an optional `{"reason": "..."}` goes to the audit log).
#[utoipa::path(delete, path = "/admin/sessions/{id}/exclude", tag = "admin",
    params(("id" = String, Path, description = "The session id")),
    request_body(content = Option<Restoration>, description = "Optional"),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, body = ExclusionState), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn include(
    admin: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonOrEmpty(body): JsonOrEmpty<Restoration>,
) -> Result<Json<ExclusionState>, ApiError> {
    let session_id = audit::restore(&state, &admin.actor(), &id, &body.reason).await?;
    Ok(Json(ExclusionState {
        session_id,
        excluded: false,
        reason: None,
    }))
}

/// Writes an export's rows, each made by `format`; the first failure ends
/// the body with an error.
async fn produce<T>(
    sink: CsvSink,
    rows: impl Stream<Item = Result<T, StoreError>>,
    format: impl Fn(T) -> Result<Vec<String>, String>,
) {
    sink.write_all(rows.map(|row| row.map_err(|e| e.to_string()).and_then(&format)))
        .await
}

/// One row per session.
#[utoipa::path(get, path = "/admin/export/sessions.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed", content_type = "text/csv")))]
async fn export_sessions(_: Admin, State(state): State<AppState>) -> Response {
    let header = exports::header(&exports::sessions_columns());
    let cutoff = state.clock.minutes_ago(state.study.abandoned_after_minutes);
    csv::csv_response("sessions.csv", header, move |sink| async move {
        let store = state.store.clone();
        produce(sink, store.stream_sessions(), |row| {
            let abandoned = crate::domain::abandoned(row.session.stage, row.session.last_seen_at, cutoff);
            Ok(exports::session_row(&row, abandoned))
        })
        .await
    })
}

/// The recruitment platform's ids of each session that came through one
/// (to pay participants): the only export that holds them.
#[utoipa::path(get, path = "/admin/export/participants.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed", content_type = "text/csv")))]
async fn export_participants(_: Admin, State(state): State<AppState>) -> Response {
    let header = exports::header(&exports::participants_columns(&state.study));
    csv::csv_response("participants.csv", header, move |sink| async move {
        let store = state.store.clone();
        let rule = state.study.bonus.as_ref();
        produce(sink, store.stream_participants(), |row| {
            exports::participant_row(&row, rule)
        })
        .await
    })
}

/// Each completed platform participant's bonus above zero, as Prolific's
/// bulk bonus payment takes it: `participant_id,amount` a line, no header
/// (empty without a `[bonus]` rule).
#[utoipa::path(get, path = "/admin/export/bonuses.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV without a header, streamed", content_type = "text/csv")))]
async fn export_bonuses(_: Admin, State(state): State<AppState>) -> Response {
    csv::csv_response("bonuses.csv", Vec::new(), move |sink| async move {
        let Some(rule) = state.study.bonus.as_ref() else {
            return sink.write_all(stream::empty()).await;
        };
        let lines = state
            .store
            .stream_participants()
            .map(|row| {
                row.map_err(|e| e.to_string())
                    .and_then(|row| exports::bonus_line(&row, rule))
            })
            .filter_map(|line| async move { line.transpose() });
        sink.write_all(lines).await
    })
}

/// One row per event (long format), with receive time and replayed state.
#[utoipa::path(get, path = "/admin/export/events.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed", content_type = "text/csv")))]
async fn export_events(_: Admin, State(state): State<AppState>) -> Response {
    let header = exports::header(&exports::events_columns());
    csv::csv_response("events.csv", header, move |sink| async move {
        let store = state.store.clone();
        produce(sink, store.stream_events(), |row| exports::event_row(&row)).await
    })
}

/// One row per session: every measure of the spec, computed by replay.
#[utoipa::path(get, path = "/admin/export/measures.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed; undefined values are empty cells", content_type = "text/csv")))]
async fn export_measures(_: Admin, State(state): State<AppState>) -> Response {
    let header = exports::header(&exports::measures_columns());
    csv::csv_response("measures.csv", header, move |sink| async move {
        let store = state.store.clone();
        let records = store
            .stream_session_rows()
            .then(|session| measures_record(&store, session));
        sink.write_all(records).await
    })
}

/// A row of `measures.csv`: who the session is, then its measures by replay.
async fn measures_record(
    store: &Store,
    session: Result<SessionRow, StoreError>,
) -> Result<Vec<String>, String> {
    let session = session.map_err(|e| format!("measures: {e}"))?;
    let measures = crate::service::analysis::session_measures(store, &session)
        .await
        .map_err(|e| format!("measures: {e:#}"))?;
    let mut record = vec![
        session.id.to_string(),
        session.condition.name().to_owned(),
        session.variant.name().to_owned(),
        session.stage.name().to_owned(),
        session.excluded.to_string(),
    ];
    record.extend(exports::measure_cells(Some(&measures)));
    record.extend(exports::flag_cells(session.flags()));
    Ok(record)
}

/// One row per questionnaire, items `q1`..`q18`.
#[utoipa::path(get, path = "/admin/export/surveys.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed", content_type = "text/csv")))]
async fn export_surveys(_: Admin, State(state): State<AppState>) -> Response {
    let header = exports::header(&exports::surveys_columns(&state.study));
    csv::csv_response("surveys.csv", header, move |sink| async move {
        let store = state.store.clone();
        match state.study.questionnaire.clone() {
            // The source's questionnaire: its own table, as it always was.
            None => produce(sink, store.stream_surveys(), |row| Ok(exports::survey_row(&row))).await,
            Some(q) => {
                sink.write_all(exports::own_survey_rows(q, store.stream_questionnaires()))
                    .await
            }
        }
    })
}

/// Every questionnaire in long form: one row per value answered (session,
/// page, item id, kind, answer).
#[utoipa::path(get, path = "/admin/export/survey_answers.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed", content_type = "text/csv")))]
async fn export_survey_answers(_: Admin, State(state): State<AppState>) -> Response {
    let header = exports::header(&exports::survey_answers_columns());
    csv::csv_response("survey_answers.csv", header, move |sink| async move {
        let store = state.store.clone();
        produce(sink, store.stream_answers(), |row| {
            Ok(exports::survey_answer_row(&row))
        })
        .await
    })
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct CodebookQuery {
    #[param(schema_with = codebook_format)]
    pub format: Option<String>,
}

fn codebook_format() -> utoipa::openapi::Object {
    crate::http::openapi::names(["csv", "json"])
        .description(Some("`csv` (default) or `json`, in any case."))
        .build()
}

#[derive(Debug, Serialize, ToSchema)]
pub struct CodebookEntry {
    pub schema_version: &'static str,
    pub file: &'static str,
    pub column: String,
    #[serde(rename = "type")]
    pub kind: &'static str,
    pub unit: &'static str,
    pub meaning: String,
}

/// Every column of every export: meaning, type, unit; with the schema version.
#[utoipa::path(get, path = "/admin/export/codebook", tag = "exports",
    params(CodebookQuery),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, description = "CSV (or JSON with `?format=json`)",
            content(("text/csv"), (Vec<CodebookEntry> = "application/json"))),
    ))]
async fn export_codebook(
    _: Admin,
    State(state): State<AppState>,
    QueryParams(query): QueryParams<CodebookQuery>,
) -> Result<Response, ApiError> {
    let entries: Vec<CodebookEntry> = exports::codebook(&state.study)
        .into_iter()
        .flat_map(|(file, columns)| {
            columns.into_iter().map(move |c| CodebookEntry {
                schema_version: exports::SCHEMA_VERSION,
                file,
                column: c.name,
                kind: c.kind,
                unit: c.unit,
                meaning: c.meaning,
            })
        })
        .collect();
    match query.format.map(|f| f.to_ascii_lowercase()).as_deref() {
        Some("json") => Ok(Json(entries).into_response()),
        None | Some("csv") => {
            let header = ["schema_version", "file", "column", "type", "unit", "meaning"]
                .map(str::to_owned)
                .to_vec();
            Ok(csv::csv_response("codebook.csv", header, move |sink| {
                sink.write_all(stream::iter(entries.into_iter().map(|e| {
                    Ok(vec![
                        e.schema_version.to_owned(),
                        e.file.to_owned(),
                        e.column,
                        e.kind.to_owned(),
                        e.unit.to_owned(),
                        e.meaning,
                    ])
                })))
            }))
        }
        Some(other) => Err(ApiError::unprocessable(
            "invalid_format",
            format!("format must be csv or json, not `{other}`"),
        )),
    }
}

/// The raffle entries, never joined to anything (ordered by their random id).
#[utoipa::path(get, path = "/admin/raffle/export.csv", tag = "raffle",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed", content_type = "text/csv")))]
async fn raffle_export(_: Admin, State(state): State<AppState>) -> Response {
    let header = exports::header(&exports::raffle_columns());
    csv::csv_response("raffle.csv", header, move |sink| async move {
        let store = state.store.clone();
        produce(sink, store.stream_raffle_entries(), |row| {
            Ok(exports::raffle_row(&row))
        })
        .await
    })
}

#[derive(Debug, Deserialize, ToSchema)]
pub struct DrawRequest {
    /// How many winners (at most the number of entries are drawn).
    #[serde(deserialize_with = "shared::api::whole")]
    #[schema(minimum = 1, maximum = 2147483647)]
    pub winners: u32,
    /// Repeat a draw with its seed; without one a seed is drawn and shown.
    #[serde(default, deserialize_with = "whole_or_null")]
    #[schema(maximum = 18446744073709551615_u64)]
    pub seed: Option<u64>,
}

/// Draws winners weighted by tickets from a seed that is stored and shown.
#[utoipa::path(post, path = "/admin/raffle/draw", tag = "raffle",
    request_body = DrawRequest,
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, body = DrawResult), (status = 401, body = ErrorBody),
        (status = 422, description = "`invalid_winners`: `winners` is not from 1 to 2147483647; `invalid_body`: \
            not of this shape", body = ErrorBody)))]
async fn raffle_draw(
    admin: Admin,
    State(state): State<AppState>,
    JsonBody(body): JsonBody<DrawRequest>,
) -> Result<Json<DrawResult>, ApiError> {
    let drawn = draw_audited(&state, &admin, body.winners, body.seed).await?;
    Ok(Json(drawn))
}

/// A draw, and its audit row (the draw's id, seed and size).
pub(crate) async fn draw_audited(
    state: &AppState,
    admin: &Admin,
    winners: u32,
    seed: Option<u64>,
) -> Result<DrawResult, ApiError> {
    let drawn = admin::draw_raffle(state, winners, seed).await?;
    let detail = format!(
        "draw {}: {} winners of {} entries, seed {}",
        drawn.draw_id,
        drawn.winners.len(),
        drawn.entries,
        drawn.seed
    );
    audit::record(state, &admin.actor(), audit::Action::RaffleDraw, None, detail).await;
    Ok(drawn)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(json: &str) -> Result<DrawRequest, serde_json::Error> {
        serde_json::from_str(json)
    }

    #[test]
    fn a_draw_takes_whole_numbers_also_written_as_floats() {
        let request = draw(r#"{"winners": 2.0, "seed": 612.0}"#).unwrap();
        assert_eq!((request.winners, request.seed), (2, Some(612)));
        assert_eq!(draw(r#"{"winners": 1, "seed": null}"#).unwrap().seed, None);
        assert_eq!(draw(r#"{"winners": 1}"#).unwrap().seed, None);
        let max = draw(r#"{"winners": 4294967295, "seed": 18446744073709551615}"#).unwrap();
        assert_eq!((max.winners, max.seed), (u32::MAX, Some(u64::MAX)));
        for bad in [
            r#"{"winners": 2.5}"#,
            r#"{"winners": -1}"#,
            r#"{"winners": 4294967296}"#,
            r#"{"winners": 1, "seed": 1.8446744073709552e19}"#,
            r#"{"winners": "1"}"#,
        ] {
            assert!(draw(bad).is_err(), "{bad}");
        }
    }
}
