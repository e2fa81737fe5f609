//! The error answers that operations give by what they are, added to the
//! OpenAPI document in one place ([`CommonErrors`]) rather than repeated in
//! every `#[utoipa::path]`, so that no operation can forget one: a JSON body
//! can be unreadable, too large, too slow or of another type; a credential
//! can be missing (and on the admin side, wrong too often); an id can name
//! nothing; a rate-limited route can refuse; a state-changing request can
//! come from another site; the database can be unavailable. An operation's own attribute documents what
//! is particular to it (and wins where both name a status).

use axum::http::StatusCode;
use utoipa::Modify;
use utoipa::openapi::extensions::Extensions;
use utoipa::openapi::header::{Header, HeaderBuilder};
use utoipa::openapi::path::{Operation, ParameterIn, PathItem};
use utoipa::openapi::request_body::RequestBody;
use utoipa::openapi::schema::{ObjectBuilder, Type};
use utoipa::openapi::{Content, OpenApi, Ref, RefOr, Response, ResponseBuilder};

/// The routes with a rate limit per client address (`routes::security`):
/// (method, path).
pub const RATE_LIMITED: &[(&str, &str)] = &[
    ("post", "/consent"),
    ("post", "/api/sessions"),
    ("post", "/raffle"),
    ("post", "/api/raffle"),
    ("post", "/admin/login"),
];

/// The operations that never reach the database (so never answer 503).
/// (Every other admin operation may read a sign-in.)
pub const NO_DATABASE: &[(&str, &str)] = &[
    ("get", "/api/openapi.json"),
    ("get", "/admin/login"),
    ("get", "/healthz"),
];

/// See the module's documentation.
pub struct CommonErrors;

/// How an operation answers an error: JSON (`ErrorBody`) or a page.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Face {
    Json,
    Page,
}

/// An error answer: `code` is `ErrorBody`'s `error` (named in the
/// description of the JSON one; a page has none).
fn error(face: Face, code: &str, what: &str) -> Response {
    let description = match face {
        Face::Json if !code.is_empty() => format!("`{code}`: {what}"),
        _ => {
            let mut chars = what.chars();
            chars
                .next()
                .map(|first| first.to_uppercase().chain(chars).collect())
                .unwrap_or_default()
        }
    };
    let content = match face {
        Face::Json => Content::new(Some(Ref::from_schema_name("ErrorBody"))),
        Face::Page => Content::new(None::<RefOr<utoipa::openapi::schema::Schema>>),
    };
    let content_type = match face {
        Face::Json => "application/json",
        Face::Page => "text/html",
    };
    ResponseBuilder::new()
        .description(description)
        .content(content_type, content)
        .build()
}

/// `Retry-After: <seconds>`; `required`: sent with every such answer.
fn retry_after(required: bool) -> Header {
    let mut header = HeaderBuilder::new()
        .schema(Some(
            ObjectBuilder::new().schema_type(Type::Integer).minimum(Some(1)),
        ))
        .description(Some("Seconds to wait before trying again"))
        .build();
    if required {
        // utoipa's `Header` has no `required` field; the extensions are
        // flattened into the header object, so this is the plain OpenAPI field.
        let mut extensions = Extensions::default();
        extensions.insert("required".to_owned(), true.into());
        header.extensions = Some(extensions);
    }
    header
}

fn operations(item: &mut PathItem) -> impl Iterator<Item = (&'static str, &mut Operation)> {
    [
        ("get", &mut item.get),
        ("put", &mut item.put),
        ("post", &mut item.post),
        ("delete", &mut item.delete),
        ("patch", &mut item.patch),
    ]
    .into_iter()
    .filter_map(|(method, op)| op.as_mut().map(|op| (method, op)))
}

