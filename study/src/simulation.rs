//! Simulated sessions on every core, in a fixed order: what `sophie
//! simulate` and `sophie power` share. Each session is a pure function of
//! its plan, so the results are the same whatever the number of threads;
//! only the order of work differs, and every result is put back in place.

use rayon::prelude::*;
use shared::simulate::{Plan, SimTiming, StopRule, play_into};
use shared::{Condition, Event, Measures, ReplayError, World, measures};

use crate::population::Population;

/// A simulated session that its own replay refused: a bug of the
/// simulator or the learner, never of a teacher's parameters.
#[derive(Debug, thiserror::Error)]
#[error("replaying simulated session {condition} seed {seed}")]
pub struct ReplayFailed {
    pub condition: Condition,
    pub seed: u64,
    #[source]
    pub source: ReplayError,
}

/// Why no pool of workers was started.
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    #[error("--threads must be at least 1")]
    NoThreads,
    #[error("starting the worker threads")]
    Build(#[from] rayon::ThreadPoolBuildError),
}

/// Sessions simulated together before their results are handed on: enough
/// to keep every core busy, few enough that memory stays flat.
pub const CHUNK: usize = 4096;

/// One simulated participant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Participant {
    pub condition: Condition,
    /// The agent's seed; the teacher's parameters are drawn from it too.
    pub seed: u64,
}

/// Plays one participant taught by a teacher drawn from `teachers`, into
/// `log` (reused), and measures the session.
pub fn measure_one(
    world: &World,
    teachers: &Population,
    participant: Participant,
    log: &mut Vec<Event>,
) -> Result<Measures, ReplayFailed> {
    let plan = Plan {
        condition: participant.condition,
        teacher: teachers.draw(participant.seed),
        seed: participant.seed,
        timing: SimTiming::default(),
        stop: StopRule::default(),
    };
    play_into(world, &plan, log);
    measures(world, participant.condition, log).map_err(|source| ReplayFailed {
        condition: participant.condition,
        seed: participant.seed,
        source,
    })
}

/// Measures `participants` on the current rayon pool, in their order.
pub fn measure_all(
    world: &World,
    teachers: &Population,
    participants: &[Participant],
) -> Result<Vec<Measures>, ReplayFailed> {
    participants
        .par_iter()
        .map_init(
            || Vec::with_capacity(1024),
            |log, &participant| measure_one(world, teachers, participant, log),
        )
        .collect()
}

/// A pool of `threads` workers (every core when `None`).
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool, PoolError> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = threads {
        if threads == 0 {
            return Err(PoolError::NoThreads);
        }
        builder = builder.num_threads(threads);
    }
    Ok(builder.build()?)
}

/// A seed for one participant of one simulated study, from the run's seed
/// and where the participant stands (SplitMix64's finaliser over each
/// coordinate in turn): independent streams, the same on every machine.
pub fn derived_seed(seed: u64, coordinates: &[u64]) -> u64 {
    let mut z = seed;
    for &c in coordinates {
        z = mix(z ^ mix(c.wrapping_add(0x9E37_79B9_7F4A_7C15)));
    }
    z
}

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::Variant;
    use shared::simulate::Teacher;

    fn participants() -> Vec<Participant> {
        Condition::ALL
            .into_iter()
            .flat_map(|condition| {
                (0..12).map(move |i| Participant {
                    condition,
                    seed: 40 + i,
                })
            })
            .collect()
    }

    #[test]
    fn results_do_not_depend_on_the_number_of_threads() {
        let world = World::get(Variant::Online);
        let teachers = Population::preset(Teacher::Noisy);
        let one = pool(Some(1))
            .unwrap()
            .install(|| measure_all(world, &teachers, &participants()))
            .unwrap();
        let two = pool(Some(2))
            .unwrap()
            .install(|| measure_all(world, &teachers, &participants()))
            .unwrap();
        assert_eq!(one, two);
        let mut log = Vec::new();
        let alone = measure_one(world, &teachers, participants()[30], &mut log).unwrap();
        assert_eq!(alone, one[30], "in order");
    }

    #[test]
    fn derived_seeds_differ_by_every_coordinate() {
        let base = derived_seed(1, &[10, 0, 0, 3]);
        for other in [[11, 0, 0, 3], [10, 1, 0, 3], [10, 0, 1, 3], [10, 0, 0, 4]] {
            assert_ne!(base, derived_seed(1, &other));
        }
        assert_ne!(base, derived_seed(2, &[10, 0, 0, 3]));
        assert_eq!(base, derived_seed(1, &[10, 0, 0, 3]));
    }
}
