//! `GET /admin/analysis`: the researcher's analysis as HTML, JSON or CSV,
//! and its figures as SVG under `/admin/analysis/figures/{name}.svg`.

use axum::extract::{Path, State};
use axum::http::header::{CONTENT_DISPOSITION, CONTENT_TYPE};
use axum::response::{Html, IntoResponse, Response};
use minijinja::context;
use serde::Deserialize;
use shared::Condition;
use shared::analysis::{Report, Request, SessionInput, report};
use utoipa::IntoParams;
use utoipa::openapi::ObjectBuilder;
use utoipa::openapi::schema::Type;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

use crate::analysis::{self, render};
use crate::auth::Admin;
use crate::error::{ApiError, ErrorBody};
use crate::routes::json::QueryParams;
use crate::startup::AppState;
use crate::templates;

pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(analysis_page))
        .routes(routes!(figure))
}

/// Which analysis to compute.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct AnalysisQuery {
    // (The descriptions of the parameters with a `schema_with` are in their schemas.)
    #[param(schema_with = condition_a)]
    pub a: Option<String>,
    #[param(schema_with = condition_b)]
    pub b: Option<String>,
    #[param(schema_with = analysis_format)]
    pub format: Option<String>,
    #[param(schema_with = include_unfinished)]
    pub include_unfinished: Option<String>,
    /// Directions of the hypotheses for a pair, per measure, in place of the
    /// defaults: `trials:greater,score:less`.
    #[param(value_type = String, required = false)]
    pub directions: Option<String>,
}

// The query's values as a script sends them (none is `null`: a query has
// no null); the handler also reads the analysis form's spellings.

fn condition(description: &str) -> utoipa::openapi::Object {
    ObjectBuilder::new()
        .schema_type(Type::String)
        .enum_values(Some(Condition::ALL.map(|c| c.name())))
        .description(Some(description))
        .build()
}

fn condition_a() -> utoipa::openapi::Object {
    condition(
        "Condition A (with `b`): compare B against A on every measure. Without both, the source's \
         three tables. Any case; `_` for `-`.",
    )
}

fn condition_b() -> utoipa::openapi::Object {
    condition("Condition B (with `a`, another condition).")
}

fn analysis_format() -> utoipa::openapi::Object {
    ObjectBuilder::new()
        .schema_type(Type::String)
        .enum_values(Some(["html", "json", "csv"]))
        .description(Some("`html` (default), `json` or `csv`, in any case."))
        .build()
}

fn include_unfinished() -> utoipa::openapi::Object {
    ObjectBuilder::new()
        .schema_type(Type::Boolean)
        .description(Some(
            "Count sessions that never finished training too (`true`/`false`; `1`/`0`, `yes`/`no`, \
             `on`/`off` too).",
        ))
        .build()
}

fn unprocessable(code: &'static str, message: String) -> ApiError {
    ApiError::Unprocessable { code, message }
}

impl AnalysisQuery {
    /// Condition A; empty is none (the form's "(the source's tables)").
    fn a(&self) -> Option<&str> {
        self.a.as_deref().map(str::trim).filter(|a| !a.is_empty())
    }

    fn b(&self) -> Option<&str> {
        self.b.as_deref().map(str::trim).filter(|b| !b.is_empty())
    }

    /// `include_unfinished`, read as a checkbox or a script would send it.
    fn include_unfinished(&self) -> Result<bool, ApiError> {
        match self
            .include_unfinished
            .as_deref()
            .map(|v| v.trim().to_ascii_lowercase())
            .as_deref()
        {
            None | Some("" | "false" | "0" | "no" | "off") => Ok(false),
            Some("true" | "1" | "yes" | "on") => Ok(true),
            Some(other) => Err(unprocessable(
                "invalid_query",
                format!("include_unfinished must be true or false, not `{other}`"),
            )),
        }
    }

    /// `html` (the default), `json` or `csv`, in any case.
    fn format(&self) -> Result<&'static str, ApiError> {
        let format = self
            .format
            .as_deref()
            .unwrap_or("html")
            .trim()
            .to_ascii_lowercase();
        ["html", "json", "csv"]
            .into_iter()
            .find(|f| *f == format)
            .ok_or_else(|| {
                unprocessable(
                    "unknown_format",
                    format!("format `{format}` is not one of html, json, csv"),
                )
            })
    }

    fn request(&self, enabled: &[Condition]) -> Result<Request, ApiError> {
        let parse = |name: &str, value: &str| -> Result<Condition, ApiError> {
            // `Gaze_Guide` is `gaze-guide`: names are matched in any case, `_` for `-`.
            let value = value.trim().to_ascii_lowercase().replace('_', "-");
            let condition: Condition = value.parse().map_err(|e: shared::world::ParseError| {
                unprocessable("unknown_condition", format!("{name}: {e}"))
            })?;
            if !enabled.contains(&condition) {
                return Err(unprocessable(
                    "condition_not_enabled",
                    format!("{name}: `{condition}` is not a condition of this study"),
                ));
            }
            Ok(condition)
        };
        let pair = match (self.a(), self.b()) {
            (Some(a), Some(b)) => {
                let (a, b) = (parse("a", a)?, parse("b", b)?);
                if a == b {
                    return Err(unprocessable(
                        "same_condition",
                        "a and b must be two different conditions".to_owned(),
                    ));
                }
                Some((a, b))
            }
            (None, None) => None,
            _ => {
                return Err(unprocessable(
                    "incomplete_pair",
                    "give both a and b, or neither (for the source's tables)".to_owned(),
                ));
            }
        };
        let directions = match &self.directions {
            Some(text) => crate::analysis::parse_directions(text)
                .map_err(|message| unprocessable("bad_directions", message))?,
            None => Vec::new(),
        };
        Ok(Request {
            pair,
            include_unfinished: self.include_unfinished()?,
            conditions: enabled.to_vec(),
            directions,
        })
    }
}

