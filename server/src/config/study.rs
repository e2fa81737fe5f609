//! The design of one study (`StudyConfig` and the types of its tables),
//! its defaults, and what refuses a design that cannot run.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use shared::{Condition, SessionConfig, Variant};

use crate::locale::{Language, Texts, TextsError};
use crate::recruitment::{Arrival, ArrivalError, Recruitment};

use super::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AssignmentPolicy {
    /// To a condition with the fewest finished or active sessions, ties at random.
    #[default]
    Balanced,
    /// Uniformly at random.
    Random,
}

impl AssignmentPolicy {
    pub fn name(self) -> &'static str {
        match self {
            AssignmentPolicy::Balanced => "balanced",
            AssignmentPolicy::Random => "random",
        }
    }
}

impl std::fmt::Display for AssignmentPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl AssignmentPolicy {
    /// The policy of this name, if any.
    pub fn parse(text: &str) -> Option<AssignmentPolicy> {
        [AssignmentPolicy::Balanced, AssignmentPolicy::Random]
            .into_iter()
            .find(|p| p.name() == text)
    }
}

crate::text::from_str_by!(
    AssignmentPolicy,
    "an assignment policy (balanced or random)",
    AssignmentPolicy::parse
);

/// The client's timing, in milliseconds (all timing lives in the client).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Timing {
    /// The animation of one action.
    pub action_ms: u32,
    /// The wait for feedback after an action.
    pub reward_window_ms: u32,
    /// The guidance learners' wait for guidance before they act.
    pub guidance_wait_ms: u32,
    /// The gaze-guide learner's gaze per object.
    pub gaze_ms_per_object: u32,
    /// How often the client sends its log.
    pub batch_interval_ms: u32,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            action_ms: 800,
            reward_window_ms: 1000,
            guidance_wait_ms: 1500,
            gaze_ms_per_object: 1000,
            batch_interval_ms: 1000,
        }
    }
}

/// The optional raffle that compensates participants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RaffleConfig {
    pub enabled: bool,
    pub tickets_per_entry: u32,
}

impl Default for RaffleConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            tickets_per_entry: 3,
        }
    }
}

/// One section of the consent form.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsentSection {
    pub heading: String,
    /// Paragraphs are separated by blank lines.
    pub body: String,
}

/// One seven-point statement of the questionnaire.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurveyItem {
    /// A short machine name of what the item asks about (for the codebook).
    pub topic: String,
    pub text: String,
}

/// The largest logo a study may show: it is on every page.
pub const LOGO_LIMIT: usize = 512 * 1024;

/// The content type of a logo file, by its extension.
pub fn logo_type(path: &std::path::Path) -> Option<&'static str> {
    let extension = path.extension()?.to_str()?.to_ascii_lowercase();
    Some(match extension.as_str() {
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "svg" => "image/svg+xml",
        "webp" => "image/webp",
        "gif" => "image/gif",
        _ => return None,
    })
}

/// The number of questionnaire items; the exports have `q1`..`q18`.
pub use shared::api::SURVEY_ITEMS;

/// The design of one study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StudyConfig {
    pub title: String,
    /// Empty: the catalogue's `study-description`, in the page's language.
    pub description: String,
    /// The languages participants may see, the default first (shipped
    /// ones: `crate::locale::SHIPPED`).
    pub languages: Vec<String>,
    /// Per language, the study's own text of any catalogue message (by id).
    pub texts: BTreeMap<String, BTreeMap<String, String>>,
    /// An image beside the study's name on every page (PNG, JPEG, SVG,
    /// WebP or GIF; at most [`LOGO_LIMIT`] bytes), read at start.
    pub logo: Option<PathBuf>,
    pub variant: Variant,
    /// The enabled conditions.
    pub conditions: Vec<Condition>,
    pub assignment: AssignmentPolicy,
    /// Seeds the assignment draws (reproducible assignment sequences, e.g.
    /// for a pilot or a test); `None` draws from the operating system.
    pub assignment_seed: Option<u64>,
    /// Completed participants (surveyed) needed.
    pub target: u32,
    /// Refuse new consents once `target` participants completed.
    pub close_at_target: bool,
    /// `[targets]`: a cap per condition (`quotas`); when every condition
    /// is full, consents are refused as when the study is complete.
    pub targets: Targets,
    pub timing: Timing,
    /// Whether a reward may name an object.
    pub object_rewards: bool,
    pub raffle: RaffleConfig,
    /// Who to contact about the study (shown in the consent form); empty:
    /// the catalogue's `study-contact`.
    pub contact: String,
    /// Empty: the catalogue's consent form, in the page's language.
    pub consent: Vec<ConsentSection>,
    /// Exactly [`SURVEY_ITEMS`] statements.
    pub survey: Vec<SurveyItem>,
    /// `[questionnaire]`: the researcher's own questionnaire in place of
    /// `survey` and the comment ([`StudyConfig::questionnaire`]).
    pub questionnaire: Option<Questionnaire>,
    /// Where a participant goes after the questionnaire (and the raffle),
    /// instead of the thanks page or the platform's completion.
    pub external_questionnaire: Option<ExternalQuestionnaire>,
    /// A session not seen for this long, and not finished, is abandoned: it
    /// stops counting for the balance.
    pub abandoned_after_minutes: u32,
    /// A session seen within this many minutes is shown as active now.
    pub active_within_minutes: u32,
    /// A rehearsal accepts event times ahead of the server's clock, so that
    /// simulated participants can play faster than real time; its admin
    /// page, codebook and analysis say so. A real study never does.
    pub rehearsal: bool,
    /// Whether each batch is replayed with the session's own agent, so that
    /// every choice must be the agent's. Only a rehearsal may turn it off
    /// (to measure what it costs); a real study always verifies.
    pub verify_choices: bool,
    /// A pilot: every session it creates is marked `pilot` for good, and
    /// the analysis leaves pilot sessions out unless asked to include them.
    pub pilot: bool,
    pub limits: SessionLimits,
    /// How participants arrive (an anonymous link, or a platform that pays
    /// them) and where each is sent back to.
    pub recruitment: Recruitment,
    /// The code book of the researcher's annotations of sessions.
    pub annotations: AnnotationsConfig,
    /// `[bonus]`: how a completed participant's test score becomes a
    /// bonus (`participants.csv`, `bonuses.csv`); `None`: no bonus.
    pub bonus: Option<BonusRule>,
}

