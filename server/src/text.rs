//! Values read back from their text (a stored cell, a path segment, a
//! setting): one error for a text that is not the value, and the `FromStr`
//! each such type gets from its own `fn parse(&str) -> Option<Self>`; and
//! people's text made safe as a CSV cell.

/// A text that is not the value it should be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{text}` is not {what}")]
pub struct Unreadable {
    /// What the text should have been, e.g. "a session id".
    pub what: &'static str,
    pub text: String,
}

/// `impl FromStr for $ty` by `$parse` (`fn(&str) -> Option<$ty>`); its
/// error says the text is not `$what`.
macro_rules! from_str_by {
    ($ty:ty, $what:literal, $parse:path) => {
        impl std::str::FromStr for $ty {
            type Err = $crate::text::Unreadable;
            fn from_str(text: &str) -> Result<Self, Self::Err> {
                $parse(text).ok_or_else(|| $crate::text::Unreadable {
                    what: $what,
                    text: text.to_owned(),
                })
            }
        }
    };
}

pub(crate) use from_str_by;

pub use study::render::text_cell;
