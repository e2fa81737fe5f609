//! The shipped catalogues (`server/locales/<language>/*.ftl`, embedded) and
//! the Fluent bundle a study's texts are made of.

use std::collections::BTreeSet;
use std::sync::{Arc, LazyLock};

use fluent_bundle::concurrent::FluentBundle;
use fluent_bundle::{FluentArgs, FluentResource};
use fluent_syntax::ast::{Entry, Expression, InlineExpression, Pattern, PatternElement};
use rust_embed::RustEmbed;
use unic_langid::LanguageIdentifier;

/// A value for a message's `{ $name }`.
pub type Arg<'a> = (&'a str, fluent_bundle::FluentValue<'a>);

/// A shipped language. Adding one is a variant here and a complete folder
/// of catalogues (a test holds the two together).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Language {
    En,
    De,
}

/// Every shipped language; English is the default of the default study.
pub const SHIPPED: &[Language] = &[Language::En, Language::De];

impl Language {
    /// The language's tag, its folder name and the `language` column of the exports.
    pub fn tag(self) -> &'static str {
        match self {
            Language::En => "en",
            Language::De => "de",
        }
    }

    /// The language's name in itself, for a choice of languages.
    pub fn endonym(self) -> &'static str {
        match self {
            Language::En => "English",
            Language::De => "Deutsch",
        }
    }

    /// The shipped language of a tag: `"de"`, `"de-AT"` and `"DE"` are German.
    pub fn shipped(tag: &str) -> Option<Language> {
        let id: LanguageIdentifier = tag.trim().parse().ok()?;
        SHIPPED.iter().copied().find(|l| l.tag() == id.language.as_str())
    }

    fn identifier(self) -> LanguageIdentifier {
        self.tag()
            .parse()
            .expect("a shipped tag is a language identifier")
    }
}

impl std::fmt::Display for Language {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.tag())
    }
}

/// The best of `offered` for an `Accept-Language` header, by its weights.
pub(super) fn best_match(header: &str, offered: &[Language]) -> Option<Language> {
    let requested = fluent_langneg::accepted_languages::parse(header);
    let available: Vec<fluent_langneg::LanguageIdentifier> = offered
        .iter()
        .map(|l| l.tag().parse().expect("a shipped tag is a language identifier"))
        .collect();
    let best = fluent_langneg::negotiate_languages(
        &requested,
        &available,
        None,
        fluent_langneg::NegotiationStrategy::Filtering,
    );
    let best = best.first()?;
    offered
        .iter()
        .copied()
        .find(|l| l.tag() == best.language.as_str())
}

#[derive(RustEmbed)]
#[folder = "locales/"]
struct Embedded;

/// One catalogue file: its name and its messages.
type File = (String, Arc<FluentResource>);

/// The shipped catalogues, parsed once.
pub(super) struct Catalogue {
    /// Per language, its files' resources, in file-name order.
    resources: Vec<(Language, Vec<File>)>,
}

impl Catalogue {
    pub(super) fn shipped() -> &'static Catalogue {
        static CATALOGUE: LazyLock<Catalogue> = LazyLock::new(|| {
            let mut resources: Vec<(Language, Vec<File>)> =
                SHIPPED.iter().map(|&l| (l, Vec::new())).collect();
            let mut files: Vec<_> = Embedded::iter().collect();
            files.sort();
            for file in files {
                let (folder, name) = file
                    .split_once('/')
                    .expect("a catalogue is in a language's folder");
                let language = Language::shipped(folder)
                    .unwrap_or_else(|| panic!("server/locales/{folder}: not a shipped language"));
                let source = String::from_utf8(Embedded::get(&file).expect("listed").data.into_owned())
                    .unwrap_or_else(|_| panic!("server/locales/{file}: not UTF-8"));
                let resource = FluentResource::try_new(source)
                    .unwrap_or_else(|(_, errors)| panic!("server/locales/{file}: {errors:?}"));
                let slot = resources
                    .iter_mut()
                    .find(|(l, _)| *l == language)
                    .expect("shipped");
                slot.1.push((name.to_owned(), Arc::new(resource)));
            }
            Catalogue { resources }
        });
        &CATALOGUE
    }

    /// Each file of `language`: its name and its message ids.
    #[cfg(test)]
    pub(super) fn files(&self, language: Language) -> Vec<(&str, BTreeSet<&str>)> {
        self.of(language)
            .iter()
            .map(|(name, resource)| (name.as_str(), message_ids(resource).collect()))
            .collect()
    }

    fn of(&self, language: Language) -> &[File] {
        &self
            .resources
            .iter()
            .find(|(l, _)| *l == language)
            .expect("shipped")
            .1
    }

    pub(super) fn bundle(&self, language: Language) -> Bundle {
        let mut bundle = FluentBundle::new_concurrent(vec![language.identifier()]);
        // Plain text in HTML: no Unicode isolation marks around arguments.
        bundle.set_use_isolating(false);
        for (name, resource) in self.of(language) {
            bundle
                .add_resource(resource.clone())
                .unwrap_or_else(|e| panic!("server/locales/{language}/{name}: {e:?}"));
        }
        Bundle {
            bundle,
            ids: self
                .of(language)
                .iter()
                .flat_map(|(_, r)| message_ids(r))
                .map(str::to_owned)
                .collect(),
        }
    }
}

