//! How participants arrive and where they go back to: the study file's
//! `[recruitment]`. An anonymous link (the default), or a participant
//! platform that pays them: Prolific, Amazon Mechanical Turk (an
//! ExternalQuestion HIT), or any other pool (SONA, a class, a mailing list)
//! that puts a label in the link and takes participants back through a
//! URL of its own.
//!
//! A platform's ids arrive in the study URL's query, travel through the
//! introduction and the consent form under the platform's own names, and
//! are checked here: [`Recruitment::arrival`] turns them into a
//! [`Recruit`] or says exactly what is wrong. [`Recruitment::exit`] says
//! where a participant goes at each [`Outcome`].

use serde::{Deserialize, Serialize};

/// Prolific's query parameters (the names Prolific fills in).
pub const PROLIFIC_PID: &str = "PROLIFIC_PID";
pub const PROLIFIC_STUDY_ID: &str = "STUDY_ID";
pub const PROLIFIC_SESSION_ID: &str = "SESSION_ID";
/// Where Prolific takes a participant back, with `?cc=CODE`.
pub const PROLIFIC_COMPLETE: &str = "https://app.prolific.com/submissions/complete";

/// MTurk's ExternalQuestion parameters.
pub const MTURK_ASSIGNMENT_ID: &str = "assignmentId";
pub const MTURK_HIT_ID: &str = "hitId";
pub const MTURK_WORKER_ID: &str = "workerId";
pub const MTURK_SUBMIT_TO: &str = "turkSubmitTo";
/// The `assignmentId` of a HIT that a worker previews and has not accepted.
pub const MTURK_PREVIEW: &str = "ASSIGNMENT_ID_NOT_AVAILABLE";
/// The path under `turkSubmitTo` that takes an assignment's answer.
pub const MTURK_SUBMIT_PATH: &str = "/mturk/externalSubmit";
/// MTurk's production and sandbox sites, the `turkSubmitTo` a study accepts
/// unless its file names others.
pub const MTURK_SITES: [&str; 2] = ["https://www.mturk.com", "https://workersandbox.mturk.com"];

/// Another pool's parameter.
pub const POOL_PARTICIPANT: &str = "participant";

/// Ids are at most this long (Prolific's are 24, MTurk's about 30).
const ID_MAX: usize = 64;

/// How participants arrive: `platform = "link" | "prolific" | "mturk" | "pool"`
/// and the platform's settings beside it.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(tag = "platform", rename_all = "lowercase", deny_unknown_fields)]
pub enum Recruitment {
    /// An anonymous link: no ids, one play per browser (the raffle, if any,
    /// compensates).
    #[default]
    Link,
    Prolific(ProlificSettings),
    Mturk(MturkSettings),
    Pool(PoolSettings),
}

/// A Prolific study.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProlificSettings {
    pub codes: CompletionCodes,
}

/// An MTurk HIT (ExternalQuestion).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MturkSettings {
    pub codes: CompletionCodes,
    /// The sites whose `turkSubmitTo` the study accepts (an answer is posted
    /// there, so no other).
    #[serde(default = "mturk_sites")]
    pub submit_to: Vec<String>,
}

fn mturk_sites() -> Vec<String> {
    MTURK_SITES.map(str::to_owned).to_vec()
}

/// Any other pool: a label in the link, a URL to go back to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoolSettings {
    /// What participants call the pool ("the SONA system", "the class page").
    #[serde(default = "pool_name")]
    pub name: String,
    /// Where a participant goes at the end: `{label}` and `{code}` are
    /// replaced (URL-encoded), e.g.
    /// `https://uni.sona-systems.com/webstudy_credit.aspx?survey_code={label}&code={code}`.
    pub redirect: String,
    pub codes: CompletionCodes,
}

fn pool_name() -> String {
    "the study pool".to_owned()
}

/// The platform's codes, one per outcome. `completed` is required; an
/// outcome without a code shows a page that says to go back to the
/// platform instead of sending the participant there.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompletionCodes {
    pub completed: String,
    pub no_consent: Option<String>,
    pub withdrew: Option<String>,
    pub already_took_part: Option<String>,
    pub unsupported_browser: Option<String>,
}

