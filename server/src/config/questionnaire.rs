//! `[questionnaire]`: the researcher's own questionnaire, pages of items of
//! six kinds, each with a stable id that is its export column. Without it,
//! the study asks the source's 18 seven-point statements (`survey`) and
//! the comment box, as it always did ([`Questionnaire::default_of`]).
//!
//! A questionnaire is checked whole at start ([`Questionnaire::validate`]);
//! an answer is checked against its item ([`Item::read`]), so that nothing
//! is stored until every answer is one the item allows.

use serde::{Deserialize, Serialize};

/// The longest id of an item, in characters.
pub const ID_LIMIT: usize = 40;

/// The default character limit of a free-text item (the comment's).
pub const TEXT_LIMIT: usize = shared::api::COMMENT_LIMIT;

/// The questionnaire as the study file gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Questionnaire {
    /// `[[questionnaire.pages]]`, in order.
    pub pages: Vec<Page>,
    /// Sessions that failed at least this many attention checks are left
    /// out of the analysis (said so, as the researcher's exclusions are);
    /// none: attention checks are only reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exclude_failed_checks: Option<u32>,
}

/// One page of items.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Page {
    /// The page's heading; empty: "Page n".
    #[serde(default)]
    pub title: String,
    pub items: Vec<Item>,
}

/// One item: its id (the export column), its wording, its kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Item {
    /// A rating from 1 to `points`; `labels` names every point, or only
    /// the two ends.
    Likert {
        id: String,
        text: String,
        points: u8,
        labels: Vec<String>,
        /// The analysis' one-tailed hypothesis for B against A: `greater`
        /// (the default) or `less`.
        #[serde(default, skip_serializing_if = "Direction::is_greater")]
        direction: Direction,
    },
    /// Exactly one of `options`.
    Single {
        id: String,
        text: String,
        options: Vec<String>,
    },
    /// At least one of `options`.
    Multiple {
        id: String,
        text: String,
        options: Vec<String>,
    },
    /// Free text of at most `max_chars` characters.
    Text {
        id: String,
        text: String,
        #[serde(default = "text_limit")]
        max_chars: usize,
        #[serde(default)]
        required: bool,
    },
    /// A number from `min` to `max`; a whole number if `integer`.
    Number {
        id: String,
        text: String,
        min: f64,
        max: f64,
        #[serde(default)]
        integer: bool,
    },
    /// One of `options`, of which `answer` is the right one; a wrong
    /// choice is a failed check (`attention_failed`), never refused.
    Attention {
        id: String,
        text: String,
        options: Vec<String>,
        answer: String,
    },
}

fn text_limit() -> usize {
    TEXT_LIMIT
}

/// A Likert item's hypothesis for B against A in the analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    #[default]
    Greater,
    Less,
}

impl Direction {
    fn is_greater(&self) -> bool {
        *self == Direction::Greater
    }
}

/// An item's kind by name, as the exports write it.
impl Item {
    pub fn id(&self) -> &str {
        match self {
            Item::Likert { id, .. }
            | Item::Single { id, .. }
            | Item::Multiple { id, .. }
            | Item::Text { id, .. }
            | Item::Number { id, .. }
            | Item::Attention { id, .. } => id,
        }
    }

