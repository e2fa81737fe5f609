//! The source's questionnaire as the default one: its 18 topics, in its
//! order, in the words of the shipped catalogues (`server/locales/`).

use crate::locale::{Language, Texts};

use super::*;

pub const SOURCE_TOPICS: [&str; SURVEY_ITEMS] = [
    "enjoyment",
    "play_again",
    "interface_clarity",
    "interface_responsiveness",
    "character_responsiveness",
    "understood_intentions",
    "improvement",
    "useless_actions",
    "understood_doing",
    "understood_goals",
    "understood_errors",
    "told_undecided",
    "teacher_effect",
    "understood_direction",
    "investment_paid_off",
    "reward_aboutness",
    "needed_less",
    "ml_experience",
];

/// The catalogue's id of a source statement (`server/locales/<language>/survey.ftl`).
pub fn statement_id(topic: &str) -> String {
    format!("survey-statement-{topic}")
}

/// Our wording of the source questionnaire's 18 topics, in its order: the
/// English catalogue's, which is what the study stores and analyses (a
/// page in another language shows the same statements in it).
pub fn default_survey() -> Vec<SurveyItem> {
    let texts = Texts::shipped();
    SOURCE_TOPICS
        .iter()
        .map(|topic| SurveyItem {
            topic: (*topic).to_owned(),
            text: texts.message(Language::En, &statement_id(topic), &[]),
        })
        .collect()
}
