//! [`ApiClient`]: one typed method per route of the participant's JSON API,
//! with the request and answer bodies of `shared::api`, a session
//! authenticated by its bearer token, and every refusal a [`ClientError`]
//! holding the server's [`ErrorBody`] and its `Retry-After`.

use std::time::Duration;

use reqwest::header::{CONTENT_TYPE, HeaderMap, RETRY_AFTER};
use reqwest::{Method, RequestBuilder, StatusCode};
use serde::Serialize;
use serde::de::DeserializeOwned;
use shared::api::{
    BatchAccepted, CreateSession, ErrorBody, EventBatch, QuestionnaireView, RaffleEntered, RaffleEntry,
    SessionCreated, SessionView, StudyInfo, SurveyStored,
};

/// A session as a bot holds it: its id and the token that authenticates it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Session {
    pub id: String,
    pub token: String,
}

impl Session {
    pub fn new(id: impl Into<String>, token: impl Into<String>) -> Session {
        Session {
            id: id.into(),
            token: token.into(),
        }
    }
}

impl From<&SessionCreated> for Session {
    fn from(created: &SessionCreated) -> Session {
        Session::new(&created.session_id, &created.token)
    }
}

/// Why a call did not return the answer it asked for.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The server refused, with the API's error body (`error`, `message`, ...).
    #[error("{status} {}: {}", body.error, body.message)]
    Status {
        status: u16,
        body: ErrorBody,
        /// Its `Retry-After` (a 429 or a 503), in whole seconds as sent.
        retry_after: Option<Duration>,
    },
    /// No answer: connection refused or reset, a timeout, a body cut short.
    #[error("no answer: {0}")]
    Transport(#[from] reqwest::Error),
    /// An answer that is not what the protocol says it is.
    #[error("an answer with status {status} not as the protocol says ({source}): {body}")]
    Decode {
        status: u16,
        body: String,
        #[source]
        source: serde_json::Error,
    },
}

impl ClientError {
    /// The answer's HTTP status, if there was an answer.
    pub fn status(&self) -> Option<u16> {
        match self {
            ClientError::Status { status, .. } | ClientError::Decode { status, .. } => Some(*status),
            ClientError::Transport(e) => e.status().map(|s| s.as_u16()),
        }
    }

    /// The API's error code (`seq_conflict`, `time_in_future`, ...).
    pub fn code(&self) -> Option<&str> {
        match self {
            ClientError::Status { body, .. } => Some(&body.error),
            _ => None,
        }
    }

    /// The wait the server asked for.
    pub fn retry_after(&self) -> Option<Duration> {
        match self {
            ClientError::Status { retry_after, .. } => *retry_after,
            _ => None,
        }
    }

    /// Whether the same request may succeed later unchanged: no answer, or
    /// a server error (a server restarting, overloaded, or its disk full).
    pub fn is_transient(&self) -> bool {
        match self {
            ClientError::Transport(_) => true,
            _ => self.status().is_some_and(|s| s >= 500),
        }
    }

    /// A 429 that asks to wait (not `session_full`, which will never take more).
    pub fn is_rate_limited(&self) -> bool {
        self.status() == Some(429) && self.code() != Some("session_full")
    }
}

/// `Retry-After` as delta-seconds (the server sends no dates).
pub fn retry_after(headers: &HeaderMap) -> Option<Duration> {
    let value = headers.get(RETRY_AFTER)?.to_str().ok()?;
    value.trim().parse::<u64>().ok().map(Duration::from_secs)
}

/// The client of one study server.
#[derive(Debug, Clone)]
pub struct ApiClient {
    http: reqwest::Client,
    base: String,
}

impl ApiClient {
    /// A client of the study at `base_url` (`http://host:port`, a trailing `/` is dropped).
    pub fn new(base_url: &str) -> ApiClient {
        ApiClient::with_http(base_url, reqwest::Client::new())
    }

    /// The same with a `reqwest::Client` of the caller's (pool, timeouts).
    pub fn with_http(base_url: &str, http: reqwest::Client) -> ApiClient {
        ApiClient {
            http,
            base: base_url.trim_end_matches('/').to_owned(),
        }
    }

    pub fn base_url(&self) -> &str {
        &self.base
    }

    /// The HTTP client underneath, for what is not the participant's API (exports).
    pub fn http(&self) -> &reqwest::Client {
        &self.http
    }

    /// The absolute URL of `path` (which starts with `/`).
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    fn request(&self, method: Method, path: &str) -> RequestBuilder {
        self.http.request(method, self.url(path))
    }

