//! Every participant-facing word, in the participant's language.
//!
//! The catalogues are Fluent files, one folder per language
//! (`server/locales/<language>/*.ftl`), compiled into the binary. A study
//! offers some of the shipped languages (`languages` in the study file, the
//! first is its default) and may override any message per language
//! (`[texts.<language>]`): [`Texts`] is the catalogue with the study's
//! overrides, built and checked once at start.
//!
//! While a request is handled, its language (negotiated by
//! `http::language` from `?lang=`, the `sophie_lang` cookie and
//! `Accept-Language`) and the study's texts are a task local, like the path
//! prefix, so that the templates' `t(...)`, the error pages and [`tr`] need
//! no state passed down. Outside a request (tests, the command line) the
//! shipped catalogue's default language is used.

mod catalogue;
mod consent;

use std::collections::BTreeMap;
use std::sync::{Arc, LazyLock};

pub use catalogue::{Arg, Language, MessageError, SHIPPED};
use catalogue::{Bundle, Catalogue};
pub use consent::ConsentText;

/// A study's texts: the shipped catalogue for the languages it offers, with
/// its overrides.
#[derive(Debug)]
pub struct Texts {
    /// The offered languages, the default first; never empty.
    offered: Vec<Language>,
    bundles: BTreeMap<Language, Bundle>,
}

/// Why a study's languages or texts are refused.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum TextsError {
    #[error("`languages` is empty: name at least one of {}", shipped_list())]
    NoLanguage,
    #[error("`languages` names {0:?} twice")]
    Repeated(String),
    #[error("`{0}` is not a shipped language (shipped: {list})", list = shipped_list())]
    NotShipped(String),
    #[error("`[texts.{0}]`: {0} is not one of the study's `languages`")]
    NotOffered(String),
    #[error("`[texts.{language}]` `{id}`: {error}")]
    Message {
        language: String,
        id: String,
        error: MessageError,
    },
}

fn shipped_list() -> String {
    SHIPPED.iter().map(|l| l.tag()).collect::<Vec<_>>().join(", ")
}

impl Texts {
    /// The study's texts: `offered` languages (tags such as `"de"`) and
    /// `overrides` (language → message id → Fluent text).
    pub fn new(
        offered: &[String],
        overrides: &BTreeMap<String, BTreeMap<String, String>>,
    ) -> Result<Texts, TextsError> {
        let catalogue = Catalogue::shipped();
        let mut languages = Vec::new();
        for tag in offered {
            let language = Language::shipped(tag).ok_or_else(|| TextsError::NotShipped(tag.clone()))?;
            if languages.contains(&language) {
                return Err(TextsError::Repeated(tag.clone()));
            }
            languages.push(language);
        }
        if languages.is_empty() {
            return Err(TextsError::NoLanguage);
        }
        let mut bundles = BTreeMap::new();
        for &language in &languages {
            let mut bundle = catalogue.bundle(language);
            if let Some(texts) = overrides.get(language.tag()) {
                for (id, text) in texts {
                    bundle
                        .override_message(id, text)
                        .map_err(|error| TextsError::Message {
                            language: language.tag().to_owned(),
                            id: id.clone(),
                            error,
                        })?;
                }
            }
            bundles.insert(language, bundle);
        }
        if let Some(tag) = overrides
            .keys()
            .find(|tag| !languages.iter().any(|l| l.tag() == tag.as_str()))
        {
            return Err(TextsError::NotOffered(tag.clone()));
        }
        Ok(Texts {
            offered: languages,
            bundles,
        })
    }

    /// The shipped texts in every shipped language, default English.
    pub fn shipped() -> Arc<Texts> {
        static SHIPPED_TEXTS: LazyLock<Arc<Texts>> = LazyLock::new(|| {
            let tags: Vec<String> = SHIPPED.iter().map(|l| l.tag().to_owned()).collect();
            Arc::new(Texts::new(&tags, &BTreeMap::new()).expect("the shipped catalogues are complete"))
        });
        SHIPPED_TEXTS.clone()
    }

    /// The study's default language.
    pub fn default_language(&self) -> Language {
        self.offered[0]
    }

    pub fn offered(&self) -> &[Language] {
        &self.offered
    }

    /// `tag` if the study offers it (`"de"`, `"de-AT"` → `de`).
    pub fn offered_language(&self, tag: &str) -> Option<Language> {
        let language = Language::shipped(tag)?;
        self.offered.contains(&language).then_some(language)
    }

    /// The best offered language for an `Accept-Language` header.
    pub fn for_accept_language(&self, header: &str) -> Option<Language> {
        catalogue::best_match(header, &self.offered)
    }

