//! The JSON protocol of the study server (`docs/api.md`): every request and
//! answer body, declared once. The server's handlers, the game, the load
//! tool, the fuzz targets and the black-box tests all use these types, and
//! [`EventBatch::read`] with [`RawBatch::parse_events`] is the one batch
//! parser, the server's, so fuzzing it tests what runs in production.
//!
//! Serde only (and `utoipa` schemas behind the `openapi` feature): no I/O.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize};
use serde_json::value::RawValue;

use crate::events::{Event, MalformedEvent};
use crate::named_enum;
use crate::replay::LogStage;
use crate::session::SessionConfig;

/// The body of `POST /api/sessions`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CreateSession {
    /// Must be `true`: the participant agreed to the consent form.
    #[cfg_attr(feature = "openapi", schema(required = true, schema_with = openapi::consent_true))]
    pub consent: Option<bool>,
}

impl CreateSession {
    /// Consent given.
    pub const CONSENT: CreateSession = CreateSession { consent: Some(true) };
}

/// The answer to `POST /api/sessions`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SessionCreated {
    pub session_id: String,
    /// The session's secret; send it as `Authorization: Bearer <token>`.
    pub token: String,
    pub condition: String,
    pub variant: String,
    pub config: SessionConfig,
}

named_enum! {
    /// Where a session is: the stage of its log, then `surveyed`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
    // utoipa does not read the names `named_enum!` gives; they are these.
    #[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(rename_all = "snake_case"))]
    pub enum SessionStage("session stage") {
        Consented = "consented",
        Training = "training",
        Testing = "testing",
        Tested = "tested",
        Surveyed = "surveyed",
    }
}

impl SessionStage {
    /// The game is over: the server holds the whole log.
    pub fn finished(self) -> bool {
        self >= SessionStage::Tested
    }
}

impl From<LogStage> for SessionStage {
    fn from(stage: LogStage) -> Self {
        match stage {
            LogStage::Consented => SessionStage::Consented,
            LogStage::Training => SessionStage::Training,
            LogStage::Testing => SessionStage::Testing,
            LogStage::Tested => SessionStage::Tested,
        }
    }
}

/// The answer to `GET /api/sessions/{id}`: the session and its stored log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SessionView {
    pub session_id: String,
    pub condition: String,
    pub variant: String,
    pub stage: SessionStage,
    /// The `seq` the next batch must carry.
    pub next_seq: u64,
    /// The stored log, in order, as sent (in `shared`'s canonical form), each
    /// event with the server's `received_at` (UTC, ISO 8601) and the replayed `state`.
    #[cfg_attr(feature = "openapi", schema(value_type = Vec<Object>))]
    pub events: Vec<serde_json::Value>,
    pub config: SessionConfig,
}

/// The body of `POST /api/sessions/{id}/events`. `E` is [`Event`] for a
/// batch to send or a parsed one, and the event's JSON text in [`RawBatch`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(as = EventBatch, bound = ""))]
pub struct EventBatch<E = Event> {
    /// 0, 1, 2, ...: the batch's number in the session.
    #[serde(deserialize_with = "whole")]
    pub seq: u64,
    /// Events as in `docs/api.md` (`type`, `step`, `t_ms`, ...).
    #[cfg_attr(feature = "openapi", schema(value_type = Vec<Object>))]
    pub events: Vec<E>,
}

/// A batch whose shape is read but whose events are not parsed yet: the
/// server authorises the session and counts the events before parsing them.
pub type RawBatch<'a> = EventBatch<&'a RawValue>;

/// Why a batch body was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BatchError {
    /// The body is not JSON at all.
    #[error("the body is not JSON: {0}")]
    NotJson(String),
    /// JSON, but not `{"seq", "events"}`.
    #[error("the body is not as expected: {0}")]
    Shape(String),
    /// An event is not of the log's format.
    #[error(transparent)]
    Event(#[from] MalformedEvent),
}

/// The largest `seq`: the database stores it as a signed 64-bit integer.
pub const SEQ_LIMIT: u64 = i64::MAX as u64;

impl<'a> EventBatch<&'a RawValue> {
    /// Reads a body's shape, each event kept as its JSON text.
    pub fn read(body: &'a [u8]) -> Result<RawBatch<'a>, BatchError> {
        let batch: RawBatch = serde_json::from_slice(body).map_err(|e| match e.classify() {
            serde_json::error::Category::Data => BatchError::Shape(e.to_string()),
            _ => BatchError::NotJson(e.to_string()),
        })?;
        if batch.seq > SEQ_LIMIT {
            return Err(BatchError::Shape("seq is too large".into()));
        }
        Ok(batch)
    }

    /// Parses each event straight from its text (no tree of values between);
    /// the first malformed one is named.
    pub fn parse_events(self) -> Result<EventBatch, BatchError> {
        let events = self
            .events
            .iter()
            .enumerate()
            .map(|(index, raw)| {
                serde_json::from_str::<Event>(raw.get())
                    .map_err(|e| MalformedEvent::new(index, raw.get(), &e))
            })
            .collect::<Result<Vec<Event>, MalformedEvent>>()?;
        Ok(EventBatch {
            seq: self.seq,
            events,
        })
    }
}

/// The one batch parser: what the server reads from a body.
pub fn parse_batch(body: &[u8]) -> Result<EventBatch, BatchError> {
    EventBatch::read(body)?.parse_events()
}

/// The answer to a stored (or already stored) batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BatchAccepted {
    /// Events of the batch stored (for a duplicate: stored the first time).
    pub accepted: usize,
    /// The batch had already been stored; nothing was added.
    pub duplicate: bool,
    pub next_seq: u64,
    pub stage: SessionStage,
}

