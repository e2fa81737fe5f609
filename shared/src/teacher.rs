//! A simulated teacher: the numbers that make one ([`TeacherProfile`]), the
//! preset teachers ([`Teacher`]), and the bounds every number is checked
//! against. The scripted player (`simulate::play`) is driven by a profile;
//! the distributions a population of simulated participants draws its
//! profiles from are the `study` crate's (`study::population`).

use std::fmt;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::named_enum;

/// The values a parameter may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bounds {
    /// A chance: [0, 1].
    Probability,
    /// The size of a message: (0, 1].
    Size,
    /// Milliseconds: any finite number ≥ 0.
    Millis,
    /// A count of actions or goals: any finite number ≥ 0 (0: none).
    Count,
}

impl Bounds {
    /// Whether `x` is an allowed value.
    pub fn contains(self, x: f64) -> bool {
        match self {
            Bounds::Probability => (0.0..=1.0).contains(&x),
            Bounds::Size => x > 0.0 && x <= 1.0,
            Bounds::Millis | Bounds::Count => x.is_finite() && x >= 0.0,
        }
    }

    /// The allowed value nearest to `x` (a draw of a distribution): sizes
    /// are clamped to [0.01, 1], since a message of size 0 would be none.
    pub fn clamp(self, x: f64) -> f64 {
        let x = if x.is_nan() { 0.0 } else { x };
        match self {
            Bounds::Probability => x.clamp(0.0, 1.0),
            Bounds::Size => x.clamp(0.01, 1.0),
            Bounds::Millis | Bounds::Count => x.clamp(0.0, f64::MAX),
        }
    }

    /// Whether every value of [0, 1] (a beta distribution's) is allowed, up
    /// to the clamping of [`Bounds::clamp`].
    /// Whether a beta distribution (values in [0, 1]) may describe it.
    pub fn takes_unit_values(self) -> bool {
        matches!(self, Bounds::Probability | Bounds::Size)
    }
}

impl fmt::Display for Bounds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Bounds::Probability => "a number in [0, 1]",
            Bounds::Size => "a number in (0, 1]",
            Bounds::Millis => "a number of milliseconds ≥ 0",
            Bounds::Count => "a number ≥ 0",
        })
    }
}

/// A teacher file or profile that cannot be used, naming the parameter (its
/// key under `[teacher]`; `.low`/`.high` for an end of a range) and the
/// values it allows.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TeacherError {
    #[error("`{field}` must be {bounds}, got {got}")]
    OutOfRange { field: String, bounds: Bounds, got: f64 },
    #[error("`{field}`: low ({low}) is above high ({high})")]
    LowAboveHigh { field: String, low: f64, high: f64 },
    #[error("`{field}`: a normal distribution's sd must be a finite number ≥ 0, got {sd}")]
    BadSd { field: String, sd: f64 },
    #[error("`{field}`: a beta distribution's a and b must be finite numbers above 0, got a = {a}, b = {b}")]
    BadBeta { field: String, a: f64, b: f64 },
    #[error(
        "`{field}` must be {bounds}: a beta distribution (values in [0, 1]) is only for chances and sizes"
    )]
    BetaOutOfRange { field: String, bounds: Bounds },
}

/// A range of values `{ low, high }`, each message drawing uniformly from
/// it; `low == high` is a fixed value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interval {
    pub low: f64,
    pub high: f64,
}

impl Interval {
    /// Always `x`.
    pub const fn fixed(x: f64) -> Interval {
        Interval { low: x, high: x }
    }

    /// A uniform draw from the range; a fixed one draws no random number.
    pub fn draw(self, rng: &mut impl Rng) -> f64 {
        if self.high > self.low {
            rng.random_range(self.low..=self.high)
        } else {
            self.low
        }
    }

    pub fn validate(self, field: &str, bounds: Bounds) -> Result<(), TeacherError> {
        for (end, x) in [("low", self.low), ("high", self.high)] {
            if !bounds.contains(x) {
                return Err(TeacherError::OutOfRange {
                    field: format!("{field}.{end}"),
                    bounds,
                    got: x,
                });
            }
        }
        if self.low > self.high {
            return Err(TeacherError::LowAboveHigh {
                field: field.to_owned(),
                low: self.low,
                high: self.high,
            });
        }
        Ok(())
    }
}

