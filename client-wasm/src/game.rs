//! The game: the participant's session from practice to the score, on a
//! fixed timestep, driving `shared`'s [`Agent`] and logging every event.
//!
//! The browser calls [`Game::push`] from its DOM handlers (and with every
//! network answer) and [`Game::frame`] once per animation frame; the frame
//! drains the queued input, advances game time in fixed steps and lets the
//! outbox send what is due. Nothing here touches the browser: the clock,
//! the storage and the network come in through the traits of [`crate::ports`].
//!
//! One learning cycle, as `docs/kitchen-spec.md` describes it: the agent chooses
//! and the action is logged and executed at once (so feedback during the
//! animation already belongs to it), the action animates for `action_ms`,
//! then the reward window and the next pre-action phase run together (the
//! guidance wait, or one gaze per object); the agent chooses again when both
//! are over. After a goal or a disaster the outcome flashes for the reward
//! window, the kitchen resets and a new trial begins.

use std::collections::VecDeque;

use serde::Serialize;
use serde_json::{Value, json};
use shared::api::SessionView;
use shared::learner::score;
use shared::replay::rebuild_agent;
use shared::{
    Action, Agent, Event, EventKind, HumanReward, LogStage, Mode, Object, Outcome, PreActionPhase, Replay,
    State, TestOutcome, TestResult, World, parse_events,
};

use crate::outbox::{Outbox, Policy};
use crate::ports::{Clock, Network, Reply, Request, RequestKind, Response, Storage};
use crate::scene::{self, Case, Cmd, Flash, View};
use crate::session::PageData;
use crate::strings::Strings;
use crate::teach::{self, Drag, Key, Mark, PressKind, Sent};

/// One update of the game logic: 60 per second of game time.
pub const STEP_MS: f64 = 1000.0 / 60.0;
/// A frame never catches up more than this (a hidden tab simply pauses).
const MAX_CATCH_UP_MS: f64 = 1000.0;
/// The pause before the first action of a trial.
const NEW_TRIAL_MS: f64 = 600.0;
/// The pause between "Sophie is Ready!" and the first test action.
pub const TEST_PAUSE_MS: f64 = 1200.0;
/// The pause between two test actions at the normal pace.
pub const TEST_GAP_MS: f64 = 250.0;
/// The longest the test is shown, from "Sophie is Ready!" to the score
/// (plus one frame): an agent that has not learned walks to the step cap,
/// and a participant should not wait minutes for it.
pub const TEST_SHOWN_MAX_MS: f64 = 20_000.0;
/// How long the test's goal or disaster flashes over the score.
const TEST_FLASH_MS: f64 = 1500.0;

/// How long each step of a test of `steps` steps is shown (its animation
/// and the gap after it), the rule of `docs/devices.md`: the normal pace,
/// `action_ms` + [`TEST_GAP_MS`], when the whole walk fits in
/// [`TEST_SHOWN_MAX_MS`] after the pause; else the steps share what is left
/// equally (188 ms each for the 100-step cap). Only the display's pace
/// depends on it: the steps and their order are the agent's.
pub fn test_step_ms(action_ms: u32, steps: u32) -> f64 {
    let normal = f64::from(action_ms) + TEST_GAP_MS;
    if steps == 0 {
        return normal;
    }
    normal.min((TEST_SHOWN_MAX_MS - TEST_PAUSE_MS) / f64::from(steps))
}

/// How the test is shown: step k (from 0) begins at `origin + k *
/// per_step_ms` and animates for `act_ms`. One origin for all steps, so the
/// frames' rounding does not add up over a hundred of them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TestPace {
    origin: f64,
    per_step_ms: f64,
    act_ms: f64,
}

/// A finger down, not yet moved: guidance at `at` if it stays.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LongPress {
    x: f64,
    y: f64,
    at: f64,
}

/// Whether game time `t` has come to `at` (game time is a sum of fixed
/// steps, so it may fall short of a round number by a rounding error).
fn reached(t: f64, at: f64) -> bool {
    t + 1e-6 >= at
}

/// Something that happened outside the game: a DOM event or a network answer.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// A pointer button went down at canvas coordinates (800x600); `touch`
    /// for a finger (a long press is then guidance).
    PointerDown {
        x: f64,
        y: f64,
        button: i16,
        alt: bool,
        touch: bool,
    },
    /// A key pressed while the kitchen has the keyboard focus.
    Key(Key),
    PointerMove {
        x: f64,
        y: f64,
    },
    PointerUp {
        x: f64,
        y: f64,
    },
    PointerCancel,
    PointerLeave,
    /// The Start button.
    Start,
    /// The "Sophie is Ready!" button.
    Ready,
    /// The page is being hidden or unloaded.
    PageHidden,
    Response(Response),
}

/// Where the participant is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GameStage {
    /// Waiting for the server's log of this session.
    Loading,
    /// Before Start: messages can be tried and reach no agent.
    Practice,
    Training,
    /// After "Sophie is Ready!": the agent acts greedily, nobody teaches.
    Testing,
    /// The test is over; the score is shown.
    Finished,
    /// The log cannot be resumed (a bug); nothing more happens.
    Broken,
}

