//! Scripted teachers playing whole sessions through the learners: a
//! researcher's power analysis before a study, and the bots of the tests.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::events::{Event, EventKind};
use crate::learner::{
    Agent, ChosenBy, Condition, HumanReward, Mode, PreActionPhase, TestOutcome, TestResult, score,
};
use crate::session::SessionConfig;
use crate::teacher::TeacherProfile;
use crate::world::{Object, Outcome, StateId, World};

/// The presets live with the profiles they are (`teacher`); named here too,
/// where the plans that play them are.
pub use crate::teacher::Teacher;

/// How long things take on the simulated clock, in milliseconds (the
/// defaults are the study's: the score depends on the training minutes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimTiming {
    pub action_ms: u64,
    pub reward_window_ms: u64,
    pub guidance_wait_ms: u64,
    pub gaze_ms_per_object: u64,
}

impl Default for SimTiming {
    fn default() -> Self {
        Self {
            action_ms: 600,
            reward_window_ms: 800,
            guidance_wait_ms: 1500,
            gaze_ms_per_object: 1000,
        }
    }
}

impl From<&SessionConfig> for SimTiming {
    /// A session's own timing: a bot that plays a real session's log keeps
    /// the times the server checks (gaze lengths, the gap between actions).
    fn from(config: &SessionConfig) -> Self {
        Self {
            action_ms: u64::from(config.action_ms),
            reward_window_ms: u64::from(config.reward_window_ms),
            guidance_wait_ms: u64::from(config.guidance_wait_ms),
            gaze_ms_per_object: u64::from(config.gaze_ms_per_object),
        }
    }
}

/// When a simulated session stops training.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StopRule {
    /// Stop after this many training actions at the latest.
    pub max_actions: u32,
    /// Stop once this many checks in a row (one after each finished trial)
    /// bake the cake in the shortest number of actions.
    pub perfect_checks: u32,
}

impl Default for StopRule {
    fn default() -> Self {
        Self {
            max_actions: 5000,
            perfect_checks: 3,
        }
    }
}

/// Everything that defines one simulated session.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    pub condition: Condition,
    /// Who teaches the simulated agent: a valid profile
    /// ([`TeacherProfile::validate`]); message delays are kept within the
    /// reward window.
    pub teacher: TeacherProfile,
    pub seed: u64,
    pub timing: SimTiming,
    pub stop: StopRule,
}

impl Plan {
    /// A session of `condition` taught by the preset `teacher`, on the
    /// study's default timing and stop rule.
    pub fn new(condition: Condition, teacher: Teacher, seed: u64) -> Plan {
        Plan {
            condition,
            teacher: teacher.profile(),
            seed,
            timing: SimTiming::default(),
            stop: StopRule::default(),
        }
    }
}

/// The teacher's own random numbers, separate from the agent's.
const TEACHER_STREAM: u64 = 0x7EAC_4E55;

/// The expert's guidance: the object of attention of a shortest-path action
/// from `state`, when one exists and the agent can see it.
pub fn expert_guidance(world: &World, state: StateId, rng: &mut impl Rng) -> Option<Object> {
    let here = world.state(state);
    // A set of objects as bits, so the teacher does not allocate each cycle.
    let mut candidates = 0u8;
    for edge in world.edges(state) {
        if world.brings_closer(state, edge)
            && let Some(o) = world.action(edge.action).attention()
            && here.sees(o)
        {
            candidates |= 1 << (o as u8);
        }
    }
    if candidates == 0 {
        return None;
    }
    let pick = rng.random_range(0..candidates.count_ones());
    Object::ALL
        .into_iter()
        .filter(|&o| candidates & (1 << (o as u8)) != 0)
        .nth(pick as usize)
}

/// A random object the agent sees in `state` (a teacher's wrong guidance).
fn visible_object(world: &World, state: StateId, rng: &mut impl Rng) -> Option<Object> {
    let here = world.state(state);
    let seen = |o: &Object| world.variant().has(*o) && here.sees(*o);
    let count = Object::ALL.iter().filter(|o| seen(o)).count();
    if count == 0 {
        return None;
    }
    let pick = rng.random_range(0..count);
    Object::ALL.into_iter().filter(|o| seen(o)).nth(pick)
}

/// True with chance `p`; a certain outcome (p ≥ 1 or p ≤ 0) draws no random
/// number, so the presets draw what they always drew.
fn chance(rng: &mut impl Rng, p: f64) -> bool {
    if p >= 1.0 {
        true
    } else if p > 0.0 {
        rng.random_bool(p)
    } else {
        false
    }
}

/// Plays one whole session (Start, training, Ready, test) and returns its log.
pub fn play(world: &World, plan: &Plan) -> Vec<Event> {
    let mut events = Vec::with_capacity(512);
    play_into(world, plan, &mut events);
    events
}

