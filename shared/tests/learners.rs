//! The learners of `docs/kitchen-spec.md` section 2.
#![cfg(not(target_arch = "wasm32"))]

use std::collections::BTreeSet;

use proptest::prelude::*;
use shared::replay::{rebuild_agent, reward};
use shared::simulate::{Plan, Teacher, play};
use shared::{Action, Agent, Choice, ChosenBy, Condition, Object, PreActionPhase, Variant, World};

fn forced(action: &str) -> Choice {
    Choice {
        action: action.parse().unwrap(),
        a_star: 1,
        chosen_by: ChosenBy::Default,
    }
}

#[test]
fn the_q_update_matches_the_formula_on_a_hand_worked_example() {
    let world = World::get(Variant::Online);
    let mut agent = Agent::new(world, Condition::Baseline, 1);
    let s0 = world.initial();
    let pick = world.action_id("pick_up:flour".parse().unwrap()).unwrap();
    agent.execute(forced("pick_up:flour")).unwrap();
    let s1 = agent.state();
    // Two messages in one cycle: H = clamp(0.6 + 0.7) = 1.
    agent.reward_arrived(reward(0.6));
    agent.reward_arrived(reward(0.7));
    // Give s1 a value to bootstrap from: max Q(s1, .) = 0.4.
    let go_left = world.action_id("go:left".parse().unwrap()).unwrap();
    agent.set_q(s1, go_left, 0.4);
    agent.choose_now().unwrap();
    // Q(s0, pick) = 0 + 0.3 * ((-0.04 + 1) + 0.75 * 0.4 - 0) = 0.378
    assert!((agent.q(s0, pick) - 0.378).abs() < 1e-12, "{}", agent.q(s0, pick));

    // A second update on the same pair moves from the old value.
    let mut again = Agent::new(world, Condition::Baseline, 1);
    again.set_q(s0, pick, 0.5);
    again.execute(forced("pick_up:flour")).unwrap();
    again.reward_arrived(reward(-0.2));
    again.choose_now().unwrap();
    // 0.5 + 0.3 * ((-0.04 - 0.2) + 0.75 * 0 - 0.5) = 0.278
    assert!((again.q(s0, pick) - 0.278).abs() < 1e-12);
}

#[test]
fn a_terminal_update_does_not_bootstrap_from_the_next_trial() {
    let world = World::get(Variant::Online);
    let mut agent = Agent::new(world, Condition::Baseline, 3);
    let s0 = world.initial();
    // s0 is worth a lot; the disaster's target must ignore it.
    for a in world.available(s0).collect::<Vec<_>>() {
        agent.set_q(s0, world.action_id(a).unwrap(), 10.0);
    }
    agent.execute(forced("pick_up:flour")).unwrap();
    agent.execute(forced("go:left")).unwrap();
    let at_oven = agent.state();
    let put = world.action_id("put_down:flour".parse().unwrap()).unwrap();
    let step = agent.execute(forced("put_down:flour")).unwrap();
    assert!(step.terminated);
    assert_eq!(agent.state(), s0, "the next choice is made in s0");
    agent.reward_arrived(reward(-0.5));
    agent.choose_now().unwrap();
    // 0 + 0.3 * (-1 - 0.5) = -0.45
    assert!((agent.q(at_oven, put) + 0.45).abs() < 1e-12);
}

#[test]
fn the_gaze_phase_names_exactly_the_objects_of_a_star() {
    let world = World::get(Variant::Online);
    let mut agent = Agent::new(world, Condition::GazeGuide, 11);
    for i in 0..400 {
        let expected: BTreeSet<Object> = agent
            .a_star_actions()
            .iter()
            .filter_map(|a| a.attention())
            .collect();
        let PreActionPhase::Gaze(objects) = agent.begin_phase() else {
            panic!("gaze-guide gazes")
        };
        let named: BTreeSet<Object> = objects.iter().collect();
        assert_eq!(named, expected);
        assert_eq!(named.len(), objects.len(), "each object once");
        let choice = agent.choose_now().unwrap();
        agent.execute(choice).unwrap();
        agent.reward_arrived(reward(if i % 3 == 0 { 1.0 } else { -0.5 }));
    }
}

#[test]
fn each_condition_has_its_own_pre_action_phase() {
    let world = World::get(Variant::Online);
    assert_eq!(
        Agent::new(world, Condition::Baseline, 0).begin_phase(),
        PreActionPhase::None
    );
    assert_eq!(
        Agent::new(world, Condition::Undo, 0).begin_phase(),
        PreActionPhase::None
    );
    assert_eq!(
        Agent::new(world, Condition::Guidance, 0).begin_phase(),
        PreActionPhase::AwaitGuidance
    );
}

