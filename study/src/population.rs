//! Populations of simulated participants: the distributions each parameter
//! of a [`TeacherProfile`] is drawn from ([`Params`], [`Population`]), one
//! profile per simulated participant.
//!
//! A population is what a teacher file (`teachers/*.toml`) describes; the
//! server parses the text, this module only deserializes it (serde) and
//! checks it ([`Population::validate`]).

use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::{self, Deserializer, IgnoredAny, MapAccess, Visitor};
use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};

use shared::teacher::{Bounds, Field, Interval, Teacher, TeacherError, TeacherProfile};

/// How a population's participants differ in one parameter. In a teacher
/// file: a number (fixed), `{ fixed = x }`, `{ uniform = [low, high] }`,
/// `{ normal = { mean = m, sd = s } }` or `{ beta = { a = a, b = b } }`.
/// Draws of a normal (and a beta) are clamped to the parameter's [`Bounds`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Param {
    Fixed(f64),
    Uniform { low: f64, high: f64 },
    Normal { mean: f64, sd: f64 },
    Beta { a: f64, b: f64 },
}

impl Param {
    /// One participant's value, within `bounds`.
    fn draw(self, bounds: Bounds, rng: &mut impl Rng) -> f64 {
        let x = match self {
            Param::Fixed(x) => x,
            Param::Uniform { low, high } if high > low => rng.random_range(low..=high),
            Param::Uniform { low, .. } => low,
            Param::Normal { mean, sd } => mean + sd * standard_normal(rng),
            Param::Beta { a, b } => {
                let x = gamma(a, rng);
                let y = gamma(b, rng);
                if x + y > 0.0 { x / (x + y) } else { 0.5 }
            }
        };
        bounds.clamp(x)
    }

    fn fixed_value(self) -> Option<f64> {
        match self {
            Param::Fixed(x) => Some(x),
            _ => None,
        }
    }

    fn validate(self, field: &str, bounds: Bounds) -> Result<(), TeacherError> {
        let in_bounds = |x: f64| {
            if bounds.contains(x) {
                Ok(())
            } else {
                Err(TeacherError::OutOfRange {
                    field: field.to_owned(),
                    bounds,
                    got: x,
                })
            }
        };
        match self {
            Param::Fixed(x) => in_bounds(x),
            Param::Uniform { low, high } => {
                in_bounds(low)?;
                in_bounds(high)?;
                if low > high {
                    return Err(TeacherError::LowAboveHigh {
                        field: field.to_owned(),
                        low,
                        high,
                    });
                }
                Ok(())
            }
            Param::Normal { mean, sd } => {
                in_bounds(mean)?;
                if !(sd.is_finite() && sd >= 0.0) {
                    return Err(TeacherError::BadSd {
                        field: field.to_owned(),
                        sd,
                    });
                }
                Ok(())
            }
            Param::Beta { a, b } => {
                if !(a.is_finite() && a > 0.0 && b.is_finite() && b > 0.0) {
                    return Err(TeacherError::BadBeta {
                        field: field.to_owned(),
                        a,
                        b,
                    });
                }
                if !bounds.takes_unit_values() {
                    return Err(TeacherError::BetaOutOfRange {
                        field: field.to_owned(),
                        bounds,
                    });
                }
                Ok(())
            }
        }
    }
}