    /// The message `id` in `language` with `args`; a missing message is
    /// its id (and logged), never a failed page.
    pub fn message(&self, language: Language, id: &str, args: &[Arg<'_>]) -> String {
        let bundle = &self.bundles[&language];
        bundle.format(id, args).unwrap_or_else(|| {
            tracing::warn!(language = language.tag(), id, "no such message in the catalogue");
            id.to_owned()
        })
    }

    /// The default consent form; `items` is the number of questionnaire items.
    pub fn default_consent(&self, language: Language, items: usize) -> Vec<ConsentText> {
        consent::default_consent(&self.bundles[&language], items)
    }

    /// The game's strings for `language`: every message whose id starts
    /// with `game-`, a `{ $name }` written `{name}` for the client to fill.
    pub fn game_strings(&self, language: Language) -> serde_json::Map<String, serde_json::Value> {
        self.bundles[&language].game_strings()
    }
}

/// The language and texts of the page being made.
#[derive(Debug, Clone)]
pub struct PageLanguage {
    pub texts: Arc<Texts>,
    pub language: Language,
}

tokio::task_local! {
    static CURRENT: PageLanguage;
}

/// Runs `future` with `page` as the current language (see the module doc).
pub async fn scope<F: std::future::Future>(page: PageLanguage, future: F) -> F::Output {
    CURRENT.scope(page, future).await
}

/// The current page's language and texts: the shipped default outside a request.
pub fn current() -> PageLanguage {
    CURRENT.try_with(Clone::clone).unwrap_or_else(|_| {
        let texts = Texts::shipped();
        PageLanguage {
            language: texts.default_language(),
            texts,
        }
    })
}

/// The message `id` in the current page's language.
pub fn tr(id: &str) -> String {
    tr_with(id, &[])
}

/// The message `id` with `args` in the current page's language.
pub fn tr_with(id: &str, args: &[Arg<'_>]) -> String {
    let page = current();
    page.texts.message(page.language, id, args)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overrides(language: &str, id: &str, text: &str) -> BTreeMap<String, BTreeMap<String, String>> {
        BTreeMap::from([(
            language.to_owned(),
            BTreeMap::from([(id.to_owned(), text.to_owned())]),
        )])
    }

    #[test]
    fn a_study_offers_shipped_languages_its_first_the_default() {
        let texts = Texts::new(&["de".into(), "en".into()], &BTreeMap::new()).unwrap();
        assert_eq!(texts.default_language().tag(), "de");
        assert_eq!(texts.offered_language("en-GB").map(Language::tag), Some("en"));
        assert_eq!(texts.offered_language("fr"), None);
        assert_eq!(
            Texts::new(&["fr".into()], &BTreeMap::new()).unwrap_err(),
            TextsError::NotShipped("fr".into())
        );
        assert_eq!(
            Texts::new(&[], &BTreeMap::new()).unwrap_err(),
            TextsError::NoLanguage
        );
        assert_eq!(
            Texts::new(&["en".into(), "en".into()], &BTreeMap::new()).unwrap_err(),
            TextsError::Repeated("en".into())
        );
    }

    #[test]
    fn accept_language_picks_the_best_offered_language() {
        let texts = Texts::new(&["en".into(), "de".into()], &BTreeMap::new()).unwrap();
        let best = |h: &str| texts.for_accept_language(h).map(Language::tag);
        assert_eq!(best("de-DE,de;q=0.9,en;q=0.8"), Some("de"));
        assert_eq!(best("fr-FR, en;q=0.5"), Some("en"));
        assert_eq!(best("fr"), None);
        assert_eq!(best(""), None);
    }

    #[test]
    fn a_study_may_override_any_message_in_a_language_it_offers() {
        let texts = Texts::new(
            &["en".into(), "de".into()],
            &overrides("de", "consent-agree", "Ja, ich mache mit"),
        )
        .unwrap();
        let de = texts.offered_language("de").unwrap();
        let en = texts.offered_language("en").unwrap();
        assert_eq!(texts.message(de, "consent-agree", &[]), "Ja, ich mache mit");
        assert_eq!(texts.message(en, "consent-agree", &[]), "I agree");
    }

    #[test]
    fn an_override_of_no_message_or_a_language_not_offered_or_bad_fluent_is_refused() {
        let offered = ["en".to_owned()];
        assert!(matches!(
            Texts::new(&offered, &overrides("en", "no-such-message", "x")),
            Err(TextsError::Message {
                error: MessageError::Unknown,
                ..
            })
        ));
        assert_eq!(
            Texts::new(&offered, &overrides("de", "consent-agree", "Ja")).unwrap_err(),
            TextsError::NotOffered("de".into())
        );
        assert!(matches!(
            Texts::new(&offered, &overrides("en", "consent-agree", "{ $unclosed")),
            Err(TextsError::Message {
                error: MessageError::Syntax(_),
                ..
            })
        ));
    }

    #[test]
    fn a_message_takes_its_arguments_and_a_missing_one_is_its_id() {
        let texts = Texts::shipped();
        let en = texts.default_language();
        assert_eq!(
            texts.message(
                en,
                "intro-progress",
                &[("completed", 3.into()), ("target", 40.into())]
            ),
            "3 of 40 participants have completed the study so far."
        );
        assert_eq!(texts.message(en, "no-such-message", &[]), "no-such-message");
    }

    #[tokio::test]
    async fn tr_speaks_the_language_of_the_request_it_runs_in() {
        let texts = Texts::shipped();
        let de = texts.offered_language("de").unwrap();
        assert_eq!(tr("consent-agree"), "I agree");
        let page = PageLanguage {
            texts: texts.clone(),
            language: de,
        };
        assert_eq!(scope(page, async { tr("consent-agree") }).await, "Ich stimme zu");
    }
}