#[test]
fn the_undo_learner_undoes_an_action_that_drew_strong_negative_feedback() {
    let world = World::get(Variant::Online);
    let mut agent = Agent::new(world, Condition::Undo, 5);
    agent.execute(forced("go:right")).unwrap();
    agent.reward_arrived(reward(-0.3));
    let choice = agent.choose_now().unwrap();
    assert_eq!(choice.chosen_by, ChosenBy::Undo);
    assert_eq!(choice.action, "go:left".parse::<Action>().unwrap());
    // Mild feedback (H = -0.25 is not below the threshold) is not undone.
    let mut mild = Agent::new(world, Condition::Undo, 5);
    mild.execute(forced("go:right")).unwrap();
    mild.reward_arrived(reward(-0.25));
    assert_ne!(mild.choose_now().unwrap().chosen_by, ChosenBy::Undo);
}

#[test]
fn nothing_is_undone_across_a_reset() {
    let world = World::get(Variant::Online);
    let mut agent = Agent::new(world, Condition::Undo, 5);
    agent.execute(forced("pick_up:eggs")).unwrap();
    agent.execute(forced("go:left")).unwrap();
    agent.execute(forced("put_down:eggs")).unwrap();
    agent.reward_arrived(reward(-1.0));
    assert_ne!(agent.choose_now().unwrap().chosen_by, ChosenBy::Undo);
}

/// Drives an agent for `cycles` with arbitrary feedback and guidance.
fn drive(
    condition: Condition,
    seed: u64,
    inputs: &[(i8, Option<u8>)],
    mut check: impl FnMut(&Agent, Option<Object>, bool, &Choice),
) {
    let world = World::get(Variant::Online);
    let objects = Variant::Online.objects();
    let mut agent = Agent::new(world, condition, seed);
    for &(feedback, guide) in inputs {
        let mut seen_object = None;
        if let Some(g) = guide {
            let object = objects[g as usize % objects.len()];
            if agent.guidance_arrived(object) {
                seen_object = Some(object);
            }
        }
        let state = agent.state();
        let choice = agent.choose_now().unwrap();
        let involving = world
            .available(state)
            .any(|a| seen_object.is_some_and(|o| a.involves(o)));
        check(&agent, seen_object, involving, &choice);
        agent.execute(choice).unwrap();
        agent.reward_arrived(reward(f64::from(feedback) / 4.0));
    }
}

proptest! {
    #[test]
    fn guidance_only_ever_chooses_actions_that_involve_the_seen_object(
        seed in any::<u64>(),
        inputs in prop::collection::vec((-4i8..=4, prop::option::of(0u8..3)), 1..200),
        gaze in any::<bool>(),
    ) {
        let condition = if gaze { Condition::GazeGuide } else { Condition::Guidance };
        drive(condition, seed, &inputs, |_, seen, involving, choice| {
            match choice.chosen_by {
                ChosenBy::Guidance => assert!(choice.action.involves(seen.expect("guided by a seen object"))),
                _ => assert!(!involving, "a seen object with actions involving it always guides"),
            }
        });
    }

    #[test]
    fn an_undo_is_never_undone(
        seed in any::<u64>(),
        inputs in prop::collection::vec((-4i8..=4, Just(None)), 1..300),
    ) {
        let mut last_was_undo = false;
        drive(Condition::Undo, seed, &inputs, |_, _, _, choice| {
            let undo = choice.chosen_by == ChosenBy::Undo;
            assert!(!(undo && last_was_undo), "two undos in a row");
            last_was_undo = undo;
        });
    }

    #[test]
    fn an_unseen_guidance_changes_nothing(
        seed in any::<u64>(),
        feedback in prop::collection::vec(-4i8..=4, 1..150),
    ) {
        let world = World::get(Variant::Online);
        let mut plain = Agent::new(world, Condition::Guidance, seed);
        let mut told = Agent::new(world, Condition::Guidance, seed);
        for f in feedback {
            // Guide to an object the agent cannot see, if there is one.
            let here = world.state(told.state());
            if let Some(&hidden) = Variant::Online.objects().iter().find(|&&o| !here.sees(o)) {
                assert!(!told.guidance_arrived(hidden));
            }
            let a = plain.choose_now().unwrap();
            let b = told.choose_now().unwrap();
            assert_eq!(a, b);
            plain.execute(a).unwrap();
            told.execute(b).unwrap();
            plain.reward_arrived(reward(f64::from(f) / 4.0));
            told.reward_arrived(reward(f64::from(f) / 4.0));
        }
    }
}

#[test]
fn the_same_seed_and_inputs_give_the_same_session() {
    let world = World::get(Variant::Online);
    for condition in Condition::ALL {
        let plan = Plan::new(condition, Teacher::Noisy, 99);
        assert_eq!(play(world, &plan), play(world, &plan));
    }
}

