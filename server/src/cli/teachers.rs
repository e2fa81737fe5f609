//! `--teacher`: a preset (`expert`, `noisy`, `none`) or a teacher file, a
//! TOML description of a population of simulated teachers (`teachers/` at
//! the repository's root has the presets as files and `people.toml`).

use std::path::Path;

use shared::simulate::Teacher;
use study::population::Population;

/// `teachers/people.toml`, built in: simulated people, the population the
/// source's tables of non-experts are set beside.
const PEOPLE: &str = include_str!("../../../teachers/people.toml");

/// The built-in population of simulated people (`--teacher people`).
pub fn people() -> Population {
    parse_teacher_file("people", PEOPLE).expect("teachers/people.toml is a valid teacher file")
}

/// The teachers of `arg`: a preset's name gives the preset, `people` the
/// built-in population of simulated people; anything else is
/// the path of a teacher file, read, parsed and checked. The error names the
/// file and what is wrong (the line, the parameter, the allowed values).
pub fn parse_teacher(arg: &str) -> Result<Population, String> {
    if let Ok(preset) = arg.parse::<Teacher>() {
        return Ok(Population::preset(preset));
    }
    if arg == "people" {
        return Ok(people());
    }
    let text = std::fs::read_to_string(Path::new(arg)).map_err(|e| {
        format!(
            "the teacher {arg:?} is neither a preset (expert, noisy, none, people) nor a readable teacher file: {e}"
        )
    })?;
    parse_teacher_file(arg, &text)
}

/// The population the teacher file `text` describes; `file` names it in
/// errors.
pub fn parse_teacher_file(file: &str, text: &str) -> Result<Population, String> {
    let population: Population = toml::from_str(text).map_err(|e| format!("teacher file {file}: {e}"))?;
    population
        .validate()
        .map_err(|e| format!("teacher file {file}: [teacher] {e}"))?;
    Ok(population)
}

#[cfg(test)]
mod tests {
    use shared::events::EventKind;
    use shared::simulate::{Plan, StopRule, play};
    use shared::teacher::TeacherProfile;
    use shared::{Condition, Variant, World};

    use super::*;

    #[test]
    fn every_preset_file_is_its_preset() {
        let files = [
            (Teacher::Expert, include_str!("../../../teachers/expert.toml")),
            (Teacher::Noisy, include_str!("../../../teachers/noisy.toml")),
            (Teacher::None, include_str!("../../../teachers/none.toml")),
        ];
        for (teacher, text) in files {
            let parsed = parse_teacher_file(teacher.name(), text).unwrap();
            assert_eq!(parsed, Population::preset(teacher));
            assert_eq!(parsed.as_preset(), Some(teacher));
            assert_eq!(
                parse_teacher(teacher.name()).unwrap(),
                Population::preset(teacher)
            );
        }
    }