fn message_ids(resource: &FluentResource) -> impl Iterator<Item = &str> {
    resource.entries().filter_map(|entry| match entry {
        Entry::Message(message) => Some(message.id.name),
        _ => None,
    })
}

/// Why a study's text for a message is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MessageError {
    #[error("no such message in the catalogue (see docs/languages.md)")]
    Unknown,
    #[error("not a Fluent text: {0}")]
    Syntax(String),
}

/// One language's messages, the study's overrides included.
pub struct Bundle {
    bundle: FluentBundle<Arc<FluentResource>>,
    /// Every message id, shipped or overridden.
    ids: BTreeSet<String>,
}

impl std::fmt::Debug for Bundle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bundle")
            .field("messages", &self.ids.len())
            .finish()
    }
}

impl Bundle {
    /// Replaces the message `id` by `text` (Fluent: `{ $name }` for an argument).
    pub(super) fn override_message(&mut self, id: &str, text: &str) -> Result<(), MessageError> {
        if !self.bundle.has_message(id) {
            return Err(MessageError::Unknown);
        }
        // A Fluent message continues on indented lines.
        let body = text.trim().lines().collect::<Vec<_>>().join("\n    ");
        let resource = FluentResource::try_new(format!("{id} = {body}\n"))
            .map_err(|(_, errors)| MessageError::Syntax(format!("{errors:?}")))?;
        let ids: Vec<&str> = message_ids(&resource).collect();
        if ids != [id] {
            return Err(MessageError::Syntax(
                "the text must be one message's value".into(),
            ));
        }
        self.bundle.add_resource_overriding(Arc::new(resource));
        Ok(())
    }

    pub(super) fn format(&self, id: &str, args: &[Arg<'_>]) -> Option<String> {
        let pattern = self.bundle.get_message(id)?.value()?;
        let fluent_args = arguments(args);
        let mut errors = Vec::new();
        let text = self
            .bundle
            .format_pattern(pattern, Some(&fluent_args), &mut errors);
        if !errors.is_empty() {
            tracing::warn!(id, ?errors, "formatting a message");
        }
        Some(text.into_owned())
    }

    /// The message `id` and its attributes (`.p1`, `.p2`, ...) in order.
    pub(super) fn format_with_attributes(&self, id: &str, args: &[Arg<'_>]) -> Option<(String, Vec<String>)> {
        let message = self.bundle.get_message(id)?;
        let fluent_args = arguments(args);
        let mut errors = Vec::new();
        let value = self
            .bundle
            .format_pattern(message.value()?, Some(&fluent_args), &mut errors)
            .into_owned();
        let attributes = message
            .attributes()
            .map(|a| {
                self.bundle
                    .format_pattern(a.value(), Some(&fluent_args), &mut errors)
                    .into_owned()
            })
            .collect();
        if !errors.is_empty() {
            tracing::warn!(id, ?errors, "formatting a message");
        }
        Some((value, attributes))
    }

    pub(super) fn game_strings(&self) -> serde_json::Map<String, serde_json::Value> {
        self.ids
            .iter()
            .filter(|id| id.starts_with("game-"))
            .filter_map(|id| {
                let pattern = self.bundle.get_message(id)?.value()?;
                let names = variables(pattern);
                let placeholders: Vec<(String, String)> = names
                    .iter()
                    .map(|n| (n.to_string(), format!("{{{n}}}")))
                    .collect();
                let args: Vec<Arg<'_>> = placeholders
                    .iter()
                    .map(|(n, p)| (n.as_str(), p.as_str().into()))
                    .collect();
                Some((id.clone(), self.format(id, &args)?.into()))
            })
            .collect()
    }
}

fn arguments<'a>(args: &[Arg<'a>]) -> FluentArgs<'a> {
    let mut fluent_args = FluentArgs::with_capacity(args.len());
    for (name, value) in args {
        fluent_args.set(*name, value.clone());
    }
    fluent_args
}

