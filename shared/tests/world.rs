//! The world's invariants, checked against the transition function itself.
#![cfg(not(target_arch = "wasm32"))]

use std::collections::{HashMap, HashSet, VecDeque};

use proptest::prelude::*;
use shared::world::{Location, UNREACHABLE, all_actions, transition};
use shared::{Action, Kitchen, Object, Outcome, State, Variant, World};

/// Breadth-first search over `transition` alone (not the world's tables):
/// every reachable state with its distance from s0.
fn reachable(variant: Variant) -> HashMap<State, u32> {
    let mut dist = HashMap::from([(State::INITIAL, 0)]);
    let mut queue = VecDeque::from([State::INITIAL]);
    while let Some(s) = queue.pop_front() {
        for a in all_actions(variant) {
            if let Some((next, _)) = transition(variant, s, a)
                && !dist.contains_key(&next)
            {
                dist.insert(next, dist[&s] + 1);
                queue.push_back(next);
            }
        }
    }
    dist
}

fn conserves_objects(variant: Variant, before: &State, after: &State) -> bool {
    let held = Object::ALL
        .iter()
        .filter(|&&o| after.location(o) == Location::Held)
        .count();
    let unused_untouched = Object::ALL
        .iter()
        .filter(|o| !variant.has(**o))
        .all(|&o| after.location(o) == Location::Shelf && before.location(o) == Location::Shelf);
    held <= 1 && unused_untouched
}

#[test]
fn the_shortest_solution_and_the_widest_state_are_found_by_search() {
    for variant in Variant::ALL {
        let world = World::get(variant);
        let states = reachable(variant);
        // Shortest solution: the nearest goal state from s0 in the search.
        let shortest = states
            .iter()
            .filter(|(s, _)| s.is_goal())
            .map(|(_, d)| *d)
            .min()
            .unwrap();
        let widest = states
            .keys()
            .map(|&s| {
                all_actions(variant)
                    .into_iter()
                    .filter(|&a| transition(variant, s, a).is_some())
                    .count()
            })
            .max()
            .unwrap();
        assert_eq!(world.shortest_solution(), shortest, "{variant}");
        assert_eq!(world.max_actions(), widest, "{variant}");
        assert_eq!(world.state_count(), states.len(), "{variant}");
        // The world's own solution is a solution of that length.
        let mut kitchen = Kitchen::new(world);
        let solution = world.solution();
        assert_eq!(solution.len() as u32, shortest);
        let last = solution.iter().map(|&a| kitchen.step(a).unwrap()).last().unwrap();
        assert_eq!(last.outcome, Outcome::Goal);
    }
}

#[test]
fn the_spec_solution_of_the_online_kitchen_is_a_shortest_one() {
    let spec = "pick_up:tray go:right put_down:tray go:left pick_up:flour go:right use:flour:tray \
                put_down:flour go:left pick_up:eggs go:right use:eggs:tray put_down:eggs pick_up:tray \
                go:right put_down:tray";
    let world = World::get(Variant::Online);
    let mut kitchen = Kitchen::new(world);
    let steps: Vec<_> = spec
        .split_whitespace()
        .map(|a| kitchen.step(a.parse().unwrap()).unwrap())
        .collect();
    assert!(steps[..steps.len() - 1].iter().all(|s| !s.terminated));
    assert_eq!(steps.last().unwrap().outcome, Outcome::Goal);
    assert_eq!(steps.len() as u32, world.shortest_solution());
}

#[test]
fn every_transition_from_every_reachable_state_is_legal_and_conserves_the_objects() {
    for variant in Variant::ALL {
        let world = World::get(variant);
        for id in world.state_ids() {
            let s = world.state(id);
            let available: HashSet<Action> = world.available(id).collect();
            for a in all_actions(variant) {
                let t = transition(variant, s, a);
                assert_eq!(
                    t.is_some(),
                    available.contains(&a),
                    "{a} in {}",
                    s.describe(variant)
                );
                let Some((next, outcome)) = t else { continue };
                assert!(
                    conserves_objects(variant, &s, &next),
                    "{a} in {}",
                    s.describe(variant)
                );
                assert_eq!(outcome != Outcome::Continue, next.is_terminal());
                assert_eq!(outcome == Outcome::Goal, next.is_goal());
                // Preconditions of the spec.
                match a {
                    Action::PickUp(o) => assert!(s.held().is_none() && s.is_here(o)),
                    Action::PutDown(o) => assert_eq!(s.held(), Some(o)),
                    Action::Use(o, t) => assert!(s.held() == Some(o) && s.is_here(t) && o != t),
                    Action::Go(_) => assert_eq!(next.held(), s.held()),
                }
            }
            assert_eq!(s.is_terminal(), available.is_empty());
        }
    }
}