/// `[annotations]`: the codes a researcher may mark a session's moments with.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnnotationsConfig {
    pub codes: Vec<AnnotationCode>,
}

/// One code of the code book.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnnotationCode {
    pub code: String,
    #[serde(default)]
    pub description: String,
}

/// The longest code, in characters.
pub const CODE_LIMIT: usize = 60;

fn code(code: &str, description: &str) -> AnnotationCode {
    AnnotationCode {
        code: code.to_owned(),
        description: description.to_owned(),
    }
}

/// The source study's findings about how people teach, as codes.
impl Default for AnnotationsConfig {
    fn default() -> Self {
        Self {
            codes: vec![
                code(
                    "reward as guidance",
                    "A reward about an object, meant to point the agent to it rather than to judge its last action.",
                ),
                code(
                    "anticipatory reward",
                    "A reward for an action the agent has not yet taken.",
                ),
                code("positive bias", "Markedly more positive than negative messages."),
                code("fading reward", "Rewards stop as the agent improves."),
            ],
        }
    }
}

impl AnnotationsConfig {
    /// Each code not empty, at most [`CODE_LIMIT`] characters, without white
    /// space around it, and listed once.
    fn validate(&self) -> Result<(), String> {
        for (i, entry) in self.codes.iter().enumerate() {
            let c = &entry.code;
            if c.trim().is_empty() {
                return Err(format!("annotations.codes: code {} is empty", i + 1));
            }
            if c.trim() != c {
                return Err(format!(
                    "annotations.codes: code `{c}` begins or ends with white space"
                ));
            }
            if c.chars().count() > CODE_LIMIT {
                return Err(format!(
                    "annotations.codes: code `{c}` is longer than {CODE_LIMIT} characters"
                ));
            }
            if self.codes[..i].iter().any(|e| e.code == *c) {
                return Err(format!("annotations.codes: code `{c}` is listed twice"));
            }
        }
        Ok(())
    }

    /// The entry of `code`, if the code book has it.
    pub fn get(&self, code: &str) -> Option<&AnnotationCode> {
        self.codes.iter().find(|e| e.code == code)
    }
}

/// What one session may send. The defaults are far above what an honest
/// session produces (`docs/verification.md` gives the measured largest);
/// they bound what a script can make the server store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SessionLimits {
    /// Events a session stores at most.
    pub events_per_session: u32,
    /// Events in one batch at most.
    pub events_per_batch: u32,
    /// Bytes of one batch's body at most.
    pub batch_bytes: u32,
    /// Batches of one session at once, then one more every `batch_replenish_ms`.
    pub batch_burst: u32,
    pub batch_replenish_ms: u64,
    /// How far a session's latest `t_ms` may run ahead of the time the
    /// server's clock has seen pass since the session was created.
    pub clock_slack_ms: u64,
}

impl Default for SessionLimits {
    fn default() -> Self {
        Self {
            events_per_session: 200_000,
            events_per_batch: 2_000,
            batch_bytes: 512 * 1024,
            // 60 at once, then 10 a second: the game sends about one a second.
            batch_burst: 60,
            batch_replenish_ms: 100,
            clock_slack_ms: 10_000,
        }
    }
}