/// The `$variables` a pattern names, selectors included.
pub(super) fn variables<'p>(pattern: &Pattern<&'p str>) -> BTreeSet<&'p str> {
    fn inline<'p>(expression: &InlineExpression<&'p str>, out: &mut BTreeSet<&'p str>) {
        match expression {
            InlineExpression::VariableReference { id } => {
                out.insert(id.name);
            }
            InlineExpression::Placeable { expression } => walk(expression, out),
            InlineExpression::FunctionReference { arguments, .. } => {
                for argument in &arguments.positional {
                    inline(argument, out);
                }
                for argument in &arguments.named {
                    inline(&argument.value, out);
                }
            }
            _ => {}
        }
    }
    fn walk<'p>(expression: &Expression<&'p str>, out: &mut BTreeSet<&'p str>) {
        match expression {
            Expression::Inline(e) => inline(e, out),
            Expression::Select { selector, variants } => {
                inline(selector, out);
                for variant in variants {
                    pattern_into(&variant.value, out);
                }
            }
        }
    }
    fn pattern_into<'p>(pattern: &Pattern<&'p str>, out: &mut BTreeSet<&'p str>) {
        for element in &pattern.elements {
            if let PatternElement::Placeable { expression } = element {
                walk(expression, out);
            }
        }
    }
    let mut out = BTreeSet::new();
    pattern_into(pattern, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shipped language has the files and the messages English has,
    /// and each message takes the same arguments.
    #[test]
    fn every_shipped_language_is_complete() {
        let catalogue = Catalogue::shipped();
        let english = catalogue.files(Language::En);
        assert!(!english.is_empty());
        for &language in &SHIPPED[1..] {
            let files = catalogue.files(language);
            let names =
                |f: &[(&str, BTreeSet<&str>)]| f.iter().map(|(n, _)| n.to_string()).collect::<Vec<_>>();
            assert_eq!(
                names(&files),
                names(&english),
                "{language}: the catalogue's files"
            );
            for ((name, ids), (_, theirs)) in english.iter().zip(&files) {
                let missing: Vec<_> = ids.difference(theirs).collect();
                let extra: Vec<_> = theirs.difference(ids).collect();
                assert!(missing.is_empty(), "{language}/{name} lacks {missing:?}");
                assert!(
                    extra.is_empty(),
                    "{language}/{name} has {extra:?}, which en lacks"
                );
            }
            let (en, other) = (catalogue.bundle(Language::En), catalogue.bundle(language));
            for id in &en.ids {
                let vars = |b: &Bundle| {
                    let message = b.bundle.get_message(id).expect("present");
                    let mut v: BTreeSet<String> = message
                        .value()
                        .map(|p| variables(p).into_iter().map(str::to_owned).collect())
                        .unwrap_or_default();
                    v.extend(
                        message
                            .attributes()
                            .flat_map(|a| variables(a.value()))
                            .map(str::to_owned),
                    );
                    v
                };
                assert_eq!(
                    vars(&other),
                    vars(&en),
                    "{language}: `{id}` takes other arguments"
                );
                let attributes = |b: &Bundle| -> Vec<String> {
                    let message = b.bundle.get_message(id).expect("present");
                    message.attributes().map(|a| a.id().to_owned()).collect()
                };
                assert_eq!(
                    attributes(&other),
                    attributes(&en),
                    "{language}: `{id}`'s attributes"
                );
            }
        }
    }

    #[test]
    fn every_folder_is_a_shipped_language() {
        for file in Embedded::iter() {
            let folder = file.split('/').next().unwrap();
            assert!(Language::shipped(folder).is_some(), "{file}");
        }
    }

    #[test]
    fn a_game_string_keeps_its_placeholders_for_the_client() {
        let source = "game-step = Step { $step } of { $max }\nintro-x = Not the game's\n";
        let catalogue = Catalogue {
            resources: vec![(
                Language::En,
                vec![(
                    "game.ftl".into(),
                    Arc::new(FluentResource::try_new(source.into()).unwrap()),
                )],
            )],
        };
        let strings = catalogue.bundle(Language::En).game_strings();
        assert_eq!(strings.len(), 1);
        assert_eq!(strings["game-step"], "Step {step} of {max}");
    }

    #[test]
    fn a_multiline_override_is_one_message() {
        let mut bundle = Catalogue::shipped().bundle(Language::En);
        bundle.override_message("consent-agree", "Yes,\nI agree").unwrap();
        assert_eq!(bundle.format("consent-agree", &[]).unwrap(), "Yes,\nI agree");
        // An indented continuation: text, never a second message.
        bundle.override_message("consent-agree", "x\nother = y").unwrap();
        assert_eq!(bundle.format("consent-agree", &[]).unwrap(), "x\nother = y");
    }
}
