//! The researcher's use cases: the overview of the study filling (the
//! funnel, who is active, who abandoned), the "abandoned" rule, the admin
//! token's settlement at start, and the raffle draw.

use rand::TryRngCore;
use secrecy::{ExposeSecret, SecretString};
use serde::Serialize;
use shared::Condition;
use shared::api::SessionStage;
use utoipa::ToSchema;

use crate::clock::Timestamp;
use crate::domain::{SEED_LIMIT, admin_token_tag, new_admin_token, new_random_id};
use crate::service::Services;
use crate::service::raffle;
use crate::service::sessions::{self, SessionSummary};
use crate::store::{AssignmentRow, DrawRecord, StageCount, Store, StoreError};

#[derive(Debug, Clone, Copy, Default, Serialize, ToSchema)]
pub struct Funnel {
    /// All sessions (consent given).
    pub consented: i64,
    /// Reached training (pressed Start).
    pub started: i64,
    /// Finished the test: the server holds the whole log.
    pub tested: i64,
    /// Answered the questionnaire.
    pub surveyed: i64,
}

/// Unfinished sessions not seen within the abandonment timeout, by the stage where they stopped.
#[derive(Debug, Clone, Copy, Default, Serialize, ToSchema)]
pub struct DropOff {
    pub consented: i64,
    pub training: i64,
    pub testing: i64,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ConditionOverview {
    #[schema(value_type = String)]
    pub condition: Condition,
    /// Sessions per stage, in the order consented, training, testing, tested, surveyed.
    pub by_stage: Vec<i64>,
    pub total: i64,
    pub funnel: Funnel,
    /// Unfinished sessions seen within the "active now" window.
    pub active: i64,
    pub abandoned: DropOff,
    /// Surveyed / consented, as a percentage.
    pub completion: String,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Overview {
    /// When the overview was made (UTC, ISO 8601).
    #[schema(value_type = String)]
    pub now: Timestamp,
    /// Participants who answered the questionnaire, and how many are needed.
    pub completed: i64,
    pub target: u32,
    /// Unfinished sessions seen within the "active now" window.
    pub active_now: i64,
    /// The stages, in the order of each condition's `by_stage`.
    pub stages: Vec<SessionStage>,
    pub conditions: Vec<ConditionOverview>,
    /// The latest assignments, with the counts each saw.
    pub recent_assignments: Vec<AssignmentRow>,
    /// The sessions being played now (unfinished, seen within the "active
    /// now" window), newest first: each opens a live viewer.
    pub playing_now: Vec<SessionSummary>,
}

/// Folds the per-(condition, stage) counts into the overview's rows.
pub fn condition_rows(enabled: &[Condition], counts: &[StageCount]) -> Vec<ConditionOverview> {
    let mut conditions: Vec<Condition> = enabled.to_vec();
    for c in counts {
        if !conditions.contains(&c.condition) {
            conditions.push(c.condition);
        }
    }
    conditions
        .into_iter()
        .map(|condition| {
            let mut row = ConditionOverview {
                by_stage: vec![0; SessionStage::ALL.len()],
                total: 0,
                funnel: Funnel::default(),
                active: 0,
                abandoned: DropOff::default(),
                completion: String::new(),
                condition,
            };
            for c in counts.iter().filter(|c| c.condition == row.condition) {
                let stage = c.stage;
                row.by_stage[stage as usize] += c.sessions;
                row.total += c.sessions;
                if stage >= SessionStage::Training {
                    row.funnel.started += c.sessions;
                }
                if stage >= SessionStage::Tested {
                    row.funnel.tested += c.sessions;
                }
                if stage == SessionStage::Surveyed {
                    row.funnel.surveyed += c.sessions;
                }
                if !stage.finished() {
                    row.active += c.active;
                    let gone = c.sessions - c.not_abandoned;
                    match stage {
                        SessionStage::Consented => row.abandoned.consented += gone,
                        SessionStage::Training => row.abandoned.training += gone,
                        _ => row.abandoned.testing += gone,
                    }
                }
            }
            row.funnel.consented = row.total;
            row.completion = if row.total > 0 {
                format!("{:.0}%", 100.0 * row.funnel.surveyed as f64 / row.total as f64)
            } else {
                "–".to_owned()
            };
            row
        })
        .collect()
}

pub async fn overview(state: &Services) -> Result<Overview, StoreError> {
    let study = &state.study;
    let counts = state
        .store
        .stage_counts(
            state.clock.minutes_ago(study.active_within_minutes),
            state.clock.minutes_ago(study.abandoned_after_minutes),
        )
        .await?;
    let conditions = condition_rows(&study.conditions, &counts);
    Ok(Overview {
        now: state.clock.timestamp(),
        completed: state.store.completed().await?,
        target: study.target,
        active_now: conditions.iter().map(|c| c.active).sum(),
        stages: SessionStage::ALL.to_vec(),
        conditions,
        recent_assignments: state.store.recent_assignments(20).await?,
        playing_now: sessions::playing_now(state).await?,
    })
}

/// The most winners a draw asks for: the largest `int32`, the document's
/// format of `winners` (a draw gives at most every entry anyway).
pub const MAX_WINNERS: u32 = i32::MAX as u32;

#[derive(Debug, Serialize, ToSchema)]
pub struct Winner {
    pub id: String,
    pub email: String,
    pub tickets: i64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct DrawResult {
    /// The seed used: the same entries and seed give the same winners.
    #[schema(maximum = 18446744073709551615_u64)]
    pub seed: u64,
    pub winners: Vec<Winner>,
    pub entries: usize,
    pub tickets: i64,
    /// The stored draw's id.
    pub draw_id: String,
}

/// Why no draw was made.
#[derive(Debug, thiserror::Error)]
pub enum DrawError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("winners must be from 1 to {MAX_WINNERS}")]
    InvalidWinners,
    #[error("no random seed: {0}")]
    NoRandomness(rand::rand_core::OsError),
}

/// Draws winners weighted by tickets from a seed that is stored and shown
/// (drawn from the OS when none is given).
pub async fn draw_raffle(
    state: &Services,
    requested: u32,
    seed: Option<u64>,
) -> Result<DrawResult, DrawError> {
    if !(1..=MAX_WINNERS).contains(&requested) {
        return Err(DrawError::InvalidWinners);
    }
    let seed = match seed {
        Some(seed) => seed,
        None => {
            let mut bytes = [0u8; 8];
            rand::rngs::OsRng
                .try_fill_bytes(&mut bytes)
                .map_err(DrawError::NoRandomness)?;
            u64::from_le_bytes(bytes) % SEED_LIMIT
        }
    };
    let rows = state.store.raffle_entries().await?;
    let entries: Vec<raffle::Entry> = rows
        .iter()
        .map(|r| raffle::Entry {
            id: r.id.clone(),
            tickets: u32::try_from(r.tickets).unwrap_or(0),
        })
        .collect();
    let drawn = raffle::draw(&entries, requested as usize, seed);
    let winners: Vec<Winner> = drawn
        .iter()
        .filter_map(|d| rows.iter().find(|r| r.id == d.id))
        .map(|r| Winner {
            id: r.id.clone(),
            email: r.email.clone(),
            tickets: r.tickets,
        })
        .collect();
    let record = DrawRecord {
        id: new_random_id(),
        drawn_at: state.clock.timestamp(),
        seed,
        requested: i64::from(requested),
        entries: rows.len() as i64,
        tickets: rows.iter().map(|r| r.tickets).sum(),
        winners: winners.iter().map(|w| w.id.clone()).collect(),
    };
    state.store.record_draw(&record).await?;
    Ok(DrawResult {
        seed,
        entries: rows.len(),
        tickets: record.tickets,
        draw_id: record.id,
        winners,
    })
}

/// Where the admin token in use came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AdminTokenSource {
    /// `--admin-token`, `SOPHIE_ADMIN_TOKEN` or the study file.
    Configured,
    /// Generated at this start and stored in the database.
    Generated,
    /// Generated at an earlier start, read from the database.
    Stored,
}

