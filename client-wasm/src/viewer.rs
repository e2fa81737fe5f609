//! The researcher's viewer: a stored or live session replayed event by
//! event in the participant's own scene, with the agent's mind beside it.
//!
//! Everything comes from `shared`'s [`Mind`] (the session's agent re-run
//! from its seed), so what is shown is exactly what the agent had. The
//! viewer holds the log, a cursor (an event index; the scene shows the
//! moment right after that event), playing or paused, a speed, and live
//! follow. It takes no input on the canvas and sends nothing anywhere: the
//! page hands it the log and the live batches (`browser.rs`, `viewer.js`).
//!
//! Playback runs on the log's clock (`t_ms`), scaled by the speed, with
//! idle gaps longer than [`MAX_GAP_MS`] shortened to it, so that a
//! participant's pause does not stop the replay for minutes.

use serde_json::{Value, json};
use shared::mind::{Mind, Moment};
use shared::{
    Action, Condition, Event, EventKind, LogStage, Object, Outcome, SessionConfig, State, Variant, World,
    parse_events,
};

use crate::scene::{self, Cmd, Flash, View};
use crate::strings::Strings;
use crate::teach::{self, Mark, Sent};

/// The slowest and the fastest playback.
pub const MIN_SPEED: f64 = 0.25;
pub const MAX_SPEED: f64 = 16.0;
/// Playback shortens a longer gap between two events to this.
pub const MAX_GAP_MS: f64 = 3000.0;
/// A frame never advances playback by more than this much real time.
const MAX_FRAME_MS: f64 = 1000.0;
/// Live follow jumps to the newest event when it is further behind than this.
const LIVE_MAX_LAG_MS: f64 = 10_000.0;
/// Where a feedback message without an object is shown (the game shows it
/// where the pointer was, which the log does not hold).
const FEEDBACK_AT: (f64, f64) = (400.0, 170.0);

/// A JSON document's field as text, or the error naming it.
fn text_field<'v>(doc: &'v Value, name: &str) -> Result<&'v str, String> {
    doc[name]
        .as_str()
        .ok_or_else(|| format!("`{name}` is missing or not text"))
}

/// A JSON document's array field.
fn array_field<'v>(doc: &'v Value, name: &str) -> Result<&'v [Value], String> {
    doc[name]
        .as_array()
        .map(Vec::as_slice)
        .ok_or_else(|| format!("`{name}` is missing or not an array"))
}

/// What appending a live batch did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Appended {
    /// These many new events were added.
    Added(usize),
    /// The viewer held every event of the batch already.
    Stale,
    /// The batch begins after the events held: reload the log (`/log`).
    Gap,
}

impl Appended {
    pub fn name(self) -> &'static str {
        match self {
            Appended::Added(_) => "appended",
            Appended::Stale => "stale",
            Appended::Gap => "reload",
        }
    }
}

/// The viewer's state (no browser in it).
pub struct Viewer {
    session_id: String,
    condition: Condition,
    variant: Variant,
    config: SessionConfig,
    server_stage: Option<String>,
    events: Vec<Event>,
    mind: Mind<'static>,
    /// Playback time of each event: the log's clock with long gaps shortened.
    vt: Vec<f64>,
    cursor: usize,
    /// Playback time now.
    now: f64,
    playing: bool,
    speed: f64,
    live: bool,
    error: Option<String>,
    /// The participant's words in the picture and Sophie's actions
    /// (`data-strings`, as the game has them); the viewer's own are English.
    strings: Strings,
}

impl Viewer {
    /// A viewer with no log yet, showing the picture in `strings`.
    pub fn new(strings: Strings) -> Self {
        let config = SessionConfig::default();
        Self {
            session_id: String::new(),
            condition: Condition::Baseline,
            variant: Variant::Online,
            config,
            server_stage: None,
            events: Vec::new(),
            mind: Mind::new(World::get(Variant::Online), Condition::Baseline, &config),
            vt: Vec::new(),
            cursor: 0,
            now: 0.0,
            playing: false,
            speed: 1.0,
            live: false,
            error: None,
            strings,
        }
    }