/// The parameters of one simulated teacher. The expert's sign of an action
/// is +1 when it brings the goal closer, −1 otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeacherProfile {
    /// The chance of a feedback message after an action.
    pub feedback_rate: f64,
    /// The chance a message's sign agrees with the expert's.
    pub accuracy: f64,
    /// The chance a negative message is sent as positive instead (people's
    /// positive bias).
    pub positive_bias: f64,
    /// |value| of a message, drawn uniformly from the range, in (0, 1].
    pub reward_size: Interval,
    /// When a message arrives after the action's animation, drawn uniformly
    /// and rounded to whole milliseconds; the simulator keeps it within the
    /// reward window (before the next action).
    pub delay_ms: Interval,
    /// The chance of guiding at a pre-action phase (guidance conditions only).
    pub guidance_rate: f64,
    /// The chance the guided object is a shortest-path object (as
    /// `simulate::expert_guidance`); otherwise a random visible object.
    pub guidance_accuracy: f64,
    /// The chance a message names an object.
    pub object_reward_rate: f64,
    /// The chance a named object is the one the action was about; else the
    /// object the teacher wants used next (a shortest-path object, as
    /// guidance names it): guidance through the reward channel.
    #[serde(default = "one")]
    pub object_reward_accuracy: f64,
    /// Object rewards fade out: their chance falls linearly to 0 over this
    /// many actions (0: they never fade).
    #[serde(default)]
    pub object_reward_fade_actions: f64,
    /// The chance of feedback after the first action, rising linearly to
    /// `feedback_rate` over `feedback_ramp_actions` actions (0: no ramp).
    #[serde(default)]
    pub first_feedback_rate: f64,
    #[serde(default)]
    pub feedback_ramp_actions: f64,
    /// How far the agent's gaze over several objects (gaze-guide only)
    /// moves the chance of guiding towards 1: 0 not at all, 1 always guide.
    #[serde(default)]
    pub gaze_reading: f64,
    /// How far the agent's gaze at one object moves the chance of guiding
    /// towards 0 (the teacher trusts that it knows what to do).
    #[serde(default)]
    pub gaze_trust: f64,
    /// The teacher says "Ready" after the agent's n-th goal in training
    /// (rounded; 0: only the simulator's stop rule ends training).
    #[serde(default)]
    pub ready_after_goals: f64,
}

fn one() -> f64 {
    1.0
}

impl TeacherProfile {
    /// The source's expert protocol: the expert's sign after every action,
    /// size 1 at once; guidance to a shortest-path object at every phase.
    pub const EXPERT: TeacherProfile = TeacherProfile {
        feedback_rate: 1.0,
        accuracy: 1.0,
        positive_bias: 0.0,
        reward_size: Interval::fixed(1.0),
        delay_ms: Interval::fixed(0.0),
        guidance_rate: 1.0,
        guidance_accuracy: 1.0,
        object_reward_rate: 0.0,
        object_reward_accuracy: 1.0,
        object_reward_fade_actions: 0.0,
        first_feedback_rate: 0.0,
        feedback_ramp_actions: 0.0,
        gaze_reading: 0.0,
        gaze_trust: 0.0,
        ready_after_goals: 0.0,
    };

    /// The expert's feedback 70% of the time, its sign wrong 10% of the
    /// time; guidance half the time; three in ten messages name the object.
    pub const NOISY: TeacherProfile = TeacherProfile {
        feedback_rate: 0.7,
        accuracy: 0.9,
        guidance_rate: 0.5,
        object_reward_rate: 0.3,
        ..TeacherProfile::EXPERT
    };

    /// No human input at all.
    pub const NONE: TeacherProfile = TeacherProfile {
        feedback_rate: 0.0,
        guidance_rate: 0.0,
        ..TeacherProfile::EXPERT
    };

    /// Checks every parameter against its [`Bounds`] (see [`Field`]).
    pub fn validate(&self) -> Result<(), TeacherError> {
        for (field, x) in self.chances() {
            if !Bounds::Probability.contains(x) {
                return Err(TeacherError::OutOfRange {
                    field: field.name().to_owned(),
                    bounds: Bounds::Probability,
                    got: x,
                });
            }
        }
        for (field, x) in self.counts() {
            if !Bounds::Count.contains(x) {
                return Err(TeacherError::OutOfRange {
                    field: field.name().to_owned(),
                    bounds: Bounds::Count,
                    got: x,
                });
            }
        }
        self.reward_size
            .validate(Field::RewardSize.name(), Bounds::Size)?;
        self.delay_ms.validate(Field::DelayMs.name(), Bounds::Millis)
    }

