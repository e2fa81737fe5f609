//! Every constant of the spec in one place, so a study (or a researcher's
//! sensitivity analysis) can change them without touching the algorithms.

use serde::{Deserialize, Serialize};

/// The learners' and the world's numbers (`docs/kitchen-spec.md`, sections 1 and 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct KitchenConfig {
    /// Q-learning step size.
    pub alpha: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Width of the near-greedy set A* = { a : Q(s,a) >= max Q - beta }.
    pub beta: f64,
    /// Environment reward on the goal.
    pub goal_reward: f64,
    /// Environment reward on a disaster.
    pub disaster_reward: f64,
    /// Environment reward on every other step.
    pub step_reward: f64,
    /// The undo learner undoes its last action when that cycle's clamped
    /// human reward is below this.
    pub undo_threshold: f64,
    /// Test mode stops (truncated) after this many steps.
    pub test_step_limit: u32,
    /// Good states lie on a non-cyclic solution of at most
    /// `floor(good_slack * L)` actions.
    pub good_slack: f64,
    /// "Low uncertainty" pre-action phases have |A*| <= this.
    pub low_uncertainty_max: u32,
    /// "High uncertainty" pre-action phases have |A*| >= this.
    pub high_uncertainty_min: u32,
}

impl Default for KitchenConfig {
    fn default() -> Self {
        Self {
            alpha: 0.3,
            gamma: 0.75,
            beta: 0.05,
            goal_reward: 1.0,
            disaster_reward: -1.0,
            step_reward: -0.04,
            undo_threshold: -0.25,
            test_step_limit: 100,
            good_slack: 1.25,
            low_uncertainty_max: 3,
            high_uncertainty_min: 3,
        }
    }
}

/// `t_ms` is below this: it stays exact as a JSON number (a double) and
/// fits every signed 64-bit column.
pub const T_MS_LIMIT: u64 = 1 << 53;