impl CompletionCodes {
    pub fn of(&self, outcome: Outcome) -> Option<&str> {
        match outcome {
            Outcome::Completed => Some(&self.completed),
            Outcome::NoConsent => self.no_consent.as_deref(),
            Outcome::Withdrew => self.withdrew.as_deref(),
            Outcome::AlreadyTookPart => self.already_took_part.as_deref(),
            Outcome::UnsupportedBrowser => self.unsupported_browser.as_deref(),
        }
    }

    fn validate(&self) -> Result<(), String> {
        let named = [
            ("completed", Some(&self.completed)),
            ("no_consent", self.no_consent.as_ref()),
            ("withdrew", self.withdrew.as_ref()),
            ("already_took_part", self.already_took_part.as_ref()),
            ("unsupported_browser", self.unsupported_browser.as_ref()),
        ];
        for (name, code) in named {
            if let Some(code) = code
                && !plain_id(code, ID_MAX)
            {
                return Err(format!(
                    "recruitment.codes.{name} `{code}` must be 1 to {ID_MAX} letters, digits, `-` or `_`"
                ));
            }
        }
        Ok(())
    }
}

/// How a participant's part ended, as the platform is told.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The survey is answered (and the raffle, if any, offered).
    Completed,
    /// "No thanks" on the consent form.
    NoConsent,
    /// The participant withdrew: the session is deleted.
    Withdrew,
    /// The platform's participant has played before.
    AlreadyTookPart,
    /// The browser cannot run the game (no WebAssembly or canvas).
    UnsupportedBrowser,
}

impl Outcome {
    pub const ALL: [Outcome; 5] = [
        Outcome::Completed,
        Outcome::NoConsent,
        Outcome::Withdrew,
        Outcome::AlreadyTookPart,
        Outcome::UnsupportedBrowser,
    ];

    /// The name of the outcome in the study file's `codes` and in logs.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::NoConsent => "no_consent",
            Outcome::Withdrew => "withdrew",
            Outcome::AlreadyTookPart => "already_took_part",
            Outcome::UnsupportedBrowser => "unsupported_browser",
        }
    }
}

/// A platform's participant, with the ids the platform gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Recruit {
    Prolific {
        participant: String,
        study: String,
        session: String,
    },
    Mturk {
        worker: String,
        assignment: String,
        hit: String,
        /// The `turkSubmitTo` origin, one of the study's accepted sites.
        submit_to: String,
    },
    Pool {
        label: String,
    },
}