/// As [`play`], into a reused buffer.
pub fn play_into(world: &World, plan: &Plan, events: &mut Vec<Event>) {
    events.clear();
    let mut agent = Agent::new(world, plan.condition, plan.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed ^ TEACHER_STREAM);
    let timing = plan.timing;
    let teacher = &plan.teacher;
    // A message arrives after the animation and before the next choice.
    let latest_delay = timing.reward_window_ms.saturating_sub(1);
    let shortest = world.shortest_solution();
    let mut t = 0u64;
    let mut actions = 0u32;
    let mut streak = 0;
    let mut goals = 0u32;
    let ready_after_goals = teacher.ready_after_goals.round() as u32;
    events.push(Event::new(0, t, EventKind::Start));
    while actions < plan.stop.max_actions {
        let state = agent.state();
        // The objects the agent gazes at, which a teacher may read.
        let mut gazed = 0;
        match agent.begin_phase() {
            PreActionPhase::None => {}
            PreActionPhase::AwaitGuidance => t += timing.guidance_wait_ms,
            PreActionPhase::Gaze(objects) => {
                gazed = objects.len();
                for object in objects.iter() {
                    events.push(Event::new(
                        actions,
                        t,
                        EventKind::Gaze {
                            object,
                            ms: timing.gaze_ms_per_object as u32,
                        },
                    ));
                    t += timing.gaze_ms_per_object;
                }
            }
        }
        if plan.condition.has_guidance() && chance(&mut rng, teacher.guidance_rate_when_gazing(gazed)) {
            let guided = if chance(&mut rng, teacher.guidance_accuracy) {
                expert_guidance(world, state, &mut rng)
            } else {
                visible_object(world, state, &mut rng)
            };
            if let Some(object) = guided {
                agent.guidance_arrived(object);
                events.push(Event::new(actions, t, EventKind::Guidance { object }));
            }
        }
        let choice = agent
            .choose_now()
            .expect("training never stops in a terminal state");
        events.push(Event::new(actions, t, EventKind::action(choice)));
        let edge = agent
            .execute(choice)
            .expect("the agent chose an available action")
            .transition;
        actions += 1;
        t += timing.action_ms;

        let expert = if world.brings_closer(state, &edge) {
            1.0
        } else {
            -1.0
        };
        if chance(&mut rng, teacher.feedback_rate_at(actions - 1)) {
            // The draws in this order: a preset draws only its uncertain ones.
            let mut sign = if chance(&mut rng, 1.0 - teacher.accuracy) {
                -expert
            } else {
                expert
            };
            if sign < 0.0 && chance(&mut rng, teacher.positive_bias) {
                sign = 1.0;
            }
            let size = teacher.reward_size.draw(&mut rng).clamp(0.0, 1.0);
            let value = HumanReward::try_from(sign * size).expect("a size in [0, 1]");
            // A teacher sometimes says what its message is about, as people
            // did with object rewards; they are learned as plain rewards.
            let object = if !chance(&mut rng, teacher.object_reward_rate_at(actions - 1)) {
                None
            } else if edge.outcome == Outcome::Continue
                && chance(&mut rng, 1.0 - teacher.object_reward_accuracy)
            {
                // The object the teacher wants used next, named in a reward.
                expert_guidance(world, edge.next, &mut rng).or(choice.action.attention())
            } else {
                choice.action.attention()
            };
            let delay = (teacher.delay_ms.draw(&mut rng).max(0.0).round() as u64).min(latest_delay);
            agent.reward_arrived(value);
            events.push(Event::new(
                actions,
                t + delay,
                EventKind::Reward { value, object },
            ));
        }
        t += timing.reward_window_ms;

        if edge.outcome == Outcome::Goal {
            goals += 1;
            if ready_after_goals > 0 && goals >= ready_after_goals {
                break;
            }
        }
        if edge.outcome != Outcome::Continue {
            let check = agent.check_test(&mut rng, shortest);
            if check.outcome == TestOutcome::Goal && check.steps == shortest {
                streak += 1;
                if streak >= plan.stop.perfect_checks {
                    break;
                }
            } else {
                streak = 0;
            }
        }
    }
    events.push(Event::new(actions, t, EventKind::Ready));
    let training_minutes = t / 60_000;
    agent.start_test();
    loop {
        if let Mode::Tested(result) = agent.mode() {
            events.push(Event::new(
                actions,
                t,
                EventKind::TestEnd {
                    outcome: result.outcome,
                    steps: result.steps,
                    score: score(shortest, result, training_minutes),
                },
            ));
            break;
        }
        let choice = agent.choose_now().expect("a test in progress can act");
        events.push(Event::new(actions, t, EventKind::action(choice)));
        agent
            .execute(choice)
            .expect("the agent chose an available action");
        actions += 1;
        t += timing.action_ms;
    }
}