async fn compute(state: &AppState, query: &AnalysisQuery) -> Result<(Report, Vec<SessionInput>), ApiError> {
    let request = query.request(&state.study.conditions)?;
    let (sessions, surveys) = analysis::load(&state.store)
        .await
        .map_err(|e| ApiError::internal("loading the study for the analysis", format!("{e:#}")))?;
    Ok((report(&sessions, &surveys, &request), sessions))
}

/// The query string of a request, for links to its figures.
fn query_string(query: &AnalysisQuery) -> String {
    let mut parts = Vec::new();
    if let (Some(a), Some(b)) = (query.a(), query.b()) {
        parts.push(format!("a={a}&b={b}"));
    }
    if query.include_unfinished().unwrap_or(false) {
        parts.push("include_unfinished=true".to_owned());
    }
    if let Some(directions) = &query.directions {
        parts.push(format!("directions={directions}"));
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!("?{}", parts.join("&"))
    }
}

/// The condition comparisons, the first study's findings and the survey,
/// with n per group and what was left out and why.
#[utoipa::path(get, path = "/admin/analysis", tag = "admin", params(AnalysisQuery),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses(
        (status = 200, description = "The analysis: HTML, or JSON with `format=json`, or CSV with `format=csv`",
            content(("text/html"), ("application/json"), ("text/csv"))),
        (status = 401, body = ErrorBody), (status = 422, body = ErrorBody)))]
async fn analysis_page(
    _: Admin,
    State(state): State<AppState>,
    QueryParams(query): QueryParams<AnalysisQuery>,
) -> Result<Response, ApiError> {
    let format = query.format()?;
    let (report, sessions) = compute(&state, &query).await?;
    match format {
        "json" => Ok(axum::Json(report).into_response()),
        "csv" => {
            let body =
                render::report_csv(&report).map_err(|e| ApiError::internal("writing the analysis CSV", e))?;
            Ok((
                [
                    (CONTENT_TYPE, "text/csv; charset=utf-8"),
                    (CONTENT_DISPOSITION, "attachment; filename=\"analysis.csv\""),
                ],
                body,
            )
                .into_response())
        }
        _ => {
            let figures = analysis::figures(&report, &sessions);
            let html = templates::render(
                "analysis.html",
                context! {
                    title => "Analysis",
                    study_title => &state.study.title,
                    conditions => state.study.conditions.iter().map(|c| c.name()).collect::<Vec<_>>(),
                    a => query.a.as_deref().unwrap_or(""),
                    b => query.b.as_deref().unwrap_or(""),
                    include_unfinished => query.include_unfinished().unwrap_or(false),
                    query => query_string(&query),
                    report => minijinja::value::Serde(&report),
                    figures => minijinja::value::Serde(&figures),
                    text => render::report_text(&report),
                },
            )
            .map_err(|e| ApiError::internal("rendering the analysis", e))?;
            Ok(Html(html).into_response())
        }
    }
}

/// One figure of the analysis as an SVG file.
#[utoipa::path(get, path = "/admin/analysis/figures/{name}", tag = "admin",
    params(("name" = String, Path, description = "`<figure>.svg`, as listed on the analysis page"), AnalysisQuery),
    security(("admin_bearer" = []), ("admin_cookie" = [])),
    responses((status = 200, description = "The figure", content_type = "image/svg+xml"),
        (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn figure(
    _: Admin,
    State(state): State<AppState>,
    Path(name): Path<String>,
    QueryParams(query): QueryParams<AnalysisQuery>,
) -> Result<Response, ApiError> {
    let stem = name.strip_suffix(".svg").unwrap_or(&name).to_owned();
    let (report, sessions) = compute(&state, &query).await?;
    let figure = analysis::figures(&report, &sessions)
        .into_iter()
        .find(|f| f.name == stem)
        .ok_or_else(|| ApiError::NotFound(format!("no figure `{name}` in this analysis")))?;
    let disposition = format!("inline; filename=\"{}.svg\"", figure.name);
    Ok((
        [
            (CONTENT_TYPE, "image/svg+xml".to_owned()),
            (CONTENT_DISPOSITION, disposition),
        ],
        figure.svg,
    )
        .into_response())
}