impl GameStage {
    pub fn name(self) -> &'static str {
        match self {
            GameStage::Loading => "loading",
            GameStage::Practice => "practice",
            GameStage::Training => "training",
            GameStage::Testing => "testing",
            GameStage::Finished => "finished",
            GameStage::Broken => "broken",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    Idle,
    /// The reward window and the pre-action phase.
    Wait {
        since: f64,
        until: f64,
        gaze: Vec<Object>,
        gazed: usize,
    },
    /// An action animating.
    Act {
        since: f64,
        until: f64,
        action: Action,
        from: State,
        to: State,
        outcome: Outcome,
    },
    /// "Goal!" or "Disaster" over the terminal state.
    Flash {
        since: f64,
        until: f64,
        flash: Flash,
    },
}

impl Phase {
    fn name(&self) -> &'static str {
        match self {
            Phase::Idle => "idle",
            Phase::Wait { .. } => "wait",
            Phase::Act { .. } => "act",
            Phase::Flash { .. } => "flash",
        }
    }
}

/// A button's state on the page.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Button {
    Hidden,
    Disabled,
    Enabled,
}

/// What the page around the canvas shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Ui {
    pub start: Button,
    pub ready: Button,
    /// The score line, once there is a score.
    pub score: Option<String>,
    /// The scene in words (the text alternative).
    pub description: String,
    /// How to teach with the keyboard (the canvas's description).
    pub keys: String,
    /// Whether the link to the survey may appear: the whole log is acknowledged.
    pub survey: bool,
    /// A problem to show the participant, if any.
    pub problem: Option<String>,
}

/// A message the participant sent, for the debug view.
#[derive(Debug, Clone, PartialEq, Serialize)]
struct RewardNote {
    value: f64,
    object: Option<Object>,
    step: u32,
    practice: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
struct GuidanceNote {
    object: Object,
    seen: bool,
    step: u32,
    practice: bool,
}

/// The participant's game.
pub struct Game<C: Clock, S: Storage, N: Network> {
    clock: C,
    storage: S,
    net: N,
    page: PageData,
    world: &'static World,
    agent: Agent<'static>,
    outbox: Outbox,
    inputs: VecDeque<Input>,
    stage: GameStage,
    phase: Phase,
    /// Game time: milliseconds since the session began, on the log's clock.
    t: f64,
    last_frame: Option<f64>,
    acc: f64,
    /// The state on screen (the terminal state while an outcome flashes).
    shown: State,
    actions: u32,
    trial: u32,
    start_t: Option<u64>,
    ready_t: Option<u64>,
    /// Game time before which the next training action may not come: the
    /// server refuses actions closer together than `action_ms`, also across
    /// a reload that happened during an action's animation.
    next_action_at: f64,
    result: Option<(TestResult, u32)>,
    test_pace: Option<TestPace>,
    drag: Option<Drag>,
    sent: Vec<Sent>,
    marks: Vec<Mark>,
    pointer: Option<(f64, f64)>,
    /// A finger's press that becomes guidance if held still long enough.
    long_press: Option<LongPress>,
    /// The object the keyboard highlights.
    selected: Option<Object>,
    /// Whether the participant teaches by touch (their last press was a
    /// finger's): the hints then say so.
    touch: bool,
    boot_asked: bool,
    boot_failures: u32,
    boot_retry_at: f64,
    rewards: Vec<RewardNote>,
    guidance: Vec<GuidanceNote>,
    problem: Option<String>,
    updates: u64,
}

impl<C: Clock, S: Storage, N: Network> Game<C, S, N> {
    /// A game for the page's session; it asks the server for the session's
    /// log first and resumes from it.
    pub fn new(page: PageData, clock: C, storage: S, mut net: N) -> Self {
        let world = World::get(page.variant);
        let policy = Policy {
            batch_interval_ms: f64::from(page.config.batch_interval_ms),
            ..Policy::default()
        };
        let key = format!("sophie-outbox-{}", page.session_id);
        let outbox = Outbox::restore(key, &storage, policy, page.config.seed);
        net.send(Request::GetSession);
        Game {
            clock,
            storage,
            net,
            agent: Agent::new(world, page.condition, page.config.seed),
            page,
            world,
            outbox,
            inputs: VecDeque::new(),
            stage: GameStage::Loading,
            phase: Phase::Idle,
            t: 0.0,
            last_frame: None,
            acc: 0.0,
            shown: State::INITIAL,
            actions: 0,
            trial: 0,
            start_t: None,
            ready_t: None,
            next_action_at: 0.0,
            result: None,
            test_pace: None,
            drag: None,
            sent: Vec::new(),
            marks: Vec::new(),
            pointer: None,
            long_press: None,
            selected: None,
            touch: false,
            boot_asked: true,
            boot_failures: 0,
            boot_retry_at: 0.0,
            rewards: Vec::new(),
            guidance: Vec::new(),
            problem: None,
            updates: 0,
        }
    }

    /// Queues an input for the next frame.
    pub fn push(&mut self, input: Input) {
        self.inputs.push_back(input);
    }