impl Recruit {
    /// The platform's name, as stored and exported.
    pub fn platform(&self) -> &'static str {
        match self {
            Recruit::Prolific { .. } => "prolific",
            Recruit::Mturk { .. } => "mturk",
            Recruit::Pool { .. } => "pool",
        }
    }

    /// The id that one play is counted by.
    pub fn participant(&self) -> &str {
        match self {
            Recruit::Prolific { participant, .. } => participant,
            Recruit::Mturk { worker, .. } => worker,
            Recruit::Pool { label } => label,
        }
    }

    /// The platform's study (Prolific's `STUDY_ID`, MTurk's `hitId`).
    pub fn study(&self) -> Option<&str> {
        match self {
            Recruit::Prolific { study, .. } => Some(study),
            Recruit::Mturk { hit, .. } => Some(hit),
            Recruit::Pool { .. } => None,
        }
    }

    /// The platform's record of this attempt (Prolific's `SESSION_ID`,
    /// MTurk's `assignmentId`).
    pub fn attempt(&self) -> Option<&str> {
        match self {
            Recruit::Prolific { session, .. } => Some(session),
            Recruit::Mturk { assignment, .. } => Some(assignment),
            Recruit::Pool { .. } => None,
        }
    }

    /// Where MTurk takes the answer (its origin).
    pub fn submit_to(&self) -> Option<&str> {
        match self {
            Recruit::Mturk { submit_to, .. } => Some(submit_to),
            _ => None,
        }
    }

    /// The ids under the platform's own names, to carry them from page to
    /// page (a link's query, a form's hidden fields).
    pub fn parameters(&self) -> Vec<(&'static str, &str)> {
        match self {
            Recruit::Prolific {
                participant,
                study,
                session,
            } => vec![
                (PROLIFIC_PID, participant),
                (PROLIFIC_STUDY_ID, study),
                (PROLIFIC_SESSION_ID, session),
            ],
            Recruit::Mturk {
                worker,
                assignment,
                hit,
                submit_to,
            } => vec![
                (MTURK_ASSIGNMENT_ID, assignment),
                (MTURK_HIT_ID, hit),
                (MTURK_WORKER_ID, worker),
                (MTURK_SUBMIT_TO, submit_to),
            ],
            Recruit::Pool { label } => vec![(POOL_PARTICIPANT, label)],
        }
    }

    /// The ids as a URL query (`a=1&b=2`, encoded).
    pub fn query(&self) -> String {
        serde_urlencoded::to_string(self.parameters()).expect("pairs of strings encode")
    }

    /// Rebuilds a recruit from what the store kept.
    pub fn from_stored(
        platform: &str,
        participant: String,
        study: Option<String>,
        attempt: Option<String>,
        submit_to: Option<String>,
    ) -> Option<Recruit> {
        Some(match platform {
            "prolific" => Recruit::Prolific {
                participant,
                study: study?,
                session: attempt?,
            },
            "mturk" => Recruit::Mturk {
                worker: participant,
                assignment: attempt?,
                hit: study?,
                submit_to: submit_to?,
            },
            "pool" => Recruit::Pool { label: participant },
            _ => return None,
        })
    }
}

/// Who arrived at the study URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Arrival {
    /// The study recruits by an anonymous link.
    Anonymous,
    /// An MTurk worker previewing the HIT: the introduction, no session.
    Preview,
    Recruit(Recruit),
}

/// What is wrong with a study URL's ids.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArrivalError {
    #[error("the link is missing {}: open the study from {platform}, which adds them", names.join(", "))]
    Missing {
        platform: &'static str,
        names: Vec<&'static str>,
    },
    #[error("`{name}` is not a valid {platform} id: {why}")]
    Malformed {
        platform: &'static str,
        name: &'static str,
        why: String,
    },
}

/// Where a participant goes at an outcome.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exit {
    /// Back to the platform, with a code (a redirect).
    Redirect(String),
    /// MTurk: a form that the page posts to the worker's `turkSubmitTo`.
    MturkSubmit {
        action: String,
        assignment_id: String,
        code: String,
    },
    /// No code for this outcome: a page that says to go back to the platform.
    ReturnBy,
}