    pub fn text(&self) -> &str {
        match self {
            Item::Likert { text, .. }
            | Item::Single { text, .. }
            | Item::Multiple { text, .. }
            | Item::Text { text, .. }
            | Item::Number { text, .. }
            | Item::Attention { text, .. } => text,
        }
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Item::Likert { .. } => "likert",
            Item::Single { .. } => "single",
            Item::Multiple { .. } => "multiple",
            Item::Text { .. } => "text",
            Item::Number { .. } => "number",
            Item::Attention { .. } => "attention",
        }
    }

    /// The choices of an item that has some.
    pub fn options(&self) -> &[String] {
        match self {
            Item::Single { options, .. }
            | Item::Multiple { options, .. }
            | Item::Attention { options, .. } => options,
            _ => &[],
        }
    }

    /// Whether a participant must answer it.
    pub fn required(&self) -> bool {
        match self {
            Item::Text { required, .. } => *required,
            _ => true,
        }
    }

    /// Reads the values a participant sent for this item (a form's fields
    /// or the JSON API's, as text; several only for multiple choice) into
    /// the answer to store, or says why it is refused.
    pub fn read(&self, values: &[String]) -> Result<Answer, Refusal> {
        let values: Vec<&str> = values
            .iter()
            .map(|v| {
                if matches!(self, Item::Text { .. }) {
                    v.as_str()
                } else {
                    v.trim()
                }
            })
            .filter(|v| !v.trim().is_empty())
            .collect();
        if values.is_empty() {
            return if self.required() {
                Err(Refusal::Missing)
            } else {
                Ok(Answer::None)
            };
        }
        if values.len() > 1 && !matches!(self, Item::Multiple { .. }) {
            return Err(Refusal::OneOnly);
        }
        let one = values[0];
        match self {
            Item::Likert { points, .. } => match one.parse::<u8>() {
                Ok(v) if (1..=*points).contains(&v) => Ok(Answer::Values(vec![v.to_string()])),
                _ => Err(Refusal::Scale { points: *points }),
            },
            Item::Single { options, .. } | Item::Attention { options, .. } => {
                if options.iter().any(|o| o == one) {
                    Ok(Answer::Values(vec![one.to_owned()]))
                } else {
                    Err(Refusal::Choice)
                }
            }
            Item::Multiple { options, .. } => {
                // Stored in the options' order, each once.
                if let Some(bad) = values.iter().find(|v| !options.iter().any(|o| o == *v)) {
                    return Err(Refusal::NotAnOption((*bad).to_owned()));
                }
                Ok(Answer::Values(
                    options
                        .iter()
                        .filter(|o| values.contains(&o.as_str()))
                        .cloned()
                        .collect(),
                ))
            }
            Item::Text { max_chars, .. } => {
                let text = one.trim();
                if text.chars().count() > *max_chars {
                    Err(Refusal::TooLong { max: *max_chars })
                } else {
                    Ok(Answer::Values(vec![text.to_owned()]))
                }
            }
            Item::Number {
                min, max, integer, ..
            } => {
                let refused = Refusal::Number {
                    min: number(*min),
                    max: number(*max),
                    whole: *integer,
                };
                match one.parse::<f64>() {
                    Ok(v)
                        if v.is_finite() && (*min..=*max).contains(&v) && !(*integer && v.fract() != 0.0) =>
                    {
                        Ok(Answer::Values(vec![number(v)]))
                    }
                    _ => Err(refused),
                }
            }
        }
    }

    /// Whether `answer` fails this item's attention check.
    pub fn fails_check(&self, answer: &Answer) -> bool {
        match (self, answer) {
            (Item::Attention { answer: right, .. }, Answer::Values(v)) => v.first() != Some(right),
            (Item::Attention { .. }, Answer::None) => true,
            _ => false,
        }
    }

    fn validate(&self) -> Result<(), String> {
        let id = self.id();
        let at = |m: &str| Err(format!("questionnaire item `{id}`: {m}"));
        if id.is_empty()
            || id.chars().count() > ID_LIMIT
            || !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            || !id.starts_with(|c: char| c.is_ascii_alphabetic())
        {
            return Err(format!(
                "questionnaire item id `{id}` must be 1 to {ID_LIMIT} letters, digits or `_`, starting with a letter"
            ));
        }
        if RESERVED.contains(&id) {
            return at("this id is a column the exports already have");
        }
        if self.text().trim().is_empty() {
            return at("the text is empty");
        }
        let options = self.options();
        if matches!(
            self,
            Item::Single { .. } | Item::Multiple { .. } | Item::Attention { .. }
        ) {
            if options.len() < 2 {
                return at("give at least two options");
            }
            for (i, o) in options.iter().enumerate() {
                if o.trim().is_empty() || o.trim() != o {
                    return at("an option is empty or has white space around it");
                }
                if o.contains(';') {
                    return at(&format!(
                        "option `{o}` has a `;`, which separates choices in surveys.csv"
                    ));
                }
                if options[..i].contains(o) {
                    return at(&format!("option `{o}` is listed twice"));
                }
            }
        }
        match self {
            Item::Likert { points, labels, .. } => {
                if !(2..=11).contains(points) {
                    return at("points must be from 2 to 11");
                }
                if labels.is_empty() {
                    return at("a scale needs its labels: one per point, or the two ends");
                }
                if labels.len() != 2 && labels.len() != usize::from(*points) {
                    return at(&format!(
                        "{} labels for {points} points: give one per point, or the two ends",
                        labels.len()
                    ));
                }
                if labels.iter().any(|l| l.trim().is_empty()) {
                    return at("a label is empty");
                }
            }
            Item::Number { min, max, .. } => {
                if !min.is_finite() || !max.is_finite() {
                    return at("min and max must be numbers");
                }
                if min > max {
                    return at(&format!("the range is reversed: min {min} is above max {max}"));
                }
            }
            Item::Text { max_chars, .. } => {
                if *max_chars == 0 || *max_chars > TEXT_LIMIT {
                    return at(&format!("max_chars must be from 1 to {TEXT_LIMIT}"));
                }
            }
            Item::Attention { options, answer, .. } => {
                if !options.contains(answer) {
                    return at(&format!("the right answer `{answer}` is not one of the options"));
                }
            }
            Item::Single { .. } | Item::Multiple { .. } => {}
        }
        Ok(())
    }
}