    /// Loads (or reloads) a session's log from the JSON of `/log`. The
    /// speed and live follow are kept; a log that stops replaying keeps the
    /// events before the first bad one, and the error says which.
    pub fn load(&mut self, json: &str) -> Result<(), String> {
        // Read field by field from a `Value` (the game parses one too): a
        // derived parser of its own would weigh on the participant's download.
        let doc: Value = serde_json::from_str(json).map_err(|e| format!("the log is not readable: {e}"))?;
        let condition = text_field(&doc, "condition")?
            .parse::<Condition>()
            .map_err(|e| e.to_string())?;
        let variant = text_field(&doc, "variant")?
            .parse::<Variant>()
            .map_err(|e| e.to_string())?;
        // As the game reads `data-config`: the same parser, no other in the build.
        let config: SessionConfig =
            serde_json::from_str(&doc["config"].to_string()).map_err(|e| format!("`config`: {e}"))?;
        let events = parse_events(array_field(&doc, "events")?).map_err(|e| e.to_string())?;
        let cursor = self.cursor;
        self.session_id = doc["session_id"].as_str().unwrap_or_default().to_owned();
        self.condition = condition;
        self.variant = variant;
        self.config = config;
        self.server_stage = doc["stage"].as_str().map(str::to_owned);
        self.events.clear();
        self.vt.clear();
        self.error = None;
        self.mind = Mind::new(World::get(variant), condition, &self.config);
        let result = self.add(events);
        if self.live {
            self.go_live();
        } else {
            self.cursor = cursor.min(self.events.len().saturating_sub(1));
            self.now = self.vt_at(self.cursor);
        }
        result
    }

    /// Appends a live batch (`{"first_event", "events", ...}`) when it
    /// continues the events held.
    pub fn append(&mut self, json: &str) -> Result<Appended, String> {
        let doc: Value = serde_json::from_str(json).map_err(|e| format!("the batch is not readable: {e}"))?;
        let first_event = doc["first_event"]
            .as_u64()
            .ok_or("`first_event` is missing or not a count")? as usize;
        let batch = array_field(&doc, "events")?;
        if let Some(stage) = doc["stage"].as_str() {
            self.server_stage = Some(stage.to_owned());
        }
        let held = self.events.len();
        if first_event > held {
            return Ok(Appended::Gap);
        }
        let new = batch.len().saturating_sub(held - first_event);
        if new == 0 {
            return Ok(Appended::Stale);
        }
        let events = parse_events(&batch[batch.len() - new..]).map_err(|e| e.to_string())?;
        let first_new = self.events.len();
        self.add(events)?;
        if self.live && self.events.len() > first_new {
            let last = self.vt_at(self.events.len() - 1);
            let first = self.vt[first_new];
            if last - self.now > LIVE_MAX_LAG_MS {
                self.now = last;
            } else if self.now > first {
                // Play the new events from their start, a batch behind.
                self.now = first;
            }
            self.follow();
        }
        Ok(Appended::Added(self.events.len() - first_new))
    }

    fn add(&mut self, events: Vec<Event>) -> Result<(), String> {
        for event in events {
            if let Err(e) = self.mind.push(&event) {
                let message = e.to_string();
                self.error = Some(message.clone());
                return Err(message);
            }
            let vt = match (self.events.last(), self.vt.last()) {
                (Some(last), Some(&vt)) => vt + (event.t_ms.saturating_sub(last.t_ms) as f64).min(MAX_GAP_MS),
                _ => event.t_ms as f64,
            };
            self.vt.push(vt);
            self.events.push(event);
        }
        Ok(())
    }

    fn vt_at(&self, index: usize) -> f64 {
        self.vt.get(index).copied().unwrap_or(0.0)
    }

    pub fn events(&self) -> &[Event] {
        &self.events
    }