#[test]
fn an_agent_rebuilt_from_its_log_acts_as_the_original_would() {
    let world = World::get(Variant::Online);
    let plan = Plan::new(Condition::Undo, Teacher::Noisy, 4);
    let log = play(world, &plan);
    // Cut the log mid-training, rebuild, and compare the next choices with a
    // live agent fed the same prefix.
    let cut = log.iter().position(|e| e.step == 40).unwrap();
    let prefix = &log[..cut];
    let mut rebuilt = rebuild_agent(world, plan.condition, plan.seed, prefix).unwrap();
    let mut live = rebuild_agent(world, plan.condition, plan.seed, &[]).unwrap();
    for e in prefix {
        match &e.kind {
            shared::EventKind::Reward { value, .. } => {
                live.reward_arrived(*value);
            }
            shared::EventKind::Action { .. } => {
                let c = live.choose_now().unwrap();
                assert_eq!(Some(c), e.choice(), "the log is the agent's own");
                live.execute(c).unwrap();
            }
            _ => {}
        }
    }
    for _ in 0..20 {
        let (a, b) = (rebuilt.choose_now().unwrap(), live.choose_now().unwrap());
        assert_eq!(a, b);
        rebuilt.execute(a).unwrap();
        live.execute(b).unwrap();
    }
}

#[test]
fn test_mode_is_greedy_and_ends_in_a_goal_after_expert_training() {
    let world = World::get(Variant::Online);
    let plan = Plan::new(Condition::Baseline, Teacher::Expert, 8);
    let log = play(world, &plan);
    let m = shared::measures(world, plan.condition, &log).unwrap();
    assert_eq!(m.test_outcome, Some(shared::TestOutcome::Goal));
    assert_eq!(m.test_steps, Some(world.shortest_solution()));
    let tests: Vec<_> = log
        .iter()
        .filter_map(|e| e.choice())
        .filter(|c| c.chosen_by == ChosenBy::Greedy)
        .collect();
    assert_eq!(tests.len() as u32, world.shortest_solution());
}

#[test]
fn an_untaught_agent_is_truncated_or_fails_the_test() {
    let world = World::get(Variant::Online);
    let mut agent = Agent::new(world, Condition::Baseline, 2);
    let result = agent.run_test();
    assert_ne!(result.outcome, shared::TestOutcome::Goal);
    assert!(result.steps <= world.config().test_step_limit);
}

proptest! {
    /// The check's loop shortcut must not change its verdict: with distinct
    /// Q values (no ties) the greedy walk is compared with a plain walk of
    /// up to 100 steps through the kitchen.
    #[test]
    fn a_check_agrees_with_a_plain_greedy_walk(values in prop::collection::vec(-1000i32..1000, 2000)) {
        use rand::SeedableRng;
        use shared::{Kitchen, TestOutcome, TestResult, Outcome};
        let world = World::get(Variant::Online);
        let mut agent = Agent::new(world, Condition::Baseline, 0);
        let mut k = 0;
        for s in world.state_ids() {
            for (j, e) in world.edges(s).iter().enumerate() {
                // Distinct within a state: the value plus a tiny position offset.
                agent.set_q(s, e.action, f64::from(values[k % values.len()]) + j as f64 * 1e-3);
                k += 1;
            }
        }
        let mut kitchen = Kitchen::new(world);
        let limit = world.config().test_step_limit;
        let mut expected = TestResult { outcome: TestOutcome::Truncated, steps: limit };
        for steps in 1..=limit {
            let s = kitchen.state_id();
            let best = world.edges(s).iter().max_by(|a, b| agent.q(s, a.action).total_cmp(&agent.q(s, b.action))).unwrap();
            let step = kitchen.step(world.action(best.action)).unwrap();
            match step.outcome {
                Outcome::Goal => { expected = TestResult { outcome: TestOutcome::Goal, steps }; break; }
                Outcome::Disaster => { expected = TestResult { outcome: TestOutcome::Disaster, steps }; break; }
                Outcome::Continue => {}
            }
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        prop_assert_eq!(agent.check_test(&mut rng, u32::MAX), expected);
        let short = agent.check_test(&mut rng, world.shortest_solution());
        prop_assert_eq!(short.outcome == TestOutcome::Goal, expected.outcome == TestOutcome::Goal && expected.steps <= world.shortest_solution());
        prop_assert_eq!(agent.clone().run_test(), expected);
    }
}

#[test]
fn the_a_star_replay_computes_equals_what_the_agent_reported() {
    // Measures recompute |A*| from the log alone; for the agent's own logs
    // that is exactly the `a_star` it sent.
    let world = World::get(Variant::Online);
    for condition in Condition::ALL {
        for seed in 0..5 {
            let plan = Plan::new(condition, Teacher::Noisy, seed);
            let log = play(world, &plan);
            let mut replayed = Agent::new(world, condition, 12345);
            for event in &log {
                match &event.kind {
                    shared::EventKind::Reward { value, .. } => {
                        replayed.reward_arrived(*value);
                    }
                    shared::EventKind::Action {
                        a_star, chosen_by, ..
                    } if *chosen_by != ChosenBy::Greedy => {
                        assert_eq!(
                            replayed.a_star_size_at_choice(),
                            *a_star,
                            "{condition} seed {seed}"
                        );
                        replayed.execute(event.choice().unwrap()).unwrap();
                    }
                    _ => {}
                }
            }
        }
    }
}