    pub fn stage(&self) -> GameStage {
        self.stage
    }

    pub fn net(&mut self) -> &mut N {
        &mut self.net
    }

    pub fn outbox(&self) -> &Outbox {
        &self.outbox
    }

    pub fn agent(&self) -> &Agent<'static> {
        &self.agent
    }

    /// Game time in milliseconds.
    pub fn time_ms(&self) -> f64 {
        self.t
    }

    /// One animation frame: drains the input queue, then advances the game
    /// in fixed steps by the time elapsed on the clock.
    pub fn frame(&mut self) {
        let now = self.clock.now_ms();
        let elapsed = self.last_frame.map_or(0.0, |last| (now - last).max(0.0));
        self.last_frame = Some(now);
        self.acc += elapsed.min(MAX_CATCH_UP_MS);
        while let Some(input) = self.inputs.pop_front() {
            self.handle(input);
        }
        while self.acc >= STEP_MS {
            self.acc -= STEP_MS;
            self.t += STEP_MS;
            self.update();
        }
        self.outbox.persist(&mut self.storage);
    }

    fn t_ms(&self) -> u64 {
        self.t.floor() as u64
    }

    fn log(&mut self, kind: EventKind) {
        let event = Event::new(self.actions, self.t_ms(), kind);
        self.outbox.push(event);
    }

    fn handle(&mut self, input: Input) {
        match input {
            Input::PointerDown {
                x,
                y,
                button,
                alt,
                touch,
            } => {
                self.pointer = Some((x, y));
                self.touch = touch;
                if !self.takes_messages() {
                    return;
                }
                if touch && self.page.condition.has_guidance() {
                    self.long_press = Some(LongPress {
                        x,
                        y,
                        at: self.t + teach::LONG_PRESS_MS,
                    });
                }
                match teach::press_kind(button, alt) {
                    Some(PressKind::Guidance) => {
                        if self.page.condition.has_guidance()
                            && let Some(object) = self.object_at(x, y)
                        {
                            self.guide(object);
                        }
                    }
                    Some(PressKind::Feedback) => {
                        let about = if self.page.config.object_rewards {
                            self.object_at(x, y)
                        } else {
                            None
                        };
                        self.drag = Some(Drag {
                            x0: x,
                            y0: y,
                            y,
                            about,
                        });
                    }
                    None => {}
                }
            }
            Input::PointerMove { x, y } => {
                self.pointer = Some((x, y));
                if let Some(press) = self.long_press
                    && (press.x - x).hypot(press.y - y) > teach::LONG_PRESS_SLOP_PX
                {
                    self.long_press = None;
                }
                if let Some(drag) = &mut self.drag {
                    drag.y = y;
                }
            }
            Input::PointerUp { x, y } => {
                self.pointer = Some((x, y));
                self.long_press = None;
                if let Some(mut drag) = self.drag.take() {
                    drag.y = y;
                    if self.takes_messages() && drag.value().abs() >= teach::MIN_VALUE {
                        self.reward(drag);
                    }
                }
            }
            Input::PointerCancel => {
                self.drag = None;
                self.long_press = None;
            }
            Input::Key(key) => self.key(key),
            Input::PointerLeave => self.pointer = None,
            Input::Start => {
                if self.stage == GameStage::Practice {
                    self.start();
                }
            }
            Input::Ready => {
                if self.stage == GameStage::Training {
                    self.ready();
                }
            }
            Input::PageHidden => {
                if self.stage != GameStage::Loading {
                    self.outbox.beacon_all(self.t, &mut self.net);
                }
                self.outbox.persist(&mut self.storage);
            }
            Input::Response(response) => self.on_response(response),
        }
    }

    /// The keyboard's way to teach: the same messages as the pointer's.
    fn key(&mut self, key: Key) {
        if !self.takes_messages() {
            return;
        }
        match key {
            Key::Feedback { positive, strong } => {
                let about = self.selected.filter(|_| self.page.config.object_rewards);
                let (x, y) = self
                    .selected
                    .and_then(|o| self.box_of(o))
                    .unwrap_or((scene::WIDTH / 2.0, scene::HEIGHT / 2.0));
                let value = teach::key_feedback_value(positive, strong);
                let y0 = y + value * teach::FULL_SCALE_PX / 2.0;
                self.reward(Drag {
                    x0: x,
                    y0,
                    y: y0 - value * teach::FULL_SCALE_PX,
                    about,
                });
            }
            Key::NextObject | Key::PreviousObject => {
                let objects: Vec<Object> = scene::hit_boxes(&self.view("", "", ""))
                    .into_iter()
                    .map(|(o, _)| o)
                    .collect();
                if objects.is_empty() {
                    return;
                }
                let n = objects.len();
                let at = self.selected.and_then(|s| objects.iter().position(|&o| o == s));
                let next = match (at, key == Key::NextObject) {
                    (None, true) => 0,
                    (None, false) => n - 1,
                    (Some(i), true) => (i + 1) % n,
                    (Some(i), false) => (i + n - 1) % n,
                };
                self.selected = Some(objects[next]);
            }
            Key::Guide => {
                if self.page.condition.has_guidance()
                    && let Some(object) = self.selected
                {
                    self.guide(object);
                }
            }
            Key::Clear => self.selected = None,
        }
    }