    pub fn mind(&self) -> &Mind<'static> {
        &self.mind
    }

    pub fn cursor(&self) -> usize {
        self.cursor
    }

    pub fn is_playing(&self) -> bool {
        self.playing
    }

    pub fn is_live(&self) -> bool {
        self.live
    }

    pub fn speed(&self) -> f64 {
        self.speed
    }

    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// The moment at the cursor.
    pub fn moment(&self) -> Option<&Moment> {
        self.mind.moments().get(self.cursor)
    }

    pub fn play(&mut self) {
        if self.events.is_empty() {
            return;
        }
        if !self.live && self.cursor + 1 >= self.events.len() && self.now >= self.vt_at(self.cursor) {
            // At the end: play from the start again.
            self.cursor = 0;
            self.now = self.vt_at(0);
        }
        if self.now < self.vt_at(self.cursor) {
            self.now = self.vt_at(self.cursor);
        }
        self.playing = true;
    }

    /// Pausing also leaves live follow.
    pub fn pause(&mut self) {
        self.playing = false;
        self.live = false;
    }

    /// Sets the speed, clamped to 0.25x to 16x (not a number leaves it).
    pub fn set_speed(&mut self, speed: f64) {
        if speed.is_finite() {
            self.speed = speed.clamp(MIN_SPEED, MAX_SPEED);
        }
    }

    /// Moves the cursor by `n` events (pauses and leaves live follow).
    pub fn step_by(&mut self, n: i64) {
        if self.events.is_empty() {
            return;
        }
        let last = self.events.len() as i64 - 1;
        let index = (self.cursor as i64 + n).clamp(0, last) as usize;
        self.playing = false;
        self.put(index);
    }

    fn put(&mut self, index: usize) {
        self.live = false;
        self.cursor = index;
        self.now = self.vt_at(index);
    }

    /// Moves the cursor to event `index` (clamped); leaves live follow.
    pub fn seek_index(&mut self, index: usize) {
        if !self.events.is_empty() {
            self.put(index.min(self.events.len() - 1));
        }
    }

    /// The moment right after the k-th action; false if there is no such step.
    pub fn seek_step(&mut self, k: u32) -> bool {
        match self.mind.index_of_step(k) {
            Some(i) => {
                self.put(i);
                true
            }
            None => false,
        }
    }

    /// The first event of training trial `n`; false if there is no such trial.
    pub fn seek_trial(&mut self, n: u32) -> bool {
        match self.mind.index_of_trial(n) {
            Some(i) => {
                self.put(i);
                true
            }
            None => false,
        }
    }

    /// The last event at or before `t_ms` on the log's clock (the timeline).
    pub fn seek_time(&mut self, t_ms: f64) {
        if self.events.is_empty() {
            return;
        }
        let after = self.events.partition_point(|e| (e.t_ms as f64) <= t_ms);
        self.put(after.saturating_sub(1));
    }

    /// Follows the newest event from now on.
    pub fn go_live(&mut self) {
        self.live = true;
        self.playing = true;
        if !self.events.is_empty() {
            self.cursor = self.events.len() - 1;
            self.now = self.vt_at(self.cursor);
        }
    }

    /// Advances playback by `real_ms` of real time.
    pub fn advance(&mut self, real_ms: f64) {
        if !self.playing || self.events.is_empty() {
            return;
        }
        let real = if real_ms.is_finite() {
            real_ms.clamp(0.0, MAX_FRAME_MS)
        } else {
            0.0
        };
        let speed = if self.live { 1.0 } else { self.speed };
        self.now += real * speed;
        self.follow();
        let last = self.events.len() - 1;
        if !self.live && self.cursor == last && self.now >= self.vt_at(last) + self.tail_ms() {
            self.playing = false;
        }
    }

    /// The cursor: the last event whose playback time has come.
    fn follow(&mut self) {
        while self.cursor + 1 < self.vt.len() && self.vt[self.cursor + 1] <= self.now {
            self.cursor += 1;
        }
        if self.cursor < self.vt.len() && self.vt[self.cursor] > self.now {
            self.cursor = self.vt.partition_point(|&t| t <= self.now).saturating_sub(1);
        }
    }

    /// How long the last action's animation and flash run.
    fn tail_ms(&self) -> f64 {
        f64::from(self.config.action_ms) + f64::from(self.config.reward_window_ms)
    }

    /// The viewer's state for the page (`state_json`).
    pub fn state(&self) -> Value {
        let moment = self.moment();
        json!({
            "session_id": self.session_id,
            "condition": self.condition.name(),
            "variant": self.variant.name(),
            "server_stage": self.server_stage,
            "cursor": self.cursor,
            "events": self.events.len(),
            "step": moment.map_or(0, |m| m.step),
            "trial": moment.map_or(0, |m| m.trial),
            "stage": moment.map_or("consented", |m| m.stage.name()),
            "t_ms": moment.map(|m| m.t_ms),
            "first_t_ms": self.events.first().map(|e| e.t_ms),
            "end_t_ms": self.events.last().map(|e| e.t_ms),
            "steps": self.mind.moments().last().map_or(0, |m| m.step),
            "playing": self.playing,
            "speed": self.speed,
            "live": self.live,
            "error": self.error,
            "moment": moment,
        })
    }

    /// The frame at the cursor: what `scene::draw` paints.
    pub fn frame(&self) -> Frame {
        let world = World::get(self.variant);
        let s0 = world.state(world.initial());
        let mut frame = Frame {
            variant: self.variant,
            from: s0,
            to: s0,
            action: None,
            progress: 1.0,
            gaze: None,
            flash: None,
            sent: Vec::new(),
            marks: Vec::new(),
            now: 0.0,
            header_left: "No events yet".into(),
            header_right: self.mode_words(),
            footer: if self.error.is_some() {
                "The log stops replaying here".into()
            } else {
                "Waiting for the session's log".into()
            },
        };
        let (Some(moment), Some(shown)) = (self.moment(), self.mind.shown(self.cursor)) else {
            return frame;
        };
        let moving = self.playing || self.live;
        let t = if moving { self.now } else { self.vt_at(self.cursor) };
        frame.now = t;
        let here = world.state(shown.state);
        frame.from = here;
        frame.to = here;
        let action_ms = f64::from(self.config.action_ms).max(1.0);
        let window = f64::from(self.config.reward_window_ms).max(1.0);
        let mut footer = None;
        let last_action = match moment.step {
            0 => None,
            k => self.mind.index_of_step(k),
        };
        if let Some(a) = last_action
            && let Some(acted) = self.mind.shown(a)
            && let Some(action) = acted.action
        {
            let elapsed = t - self.vt_at(a);
            let flash = match acted.outcome {
                Some(Outcome::Goal) => Some(Flash::Goal),
                Some(Outcome::Disaster) => Some(Flash::Disaster),
                _ => None,
            };
            if moving && elapsed < action_ms {
                frame.from = world.state(acted.from);
                frame.to = world.state(acted.state);
                frame.action = Some(action);
                frame.progress = (elapsed / action_ms).clamp(0.0, 1.0);
                footer = Some(format!("Sophie {}", scene::action_words(&self.strings, action)));
            } else if let Some(flash) = flash
                && elapsed < action_ms + window
            {
                let terminal = world.state(acted.state);
                frame.from = terminal;
                frame.to = terminal;
                let alpha = if moving {
                    let p = (elapsed - action_ms) / window;
                    (1.0 - (p - 0.7).max(0.0) / 0.3).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                frame.flash = Some((flash, alpha));
                footer = Some(match flash {
                    Flash::Goal => "The cake is baked!".into(),
                    Flash::Disaster => "Oh no! A disaster.".into(),
                });
            }
        }
        // The events of the last moments: the gaze, feedback and guidance shown.
        let gaze_ms = f64::from(self.config.gaze_ms_per_object);
        for j in (0..=self.cursor).rev() {
            let age = t - self.vt_at(j);
            if age > gaze_ms.max(teach::MARK_MS).max(teach::AFTERGLOW_MS) {
                break;
            }
            match &self.events[j].kind {
                EventKind::Gaze { object, .. }
                    if frame.gaze.is_none() && age < gaze_ms && last_action.is_none_or(|a| j > a) =>
                {
                    frame.gaze = Some(*object);
                }
                EventKind::Reward { value, object } if age < teach::AFTERGLOW_MS => {
                    let (x, y) = object
                        .and_then(|o| {
                            scene::object_boxes(&frame.view(&self.strings))
                                .into_iter()
                                .find(|(b, _)| *b == o)
                                .map(|(_, r)| r.centre())
                        })
                        .unwrap_or(FEEDBACK_AT);
                    frame.sent.push(Sent {
                        x,
                        y,
                        value: value.value(),
                        about: *object,
                        at: self.vt_at(j),
                    });
                }
                EventKind::Guidance { object } if age < teach::MARK_MS => frame.marks.push(Mark {
                    object: *object,
                    at: self.vt_at(j),
                }),
                _ => {}
            }
        }
        if footer.is_none()
            && let Some(o) = frame.gaze
        {
            footer = Some(format!("Sophie looks at the {o}"));
        }
        frame.header_left = match moment.stage {
            LogStage::Consented => "Not started".into(),
            LogStage::Training => format!("Trial {} \u{b7} {} actions", moment.trial, moment.step),
            LogStage::Testing | LogStage::Tested => format!("Test \u{b7} {} actions in all", moment.step),
        };
        frame.footer = footer.unwrap_or_else(|| self.event_words(self.cursor));
        frame
    }

    fn mode_words(&self) -> String {
        if self.live {
            "Live".into()
        } else if self.playing {
            format!("Replay {}\u{d7}", speed_words(self.speed))
        } else {
            "Replay, paused".into()
        }
    }

    /// Event `index` in words, for the footer.
    pub fn event_words(&self, index: usize) -> String {
        let Some(event) = self.events.get(index) else {
            return String::new();
        };
        let what = match &event.kind {
            EventKind::Start => "Start: training begins".to_owned(),
            EventKind::Action { action, .. } => {
                format!("Sophie {}", scene::action_words(&self.strings, *action))
            }
            EventKind::Reward { value, object } => match object {
                Some(o) => format!("Feedback {:+.2} about the {o}", value.value()),
                None => format!("Feedback {:+.2}", value.value()),
            },
            EventKind::Guidance { object } => format!("Guidance: the {object}"),
            EventKind::Gaze { object, .. } => format!("Sophie looks at the {object}"),
            EventKind::Ready => "Sophie is Ready! The test begins".to_owned(),
            EventKind::TestEnd { outcome, score, .. } => format!("Test over ({outcome:?}), score {score}"),
            EventKind::Goal => "Goal".to_owned(),
            EventKind::Disaster => "Disaster".to_owned(),
            EventKind::TrialStart => "A new trial begins".to_owned(),
        };
        format!("{} of {}: {what}", index + 1, self.events.len())
    }

    /// Paints the frame at the cursor into `out`.
    pub fn draw(&self, out: &mut Vec<Cmd>) {
        scene::draw(&self.frame().view(&self.strings), out);
    }
}

