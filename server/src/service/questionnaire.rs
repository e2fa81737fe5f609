//! Checking a questionnaire as sent against the study's, item by item:
//! every refused answer is named with why, and only a questionnaire whose
//! every answer is one its item allows becomes a [`NewQuestionnaire`].

use std::collections::BTreeMap;

use shared::api::COMMENT_LIMIT;

use crate::config::questionnaire::{Answer, Refusal};
use crate::config::{Questionnaire, StudyConfig};
use crate::domain::{SurveyAnswers, SurveyProblems};
use crate::locale::{tr, tr_with};
use crate::store::questionnaires::{NewAnswer, NewQuestionnaire};

/// A questionnaire as a participant sent it.
#[derive(Debug, Clone, PartialEq)]
pub enum Submission {
    /// The values of each item by id (a form's fields, or the API's
    /// `items`), as text; a multiple choice may have several.
    ByItem(BTreeMap<String, Vec<String>>),
    /// The source's body: 18 numbers (`None`: missing, NaN: not a number)
    /// and a comment, for the default questionnaire.
    Source {
        answers: Vec<Option<f64>>,
        comment: String,
    },
}

/// Why a questionnaire was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refused {
    /// The source's body with bad answers (its message, as it always was).
    Source(SurveyProblems),
    /// The source's comment is too long.
    CommentTooLong,
    /// Items refused, in the questionnaire's order, and ids it has not.
    Items {
        items: Vec<(String, Refusal)>,
        unknown: Vec<String>,
    },
    /// The source's body for a questionnaire of the study's own.
    NotTheSource,
    /// A value of the API's `items` that is no number, text or list.
    Malformed(String),
}

impl Refused {
    /// One sentence naming every refused item and why, in the
    /// participant's language (`server/locales/*/survey.ftl`).
    pub fn message(&self) -> String {
        let list = |ids: &[&str]| ids.join(", ");
        match self {
            Refused::Source(problems) => problems.message(),
            Refused::CommentTooLong => tr_with(
                "survey-comment-too-long",
                &[("max", (COMMENT_LIMIT as i64).into())],
            ),
            Refused::NotTheSource => tr("survey-not-the-source"),
            Refused::Malformed(id) => tr_with("survey-malformed", &[("item", id.clone().into())]),
            Refused::Items { items, unknown } => {
                let missing: Vec<&str> = items
                    .iter()
                    .filter(|(_, r)| *r == Refusal::Missing)
                    .map(|(id, _)| id.as_str())
                    .collect();
                let mut parts = Vec::new();
                if !missing.is_empty() {
                    parts.push(tr_with(
                        "survey-please-answer",
                        &[("items", list(&missing).into())],
                    ));
                }
                for (id, refusal) in items.iter().filter(|(_, r)| *r != Refusal::Missing) {
                    parts.push(format!("{id}: {refusal}"));
                }
                if !unknown.is_empty() {
                    let unknown: Vec<&str> = unknown.iter().map(String::as_str).collect();
                    parts.push(tr_with(
                        "survey-no-such-item",
                        &[("items", list(&unknown).into())],
                    ));
                }
                parts.join("; ")
            }
        }
    }

    /// The ids of the refused items (those the page marks).
    pub fn item_ids(&self) -> Vec<String> {
        match self {
            Refused::Items { items, .. } => items.iter().map(|(id, _)| id.clone()).collect(),
            Refused::Source(p) => p
                .missing
                .iter()
                .chain(&p.out_of_range)
                .map(|i| format!("q{i}"))
                .collect(),
            Refused::CommentTooLong => vec!["comment".into()],
            Refused::Malformed(id) => vec![id.clone()],
            Refused::NotTheSource => Vec::new(),
        }
    }
}

impl Submission {
    /// From the API's `items`: a number, a text, a list of them, or `null`
    /// (not answered).
    pub fn from_json(items: &BTreeMap<String, serde_json::Value>) -> Result<Submission, Refused> {
        fn scalar(v: &serde_json::Value) -> Option<String> {
            match v {
                serde_json::Value::String(s) => Some(s.clone()),
                serde_json::Value::Number(n) => n.as_f64().map(|f| f.to_string()),
                _ => None,
            }
        }
        let mut out = BTreeMap::new();
        for (id, value) in items {
            let values = match value {
                serde_json::Value::Null => Vec::new(),
                serde_json::Value::Array(list) => list
                    .iter()
                    .map(scalar)
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| Refused::Malformed(id.clone()))?,
                other => vec![scalar(other).ok_or_else(|| Refused::Malformed(id.clone()))?],
            };
            out.insert(id.clone(), values);
        }
        Ok(Submission::ByItem(out))
    }
}