    /// The centre of an object's box on screen.
    fn box_of(&self, object: Object) -> Option<(f64, f64)> {
        scene::hit_boxes(&self.view("", "", ""))
            .into_iter()
            .find(|(o, _)| *o == object)
            .map(|(_, r)| r.centre())
    }

    /// A finger held still on an object long enough guides Sophie to it.
    fn long_press_due(&mut self) {
        let Some(press) = self.long_press else {
            return;
        };
        if !reached(self.t, press.at) {
            return;
        }
        self.long_press = None;
        if self.takes_messages()
            && let Some(object) = self.object_at(press.x, press.y)
        {
            // Guidance, not feedback: the press sends nothing more.
            self.drag = None;
            self.guide(object);
        }
    }

    fn takes_messages(&self) -> bool {
        matches!(self.stage, GameStage::Practice | GameStage::Training)
    }

    fn reward(&mut self, drag: Drag) {
        let value = drag.value();
        let Ok(reward) = HumanReward::try_from(value) else {
            return;
        };
        self.sent.push(Sent {
            x: drag.x0,
            y: drag.y0,
            value,
            about: drag.about,
            at: self.t,
        });
        let practice = self.stage == GameStage::Practice;
        if !practice {
            self.agent.reward_arrived(reward);
            self.log(EventKind::Reward {
                value: reward,
                object: drag.about,
            });
        }
        self.rewards.push(RewardNote {
            value,
            object: drag.about,
            step: self.actions,
            practice,
        });
    }

    fn guide(&mut self, object: Object) {
        self.marks.push(Mark { object, at: self.t });
        let practice = self.stage == GameStage::Practice;
        let seen = if practice {
            false
        } else {
            let seen = self.agent.guidance_arrived(object);
            self.log(EventKind::Guidance { object });
            seen
        };
        self.guidance.push(GuidanceNote {
            object,
            seen,
            step: self.actions,
            practice,
        });
    }

    fn start(&mut self) {
        self.log(EventKind::Start);
        self.start_t = Some(self.t_ms());
        self.stage = GameStage::Training;
        self.trial = 1;
        self.drag = None;
        self.long_press = None;
        self.marks.clear();
        self.sent.clear();
        self.outbox.flush();
        self.start_wait(true);
    }

    fn ready(&mut self) {
        self.log(EventKind::Ready);
        self.ready_t = Some(self.t_ms());
        self.agent.start_test();
        self.stage = GameStage::Testing;
        self.shown = self.world.state(self.agent.state());
        self.drag = None;
        self.long_press = None;
        self.selected = None;
        self.marks.clear();
        self.pace_test();
        self.test_goes_on();
        self.outbox.flush();
    }

    /// Sets the test's pace by its length: the walk is the agent's greedy
    /// one, so a copy of the agent walks it first. From the pause on, the
    /// rest of the test takes at most [`TEST_SHOWN_MAX_MS`].
    fn pace_test(&mut self) {
        let (done, total) = match self.agent.mode() {
            Mode::Testing { steps } => (steps, self.agent.clone().run_test().steps),
            Mode::Tested(result) => (result.steps, result.steps),
            Mode::Training => (0, 0),
        };
        let remaining = total.saturating_sub(done);
        let action_ms = self.page.config.action_ms;
        let per_step_ms = test_step_ms(action_ms, remaining);
        let normal = f64::from(action_ms) + TEST_GAP_MS;
        self.test_pace = Some(TestPace {
            origin: self.t + TEST_PAUSE_MS - f64::from(done) * per_step_ms,
            per_step_ms,
            act_ms: per_step_ms * f64::from(action_ms) / normal,
        });
    }

    /// A wait without a pre-action phase (in the test).
    fn pause(&mut self, ms: f64) {
        self.phase = Phase::Wait {
            since: self.t,
            until: self.t + ms,
            gaze: Vec::new(),
            gazed: 0,
        };
    }

    /// In the test: the score once the agent is done, else a pause until
    /// the next step's turn.
    fn test_goes_on(&mut self) {
        match self.agent.mode() {
            Mode::Tested(result) => self.finish(result),
            Mode::Testing { steps } => {
                let pace = self.test_pace.expect("the test is paced when it begins");
                let at = pace.origin + f64::from(steps) * pace.per_step_ms;
                self.pause((at - self.t).max(0.0));
            }
            Mode::Training => self.phase = Phase::Idle,
        }
    }

    /// "Goal!" or "Disaster" over the scene for `ms`.
    fn show_flash(&mut self, flash: Flash, ms: f64) {
        self.phase = Phase::Flash {
            since: self.t,
            until: self.t + ms,
            flash,
        };
    }

