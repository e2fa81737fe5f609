//! The OpenAPI 3 document covers every route of `api.md`.

use reqwest::Method;

use crate::helpers::{fetch_json, spawn_app};

/// Every route of `api.md`, as (method, OpenAPI path).
const ROUTES: &[(&str, &str)] = &[
    ("get", "/"),
    ("get", "/consent"),
    ("post", "/consent"),
    ("get", "/play"),
    ("get", "/survey"),
    ("post", "/survey"),
    ("get", "/raffle"),
    ("post", "/raffle"),
    ("get", "/withdraw"),
    ("post", "/withdraw"),
    ("post", "/api/sessions"),
    ("get", "/api/sessions/{id}"),
    ("post", "/api/sessions/{id}/events"),
    ("post", "/api/sessions/{id}/survey"),
    ("delete", "/api/sessions/{id}"),
    ("post", "/api/raffle"),
    ("get", "/api/study"),
    ("get", "/api/openapi.json"),
    ("get", "/admin"),
    ("post", "/admin/login"),
    ("get", "/admin/export/sessions.csv"),
    ("get", "/admin/export/events.csv"),
    ("get", "/admin/export/measures.csv"),
    ("get", "/admin/export/surveys.csv"),
    ("get", "/admin/export/codebook"),
    ("post", "/admin/sessions/{id}/exclude"),
    ("delete", "/admin/sessions/{id}/exclude"),
    ("get", "/admin/raffle/export.csv"),
    ("post", "/admin/raffle/draw"),
];

#[tokio::test]
async fn every_route_is_in_the_openapi_document() {
    let app = spawn_app().await;
    let doc = fetch_json(app.request(Method::GET, "/api/openapi.json")).await;
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    for (method, path) in ROUTES {
        assert!(
            doc["paths"][path][method].is_object(),
            "{method} {path} is not documented"
        );
    }
    // And the document describes nothing the server does not serve.
    let served = sophie_server::routes::openapi();
    assert_eq!(serde_json::to_value(&served).unwrap()["paths"], doc["paths"]);
    for schema in [
        "SessionCreated",
        "SessionView",
        "EventBatch",
        "BatchAccepted",
        "ErrorBody",
        "ClientConfig",
    ] {
        assert!(doc["components"]["schemas"][schema].is_object(), "{schema}");
    }
}

#[tokio::test]
async fn every_export_column_is_in_the_codebook() {
    let app = spawn_app().await;
    let codebook = app.export("/admin/export/codebook").await;
    assert_eq!(
        codebook.header,
        ["schema_version", "file", "column", "type", "unit", "meaning"]
    );
    for file in [
        "sessions.csv",
        "events.csv",
        "measures.csv",
        "surveys.csv",
        "raffle/export.csv",
    ] {
        let path = if file.starts_with("raffle") {
            format!("/admin/{file}")
        } else {
            format!("/admin/export/{file}")
        };
        let export = app.export(&path).await;
        let documented: Vec<String> = codebook
            .rows_where("file", file)
            .iter()
            .map(|r| r["column"].clone())
            .collect();
        assert_eq!(
            export.header, documented,
            "{file}: the codebook lists the columns in order"
        );
        assert!(
            codebook
                .rows_where("file", file)
                .iter()
                .all(|r| r["schema_version"] == sophie_server::exports::SCHEMA_VERSION
                    && !r["meaning"].is_empty())
        );
    }
    let response = app
        .admin(Method::GET, "/admin/export/events.csv")
        .send()
        .await
        .unwrap();
    assert_eq!(
        response.headers()["x-schema-version"],
        sophie_server::exports::SCHEMA_VERSION
    );
}

/// Whether `response` offers `content_type` (with `ErrorBody` as its schema
/// when it is JSON).
fn offers(response: &serde_json::Value, content_type: &str) -> bool {
    let content = &response["content"][content_type];
    if content_type == "application/json" {
        content["schema"]["$ref"] == "#/components/schemas/ErrorBody"
    } else {
        content.is_object()
    }
}

#[test]
fn every_operation_documents_the_errors_of_its_kind() {
    use sophie_server::routes::docs::{NO_DATABASE, RATE_LIMITED};
    let doc = serde_json::to_value(sophie_server::routes::openapi()).unwrap();
    let mut operations = 0;
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            operations += 1;
            let name = format!("{} {path}", method.to_uppercase());
            let responses = op["responses"].as_object().unwrap();
            for (status, response) in responses {
                assert!(
                    response["description"].as_str().is_some_and(|d| !d.is_empty()),
                    "{name}: {status} has no description"
                );
            }
            let page = op["tags"][0] == "participant";
            let error = |status: &str, content_type: &str| {
                assert!(
                    responses.get(status).is_some_and(|r| offers(r, content_type)),
                    "{name}: {status} ({content_type}) is not documented"
                );
            };
            let body = &op["requestBody"]["content"];
            if body["application/json"].is_object() {
                for status in ["400", "413", "415", "422"] {
                    error(status, "application/json");
                }
            }
            if body["application/x-www-form-urlencoded"].is_object() {
                error("413", "text/html");
                error("415", "text/html");
            }
            let secured = op["security"].as_array().is_some_and(|s| !s.is_empty());
            if secured && !page {
                error("401", "application/json");
            }
            if path.contains('{') {
                error("404", "application/json");
            }
            if !["get", "head", "options"].contains(&method.as_str()) {
                let page = sophie_server::routes::security::refusal_is_a_page(path);
                error("403", if page { "text/html" } else { "application/json" });
            }
            if secured && path.starts_with("/admin") {
                // A failed admin authentication takes the sign-in bucket.
                error("429", "application/json");
                assert_eq!(
                    responses["429"]["headers"]["Retry-After"]["required"], true,
                    "{name}: 429 without Retry-After"
                );
            }
            if RATE_LIMITED.contains(&(method.as_str(), path.as_str())) {
                let json = path.starts_with("/api/");
                error("429", if json { "application/json" } else { "text/html" });
                assert_eq!(
                    responses["429"]["headers"]["Retry-After"]["required"], true,
                    "{name}: 429 without Retry-After"
                );
            }
            if !NO_DATABASE.contains(&(method.as_str(), path.as_str())) {
                error("503", if page { "text/html" } else { "application/json" });
                assert!(
                    page || responses["503"]["headers"]["Retry-After"]["required"] == true,
                    "{name}: 503 without Retry-After"
                );
            }
        }
    }
    assert!(operations >= ROUTES.len());
    for route in RATE_LIMITED.iter().chain(NO_DATABASE) {
        assert!(
            doc["paths"][route.1][route.0].is_object(),
            "{route:?} is not an operation"
        );
    }
    // The schemas' limits are the server's.
    let schemas = &doc["components"]["schemas"];
    let answers = &schemas["SurveySubmission"]["properties"]["answers"];
    assert_eq!(answers["minItems"], sophie_server::config::SURVEY_ITEMS);
    assert_eq!(answers["maxItems"], sophie_server::config::SURVEY_ITEMS);
    let comment = &schemas["SurveySubmission"]["properties"]["comment"];
    assert_eq!(comment["maxLength"], sophie_server::domain::COMMENT_LIMIT);
    assert_eq!(
        schemas["CreateSession"]["required"],
        serde_json::json!(["consent"])
    );
}
