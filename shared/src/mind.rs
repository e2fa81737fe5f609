//! The agent's mind, event by event, for the researcher's viewer: an
//! incremental [`Replay::following`] of a session's log that records after
//! every event a [`Moment`] (the state, the Q values and A* of the next
//! choice, the last choice and why, the current cycle's rewards and the Q
//! update they lead to) and a timeline of [`Mark`]s. Everything comes from
//! the session's own agent re-run from its seed, so it is exactly what the
//! agent had; the server serves the same moments as JSON
//! (`/admin/api/sessions/{id}/mind`) that the viewer computes in the browser.
//! Any log the world accepts has its mind: a logged choice that is not the
//! agent's own (a rehearsal without verification) is applied as logged, its
//! `why` says so, and the Q values stay those of the logged states, actions
//! and rewards.

use serde::{Deserialize, Serialize};

use crate::events::{Event, EventKind};
use crate::learner::{Agent, ChosenBy, Condition, QUpdate};
use crate::replay::{LogStage, Replay, ReplayError};
use crate::session::SessionConfig;
use crate::verify::describe;
use crate::world::{Action, Object, Outcome, StateId, World};

/// What the viewer shows after one event of the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Moment {
    /// The event's position in the log (0-based); the moment is after it.
    pub index: usize,
    /// Actions taken so far.
    pub step: u32,
    pub trial: u32,
    pub t_ms: u64,
    /// The event's `type`.
    pub event: String,
    #[cfg_attr(feature = "openapi", schema(value_type = String))]
    pub stage: LogStage,
    /// The state shown, in words (`State::describe`, as the server stores it).
    pub state: String,
    /// The actions of the state the next choice is made in, with their Q
    /// as that choice sees them (the pending update made, which changes
    /// this row only when the last action left the state as it was).
    pub actions: Vec<ActionValue>,
    /// The names of A* in that state.
    pub a_star: Vec<String>,
    /// The last action taken at or before this event.
    pub choice: Option<ChoiceNote>,
    /// The cycle of the last action.
    pub cycle: Option<Cycle>,
    /// The last guidance the agent saw since its last action.
    #[cfg_attr(feature = "openapi", schema(value_type = Option<String>))]
    pub guidance: Option<Object>,
}

/// One available action and the agent's Q value of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ActionValue {
    pub action: String,
    pub q: f64,
    pub in_a_star: bool,
}

/// The last action taken, and why; `why` says when it was not the
/// agent's own choice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ChoiceNote {
    /// The `step` of its action event (actions before it).
    pub step: u32,
    /// The index of its action event.
    pub index: usize,
    pub action: String,
    /// As logged (what the learner takes it as).
    #[cfg_attr(feature = "openapi", schema(value_type = String))]
    pub chosen_by: ChosenBy,
    pub a_star_size: u32,
    pub why: String,
}

/// The cycle of an action: the human rewards it received and what they lead to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Cycle {
    /// The `step` of the action's event.
    pub step: u32,
    pub rewards: Vec<CycleReward>,
    /// The rewards summed.
    pub sum: f64,
    /// The sum clamped to [-1, 1].
    pub h: f64,
    /// The environment reward of the action's transition.
    pub env_reward: f64,
    /// The Q update at the next choice (none for test actions).
    pub update: Option<UpdateNote>,
    /// Whether the update has been made ("Sophie is Ready!" makes the last one).
    pub applied: bool,
}

/// A human reward of a cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct CycleReward {
    pub index: usize,
    pub value: f64,
    #[cfg_attr(feature = "openapi", schema(value_type = Option<String>))]
    pub object: Option<Object>,
}

/// A Q update in words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct UpdateNote {
    /// The state the action was taken in (`State::describe`).
    pub state: String,
    pub action: String,
    pub q_before: f64,
    pub target: f64,
    pub q_after: f64,
}

/// A point of the viewer's timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mark {
    pub index: usize,
    pub step: u32,
    pub t_ms: u64,
    #[serde(flatten)]
    pub kind: MarkKind,
}

/// What happened at a mark; `kind` in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MarkKind {
    /// The first event of a training trial (1-based).
    TrialStart {
        trial: u32,
    },
    /// An action reached the goal (derived by replay, in training or test).
    Goal,
    Disaster,
    Reward {
        value: f64,
        object: Option<Object>,
    },
    Guidance {
        object: Object,
        seen: bool,
    },
    Undo,
    Ready,
    TestEnd,
    Gaze {
        object: Object,
    },
}

