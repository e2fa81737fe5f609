//! The study server and the `sophie` command line.
//!
//! `sophie serve` runs [`startup::Application`]: the participant pages, the
//! JSON API of `api.md` (the WASM client and researchers' bots), and the
//! admin side with its exports. World logic lives in `shared`; this crate
//! adds storage, HTTP and the study's configuration. Only [`store`] knows SQL.

pub mod analysis;
pub mod cli;

pub mod assign;
pub mod auth;
pub mod caps;
pub mod clock;
pub mod config;
pub mod connections;
pub mod domain;
pub mod error;
pub mod exports;
pub mod ingest;
pub mod log;
pub mod raffle;
pub mod routes;
pub mod serve;
pub mod service;
pub mod startup;
pub mod store;
pub mod templates;

pub use startup::Application;
