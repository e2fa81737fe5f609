//! Subcommands of `sophie` other than `serve`.

pub mod admin_token;
pub mod analyze;
pub mod fill;
pub mod loadtest;
pub mod simulate;
pub mod world_stats;
