//! Request extractors whose every refusal is an [`ApiError`] (axum's own
//! answers are plain text). The JSON body extractor ignores the content
//! type: `navigator.sendBeacon` cannot set one, a bot may forget it, and a
//! JSON body is JSON whatever its label.

use std::collections::HashMap;

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use serde::de::DeserializeOwned;

use crate::error::ApiError;

/// A request body parsed as JSON into `T`.
#[derive(Debug)]
pub struct JsonBody<T>(pub T);

/// The body's bytes; a body over the limit is a 413 in JSON.
async fn body_bytes<S: Send + Sync>(req: Request, state: &S) -> Result<Bytes, ApiError> {
    Bytes::from_request(req, state).await.map_err(|e| {
        if e.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::TooLarge
        } else {
            ApiError::BadRequest {
                code: "unreadable_body",
                message: e.body_text(),
            }
        }
    })
}

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for JsonBody<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = body_bytes(req, state).await?;
        parse(&bytes).map(JsonBody)
    }
}

/// As [`JsonBody`], but no body at all (or only whitespace) is `T::default()`:
/// for calls whose every field is optional or checked by the handler, so that
/// a missing body gets the same answer as `{}` (e.g. 422 without consent).
#[derive(Debug)]
pub struct JsonOrEmpty<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Default> FromRequest<S> for JsonOrEmpty<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = body_bytes(req, state).await?;
        if bytes.iter().all(u8::is_ascii_whitespace) {
            Ok(JsonOrEmpty(T::default()))
        } else {
            parse(&bytes).map(JsonOrEmpty)
        }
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

/// The query string parsed into `T`; a query of the wrong shape is a 422 in JSON.
#[derive(Debug)]
pub struct QueryParams<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for QueryParams<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        let query = parts.uri.query().unwrap_or_default();
        serde_urlencoded::from_str(query).map(QueryParams).map_err(|e| {
            ApiError::unprocessable(
                "invalid_query",
                format!("the query string is not as expected: {e}"),
            )
        })
    }
}

/// The fields of a submitted form (`name=value&...`), whatever the content
/// type says; a JSON object is read too, its values as text. A body that is
/// neither, or too large, gives no fields: the page then says what is missing.
#[derive(Debug, Default)]
pub struct FormFields(pub HashMap<String, String>);

impl FormFields {
    pub fn get(&self, name: &str) -> Option<&str> {
        self.0.get(name).map(String::as_str)
    }

    /// The first of `names` that the form has.
    pub fn first(&self, names: &[&str]) -> Option<&str> {
        names.iter().find_map(|n| self.get(n))
    }

    fn parse(bytes: &[u8]) -> FormFields {
        let text = String::from_utf8_lossy(bytes);
        if text.trim_start().starts_with('{') {
            let object: HashMap<String, serde_json::Value> = serde_json::from_str(&text).unwrap_or_default();
            return FormFields(
                object
                    .into_iter()
                    .filter_map(|(k, v)| match v {
                        serde_json::Value::String(s) => Some((k, s)),
                        serde_json::Value::Null => None,
                        other => Some((k, other.to_string())),
                    })
                    .collect(),
            );
        }
        FormFields(serde_urlencoded::from_str(text.trim()).unwrap_or_default())
    }
}

impl<S: Send + Sync> FromRequest<S> for FormFields {
    type Rejection = std::convert::Infallible;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        Ok(match Bytes::from_request(req, state).await {
            Ok(bytes) => FormFields::parse(&bytes),
            Err(_) => FormFields::default(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_form_is_read_whatever_its_content_type() {
        let form = FormFields::parse(b"choice=agree&comment=a+b%21");
        assert_eq!(form.get("choice"), Some("agree"));
        assert_eq!(form.get("comment"), Some("a b!"));
    }

    #[test]
    fn a_json_object_is_read_as_a_form() {
        let form = FormFields::parse(br#"{"token": "abc", "q1": 4, "none": null}"#);
        assert_eq!(form.get("token"), Some("abc"));
        assert_eq!(form.get("q1"), Some("4"));
        assert_eq!(form.get("none"), None);
        assert_eq!(form.first(&["password", "token"]), Some("abc"));
    }

    #[test]
    fn a_body_that_is_no_form_has_no_fields() {
        assert!(FormFields::parse(b"{not json").0.is_empty());
    }
}