    fn chances(&self) -> [(Field, f64); 10] {
        [
            (Field::FeedbackRate, self.feedback_rate),
            (Field::Accuracy, self.accuracy),
            (Field::PositiveBias, self.positive_bias),
            (Field::GuidanceRate, self.guidance_rate),
            (Field::GuidanceAccuracy, self.guidance_accuracy),
            (Field::ObjectRewardRate, self.object_reward_rate),
            (Field::ObjectRewardAccuracy, self.object_reward_accuracy),
            (Field::FirstFeedbackRate, self.first_feedback_rate),
            (Field::GazeReading, self.gaze_reading),
            (Field::GazeTrust, self.gaze_trust),
        ]
    }

    fn counts(&self) -> [(Field, f64); 3] {
        [
            (Field::ObjectRewardFadeActions, self.object_reward_fade_actions),
            (Field::FeedbackRampActions, self.feedback_ramp_actions),
            (Field::ReadyAfterGoals, self.ready_after_goals),
        ]
    }

    /// The chance of feedback after action number `i` (0-based).
    pub fn feedback_rate_at(&self, i: u32) -> f64 {
        let i = f64::from(i);
        if self.feedback_ramp_actions > 0.0 && i < self.feedback_ramp_actions {
            self.first_feedback_rate
                + (self.feedback_rate - self.first_feedback_rate) * i / self.feedback_ramp_actions
        } else {
            self.feedback_rate
        }
    }

    /// The chance a message after action number `i` (0-based) names an object.
    pub fn object_reward_rate_at(&self, i: u32) -> f64 {
        if self.object_reward_fade_actions > 0.0 {
            self.object_reward_rate * (1.0 - f64::from(i) / self.object_reward_fade_actions).max(0.0)
        } else {
            self.object_reward_rate
        }
    }

    /// The chance of guiding at a pre-action phase in which the agent gazed
    /// at `gazed` objects (0 outside gaze-guide and where no choice has an
    /// object): `guidance_rate`, moved towards 0 by `gaze_trust` when the
    /// agent looks at one object (it knows what it will do) and towards 1
    /// by `gaze_reading` when it looks over several (it is unsure).
    pub fn guidance_rate_when_gazing(&self, gazed: usize) -> f64 {
        let rate = self.guidance_rate;
        match gazed {
            0 => rate,
            1 => rate * (1.0 - self.gaze_trust),
            _ => rate + (1.0 - rate) * self.gaze_reading,
        }
    }
}

named_enum! {
    /// The preset teachers; each is a [`TeacherProfile`] (`Teacher::profile`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
    pub enum Teacher("teacher") {
        /// The source's expert protocol: +1 for every action that brings the
        /// goal closer, -1 for every other; guidance to a shortest-path object.
        Expert = "expert",
        /// The expert's feedback 70% of the time, with its sign flipped 10% of
        /// the time; guidance half the time; three in ten of its messages name
        /// the object the action was about.
        Noisy = "noisy",
        /// No human input at all.
        None = "none",
    }
}

impl Teacher {
    /// The preset as a profile; simulating it plays what this preset always
    /// played (the same random draws in the same order).
    pub fn profile(self) -> TeacherProfile {
        match self {
            Teacher::Expert => TeacherProfile::EXPERT,
            Teacher::Noisy => TeacherProfile::NOISY,
            Teacher::None => TeacherProfile::NONE,
        }
    }

    /// The preset's one-line description (its teacher file's `description`).
    pub fn description(self) -> &'static str {
        match self {
            Teacher::Expert => {
                "The source's expert protocol: +1 for every action that brings the goal closer, \
                 -1 for every other, at once; guidance to a shortest-path object at every phase."
            }
            Teacher::Noisy => {
                "The expert's feedback 70% of the time, with its sign wrong 10% of the time; \
                 guidance half the time; three in ten messages name the object of the action."
            }
            Teacher::None => "No human input at all.",
        }
    }
}

/// The parameters of a teacher, in the order a population draws them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    FeedbackRate,
    Accuracy,
    PositiveBias,
    RewardSize,
    DelayMs,
    GuidanceRate,
    GuidanceAccuracy,
    ObjectRewardRate,
    ObjectRewardAccuracy,
    ObjectRewardFadeActions,
    FirstFeedbackRate,
    FeedbackRampActions,
    GazeReading,
    GazeTrust,
    ReadyAfterGoals,
}

