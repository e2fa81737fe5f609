//! The server's proof of a log: every choice must be the session's own
//! agent's, and time must be time that could have passed.
#![cfg(not(target_arch = "wasm32"))]

use shared::replay::Inconsistency;
use shared::simulate::{Plan, SimTiming, StopRule, Teacher, forged_perfect_session, play};
use shared::verify::{ACTION_GAP_TOLERANCE_MS, T_MS_LIMIT};
use shared::{
    Action, Condition, Event, EventKind, LogStage, Replay, ReplayError, SessionConfig, Variant, World,
};

fn config(seed: u64) -> SessionConfig {
    SessionConfig {
        seed,
        ..SessionConfig::default()
    }
}

fn session(condition: Condition, teacher: Teacher, seed: u64) -> Vec<Event> {
    let world = World::get(Variant::Online);
    play(
        world,
        &Plan {
            timing: SimTiming::from(&config(seed)),
            stop: StopRule {
                max_actions: 400,
                perfect_checks: 3,
            },
            ..Plan::new(condition, teacher, seed)
        },
    )
}

fn verify(condition: Condition, seed: u64, log: &[Event]) -> Result<LogStage, ReplayError> {
    let world = World::get(Variant::Online);
    Replay::verified_log(world, condition, &config(seed), log).map(|(replay, _)| replay.stage())
}

#[test]
fn every_honest_session_is_the_agents_own() {
    for condition in Condition::ALL {
        for teacher in [Teacher::Expert, Teacher::Noisy, Teacher::None] {
            for seed in 0..6 {
                let log = session(condition, teacher, seed);
                assert_eq!(
                    verify(condition, seed, &log),
                    Ok(LogStage::Tested),
                    "{condition} {teacher} seed {seed}"
                );
            }
        }
    }
}

#[test]
fn the_same_log_under_another_seed_is_refused() {
    let log = session(Condition::Baseline, Teacher::Expert, 3);
    let err = verify(Condition::Baseline, 4, &log).expect_err("another seed's agent chooses otherwise");
    assert_eq!(err.event_type, "action");
    assert!(
        matches!(err.reason, Inconsistency::NotTheAgentsChoice { .. }),
        "{}",
        err.reason
    );
}

/// The forgery of the attack: no training, then the 16 optimal actions
/// marked greedy and a perfect score.
#[test]
fn a_perfect_test_after_no_training_is_refused() {
    let world = World::get(Variant::Online);
    let log = forged_perfect_session(world);
    assert_eq!(log.len(), 19);
    // The world alone accepts it: every action is legal.
    assert!(Replay::log(world, Condition::Baseline, &log).is_ok());
    let err = verify(Condition::Baseline, 1, &log).expect_err("the agent would not have walked that path");
    assert_eq!(err.event_type, "action");
    assert!(err.index >= 2, "{err}");
    let message = err.to_string();
    assert!(message.contains("the agent's own choice here is `"), "{message}");
}

/// Why `log` is refused; the first event refused must be the one at `at`.
fn refused_at(condition: Condition, seed: u64, log: &[Event], at: usize) -> Inconsistency {
    let err = verify(condition, seed, log).expect_err("the log is refused");
    assert_eq!(err.index, at, "{err}");
    err.reason
}

/// Where the events that `pick` selects are in `log`.
fn positions(log: &[Event], pick: impl Fn(&Event) -> bool) -> Vec<usize> {
    (0..log.len()).filter(|&i| pick(&log[i])).collect()
}

/// Changes the first event that `pick` selects and returns where it is.
fn tamper(log: &mut [Event], pick: impl Fn(&Event) -> bool, change: impl FnOnce(&mut Event)) -> usize {
    let index = log.iter().position(pick).expect("such an event");
    change(&mut log[index]);
    index
}

