//! The researcher's annotations of sessions (`service::annotations`): the
//! code book, a session's annotations, and creating, changing and deleting
//! one, as JSON under `/admin/api`; every annotation as
//! `/admin/export/annotations.csv`. Behind the admin gate, as all of `/admin`.

use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::http::AppState;
use crate::http::auth::Admin;
use crate::http::csv;
use crate::http::error::{ApiError, ErrorBody};
use crate::http::json::{JsonBody, whole_or_null};
use crate::service::annotations::{self, AnnotationEdit, NewAnnotation};
use crate::service::audit::{self, Action};
use crate::service::exports;
use crate::store::annotations::AnnotationRow;

pub fn router() -> OpenApiRouter<AppState> {
    [
        routes!(codebook),
        routes!(list, create),
        routes!(edit, delete),
        routes!(export_annotations),
    ]
    .into_iter()
    .fold(OpenApiRouter::new(), OpenApiRouter::routes)
}

/// One code of the study file's `[annotations]`.
#[derive(Debug, Serialize, ToSchema)]
pub struct CodeView {
    pub code: String,
    pub description: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Codebook {
    pub codes: Vec<CodeView>,
}

/// An annotation as the API gives it.
#[derive(Debug, Serialize, ToSchema)]
pub struct Annotation {
    pub id: i64,
    pub session_id: String,
    /// 0: the log's first event; k: right after the session's k-th action.
    pub step: i64,
    /// Steps after `step` that the code covers.
    pub span: i64,
    /// The log's `t_ms` at `step`, computed by the server.
    pub t_ms: i64,
    pub code: String,
    pub note: String,
    pub coder: String,
    pub created_at: String,
    pub updated_at: String,
}

impl From<AnnotationRow> for Annotation {
    fn from(row: AnnotationRow) -> Self {
        Annotation {
            id: row.id,
            session_id: row.session_id.to_string(),
            step: row.step,
            span: row.span,
            t_ms: row.t_ms,
            code: row.code,
            note: row.note,
            coder: row.coder,
            created_at: row.created_at.to_string(),
            updated_at: row.updated_at.to_string(),
        }
    }
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Annotations {
    pub annotations: Vec<Annotation>,
}

/// A new annotation.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AnnotationBody {
    /// 0: the log's first event; k: right after the session's k-th action.
    #[serde(deserialize_with = "shared::api::whole")]
    pub step: u32,
    /// Steps after `step` that the code covers (0: the moment only);
    /// `step + span` is at most the log's actions.
    #[serde(default, deserialize_with = "shared::api::whole")]
    pub span: u32,
    /// A code of `GET /admin/api/codebook`.
    pub code: String,
    #[serde(default)]
    #[schema(max_length = 2000)]
    pub note: String,
    /// Who coded (trimmed; the pattern: some character that is not white
    /// space as `str::trim` sees it).
    #[schema(
        min_length = 1,
        max_length = 100,
        pattern = r"[^\t\n\u000b\f\r \u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub coder: String,
}

/// A change of an annotation: what is left out stays.
#[derive(Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AnnotationPatch {
    #[serde(default, deserialize_with = "whole_or_null")]
    pub step: Option<u32>,
    #[serde(default, deserialize_with = "whole_or_null")]
    pub span: Option<u32>,
    pub code: Option<String>,
    #[schema(max_length = 2000)]
    pub note: Option<String>,
    #[schema(
        min_length = 1,
        max_length = 100,
        pattern = r"[^\t\n\u000b\f\r \u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub coder: Option<String>,
}

const REFUSED: &str = "`unknown_code`: not a code of the code book; `step_beyond_log`: the log has no such \
     step (an empty log has none); `span_beyond_log`: `step + span` is beyond the log's actions; \
     `invalid_body`: not of this shape";

const MALFORMED: &str = "`invalid_json`: the body is not JSON; `note_too_long`: over 2,000 characters; \
     `invalid_coder`: the coder is empty or over 100 characters";

/// The code book of the study file's `[annotations]`.
#[utoipa::path(get, path = "/admin/api/codebook", tag = "admin",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, body = Codebook)))]
async fn codebook(_: Admin, State(state): State<AppState>) -> Json<Codebook> {
    Json(Codebook {
        codes: state
            .study
            .annotations
            .codes
            .iter()
            .map(|c| CodeView {
                code: c.code.clone(),
                description: c.description.clone(),
            })
            .collect(),
    })
}

