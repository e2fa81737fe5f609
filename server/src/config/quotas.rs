//! `[targets]`: how many participants each condition takes at most, beside
//! the study's total `target`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use shared::Condition;

/// A target per condition (`[targets] baseline = 25`); a condition not
/// named has none. A condition's target is a cap on the sessions that count
/// for the assignment (finished, or active within `abandoned_after_minutes`):
/// once that many, the condition takes no one new, so an abandoned session
/// frees its place and a finished one never does.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Targets(BTreeMap<Condition, u32>);

impl Targets {
    /// The target of `condition`, if it has one.
    pub fn of(&self, condition: Condition) -> Option<u32> {
        self.0.get(&condition).copied()
    }

    /// Whether `condition`, with `counting` sessions, has reached its target.
    pub fn is_full(&self, condition: Condition, counting: u64) -> bool {
        self.of(condition)
            .is_some_and(|target| counting >= u64::from(target))
    }

    /// Whether no condition has a target.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Each target at least 1 and of an enabled condition.
    pub(super) fn validate(&self, enabled: &[Condition]) -> Result<(), String> {
        for (condition, target) in &self.0 {
            if !enabled.contains(condition) {
                return Err(format!(
                    "targets.{condition}: `{condition}` is not an enabled condition (conditions = {:?})",
                    enabled.iter().map(|c| c.name()).collect::<Vec<_>>()
                ));
            }
            if *target == 0 {
                return Err(format!("targets.{condition} must be at least 1"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_of_a_condition_not_enabled_or_of_zero_is_refused() {
        let targets: Targets = toml::from_str("baseline = 3\nundo = 0").unwrap();
        let err = targets.validate(&[Condition::Baseline]).unwrap_err();
        assert!(
            err.contains("targets.undo") && err.contains("not an enabled"),
            "{err}"
        );
        let err = targets.validate(&Condition::ALL).unwrap_err();
        assert!(err.contains("targets.undo must be at least 1"), "{err}");
        assert!(toml::from_str::<Targets>("dance = 3").is_err());
    }

    #[test]
    fn a_condition_is_full_at_its_target_and_one_without_never() {
        let targets: Targets = toml::from_str("baseline = 3").unwrap();
        assert!(!targets.is_full(Condition::Baseline, 2));
        assert!(targets.is_full(Condition::Baseline, 3));
        assert!(!targets.is_full(Condition::Undo, 1_000_000));
    }
}
