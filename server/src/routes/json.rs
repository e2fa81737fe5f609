//! A JSON body extractor whose every refusal is an [`ApiError`] (axum's own
//! answers in plain text). It ignores the content type: `navigator.sendBeacon`
//! cannot set one, and a JSON body is JSON whatever its label.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use serde::de::DeserializeOwned;

use crate::error::ApiError;

/// A request body parsed as JSON into `T`.
#[derive(Debug)]
pub struct JsonBody<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for JsonBody<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = Bytes::from_request(req, state).await.map_err(|e| {
            if e.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::TooLarge
            } else {
                ApiError::BadRequest {
                    code: "unreadable_body",
                    message: e.body_text(),
                }
            }
        })?;
        parse(&bytes).map(JsonBody)
    }
}

/// Parses JSON: a syntax error is a 400, a JSON of the wrong shape a 422.
pub fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    serde_json::from_slice(bytes).map_err(|e| match e.classify() {
        serde_json::error::Category::Data => {
            ApiError::unprocessable("invalid_body", format!("the body is not as expected: {e}"))
        }
        _ => ApiError::BadRequest {
            code: "invalid_json",
            message: format!("the body is not JSON: {e}"),
        },
    })
}