/// A session's annotations, by step then id.
#[utoipa::path(get, path = "/admin/api/sessions/{id}/annotations", tag = "admin",
    params(("id" = String, Path, description = "The session id")),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, body = Annotations),
        (status = 404, description = "`session_not_found`: no such session", body = ErrorBody)))]
async fn list(
    _: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<Annotations>, ApiError> {
    let rows = annotations::list(&state, &id).await?;
    Ok(Json(Annotations {
        annotations: rows.into_iter().map(Annotation::from).collect(),
    }))
}

/// Annotates a moment (or a span) of a stored session with a code.
#[utoipa::path(post, path = "/admin/api/sessions/{id}/annotations", tag = "admin",
    params(("id" = String, Path, description = "The session id")),
    request_body = AnnotationBody,
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 201, body = Annotation),
        (status = 400, description = MALFORMED, body = ErrorBody),
        (status = 404, description = "`session_not_found`: no such session", body = ErrorBody),
        (status = 422, description = REFUSED, body = ErrorBody)))]
async fn create(
    admin: Admin,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonBody(body): JsonBody<AnnotationBody>,
) -> Result<Response, ApiError> {
    let new = NewAnnotation {
        step: body.step,
        span: body.span,
        code: body.code,
        note: body.note,
        coder: body.coder,
    };
    let row = annotations::create(&state, &id, new).await?;
    let detail = format!("annotation {}: {} at step {}", row.id, row.code, row.step);
    audit::record(
        &state,
        &admin.actor(),
        Action::AnnotationAdd,
        Some(row.session_id),
        detail,
    )
    .await;
    Ok((StatusCode::CREATED, Json(Annotation::from(row))).into_response())
}

/// Changes an annotation; it is checked again against its session's log.
#[utoipa::path(patch, path = "/admin/api/annotations/{annotation_id}", tag = "admin",
    params(("annotation_id" = String, Path, description = "The annotation's id")),
    request_body = AnnotationPatch,
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, body = Annotation),
        (status = 400, description = MALFORMED, body = ErrorBody),
        (status = 404, description = "`annotation_not_found`: no such annotation", body = ErrorBody),
        (status = 422, description = REFUSED, body = ErrorBody)))]
async fn edit(
    admin: Admin,
    State(state): State<AppState>,
    Path(annotation_id): Path<String>,
    JsonBody(body): JsonBody<AnnotationPatch>,
) -> Result<Json<Annotation>, ApiError> {
    let change = AnnotationEdit {
        step: body.step,
        span: body.span,
        code: body.code,
        note: body.note,
        coder: body.coder,
    };
    let row = annotations::edit(&state, &annotation_id, change).await?;
    let detail = format!("annotation {}: {} at step {}", row.id, row.code, row.step);
    audit::record(
        &state,
        &admin.actor(),
        Action::AnnotationEdit,
        Some(row.session_id),
        detail,
    )
    .await;
    Ok(Json(Annotation::from(row)))
}

/// Deletes an annotation.
#[utoipa::path(delete, path = "/admin/api/annotations/{annotation_id}", tag = "admin",
    params(("annotation_id" = String, Path, description = "The annotation's id")),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 204, description = "Deleted"),
        (status = 404, description = "`annotation_not_found`: no such annotation", body = ErrorBody)))]
async fn delete(
    admin: Admin,
    State(state): State<AppState>,
    Path(annotation_id): Path<String>,
) -> Result<StatusCode, ApiError> {
    annotations::delete(&state, &annotation_id).await?;
    let detail = format!("annotation {}", annotation_id.trim());
    audit::record(&state, &admin.actor(), Action::AnnotationDelete, None, detail).await;
    Ok(StatusCode::NO_CONTENT)
}

/// Every annotation, by session, step and id.
#[utoipa::path(get, path = "/admin/export/annotations.csv", tag = "exports",
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "CSV, streamed", content_type = "text/csv")))]
async fn export_annotations(_: Admin, State(state): State<AppState>) -> Response {
    use futures_util::StreamExt;

    let header = exports::header(&exports::annotations_columns());
    csv::csv_response("annotations.csv", header, move |sink| async move {
        let store = state.store.clone();
        let rows = store.stream_annotations().map(|row| {
            row.map(|r| exports::annotation_row(&r))
                .map_err(|e| e.to_string())
        });
        sink.write_all(rows).await
    })
}