/// Checks `submission` against the study's questionnaire: the questionnaire
/// to store, or every reason it is refused.
pub fn check(study: &StudyConfig, submission: &Submission) -> Result<NewQuestionnaire, Refused> {
    let questionnaire = study.questionnaire();
    let is_source = study.questionnaire.is_none();
    let by_item = match submission {
        Submission::Source { answers, comment } => {
            if !is_source {
                return Err(Refused::NotTheSource);
            }
            let parsed = SurveyAnswers::parse(answers).map_err(Refused::Source)?;
            if comment.chars().count() > COMMENT_LIMIT {
                return Err(Refused::CommentTooLong);
            }
            let mut by_item: BTreeMap<String, Vec<String>> = parsed
                .values()
                .iter()
                .enumerate()
                .map(|(i, v)| (format!("q{}", i + 1), vec![v.to_string()]))
                .collect();
            by_item.insert("comment".into(), vec![comment.clone()]);
            by_item
        }
        Submission::ByItem(by_item) => by_item.clone(),
    };
    let checked = check_items(&questionnaire, &by_item)?;
    let source = is_source.then(|| source_row(&checked.answers));
    Ok(NewQuestionnaire {
        answers: checked.answers,
        attention_failed: checked.attention_failed,
        source: source.transpose().map_err(Refused::Source)?,
    })
}

struct Checked {
    answers: Vec<NewAnswer>,
    attention_failed: u32,
}

fn check_items(q: &Questionnaire, by_item: &BTreeMap<String, Vec<String>>) -> Result<Checked, Refused> {
    let mut answers = Vec::new();
    let mut refused = Vec::new();
    let mut attention_failed = 0;
    for (position, (page, item)) in q.items().enumerate() {
        let values = by_item.get(item.id()).map(Vec::as_slice).unwrap_or_default();
        match item.read(values) {
            Ok(answer) => {
                if item.fails_check(&answer) {
                    attention_failed += 1;
                }
                if let Answer::Values(values) = answer {
                    answers.extend(values.into_iter().enumerate().map(|(choice, answer)| NewAnswer {
                        item: item.id().to_owned(),
                        choice: choice as i64,
                        position: position as i64,
                        page: page as i64,
                        kind: item.kind(),
                        answer,
                    }));
                }
            }
            Err(refusal) => refused.push((item.id().to_owned(), refusal)),
        }
    }
    let unknown: Vec<String> = by_item
        .keys()
        .filter(|id| q.item(id).is_none())
        .cloned()
        .collect();
    if refused.is_empty() && unknown.is_empty() {
        Ok(Checked {
            answers,
            attention_failed,
        })
    } else {
        Err(Refused::Items {
            items: refused,
            unknown,
        })
    }
}