    /// Starts the reward window and the pre-action phase together.
    fn start_wait(&mut self, new_trial: bool) {
        let config = self.page.config;
        let (gaze, pre_ms) = match self.agent.begin_phase() {
            PreActionPhase::None => (Vec::new(), 0.0),
            PreActionPhase::AwaitGuidance => (Vec::new(), f64::from(config.guidance_wait_ms)),
            PreActionPhase::Gaze(objects) => {
                let ms = objects.len() as f64 * f64::from(config.gaze_ms_per_object);
                (objects.to_vec(), ms)
            }
        };
        let least = if new_trial {
            NEW_TRIAL_MS
        } else {
            f64::from(config.reward_window_ms)
        };
        self.phase = Phase::Wait {
            since: self.t,
            until: (self.t + least.max(pre_ms)).max(self.next_action_at),
            gaze,
            gazed: 0,
        };
        self.log_due_gazes();
    }

    fn update(&mut self) {
        self.updates += 1;
        match self.stage {
            GameStage::Loading => {
                if !self.boot_asked && self.t >= self.boot_retry_at {
                    self.boot_asked = true;
                    self.net.send(Request::GetSession);
                }
                return;
            }
            GameStage::Training | GameStage::Testing | GameStage::Finished => self.update_phase(),
            GameStage::Practice | GameStage::Broken => {}
        }
        self.long_press_due();
        let t = self.t;
        self.sent.retain(|s| t - s.at < teach::AFTERGLOW_MS);
        self.marks.retain(|m| t - m.at < teach::MARK_MS);
        self.outbox.tick(self.t, &mut self.net);
    }

    /// Logs each gaze of the pre-action phase as it begins.
    fn log_due_gazes(&mut self) {
        let t = self.t;
        let per = f64::from(self.page.config.gaze_ms_per_object);
        let Phase::Wait {
            since, gaze, gazed, ..
        } = &mut self.phase
        else {
            return;
        };
        let mut due = Vec::new();
        while *gazed < gaze.len() && reached(t, *since + *gazed as f64 * per) {
            due.push(gaze[*gazed]);
            *gazed += 1;
        }
        for object in due {
            self.log(EventKind::Gaze {
                object,
                ms: self.page.config.gaze_ms_per_object,
            });
        }
    }

    fn update_phase(&mut self) {
        let t = self.t;
        match &mut self.phase {
            Phase::Idle => {}
            Phase::Wait { until, .. } => {
                let done = reached(t, *until);
                self.log_due_gazes();
                if done {
                    self.act();
                }
            }
            Phase::Act {
                until, to, outcome, ..
            } => {
                if reached(t, *until) {
                    let (to, outcome) = (*to, *outcome);
                    self.after_action(to, outcome);
                }
            }
            Phase::Flash { until, .. } => {
                if reached(t, *until) {
                    self.after_flash();
                }
            }
        }
    }

    /// "Choose now": the agent picks, the action is logged and executed,
    /// and its animation starts.
    fn act(&mut self) {
        if self.stage == GameStage::Testing
            && let Mode::Tested(result) = self.agent.mode()
        {
            self.finish(result);
            return;
        }
        let Some(choice) = self.agent.choose_now() else {
            self.phase = Phase::Idle;
            return;
        };
        let from = self.world.state(self.agent.state());
        self.log(EventKind::action(choice));
        self.next_action_at = self.t + f64::from(self.page.config.action_ms);
        let step = match self.agent.execute(choice) {
            Ok(step) => step,
            Err(e) => {
                self.broken(format!("the agent chose an unavailable action: {e}"));
                return;
            }
        };
        self.actions += 1;
        let animation_ms = match (self.stage, self.test_pace) {
            (GameStage::Testing, Some(pace)) => pace.act_ms,
            _ => f64::from(self.page.config.action_ms),
        };
        self.phase = Phase::Act {
            since: self.t,
            until: self.t + animation_ms,
            action: choice.action,
            from,
            to: step.observation,
            outcome: step.outcome,
        };
    }

    fn after_action(&mut self, to: State, outcome: Outcome) {
        self.shown = to;
        let flash = match outcome {
            Outcome::Continue => None,
            Outcome::Goal => Some(Flash::Goal),
            Outcome::Disaster => Some(Flash::Disaster),
        };
        if self.stage == GameStage::Testing {
            self.test_goes_on();
            return;
        }
        match flash {
            None => self.start_wait(false),
            Some(flash) => {
                // Optional claims the server checks against its replay.
                self.log(if flash == Flash::Goal {
                    EventKind::Goal
                } else {
                    EventKind::Disaster
                });
                self.outbox.flush();
                self.show_flash(flash, f64::from(self.page.config.reward_window_ms));
            }
        }
    }

    fn after_flash(&mut self) {
        if self.stage != GameStage::Training {
            self.phase = Phase::Idle;
            return;
        }
        self.shown = self.world.state(self.world.initial());
        self.trial += 1;
        self.log(EventKind::TrialStart);
        self.outbox.flush();
        self.start_wait(true);
    }

    /// The test is over: log the result and the score.
    fn finish(&mut self, result: TestResult) {
        let minutes = match (self.start_t, self.ready_t) {
            (Some(start), Some(ready)) => ready.saturating_sub(start) / 60_000,
            _ => 0,
        };
        let points = score(self.world.shortest_solution(), result, minutes);
        self.log(EventKind::TestEnd {
            outcome: result.outcome,
            steps: result.steps,
            score: points,
        });
        self.outbox.flush();
        self.finished(result, points);
    }