/// Columns of `surveys.csv` that no item may take.
const RESERVED: &[&str] = &["session_id", "condition", "submitted_at", "attention_failed"];

/// A number as the exports write it: Rust's shortest round-trip form.
fn number(v: f64) -> String {
    v.to_string()
}

/// An accepted answer: the values to store (one, or a multiple choice's
/// several), or none (an optional item left empty).
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    None,
    Values(Vec<String>),
}

/// Why an answer is refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    Missing,
    /// Several values for an item that takes one.
    OneOnly,
    /// Not a point of the scale.
    Scale {
        points: u8,
    },
    /// Not one of the options.
    Choice,
    /// A multiple choice's value that is not one of the options.
    NotAnOption(String),
    TooLong {
        max: usize,
    },
    /// Not a number of the range (a whole one if `whole`).
    Number {
        min: String,
        max: String,
        whole: bool,
    },
}

/// In the participant's language (`server/locales/*/survey.ftl`).
impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use crate::locale::{tr, tr_with};
        let text = match self {
            Refusal::Missing => tr("survey-why-missing"),
            Refusal::OneOnly => tr("survey-why-one-only"),
            Refusal::Scale { points } => {
                tr_with("survey-why-scale", &[("points", i64::from(*points).into())])
            }
            Refusal::Choice => tr("survey-why-choice"),
            Refusal::NotAnOption(value) => {
                tr_with("survey-why-not-an-option", &[("value", value.clone().into())])
            }
            Refusal::TooLong { max } => tr_with("survey-why-too-long", &[("max", (*max as i64).into())]),
            Refusal::Number { min, max, whole } => tr_with(
                if *whole {
                    "survey-why-whole-number"
                } else {
                    "survey-why-number"
                },
                &[("min", min.clone().into()), ("max", max.clone().into())],
            ),
        };
        f.write_str(&text)
    }
}

