//! The same seed and inputs give the same session natively and in WASM:
//! this file runs on both targets (`cargo test -p sophie-shared` and
//! `cargo test -p sophie-shared --target wasm32-unknown-unknown`, run by
//! `wasm-bindgen-test-runner` under Node) against one recorded digest.

use shared::simulate::{Plan, StopRule, Teacher, play};
use shared::{Condition, Variant, World};

#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test as test;

/// FNV-1a over the JSON of every log: any difference in any event shows.
fn digest_of_sessions() -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for variant in Variant::ALL {
        let world = World::get(variant);
        for condition in Condition::ALL {
            for seed in [0, 1, 2_u64.pow(40) + 3] {
                let plan = Plan {
                    stop: StopRule {
                        max_actions: 400,
                        perfect_checks: 3,
                    },
                    ..Plan::new(condition, Teacher::Noisy, seed)
                };
                let log = serde_json::to_vec(&play(world, &plan)).unwrap();
                for byte in log {
                    hash ^= u64::from(byte);
                    hash = hash.wrapping_mul(0x0100_0000_01b3);
                }
            }
        }
    }
    hash
}

#[test]
fn simulated_sessions_match_the_recorded_digest_on_every_target() {
    // Recorded natively; a change to the learners' behaviour changes it,
    // and then this value is re-recorded on purpose.
    const RECORDED: u64 = 10877006183655249770;
    assert_eq!(digest_of_sessions(), RECORDED);
}
