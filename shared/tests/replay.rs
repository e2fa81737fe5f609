//! Replay rejects each kind of bad log, and measures follow from good ones.
#![cfg(not(target_arch = "wasm32"))]

use serde_json::{Value, json};
use shared::replay::Inconsistency;
use shared::simulate::{Plan, Teacher, play};
use shared::{Condition, Event, LogStage, Replay, Variant, World, measures, parse_events};

fn events(values: &[Value]) -> Vec<Event> {
    parse_events(values).expect("well-formed events")
}

/// Replays `log` in `condition` and returns the first error's index and reason.
fn reject(condition: Condition, log: &[Value]) -> (usize, Inconsistency) {
    let world = World::get(Variant::Online);
    let err = Replay::log(world, condition, &events(log)).expect_err("the log is inconsistent");
    (err.index, err.reason)
}

fn start() -> Value {
    json!({"type": "start", "step": 0, "t_ms": 0})
}

fn action(step: u32, action: &str) -> Value {
    json!({"type": "action", "step": step, "t_ms": 100 * (step + 1), "action": action, "a_star": 1, "chosen_by": "default"})
}

#[test]
fn a_log_must_begin_with_start() {
    let (i, why) = reject(Condition::Baseline, &[action(0, "go:left")]);
    assert_eq!((i, why), (0, Inconsistency::NotStarted));
    let (i, why) = reject(Condition::Baseline, &[start(), start()]);
    assert_eq!((i, why), (1, Inconsistency::AlreadyStarted));
}

#[test]
fn an_action_that_is_not_available_is_named() {
    let (i, why) = reject(
        Condition::Baseline,
        &[start(), action(0, "go:right"), action(1, "pick_up:flour")],
    );
    assert_eq!(i, 2);
    assert!(matches!(why, Inconsistency::ActionNotAvailable { .. }), "{why}");
    assert!(why.to_string().contains("pick_up:flour"));
}

#[test]
fn steps_out_of_order_are_rejected() {
    let (i, why) = reject(Condition::Baseline, &[start(), action(1, "go:right")]);
    assert_eq!(
        (i, why),
        (1, Inconsistency::StepOutOfOrder { expected: 0, got: 1 })
    );
    let reward_too_late = json!({"type": "reward", "step": 0, "t_ms": 500, "value": 1});
    let (i, _) = reject(
        Condition::Baseline,
        &[start(), action(0, "go:right"), reward_too_late],
    );
    assert_eq!(i, 2);
}

#[test]
fn time_that_goes_back_is_rejected() {
    let late = json!({"type": "start", "step": 0, "t_ms": 900});
    let early = json!({"type": "action", "step": 0, "t_ms": 10, "action": "go:left", "a_star": 1, "chosen_by": "default"});
    let (_, why) = reject(Condition::Baseline, &[late, early]);
    assert!(matches!(why, Inconsistency::TimeWentBack { .. }));
}

#[test]
fn malformed_events_are_named_before_replay() {
    let bad = [
        json!({"type": "reward", "step": 0, "t_ms": 1, "value": 1.5}),
        json!({"type": "teleport", "step": 0, "t_ms": 1}),
        json!({"type": "guidance", "step": 0, "t_ms": 1, "object": "cake"}),
        json!({"type": "action", "step": 0, "t_ms": 1, "action": "fly:away", "a_star": 1, "chosen_by": "default"}),
        json!({"type": "action", "step": 0, "t_ms": 1, "action": "go:left", "a_star": 1, "chosen_by": "whim"}),
        json!({"type": "start", "t_ms": 1}),
    ];
    for (n, event) in bad.iter().enumerate() {
        let err = parse_events(&[start(), event.clone()]).expect_err("malformed");
        assert_eq!(err.index, 1, "case {n}: {}", err.message);
    }
}

#[test]
fn objects_of_the_other_variant_are_rejected() {
    let spoon = json!({"type": "reward", "step": 0, "t_ms": 1, "value": 0.5, "object": "spoon"});
    let (_, why) = reject(Condition::Baseline, &[start(), spoon]);
    assert!(matches!(why, Inconsistency::UnknownObject { .. }));
}

#[test]
fn guidance_and_gaze_belong_to_their_conditions() {
    // A guidance message in baseline is a participant's act: logged, never seen.
    let guidance = json!({"type": "guidance", "step": 0, "t_ms": 1, "object": "tray"});
    let world = World::get(Variant::Online);
    let (_, replayed) = Replay::log(world, Condition::Baseline, &events(&[start(), guidance])).unwrap();
    assert_eq!(replayed[1].seen, Some(false));
    // The agent's own acts must fit its condition.
    let gaze = json!({"type": "gaze", "step": 0, "t_ms": 1, "object": "tray", "ms": 1000});
    let (_, why) = reject(Condition::Guidance, &[start(), gaze]);
    assert!(matches!(why, Inconsistency::NotInCondition { .. }));
    let undo = json!({"type": "action", "step": 0, "t_ms": 1, "action": "go:left", "a_star": 1, "chosen_by": "undo"});
    let (_, why) = reject(Condition::Guidance, &[start(), undo]);
    assert!(matches!(why, Inconsistency::WrongChooser { .. }));
}

