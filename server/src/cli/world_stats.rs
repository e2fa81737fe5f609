//! `sophie world-stats`: what the transition function implies about a variant.

use serde::Serialize;
use shared::{Variant, World};

#[derive(clap::Args)]
pub struct Args {
    /// `online` or `lab`.
    #[arg(long, default_value = "online")]
    pub variant: Variant,
    /// Print one JSON object instead of a text summary.
    #[arg(long)]
    pub json: bool,
}

/// The facts, as printed by `--json`.
#[derive(Debug, Serialize)]
pub struct WorldStats {
    pub variant: Variant,
    /// Reachable non-terminal states.
    pub states: usize,
    pub terminal_states: usize,
    pub goal_states: usize,
    pub disaster_states: usize,
    /// (state, action) pairs from non-terminal states.
    pub state_actions: usize,
    pub shortest_solution: u32,
    pub max_actions: usize,
    pub good_states: usize,
    /// One shortest action sequence.
    pub solution: Vec<String>,
}

impl WorldStats {
    pub fn of(world: &World) -> Self {
        let ids = || world.state_ids();
        let terminal = ids().filter(|&s| world.is_terminal(s)).count();
        Self {
            variant: world.variant(),
            states: world.state_count() - terminal,
            terminal_states: terminal,
            goal_states: ids().filter(|&s| world.state(s).is_goal()).count(),
            disaster_states: ids().filter(|&s| world.state(s).is_disaster()).count(),
            state_actions: ids().map(|s| world.edges(s).len()).sum(),
            shortest_solution: world.shortest_solution(),
            max_actions: world.max_actions(),
            good_states: ids().filter(|&s| world.is_good(s)).count(),
            solution: world.solution().iter().map(ToString::to_string).collect(),
        }
    }
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let stats = WorldStats::of(World::get(args.variant));
    if args.json {
        println!("{}", serde_json::to_string_pretty(&stats)?);
    } else {
        println!("variant            {}", stats.variant);
        println!("states             {} non-terminal", stats.states);
        println!(
            "terminal states    {} ({} goal, {} disaster)",
            stats.terminal_states, stats.goal_states, stats.disaster_states
        );
        println!("state-actions      {}", stats.state_actions);
        println!("shortest solution  {} actions", stats.shortest_solution);
        println!("max actions        {} in one state", stats.max_actions);
        println!("good states        {}", stats.good_states);
        println!("solution           {}", stats.solution.join(" "));
    }
    Ok(())
}
