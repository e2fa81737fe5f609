//! Request extractors whose every refusal is an [`ApiError`] (axum's own
//! answers are plain text), and the pages' form fields.
//!
//! Content types: a JSON body must say it is JSON (`application/json` or
//! `application/<x>+json`, with parameters such as `charset`); a body that
//! declares any other type, or none, is a 415 naming the accepted ones (a
//! browser can send a body without a JSON type from any site without asking,
//! so only a JSON type shows the request was meant). No body is no body
//! whatever the header says. The pages' forms take what a browser sends
//! (`application/x-www-form-urlencoded`), JSON, or no type; other types get
//! a 415 page (a form from another site is refused by its `Origin` or
//! `Sec-Fetch-Site`, `routes::security`). A body over the limit is a 413, also
//! when `Content-Length` announces it before it is sent; a body not received
//! whole within `request_body_timeout` a 408.

use crate::locale::{tr, tr_with};
use std::collections::HashMap;

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::header::{CONTENT_LENGTH, CONTENT_TYPE};
use axum::http::request::Parts;
use axum::http::{HeaderMap, StatusCode};
use serde::Deserialize;
use serde::de::DeserializeOwned;

use crate::http::error::{ApiError, PageError};

/// The largest request body (a batch of events is far smaller).
pub const BODY_LIMIT: usize = 1024 * 1024;

/// A request body parsed as JSON into `T`.
#[derive(Debug)]
pub struct JsonBody<T>(pub T);

/// What a request's `Content-Type` declares.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Declared {
    Nothing,
    Json,
    Form,
    /// Anything else, as the header says it.
    Other(String),
}

fn declared(headers: &HeaderMap) -> Declared {
    let Some(value) = headers.get(CONTENT_TYPE) else {
        return Declared::Nothing;
    };
    let Ok(text) = value.to_str() else {
        return Declared::Other(String::from_utf8_lossy(value.as_bytes()).into_owned());
    };
    let essence = text
        .split(';')
        .next()
        .unwrap_or_default()
        .trim()
        .to_ascii_lowercase();
    match essence.as_str() {
        "" => Declared::Nothing,
        "application/json" => Declared::Json,
        "application/x-www-form-urlencoded" => Declared::Form,
        e if e
            .strip_prefix("application/")
            .and_then(|subtype| subtype.strip_suffix("+json"))
            .is_some_and(|name| !name.is_empty() && !name.contains('/')) =>
        {
            Declared::Json
        }
        _ => Declared::Other(text.trim().to_owned()),
    }
}

/// The body's bytes; a body over the limit (or announced so by
/// `Content-Length`, refused before it is read) is a 413 in JSON.
async fn body_bytes<S: Send + Sync>(req: Request, state: &S) -> Result<Bytes, ApiError> {
    let announced = req
        .headers()
        .get(CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if announced.is_some_and(|n| n > BODY_LIMIT as u64) {
        return Err(ApiError::TooLarge);
    }
    Bytes::from_request(req, state).await.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::TooLarge
        } else if crate::http::connections::is_body_timeout(&e) {
            ApiError::BodyTimeout
        } else {
            ApiError::BadRequest {
                code: "unreadable_body",
                message: e.body_text(),
            }
        }
    })
}

fn is_blank(bytes: &[u8]) -> bool {
    bytes.iter().all(u8::is_ascii_whitespace)
}

/// The body if it may be JSON; `None` if there is none (or only whitespace).
async fn json_bytes<S: Send + Sync>(req: Request, state: &S) -> Result<Option<Bytes>, ApiError> {
    let declared = declared(req.headers());
    let bytes = body_bytes(req, state).await?;
    if is_blank(&bytes) {
        return Ok(None);
    }
    match declared {
        Declared::Json => Ok(Some(bytes)),
        Declared::Nothing => Err(ApiError::UnsupportedMediaType(
            "the body has no Content-Type; this route takes JSON: send `Content-Type: application/json` \
             (or application/<type>+json)"
                .into(),
        )),
        Declared::Form => Err(not_json("application/x-www-form-urlencoded")),
        Declared::Other(other) => Err(not_json(&other)),
    }
}

fn not_json(declared: &str) -> ApiError {
    ApiError::UnsupportedMediaType(format!(
        "the body is declared as `{declared}`; this route takes JSON: send `Content-Type: application/json` \
         (or application/<type>+json)"
    ))
}