/// What the scene shows after an event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shown {
    /// For an action, the state it was taken in; else `state`.
    pub from: StateId,
    /// The state shown after the event (a terminal state right after its action).
    pub state: StateId,
    pub action: Option<Action>,
    pub outcome: Option<Outcome>,
}

/// The incremental replay that records the moments.
#[derive(Debug, Clone)]
pub struct Mind<'w> {
    replay: Replay<'w>,
    moments: Vec<Moment>,
    marks: Vec<Mark>,
    shown: Vec<Shown>,
    action_indices: Vec<usize>,
    /// (trial, index of its first event).
    trial_starts: Vec<(u32, usize)>,
    choice: Option<ChoiceNote>,
    cycle: Option<Cycle>,
    guidance: Option<Object>,
    last_trial: u32,
    failed: Option<ReplayError>,
}

impl<'w> Mind<'w> {
    /// The mind of a session before its first event: its own agent, seeded
    /// by `config.seed`, taking every choice as logged.
    pub fn new(world: &'w World, condition: Condition, config: &SessionConfig) -> Self {
        Self {
            replay: Replay::following(world, condition, config),
            moments: Vec::new(),
            marks: Vec::new(),
            shown: Vec::new(),
            action_indices: Vec::new(),
            trial_starts: Vec::new(),
            choice: None,
            cycle: None,
            guidance: None,
            last_trial: 0,
            failed: None,
        }
    }

