//! The study's rules, each written once: the participant's use cases
//! (consent, the session, its batches, the questionnaire, the raffle) and
//! the researcher's (the overview, exclusions, exports, the analysis, the
//! draw). Each use case returns a domain value or its own error enum; the
//! HTTP layer turns both into JSON or a page (`http::error`).

pub mod admin;
pub mod analysis;
pub mod annotations;
pub mod audit;
pub mod batches;
pub mod caps;
pub mod exports;
pub mod live;
pub mod participant;
pub mod preview;
pub mod questionnaire;
pub mod raffle;
pub mod rate;
pub mod sessions;

use std::sync::{Arc, Mutex};

use rand::rngs::StdRng;
use shared::World;

use crate::clock::Clock;
use crate::config::StudyConfig;
use crate::ingest::BatchWriter;
use crate::store::Store;

/// What every use case can reach.
#[derive(Clone)]
pub struct Services {
    pub store: Store,
    /// Appends every event batch (group commit, replays kept in memory).
    pub batches: BatchWriter,
    pub study: Arc<StudyConfig>,
    /// The study's words in each of its languages (`crate::locale`).
    pub texts: Arc<crate::locale::Texts>,
    pub world: &'static World,
    pub clock: Clock,
    /// The assignment draws (seeded by `assignment_seed`, else by the OS).
    pub assign_rng: Arc<Mutex<StdRng>>,
    /// Batches per second per session (off with the rate limits).
    pub batch_rate: Option<Arc<caps::BatchRate>>,
    /// What changed, for the live viewer and the overview's stream.
    pub live: live::Live,
    /// The analyses computed, by version of the data and request.
    pub analyses: analysis::cache::AnalysisCache,
}