/// The default questionnaire's row of `surveys`: its 18 answers and the
/// comment.
fn source_row(answers: &[NewAnswer]) -> Result<(SurveyAnswers, String), SurveyProblems> {
    let value = |id: &str| answers.iter().find(|a| a.item == id).map(|a| a.answer.clone());
    let numbers: Vec<Option<f64>> = (1..=crate::config::SURVEY_ITEMS)
        .map(|i| value(&format!("q{i}")).and_then(|v| v.parse().ok()))
        .collect();
    Ok((
        SurveyAnswers::parse(&numbers)?,
        value("comment").unwrap_or_default(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study_of_every_kind() -> StudyConfig {
        let text = format!(
            "[questionnaire]\n{}",
            crate::config::questionnaire::tests::EVERY_KIND.replace("[[pages]]", "[[questionnaire.pages]]")
        );
        crate::config::Settings::from_toml(&text).unwrap().study
    }

    fn by_item(pairs: &[(&str, &[&str])]) -> Submission {
        Submission::ByItem(
            pairs
                .iter()
                .map(|(id, v)| (id.to_string(), v.iter().map(|s| s.to_string()).collect()))
                .collect(),
        )
    }

    const GOOD: &[(&str, &[&str])] = &[
        ("age", &["42"]),
        ("hours", &["7.5"]),
        ("hand", &["left"]),
        ("devices", &["laptop", "phone"]),
        ("fun", &["4"]),
        ("check", &["red"]),
        ("notes", &["ok"]),
    ];

    #[test]
    fn a_valid_questionnaire_is_stored_whole_with_its_failed_checks() {
        let study = study_of_every_kind();
        let stored = check(&study, &by_item(GOOD)).unwrap();
        assert_eq!(stored.attention_failed, 1, "red is not blue");
        assert!(stored.source.is_none());
        let devices: Vec<(&str, i64)> = stored
            .answers
            .iter()
            .filter(|a| a.item == "devices")
            .map(|a| (a.answer.as_str(), a.choice))
            .collect();
        assert_eq!(devices, [("phone", 0), ("laptop", 1)]);
        let notes = stored.answers.iter().find(|a| a.item == "notes").unwrap();
        assert_eq!((notes.page, notes.position, notes.kind), (2, 6, "text"));
    }

    #[test]
    fn every_bad_answer_is_named_and_nothing_is_accepted() {
        let study = study_of_every_kind();
        let mut bad: Vec<(&str, &[&str])> = GOOD.to_vec();
        bad.retain(|(id, _)| *id != "hand");
        bad[0] = ("age", &["120"]);
        bad.push(("colour", &["x"]));
        let refused = check(&study, &by_item(&bad)).unwrap_err();
        let message = refused.message();
        assert!(message.contains("please answer hand"), "{message}");
        assert!(
            message.contains("age: give a whole number from 18 to 99"),
            "{message}"
        );
        assert!(message.contains("no item colour"), "{message}");
        assert_eq!(refused.item_ids(), ["age", "hand"]);
        let source = Submission::Source {
            answers: vec![Some(4.0); 18],
            comment: String::new(),
        };
        assert_eq!(check(&study, &source).unwrap_err(), Refused::NotTheSource);
    }

    #[test]
    fn the_source_body_and_the_ids_store_the_same_default_questionnaire() {
        let study = StudyConfig::default();
        let source = Submission::Source {
            answers: (1..=18).map(|i| Some(f64::from(i % 7 + 1))).collect(),
            comment: "fun".into(),
        };
        let mut pairs: Vec<(String, Vec<String>)> = (1..=18)
            .map(|i| (format!("q{i}"), vec![(i % 7 + 1).to_string()]))
            .collect();
        pairs.push(("comment".into(), vec!["fun".into()]));
        let ids = Submission::ByItem(pairs.into_iter().collect());
        let (a, b) = (check(&study, &source).unwrap(), check(&study, &ids).unwrap());
        assert_eq!(a, b);
        let (answers, comment) = a.source.unwrap();
        assert_eq!(answers.values()[0], 2);
        assert_eq!(comment, "fun");
        assert_eq!(a.answers.len(), 19);
        let too_long = Submission::Source {
            answers: vec![Some(4.0); 18],
            comment: "x".repeat(COMMENT_LIMIT + 1),
        };
        assert_eq!(check(&study, &too_long).unwrap_err(), Refused::CommentTooLong);
    }

    #[test]
    fn json_items_are_numbers_texts_or_lists() {
        let items: BTreeMap<String, serde_json::Value> = serde_json::from_str(
            r#"{"age": 42, "hours": 7.5, "hand": "left", "devices": ["phone"], "notes": null}"#,
        )
        .unwrap();
        let Submission::ByItem(by_item) = Submission::from_json(&items).unwrap() else {
            panic!()
        };
        assert_eq!(by_item["age"], ["42"]);
        assert_eq!(by_item["hours"], ["7.5"]);
        assert!(by_item["notes"].is_empty());
        let bad: BTreeMap<String, serde_json::Value> = serde_json::from_str(r#"{"age": {"x": 1}}"#).unwrap();
        assert_eq!(
            Submission::from_json(&bad).unwrap_err(),
            Refused::Malformed("age".into())
        );
    }
}
