//! What the `/play` page tells the game: the session, its condition and
//! variant, the timing configuration and the words to show (`data-*`
//! attributes of `#game`).

use shared::{Condition, Variant};

use crate::strings::Strings;

/// The game's seed, timing and switches, the JSON of `data-config`: the
/// contract the server sends, defined once in `shared`.
pub use shared::SessionConfig as GameConfig;

/// Everything the page says about the session.
#[derive(Debug, Clone, PartialEq)]
pub struct PageData {
    pub session_id: String,
    pub condition: Condition,
    pub variant: Variant,
    pub config: GameConfig,
    /// Every word the game shows, in the participant's language.
    pub strings: Strings,
}

/// A `data-*` attribute that is missing or not of its format.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PageDataError(pub String);

impl std::fmt::Display for PageDataError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl PageData {
    /// Parses the attributes of `#game`, as strings as the DOM gives them.
    pub fn parse(
        session_id: Option<String>,
        condition: Option<String>,
        variant: Option<String>,
        config: Option<String>,
        strings: Option<String>,
    ) -> Result<PageData, PageDataError> {
        let missing = |name: &str| PageDataError(format!("#game has no data-{name}"));
        let session_id = session_id
            .filter(|s| !s.is_empty())
            .ok_or_else(|| missing("session-id"))?;
        let condition = condition
            .ok_or_else(|| missing("condition"))?
            .parse::<Condition>()
            .map_err(|e| PageDataError(e.to_string()))?;
        let variant = variant
            .ok_or_else(|| missing("variant"))?
            .parse::<Variant>()
            .map_err(|e| PageDataError(e.to_string()))?;
        let config = serde_json::from_str(&config.ok_or_else(|| missing("config"))?)
            .map_err(|e| PageDataError(format!("data-config: {e}")))?;
        let strings =
            Strings::from_json(&strings.ok_or_else(|| missing("strings"))?).map_err(PageDataError)?;
        Ok(PageData {
            session_id,
            condition,
            variant,
            config,
            strings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn some(s: &str) -> Option<String> {
        Some(s.to_owned())
    }

    #[test]
    fn the_page_attributes_parse_into_page_data() {
        let config = r#"{"seed": 9007199254740991, "action_ms": 800, "reward_window_ms": 1000,
            "guidance_wait_ms": 1500, "gaze_ms_per_object": 1000, "object_rewards": true,
            "batch_interval_ms": 1000}"#;
        let page = PageData::parse(
            some("s1"),
            some("gaze-guide"),
            some("lab"),
            some(config),
            some(r#"{"game-start": "Los"}"#),
        )
        .unwrap();
        assert_eq!(page.strings.get("game-start"), "Los");
        assert_eq!(page.condition, Condition::GazeGuide);
        assert_eq!(page.variant, Variant::Lab);
        assert_eq!(page.config.seed, (1u64 << 53) - 1);
        assert!(page.config.object_rewards);
    }

    #[test]
    fn a_missing_or_unknown_attribute_is_named() {
        let err =
            PageData::parse(None, some("baseline"), some("online"), some("{}"), some("{}")).unwrap_err();
        assert!(err.0.contains("session-id"), "{err}");
        let err =
            PageData::parse(some("s"), some("dance"), some("online"), some("{}"), some("{}")).unwrap_err();
        assert!(err.0.contains("dance"), "{err}");
        let err =
            PageData::parse(some("s"), some("undo"), some("online"), some("{}"), some("{}")).unwrap_err();
        assert!(err.0.contains("data-config"), "{err}");
        let config = serde_json::to_string(&GameConfig::default()).unwrap();
        let err = PageData::parse(some("s"), some("undo"), some("online"), some(&config), None).unwrap_err();
        assert!(err.0.contains("data-strings"), "{err}");
        let err =
            PageData::parse(some("s"), some("undo"), some("online"), some(&config), some("[]")).unwrap_err();
        assert!(err.0.contains("data-strings"), "{err}");
    }
}
