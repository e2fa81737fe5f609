//! The game's words, from the page: `data-strings` of `#game` is a JSON
//! object from message id to text, in the participant's language (the
//! server builds it from `server/locales/<language>/game.ftl`), with
//! placeholders written `{name}`. Nothing the participant reads is compiled
//! into the game: an id the page lacks shows as the id itself, so a gap in
//! a catalogue is seen, never papered over with English.

use std::collections::BTreeMap;

/// The page's strings.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Strings(BTreeMap<String, String>);

impl Strings {
    /// Parses `data-strings`: a JSON object whose values are strings.
    pub fn from_json(json: &str) -> Result<Strings, String> {
        serde_json::from_str(json)
            .map(Strings)
            .map_err(|e| format!("data-strings: {e}"))
    }

    /// Strings from pairs (tests and examples).
    pub fn from_pairs<'a>(pairs: impl IntoIterator<Item = (&'a str, &'a str)>) -> Strings {
        Strings(
            pairs
                .into_iter()
                .map(|(k, v)| (k.to_owned(), v.to_owned()))
                .collect(),
        )
    }

    /// The text of `id`, or `id` itself if the page has none.
    pub fn get<'a>(&'a self, id: &'a str) -> &'a str {
        self.0.get(id).map_or(id, String::as_str)
    }

    /// The text of `id` with each `{name}` of `args` put in; a placeholder
    /// without a value stays as written.
    pub fn format(&self, id: &str, args: &[(&str, &str)]) -> String {
        fill(self.get(id), args)
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn ids(&self) -> impl Iterator<Item = &str> {
        self.0.keys().map(String::as_str)
    }
}

/// `text` with each `{name}` of `args` replaced by its value.
pub fn fill(text: &str, args: &[(&str, &str)]) -> String {
    let mut out = String::with_capacity(text.len() + 16);
    let mut rest = text;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let value = after.find('}').and_then(|close| {
            args.iter()
                .find(|(name, _)| *name == &after[..close])
                .map(|(_, v)| (close, v))
        });
        match value {
            Some((close, value)) => {
                out.push_str(value);
                rest = &after[close + 1..];
            }
            None => {
                out.push('{');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_filled_by_name() {
        let s = Strings::from_pairs([("game-status-step", "Step {step} of {max}")]);
        assert_eq!(
            s.format("game-status-step", &[("max", "100"), ("step", "7")]),
            "Step 7 of 100"
        );
    }

    #[test]
    fn a_missing_id_shows_the_id_itself() {
        let s = Strings::default();
        assert_eq!(s.get("game-start"), "game-start");
        assert_eq!(s.format("game-trial", &[("n", "1")]), "game-trial");
    }

    #[test]
    fn a_placeholder_without_a_value_and_stray_braces_stay() {
        assert_eq!(fill("a {x} b {y} {", &[("x", "1")]), "a 1 b {y} {");
        assert_eq!(fill("}{}{x}", &[("x", "2")]), "}{}2");
    }

    #[test]
    fn data_strings_must_be_an_object_of_strings() {
        assert!(Strings::from_json(r#"{"game-start": "Start"}"#).is_ok());
        assert!(Strings::from_json(r#"{"game-start": 1}"#).is_err());
        assert!(Strings::from_json("[]").is_err());
    }
}
