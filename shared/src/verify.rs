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
//!
//! Following instead of checking (`AgentCheck::following`, the researcher's
//! mind): a logged choice that is not the agent's is executed as logged and
//! remembered, and neither gaze nor timing is checked. The Q-table depends
//! only on the states, actions and rewards, so it is right for any log the
//! world accepts; only the agent's own next choices (its random numbers)
//! may differ from the log's.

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
    /// What a verifying replay checks; `None` takes each event as logged.
    /// A function, so that a build that only follows logs (the viewer)
    /// links none of the checks.
    verify: Option<Verify<'w>>,
    /// The agent's own choice at the last action, when the log's was another.
    overruled: Option<Choice>,
}

/// The checks of a verifying replay ([`AgentCheck::check`]).
type Verify<'w> = fn(&mut AgentCheck<'w>, Check) -> Result<(), Inconsistency>;

/// An event as the checks of a verifying replay see it.
#[derive(Debug, Clone, Copy)]
enum Check {
    Gaze {
        object: Object,
        ms: u32,
    },
    /// A logged action, the agent's own choice there and the action's time.
    Action {
        logged: Choice,
        own: Option<Choice>,
        t_ms: u64,
    },
}

impl<'w> AgentCheck<'w> {
    /// The session's learner, refusing whatever it would not have done.
    pub(crate) fn new(world: &'w World, condition: Condition, config: &SessionConfig) -> Self {
        Self {
            verify: Some(Self::check),
            ..Self::following(world, condition, config)
        }
    }

    /// The session's learner, taking every choice as logged.
    pub(crate) fn following(world: &'w World, condition: Condition, config: &SessionConfig) -> Self {
        Self {
            agent: Agent::new(world, condition, config.seed),
            gaze_ms: config.gaze_ms_per_object,
            least_gap_ms: u64::from(config.action_ms).saturating_sub(ACTION_GAP_TOLERANCE_MS),
            gaze: None,
            gazed: 0,
            last_training_action_ms: None,
            verify: None,
            overruled: None,
        }
    }

    /// The agent's own choice at the last action, when the log's was another.
    pub(crate) fn overruled(&self) -> Option<Choice> {
        self.overruled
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

    /// A gaze event (checked by a verifying replay).
    pub(crate) fn gaze(&mut self, object: Object, ms: u32) -> Result<(), Inconsistency> {
        match self.verify {
            Some(verify) => verify(self, Check::Gaze { object, ms }),
            None => Ok(()),
        }
    }

    /// An action event: the agent chooses (drawing its random numbers as it
    /// did live), then the logged action is executed: in a verifying
    /// replay only the agent's own choice, at a time it could have come.
    pub(crate) fn action(&mut self, logged: Choice, t_ms: u64) -> Result<(), Inconsistency> {
        let own = self.agent.choose_now();
        if let Some(verify) = self.verify {
            verify(self, Check::Action { logged, own, t_ms })?;
        }
        // Replay has checked the action against the same state already.
        self.agent
            .execute(logged)
            .map_err(|e| Inconsistency::ActionNotAvailable {
                action: e.action,
                state: e.state,
            })?;
        self.overruled = own.filter(|&own| own != logged);
        Ok(())
    }

    /// What a verifying replay checks: a gaze event is the next object of
    /// this cycle's gaze, or its first again (a reloaded page starts the
    /// gaze phase over); an action is the agent's own choice, and a
    /// training action at least `least_gap_ms` after the previous one.
    fn check(&mut self, event: Check) -> Result<(), Inconsistency> {
        match event {
            Check::Gaze { object, ms } => self.check_gaze(object, ms),
            Check::Action { logged, own, t_ms } => {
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
                if own != Some(logged) {
                    return Err(Inconsistency::NotTheAgentsChoice {
                        own: own.map_or_else(|| "none (the test is over)".to_owned(), describe),
                        logged: describe(logged),
                    });
                }
                self.gaze = None;
                self.gazed = 0;
                if training {
                    self.last_training_action_ms = Some(t_ms);
                }
                Ok(())
            }
        }
    }

    fn check_gaze(&mut self, object: Object, ms: u32) -> Result<(), Inconsistency> {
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
}

/// A choice as the log writes it.
pub(crate) fn describe(choice: Choice) -> String {
    let by = match choice.chosen_by {
        ChosenBy::Default => "default",
        ChosenBy::Guidance => "guidance",
        ChosenBy::Undo => "undo",
        ChosenBy::Greedy => "greedy",
    };
    format!("`{}` (a_star {}, chosen_by {by})", choice.action, choice.a_star)
}
