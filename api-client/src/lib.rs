//! A typed native client of the study server (`sophie serve`), for
//! everything in this workspace that talks to one from outside: the API
//! tests' bots, `sophie simulate --into`, the load tool (`sophie-loadtest`)
//! and xtask.
//!
//! - [`served`] (always built, standard library only): the real `sophie`
//!   binary started as a child process on a free loopback port, its
//!   `listening on` line read, stopped with SIGTERM or SIGKILL, killed on drop.
//! - [`ApiClient`] (feature `http`, the default; reqwest, async): one method per
//!   route of the participant's JSON API, with the types of `shared::api`, and
//!   [`ClientError`] for every refusal.
//! - [`player`] (feature `http`): simulated participants (`shared::simulate`)
//!   playing whole sessions through an [`ApiClient`], in numbered batches,
//!   waiting out 429s as `Retry-After` says and, for the load tool, sending
//!   again what a killed server never answered.
//!
//! Library code: errors are typed (`thiserror`), never `anyhow`.

#[cfg(feature = "http")]
mod client;
#[cfg(feature = "http")]
pub mod player;
pub mod served;

#[cfg(feature = "http")]
pub use client::{ApiClient, ClientError, Session, retry_after};
#[cfg(feature = "http")]
pub use player::{Delivered, Observer, PlayError, PlayOptions, Played, Player, RetryPolicy};