impl Recruitment {
    /// The platform's name (`link` for an anonymous link).
    pub fn name(&self) -> &'static str {
        match self {
            Recruitment::Link => "link",
            Recruitment::Prolific(_) => "prolific",
            Recruitment::Mturk(_) => "mturk",
            Recruitment::Pool(_) => "pool",
        }
    }

    /// What participants call the platform.
    pub fn display_name(&self) -> &str {
        match self {
            Recruitment::Link => "the study's link",
            Recruitment::Prolific(_) => "Prolific",
            Recruitment::Mturk(_) => "Amazon Mechanical Turk",
            Recruitment::Pool(pool) => &pool.name,
        }
    }

    /// The link that participants open, as the platform wants it pasted:
    /// `base` is the server's public address (no trailing slash).
    pub fn study_url(&self, base: &str) -> String {
        match self {
            Recruitment::Link | Recruitment::Mturk(_) => format!("{base}/"),
            Recruitment::Prolific(_) => format!(
                "{base}/?{PROLIFIC_PID}={{{{%PROLIFIC_PID%}}}}&{PROLIFIC_STUDY_ID}={{{{%STUDY_ID%}}}}\
                 &{PROLIFIC_SESSION_ID}={{{{%SESSION_ID%}}}}"
            ),
            Recruitment::Pool(_) => format!("{base}/?{POOL_PARTICIPANT}=LABEL"),
        }
    }

    /// The platform's codes, one per outcome (`None`: the study has none).
    pub fn codes(&self) -> Option<&CompletionCodes> {
        match self {
            Recruitment::Link => None,
            Recruitment::Prolific(p) => Some(&p.codes),
            Recruitment::Mturk(m) => Some(&m.codes),
            Recruitment::Pool(p) => Some(&p.codes),
        }
    }

    /// Whether participants come with a platform's ids.
    pub fn is_platform(&self) -> bool {
        !matches!(self, Recruitment::Link)
    }

    /// Refuses settings that cannot recruit.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(codes) = self.codes() {
            codes.validate()?;
        }
        match self {
            Recruitment::Mturk(m) => {
                if m.submit_to.is_empty() {
                    return Err("recruitment.submit_to must name at least one site".into());
                }
                for site in &m.submit_to {
                    origin_of(site).map_err(|why| format!("recruitment.submit_to `{site}`: {why}"))?;
                }
            }
            Recruitment::Pool(p) => {
                if !p.redirect.contains("{code}") {
                    return Err("recruitment.redirect must contain `{code}`".into());
                }
                origin_of(&p.redirect).map_err(|why| format!("recruitment.redirect: {why}"))?;
            }
            Recruitment::Link | Recruitment::Prolific(_) => {}
        }
        Ok(())
    }

    /// The origins that the participant's forms may lead to (the
    /// Content-Security-Policy's `form-action`): a form's redirect to the
    /// platform counts as the form's target.
    pub fn form_targets(&self) -> Vec<String> {
        match self {
            Recruitment::Link => vec![],
            Recruitment::Prolific(_) => vec![origin_of(PROLIFIC_COMPLETE).expect("a valid URL")],
            Recruitment::Mturk(m) => m.submit_to.iter().filter_map(|s| origin_of(s).ok()).collect(),
            Recruitment::Pool(p) => origin_of(&p.redirect).into_iter().collect(),
        }
    }

    /// The names of the platform's parameters in a study URL.
    pub fn parameter_names(&self) -> &'static [&'static str] {
        match self {
            Recruitment::Link => &[],
            Recruitment::Prolific(_) => &[PROLIFIC_PID, PROLIFIC_STUDY_ID, PROLIFIC_SESSION_ID],
            Recruitment::Mturk(_) => &[
                MTURK_ASSIGNMENT_ID,
                MTURK_HIT_ID,
                MTURK_WORKER_ID,
                MTURK_SUBMIT_TO,
            ],
            Recruitment::Pool(_) => &[POOL_PARTICIPANT],
        }
    }

    /// Reads a study URL's (or a form's) ids. `get` gives a parameter by name.
    pub fn arrival<'a>(&self, get: impl Fn(&str) -> Option<&'a str>) -> Result<Arrival, ArrivalError> {
        let platform = self.label();
        let missing = |names: &[&'static str]| ArrivalError::Missing {
            platform,
            names: names.iter().copied().filter(|n| blank(get(n))).collect(),
        };
        let malformed = |name: &'static str, why: String| ArrivalError::Malformed { platform, name, why };
        match self {
            Recruitment::Link => Ok(Arrival::Anonymous),
            Recruitment::Prolific(_) => {
                let names = [PROLIFIC_PID, PROLIFIC_STUDY_ID, PROLIFIC_SESSION_ID];
                if names.iter().any(|n| blank(get(n))) {
                    return Err(missing(&names));
                }
                let read = |name: &'static str| {
                    let value = get(name).unwrap_or_default().trim();
                    prolific_id(value).map_err(|why| malformed(name, why))
                };
                Ok(Arrival::Recruit(Recruit::Prolific {
                    participant: read(PROLIFIC_PID)?,
                    study: read(PROLIFIC_STUDY_ID)?,
                    session: read(PROLIFIC_SESSION_ID)?,
                }))
            }
            Recruitment::Mturk(settings) => {
                if get(MTURK_ASSIGNMENT_ID).map(str::trim) == Some(MTURK_PREVIEW) {
                    return Ok(Arrival::Preview);
                }
                let names = [
                    MTURK_ASSIGNMENT_ID,
                    MTURK_HIT_ID,
                    MTURK_WORKER_ID,
                    MTURK_SUBMIT_TO,
                ];
                if names.iter().any(|n| blank(get(n))) {
                    return Err(missing(&names));
                }
                let read = |name: &'static str| {
                    let value = get(name).unwrap_or_default().trim();
                    mturk_id(value).map_err(|why| malformed(name, why))
                };
                let submit_to = get(MTURK_SUBMIT_TO).unwrap_or_default().trim();
                let origin = origin_of(submit_to).map_err(|why| malformed(MTURK_SUBMIT_TO, why))?;
                if !settings
                    .submit_to
                    .iter()
                    .any(|site| origin_of(site).as_deref() == Ok(origin.as_str()))
                {
                    return Err(malformed(
                        MTURK_SUBMIT_TO,
                        format!("{origin} is not one of the sites this study accepts"),
                    ));
                }
                Ok(Arrival::Recruit(Recruit::Mturk {
                    assignment: read(MTURK_ASSIGNMENT_ID)?,
                    hit: read(MTURK_HIT_ID)?,
                    worker: read(MTURK_WORKER_ID)?,
                    submit_to: origin,
                }))
            }
            Recruitment::Pool(_) => {
                let Some(label) = get(POOL_PARTICIPANT).map(str::trim).filter(|l| !l.is_empty()) else {
                    return Err(missing(&[POOL_PARTICIPANT]));
                };
                if !label
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
                    || label.len() > ID_MAX
                {
                    return Err(malformed(
                        POOL_PARTICIPANT,
                        format!("1 to {ID_MAX} letters, digits, `-`, `_` or `.`"),
                    ));
                }
                Ok(Arrival::Recruit(Recruit::Pool {
                    label: label.to_owned(),
                }))
            }
        }
    }

    /// Where `recruit` goes at `outcome`.
    pub fn exit(&self, recruit: &Recruit, outcome: Outcome) -> Exit {
        let Some(code) = self.codes().and_then(|codes| codes.of(outcome)) else {
            return Exit::ReturnBy;
        };
        match (self, recruit) {
            (Recruitment::Prolific(_), _) => {
                Exit::Redirect(format!("{PROLIFIC_COMPLETE}?cc={}", encode(code)))
            }
            (
                Recruitment::Mturk(_),
                Recruit::Mturk {
                    assignment,
                    submit_to,
                    ..
                },
            ) if outcome == Outcome::Completed => Exit::MturkSubmit {
                action: format!("{submit_to}{MTURK_SUBMIT_PATH}"),
                assignment_id: assignment.clone(),
                code: code.to_owned(),
            },
            (Recruitment::Pool(pool), Recruit::Pool { label }) => Exit::Redirect(
                pool.redirect
                    .replace("{label}", &encode(label))
                    .replace("{code}", &encode(code)),
            ),
            _ => Exit::ReturnBy,
        }
    }

    /// The platform in the errors about its ids.
    fn label(&self) -> &'static str {
        match self {
            Recruitment::Link => "the study's link",
            Recruitment::Prolific(_) => "Prolific",
            Recruitment::Mturk(_) => "Amazon Mechanical Turk",
            Recruitment::Pool(_) => "the study pool",
        }
    }
}

