//! The contract between the study server and the game: how one session's
//! game runs. The server sends it as the `config` object of
//! `POST /api/sessions` and as `/play`'s `data-config`; the game parses it.

use serde::{Deserialize, Serialize};

/// What the client needs to run the game (`data-config` and the API).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema), schema(as = ClientConfig))]
pub struct SessionConfig {
    /// Seeds `shared::Agent::new(world, condition, seed)`; in [0, 2^53).
    // Below 2^53 so that JSON (a double in JavaScript) keeps it exact.
    pub seed: u64,
    /// How long one action's animation lasts.
    pub action_ms: u32,
    /// How long feedback on an action is waited for after it.
    pub reward_window_ms: u32,
    /// How long the guidance learner waits for guidance before it acts.
    pub guidance_wait_ms: u32,
    /// How long the gaze-guide learner looks at each object it considers.
    pub gaze_ms_per_object: u32,
    /// Whether a reward may name an object.
    pub object_rewards: bool,
    /// How often events are sent in a batch.
    pub batch_interval_ms: u32,
}

impl Default for SessionConfig {
    /// The study's defaults, with seed 1.
    fn default() -> Self {
        Self {
            seed: 1,
            action_ms: 800,
            reward_window_ms: 1000,
            guidance_wait_ms: 1500,
            gaze_ms_per_object: 1000,
            object_rewards: false,
            batch_interval_ms: 1000,
        }
    }
}
