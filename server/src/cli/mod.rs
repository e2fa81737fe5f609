//! Subcommands of `sophie` that need no running server.

pub mod simulate;
pub mod table;
pub mod world_stats;