    pub fn world(&self) -> &'w World {
        self.replay.world()
    }

    pub fn replay(&self) -> &Replay<'w> {
        &self.replay
    }

    /// The replayed agent, as the log has driven it so far.
    pub fn agent(&self) -> &Agent<'w> {
        self.replay.agent().expect("a following replay has its agent")
    }

    pub fn moments(&self) -> &[Moment] {
        &self.moments
    }

    pub fn marks(&self) -> &[Mark] {
        &self.marks
    }

    /// What the scene shows after event `index`.
    pub fn shown(&self, index: usize) -> Option<&Shown> {
        self.shown.get(index)
    }

    pub fn len(&self) -> usize {
        self.moments.len()
    }

    pub fn is_empty(&self) -> bool {
        self.moments.is_empty()
    }

    /// The first event that did not replay, once one did not.
    pub fn error(&self) -> Option<&ReplayError> {
        self.failed.as_ref()
    }

    /// The moment right after the k-th action (k >= 1: the index of the
    /// k-th `action` event, whose own `step` is k - 1); step 0 is the first event.
    pub fn index_of_step(&self, k: u32) -> Option<usize> {
        match k {
            0 => (!self.moments.is_empty()).then_some(0),
            k => self.action_indices.get(k as usize - 1).copied(),
        }
    }

    /// The first event of training trial `n` (1-based).
    pub fn index_of_trial(&self, n: u32) -> Option<usize> {
        self.trial_starts
            .iter()
            .find(|(trial, _)| *trial == n)
            .map(|&(_, index)| index)
    }

    /// Replays the next event of the log and records its moment. After an
    /// event that does not replay, every later one is refused with its error.
    pub fn push(&mut self, event: &Event) -> Result<&Moment, ReplayError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        let index = self.replay.events();
        let before = self.replay.state();
        // The update the next choice makes: an undo's reason.
        let applied_now = self.replay.agent().and_then(Agent::pending_update);
        let replayed = match self.replay.apply(event) {
            Ok(r) => r,
            Err(reason) => {
                let e = ReplayError {
                    index,
                    event_type: event.kind.name(),
                    reason,
                };
                self.failed = Some(e.clone());
                return Err(e);
            }
        };
        let world = self.replay.world();
        let mark = |kind| Mark {
            index,
            step: event.step,
            t_ms: event.t_ms,
            kind,
        };
        if replayed.stage == LogStage::Training && replayed.trial > self.last_trial {
            self.last_trial = replayed.trial;
            self.trial_starts.push((replayed.trial, index));
            self.marks.push(mark(MarkKind::TrialStart {
                trial: replayed.trial,
            }));
        }
        let mut action_taken = None;
        match &event.kind {
            EventKind::Action {
                action,
                a_star,
                chosen_by,
            } => {
                action_taken = Some(*action);
                self.action_indices.push(index);
                let why = match self.replay.overruled() {
                    Some(own) => format!(
                        "logged choice, not the agent's: the agent would have chosen {}; A* = {{{}}}",
                        describe(own),
                        self.moments.last().map_or(String::new(), |m| m.a_star.join(", "))
                    ),
                    None => self.why(*chosen_by, *a_star, applied_now),
                };
                self.choice = Some(ChoiceNote {
                    step: event.step,
                    index,
                    action: action.to_string(),
                    chosen_by: *chosen_by,
                    a_star_size: *a_star,
                    why,
                });
                let env_reward = world
                    .action_id(*action)
                    .and_then(|id| world.edge(before, id))
                    .map_or(0.0, |e| e.reward);
                self.cycle = Some(Cycle {
                    step: event.step,
                    rewards: Vec::new(),
                    sum: 0.0,
                    h: 0.0,
                    env_reward,
                    update: None,
                    applied: false,
                });
                self.guidance = None;
                if *chosen_by == ChosenBy::Undo {
                    self.marks.push(mark(MarkKind::Undo));
                }
                match replayed.outcome {
                    Some(Outcome::Goal) => self.marks.push(mark(MarkKind::Goal)),
                    Some(Outcome::Disaster) => self.marks.push(mark(MarkKind::Disaster)),
                    _ => {}
                }
            }
            EventKind::Reward { value, object } => {
                if let Some(cycle) = &mut self.cycle
                    && cycle.update.is_some()
                {
                    cycle.rewards.push(CycleReward {
                        index,
                        value: value.value(),
                        object: *object,
                    });
                    cycle.sum += value.value();
                    cycle.h = cycle.sum.clamp(-1.0, 1.0);
                }
                self.marks.push(mark(MarkKind::Reward {
                    value: value.value(),
                    object: *object,
                }));
            }
            EventKind::Guidance { object } => {
                let seen = replayed.seen == Some(true);
                if seen {
                    self.guidance = Some(*object);
                }
                self.marks.push(mark(MarkKind::Guidance {
                    object: *object,
                    seen,
                }));
            }
            EventKind::Gaze { object, .. } => self.marks.push(mark(MarkKind::Gaze { object: *object })),
            EventKind::Ready => {
                self.guidance = None;
                if let Some(cycle) = &mut self.cycle {
                    cycle.applied = cycle.update.is_some();
                }
                self.marks.push(mark(MarkKind::Ready));
            }
            EventKind::TestEnd { .. } => self.marks.push(mark(MarkKind::TestEnd)),
            EventKind::Start | EventKind::Goal | EventKind::Disaster | EventKind::TrialStart => {}
        }
        let agent = self.replay.agent().expect("a following replay has its agent");
        if let (Some(update), Some(cycle)) = (agent.pending_update(), &mut self.cycle) {
            // The agent's own numbers, which the rewards above sum to.
            cycle.sum = update.human_sum;
            cycle.h = update.h;
            cycle.update = Some(UpdateNote {
                state: world.state(update.state).describe(world.variant()),
                action: update.action.to_string(),
                q_before: update.q_before,
                target: update.target,
                q_after: update.q_after,
            });
        }
        let next = agent.state();
        let a_star = agent.a_star_at_choice();
        let actions = world
            .edges(next)
            .iter()
            .zip(agent.q_at_choice())
            .map(|(e, q)| {
                let action = world.action(e.action);
                ActionValue {
                    action: action.to_string(),
                    q,
                    in_a_star: a_star.contains(&action),
                }
            })
            .collect();
        self.shown.push(Shown {
            from: if action_taken.is_some() {
                before
            } else {
                replayed.state
            },
            state: replayed.state,
            action: action_taken,
            outcome: replayed.outcome,
        });
        self.moments.push(Moment {
            index,
            step: self.replay.next_step(),
            trial: replayed.trial,
            t_ms: event.t_ms,
            event: event.kind.name().to_owned(),
            stage: replayed.stage,
            state: world.state(replayed.state).describe(world.variant()),
            actions,
            a_star: a_star.iter().map(Action::to_string).collect(),
            choice: self.choice.clone(),
            cycle: self.cycle.clone(),
            guidance: self.guidance,
        });
        Ok(self.moments.last().expect("just pushed"))
    }

    /// Replays several events in order, stopping at the first that does not replay.
    pub fn extend(&mut self, events: &[Event]) -> Result<(), ReplayError> {
        for event in events {
            self.push(event)?;
        }
        Ok(())
    }

    /// Why the agent chose as it did, in a short sentence.
    fn why(&self, chosen_by: ChosenBy, a_star: u32, applied: Option<QUpdate>) -> String {
        match chosen_by {
            ChosenBy::Greedy => "greedy: test mode, an action of highest Q".to_owned(),
            ChosenBy::Guidance => match self.guidance {
                Some(o) => format!("guided: the teacher pointed at the {o}"),
                None => "guided: the teacher pointed at an object".to_owned(),
            },
            ChosenBy::Undo => match applied {
                Some(u) => format!(
                    "undo: the last reward was negative (H = {:.2}, below {:.2}), so `{}` is undone",
                    u.h,
                    self.world().config().undo_threshold,
                    u.action
                ),
                None => "undo: the last reward was negative".to_owned(),
            },
            ChosenBy::Default => {
                let mut why = if a_star == 1 {
                    "default: the only action in A*".to_owned()
                } else {
                    format!("default: a random pick from A* ({a_star} actions)")
                };
                if let Some(o) = self.guidance {
                    why.push_str(&format!(" (no action here involves the {o}, the guidance)"));
                }
                why
            }
        }
    }
}