/// The bytes of a JSON body, its type and size checked as for [`JsonBody`]
/// (no body: empty), for a handler that parses them borrowing.
#[derive(Debug)]
pub struct JsonBytes(pub Bytes);

impl<S: Send + Sync> FromRequest<S> for JsonBytes {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        Ok(JsonBytes(json_bytes(req, state).await?.unwrap_or_default()))
    }
}

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for JsonBody<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = json_bytes(req, state).await?.unwrap_or_default();
        parse(&bytes).map(JsonBody)
    }
}

/// As [`JsonBody`], but no body at all (or only whitespace, or JSON's
/// `null`, which the document's optional bodies allow) is `T::default()`:
/// for calls whose every field is optional or checked by the handler, so that
/// a missing body gets the same answer as `{}` (e.g. 422 without consent).
#[derive(Debug)]
pub struct JsonOrEmpty<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned + Default> FromRequest<S> for JsonOrEmpty<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match json_bytes(req, state).await? {
            None => Ok(JsonOrEmpty(T::default())),
            Some(bytes) => parse::<Option<T>>(&bytes).map(|body| JsonOrEmpty(body.unwrap_or_default())),
        }
    }
}

/// Parses JSON: a syntax error is a 400, a JSON of the wrong shape a 422.
pub fn parse<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, ApiError> {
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

/// [`shared::api::whole`] of a field that may be left out
/// (`#[serde(default)]`) or `null`.
pub fn whole_or_null<'de, D, T>(deserializer: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: TryFrom<u64>,
{
    struct Whole<T>(T);
    impl<'de, T: TryFrom<u64>> Deserialize<'de> for Whole<T> {
        fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
            shared::api::whole(deserializer).map(Whole)
        }
    }
    Ok(Option::<Whole<T>>::deserialize(deserializer)?.map(|Whole(n)| n))
}

/// The fields of a submitted form (`name=value&...`, what a browser sends);
/// a JSON object is read too, its values as text, and a body without a
/// content type is read as whichever of the two it looks like. A body that
/// is neither gives no fields: the page then says what is missing. A body
/// of another declared type is a 415 page, one over the limit a 413 page.
#[derive(Debug, Default)]
pub struct FormFields {
    fields: HashMap<String, String>,
    /// Whether the request had a body at all: an empty form (with its
    /// content type) or `{}` is one; a bare POST is not.
    sent: bool,
}

/// A request's query parameters (a participant's link: a platform's ids).
/// Read leniently: a query that does not parse has no parameters, and the
/// use case then says which it misses.
#[derive(Debug, Clone, Default)]
pub struct QueryFields(HashMap<String, String>);

impl QueryFields {
    pub fn get(&self, name: &str) -> Option<&str> {
        self.0.get(name).map(String::as_str)
    }
}

impl<S: Send + Sync> FromRequestParts<S> for QueryFields {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        let query = parts.uri.query().unwrap_or_default();
        Ok(QueryFields(serde_urlencoded::from_str(query).unwrap_or_default()))
    }
}

impl FormFields {
    pub fn get(&self, name: &str) -> Option<&str> {
        self.fields.get(name).map(String::as_str)
    }

    /// Whether the request had a body (see [`FormFields::sent`]).
    pub fn was_sent(&self) -> bool {
        self.sent
    }

    /// The first of `names` that the form has.
    pub fn first(&self, names: &[&str]) -> Option<&str> {
        names.iter().find_map(|n| self.get(n))
    }

    /// A body of no declared type: JSON if it looks like an object, else a form.
    fn parse(bytes: &[u8]) -> FormFields {
        if String::from_utf8_lossy(bytes).trim_start().starts_with('{') {
            FormFields::from_json(bytes)
        } else {
            FormFields::from_urlencoded(bytes)
        }
    }

    fn from_urlencoded(bytes: &[u8]) -> FormFields {
        let text = String::from_utf8_lossy(bytes);
        FormFields {
            fields: serde_urlencoded::from_str(text.trim()).unwrap_or_default(),
            sent: true,
        }
    }