fn blank(value: Option<&str>) -> bool {
    value.is_none_or(|v| v.trim().is_empty())
}

fn plain_id(text: &str, max: usize) -> bool {
    !text.is_empty()
        && text.len() <= max
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// Prolific's ids are 24 hexadecimal digits.
fn prolific_id(value: &str) -> Result<String, String> {
    if value.contains("{{%") || value.contains("%}}") {
        return Err(
            "it is Prolific's placeholder, not filled in: in Prolific, choose \"I'll use URL parameters\""
                .into(),
        );
    }
    if value.len() == 24 && value.chars().all(|c| c.is_ascii_hexdigit()) {
        Ok(value.to_ascii_lowercase())
    } else {
        Err("it must be 24 hexadecimal digits".into())
    }
}

/// MTurk's ids are capital letters and digits.
fn mturk_id(value: &str) -> Result<String, String> {
    if !value.is_empty()
        && value.len() <= ID_MAX
        && value
            .chars()
            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit())
    {
        Ok(value.to_owned())
    } else {
        Err(format!("it must be 1 to {ID_MAX} capital letters and digits"))
    }
}

/// `scheme://host[:port]` of an http(s) URL.
fn origin_of(text: &str) -> Result<String, String> {
    let url = url::Url::parse(text.trim()).map_err(|e| format!("not a URL ({e})"))?;
    if !matches!(url.scheme(), "https" | "http") {
        return Err("it must be an http or https URL".into());
    }
    if url.host_str().is_none() {
        return Err("it has no host".into());
    }
    Ok(url.origin().ascii_serialization())
}