/// The moments of a whole log.
pub fn moments(
    world: &World,
    condition: Condition,
    config: &SessionConfig,
    events: &[Event],
) -> Result<Vec<Moment>, ReplayError> {
    let mut mind = Mind::new(world, condition, config);
    mind.extend(events)?;
    Ok(mind.moments)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learner::{Choice, PreActionPhase};
    use crate::simulate::{self, Plan, SimTiming, Teacher};
    use crate::world::Variant;

    fn config(plan: &Plan) -> SessionConfig {
        SessionConfig {
            seed: plan.seed,
            action_ms: plan.timing.action_ms as u32,
            reward_window_ms: plan.timing.reward_window_ms as u32,
            guidance_wait_ms: plan.timing.guidance_wait_ms as u32,
            gaze_ms_per_object: plan.timing.gaze_ms_per_object as u32,
            ..SessionConfig::default()
        }
    }

    fn session(condition: Condition, teacher: Teacher, seed: u64) -> (Plan, Vec<Event>) {
        let mut plan = Plan::new(condition, teacher, seed);
        plan.timing = SimTiming::default();
        plan.stop.max_actions = 300;
        (plan, simulate::play(World::get(Variant::Online), &plan))
    }

    #[test]
    fn the_last_moment_shows_the_replayed_agents_q_values() {
        let world = World::get(Variant::Online);
        for condition in Condition::ALL {
            let (plan, log) = session(condition, Teacher::Noisy, 3);
            let mut mind = Mind::new(world, condition, &config(&plan));
            mind.extend(&log).unwrap();
            let (replay, _) = Replay::verified_log(world, condition, &config(&plan), &log).unwrap();
            let agent = replay.agent().unwrap();
            let last = mind.moments().last().unwrap();
            assert_eq!(last.index, log.len() - 1);
            assert_eq!(last.event, "test_end");
            let state = agent.state();
            assert_eq!(last.actions.len(), world.edges(state).len());
            for (shown, edge) in last.actions.iter().zip(world.edges(state)) {
                assert_eq!(shown.action, world.action(edge.action).to_string());
                assert_eq!(shown.q, agent.q(state, edge.action), "{condition}");
            }
        }
    }

    #[test]
    fn the_cycles_update_is_the_q_the_next_choice_makes() {
        let world = World::get(Variant::Online);
        for condition in Condition::ALL {
            let (plan, log) = session(condition, Teacher::Noisy, 5);
            let mind = {
                let mut m = Mind::new(world, condition, &config(&plan));
                m.extend(&log).unwrap();
                m
            };
            let mut replay = Replay::verifying(world, condition, &config(&plan));
            let mut checked = 0;
            for (i, event) in log.iter().enumerate() {
                let pending = replay.agent().unwrap().pending_update();
                replay.apply(event).unwrap();
                let learns = matches!(
                    event.kind,
                    EventKind::Ready
                        | EventKind::Action {
                            chosen_by: ChosenBy::Default | ChosenBy::Guidance | ChosenBy::Undo,
                            ..
                        }
                );
                if let (true, Some(u)) = (learns, pending) {
                    let before = mind.moments()[i - 1].cycle.as_ref().unwrap();
                    let note = before.update.as_ref().unwrap();
                    let id = world.action_id(u.action).unwrap();
                    let actual = replay.agent().unwrap().q(u.state, id);
                    assert_eq!(note.q_after, actual, "{condition} event {i}");
                    assert_eq!(note.action, u.action.to_string());
                    assert_eq!(before.h, u.h);
                    checked += 1;
                }
            }
            assert!(checked > 10, "{condition}: {checked}");
        }
    }

    #[test]
    fn a_star_before_a_choice_is_the_logged_one() {
        let world = World::get(Variant::Online);
        for condition in Condition::ALL {
            let (plan, log) = session(condition, Teacher::Expert, 11);
            let moments = moments(world, condition, &config(&plan), &log).unwrap();
            for (i, event) in log.iter().enumerate().skip(1) {
                if let EventKind::Action { a_star, .. } = event.kind {
                    let before = &moments[i - 1];
                    assert_eq!(before.a_star.len() as u32, a_star, "{condition} event {i}");
                    assert_eq!(
                        before.actions.iter().filter(|a| a.in_a_star).count(),
                        before.a_star.len()
                    );
                    let choice = moments[i].choice.as_ref().unwrap();
                    assert_eq!(choice.index, i);
                    assert!(!choice.why.is_empty());
                }
            }
        }
    }

    #[test]
    fn index_of_step_agrees_with_the_log() {
        let world = World::get(Variant::Online);
        let (plan, log) = session(Condition::Guidance, Teacher::Expert, 2);
        let mut mind = Mind::new(world, Condition::Guidance, &config(&plan));
        mind.extend(&log).unwrap();
        assert_eq!(mind.index_of_step(0), Some(0));
        let actions = log.iter().filter(|e| e.choice().is_some()).count() as u32;
        for k in 1..=actions {
            let i = mind.index_of_step(k).unwrap();
            assert_eq!(log[i].step, k - 1);
            assert!(log[i].choice().is_some());
            assert_eq!(mind.moments()[i].step, k);
        }
        assert_eq!(mind.index_of_step(actions + 1), None);
        assert_eq!(mind.index_of_trial(1), Some(0));
        let goals = mind.marks().iter().filter(|m| m.kind == MarkKind::Goal).count();
        assert!(goals > 0);
        assert!(mind.marks().iter().any(|m| m.kind == MarkKind::Ready));
    }

    #[test]
    fn moments_are_the_same_pushed_one_by_one_or_at_once() {
        let world = World::get(Variant::Online);
        let (plan, log) = session(Condition::Undo, Teacher::Noisy, 8);
        let all = moments(world, Condition::Undo, &config(&plan), &log).unwrap();
        let mut mind = Mind::new(world, Condition::Undo, &config(&plan));
        for (i, event) in log.iter().enumerate() {
            let m = mind.push(event).unwrap();
            assert_eq!(m, &all[i]);
        }
        assert_eq!(mind.moments(), &all[..]);
        assert!(
            all.iter()
                .any(|m| m.choice.as_ref().is_some_and(|c| c.chosen_by == ChosenBy::Undo)),
            "the noisy teacher makes the undo learner undo"
        );
    }

    #[test]
    fn a_moment_is_json_with_stable_names() {
        let world = World::get(Variant::Online);
        let (plan, log) = session(Condition::Guidance, Teacher::Noisy, 4);
        let all = moments(world, Condition::Guidance, &config(&plan), &log).unwrap();
        let m = all
            .iter()
            .find(|m| m.cycle.as_ref().is_some_and(|c| !c.rewards.is_empty()))
            .unwrap();
        let json = serde_json::to_value(m).unwrap();
        for key in [
            "index", "step", "trial", "t_ms", "event", "stage", "state", "actions", "a_star", "choice",
            "cycle", "guidance",
        ] {
            assert!(json.get(key).is_some(), "{key}");
        }
        assert!(json["choice"]["chosen_by"].is_string());
        assert!(json["cycle"]["update"]["q_after"].is_number());
        assert_eq!(serde_json::from_value::<Moment>(json).unwrap(), *m);
        let mark = Mark {
            index: 3,
            step: 1,
            t_ms: 10,
            kind: MarkKind::Reward {
                value: -0.5,
                object: None,
            },
        };
        assert_eq!(
            serde_json::to_value(&mark).unwrap(),
            serde_json::json!({"index": 3, "step": 1, "t_ms": 10, "kind": "reward", "value": -0.5, "object": null})
        );
    }

    /// Checks every moment against the learner alone: an agent of another
    /// seed driven by the logged actions and rewards, which makes no choice
    /// of its own. The Q values, A* and pending update depend on the states,
    /// actions and rewards only, so they must agree whoever chose.
    fn check_against_the_learner(condition: Condition, log: &[Event], moments: &[Moment]) {
        let world = World::get(Variant::Online);
        assert_eq!(moments.len(), log.len(), "{condition}: a moment for every event");
        let mut learner = Agent::new(world, condition, 0x5eed_0f07);
        for (i, (event, moment)) in log.iter().zip(moments).enumerate() {
            match &event.kind {
                EventKind::Reward { value, .. } => {
                    learner.reward_arrived(*value);
                }
                EventKind::Action { .. } => {
                    learner.execute(event.choice().unwrap()).unwrap();
                }
                EventKind::Ready => learner.start_test(),
                _ => {}
            }
            assert_eq!(moment.index, i);
            let q: Vec<f64> = moment.actions.iter().map(|a| a.q).collect();
            assert_eq!(q, learner.q_at_choice(), "{condition} event {i}: Q");
            let a_star: Vec<String> = learner.a_star_at_choice().iter().map(Action::to_string).collect();
            assert_eq!(moment.a_star, a_star, "{condition} event {i}: A*");
            if let Some(u) = learner.pending_update() {
                let note = moment.cycle.as_ref().and_then(|c| c.update.as_ref());
                assert_eq!(
                    note.map(|n| n.q_after),
                    Some(u.q_after),
                    "{condition} event {i}: update"
                );
            }
            if let EventKind::Action {
                action, chosen_by, ..
            } = &event.kind
            {
                let choice = moment.choice.as_ref().unwrap();
                assert_eq!((choice.index, &choice.action), (i, &action.to_string()));
                assert_eq!(choice.chosen_by, *chosen_by, "as logged");
            }
        }
    }

    const NOT_OWN: &str = "logged choice, not the agent's: the agent would have chosen ";

    /// The action events whose `why` says they were not the agent's choice.
    fn not_own(moments: &[Moment]) -> Vec<usize> {
        moments
            .iter()
            .filter(|m| m.event == "action")
            .filter(|m| m.choice.as_ref().unwrap().why.starts_with(NOT_OWN))
            .map(|m| m.index)
            .collect()
    }

    #[test]
    fn every_moment_of_a_simulator_log_is_its_own_agents() {
        let world = World::get(Variant::Online);
        for condition in Condition::ALL {
            let (plan, log) = session(condition, Teacher::Noisy, 21);
            let moments = moments(world, condition, &config(&plan), &log).unwrap();
            check_against_the_learner(condition, &log, &moments);
            assert_eq!(not_own(&moments), Vec::<usize>::new(), "{condition}");
        }
    }

    /// A session of the agent in which every fifth choice (training and
    /// test) is replaced by another action of the state, `a_star` and
    /// `chosen_by` kept: the log, and each replaced event with the agent's
    /// own choice there.
    fn with_replaced_choices(condition: Condition, seed: u64) -> (Vec<Event>, Vec<(usize, Choice)>) {
        let world = World::get(Variant::Online);
        let mut agent = Agent::new(world, condition, seed);
        let mut log = vec![Event::new(0, 0, EventKind::Start)];
        let mut replaced = Vec::new();
        let (mut n, mut t) = (0, 0);
        let mut act = |agent: &mut Agent, log: &mut Vec<Event>, n: &mut u32, t: u64| {
            let own = agent.choose_now().unwrap();
            let mut choice = own;
            if *n % 5 == 2
                && let Some(other) = world.available(agent.state()).find(|&a| a != own.action)
            {
                choice.action = other;
                replaced.push((log.len(), own));
            }
            log.push(Event::new(*n, t, EventKind::action(choice)));
            let from = agent.state();
            let edge = agent.execute(choice).unwrap().transition;
            *n += 1;
            world.brings_closer(from, &edge)
        };
        for _ in 0..80 {
            if let PreActionPhase::Gaze(objects) = agent.begin_phase() {
                for object in objects.iter() {
                    log.push(Event::new(n, t, EventKind::Gaze { object, ms: 1000 }));
                }
            }
            if let Some(object) = world.available(agent.state()).find_map(|a| a.attention())
                && condition.has_guidance()
                && n % 3 == 0
            {
                agent.guidance_arrived(object);
                log.push(Event::new(n, t, EventKind::Guidance { object }));
            }
            let closer = act(&mut agent, &mut log, &mut n, t);
            // A strong "no" makes the undo learner undo.
            let value = crate::replay::reward(if closer { 0.5 } else { -1.0 });
            agent.reward_arrived(value);
            log.push(Event::new(n, t + 1, EventKind::Reward { value, object: None }));
            t += 1_000;
        }
        log.push(Event::new(n, t, EventKind::Ready));
        agent.start_test();
        let result = loop {
            if let crate::learner::Mode::Tested(result) = agent.mode() {
                break result;
            }
            t += 100;
            act(&mut agent, &mut log, &mut n, t);
        };
        let end = EventKind::TestEnd {
            outcome: result.outcome,
            steps: result.steps,
            score: crate::learner::score(world.shortest_solution(), result, 0),
        };
        log.push(Event::new(n, t, end));
        (log, replaced)
    }

    #[test]
    fn a_choice_replaced_by_another_legal_action_is_applied_as_logged_and_said() {
        let world = World::get(Variant::Online);
        for condition in Condition::ALL {
            let seed = 13;
            let config = SessionConfig {
                seed,
                ..SessionConfig::default()
            };
            let (log, replaced) = with_replaced_choices(condition, seed);
            assert!(replaced.len() > 10, "{condition}: {}", replaced.len());
            // Not the agent's log: verification refuses it at the first
            // replaced choice.
            let refused = Replay::verified_log(world, condition, &config, &log).unwrap_err();
            assert_eq!(refused.index, replaced[0].0, "{condition}: {refused}");
            let moments = moments(world, condition, &config, &log).unwrap();
            check_against_the_learner(condition, &log, &moments);
            // Exactly the replaced choices are said not to be the agent's,
            // each with the agent's own; the agent's RNG then goes on as
            // it would have, so its later choices are its own again.
            let indices: Vec<usize> = replaced.iter().map(|&(i, _)| i).collect();
            assert_eq!(not_own(&moments), indices, "{condition}");
            for &(i, own) in &replaced {
                let why = &moments[i].choice.as_ref().unwrap().why;
                let a_star = moments[i - 1].a_star.join(", ");
                assert_eq!(*why, format!("{NOT_OWN}{}; A* = {{{a_star}}}", describe(own)));
            }
        }
    }

    #[test]
    fn a_bot_whose_choices_are_its_own_has_a_mind_at_every_event() {
        let world = World::get(Variant::Online);
        for condition in Condition::ALL {
            for seed in 0..4 {
                let config = SessionConfig {
                    seed,
                    ..SessionConfig::default()
                };
                let log = simulate::own_choices(world, condition, seed, 150);
                // The world takes it, the agent does not.
                Replay::log(world, condition, &log).unwrap();
                assert!(Replay::verified_log(world, condition, &config, &log).is_err());
                let mut mind = Mind::new(world, condition, &config);
                for event in &log {
                    mind.push(event).unwrap();
                }
                assert_eq!(mind.replay().stage(), LogStage::Tested);
                check_against_the_learner(condition, &log, mind.moments());
                let actions = log.iter().filter(|e| e.choice().is_some()).count();
                let said = not_own(mind.moments()).len();
                assert!(said * 2 > actions, "{condition} seed {seed}: {said} of {actions}");
                let k = actions as u32;
                assert_eq!(mind.index_of_step(k), Some(log.len() - 2));
            }
        }
        // The forgery too: a perfect test after no training.
        let forged = simulate::forged_perfect_session(world);
        let moments = moments(world, Condition::Baseline, &SessionConfig::default(), &forged).unwrap();
        check_against_the_learner(Condition::Baseline, &forged, &moments);
        assert!(!not_own(&moments).is_empty());
    }

    #[test]
    fn an_event_that_does_not_replay_stops_the_mind() {
        let world = World::get(Variant::Online);
        let mut mind = Mind::new(world, Condition::Baseline, &SessionConfig::default());
        mind.push(&Event::new(0, 0, EventKind::Start)).unwrap();
        let err = mind.push(&Event::new(0, 1, EventKind::Start)).unwrap_err();
        assert_eq!(err.index, 1);
        assert_eq!(mind.push(&Event::new(0, 2, EventKind::Ready)).unwrap_err(), err);
        assert_eq!(mind.len(), 1);
    }
}