impl Questionnaire {
    /// The source's questionnaire: one page of the 18 statements (`q1` ..
    /// `q18`, 1 strongly disagree to 7 strongly agree) and the optional
    /// `comment`.
    pub fn default_of<'a>(statements: impl IntoIterator<Item = &'a str>) -> Questionnaire {
        let mut items: Vec<Item> = statements
            .into_iter()
            .enumerate()
            .map(|(i, text)| Item::Likert {
                id: format!("q{}", i + 1),
                text: text.to_owned(),
                points: 7,
                labels: vec!["strongly disagree".into(), "strongly agree".into()],
                // The item on useless actions is the one where the helped
                // condition should score lower (`study::analysis::survey_hypothesis`).
                direction: if study::analysis::survey_hypothesis(i + 1) == study::stats::Hypothesis::Less {
                    Direction::Less
                } else {
                    Direction::Greater
                },
            })
            .collect();
        items.push(Item::Text {
            id: "comment".into(),
            text: "Anything else you want to tell us (optional):".into(),
            max_chars: TEXT_LIMIT,
            required: false,
        });
        Questionnaire {
            pages: vec![Page {
                title: String::new(),
                items,
            }],
            exclude_failed_checks: None,
        }
    }

    /// The questionnaire as the JSON API shows it (`GET /api/questionnaire`):
    /// every item as a participant sees it, an attention check as the
    /// single choice it looks like, its right answer not given.
    pub fn view(&self, source: bool) -> shared::api::QuestionnaireView {
        use shared::api::{QuestionnaireItem as Shown, QuestionnairePage, QuestionnaireView};
        let shown = |item: &Item| match item.clone() {
            Item::Likert {
                id,
                text,
                points,
                labels,
                ..
            } => Shown::Likert {
                id,
                text,
                points,
                labels,
            },
            Item::Single { id, text, options }
            | Item::Attention {
                id, text, options, ..
            } => Shown::Single { id, text, options },
            Item::Multiple { id, text, options } => Shown::Multiple { id, text, options },
            Item::Text {
                id,
                text,
                max_chars,
                required,
            } => Shown::Text {
                id,
                text,
                max_chars,
                required,
            },
            Item::Number {
                id,
                text,
                min,
                max,
                integer,
            } => Shown::Number {
                id,
                text,
                min,
                max,
                integer,
            },
        };
        QuestionnaireView {
            source,
            pages: self
                .pages
                .iter()
                .map(|page| QuestionnairePage {
                    title: page.title.clone(),
                    items: page.items.iter().map(shown).collect(),
                })
                .collect(),
        }
    }

    /// Every item with its page (1-based), in order.
    pub fn items(&self) -> impl Iterator<Item = (usize, &Item)> {
        self.pages
            .iter()
            .enumerate()
            .flat_map(|(p, page)| page.items.iter().map(move |item| (p + 1, item)))
    }

    /// The item of this id.
    pub fn item(&self, id: &str) -> Option<&Item> {
        self.items().map(|(_, item)| item).find(|item| item.id() == id)
    }

    /// The items a participant must answer (the introduction and the
    /// default consent form say how many: 18 by default).
    pub fn questions(&self) -> usize {
        self.items().filter(|(_, item)| item.required()).count()
    }

    /// Whether any item is an attention check.
    pub fn has_checks(&self) -> bool {
        self.items()
            .any(|(_, item)| matches!(item, Item::Attention { .. }))
    }

    /// Refuses a questionnaire that cannot be asked, naming the item.
    pub fn validate(&self) -> Result<(), String> {
        if self.pages.is_empty() {
            return Err("questionnaire: give at least one page".into());
        }
        for (i, page) in self.pages.iter().enumerate() {
            if page.items.is_empty() {
                return Err(format!("questionnaire page {} has no items", i + 1));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for (_, item) in self.items() {
            item.validate()?;
            if !seen.insert(item.id()) {
                return Err(format!("questionnaire item id `{}` is used twice", item.id()));
            }
        }
        if let Some(n) = self.exclude_failed_checks {
            if !self.has_checks() {
                return Err(
                    "questionnaire.exclude_failed_checks: the questionnaire has no attention check".into(),
                );
            }
            if n == 0 {
                return Err("questionnaire.exclude_failed_checks must be at least 1".into());
            }
        }
        Ok(())
    }
}

/// `external_questionnaire`: where a participant goes after the last page,
/// a URL with `{session}` and `{participant}` (the platform's participant
/// id, empty for an anonymous link) replaced, URL-encoded.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct ExternalQuestionnaire(String);

impl TryFrom<String> for ExternalQuestionnaire {
    type Error = String;

    fn try_from(template: String) -> Result<Self, String> {
        let mut rest = template.as_str();
        while let Some(start) = rest.find('{') {
            let end = rest[start..]
                .find('}')
                .ok_or("external_questionnaire: a `{` without its `}`")?;
            let name = &rest[start + 1..start + end];
            if name != "session" && name != "participant" {
                return Err(format!(
                    "external_questionnaire: `{{{name}}}` is no placeholder: use {{session}} and {{participant}}"
                ));
            }
            rest = &rest[start + end + 1..];
        }
        let sample = ExternalQuestionnaire(template.clone()).url("s", "p");
        match url::Url::parse(&sample) {
            Ok(url) if matches!(url.scheme(), "http" | "https") && url.host().is_some() => {
                Ok(ExternalQuestionnaire(template))
            }
            Ok(_) => Err(format!(
                "external_questionnaire `{template}` is not an http(s) URL"
            )),
            Err(e) => Err(format!("external_questionnaire `{template}` is not a URL: {e}")),
        }
    }
}

impl From<ExternalQuestionnaire> for String {
    fn from(template: ExternalQuestionnaire) -> String {
        template.0
    }
}

impl ExternalQuestionnaire {
    /// The template with the ids in place, each URL-encoded.
    pub fn url(&self, session: &str, participant: &str) -> String {
        let encode = |v: &str| url::form_urlencoded::byte_serialize(v.as_bytes()).collect::<String>();
        self.0
            .replace("{session}", &encode(session))
            .replace("{participant}", &encode(participant))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A questionnaire of every kind of item.
    pub(crate) const EVERY_KIND: &str = r#"
exclude_failed_checks = 1

[[pages]]
title = "You"
items = [
  { id = "age", kind = "number", text = "Your age", min = 18, max = 99, integer = true },
  { id = "hours", kind = "number", text = "Hours a week at a computer", min = 0, max = 100 },
  { id = "hand", kind = "single", text = "Your hand", options = ["left", "right"] },
  { id = "devices", kind = "multiple", text = "Devices you own", options = ["phone", "tablet", "laptop"] },
]

[[pages]]
items = [
  { id = "fun", kind = "likert", text = "It was fun.", points = 5, labels = ["no", "a bit", "so-so", "yes", "very"] },
  { id = "check", kind = "attention", text = "Choose blue.", options = ["red", "blue"], answer = "blue" },
  { id = "notes", kind = "text", text = "Notes", max_chars = 20, required = true },
]
"#;

    fn every_kind() -> Questionnaire {
        toml::from_str(EVERY_KIND).unwrap()
    }

    #[test]
    fn a_questionnaire_of_every_kind_is_valid() {
        let q = every_kind();
        q.validate().unwrap();
        assert_eq!(q.items().count(), 7);
        assert!(q.has_checks());
        assert_eq!(q.item("fun").unwrap().kind(), "likert");
        assert_eq!(q.items().find(|(_, i)| i.id() == "notes").unwrap().0, 2);
    }

    #[test]
    fn the_default_is_the_eighteen_statements_and_the_comment() {
        let statements: Vec<String> = (1..=18).map(|i| format!("Statement {i}.")).collect();
        let q = Questionnaire::default_of(statements.iter().map(String::as_str));
        q.validate().unwrap();
        let ids: Vec<&str> = q.items().map(|(_, i)| i.id()).collect();
        assert_eq!(ids.len(), 19);
        assert_eq!(ids[0], "q1");
        assert_eq!(ids[17], "q18");
        assert_eq!(ids[18], "comment");
        assert!(!q.has_checks());
    }

    #[test]
    fn a_bad_questionnaire_is_refused_saying_which_item_and_why() {
        let cases: &[(&str, &str, &str)] = &[
            (
                "fun",
                "labels = [\"no\", \"a bit\", \"so-so\", \"yes\", \"very\"]",
                "labels = []",
            ),
            ("age", "min = 18, max = 99", "min = 99, max = 18"),
            ("check", "answer = \"blue\"", "answer = \"green\""),
            ("hours", "id = \"hours\"", "id = \"age\""),
            ("hand", "options = [\"left\", \"right\"]", "options = [\"left\"]"),
            ("notes", "max_chars = 20", "max_chars = 0"),
        ];
        let says = [
            "needs its labels",
            "reversed",
            "not one of the options",
            "used twice",
            "at least two",
            "max_chars",
        ];
        for ((item, from, to), says) in cases.iter().zip(says) {
            let text = EVERY_KIND.replace(from, to);
            assert_ne!(text, EVERY_KIND, "{from}");
            let q: Questionnaire = toml::from_str(&text).unwrap();
            let err = q.validate().unwrap_err();
            assert!(
                err.contains(says)
                    && err.contains(&format!("`{}`", if *item == "hours" { "age" } else { item })),
                "{item}: {err}"
            );
        }
        let unknown = EVERY_KIND.replace("integer = true", "integer = true, step = 1");
        assert!(
            toml::from_str::<Questionnaire>(&unknown).is_err(),
            "an unknown key is refused"
        );
        let q: Questionnaire = toml::from_str(&EVERY_KIND.replace(
            "kind = \"attention\", text = \"Choose blue.\", options = [\"red\", \"blue\"], answer = \"blue\"",
            "kind = \"single\", text = \"Choose blue.\", options = [\"red\", \"blue\"]",
        ))
        .unwrap();
        assert!(q.validate().unwrap_err().contains("no attention check"));
    }

    fn read(q: &Questionnaire, id: &str, values: &[&str]) -> Result<Answer, Refusal> {
        let values: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        q.item(id).unwrap().read(&values)
    }

    fn values(v: &[&str]) -> Answer {
        Answer::Values(v.iter().map(|v| v.to_string()).collect())
    }

    #[test]
    fn answers_are_read_by_their_item_and_refused_with_the_reason() {
        let q = every_kind();
        assert_eq!(read(&q, "age", &["42"]), Ok(values(&["42"])));
        assert!(
            matches!(read(&q, "age", &["42.5"]), Err(r) if r.to_string().contains("whole number from 18 to 99"))
        );
        assert!(matches!(
            read(&q, "age", &["17"]),
            Err(Refusal::Number { whole: true, .. })
        ));
        assert_eq!(read(&q, "hours", &["12.5"]), Ok(values(&["12.5"])));
        assert_eq!(read(&q, "age", &[]), Err(Refusal::Missing));
        assert_eq!(read(&q, "hand", &["left"]), Ok(values(&["left"])));
        assert!(read(&q, "hand", &["both"]).is_err());
        assert!(read(&q, "hand", &["left", "right"]).is_err());
        assert_eq!(
            read(&q, "devices", &["laptop", "phone"]),
            Ok(values(&["phone", "laptop"]))
        );
        assert!(read(&q, "devices", &["phone", "watch"]).is_err());
        assert_eq!(read(&q, "fun", &["5"]), Ok(values(&["5"])));
        assert!(read(&q, "fun", &["6"]).is_err());
        assert_eq!(read(&q, "notes", &["  short  "]), Ok(values(&["short"])));
        assert!(read(&q, "notes", &["x".repeat(21).as_str()]).is_err());
        assert_eq!(read(&q, "notes", &[" "]), Err(Refusal::Missing));
        let check = q.item("check").unwrap();
        assert!(check.fails_check(&values(&["red"])));
        assert!(!check.fails_check(&values(&["blue"])));
    }

    #[test]
    fn the_external_questionnaire_gets_the_ids_url_encoded() {
        let t = ExternalQuestionnaire::try_from(
            "https://x.qualtrics.com/jfe/form/SV_1?session={session}&pid={participant}".to_owned(),
        )
        .unwrap();
        assert_eq!(
            t.url("a b", "5f&x=1"),
            "https://x.qualtrics.com/jfe/form/SV_1?session=a+b&pid=5f%26x%3D1"
        );
        for (bad, says) in [
            ("ftp://x.org/?s={session}", "http(s)"),
            ("https://x.org/?s={sesion}", "no placeholder"),
            ("https://x.org/?s={session", "without its"),
            ("not a url {session}", "not a URL"),
        ] {
            let err = ExternalQuestionnaire::try_from(bad.to_owned()).unwrap_err();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }
}