impl Field {
    pub const ALL: [Field; 15] = [
        Field::FeedbackRate,
        Field::Accuracy,
        Field::PositiveBias,
        Field::RewardSize,
        Field::DelayMs,
        Field::GuidanceRate,
        Field::GuidanceAccuracy,
        Field::ObjectRewardRate,
        Field::ObjectRewardAccuracy,
        Field::ObjectRewardFadeActions,
        Field::FirstFeedbackRate,
        Field::FeedbackRampActions,
        Field::GazeReading,
        Field::GazeTrust,
        Field::ReadyAfterGoals,
    ];

    /// The parameter's key, in a profile and in a teacher file.
    pub fn name(self) -> &'static str {
        match self {
            Field::FeedbackRate => "feedback_rate",
            Field::Accuracy => "accuracy",
            Field::PositiveBias => "positive_bias",
            Field::RewardSize => "reward_size",
            Field::DelayMs => "delay_ms",
            Field::GuidanceRate => "guidance_rate",
            Field::GuidanceAccuracy => "guidance_accuracy",
            Field::ObjectRewardRate => "object_reward_rate",
            Field::ObjectRewardAccuracy => "object_reward_accuracy",
            Field::ObjectRewardFadeActions => "object_reward_fade_actions",
            Field::FirstFeedbackRate => "first_feedback_rate",
            Field::FeedbackRampActions => "feedback_ramp_actions",
            Field::GazeReading => "gaze_reading",
            Field::GazeTrust => "gaze_trust",
            Field::ReadyAfterGoals => "ready_after_goals",
        }
    }

    pub fn bounds(self) -> Bounds {
        match self {
            Field::RewardSize => Bounds::Size,
            Field::DelayMs => Bounds::Millis,
            Field::ObjectRewardFadeActions | Field::FeedbackRampActions | Field::ReadyAfterGoals => {
                Bounds::Count
            }
            _ => Bounds::Probability,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{Event, EventKind};
    use crate::simulate::{Plan, SimTiming, StopRule, play};
    use crate::world::Object;
    use crate::{Condition, Variant, World};

    fn session(condition: Condition, teacher: TeacherProfile, seed: u64) -> Vec<Event> {
        let plan = Plan {
            teacher,
            stop: StopRule {
                max_actions: 300,
                perfect_checks: 3,
            },
            ..Plan::new(condition, Teacher::Expert, seed)
        };
        play(World::get(Variant::Online), &plan)
    }

    fn rewards(log: &[Event]) -> impl Iterator<Item = (usize, f64)> + '_ {
        log.iter().enumerate().filter_map(|(i, e)| match e.kind {
            EventKind::Reward { value, .. } => Some((i, value.value())),
            _ => None,
        })
    }

    #[test]
    fn presets_play_the_sessions_they_played_before_profiles() {
        // Recorded with the hard-coded teachers before they became profiles
        // (Online kitchen; events, rewards, last t_ms).
        let cases = [
            (Teacher::Expert, Condition::Baseline, 0, 5000, (303, 142, 208_400)),
            (Teacher::Expert, Condition::Guidance, 1, 700, (277, 101, 302_500)),
            (Teacher::Noisy, Condition::Baseline, 0, 5000, (475, 187, 386_200)),
            (
                Teacher::Noisy,
                Condition::Guidance,
                1,
                700,
                (1402, 482, 2_040_200),
            ),
            (Teacher::None, Condition::Baseline, 0, 5000, (5103, 0, 7_060_000)),
            (Teacher::None, Condition::Guidance, 1, 700, (803, 0, 2_090_000)),
        ];
        for (teacher, condition, seed, max_actions, expected) in cases {
            let mut plan = Plan::new(condition, teacher, seed);
            plan.stop.max_actions = max_actions;
            let log = play(World::get(Variant::Online), &plan);
            let got = (log.len(), rewards(&log).count(), log.last().unwrap().t_ms);
            assert_eq!(got, expected, "{teacher} {condition} seed {seed}");
        }
    }

    #[test]
    fn a_silent_teacher_sends_no_reward_and_a_biased_one_no_negative() {
        let silent = TeacherProfile {
            feedback_rate: 0.0,
            ..TeacherProfile::NOISY
        };
        let log = session(Condition::Guidance, silent, 3);
        assert_eq!(rewards(&log).count(), 0);
        assert!(log.iter().any(|e| matches!(e.kind, EventKind::Guidance { .. })));
        let kind = TeacherProfile {
            accuracy: 0.5,
            positive_bias: 1.0,
            reward_size: Interval { low: 0.2, high: 0.6 },
            ..TeacherProfile::NOISY
        };
        let log = session(Condition::Baseline, kind, 3);
        assert!(rewards(&log).count() > 50);
        for (_, value) in rewards(&log) {
            assert!((0.2..=0.6).contains(&value), "{value}");
        }
        // Without the bias, the same teacher says "no" half the time.
        let unbiased = TeacherProfile {
            positive_bias: 0.0,
            ..kind
        };
        let log = session(Condition::Baseline, unbiased, 3);
        assert!(rewards(&log).any(|(_, v)| v < 0.0));
    }

    #[test]
    fn delays_place_rewards_in_the_window_of_their_action() {
        let timing = SimTiming::default();
        for (delay, expected) in [(300.0, 300), (5000.0, timing.reward_window_ms - 1), (0.0, 0)] {
            let teacher = TeacherProfile {
                delay_ms: Interval::fixed(delay),
                ..TeacherProfile::NOISY
            };
            for condition in Condition::ALL {
                let log = session(condition, teacher, 5);
                assert!(
                    log.windows(2).all(|w| w[0].t_ms <= w[1].t_ms),
                    "time goes forward"
                );
                let mut n = 0;
                for (i, _) in rewards(&log) {
                    let action = log[..i].iter().rposition(|e| e.choice().is_some()).unwrap();
                    let actions_before = log[..=action].iter().filter(|e| e.choice().is_some()).count();
                    assert_eq!(
                        log[i].step as usize, actions_before,
                        "a reward belongs to its action"
                    );
                    assert_eq!(log[i].t_ms, log[action].t_ms + timing.action_ms + expected);
                    if let Some(next) = log[i..].iter().find(|e| e.choice().is_some()) {
                        assert!(log[i].t_ms < next.t_ms, "before the next action");
                    }
                    n += 1;
                }
                assert!(n > 0);
            }
        }
        let spread = TeacherProfile {
            delay_ms: Interval {
                low: 200.0,
                high: 700.0,
            },
            ..TeacherProfile::NOISY
        };
        let log = session(Condition::Baseline, spread, 5);
        let delays: Vec<u64> = rewards(&log)
            .map(|(i, _)| {
                let action = log[..i].iter().rposition(|e| e.choice().is_some()).unwrap();
                log[i].t_ms - log[action].t_ms - timing.action_ms
            })
            .collect();
        assert!(delays.iter().all(|d| (200..=700).contains(d)));
        assert!(delays.iter().any(|&d| d < 400) && delays.iter().any(|&d| d > 500));
    }

    #[test]
    fn inaccurate_guidance_names_visible_objects() {
        let teacher = TeacherProfile {
            guidance_accuracy: 0.0,
            ..TeacherProfile::EXPERT
        };
        let log = session(Condition::Guidance, teacher, 2);
        let guided: Vec<_> = log
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Guidance { object } => Some(object),
                _ => None,
            })
            .collect();
        assert!(guided.len() > 100);
        let distinct: std::collections::HashSet<_> = guided.iter().collect();
        assert!(distinct.len() > 2, "{distinct:?}");
    }

    /// Exactly `actions` training actions (no stop before).
    fn long_session(condition: Condition, teacher: TeacherProfile, actions: u32) -> Vec<Event> {
        let plan = Plan {
            teacher,
            stop: StopRule {
                max_actions: actions,
                perfect_checks: u32::MAX,
            },
            ..Plan::new(condition, Teacher::Expert, 3)
        };
        play(World::get(Variant::Online), &plan)
    }

    #[test]
    fn feedback_rises_over_its_ramp() {
        let teacher = TeacherProfile {
            first_feedback_rate: 0.0,
            feedback_ramp_actions: 200.0,
            ..TeacherProfile::EXPERT
        };
        assert_eq!(teacher.feedback_rate_at(0), 0.0);
        assert_eq!(teacher.feedback_rate_at(100), 0.5);
        assert_eq!(teacher.feedback_rate_at(250), 1.0);
        let log = long_session(Condition::Baseline, teacher, 300);
        let in_steps = |range: std::ops::Range<u32>| {
            log.iter()
                .filter(|e| matches!(e.kind, EventKind::Reward { .. }) && range.contains(&e.step))
                .count()
        };
        let (early, late) = (in_steps(1..51), in_steps(201..251));
        assert!(early < 25 && late == 50, "{early} early, {late} late");
    }

    /// Object rewards stop after their fade, and a teacher of object reward
    /// accuracy 0 names what to use next, not what was just used.
    #[test]
    fn object_rewards_fade_and_can_name_what_to_use_next() {
        let teacher = TeacherProfile {
            object_reward_rate: 1.0,
            object_reward_fade_actions: 100.0,
            object_reward_accuracy: 0.0,
            ..TeacherProfile::EXPERT
        };
        assert_eq!(teacher.object_reward_rate_at(50), 0.5);
        assert_eq!(teacher.object_reward_rate_at(100), 0.0);
        let log = long_session(Condition::Baseline, teacher, 300);
        let named: Vec<(u32, Object)> = log
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Reward {
                    object: Some(object), ..
                } => Some((e.step, object)),
                _ => None,
            })
            .collect();
        assert!(!named.is_empty());
        assert!(named.iter().all(|&(step, _)| step <= 100), "{named:?}");
        let about_the_action = named.iter().filter(|&&(step, object)| {
            let action = log.iter().rev().find_map(|e| match e.kind {
                EventKind::Action { action, .. } if e.step + 1 == step => Some(action),
                _ => None,
            });
            action.and_then(|a| a.attention()) == Some(object)
        });
        assert!(about_the_action.count() < named.len(), "some name another object");
    }

    #[test]
    fn a_teacher_who_reads_the_gaze_guides_by_it() {
        let teacher = TeacherProfile {
            guidance_rate: 0.5,
            gaze_reading: 1.0,
            gaze_trust: 1.0,
            ..TeacherProfile::EXPERT
        };
        let rates = [0, 1, 2, 3].map(|n| teacher.guidance_rate_when_gazing(n));
        assert_eq!(rates, [0.5, 0.0, 1.0, 1.0]);
        let half = TeacherProfile {
            gaze_reading: 0.5,
            gaze_trust: 0.5,
            ..teacher
        };
        assert_eq!([1, 2].map(|n| half.guidance_rate_when_gazing(n)), [0.25, 0.75]);
        // Whoever does not read the gaze guides as in guidance.
        assert_eq!(TeacherProfile::NOISY.guidance_rate_when_gazing(1), 0.5);
        // After a gaze at one object, a trusting teacher never guides.
        let log = long_session(Condition::GazeGuide, teacher, 200);
        let mut gazes_before = 0;
        for e in &log {
            match e.kind {
                EventKind::Gaze { .. } => gazes_before += 1,
                EventKind::Guidance { .. } => assert_ne!(gazes_before, 1, "guided after one gaze"),
                EventKind::Action { .. } => gazes_before = 0,
                _ => {}
            }
        }
    }

    #[test]
    fn a_teacher_says_ready_after_so_many_goals() {
        let teacher = TeacherProfile {
            ready_after_goals: 2.0,
            ..TeacherProfile::EXPERT
        };
        let log = long_session(Condition::Baseline, teacher, 5000);
        let m = crate::measures::measures(World::get(Variant::Online), Condition::Baseline, &log).unwrap();
        assert_eq!(m.trials - m.failures, 2, "two goals, then Ready: {m:?}");
        assert!(m.actions < 5000);
    }

    #[test]
    fn the_newer_parameters_are_checked_and_default_to_none() {
        let negative = TeacherProfile {
            ready_after_goals: -1.0,
            ..TeacherProfile::EXPERT
        };
        assert!(
            matches!(negative.validate(), Err(TeacherError::OutOfRange { field, .. }) if field == "ready_after_goals")
        );
        let mut json = serde_json::to_value(TeacherProfile::EXPERT).unwrap();
        let newer = [
            "object_reward_accuracy",
            "object_reward_fade_actions",
            "first_feedback_rate",
            "feedback_ramp_actions",
            "gaze_reading",
            "gaze_trust",
            "ready_after_goals",
        ];
        for key in newer {
            json.as_object_mut().unwrap().remove(key).unwrap();
        }
        let without: TeacherProfile = serde_json::from_value(json).unwrap();
        assert_eq!(without, TeacherProfile::EXPERT);
    }
}