/// The forgery the server must refuse: Start, Ready at once, a shortest
/// solution marked greedy, and a perfect score, after no training at all.
/// Every action is legal in the world; none need be the agent's choice, so
/// only a replay that re-runs the session's agent tells it from a real test
/// (`Replay::verifying`, and the tests that prove it refuses this).
pub fn forged_perfect_session(world: &World) -> Vec<Event> {
    let mut log = vec![
        Event::new(0, 0, EventKind::Start),
        Event::new(0, 1, EventKind::Ready),
    ];
    let mut state = world.initial();
    let mut step = 0;
    while let Some(edge) = world.edges(state).iter().find(|e| world.brings_closer(state, e)) {
        let a_star = world.edges(state).len() as u32;
        let action = EventKind::Action {
            action: world.action(edge.action),
            a_star,
            chosen_by: ChosenBy::Greedy,
        };
        log.push(Event::new(step, 1, action));
        step += 1;
        if world.is_terminal(edge.next) {
            break;
        }
        state = edge.next;
    }
    let end = EventKind::TestEnd {
        outcome: TestOutcome::Goal,
        steps: step,
        score: 100,
    };
    log.push(Event::new(step, 1, end));
    log
}

/// A bot whose choices are its own: every action legal in the world (a
/// random one of the state's, with an `a_star` in range and a `chosen_by`
/// its stage and condition allow), rewards of random values, guidance and
/// gaze at random objects, training actions 10 ms apart, and a test whose
/// `test_end` is the walk's own; but no choice need be the agent's. A study
/// that verifies choices refuses its log; a rehearsal with `verify_choices
/// = false` stores it, and the researcher's mind must still explain it.
pub fn own_choices(world: &World, condition: Condition, seed: u64, training_actions: u32) -> Vec<Event> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let objects = world.variant().objects();
    let object = |rng: &mut ChaCha8Rng| objects[rng.random_range(0..objects.len())];
    let mut log = vec![Event::new(0, 0, EventKind::Start)];
    let mut t = 0;
    let mut state = world.initial();
    // A random available action, as the log writes it.
    let act = |state: StateId, chosen_by, rng: &mut ChaCha8Rng| {
        let edges = world.edges(state);
        let edge = edges[rng.random_range(0..edges.len())];
        let kind = EventKind::Action {
            action: world.action(edge.action),
            a_star: rng.random_range(1..=edges.len() as u32),
            chosen_by,
        };
        (edge, kind)
    };
    for step in 0..training_actions {
        t += 10;
        if condition == Condition::GazeGuide && chance(&mut rng, 0.5) {
            let gaze = EventKind::Gaze {
                object: object(&mut rng),
                ms: rng.random_range(1..2_000),
            };
            log.push(Event::new(step, t, gaze));
        }
        // A participant's message is logged in every condition.
        if chance(&mut rng, 0.3) {
            let guidance = EventKind::Guidance {
                object: object(&mut rng),
            };
            log.push(Event::new(step, t, guidance));
        }
        let chosen_by = match rng.random_range(0..3) {
            1 if condition.has_guidance() => ChosenBy::Guidance,
            2 if condition == Condition::Undo => ChosenBy::Undo,
            _ => ChosenBy::Default,
        };
        let (edge, kind) = act(state, chosen_by, &mut rng);
        log.push(Event::new(step, t, kind));
        state = if edge.outcome == Outcome::Continue {
            edge.next
        } else {
            world.initial()
        };
        if chance(&mut rng, 0.7) {
            // Hundredths, which JSON carries exactly.
            let value = HumanReward::try_from(f64::from(rng.random_range(-100..=100)) / 100.0)
                .expect("a reward in [-1, 1]");
            let object = chance(&mut rng, 0.2).then(|| object(&mut rng));
            log.push(Event::new(step + 1, t + 1, EventKind::Reward { value, object }));
        }
    }
    t += 10;
    let training_minutes = t / 60_000;
    log.push(Event::new(training_actions, t, EventKind::Ready));
    let mut state = world.initial();
    let mut steps = 0;
    let outcome = loop {
        t += 10;
        let (edge, kind) = act(state, ChosenBy::Greedy, &mut rng);
        log.push(Event::new(training_actions + steps, t, kind));
        steps += 1;
        match edge.outcome {
            Outcome::Goal => break TestOutcome::Goal,
            Outcome::Disaster => break TestOutcome::Disaster,
            Outcome::Continue if steps >= world.config().test_step_limit => break TestOutcome::Truncated,
            Outcome::Continue => state = edge.next,
        }
    };
    let result = TestResult { outcome, steps };
    let end = EventKind::TestEnd {
        outcome,
        steps,
        score: score(world.shortest_solution(), result, training_minutes),
    };
    log.push(Event::new(training_actions + steps, t, end));
    log
}