#[test]
fn undo_restores_the_previous_state_wherever_it_is_offered() {
    for variant in Variant::ALL {
        let world = World::get(variant);
        let mut offered = 0;
        for id in world.state_ids() {
            let s = world.state(id);
            for a in world.available(id) {
                let (next, outcome) = transition(variant, s, a).unwrap();
                let Some(undo) = a.undo() else { continue };
                if outcome != Outcome::Continue {
                    continue; // nothing is undone across a reset
                }
                if let Some((back, _)) = transition(variant, next, undo) {
                    offered += 1;
                    assert_eq!(back, s, "undo of {a} from {}", s.describe(variant));
                }
            }
        }
        assert!(offered > 0);
    }
}

#[test]
fn good_states_are_exact_and_stricter_than_the_loose_bound() {
    for variant in Variant::ALL {
        let world = World::get(variant);
        let distance_from_start = reachable(variant);
        let bound = (1.25 * f64::from(world.shortest_solution())).floor() as u32;
        let mut loose = 0;
        let mut good = 0;
        for id in world.state_ids() {
            let s = world.state(id);
            let left = world.to_goal(id);
            let is_loose = left != UNREACHABLE && distance_from_start[&s] + left <= bound;
            if world.is_good(id) {
                good += 1;
                assert!(is_loose, "a Good state satisfies the loose bound");
                assert!(!s.is_disaster());
            }
            loose += usize::from(is_loose);
        }
        assert!(world.is_good(world.initial()));
        assert!(
            good < loose,
            "{variant}: exact Good ({good}) is a strict subset of the loose set ({loose})"
        );
    }
}

#[test]
fn walking_right_from_the_start_and_coming_back_is_not_good() {
    // Table with empty hands: every way on leads back through s0, so no
    // non-cyclic solution passes through it.
    let world = World::get(Variant::Online);
    let mut kitchen = Kitchen::new(world);
    kitchen.step("go:right".parse().unwrap()).unwrap();
    assert!(!world.is_good(kitchen.state_id()));
}

/// A random walk through the kitchen: action choices as indices into the
/// available actions, with resets at terminal states.
fn walk(variant: Variant, choices: &[usize]) {
    let world = World::get(variant);
    let mut kitchen = Kitchen::new(world);
    for &c in choices {
        let available = kitchen.available_actions();
        if available.is_empty() {
            kitchen.reset();
            continue;
        }
        let before = kitchen.state();
        let mut probe = kitchen.clone();
        let action = available[c % available.len()];
        let step = kitchen.step(action).unwrap();
        assert!(conserves_objects(variant, &before, &step.observation));
        assert_eq!(step.terminated, step.observation.is_terminal());
        let expected = match step.outcome {
            Outcome::Goal => 1.0,
            Outcome::Disaster => -1.0,
            Outcome::Continue => -0.04,
        };
        assert_eq!(step.reward, expected);
        // Every other action is refused and leaves the kitchen as it was.
        for other in all_actions(variant) {
            if !available.contains(&other) {
                assert!(probe.step(other).is_err(), "{other} should not be available");
                assert_eq!(probe.state(), before);
            }
        }
    }
}

proptest! {
    #[test]
    fn random_walks_stay_legal_online(choices in prop::collection::vec(0usize..8, 1..300)) {
        walk(Variant::Online, &choices);
    }

    #[test]
    fn random_walks_stay_legal_lab(choices in prop::collection::vec(0usize..8, 1..300)) {
        walk(Variant::Lab, &choices);
    }
}