/// The body of `POST /api/sessions/{id}/survey`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SurveySubmission {
    /// 18 integers, 1 (strongly disagree) to 7 (strongly agree).
    #[cfg_attr(feature = "openapi", schema(schema_with = openapi::survey_answers))]
    pub answers: Vec<serde_json::Value>,
    /// Optional; at most [`COMMENT_LIMIT`] characters.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(max_length = 5000))]
    pub comment: Option<String>,
}

/// A questionnaire's answers by item id (any questionnaire, the default
/// one's `q1`..`q18` and `comment` too): each a number, a text, or for a
/// multiple choice a list of options; a missing or `null` item is not
/// answered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct SurveyByItem {
    /// `{"age": 42, "hand": "left", "devices": ["phone", "laptop"], "fun": 4}`.
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub items: std::collections::BTreeMap<String, serde_json::Value>,
}

/// The body of `POST /api/sessions/{id}/survey`: answers by item id, or
/// the source's 18 answers and comment (the default questionnaire only).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum SurveyBody {
    ByItem(SurveyByItem),
    Source(SurveySubmission),
}

/// By `items`: a body with it is answers by id, any other the source's, so
/// that a refusal names the field at fault rather than "no variant".
impl<'de> Deserialize<'de> for SurveyBody {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let value = serde_json::Value::deserialize(deserializer)?;
        if value.get("items").is_some() {
            SurveyByItem::deserialize(value)
                .map(SurveyBody::ByItem)
                .map_err(D::Error::custom)
        } else {
            SurveySubmission::deserialize(value)
                .map(SurveyBody::Source)
                .map_err(D::Error::custom)
        }
    }
}

/// The body of `GET /api/questionnaire`: the questionnaire a participant
/// answers, page by page, in the study's wording, so that a bot can answer
/// any study's. An attention check is shown as the single choice it looks
/// like, its right answer not given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct QuestionnaireView {
    /// The source's 18 statements and comment (then the source's body,
    /// `{"answers", "comment"}`, is taken as well as `{"items"}`).
    pub source: bool,
    pub pages: Vec<QuestionnairePage>,
}

/// One page of the questionnaire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct QuestionnairePage {
    /// Its heading; empty when it has none.
    pub title: String,
    pub items: Vec<QuestionnaireItem>,
}

/// One item as asked: what answers it takes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum QuestionnaireItem {
    /// A whole number from 1 to `points`.
    Likert {
        id: String,
        text: String,
        points: u8,
        labels: Vec<String>,
    },
    /// Exactly one of `options`.
    Single {
        id: String,
        text: String,
        options: Vec<String>,
    },
    /// A list of at least one of `options`.
    Multiple {
        id: String,
        text: String,
        options: Vec<String>,
    },
    /// A text of at most `max_chars` characters; may be left out unless `required`.
    Text {
        id: String,
        text: String,
        max_chars: usize,
        required: bool,
    },
    /// A number from `min` to `max`, whole if `integer`.
    Number {
        id: String,
        text: String,
        min: f64,
        max: f64,
        integer: bool,
    },
}

impl QuestionnaireItem {
    pub fn id(&self) -> &str {
        match self {
            QuestionnaireItem::Likert { id, .. }
            | QuestionnaireItem::Single { id, .. }
            | QuestionnaireItem::Multiple { id, .. }
            | QuestionnaireItem::Text { id, .. }
            | QuestionnaireItem::Number { id, .. } => id,
        }
    }
}

/// The questionnaire's number of items.
pub const SURVEY_ITEMS: usize = 18;

/// The longest comment kept, in characters.
pub const COMMENT_LIMIT: usize = 5000;

/// The answer to a stored questionnaire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SurveyStored {
    pub session_id: String,
    pub stage: SessionStage,
}

/// The body of `POST /api/raffle`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RaffleEntry {
    #[cfg_attr(feature = "openapi", schema(format = Email, max_length = 254))]
    pub email: String,
    /// The token of a surveyed session; without it, the session of
    /// `Authorization: Bearer <token>` or of the session cookie.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub token: Option<String>,
}

/// The answer to a raffle entry.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RaffleEntered {
    pub entered: bool,
    pub tickets: u32,
}

