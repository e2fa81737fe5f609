//! The agent's side of replay: the session's own learner, re-run from its
//! seed and the calls the log records, so that every logged choice is
//! proved rather than trusted.
//!
//! The learner is deterministic given its seed and its calls, and the log
//! holds every call: `reward` is `reward_arrived`, `guidance` is
//! `guidance_arrived`, an `action` is `choose_now` then `execute`, `ready`
//! is `start_test`, and `gaze` events are what `begin_phase` said. So an
//! honest log and its replay agree exactly, bit for bit; nothing here is
//! statistical. What this cannot tell apart is a person who plays from a
//! careful program that drives the same agent through the same calls.

use crate::inconsistency::Inconsistency;
use crate::learner::{Agent, Choice, ChosenBy, Condition, GazeObjects, HumanReward, PreActionPhase};
use crate::session::SessionConfig;
use crate::world::{Object, World};

pub use crate::config::T_MS_LIMIT;

/// Training actions may come this much sooner than `action_ms` after the
/// previous one: the game's clock advances in 1/60 s frames and logs whole
/// milliseconds, so one frame plus rounding, with room to spare.
pub const ACTION_GAP_TOLERANCE_MS: u64 = 50;

/// The session's learner and the timing its log must keep.
#[derive(Debug, Clone)]
pub(crate) struct AgentCheck<'w> {
    agent: Agent<'w>,
    /// The `ms` every gaze event carries.
    gaze_ms: u32,
    /// Training actions are at least this far apart (after the tolerance).
    least_gap_ms: u64,
    /// This cycle's gaze, as `begin_phase` gives it (computed at the
    /// cycle's first gaze event: rewards and guidance do not change it).
    gaze: Option<GazeObjects>,
    /// Gaze events of this cycle matched so far.
    gazed: usize,
    last_training_action_ms: Option<u64>,
}

impl<'w> AgentCheck<'w> {
    pub(crate) fn new(world: &'w World, condition: Condition, config: &SessionConfig) -> Self {
        Self {
            agent: Agent::new(world, condition, config.seed),
            gaze_ms: config.gaze_ms_per_object,
            least_gap_ms: u64::from(config.action_ms).saturating_sub(ACTION_GAP_TOLERANCE_MS),
            gaze: None,
            gazed: 0,
            last_training_action_ms: None,
        }
    }

    pub(crate) fn agent(&self) -> &Agent<'w> {
        &self.agent
    }

    pub(crate) fn reward(&mut self, value: HumanReward) {
        self.agent.reward_arrived(value);
    }

    pub(crate) fn guidance(&mut self, object: Object) {
        self.agent.guidance_arrived(object);
    }

    pub(crate) fn ready(&mut self) {
        self.agent.start_test();
    }

    /// A gaze event: the next object of this cycle's gaze, or its first
    /// again (a reloaded page starts the gaze phase over).
    pub(crate) fn gaze(&mut self, object: Object, ms: u32) -> Result<(), Inconsistency> {
        if ms != self.gaze_ms {
            return Err(Inconsistency::GazeLength {
                expected: self.gaze_ms,
                got: ms,
            });
        }
        let agent = &self.agent;
        let objects = *self.gaze.get_or_insert_with(|| match agent.begin_phase() {
            PreActionPhase::Gaze(objects) => objects,
            // Replay lets gaze events through in the gaze-guide condition only.
            PreActionPhase::None | PreActionPhase::AwaitGuidance => GazeObjects::default(),
        });
        let objects = objects.as_slice();
        if objects.get(self.gazed) == Some(&object) {
            self.gazed += 1;
        } else if objects.first() == Some(&object) {
            self.gazed = 1;
        } else {
            return Err(Inconsistency::NotTheAgentsGaze {
                got: object,
                expected: objects.get(self.gazed).or(objects.first()).copied(),
                gaze: objects
                    .iter()
                    .map(|o| o.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        Ok(())
    }

    /// An action event: the agent's own choice, at a time it could have come.
    pub(crate) fn action(&mut self, logged: Choice, t_ms: u64) -> Result<(), Inconsistency> {
        let training = logged.chosen_by != ChosenBy::Greedy;
        if training
            && let Some(previous) = self.last_training_action_ms
            && t_ms < previous + self.least_gap_ms
        {
            return Err(Inconsistency::TooSoon {
                previous,
                got: t_ms,
                least: self.least_gap_ms,
            });
        }
        let own = self
            .agent
            .choose_now()
            .ok_or_else(|| Inconsistency::NotTheAgentsChoice {
                own: "none (the test is over)".to_owned(),
                logged: describe(logged),
            })?;
        if own != logged {
            return Err(Inconsistency::NotTheAgentsChoice {
                own: describe(own),
                logged: describe(logged),
            });
        }
        self.agent
            .execute(own)
            .map_err(|_| Inconsistency::NotTheAgentsChoice {
                own: describe(own),
                logged: describe(logged),
            })?;
        self.gaze = None;
        self.gazed = 0;
        if training {
            self.last_training_action_ms = Some(t_ms);
        }
        Ok(())
    }
}

fn describe(choice: Choice) -> String {
    let by = match choice.chosen_by {
        ChosenBy::Default => "default",
        ChosenBy::Guidance => "guidance",
        ChosenBy::Undo => "undo",
        ChosenBy::Greedy => "greedy",
    };
    format!("`{}` (a_star {}, chosen_by {by})", choice.action, choice.a_star)
}
