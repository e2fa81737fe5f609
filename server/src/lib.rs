//! The study server and the `sophie` command line.
//!
//! `sophie serve` runs [`startup::Application`]: the participant pages, the
//! JSON API of `docs/api.md` (the WASM client and researchers' bots), and the
//! admin side with its exports. World logic lives in `shared`; this crate
//! adds storage, HTTP and the study's configuration.
//!
//! The layers, each importing only those below it:
//! - [`http`]: the router, extractors, sign-in, security headers, the
//!   pages and the JSON API; errors become responses here, in one place.
//! - [`service`]: every participant and admin rule, once, with its own error.
//! - [`ingest`]: the batch writer (group commit, replays kept in memory).
//! - [`store`]: all SQL, typed rows.
//! - [`domain`], [`assign`], [`config`], [`clock`], [`recruitment`], [`text`]: values and pure rules.
//!
//! [`startup`] only wires them; [`cli`] holds the commands, `serve` among them.

pub mod cli;
pub mod startup;

pub mod http;
pub mod service;

pub mod ingest;
pub mod store;

pub mod assign;
pub mod clock;
pub mod config;
pub mod domain;
pub mod locale;
pub mod recruitment;
pub mod text;

pub use startup::Application;