/// A standard normal draw (Box–Muller).
fn standard_normal(rng: &mut impl Rng) -> f64 {
    // 1 - u is in (0, 1], so its logarithm is finite.
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// A Gamma(shape, 1) draw (Marsaglia and Tsang), for the beta distribution.
fn gamma(shape: f64, rng: &mut impl Rng) -> f64 {
    if shape < 1.0 {
        // Gamma(a) = Gamma(a + 1) * U^(1/a).
        let u: f64 = 1.0 - rng.random::<f64>();
        return gamma(shape + 1.0, rng) * u.powf(1.0 / shape);
    }
    let d = shape - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x = standard_normal(rng);
        let v = (1.0 + c * x).powi(3);
        if v <= 0.0 {
            continue;
        }
        let u: f64 = 1.0 - rng.random::<f64>();
        if u.ln() < 0.5 * x * x + d - d * v + d * v.ln() {
            return d * v;
        }
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NormalArgs {
    mean: f64,
    sd: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BetaArgs {
    a: f64,
    b: f64,
}

#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
enum Kind {
    Fixed,
    Uniform,
    Normal,
    Beta,
}

impl Serialize for Param {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = match *self {
            Param::Fixed(x) => return s.serialize_f64(x),
            _ => s.serialize_map(Some(1))?,
        };
        match *self {
            Param::Fixed(_) => unreachable!("serialized above"),
            Param::Uniform { low, high } => map.serialize_entry("uniform", &[low, high])?,
            Param::Normal { mean, sd } => map.serialize_entry("normal", &NormalArgs { mean, sd })?,
            Param::Beta { a, b } => map.serialize_entry("beta", &BetaArgs { a, b })?,
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for Param {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct ParamVisitor;
        impl<'de> Visitor<'de> for ParamVisitor {
            type Value = Param;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "a number or a distribution: { uniform = [low, high] }, \
                     { normal = { mean = .., sd = .. } } or { beta = { a = .., b = .. } }",
                )
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<Param, E> {
                Ok(Param::Fixed(x))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<Param, E> {
                Ok(Param::Fixed(x as f64))
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<Param, E> {
                Ok(Param::Fixed(x as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Param, A::Error> {
                let Some(kind) = map.next_key::<Kind>()? else {
                    return Err(de::Error::custom(
                        "an empty table is no distribution: write one of fixed, uniform, normal, beta",
                    ));
                };
                let param = match kind {
                    Kind::Fixed => Param::Fixed(map.next_value()?),
                    Kind::Uniform => {
                        let [low, high]: [f64; 2] = map.next_value()?;
                        Param::Uniform { low, high }
                    }
                    Kind::Normal => {
                        let NormalArgs { mean, sd } = map.next_value()?;
                        Param::Normal { mean, sd }
                    }
                    Kind::Beta => {
                        let BetaArgs { a, b } = map.next_value()?;
                        Param::Beta { a, b }
                    }
                };
                if map.next_key::<IgnoredAny>()?.is_some() {
                    return Err(de::Error::custom(
                        "a distribution is a table of one key: fixed, uniform, normal or beta",
                    ));
                }
                Ok(param)
            }
        }
        d.deserialize_any(ParamVisitor)
    }
}

/// How a population's participants differ in a range parameter
/// (`reward_size`, `delay_ms`): each end is a [`Param`], drawn on its own;
/// ends drawn the wrong way round are swapped. In a teacher file: a number
/// (a fixed value, `low == high`) or `{ low = .., high = .. }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IntervalParam {
    pub low: Param,
    pub high: Param,
}

impl IntervalParam {
    pub const fn fixed(interval: Interval) -> IntervalParam {
        IntervalParam {
            low: Param::Fixed(interval.low),
            high: Param::Fixed(interval.high),
        }
    }

    fn draw(self, bounds: Bounds, low_rng: &mut impl Rng, high_rng: &mut impl Rng) -> Interval {
        let low = self.low.draw(bounds, low_rng);
        let high = self.high.draw(bounds, high_rng);
        Interval {
            low: low.min(high),
            high: low.max(high),
        }
    }

    fn fixed_value(self) -> Option<Interval> {
        Some(Interval {
            low: self.low.fixed_value()?,
            high: self.high.fixed_value()?,
        })
    }

    fn validate(self, field: &str, bounds: Bounds) -> Result<(), TeacherError> {
        if let Some(interval) = self.fixed_value() {
            return interval.validate(field, bounds);
        }
        self.low.validate(&format!("{field}.low"), bounds)?;
        self.high.validate(&format!("{field}.high"), bounds)
    }
}

impl<'de> Deserialize<'de> for IntervalParam {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Ends {
            low: Param,
            high: Param,
        }
        struct IntervalVisitor;
        impl<'de> Visitor<'de> for IntervalVisitor {
            type Value = IntervalParam;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "a number or a range { low = .., high = .. } (each end a number or a distribution)",
                )
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<IntervalParam, E> {
                Ok(IntervalParam::fixed(Interval::fixed(x)))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<IntervalParam, E> {
                self.visit_f64(x as f64)
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<IntervalParam, E> {
                self.visit_f64(x as f64)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<IntervalParam, A::Error> {
                let Ends { low, high } = Ends::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(IntervalParam { low, high })
            }
        }
        d.deserialize_any(IntervalVisitor)
    }
}

/// The distributions of a population's parameters: a teacher file's
/// `[teacher]` table. The first eight parameters are required; the others
/// default to what leaves the teaching as it was without them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub feedback_rate: Param,
    pub accuracy: Param,
    pub positive_bias: Param,
    pub reward_size: IntervalParam,
    pub delay_ms: IntervalParam,
    pub guidance_rate: Param,
    pub guidance_accuracy: Param,
    pub object_reward_rate: Param,
    #[serde(default = "Param::one")]
    pub object_reward_accuracy: Param,
    #[serde(default = "Param::zero")]
    pub object_reward_fade_actions: Param,
    #[serde(default = "Param::zero")]
    pub first_feedback_rate: Param,
    #[serde(default = "Param::zero")]
    pub feedback_ramp_actions: Param,
    #[serde(default = "Param::zero")]
    pub gaze_reading: Param,
    #[serde(default = "Param::zero")]
    pub gaze_trust: Param,
    #[serde(default = "Param::zero")]
    pub ready_after_goals: Param,
}

impl Param {
    fn zero() -> Param {
        Param::Fixed(0.0)
    }

    fn one() -> Param {
        Param::Fixed(1.0)
    }
}

impl Params {
    /// Every participant is `profile`.
    pub const fn fixed(profile: TeacherProfile) -> Params {
        Params {
            feedback_rate: Param::Fixed(profile.feedback_rate),
            accuracy: Param::Fixed(profile.accuracy),
            positive_bias: Param::Fixed(profile.positive_bias),
            reward_size: IntervalParam::fixed(profile.reward_size),
            delay_ms: IntervalParam::fixed(profile.delay_ms),
            guidance_rate: Param::Fixed(profile.guidance_rate),
            guidance_accuracy: Param::Fixed(profile.guidance_accuracy),
            object_reward_rate: Param::Fixed(profile.object_reward_rate),
            object_reward_accuracy: Param::Fixed(profile.object_reward_accuracy),
            object_reward_fade_actions: Param::Fixed(profile.object_reward_fade_actions),
            first_feedback_rate: Param::Fixed(profile.first_feedback_rate),
            feedback_ramp_actions: Param::Fixed(profile.feedback_ramp_actions),
            gaze_reading: Param::Fixed(profile.gaze_reading),
            gaze_trust: Param::Fixed(profile.gaze_trust),
            ready_after_goals: Param::Fixed(profile.ready_after_goals),
        }
    }

    /// Every parameter but the two ranges, with its field.
    fn numbers(&self) -> [(Field, Param); 13] {
        [
            (Field::FeedbackRate, self.feedback_rate),
            (Field::Accuracy, self.accuracy),
            (Field::PositiveBias, self.positive_bias),
            (Field::GuidanceRate, self.guidance_rate),
            (Field::GuidanceAccuracy, self.guidance_accuracy),
            (Field::ObjectRewardRate, self.object_reward_rate),
            (Field::ObjectRewardAccuracy, self.object_reward_accuracy),
            (Field::ObjectRewardFadeActions, self.object_reward_fade_actions),
            (Field::FirstFeedbackRate, self.first_feedback_rate),
            (Field::FeedbackRampActions, self.feedback_ramp_actions),
            (Field::GazeReading, self.gaze_reading),
            (Field::GazeTrust, self.gaze_trust),
            (Field::ReadyAfterGoals, self.ready_after_goals),
        ]
    }

    /// The one profile, when every parameter is fixed.
    fn fixed_profile(&self) -> Option<TeacherProfile> {
        Some(TeacherProfile {
            feedback_rate: self.feedback_rate.fixed_value()?,
            accuracy: self.accuracy.fixed_value()?,
            positive_bias: self.positive_bias.fixed_value()?,
            reward_size: self.reward_size.fixed_value()?,
            delay_ms: self.delay_ms.fixed_value()?,
            guidance_rate: self.guidance_rate.fixed_value()?,
            guidance_accuracy: self.guidance_accuracy.fixed_value()?,
            object_reward_rate: self.object_reward_rate.fixed_value()?,
            object_reward_accuracy: self.object_reward_accuracy.fixed_value()?,
            object_reward_fade_actions: self.object_reward_fade_actions.fixed_value()?,
            first_feedback_rate: self.first_feedback_rate.fixed_value()?,
            feedback_ramp_actions: self.feedback_ramp_actions.fixed_value()?,
            gaze_reading: self.gaze_reading.fixed_value()?,
            gaze_trust: self.gaze_trust.fixed_value()?,
            ready_after_goals: self.ready_after_goals.fixed_value()?,
        })
    }
}

/// The first of the streams a population draws from (one per parameter end).
const POPULATION_STREAM: u64 = 0x9E09_0000;

/// Simulated participants whose teaching parameters are drawn from
/// distributions: a teacher file. A population of fixed parameters (the
/// presets) is one teacher for everyone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Population {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub teacher: Params,
}

impl Population {
    /// A preset: named as the preset, every participant its profile.
    pub fn preset(teacher: Teacher) -> Population {
        Population {
            description: teacher.description().to_owned(),
            ..Population::fixed(teacher.name(), teacher.profile())
        }
    }

    /// Everyone is `profile`.
    pub fn fixed(name: impl Into<String>, profile: TeacherProfile) -> Population {
        Population {
            name: name.into(),
            description: String::new(),
            teacher: Params::fixed(profile),
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether every participant has the same profile.
    pub fn is_fixed(&self) -> bool {
        self.teacher.fixed_profile().is_some()
    }

    /// The preset this population plays as: everyone has that preset's
    /// profile (whatever the population's name), so a bot that takes a
    /// [`Teacher`] plays the same sessions.
    pub fn as_preset(&self) -> Option<Teacher> {
        let profile = self.teacher.fixed_profile()?;
        Teacher::ALL.into_iter().find(|t| t.profile() == profile)
    }

    /// Checks every parameter: fixed values and the ends of uniform ranges
    /// within the parameter's [`Bounds`], low ≤ high, a normal's mean within
    /// them and its sd ≥ 0, a beta's a and b above 0 (for chances and sizes
    /// only).
    pub fn validate(&self) -> Result<(), TeacherError> {
        for (field, param) in self.teacher.numbers() {
            param.validate(field.name(), field.bounds())?;
        }
        self.teacher
            .reward_size
            .validate(Field::RewardSize.name(), Bounds::Size)?;
        self.teacher
            .delay_ms
            .validate(Field::DelayMs.name(), Bounds::Millis)
    }

    /// The profile of the participant of `participant_seed`: the same for
    /// the same seed. Each parameter (each end of a range) draws from its
    /// own ChaCha8 stream of the seed, apart from the agent's and the
    /// teacher's, so changing one parameter's distribution leaves the
    /// others' draws as they were. Values are clamped to their [`Bounds`].
    pub fn draw(&self, participant_seed: u64) -> TeacherProfile {
        // One teacher for everyone (the presets) needs no random numbers.
        if let Some(profile) = self.teacher.fixed_profile() {
            return profile;
        }
        let rng = |stream: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(participant_seed);
            rng.set_stream(POPULATION_STREAM + stream);
            rng
        };
        let p = &self.teacher;
        let chance = |param: Param, stream| param.draw(Bounds::Probability, &mut rng(stream));
        TeacherProfile {
            feedback_rate: chance(p.feedback_rate, 0),
            accuracy: chance(p.accuracy, 1),
            positive_bias: chance(p.positive_bias, 2),
            reward_size: p.reward_size.draw(Bounds::Size, &mut rng(3), &mut rng(4)),
            delay_ms: p.delay_ms.draw(Bounds::Millis, &mut rng(5), &mut rng(6)),
            guidance_rate: chance(p.guidance_rate, 7),
            guidance_accuracy: chance(p.guidance_accuracy, 8),
            object_reward_rate: chance(p.object_reward_rate, 9),
            object_reward_accuracy: chance(p.object_reward_accuracy, 10),
            object_reward_fade_actions: p.object_reward_fade_actions.draw(Bounds::Count, &mut rng(11)),
            first_feedback_rate: chance(p.first_feedback_rate, 12),
            feedback_ramp_actions: p.feedback_ramp_actions.draw(Bounds::Count, &mut rng(13)),
            gaze_reading: chance(p.gaze_reading, 14),
            ready_after_goals: p.ready_after_goals.draw(Bounds::Count, &mut rng(15)),
            gaze_trust: chance(p.gaze_trust, 16),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn people() -> Population {
        Population {
            name: "people".into(),
            description: String::new(),
            teacher: Params {
                feedback_rate: Param::Beta { a: 4.0, b: 2.0 },
                accuracy: Param::Normal { mean: 0.85, sd: 0.08 },
                positive_bias: Param::Uniform { low: 0.1, high: 0.4 },
                reward_size: IntervalParam {
                    low: Param::Uniform { low: 0.2, high: 0.6 },
                    high: Param::Fixed(1.0),
                },
                delay_ms: IntervalParam {
                    low: Param::Fixed(200.0),
                    high: Param::Normal {
                        mean: 700.0,
                        sd: 100.0,
                    },
                },
                guidance_rate: Param::Uniform { low: 0.3, high: 0.9 },
                guidance_accuracy: Param::Beta { a: 0.5, b: 0.5 },
                object_reward_rate: Param::Fixed(0.2),
                ..Params::fixed(TeacherProfile::EXPERT)
            },
        }
    }

    #[test]
    fn presets_are_valid_fixed_populations_of_their_profiles() {
        for teacher in Teacher::ALL {
            let population = Population::preset(teacher);
            assert_eq!(population.validate(), Ok(()));
            assert!(population.is_fixed());
            assert_eq!(population.name(), teacher.name());
            for seed in [0, 1, u64::MAX] {
                assert_eq!(population.draw(seed), teacher.profile());
            }
            assert_eq!(population.as_preset(), Some(teacher));
        }
        assert_eq!(Teacher::Expert.profile().validate(), Ok(()));
    }

    #[test]
    fn draws_are_deterministic_in_range_and_differ_between_participants() {
        let population = people();
        assert_eq!(population.validate(), Ok(()));
        assert!(!population.is_fixed());
        assert_eq!(population.as_preset(), None);
        let profiles: Vec<_> = (0..200).map(|seed| population.draw(seed)).collect();
        for (seed, profile) in profiles.iter().enumerate() {
            assert_eq!(*profile, population.draw(seed as u64));
            assert_eq!(profile.validate(), Ok(()), "{profile:?}");
            assert_eq!(profile.object_reward_rate, 0.2);
            assert!((0.1..=0.4).contains(&profile.positive_bias));
            assert!(profile.delay_ms.low <= profile.delay_ms.high);
        }
        let mean =
            |f: fn(&TeacherProfile) -> f64| profiles.iter().map(f).sum::<f64>() / profiles.len() as f64;
        // Beta(4, 2) has mean 2/3; the clamped normal's mean stays near 0.85.
        assert!((mean(|p| p.feedback_rate) - 2.0 / 3.0).abs() < 0.05);
        assert!((mean(|p| p.accuracy) - 0.85).abs() < 0.03);
        assert!((mean(|p| p.guidance_accuracy) - 0.5).abs() < 0.1);
        assert_ne!(profiles[0], profiles[1]);
    }

    #[test]
    fn changing_one_distribution_keeps_the_others_draws() {
        let mut other = people();
        other.teacher.accuracy = Param::Uniform { low: 0.0, high: 1.0 };
        for seed in 0..20 {
            let (a, b) = (people().draw(seed), other.draw(seed));
            assert_eq!(a.feedback_rate, b.feedback_rate);
            assert_eq!(a.delay_ms, b.delay_ms);
            assert_ne!(a.accuracy, b.accuracy);
        }
    }

    #[test]
    fn bad_parameters_are_named_with_their_bounds() {
        let mut p = people();
        p.teacher.accuracy = Param::Fixed(1.5);
        let err = p.validate().unwrap_err();
        assert_eq!(err.to_string(), "`accuracy` must be a number in [0, 1], got 1.5");
        let mut p = people();
        p.teacher.positive_bias = Param::Uniform { low: 0.4, high: 0.1 };
        assert!(
            matches!(p.validate(), Err(TeacherError::LowAboveHigh { field, .. }) if field == "positive_bias")
        );
        let mut p = people();
        p.teacher.delay_ms = IntervalParam::fixed(Interval {
            low: 700.0,
            high: 200.0,
        });
        assert!(matches!(p.validate(), Err(TeacherError::LowAboveHigh { field, .. }) if field == "delay_ms"));
        let mut p = people();
        p.teacher.reward_size.low = Param::Fixed(0.0);
        let err = p.validate().unwrap_err();
        assert_eq!(
            err.to_string(),
            "`reward_size.low` must be a number in (0, 1], got 0"
        );
        let mut p = people();
        p.teacher.feedback_rate = Param::Normal { mean: 0.5, sd: -1.0 };
        assert!(matches!(p.validate(), Err(TeacherError::BadSd { .. })));
        let mut p = people();
        p.teacher.feedback_rate = Param::Beta { a: 0.0, b: 1.0 };
        assert!(matches!(p.validate(), Err(TeacherError::BadBeta { .. })));
        let mut p = people();
        p.teacher.delay_ms.high = Param::Beta { a: 1.0, b: 1.0 };
        assert!(
            matches!(p.validate(), Err(TeacherError::BetaOutOfRange { field, .. }) if field == "delay_ms.high")
        );
        let profile = TeacherProfile {
            guidance_rate: f64::NAN,
            ..TeacherProfile::NOISY
        };
        assert!(
            matches!(profile.validate(), Err(TeacherError::OutOfRange { field, .. }) if field == "guidance_rate")
        );
    }

    #[test]
    fn populations_read_back_as_written() {
        let population = people();
        let json = serde_json::to_value(&population).unwrap();
        assert_eq!(
            json["teacher"]["feedback_rate"],
            serde_json::json!({"beta": {"a": 4.0, "b": 2.0}})
        );
        assert_eq!(json["teacher"]["object_reward_rate"], serde_json::json!(0.2));
        let back: Population = serde_json::from_value(json).unwrap();
        assert_eq!(back, population);
        let bad = serde_json::json!({"fixed": 1, "uniform": [0, 1]});
        assert!(serde_json::from_value::<Param>(bad).is_err());
        let unknown = serde_json::from_value::<Param>(serde_json::json!({"gamma": {"k": 1}})).unwrap_err();
        assert!(
            unknown.to_string().contains("unknown variant `gamma`"),
            "{unknown}"
        );
        let profile: TeacherProfile =
            serde_json::from_value(serde_json::to_value(TeacherProfile::NOISY).unwrap()).unwrap();
        assert_eq!(profile, TeacherProfile::NOISY);
    }
}