/// The answer to `GET /api/study`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StudyInfo {
    pub title: String,
    /// Participants who completed the study (answered the questionnaire).
    pub completed: i64,
    pub target: u32,
    pub conditions: Vec<String>,
    pub variant: String,
    pub raffle: bool,
    /// A rehearsal accepts event times ahead of the server's clock (simulated
    /// participants); a real study does not.
    pub rehearsal: bool,
}

/// The body of every error of the JSON API.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ErrorBody {
    /// A stable machine-readable code, e.g. `seq_conflict`.
    pub error: String,
    /// What is wrong, for a person.
    pub message: String,
    /// For a refused batch: the position in the batch of the first bad event.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub event_index: Option<usize>,
    /// For a refused batch: that event's type.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub event_type: Option<String>,
}

/// A whole JSON number in `T`'s range, also when written with a fraction of
/// zero (`3.0`): JSON has one kind of number, and an `integer` of JSON Schema
/// (the OpenAPI document) is any whole one.
pub fn whole<'de, D: Deserializer<'de>, T: TryFrom<u64>>(deserializer: D) -> Result<T, D::Error> {
    let number = serde_json::Number::deserialize(deserializer)?;
    let value = number.as_u64().or_else(|| {
        number
            .as_f64()
            .filter(|f| f.fract() == 0.0 && (0.0..18_446_744_073_709_551_616.0).contains(f))
            .map(|f| f as u64)
    });
    value
        .and_then(|v| T::try_from(v).ok())
        .ok_or_else(|| D::Error::custom(format!("`{number}` is not a whole number in range")))
}

#[cfg(feature = "openapi")]
mod openapi {
    //! Schemas the derive cannot say.
    use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};

    /// `consent`: `true` and nothing else (without it, or `false`: 422).
    pub fn consent_true() -> utoipa::openapi::Object {
        ObjectBuilder::new()
            .schema_type(Type::Boolean)
            .enum_values(Some([true]))
            .description(Some(
                "Must be `true`: the participant agreed to the consent form.",
            ))
            .build()
    }

    /// `answers`: exactly `SURVEY_ITEMS` integers from 1 to 7.
    pub fn survey_answers() -> utoipa::openapi::Array {
        ArrayBuilder::new()
            .items(
                ObjectBuilder::new()
                    .schema_type(Type::Integer)
                    .minimum(Some(1))
                    .maximum(Some(7)),
            )
            .min_items(Some(super::SURVEY_ITEMS))
            .max_items(Some(super::SURVEY_ITEMS))
            .description(Some("18 integers, 1 (strongly disagree) to 7 (strongly agree)."))
            .build()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_survey_body_is_read_by_whether_it_has_items() {
        let by_id: SurveyBody = serde_json::from_str(r#"{"items": {"age": 42}}"#).unwrap();
        assert!(matches!(by_id, SurveyBody::ByItem(b) if b.items["age"] == 42));
        let source: SurveyBody = serde_json::from_str(r#"{"answers": [1], "comment": "x"}"#).unwrap();
        assert!(matches!(source, SurveyBody::Source(s) if s.answers.len() == 1));
        let mixed = serde_json::from_str::<SurveyBody>(r#"{"items": {}, "comment": "x"}"#).unwrap_err();
        assert!(mixed.to_string().contains("unknown field `comment`"), "{mixed}");
        let empty = serde_json::from_str::<SurveyBody>("{}").unwrap_err();
        assert!(empty.to_string().contains("missing field `answers`"), "{empty}");
    }

    #[test]
    fn a_batch_sent_is_the_batch_read() {
        let batch = EventBatch {
            seq: 3,
            events: vec![Event::new(0, 0, crate::EventKind::Start)],
        };
        let body = serde_json::to_vec(&batch).unwrap();
        assert_eq!(parse_batch(&body), Ok(batch));
    }

    #[test]
    fn each_refusal_says_what_is_wrong() {
        assert!(matches!(parse_batch(b"{"), Err(BatchError::NotJson(_))));
        assert!(matches!(
            parse_batch(b"{\"seq\": -1, \"events\": []}"),
            Err(BatchError::Shape(_))
        ));
        assert!(matches!(
            parse_batch(b"{\"seq\": 1.5, \"events\": []}"),
            Err(BatchError::Shape(_))
        ));
        let too_large = format!("{{\"seq\": {}, \"events\": []}}", SEQ_LIMIT + 1);
        assert_eq!(
            parse_batch(too_large.as_bytes()),
            Err(BatchError::Shape("seq is too large".into()))
        );
        assert_eq!(parse_batch(b"{\"seq\": 2.0, \"events\": []}").unwrap().seq, 2);
        let bad = br#"{"seq": 0, "events": [{"type": "start", "step": 0, "t_ms": 0}, {"type": "dance", "step": 0, "t_ms": 1}]}"#;
        let Err(BatchError::Event(e)) = parse_batch(bad) else {
            panic!("a bad event is named")
        };
        assert_eq!((e.index, e.event_type.as_deref()), (1, Some("dance")));
    }
}