#[test]
fn guidance_is_seen_only_where_the_object_is_or_in_hand() {
    let world = World::get(Variant::Online);
    let log = events(&[
        start(),
        json!({"type": "guidance", "step": 0, "t_ms": 1, "object": "tray"}),
        action(0, "go:right"),
        json!({"type": "guidance", "step": 1, "t_ms": 200, "object": "tray"}),
    ]);
    let (_, replayed) = Replay::log(world, Condition::Guidance, &log).unwrap();
    assert_eq!(
        replayed[1].seen,
        Some(true),
        "the tray is on the shelf, where Sophie is"
    );
    assert_eq!(replayed[3].seen, Some(false), "Sophie is at the table now");
}

#[test]
fn a_star_must_fit_the_state() {
    let zero = json!({"type": "action", "step": 0, "t_ms": 1, "action": "go:left", "a_star": 0, "chosen_by": "default"});
    let wide = json!({"type": "action", "step": 0, "t_ms": 1, "action": "go:left", "a_star": 6, "chosen_by": "default"});
    for bad in [zero, wide] {
        let (_, why) = reject(Condition::Baseline, &[start(), bad]);
        assert!(matches!(why, Inconsistency::AStarOutOfRange { .. }));
    }
}

#[test]
fn test_mode_is_greedy_and_its_end_must_match_replay() {
    let ready = json!({"type": "ready", "step": 0, "t_ms": 50});
    let not_greedy = action(0, "go:right");
    let (_, why) = reject(Condition::Baseline, &[start(), ready.clone(), not_greedy]);
    assert!(matches!(why, Inconsistency::WrongChooser { .. }));

    let greedy = |step: u32, a: &str| json!({"type": "action", "step": step, "t_ms": 100 + step, "action": a, "a_star": 1, "chosen_by": "greedy"});
    let early_end =
        json!({"type": "test_end", "step": 1, "t_ms": 200, "outcome": "disaster", "steps": 1, "score": 0});
    let (_, why) = reject(
        Condition::Baseline,
        &[start(), ready.clone(), greedy(0, "go:left"), early_end],
    );
    assert!(matches!(why, Inconsistency::TestNotOver { .. }));

    let disaster = [
        start(),
        ready.clone(),
        greedy(0, "pick_up:eggs"),
        greedy(1, "go:left"),
        greedy(2, "put_down:eggs"),
    ];
    // The test was a disaster in 3 steps: its end must say so.
    let ended = |outcome: &str, steps: u32| {
        let end = json!({"type": "test_end", "step": 3, "t_ms": 300, "outcome": outcome, "steps": steps, "score": 0});
        [disaster.as_slice(), &[end]].concat()
    };
    for (outcome, steps, wrong) in [("goal", 3, "outcome"), ("disaster", 2, "steps")] {
        let (_, why) = reject(Condition::Baseline, &ended(outcome, steps));
        assert!(
            matches!(why, Inconsistency::TestEndMismatch { field, .. } if field == wrong),
            "{outcome} in {steps}: {why}"
        );
    }
    let right = ended("disaster", 3);
    let world = World::get(Variant::Online);
    let (replay, _) = Replay::log(world, Condition::Baseline, &events(&right)).unwrap();
    assert_eq!(replay.stage(), LogStage::Tested);
    let mut after = right.clone();
    after.push(json!({"type": "reward", "step": 3, "t_ms": 400, "value": 1}));
    let (_, why) = reject(Condition::Baseline, &after);
    assert!(matches!(why, Inconsistency::WrongStage { .. }));
}

#[test]
fn claims_of_goal_and_disaster_are_checked() {
    let claim = json!({"type": "goal", "step": 1, "t_ms": 500});
    let (_, why) = reject(Condition::Baseline, &[start(), action(0, "go:right"), claim]);
    assert!(matches!(why, Inconsistency::ClaimMismatch { .. }));
    let world = World::get(Variant::Online);
    let fine = events(&[
        start(),
        action(0, "pick_up:eggs"),
        action(1, "go:left"),
        action(2, "put_down:eggs"),
        json!({"type": "disaster", "step": 3, "t_ms": 400}),
        json!({"type": "trial_start", "step": 3, "t_ms": 400}),
    ]);
    assert!(Replay::log(world, Condition::Baseline, &fine).is_ok());
    // Walking back to s0 is no new trial.
    let walked_back = [
        start(),
        action(0, "go:right"),
        action(1, "go:left"),
        json!({"type": "trial_start", "step": 2, "t_ms": 300}),
    ];
    let (i, why) = reject(Condition::Baseline, &walked_back);
    assert_eq!(i, 3);
    assert!(matches!(why, Inconsistency::ClaimMismatch { .. }));
}