fn speed_words(speed: f64) -> String {
    if speed.fract() == 0.0 {
        format!("{speed:.0}")
    } else {
        format!("{speed}")
    }
}

/// One picture of the viewer, owning what [`View`] borrows.
#[derive(Debug, Clone)]
pub struct Frame {
    pub variant: Variant,
    pub from: State,
    pub to: State,
    pub action: Option<Action>,
    pub progress: f64,
    pub gaze: Option<Object>,
    pub flash: Option<(Flash, f64)>,
    pub sent: Vec<Sent>,
    pub marks: Vec<Mark>,
    pub now: f64,
    pub header_left: String,
    pub header_right: String,
    pub footer: String,
}

impl Frame {
    /// The scene's view of this frame (no drag, no hover: nobody teaches here).
    pub fn view<'a>(&'a self, strings: &'a Strings) -> View<'a> {
        View {
            variant: self.variant,
            from: self.from,
            to: self.to,
            action: self.action,
            progress: self.progress,
            gaze: self.gaze,
            flash: self.flash,
            drag: None,
            sent: &self.sent,
            marks: &self.marks,
            hover: None,
            now: self.now,
            header_left: &self.header_left,
            header_right: &self.header_right,
            footer: &self.footer,
            practice: false,
            strings,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::simulate::{self, Plan, Teacher};

    fn session(condition: Condition, seed: u64) -> (SessionConfig, Vec<Event>) {
        let mut plan = Plan::new(condition, Teacher::Noisy, seed);
        plan.stop.max_actions = 120;
        let config = SessionConfig {
            seed,
            action_ms: plan.timing.action_ms as u32,
            reward_window_ms: plan.timing.reward_window_ms as u32,
            guidance_wait_ms: plan.timing.guidance_wait_ms as u32,
            gaze_ms_per_object: plan.timing.gaze_ms_per_object as u32,
            ..SessionConfig::default()
        };
        (config, simulate::play(World::get(Variant::Online), &plan))
    }

    fn log_json(condition: Condition, config: &SessionConfig, events: &[Event]) -> String {
        json!({
            "session_id": "s1", "condition": condition.name(), "variant": "online", "stage": "tested",
            "config": config, "events": events, "batches": [],
        })
        .to_string()
    }

    fn loaded(condition: Condition) -> (Viewer, Vec<Event>) {
        let (config, events) = session(condition, 7);
        let mut v = Viewer::new(crate::ftl::english());
        v.load(&log_json(condition, &config, &events)).unwrap();
        (v, events)
    }

    #[test]
    fn a_loaded_log_starts_paused_at_its_first_event() {
        let (v, events) = loaded(Condition::GazeGuide);
        assert_eq!(v.events().len(), events.len());
        assert_eq!(v.cursor(), 0);
        assert!(!v.is_playing() && !v.is_live());
        let state = v.state();
        assert_eq!(state["events"], events.len());
        assert_eq!(state["moment"]["event"], "start");
        let mut out = Vec::new();
        v.draw(&mut out);
        assert!(
            out.iter()
                .any(|c| matches!(c, Cmd::Text { text, .. } if text == "Sophie"))
        );
    }

    #[test]
    fn stepping_moves_one_event_and_stops_at_the_ends() {
        let (mut v, events) = loaded(Condition::Baseline);
        v.step_by(1);
        assert_eq!(v.cursor(), 1);
        v.step_by(-5);
        assert_eq!(v.cursor(), 0);
        v.step_by(1_000_000);
        assert_eq!(v.cursor(), events.len() - 1);
        assert_eq!(v.moment().unwrap().event, "test_end");
    }

    #[test]
    fn seeking_by_step_trial_and_index() {
        let (mut v, events) = loaded(Condition::Guidance);
        assert!(v.seek_step(5));
        let i = v.cursor();
        assert_eq!(events[i].step, 4);
        assert!(events[i].choice().is_some());
        assert_eq!(v.state()["step"], 5);
        assert!(!v.seek_step(1_000_000));
        assert_eq!(v.cursor(), i, "a step that does not exist leaves the cursor");
        assert!(v.seek_trial(2));
        assert_eq!(v.moment().unwrap().trial, 2);
        v.seek_index(3);
        assert_eq!(v.cursor(), 3);
        v.seek_index(usize::MAX);
        assert_eq!(v.cursor(), events.len() - 1);
        v.seek_time(events[10].t_ms as f64);
        assert!(v.events()[v.cursor()].t_ms == events[10].t_ms);
    }

    #[test]
    fn the_speed_is_clamped() {
        let mut v = Viewer::new(crate::ftl::english());
        v.set_speed(100.0);
        assert_eq!(v.speed(), MAX_SPEED);
        v.set_speed(0.01);
        assert_eq!(v.speed(), MIN_SPEED);
        v.set_speed(f64::NAN);
        assert_eq!(v.speed(), MIN_SPEED);
        v.set_speed(4.0);
        assert_eq!(v.speed(), 4.0);
    }

    #[test]
    fn playing_follows_the_log_clock_times_the_speed() {
        let (mut v, events) = loaded(Condition::Baseline);
        v.seek_step(1);
        let from = v.cursor();
        let t0 = events[from].t_ms;
        v.play();
        let mut paints = Vec::new();
        v.advance(100.0);
        assert!(v.frame().action.is_some(), "the action animates");
        v.draw(&mut paints);
        v.set_speed(4.0);
        // 4x for 5 s of real time is 20 s of log time (gaps of at most MAX_GAP_MS).
        for _ in 0..50 {
            v.advance(100.0);
        }
        let t = events[v.cursor()].t_ms;
        assert!(t > t0 + 10_000, "{t} {t0}");
        assert!(v.is_playing());
        v.pause();
        let at = v.cursor();
        v.advance(1000.0);
        assert_eq!(v.cursor(), at, "paused");
        // Played to the end, it stops.
        v.set_speed(16.0);
        v.play();
        for _ in 0..100_000 {
            v.advance(1000.0);
            if !v.is_playing() {
                break;
            }
        }
        assert!(!v.is_playing());
        assert_eq!(v.cursor(), events.len() - 1);
    }

    #[test]
    fn live_follows_new_batches_until_a_seek() {
        let (config, events) = session(Condition::Undo, 3);
        let mut v = Viewer::new(crate::ftl::english());
        v.load(&log_json(Condition::Undo, &config, &events[..20]))
            .unwrap();
        v.go_live();
        assert!(v.is_live() && v.is_playing());
        assert_eq!(v.cursor(), 19);
        let batch = |from: usize, to: usize| {
            json!({"seq": 1, "first_event": from, "events": &events[from..to], "received_at": "x", "stage": "training"})
                .to_string()
        };
        assert_eq!(v.append(&batch(20, 40)).unwrap(), Appended::Added(20));
        for _ in 0..200 {
            v.advance(100.0);
        }
        assert_eq!(v.cursor(), 39, "live follows the newest event");
        assert_eq!(v.append(&batch(30, 40)).unwrap(), Appended::Stale);
        assert_eq!(v.append(&batch(45, 50)).unwrap(), Appended::Gap);
        assert_eq!(v.append(&batch(35, 45)).unwrap(), Appended::Added(5));
        v.seek_step(2);
        assert!(!v.is_live(), "a seek leaves live follow");
        let at = v.cursor();
        v.append(&batch(45, 60)).unwrap();
        assert_eq!(v.cursor(), at);
        assert_eq!(v.events().len(), 60);
        v.go_live();
        assert_eq!(v.cursor(), 59);
        // A reload keeps following.
        v.load(&log_json(Condition::Undo, &config, &events[..70]))
            .unwrap();
        assert!(v.is_live());
        assert_eq!(v.cursor(), 69);
    }

    #[test]
    fn the_moment_is_the_minds_and_feedback_shows_as_in_the_game() {
        let (mut v, events) = loaded(Condition::Guidance);
        let reward = events
            .iter()
            .position(|e| matches!(e.kind, EventKind::Reward { .. }))
            .unwrap();
        v.seek_index(reward);
        assert_eq!(v.moment(), v.mind().moments().get(reward));
        let frame = v.frame();
        assert_eq!(frame.sent.len(), 1);
        let guidance = events
            .iter()
            .position(|e| matches!(e.kind, EventKind::Guidance { .. }))
            .unwrap();
        v.seek_index(guidance);
        assert_eq!(v.frame().marks.len(), 1);
        let goal = v
            .mind()
            .marks()
            .iter()
            .find(|m| m.kind == shared::mind::MarkKind::Goal)
            .unwrap()
            .index;
        v.seek_index(goal);
        assert!(matches!(v.frame().flash, Some((Flash::Goal, _))));
    }

    #[test]
    fn a_log_that_does_not_replay_is_kept_up_to_its_first_bad_event() {
        let (config, mut events) = session(Condition::Baseline, 2);
        events.insert(5, Event::new(events[4].step, events[4].t_ms, EventKind::Start));
        let mut v = Viewer::new(crate::ftl::english());
        let err = v
            .load(&log_json(Condition::Baseline, &config, &events))
            .unwrap_err();
        assert!(err.contains("event 5"), "{err}");
        assert_eq!(v.events().len(), 5);
        assert!(v.state()["error"].is_string());
    }
}