    fn finished(&mut self, result: TestResult, points: u32) {
        self.result = Some((result, points));
        self.stage = GameStage::Finished;
        match result.outcome {
            TestOutcome::Goal => self.show_flash(Flash::Goal, TEST_FLASH_MS),
            TestOutcome::Disaster => self.show_flash(Flash::Disaster, TEST_FLASH_MS),
            TestOutcome::Truncated => self.phase = Phase::Idle,
        }
    }

    fn broken(&mut self, why: String) {
        self.problem = Some(why);
        self.stage = GameStage::Broken;
        self.phase = Phase::Idle;
    }

    fn on_response(&mut self, response: Response) {
        match response.to {
            RequestKind::GetSession => {
                let view = response
                    .result
                    .ok()
                    .filter(|reply| reply.status == 200)
                    .and_then(|reply| serde_json::from_str::<SessionView>(&reply.body).ok());
                if self.stage == GameStage::Loading {
                    self.boot_asked = false;
                    match view {
                        Some(view) => self.resume(view),
                        None => {
                            self.boot_failures += 1;
                            let wait = (500.0 * f64::from(1u32 << self.boot_failures.min(4))).min(8000.0);
                            self.boot_retry_at = self.t + wait;
                        }
                    }
                } else {
                    self.outbox.on_session(view.map(|v| v.next_seq).ok_or(()), self.t);
                }
            }
            RequestKind::PostEvents { seq } => {
                let result: Result<&Reply, ()> = response.result.as_ref().map_err(|_| ());
                self.outbox.on_posted(seq, result, self.t);
            }
        }
    }

    /// Resumes from the server's log and whatever this browser still holds
    /// unacknowledged: the agent is rebuilt by replaying them all.
    fn resume(&mut self, view: SessionView) {
        let stored = match parse_events(&view.events) {
            Ok(events) => events,
            Err(e) => return self.broken(format!("the server's log does not parse: {e}")),
        };
        self.outbox.reconcile(view.next_seq);
        let mut log = stored.clone();
        log.extend(self.outbox.pending().cloned());
        let replayed = match Replay::log(self.world, self.page.condition, &log) {
            Ok(r) => r,
            Err(_) => {
                // What this browser kept does not follow the server's log
                // (it cannot be sent either): carry on from the server's.
                self.outbox.discard_pending();
                log = stored;
                match Replay::log(self.world, self.page.condition, &log) {
                    Ok(r) => r,
                    Err(e) => return self.broken(format!("the log does not replay: {e}")),
                }
            }
        };
        let agent = match rebuild_agent(self.world, self.page.condition, self.page.config.seed, &log) {
            Ok(agent) => agent,
            Err(e) => return self.broken(format!("the agent cannot be rebuilt: {e}")),
        };
        let (replay, steps) = replayed;
        self.agent = agent;
        self.actions = replay.next_step();
        self.trial = 1 + steps
            .iter()
            .filter(|r| r.stage == LogStage::Training && r.outcome.is_some_and(|o| o != Outcome::Continue))
            .count() as u32;
        if let Some(last) = log.last() {
            // Time never goes back: carry on from the last logged moment.
            self.t = self.t.max(last.t_ms as f64);
        }
        let mut test_end = None;
        for event in &log {
            if event.choice().is_some() {
                self.next_action_at = event.t_ms as f64 + f64::from(self.page.config.action_ms);
            }
            match event.kind {
                EventKind::Start => self.start_t = Some(event.t_ms),
                EventKind::Ready => self.ready_t = Some(event.t_ms),
                EventKind::TestEnd {
                    outcome,
                    steps,
                    score,
                } => test_end = Some((TestResult { outcome, steps }, score)),
                _ => {}
            }
        }
        self.shown = self.world.state(self.agent.state());
        match replay.stage() {
            LogStage::Consented => self.stage = GameStage::Practice,
            LogStage::Training => {
                self.stage = GameStage::Training;
                self.start_wait(true);
            }
            LogStage::Testing => {
                self.stage = GameStage::Testing;
                self.pace_test();
                self.test_goes_on();
            }
            LogStage::Tested => {
                let (result, points) = test_end.expect("a tested log ends with test_end");
                self.finished(result, points);
                self.phase = Phase::Idle;
            }
        }
    }

    fn view_parts(&self) -> (State, State, Option<Action>, f64) {
        match &self.phase {
            Phase::Act {
                since,
                until,
                action,
                from,
                to,
                ..
            } => (
                *from,
                *to,
                Some(*action),
                ((self.t - since) / (until - since)).clamp(0.0, 1.0),
            ),
            _ => (self.shown, self.shown, None, 1.0),
        }
    }

    fn gaze_now(&self) -> Option<Object> {
        match &self.phase {
            Phase::Wait { since, gaze, .. } if !gaze.is_empty() => {
                let per = f64::from(self.page.config.gaze_ms_per_object);
                let i = ((self.t - since) / per).floor();
                (i >= 0.0 && (i as usize) < gaze.len()).then(|| gaze[i as usize])
            }
            _ => None,
        }
    }