#[test]
fn a_refused_batch_changes_nothing() {
    let world = World::get(Variant::Online);
    let mut replay = Replay::new(world, Condition::Baseline);
    replay
        .check_batch(&events(&[start(), action(0, "go:right")]))
        .unwrap();
    let before = (replay.next_step(), replay.events(), replay.state());
    let err = replay
        .check_batch(&events(&[action(1, "go:right"), action(2, "pick_up:tray")]))
        .unwrap_err();
    assert_eq!(err.index, 1);
    assert_eq!((replay.next_step(), replay.events(), replay.state()), before);
}

#[test]
fn every_simulated_log_replays_and_its_measures_are_consistent() {
    let world = World::get(Variant::Online);
    for condition in Condition::ALL {
        for teacher in [Teacher::Expert, Teacher::Noisy] {
            for seed in 0..10 {
                let plan = Plan::new(condition, teacher, seed);
                let m = measures(world, condition, &play(world, &plan)).unwrap();
                assert_eq!(m.stage, LogStage::Tested);
                assert!(m.failures_before_goal <= m.failures);
                assert!(m.failures <= m.trials);
                assert!(m.actions_to_goal.is_none_or(|g| g <= m.actions));
                assert!(m.states >= 1);
                assert_eq!(m.pct_guidance_low.is_some(), condition.has_guidance());
            }
        }
    }
}

#[test]
fn measures_are_counted_as_the_spec_defines_them() {
    // Two trials: a disaster (eggs into the oven), then a walk to the table.
    let world = World::get(Variant::Online);
    let log = events(&[
        start(),
        action(0, "pick_up:eggs"),
        json!({"type": "reward", "step": 1, "t_ms": 150, "value": 0.5, "object": "eggs"}),
        action(1, "go:left"),
        json!({"type": "reward", "step": 2, "t_ms": 250, "value": -1}),
        action(2, "put_down:eggs"),
        json!({"type": "reward", "step": 3, "t_ms": 350, "value": -0.5, "object": "tray"}),
        action(3, "go:right"),
        json!({"type": "ready", "step": 4, "t_ms": 90_000}),
    ]);
    let m = measures(world, Condition::Baseline, &log).unwrap();
    assert_eq!(m.trials, 2);
    assert_eq!(m.actions, 4);
    assert_eq!(m.failures, 1);
    assert_eq!(m.failures_before_goal, 1);
    assert_eq!(m.actions_to_goal, None);
    // s0, eggs held, at the oven with eggs, the disaster state, table.
    assert_eq!(m.states, 5);
    assert_eq!(m.object_rewards, 2);
    assert_eq!(m.rewards_per_action, Some(0.75));
    assert_eq!(m.pct_positive_rewards, Some(100.0 / 3.0));
    // The eggs reward is about the last action's object; the tray one is not.
    assert_eq!(m.pct_object_rewards_last_object, Some(50.0));
    // After the disaster the kitchen is back in s0: the empty tray on the
    // shelf, Sophie at the shelf.
    assert_eq!(m.rewards_empty_container_shelf, 1);
    assert_eq!(m.training_seconds, Some(90.0));
    assert_eq!(m.pct_guidance_low, None, "undefined in baseline");
    assert_eq!(m.test_outcome, None);
}

#[test]
fn a_stored_reward_reads_back_as_the_value_that_was_replayed() {
    // Found by the `replay` fuzz target: serde_json's default float parser is
    // off by one ulp for some doubles (about 1 in 10 in [-1, 1]), so the
    // stored body of a reward read back as another value than the one the
    // batch was replayed with.
    for text in ["-2.7226523566839745e-40", "0.21190859973267218"] {
        let body = format!(r#"{{"step":0,"t_ms":1,"type":"reward","value":{text}}}"#);
        let sent: Value = serde_json::from_str(&body).unwrap();
        let event = parse_events(&[sent]).unwrap().remove(0);
        let shared::EventKind::Reward { value, .. } = event.kind else {
            panic!("a reward")
        };
        assert_eq!(
            value.value().to_bits(),
            text.parse::<f64>().unwrap().to_bits(),
            "{text}"
        );
        let stored = serde_json::to_string(&event).unwrap();
        assert_eq!(stored, body);
        assert_eq!(serde_json::from_str::<Event>(&stored).unwrap(), event);
    }
}