/// The admin token in use: the configured one, else the one stored at an
/// earlier start, else a new one, stored. A new token revokes every
/// sign-in of another; expired sign-ins are removed too.
pub async fn settle_admin_token(
    store: &Store,
    configured: Option<SecretString>,
    now: Timestamp,
) -> Result<(SecretString, AdminTokenSource), StoreError> {
    let (admin_token, source) = match configured {
        Some(token) => (token, AdminTokenSource::Configured),
        None => {
            let fresh = new_admin_token();
            let stored = store.setting_or_insert("admin_token", || fresh.clone()).await?;
            // 192 random bits: the stored token is the fresh one only if it was stored now.
            let source = if stored == fresh {
                AdminTokenSource::Generated
            } else {
                AdminTokenSource::Stored
            };
            (SecretString::from(stored), source)
        }
    };
    let tag = admin_token_tag(admin_token.expose_secret());
    match store.settle_admin_sessions(&tag, now).await {
        Ok((deleted, true)) => tracing::info!(
            revoked = deleted,
            "the admin token changed: its sign-ins are revoked"
        ),
        Ok(_) => {}
        // Not fatal (a read-only database still serves); a sign-in of
        // another token is refused anyway (`AdminSessionId::hash`).
        Err(e) => tracing::warn!(error = %e, "cannot tidy the admin sign-ins"),
    }
    Ok((admin_token, source))
}