    fn view<'a>(&'a self, header_left: &'a str, header_right: &'a str, footer: &'a str) -> View<'a> {
        let (from, to, action, progress) = self.view_parts();
        let flash = match &self.phase {
            Phase::Flash { since, until, flash } => {
                let p = (self.t - since) / (until - since);
                Some((*flash, (1.0 - (p - 0.7).max(0.0) / 0.3).clamp(0.0, 1.0)))
            }
            _ => None,
        };
        let mut view = View {
            variant: self.page.variant,
            from,
            to,
            action,
            progress,
            gaze: self.gaze_now(),
            flash,
            drag: self.drag,
            sent: &self.sent,
            marks: &self.marks,
            hover: None,
            now: self.t,
            header_left,
            header_right,
            footer,
            practice: self.stage == GameStage::Practice,
            strings: &self.page.strings,
        };
        if self.takes_messages() {
            view.hover = self.selected;
        }
        if self.page.config.object_rewards && self.takes_messages() && view.hover.is_none() {
            view.hover = self.pointer.and_then(|(x, y)| scene::object_at(&view, x, y));
        }
        view
    }

    fn object_at(&self, x: f64, y: f64) -> Option<Object> {
        scene::object_at(&self.view("", "", ""), x, y)
    }

    /// A message of the page's strings.
    fn say(&self, id: &str) -> String {
        self.page.strings.get(id).to_owned()
    }

    /// A message with its placeholders filled.
    fn say_with(&self, id: &str, args: &[(&str, &str)]) -> String {
        self.page.strings.format(id, args)
    }

    fn object_words(&self, object: Object, case: Case) -> String {
        scene::object_words(&self.page.strings, object, case)
    }

    fn texts(&self) -> (String, String, String) {
        let guidance = self.page.condition.has_guidance();
        let strings = &self.page.strings;
        match self.stage {
            GameStage::Loading => (
                self.say("game-loading"),
                String::new(),
                self.say("game-loading-footer"),
            ),
            GameStage::Practice => (
                self.say("game-practice"),
                self.say("game-practice-not-learning"),
                self.say(match (guidance, self.touch) {
                    (true, false) => "game-practice-hint-mouse",
                    (true, true) => "game-practice-hint-touch",
                    (false, _) => "game-practice-hint",
                }),
            ),
            GameStage::Training => {
                let footer = match &self.phase {
                    Phase::Act { action, .. } => self.say_with(
                        "game-training-acts",
                        &[("action", &scene::action_words(strings, *action))],
                    ),
                    Phase::Flash {
                        flash: Flash::Goal, ..
                    } => self.say("game-training-goal"),
                    Phase::Flash { .. } => self.say("game-training-disaster"),
                    _ => match self.gaze_now() {
                        Some(o) => self.say_with(
                            "game-training-gaze",
                            &[("object", &self.object_words(o, Case::Accusative))],
                        ),
                        None if guidance => self.say("game-training-deciding-guidance"),
                        None => self.say("game-training-deciding"),
                    },
                };
                (
                    self.say_with(
                        "game-training-status",
                        &[
                            ("trial", &self.trial.to_string()),
                            ("actions", &self.actions.to_string()),
                        ],
                    ),
                    self.say("game-training-learning"),
                    footer,
                )
            }
            GameStage::Testing => {
                let steps = match self.agent.mode() {
                    Mode::Testing { steps } => steps,
                    Mode::Tested(r) => r.steps,
                    Mode::Training => 0,
                };
                let footer = match &self.phase {
                    Phase::Act { action, .. } => self.say_with(
                        "game-test-acts",
                        &[("action", &scene::action_words(strings, *action))],
                    ),
                    _ => self.say("game-test-alone"),
                };
                (
                    self.say_with("game-test-status", &[("step", &steps.to_string())]),
                    self.say("game-test-title"),
                    footer,
                )
            }
            GameStage::Finished => {
                let (result, points) = self.result.expect("finished with a result");
                let points = points.to_string();
                let how = match result.outcome {
                    TestOutcome::Goal => {
                        self.say_with("game-over-goal", &[("steps", &result.steps.to_string())])
                    }
                    TestOutcome::Disaster => self.say("game-over-disaster"),
                    TestOutcome::Truncated => self.say("game-over-truncated"),
                };
                (
                    self.say("game-over"),
                    self.say_with("game-over-score", &[("points", &points)]),
                    self.say_with("game-over-footer", &[("how", &how), ("points", &points)]),
                )
            }
            GameStage::Broken => (
                self.say("game-broken"),
                String::new(),
                self.say("game-broken-footer"),
            ),
        }
    }

    /// Paints the current frame into `out`.
    pub fn draw(&self, out: &mut Vec<Cmd>) {
        let (left, right, footer) = self.texts();
        scene::draw(&self.view(&left, &right, &footer), out);
    }