impl Default for StudyConfig {
    fn default() -> Self {
        Self {
            title: "Sophie's Kitchen".to_owned(),
            description: String::new(),
            languages: vec![Language::En.tag().to_owned()],
            texts: BTreeMap::new(),
            logo: None,
            variant: Variant::Online,
            conditions: Condition::ALL.to_vec(),
            assignment: AssignmentPolicy::Balanced,
            assignment_seed: None,
            target: 80,
            close_at_target: true,
            targets: Targets::default(),
            timing: Timing::default(),
            object_rewards: false,
            raffle: RaffleConfig::default(),
            contact: String::new(),
            consent: Vec::new(),
            survey: default_survey(),
            questionnaire: None,
            external_questionnaire: None,
            abandoned_after_minutes: 30,
            active_within_minutes: 5,
            rehearsal: false,
            verify_choices: true,
            pilot: false,
            limits: SessionLimits::default(),
            recruitment: Recruitment::Link,
            annotations: AnnotationsConfig::default(),
            bonus: None,
        }
    }
}

impl StudyConfig {
    /// Refuses a configuration that cannot run a study.
    /// The study's texts: the shipped catalogues of its `languages` with its `texts`.
    pub fn texts(&self) -> Result<Texts, TextsError> {
        Texts::new(&self.languages, &self.texts)
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |m: String| Err(ConfigError::Invalid(m));
        if self.conditions.is_empty() {
            return invalid("at least one condition must be enabled".into());
        }
        for (i, c) in self.conditions.iter().enumerate() {
            if self.conditions[..i].contains(c) {
                return invalid(format!("condition `{c}` is listed twice"));
            }
        }
        if self.target == 0 {
            return invalid("target must be at least 1".into());
        }
        self.targets
            .validate(&self.conditions)
            .map_err(ConfigError::Invalid)?;
        if self.survey.len() != SURVEY_ITEMS {
            return invalid(format!(
                "the survey has {} items; it must have exactly {SURVEY_ITEMS}",
                self.survey.len()
            ));
        }
        if let Err(e) = self.texts() {
            return invalid(e.to_string());
        }
        if let Some(logo) = &self.logo
            && logo_type(logo).is_none()
        {
            return invalid(format!(
                "logo {}: not an image this server sends (.png, .jpg, .jpeg, .svg, .webp, .gif)",
                logo.display()
            ));
        }
        if let Some(questionnaire) = &self.questionnaire {
            if self.survey != default_survey() {
                return invalid(
                    "give either [[survey]] (the 18 statements) or [questionnaire], not both".into(),
                );
            }
            questionnaire.validate().map_err(ConfigError::Invalid)?;
        }
        if self.raffle.enabled && self.raffle.tickets_per_entry == 0 {
            return invalid("raffle.tickets_per_entry must be at least 1".into());
        }
        let t = self.timing;
        if [t.action_ms, t.reward_window_ms, t.batch_interval_ms].contains(&0) {
            return invalid(
                "timing.action_ms, reward_window_ms and batch_interval_ms must be positive".into(),
            );
        }
        if self.abandoned_after_minutes == 0 {
            return invalid("abandoned_after_minutes must be at least 1".into());
        }
        self.recruitment.validate().map_err(ConfigError::Invalid)?;
        self.annotations.validate().map_err(ConfigError::Invalid)?;
        if !self.verify_choices && !self.rehearsal {
            return invalid("verify_choices = false is only for a rehearsal (rehearsal = true)".into());
        }
        let l = self.limits;
        if [
            l.events_per_session,
            l.events_per_batch,
            l.batch_bytes,
            l.batch_burst,
        ]
        .contains(&0)
            || l.batch_replenish_ms == 0
        {
            return invalid(
                "limits.events_per_session, events_per_batch, batch_bytes, batch_burst and batch_replenish_ms must be at least 1"
                    .into(),
            );
        }
        Ok(())
    }

    /// Who arrives with these parameters (a study URL's query, a consent
    /// form's fields). A rehearsal of a platform's study also takes
    /// participants with none of the platform's ids (`sophie simulate
    /// --into`'s bots, a researcher trying the flow), as anonymous ones.
    pub fn arrival<'a>(&self, get: impl Fn(&str) -> Option<&'a str>) -> Result<Arrival, ArrivalError> {
        let none_given = self
            .recruitment
            .parameter_names()
            .iter()
            .all(|name| get(name).is_none());
        if self.rehearsal && none_given {
            return Ok(Arrival::Anonymous);
        }
        self.recruitment.arrival(get)
    }

    /// The questionnaire participants answer: the study file's
    /// `[questionnaire]`, or the source's 18 statements and the comment.
    pub fn questionnaire(&self) -> std::borrow::Cow<'_, Questionnaire> {
        match &self.questionnaire {
            Some(q) => std::borrow::Cow::Borrowed(q),
            None => std::borrow::Cow::Owned(Questionnaire::default_of(
                self.survey.iter().map(|item| item.text.as_str()),
            )),
        }
    }

    /// What the game of a session with this seed runs on (`data-config` and
    /// the `config` of the API).
    pub fn session_config(&self, seed: u64) -> SessionConfig {
        let t = self.timing;
        SessionConfig {
            seed,
            action_ms: t.action_ms,
            reward_window_ms: t.reward_window_ms,
            guidance_wait_ms: t.guidance_wait_ms,
            gaze_ms_per_object: t.gaze_ms_per_object,
            object_rewards: self.object_rewards,
            batch_interval_ms: t.batch_interval_ms,
        }
    }
}
