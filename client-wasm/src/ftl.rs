//! Test support: a Fluent catalogue as the page's `data-strings`, as the
//! server gives it (`{ $name }` written `{name}`). Included by the unit
//! tests and, by path, by the integration tests; never in the game itself.

use fluent_syntax::ast::{Entry, Expression, InlineExpression, PatternElement};

use super::strings::Strings;

/// The messages of a `.ftl` source as id -> text; panics on what the
/// game's catalogues must not hold (a parse error, a select expression, a
/// reference to another message).
pub fn strings_of(source: &str) -> Strings {
    let resource = fluent_syntax::parser::parse(source).unwrap_or_else(|(_, errors)| panic!("{errors:?}"));
    let mut pairs = Vec::new();
    for entry in resource.body {
        let Entry::Message(message) = entry else {
            continue;
        };
        let pattern = message
            .value
            .unwrap_or_else(|| panic!("{} has no value", message.id.name));
        let mut text = String::new();
        for element in pattern.elements {
            match element {
                PatternElement::TextElement { value } => text.push_str(value),
                PatternElement::Placeable {
                    expression: Expression::Inline(InlineExpression::VariableReference { id }),
                } => {
                    text.push('{');
                    text.push_str(id.name);
                    text.push('}');
                }
                other => panic!("{}: only text and {{ $name }}: {other:?}", message.id.name),
            }
        }
        pairs.push((message.id.name.to_owned(), text));
    }
    Strings::from_pairs(pairs.iter().map(|(k, v)| (k.as_str(), v.as_str())))
}

/// The shipped English catalogue.
pub fn english() -> Strings {
    strings_of(include_str!("../../server/locales/en/game.ftl"))
}

/// The shipped German catalogue.
pub fn german() -> Strings {
    strings_of(include_str!("../../server/locales/de/game.ftl"))
}
