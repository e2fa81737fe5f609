//! The kitchen's named enums (variants, objects, conditions, …): each
//! variant has one name, written once, that serde, `Display` and `FromStr`
//! all use.

/// Declares a fieldless enum whose variants are named `Variant = "name"`,
/// with `ALL` (in declaration order), `name()`, `Display`, `FromStr` (a
/// [`ParseError`](crate::world::ParseError) naming `what` and the expected
/// names) and the names as serde's. The enum's own attributes (derives, docs)
/// go before `enum`; it must derive `Serialize`/`Deserialize`.
#[macro_export]
#[doc(hidden)]
macro_rules! named_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $Enum:ident($what:literal) {
            $(#[$first_meta:meta])* $First:ident = $first:literal,
            $( $(#[$variant_meta:meta])* $Variant:ident = $name:literal, )*
        }
    ) => {
        $(#[$meta])*
        $vis enum $Enum {
            $(#[$first_meta])*
            #[serde(rename = $first)]
            $First,
            $(
                $(#[$variant_meta])*
                #[serde(rename = $name)]
                $Variant,
            )*
        }

        impl $Enum {
            pub const ALL: [$Enum; 1 + <[&str]>::len(&[$($name),*])] = [$Enum::$First, $($Enum::$Variant),*];

            pub fn name(self) -> &'static str {
                match self {
                    $Enum::$First => $first,
                    $($Enum::$Variant => $name,)*
                }
            }
        }

        impl ::std::fmt::Display for $Enum {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl ::std::str::FromStr for $Enum {
            type Err = $crate::world::ParseError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $Enum::ALL
                    .into_iter()
                    .find(|v| v.name() == s)
                    .ok_or_else(|| $crate::world::ParseError::new($what, s, concat!($first $(, ", ", $name)*)))
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use std::fmt::{Debug, Display};
    use std::str::FromStr;

    use serde::Serialize;
    use serde::de::DeserializeOwned;

    use crate::simulate::Teacher;
    use crate::world::ParseError;
    use crate::{Condition, Object, Place, Variant};

    /// `all` are named `names`, in order, by `name()`, `Display`, `FromStr`
    /// and serde alike.
    fn named_alike<T>(all: &[T], names: &[&str])
    where
        T: Copy + PartialEq + Debug + Display + FromStr<Err = ParseError> + Serialize + DeserializeOwned,
    {
        let shown: Vec<String> = all.iter().map(T::to_string).collect();
        assert_eq!(shown, names);
        for (&value, &name) in all.iter().zip(names) {
            assert_eq!(name.parse::<T>(), Ok(value), "{name}");
            assert_eq!(serde_json::to_value(value).unwrap(), name);
            assert_eq!(serde_json::from_value::<T>(name.into()).unwrap(), value, "{name}");
        }
    }

    #[test]
    fn every_name_is_the_display_the_parse_and_the_serde_name() {
        named_alike(&Variant::ALL, &["online", "lab"]);
        named_alike(&Place::ALL, &["shelf", "table", "oven"]);
        named_alike(&Object::ALL, &["flour", "eggs", "spoon", "bowl", "tray"]);
        named_alike(&Condition::ALL, &["baseline", "guidance", "gaze-guide", "undo"]);
        named_alike(&Teacher::ALL, &["expert", "noisy", "none"]);
    }

    #[test]
    fn an_unknown_name_is_refused_with_the_names_expected() {
        let refusals = [
            (
                "moon".parse::<Condition>().unwrap_err(),
                "unknown condition `moon` (expected baseline, guidance, gaze-guide, undo)",
            ),
            (
                "Expert".parse::<Teacher>().unwrap_err(),
                "unknown teacher `Expert` (expected expert, noisy, none)",
            ),
            (
                "cake".parse::<Object>().unwrap_err(),
                "unknown object `cake` (expected flour, eggs, spoon, bowl, tray)",
            ),
        ];
        for (refused, message) in refusals {
            assert_eq!(refused.to_string(), message);
        }
    }
}
