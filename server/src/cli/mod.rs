//! Subcommands of `sophie` that need no running server.

pub mod analyze;
pub mod fill;
pub mod simulate;
pub mod world_stats;