#[test]
fn a_changed_choice_a_star_or_chooser_is_named() {
    let honest = session(Condition::Undo, Teacher::Noisy, 2);
    let mut log = honest.clone();
    let at = tamper(
        &mut log,
        |e| matches!(e.kind, EventKind::Action { a_star, .. } if a_star > 1),
        |e| {
            if let EventKind::Action { a_star, .. } = &mut e.kind {
                *a_star -= 1;
            }
        },
    );
    let why = refused_at(Condition::Undo, 2, &log, at);
    assert!(matches!(why, Inconsistency::NotTheAgentsChoice { .. }));

    let mut log = honest.clone();
    let at = tamper(
        &mut log,
        |e| {
            matches!(
                e.kind,
                EventKind::Action {
                    chosen_by: shared::ChosenBy::Undo,
                    ..
                }
            )
        },
        |e| {
            if let EventKind::Action { chosen_by, .. } = &mut e.kind {
                *chosen_by = shared::ChosenBy::Default;
            }
        },
    );
    refused_at(Condition::Undo, 2, &log, at);

    // A legal action other than the agent's, in training.
    let world = World::get(Variant::Online);
    let mut log = honest;
    let (at, other) = log
        .iter()
        .enumerate()
        .find_map(|(i, e)| {
            let EventKind::Action { action, .. } = e.kind else {
                return None;
            };
            let (replay, _) = Replay::log(world, Condition::Undo, &log[..i]).unwrap();
            let other = world
                .edges(replay.state())
                .iter()
                .map(|edge| world.action(edge.action))
                .find(|a| *a != action)?;
            Some((i, other))
        })
        .expect("a state with two actions");
    if let EventKind::Action { action, .. } = &mut log[at].kind {
        *action = other;
    }
    refused_at(Condition::Undo, 2, &log, at);
}

#[test]
fn a_test_step_must_be_the_greedy_agents() {
    let world = World::get(Variant::Online);
    let mut log = session(Condition::Baseline, Teacher::None, 5);
    let ready = log.iter().position(|e| e.kind == EventKind::Ready).unwrap();
    let first_test = ready + 1;
    let (replay, _) = Replay::log(world, Condition::Baseline, &log[..first_test]).unwrap();
    let EventKind::Action { action, .. } = log[first_test].kind else {
        panic!("the test begins with an action");
    };
    let other: Action = world
        .edges(replay.state())
        .iter()
        .map(|e| world.action(e.action))
        .find(|a| *a != action)
        .unwrap();
    if let EventKind::Action { action, .. } = &mut log[first_test].kind {
        *action = other;
    }
    // Later events no longer follow, but the first refused is the test step.
    refused_at(Condition::Baseline, 5, &log, first_test);
}

#[test]
fn gaze_is_the_agents_and_may_start_over_after_a_reload() {
    let honest = session(Condition::GazeGuide, Teacher::Expert, 1);
    let gazes = positions(&honest, |e| matches!(e.kind, EventKind::Gaze { .. }));
    assert!(!gazes.is_empty());
    // The first cycle's gaze, logged again from its start (a reload).
    let first_cycle: Vec<Event> = honest
        .iter()
        .take_while(|e| !matches!(e.kind, EventKind::Action { .. }))
        .filter(|e| matches!(e.kind, EventKind::Gaze { .. }))
        .cloned()
        .collect();
    let mut reloaded = honest.clone();
    let at = gazes[0] + 1;
    reloaded.splice(at..at, first_cycle[..1].iter().cloned());
    assert_eq!(verify(Condition::GazeGuide, 1, &reloaded), Ok(LogStage::Tested));

    // An object the agent does not consider: in a cycle whose gaze leaves
    // out an object of the kitchen, the first gaze names that object.
    let world = World::get(Variant::Online);
    let cycle_of = |at: usize| -> Vec<shared::Object> {
        let begin = honest[..at]
            .iter()
            .rposition(|e| e.choice().is_some())
            .map_or(0, |i| i + 1);
        let end = begin + honest[begin..].iter().position(|e| e.choice().is_some()).unwrap();
        honest[begin..end]
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Gaze { object, .. } => Some(object),
                _ => None,
            })
            .collect()
    };
    let (at, stranger) = gazes
        .iter()
        .find_map(|&at| {
            let considered = cycle_of(at);
            let stranger = shared::Object::ALL
                .into_iter()
                .find(|o| world.variant().has(*o) && !considered.contains(o))?;
            Some((at, stranger))
        })
        .expect("a cycle whose gaze leaves an object out");
    let mut log = honest.clone();
    log[at].kind = EventKind::Gaze {
        object: stranger,
        ms: 1000,
    };
    let why = refused_at(Condition::GazeGuide, 1, &log, at);
    assert!(matches!(why, Inconsistency::NotTheAgentsGaze { .. }), "{why}");

    // A gaze of another length.
    let EventKind::Gaze { object, .. } = honest[gazes[0]].kind else {
        unreachable!()
    };
    let mut log = honest;
    log[gazes[0]].kind = EventKind::Gaze { object, ms: 10 };
    let err = verify(Condition::GazeGuide, 1, &log).unwrap_err();
    assert_eq!(
        err.reason,
        Inconsistency::GazeLength {
            expected: 1000,
            got: 10
        }
    );
}