    fn from_json(bytes: &[u8]) -> FormFields {
        let object: HashMap<String, serde_json::Value> = serde_json::from_slice(bytes).unwrap_or_default();
        FormFields {
            fields: object
                .into_iter()
                .filter_map(|(k, v)| match v {
                    serde_json::Value::String(s) => Some((k, s)),
                    serde_json::Value::Null => None,
                    other => Some((k, other.to_string())),
                })
                .collect(),
            sent: true,
        }
    }
}

impl<S: Send + Sync> FromRequest<S> for FormFields {
    type Rejection = PageError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let declared = declared(req.headers());
        let bytes = match body_bytes(req, state).await {
            Ok(bytes) => bytes,
            Err(ApiError::TooLarge) => {
                return Err(PageError::new(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    tr("form-too-large-title"),
                    tr("form-too-large"),
                ));
            }
            Err(ApiError::BodyTimeout) => {
                return Err(PageError::new(
                    StatusCode::REQUEST_TIMEOUT,
                    tr("form-too-slow-title"),
                    tr("form-too-slow"),
                ));
            }
            Err(_) => return Ok(FormFields::default()),
        };
        if is_blank(&bytes) {
            // An empty form (or object) that says what it is was sent; a
            // bare request with neither a body nor a type was not.
            return Ok(FormFields {
                fields: HashMap::new(),
                sent: matches!(declared, Declared::Form | Declared::Json),
            });
        }
        match declared {
            Declared::Form => Ok(FormFields::from_urlencoded(&bytes)),
            Declared::Json => Ok(FormFields::from_json(&bytes)),
            Declared::Nothing => Ok(FormFields::parse(&bytes)),
            Declared::Other(other) => Err(PageError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                tr("form-unreadable-title"),
                tr_with("form-unreadable", &[("kind", other.to_string().into())]),
            )),
        }
    }
}

/// Whether the client reads HTML (a browser's navigation says so in `Accept`).
pub fn accepts_html(headers: &HeaderMap) -> bool {
    headers
        .get_all(axum::http::header::ACCEPT)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|v| v.contains("text/html"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn declared_as(content_type: &str) -> Declared {
        let mut headers = HeaderMap::new();
        headers.insert(CONTENT_TYPE, content_type.parse().unwrap());
        declared(&headers)
    }

    #[test]
    fn json_and_its_suffix_types_are_json_with_any_parameters() {
        assert_eq!(declared(&HeaderMap::new()), Declared::Nothing);
        for json in [
            "application/json",
            "Application/JSON; charset=utf-8",
            "application/vnd.sophie+json",
            "application/problem+json;charset=UTF-8",
        ] {
            assert_eq!(declared_as(json), Declared::Json, "{json}");
        }
        assert_eq!(
            declared_as("application/x-www-form-urlencoded; charset=utf-8"),
            Declared::Form
        );
        for other in [
            "text/plain;charset=UTF-8",
            "application/xml",
            "multipart/form-data; boundary=x",
            "application/+json",
            "text/json+json",
            "application/json-seq",
        ] {
            assert_eq!(declared_as(other), Declared::Other(other.to_owned()), "{other}");
        }
    }

    #[test]
    fn a_form_without_a_content_type_is_read_as_what_it_looks_like() {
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
        assert!(FormFields::parse(b"{not json").fields.is_empty());
    }

    #[test]
    fn a_whole_number_may_be_written_as_a_decimal_but_no_fraction_passes() {
        #[derive(Debug, Deserialize)]
        struct Body {
            #[serde(deserialize_with = "shared::api::whole")]
            step: u32,
            #[serde(default, deserialize_with = "whole_or_null")]
            span: Option<u32>,
        }
        let read = |text: &str| serde_json::from_str::<Body>(text).map(|b| (b.step, b.span));
        assert_eq!(read(r#"{"step": 26992.0, "span": 3}"#).unwrap(), (26992, Some(3)));
        assert_eq!(read(r#"{"step": 7, "span": null}"#).unwrap(), (7, None));
        assert_eq!(read(r#"{"step": 7}"#).unwrap(), (7, None));
        for refused in [
            r#"{"step": 1.5}"#,
            r#"{"step": -1}"#,
            r#"{"step": 4294967296}"#,
            r#"{"step": "3"}"#,
        ] {
            assert!(read(refused).is_err(), "{refused}");
        }
    }
}
