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
                .all(|r| r["schema_version"] == "1" && !r["meaning"].is_empty())
        );
    }
    let response = app
        .admin(Method::GET, "/admin/export/events.csv")
        .send()
        .await
        .unwrap();
    assert_eq!(response.headers()["x-schema-version"], "1");
}