#[test]
fn training_actions_keep_the_action_time_apart() {
    let log = session(Condition::Baseline, Teacher::Expert, 8);
    let actions = positions(&log, |e| {
        e.choice()
            .is_some_and(|c| c.chosen_by != shared::ChosenBy::Greedy)
    });
    let (first, second) = (actions[0], actions[1]);
    let least = u64::from(config(8).action_ms) - ACTION_GAP_TOLERANCE_MS;
    // Everything from the second action on comes sooner by the same amount;
    // events between the two actions must not be later than the second.
    let sooner = |by: u64| {
        let mut log = log.clone();
        for e in &mut log[second..] {
            e.t_ms -= by;
        }
        let second_at = log[second].t_ms;
        for e in &mut log[first + 1..second] {
            e.t_ms = e.t_ms.min(second_at);
        }
        log
    };
    let gap = log[second].t_ms - log[first].t_ms;
    let shift = gap - least + 1;
    let why = refused_at(Condition::Baseline, 8, &sooner(shift), second);
    assert!(matches!(why, Inconsistency::TooSoon { .. }), "{why}");
    // Exactly the least gap is fine.
    assert_eq!(
        verify(Condition::Baseline, 8, &sooner(shift - 1)),
        Ok(LogStage::Tested)
    );
}

#[test]
fn t_ms_must_stay_below_two_to_the_53() {
    let world = World::get(Variant::Online);
    let log = [Event::new(0, T_MS_LIMIT, EventKind::Start)];
    let err = Replay::log(world, Condition::Baseline, &log).unwrap_err();
    assert_eq!(err.reason, Inconsistency::TimeOutOfRange { got: T_MS_LIMIT });
    let log = [Event::new(0, T_MS_LIMIT - 1, EventKind::Start)];
    assert!(Replay::log(world, Condition::Baseline, &log).is_ok());
}

#[test]
fn a_batch_the_agent_refuses_leaves_the_replay_as_it_was() {
    let world = World::get(Variant::Online);
    let log = session(Condition::Guidance, Teacher::Noisy, 9);
    let half = log.len() / 2;
    let mut replay = Replay::verifying(world, Condition::Guidance, &config(9));
    replay.check_batch(&log[..half]).unwrap();
    let mut bad = log[half..].to_vec();
    let at = tamper(
        &mut bad,
        |e| e.choice().is_some(),
        |e| {
            if let EventKind::Action { a_star, .. } = &mut e.kind {
                *a_star += 1;
            }
        },
    );
    assert_eq!(replay.check_batch(&bad).unwrap_err().index, at);
    // The honest rest still follows.
    replay.check_batch(&log[half..]).unwrap();
    assert_eq!(replay.stage(), LogStage::Tested);
}

#[test]
fn a_following_replay_takes_what_verification_refuses_and_names_the_agents_own_choice() {
    let world = World::get(Variant::Online);
    for condition in Condition::ALL {
        // Choices not the agent's, gaze at random objects, actions 10 ms apart.
        let log = shared::simulate::own_choices(world, condition, 5, 60);
        assert!(verify(condition, 5, &log).is_err(), "{condition}");
        let mut replay = Replay::following(world, condition, &config(5));
        let mut overruled = 0;
        for event in &log {
            replay.apply(event).unwrap();
            if let (Some(logged), Some(own)) = (event.choice(), replay.overruled()) {
                assert_ne!(logged, own);
                overruled += 1;
            }
        }
        assert_eq!(replay.stage(), LogStage::Tested);
        assert!(overruled > 30, "{condition}: {overruled}");
        // The agent's own log: nothing overruled.
        let honest = session(condition, Teacher::Noisy, 5);
        let mut replay = Replay::following(world, condition, &config(5));
        for event in &honest {
            replay.apply(event).unwrap();
            assert_eq!(replay.overruled(), None, "{condition}");
        }
    }
}