    /// What the page around the canvas should show.
    pub fn ui(&self) -> Ui {
        let guidance = self.page.condition.has_guidance();
        let start = match self.stage {
            GameStage::Practice => Button::Enabled,
            GameStage::Loading => Button::Disabled,
            _ => Button::Hidden,
        };
        let ready = match self.stage {
            GameStage::Training => Button::Enabled,
            GameStage::Loading | GameStage::Practice => Button::Disabled,
            _ => Button::Hidden,
        };
        let score = self.result.map(|(result, points)| {
            let points = points.to_string();
            match result.outcome {
                TestOutcome::Goal => self.say_with(
                    "game-score-goal",
                    &[("points", &points), ("steps", &result.steps.to_string())],
                ),
                _ => self.say_with("game-score-other", &[("points", &points)]),
            }
        });
        // Sentences of the text alternative, joined with spaces.
        let mut said: Vec<String> = Vec::new();
        match self.stage {
            GameStage::Loading => said.push(self.say("game-describe-loading")),
            GameStage::Practice => said.push(self.say("game-describe-practice")),
            GameStage::Training => {
                said.push(self.say_with("game-describe-trial", &[("trial", &self.trial.to_string())]))
            }
            GameStage::Testing => said.push(self.say("game-describe-test")),
            GameStage::Finished => said.push(self.say("game-describe-over")),
            GameStage::Broken => {}
        }
        if self.stage != GameStage::Loading {
            said.push(scene::describe(
                &self.page.strings,
                self.page.variant,
                &self.shown,
            ));
        }
        if let Phase::Flash { flash, .. } = self.phase {
            said.push(self.say(if flash == Flash::Goal {
                "game-describe-goal"
            } else {
                "game-describe-disaster"
            }));
        }
        if let Some(o) = self.gaze_now() {
            said.push(self.say_with(
                "game-describe-gaze",
                &[("object", &self.object_words(o, Case::Accusative))],
            ));
        }
        if let Some(o) = self.selected.filter(|_| self.takes_messages()) {
            said.push(self.say_with(
                "game-describe-highlighted",
                &[("object", &self.object_words(o, Case::Nominative))],
            ));
        }
        if let Some(s) = &score {
            said.push(format!("{s}."));
        }
        Ui {
            start,
            ready,
            score,
            description: said.join(" "),
            keys: self.say(if guidance {
                "game-keys-guidance"
            } else if self.page.config.object_rewards {
                "game-keys-object"
            } else {
                "game-keys"
            }),
            survey: self.stage == GameStage::Finished && self.outbox.all_acknowledged(),
            problem: self
                .problem
                .as_ref()
                .map(|why| self.say_with("game-problem", &[("why", why)]))
                .or_else(|| self.delay_notice()),
        }
    }

    /// A calm word when the server has not answered for a while: nothing
    /// is lost, the game keeps trying.
    fn delay_notice(&self) -> Option<String> {
        if self.stage == GameStage::Loading && self.boot_failures >= 3 {
            return Some(self.say("game-notice-unreachable"));
        }
        if self.stage != GameStage::Loading && self.outbox.failures() >= 3 {
            return Some(self.say("game-notice-saving"));
        }
        None
    }

    /// Whether the device's main pointer is a finger (`pointer: coarse`),
    /// before any press says so: the practice hint then speaks of fingers.
    pub fn set_touch(&mut self, touch: bool) {
        self.touch = touch;
    }

    /// The page's words, for the buttons and labels around the canvas.
    pub fn strings(&self) -> &Strings {
        &self.page.strings
    }

    /// A read-only snapshot for tests and debugging (`window.sophie`).
    pub fn debug(&self) -> Value {
        let view = self.view("", "", "");
        let sees = self.world.state(self.agent.state());
        let objects: Vec<Value> = scene::hit_boxes(&view)
            .into_iter()
            .map(|(o, r)| {
                json!({"name": o.name(), "x": r.x, "y": r.y, "w": r.w, "h": r.h,
                       "seen": sees.sees(o)})
            })
            .collect();
        let phase_left = match &self.phase {
            Phase::Wait { until, .. } | Phase::Act { until, .. } | Phase::Flash { until, .. } => {
                (until - self.t).max(0.0)
            }
            Phase::Idle => 0.0,
        };
        json!({
            "stage": self.stage.name(),
            "phase": self.phase.name(),
            "phase_left_ms": phase_left,
            "condition": self.page.condition.name(),
            "variant": self.page.variant.name(),
            "step": self.actions,
            "trial": self.trial,
            "t_ms": self.t_ms(),
            "agent": {"place": sees.agent.name(), "held": sees.held().map(Object::name)},
            "objects": objects,
            "rewards": self.rewards,
            "guidance": self.guidance,
            "marks": self.marks.len(),
            "dragging": self.drag.is_some(),
            "score": self.result.map(|r| r.1),
            "test": self.result.map(|(r, _)| json!({"outcome": r.outcome, "steps": r.steps})),
            "acked_seq": self.outbox.acknowledged_seq(),
            "unacked_events": self.outbox.unacknowledged_events(),
            "all_acknowledged": self.outbox.all_acknowledged(),
            "in_flight": self.outbox.in_flight(),
            "failures": self.outbox.failures(),
            "attempts": self.outbox.attempts(),
            "rejected": self.outbox.rejected(),
            "problem": self.problem,
            "updates": self.updates,
        })
    }
}