    #[test]
    fn people_draw_their_own_teachers() {
        let people = parse_teacher_file("people.toml", PEOPLE).unwrap();
        assert_eq!(people.name(), "people");
        assert!(!people.is_fixed());
        assert_eq!(people.as_preset(), None);
        let profiles: Vec<TeacherProfile> = (0..100).map(|seed| people.draw(seed)).collect();
        for (seed, profile) in profiles.iter().enumerate() {
            assert_eq!(
                *profile,
                people.draw(seed as u64),
                "the same seed, the same teacher"
            );
            assert_eq!(profile.validate(), Ok(()));
            assert!((0.2..=0.5).contains(&profile.positive_bias));
            assert!((0.3..=0.7).contains(&profile.reward_size.low) && profile.reward_size.high == 1.0);
            assert_eq!((profile.delay_ms.low, profile.delay_ms.high), (200.0, 700.0));
            assert!((0.4..=0.9).contains(&profile.guidance_rate));
            assert!((0.1..=0.5).contains(&profile.object_reward_rate));
            assert!((100.0..=500.0).contains(&profile.object_reward_fade_actions));
            assert!((0.4..=1.0).contains(&profile.gaze_reading) && profile.gaze_trust <= 0.3);
            assert!((1.0..=3.0).contains(&profile.ready_after_goals));
        }
        for pair in profiles.windows(2) {
            assert_ne!(pair[0], pair[1]);
        }
        // A drawn teacher plays a session of messages of its sizes and delays.
        let plan = Plan {
            teacher: profiles[0],
            stop: StopRule {
                max_actions: 200,
                perfect_checks: 3,
            },
            ..Plan::new(Condition::GazeGuide, Teacher::None, 0)
        };
        let log = play(World::get(Variant::Online), &plan);
        let values: Vec<f64> = log
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Reward { value, .. } => Some(value.value()),
                _ => None,
            })
            .collect();
        assert!(!values.is_empty());
        assert!(
            values
                .iter()
                .all(|v| v.abs() >= profiles[0].reward_size.low && v.abs() <= 1.0)
        );
    }

    /// The error of a teacher file `text` whose `[teacher]` table is people's
    /// with `line` (a parameter's key and value) in place of that parameter's.
    fn error_with(line: &str) -> String {
        let key = line.split(' ').next().unwrap();
        let text: String = PEOPLE
            .lines()
            .map(|l| {
                if l.starts_with(&format!("{key} ")) {
                    line
                } else {
                    l
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        assert_ne!(text, PEOPLE, "{key} is a parameter of people.toml");
        parse_teacher_file("bad.toml", &text).unwrap_err()
    }

    #[test]
    fn bad_files_are_refused_naming_the_file_and_the_problem() {
        let cases = [
            // A probability outside [0, 1].
            ("accuracy = 1.2", &["bad.toml", "`accuracy`", "[0, 1]", "1.2"][..]),
            (
                "feedback_rate = { uniform = [0.5, 1.5] }",
                &["`feedback_rate`", "[0, 1]"],
            ),
            // A range with low above high.
            (
                "delay_ms = { low = 700, high = 200 }",
                &["`delay_ms`", "low (700) is above high (200)"],
            ),
            (
                "positive_bias = { uniform = [0.4, 0.1] }",
                &["`positive_bias`", "above"],
            ),
            ("reward_size = 0", &["`reward_size.low`", "(0, 1]"]),
            // A count below 0, and a chance of the newer parameters above 1.
            ("ready_after_goals = -1", &["`ready_after_goals`", "a number ≥ 0"]),
            (
                "object_reward_fade_actions = { uniform = [-5, 10] }",
                &["`object_reward_fade_actions`", "≥ 0"],
            ),
            ("gaze_reading = 1.5", &["`gaze_reading`", "[0, 1]"]),
            // An unknown distribution.
            (
                "accuracy = { gamma = { k = 2 } }",
                &["unknown variant `gamma`", "uniform", "accuracy"],
            ),
            (
                "accuracy = { normal = { mean = 0.8 } }",
                &["missing field `sd`", "accuracy"],
            ),
            (
                "accuracy = { normal = { mean = 0.8, sd = -1 } }",
                &["`accuracy`", "sd"],
            ),
            ("accuracy = { beta = { a = 0, b = 2 } }", &["`accuracy`", "beta"]),
            (
                "delay_ms = { uniform = [200, 700] }",
                &["unknown field `uniform`", "low", "delay_ms"],
            ),
            ("accuracy = \"high\"", &["a number or a distribution", "accuracy"]),
            // An unknown parameter.
            (
                "accuracy_rate = 0.5",
                &["unknown field `accuracy_rate`", "feedback_rate"],
            ),
        ];
        for (line, expected) in cases {
            let err = if line.starts_with("accuracy_rate") {
                let text = PEOPLE.replace("\naccuracy = ", "\naccuracy_rate = 0.5\naccuracy = ");
                parse_teacher_file("bad.toml", &text).unwrap_err()
            } else {
                error_with(line)
            };
            for part in expected {
                assert!(err.contains(part), "{line}: {part:?} not in {err}");
            }
            assert!(err.starts_with("teacher file bad.toml: "), "{err}");
        }
        // A malformed file, an unknown top-level key, a missing parameter.
        let err = parse_teacher_file("bad.toml", "name = \"x\"\n[teacher\n").unwrap_err();
        assert!(err.contains("bad.toml") && err.contains("line 2"), "{err}");
        let text = PEOPLE.replace("name = \"people\"", "name = \"people\"\nseed = 3");
        let err = parse_teacher_file("bad.toml", &text).unwrap_err();
        assert!(err.contains("unknown field `seed`"), "{err}");
        let text = PEOPLE.replace("guidance_rate = ", "# guidance_rate = ");
        let err = parse_teacher_file("bad.toml", &text).unwrap_err();
        assert!(err.contains("missing field `guidance_rate`"), "{err}");
        // Neither a preset nor a file.
        let err = parse_teacher("experts").unwrap_err();
        assert!(
            err.contains("\"experts\"") && err.contains("expert, noisy, none"),
            "{err}"
        );
    }

    #[test]
    fn a_teacher_file_is_read_from_its_path() {
        let dir = std::env::temp_dir().join(format!("sophie-teachers-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("people.toml");
        std::fs::write(&path, PEOPLE).unwrap();
        let parsed = parse_teacher(path.to_str().unwrap()).unwrap();
        assert_eq!(parsed, parse_teacher_file("people.toml", PEOPLE).unwrap());
        std::fs::write(&path, PEOPLE.replace("\naccuracy = {", "\naccuracy = 2 # {")).unwrap();
        let err = parse_teacher(path.to_str().unwrap()).unwrap_err();
        assert!(
            err.contains(path.to_str().unwrap()) && err.contains("`accuracy`"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