fn encode(text: &str) -> String {
    url::form_urlencoded::byte_serialize(text.as_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const PID: &str = "5f1e2d3c4b5a69788796a5b4";
    const STUDY: &str = "60aabbccddeeff0011223344";
    const SESSION: &str = "61aabbccddeeff0011223355";

    fn prolific() -> Recruitment {
        Recruitment::Prolific(ProlificSettings {
            codes: CompletionCodes {
                completed: "C1DONE".into(),
                no_consent: Some("NOCONSENT".into()),
                withdrew: Some("WITHDREW".into()),
                already_took_part: None,
                unsupported_browser: Some("NOWASM".into()),
            },
        })
    }

    fn query<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<&'a str> {
        move |name| pairs.iter().find(|(n, _)| *n == name).map(|(_, v)| *v)
    }

    #[test]
    fn a_prolific_link_gives_its_three_ids() {
        let arrival = prolific()
            .arrival(query(&[
                (PROLIFIC_PID, PID),
                (PROLIFIC_STUDY_ID, STUDY),
                (PROLIFIC_SESSION_ID, SESSION),
            ]))
            .unwrap();
        let Arrival::Recruit(recruit) = arrival else {
            panic!("{arrival:?}")
        };
        assert_eq!(recruit.participant(), PID);
        assert_eq!(
            recruit.query(),
            format!("PROLIFIC_PID={PID}&STUDY_ID={STUDY}&SESSION_ID={SESSION}")
        );
    }

    #[test]
    fn a_prolific_link_without_ids_or_with_placeholders_is_refused_by_name() {
        let err = prolific().arrival(query(&[(PROLIFIC_PID, PID)])).unwrap_err();
        assert_eq!(
            err,
            ArrivalError::Missing {
                platform: "Prolific",
                names: vec![PROLIFIC_STUDY_ID, PROLIFIC_SESSION_ID]
            }
        );
        let err = prolific()
            .arrival(query(&[
                (PROLIFIC_PID, "{{%PROLIFIC_PID%}}"),
                (PROLIFIC_STUDY_ID, STUDY),
                (PROLIFIC_SESSION_ID, SESSION),
            ]))
            .unwrap_err();
        assert!(err.to_string().contains("placeholder"), "{err}");
        let err = prolific()
            .arrival(query(&[
                (PROLIFIC_PID, "abc"),
                (PROLIFIC_STUDY_ID, STUDY),
                (PROLIFIC_SESSION_ID, SESSION),
            ]))
            .unwrap_err();
        assert!(
            matches!(
                err,
                ArrivalError::Malformed {
                    name: PROLIFIC_PID,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn each_outcome_has_its_code_and_one_without_a_code_shows_a_page() {
        let recruit = Recruit::Prolific {
            participant: PID.into(),
            study: STUDY.into(),
            session: SESSION.into(),
        };
        let r = prolific();
        assert_eq!(
            r.exit(&recruit, Outcome::Completed),
            Exit::Redirect("https://app.prolific.com/submissions/complete?cc=C1DONE".into())
        );
        assert_eq!(
            r.exit(&recruit, Outcome::NoConsent),
            Exit::Redirect("https://app.prolific.com/submissions/complete?cc=NOCONSENT".into())
        );
        assert_eq!(r.exit(&recruit, Outcome::AlreadyTookPart), Exit::ReturnBy);
    }

    fn mturk() -> Recruitment {
        Recruitment::Mturk(MturkSettings {
            codes: CompletionCodes {
                completed: "DONE42".into(),
                no_consent: None,
                withdrew: None,
                already_took_part: None,
                unsupported_browser: None,
            },
            submit_to: mturk_sites(),
        })
    }

    #[test]
    fn an_mturk_preview_starts_nothing_and_an_accepted_hit_posts_to_its_site() {
        let r = mturk();
        assert_eq!(
            r.arrival(query(&[(MTURK_ASSIGNMENT_ID, MTURK_PREVIEW)])),
            Ok(Arrival::Preview)
        );
        let pairs = [
            (MTURK_ASSIGNMENT_ID, "3ASSIGN0001"),
            (MTURK_HIT_ID, "3HIT0001"),
            (MTURK_WORKER_ID, "A1WORKER"),
            (MTURK_SUBMIT_TO, "https://workersandbox.mturk.com"),
        ];
        let Ok(Arrival::Recruit(recruit)) = r.arrival(query(&pairs)) else {
            panic!()
        };
        assert_eq!(
            r.exit(&recruit, Outcome::Completed),
            Exit::MturkSubmit {
                action: "https://workersandbox.mturk.com/mturk/externalSubmit".into(),
                assignment_id: "3ASSIGN0001".into(),
                code: "DONE42".into()
            }
        );
        let elsewhere = [
            (MTURK_ASSIGNMENT_ID, "3ASSIGN0001"),
            (MTURK_HIT_ID, "3HIT0001"),
            (MTURK_WORKER_ID, "A1WORKER"),
            (MTURK_SUBMIT_TO, "https://evil.example"),
        ];
        let err = r.arrival(query(&elsewhere)).unwrap_err();
        assert!(err.to_string().contains("not one of the sites"), "{err}");
    }

    #[test]
    fn a_pool_fills_its_template_encoded() {
        let r = Recruitment::Pool(PoolSettings {
            name: "SONA".into(),
            redirect: "https://uni.example/credit?id={label}&code={code}".into(),
            codes: CompletionCodes {
                completed: "OK1".into(),
                no_consent: None,
                withdrew: None,
                already_took_part: None,
                unsupported_browser: None,
            },
        });
        r.validate().unwrap();
        let Ok(Arrival::Recruit(recruit)) = r.arrival(query(&[(POOL_PARTICIPANT, "s.1234")])) else {
            panic!()
        };
        assert_eq!(
            r.exit(&recruit, Outcome::Completed),
            Exit::Redirect("https://uni.example/credit?id=s.1234&code=OK1".into())
        );
        assert!(r.arrival(query(&[(POOL_PARTICIPANT, "a b")])).is_err());
        assert!(r.arrival(query(&[])).is_err());
    }

    #[test]
    fn the_prolific_study_url_has_prolific_s_placeholders() {
        assert_eq!(
            prolific().study_url("https://study.example.org/kitchen"),
            "https://study.example.org/kitchen/?PROLIFIC_PID={{%PROLIFIC_PID%}}&STUDY_ID={{%STUDY_ID%}}\
             &SESSION_ID={{%SESSION_ID%}}"
        );
    }

    #[test]
    fn the_study_file_names_the_platform() {
        #[derive(Deserialize)]
        struct File {
            recruitment: Recruitment,
        }
        let file: File = toml::from_str(
            "[recruitment]\nplatform = \"prolific\"\n[recruitment.codes]\ncompleted = \"C1\"\nno_consent = \"N1\"\n",
        )
        .unwrap();
        assert_eq!(file.recruitment.name(), "prolific");
        let unknown = toml::from_str::<File>("[recruitment]\nplatform = \"qualtrics\"\n");
        assert!(unknown.is_err());
        let typo = toml::from_str::<File>(
            "[recruitment]\nplatform = \"prolific\"\ncode = 1\n[recruitment.codes]\ncompleted = \"C1\"\n",
        );
        assert!(typo.is_err(), "an unknown key is refused");
    }
}