    fn session_request(&self, method: Method, session: &Session, rest: &str) -> RequestBuilder {
        self.request(method, &format!("/api/sessions/{}{rest}", session.id))
            .bearer_auth(&session.token)
    }

    /// `POST /api/sessions` with consent given: a new session (201).
    pub async fn create_session(&self) -> Result<SessionCreated, ClientError> {
        self.call(json(
            self.request(Method::POST, "/api/sessions"),
            &CreateSession::CONSENT,
        ))
        .await
    }

    /// `GET /api/sessions/{id}`: the session and its stored log.
    pub async fn session(&self, session: &Session) -> Result<SessionView, ClientError> {
        self.call(self.session_request(Method::GET, session, "")).await
    }

    /// `POST /api/sessions/{id}/events`: one batch (`E` is `Event`, or `&Event`).
    pub async fn post_batch<E: Serialize>(
        &self,
        session: &Session,
        batch: &EventBatch<E>,
    ) -> Result<BatchAccepted, ClientError> {
        let body = serde_json::to_vec(batch).expect("a batch serialises");
        self.post_batch_body(session, body).await
    }

    /// As [`ApiClient::post_batch`], for a body already serialised: a retry
    /// sends the same bytes, which the server stores once.
    pub async fn post_batch_body(
        &self,
        session: &Session,
        body: Vec<u8>,
    ) -> Result<BatchAccepted, ClientError> {
        let request = self
            .session_request(Method::POST, session, "/events")
            .header(CONTENT_TYPE, "application/json")
            .body(body);
        self.call(request).await
    }

    /// `POST /api/sessions/{id}/survey` (201).
    /// The body is the source's [`shared::api::SurveySubmission`] or any questionnaire's
    /// [`shared::api::SurveyBody`].
    pub async fn post_survey(
        &self,
        session: &Session,
        survey: &impl Serialize,
    ) -> Result<SurveyStored, ClientError> {
        self.call(json(
            self.session_request(Method::POST, session, "/survey"),
            survey,
        ))
        .await
    }

    /// `POST /api/raffle` (201); the entry names its session by `token`.
    pub async fn enter_raffle(&self, entry: &RaffleEntry) -> Result<RaffleEntered, ClientError> {
        self.call(json(self.request(Method::POST, "/api/raffle"), entry))
            .await
    }

    /// `DELETE /api/sessions/{id}`: the session withdrawn, nothing of it left (204).
    pub async fn withdraw(&self, session: &Session) -> Result<(), ClientError> {
        let response = self.session_request(Method::DELETE, session, "").send().await?;
        let status = response.status();
        let headers = response.headers().clone();
        let bytes = response.bytes().await?;
        match status.is_success() {
            true => Ok(()),
            false => Err(refusal(status, &headers, &bytes)),
        }
    }

    /// `GET /api/questionnaire`: what the study's questionnaire asks.
    pub async fn questionnaire(&self) -> Result<QuestionnaireView, ClientError> {
        self.call(self.request(Method::GET, "/api/questionnaire")).await
    }

    /// `GET /api/study`: the study's title, progress and settings.
    pub async fn study(&self) -> Result<StudyInfo, ClientError> {
        self.call(self.request(Method::GET, "/api/study")).await
    }

    /// Sends a request; a 2xx answer is decoded as `T`, any other is a [`ClientError`].
    async fn call<T: DeserializeOwned>(&self, request: RequestBuilder) -> Result<T, ClientError> {
        let response = request.send().await?;
        let status = response.status();
        let headers = response.headers().clone();
        let bytes = response.bytes().await?;
        if !status.is_success() {
            return Err(refusal(status, &headers, &bytes));
        }
        serde_json::from_slice(&bytes).map_err(|source| ClientError::Decode {
            status: status.as_u16(),
            body: String::from_utf8_lossy(&bytes).into_owned(),
            source,
        })
    }
}

fn json<T: Serialize>(request: RequestBuilder, body: &T) -> RequestBuilder {
    request
        .header(CONTENT_TYPE, "application/json")
        .body(serde_json::to_vec(body).expect("a request body serialises"))
}

fn refusal(status: StatusCode, headers: &HeaderMap, bytes: &[u8]) -> ClientError {
    match serde_json::from_slice::<ErrorBody>(bytes) {
        Ok(body) => ClientError::Status {
            status: status.as_u16(),
            body,
            retry_after: retry_after(headers),
        },
        Err(source) => ClientError::Decode {
            status: status.as_u16(),
            body: String::from_utf8_lossy(bytes).into_owned(),
            source,
        },
    }
}