fn body_types(op: &Operation) -> Vec<String> {
    match &op.request_body {
        Some(RefOr::T(RequestBody { content, .. })) => content.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

impl Modify for CommonErrors {
    fn modify(&self, openapi: &mut OpenApi) {
        for (path, item) in openapi.paths.paths.iter_mut() {
            for (method, op) in operations(item) {
                // The participant's pages answer with pages; every other
                // route (the JSON API, the admin side) with `ErrorBody`.
                let face = if op.tags.iter().flatten().any(|t| t == "participant") {
                    Face::Page
                } else {
                    Face::Json
                };
                let bodies = body_types(op);
                let json_body = bodies.iter().any(|t| t == "application/json");
                let form_body = bodies.iter().any(|t| t == "application/x-www-form-urlencoded");
                let secured = op
                    .security
                    .as_ref()
                    .is_some_and(|alternatives| !alternatives.is_empty());
                let query = op.parameters.iter().flatten().any(|p| match p {
                    RefOr::T(p) => p.parameter_in == ParameterIn::Query,
                    RefOr::Ref(_) => false,
                });
                let responses = &mut op.responses.responses;
                // OpenAPI requires a description: the reason phrase where the attribute gives none.
                for (status, response) in responses.iter_mut() {
                    if let RefOr::T(response) = response
                        && response.description.is_empty()
                    {
                        let reason = status
                            .parse::<u16>()
                            .ok()
                            .and_then(|s| StatusCode::from_u16(s).ok());
                        let reason = reason.and_then(|s| s.canonical_reason()).unwrap_or("The answer");
                        response.description = reason.to_owned();
                    }
                }
                let mut add = |status: &str, response: Response| {
                    responses.entry(status.to_owned()).or_insert(RefOr::T(response));
                };
                if json_body {
                    add(
                        "400",
                        error(
                            Face::Json,
                            "invalid_json",
                            "the body is not JSON (`unreadable_body`: it could not be read)",
                        ),
                    );
                    add("413", error(Face::Json, "too_large", "the body is over 1 MiB"));
                    add(
                        "408",
                        error(
                            Face::Json,
                            "body_timeout",
                            "the body did not arrive whole in time; nothing was stored",
                        ),
                    );
                    add(
                        "415",
                        error(
                            Face::Json,
                            "unsupported_media_type",
                            "the body is not declared as JSON (another type, or none)",
                        ),
                    );
                    add(
                        "422",
                        error(Face::Json, "invalid_body", "JSON, but not of this shape"),
                    );
                } else if form_body {
                    // A form is read as a browser sends it, as JSON or untyped;
                    // these are a page, also on the admin's sign-in.
                    add(
                        "408",
                        error(Face::Page, "", "The form did not arrive whole in time"),
                    );
                    add("413", error(Face::Page, "", "The form is over 1 MiB"));
                    add(
                        "415",
                        error(
                            Face::Page,
                            "",
                            "The form is declared as something other than a form or JSON",
                        ),
                    );
                }
                if query && face == Face::Json {
                    add(
                        "422",
                        error(Face::Json, "invalid_query", "the query string is not as expected"),
                    );
                }
                // A page without its session cookie sends the browser on (303) instead.
                if secured && face == Face::Json {
                    add("401", error(face, "unauthorized", "no valid credential"));
                }
                if secured && path.starts_with("/admin") {
                    // `auth::admin_gate`: wrong credentials take the sign-in bucket.
                    let mut response = error(
                        Face::Json,
                        "rate_limited",
                        "too many failed admin authentications from this address (a page for a browser)",
                    );
                    let page = Content::new(None::<RefOr<utoipa::openapi::schema::Schema>>);
                    response.content.insert("text/html".to_owned(), RefOr::T(page));
                    response
                        .headers
                        .insert("Retry-After".to_owned(), RefOr::T(retry_after(true)));
                    add("429", response);
                }
                if !matches!(method, "get" | "head" | "options") {
                    // `routes::security::refuse_cross_site`.
                    let face = if crate::http::security::refusal_is_a_page(path) {
                        Face::Page
                    } else {
                        Face::Json
                    };
                    let description = if secured && path.starts_with("/admin") {
                        "a browser sent this request from another site (`Sec-Fetch-Site`, `Origin`), or \
                         (`read_only`) the researcher has the viewer role, which changes nothing; nothing was done"
                    } else {
                        "a browser sent this request from another site (`Sec-Fetch-Site`, `Origin`); nothing was done"
                    };
                    add("403", error(face, "cross_site", description));
                }
                if path.contains('{') {
                    add(
                        "404",
                        error(face, "not_found", "nothing of that id (for this credential)"),
                    );
                }
                if RATE_LIMITED.contains(&(method, path.as_str())) {
                    // JSON under `/api/`, a page elsewhere (the admin's sign-in too).
                    let face = if path.starts_with("/api/") {
                        Face::Json
                    } else {
                        Face::Page
                    };
                    let mut response = error(
                        face,
                        "rate_limited",
                        "too many such requests from this address; nothing was stored",
                    );
                    response
                        .headers
                        .insert("Retry-After".to_owned(), RefOr::T(retry_after(true)));
                    add("429", response);
                }
                if !NO_DATABASE.contains(&(method, path.as_str())) {
                    let mut response = error(
                        face,
                        "unavailable",
                        "the database cannot take the request now (read-only, full or busy); nothing was \
                         stored, try again later",
                    );
                    // The JSON answer always says when (`ApiError`); a page may.
                    response.headers.insert(
                        "Retry-After".to_owned(),
                        RefOr::T(retry_after(face == Face::Json)),
                    );
                    add("503", response);
                }
            }
        }
    }
}

/// A text that is one of `names`.
pub fn names(names: impl IntoIterator<Item = &'static str>) -> ObjectBuilder {
    ObjectBuilder::new()
        .schema_type(Type::String)
        .enum_values(Some(names.into_iter().collect::<Vec<_>>()))
}

/// `schema`, or the empty text a form sends for a field left empty.
pub fn or_empty(schema: ObjectBuilder) -> utoipa::openapi::schema::Schema {
    utoipa::openapi::schema::AnyOfBuilder::new()
        .item(names([""]))
        .item(schema)
        .build()
        .into()
}

/// The live streams' events, in the form a reader of event streams checks
/// them by (Schemathesis among them): each event an object of its `event`
/// name and its `data`, a JSON text of the named schema (JSON Schema's
/// `contentMediaType` and `contentSchema`, which utoipa cannot write, so the
/// served document is given them here).
pub fn document_streams(doc: &mut serde_json::Value) {
    use serde_json::json;
    let event = |name: &str, data: serde_json::Value| {
        json!({
            "type": "object",
            "required": ["event", "data"],
            "properties": {
                "event": {"const": name},
                "data": {"type": "string", "contentMediaType": "application/json", "contentSchema": data},
                "id": {"type": "string"},
                "retry": {"type": "integer"},
            },
        })
    };
    let named = |name: &str| json!({"$ref": format!("#/components/schemas/{name}")});
    let session = json!({"oneOf": [
        event("log", named("SessionLog")),
        event("batch", named("BatchAppended")),
        event("gone", json!({"type": "object", "maxProperties": 0})),
    ]});
    let overview = event("overview", named("Overview"));
    let batch = <crate::service::sessions::BatchAppended as utoipa::PartialSchema>::schema();
    doc["components"]["schemas"]["BatchAppended"] = serde_json::to_value(batch).expect("a schema serialises");
    for (path, schema) in [
        ("/admin/api/sessions/{id}/live", session),
        ("/admin/api/overview/live", overview),
    ] {
        doc["paths"][path]["get"]["responses"]["200"]["content"]["text/event-stream"]["schema"] = schema;
    }
}
