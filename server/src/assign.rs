//! Condition assignment, pure: the store runs it inside the transaction that
//! creates the session, with the counts it read in that transaction, and keeps
//! the whole record (counts seen, candidates, draw) for the audit.

use rand::Rng;
use serde::Serialize;
use shared::Condition;

use crate::config::{AssignmentPolicy, Targets};

/// One assignment, as audited.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Assignment {
    pub policy: AssignmentPolicy,
    /// The sessions per enabled condition that counted (finished or active).
    pub counts: Vec<(Condition, u64)>,
    /// The conditions the draw chose among.
    pub candidates: Vec<Condition>,
    /// The random draw: an index into `candidates`.
    pub draw: u32,
    pub condition: Condition,
}

impl Assignment {
    /// `{"baseline": 3, ...}` (keys sorted by name).
    pub fn counts_json(&self) -> String {
        let map: serde_json::Map<String, serde_json::Value> = self
            .counts
            .iter()
            .map(|(c, n)| (c.name().to_owned(), (*n).into()))
            .collect();
        serde_json::Value::Object(map).to_string()
    }

    pub fn candidates_json(&self) -> String {
        serde_json::to_string(&self.candidates.iter().map(|c| c.name()).collect::<Vec<_>>())
            .expect("names serialise")
    }
}

/// Chooses a condition. `counts` are the counting sessions per enabled
/// condition, in the study's order.
pub fn assign(policy: AssignmentPolicy, counts: Vec<(Condition, u64)>, rng: &mut impl Rng) -> Assignment {
    assert!(!counts.is_empty(), "a study has at least one condition");
    let candidates: Vec<Condition> = match policy {
        AssignmentPolicy::Random => counts.iter().map(|(c, _)| *c).collect(),
        AssignmentPolicy::Balanced => {
            let fewest = counts.iter().map(|(_, n)| *n).min().unwrap_or(0);
            counts
                .iter()
                .filter(|(_, n)| *n == fewest)
                .map(|(c, _)| *c)
                .collect()
        }
    };
    let draw = rng.random_range(0..candidates.len() as u32);
    Assignment {
        policy,
        condition: candidates[draw as usize],
        counts,
        candidates,
        draw,
    }
}

/// Chooses a condition among those below their target (`targets`), by the
/// policy; `None` when every condition is full. A full condition is never
/// drawn, so that no condition is assigned more counting sessions than its
/// target; the counts in the audit are still every condition's.
pub fn assign_within(
    policy: AssignmentPolicy,
    counts: Vec<(Condition, u64)>,
    targets: &Targets,
    rng: &mut impl Rng,
) -> Option<Assignment> {
    let open: Vec<(Condition, u64)> = counts
        .iter()
        .copied()
        .filter(|(c, n)| !targets.is_full(*c, *n))
        .collect();
    if open.is_empty() {
        return None;
    }
    let chosen = assign(policy, open, rng);
    Some(Assignment { counts, ..chosen })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn balanced_assignment_goes_to_the_condition_with_fewest_sessions() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let counts = vec![
            (Condition::Baseline, 3),
            (Condition::Guidance, 2),
            (Condition::GazeGuide, 3),
            (Condition::Undo, 2),
        ];
        for _ in 0..50 {
            let a = assign(AssignmentPolicy::Balanced, counts.clone(), &mut rng);
            assert_eq!(a.candidates, vec![Condition::Guidance, Condition::Undo]);
            assert_eq!(a.condition, a.candidates[a.draw as usize]);
        }
    }

    #[test]
    fn a_full_condition_is_never_drawn_and_all_full_is_none() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let targets: Targets = toml::from_str("baseline = 2\nundo = 5").unwrap();
        let counts = vec![(Condition::Baseline, 2), (Condition::Undo, 4)];
        for policy in [AssignmentPolicy::Balanced, AssignmentPolicy::Random] {
            let a = assign_within(policy, counts.clone(), &targets, &mut rng).unwrap();
            assert_eq!(a.candidates, vec![Condition::Undo]);
            assert_eq!(a.counts, counts, "the audit keeps every count");
        }
        let full = vec![(Condition::Baseline, 2), (Condition::Undo, 5)];
        assert!(assign_within(AssignmentPolicy::Random, full, &targets, &mut rng).is_none());
        // A condition without a target is never full.
        let open = vec![(Condition::Baseline, 2), (Condition::Guidance, 1000)];
        let a = assign_within(AssignmentPolicy::Balanced, open, &targets, &mut rng).unwrap();
        assert_eq!(a.condition, Condition::Guidance);
    }

    #[test]
    fn random_assignment_ignores_the_counts() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let counts = vec![(Condition::Baseline, 100), (Condition::Undo, 0)];
        let a = assign(AssignmentPolicy::Random, counts, &mut rng);
        assert_eq!(a.candidates.len(), 2);
        assert_eq!(a.counts_json(), r#"{"baseline":100,"undo":0}"#);
    }
}
