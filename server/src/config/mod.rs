//! The study's configuration: one typed struct, layered defaults -> TOML
//! study file (`--study FILE`) -> `SOPHIE_` environment variables -> flags.
//!
//! Everything a researcher may change about a study lives here (texts,
//! conditions, assignment, timing, raffle); the kitchen's own numbers live in
//! `shared::KitchenConfig`. Secrets are wrapped so that a `{:?}` never prints them.
//!
//! `load.rs` layers the sources; `server.rs` holds where the server runs,
//! `study.rs` the study's design, `defaults.rs` the source's questionnaire
//! as the default; the tables a study file may add have files of their own.

mod bonus;
mod proxy;
pub mod questionnaire;
mod quotas;
mod researchers;
pub use bonus::{Amount, BonusRule};
pub use proxy::{ProxyRange, ProxyRangeError, PublicUrl, PublicUrlError, TrustedProxies};
pub use questionnaire::{ExternalQuestionnaire, Questionnaire};
pub use quotas::Targets;
pub use researchers::{ADMIN_TOKEN_NAME, Researcher, ResearcherEntry, Researchers, Role, token_sha256};
mod defaults;
mod load;
mod server;
mod study;
pub use defaults::*;
pub use load::*;
pub use server::*;
pub use study::*;

/// Everything the server needs to start.
#[derive(Debug, Clone)]
pub struct Settings {
    pub server: ServerSettings,
    pub study: StudyConfig,
}

#[cfg(test)]
mod tests;
