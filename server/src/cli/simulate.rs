//! `sophie simulate`: scripted teachers play whole sessions through the
//! learners; prints per-session measures and the source's comparison tables.

use std::io::Write;

use anyhow::Context;
use serde_json::json;
use shared::analysis::{Row, View, default_views, table};
use shared::measures::MEASURE_COLUMNS;
use shared::simulate::{Plan, SimTiming, StopRule, Teacher, play};
use shared::{Condition, Measures, Variant, World, measures};

use crate::service::analysis::render::render;

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Json,
    Csv,
}

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value = "online")]
    pub variant: Variant,
    /// `expert`, `noisy` or `none`.
    #[arg(long, default_value = "expert")]
    pub teacher: Teacher,
    /// Comma-separated conditions.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "baseline,guidance,gaze-guide,undo"
    )]
    pub conditions: Vec<Condition>,
    /// Sessions per condition.
    #[arg(long, default_value_t = 30)]
    pub sessions: u64,
    /// Session i of a condition uses seed S + i.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Instead of printing, play `--sessions` participants in all through the
    /// JSON API of the study at this URL (the server assigns conditions).
    #[arg(long, conflicts_with = "db")]
    pub into: Option<String>,
    /// As --into, for this study database, a file or a postgres:// URL (the
    /// real server runs on a free loopback port for the time of the fill).
    #[arg(long)]
    pub db: Option<crate::config::StudyDb>,
}

/// One simulated session and its measures.
pub struct Simulated {
    pub condition: Condition,
    pub seed: u64,
    pub measures: Measures,
}

/// Plays every session of the study the arguments describe.
pub fn simulate_study(args: &Args) -> anyhow::Result<Vec<Simulated>> {
    let world = World::get(args.variant);
    let mut out = Vec::new();
    for &condition in &args.conditions {
        for i in 0..args.sessions {
            let seed = args.seed.wrapping_add(i);
            let plan = Plan {
                condition,
                teacher: args.teacher,
                seed,
                timing: SimTiming::default(),
                stop: StopRule::default(),
            };
            let log = play(world, &plan);
            let measures = measures(world, condition, &log)
                .with_context(|| format!("replaying simulated session {condition} seed {seed}"))?;
            out.push(Simulated {
                condition,
                seed,
                measures,
            });
        }
    }
    Ok(out)
}

/// The default tables whose two conditions were both simulated.
pub fn comparisons(sessions: &[Simulated], conditions: &[Condition]) -> Vec<(View, Vec<Row>)> {
    let pairs: Vec<(Condition, &Measures)> = sessions.iter().map(|s| (s.condition, &s.measures)).collect();
    default_views()
        .into_iter()
        .filter(|v| conditions.contains(&v.a) && conditions.contains(&v.b))
        .map(|view| {
            let rows = table(&pairs, &view);
            (view, rows)
        })
        .collect()
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    if args.into.is_some() || args.db.is_some() {
        return fill(args);
    }
    let sessions = simulate_study(args)?;
    let tables = comparisons(&sessions, &args.conditions);
    let mut out = std::io::stdout().lock();
    match args.format {
        Format::Json => {
            let sessions: Vec<_> = sessions
                .iter()
                .map(|s| {
                    let mut row = serde_json::Map::new();
                    row.insert("condition".into(), json!(s.condition));
                    row.insert("seed".into(), json!(s.seed));
                    row.extend(s.measures.to_json());
                    serde_json::Value::Object(row)
                })
                .collect();
            let comparisons: Vec<_> = tables
                .iter()
                .map(|(view, rows)| json!({"a": view.a, "b": view.b, "rows": rows}))
                .collect();
            let doc = json!({
                "variant": args.variant,
                "teacher": args.teacher,
                "sessions": sessions,
                "comparisons": comparisons,
            });
            writeln!(out, "{}", serde_json::to_string_pretty(&doc)?)?;
        }
        Format::Csv => {
            let mut writer = csv::Writer::from_writer(out);
            let header = ["condition", "seed"].into_iter().chain(MEASURE_COLUMNS);
            writer.write_record(header)?;
            for s in &sessions {
                let cells = [s.condition.to_string(), s.seed.to_string()]
                    .into_iter()
                    .chain(s.measures.cells());
                writer.write_record(cells)?;
            }
            writer.flush()?;
        }
        Format::Table => {
            writeln!(
                out,
                "{} sessions per condition, {} teacher, {} kitchen, seeds {}..{}\n",
                args.sessions,
                args.teacher,
                args.variant,
                args.seed,
                args.seed + args.sessions.saturating_sub(1)
            )?;
            use shared::Measure::*;
            let shown = [
                Trials,
                Actions,
                Failures,
                FailuresBeforeGoal,
                ActionsToGoal,
                States,
                PctGoodStates,
                PctGuidanceLow,
                PctGuidanceHigh,
                Score,
            ];
            write!(out, "{:<11} {:>6}", "condition", "seed")?;
            for m in shown {
                let c = m.column();
                write!(out, " {:>9}", &c[..c.len().min(9)])?;
            }
            writeln!(out, " {:>9}", "outcome")?;
            for s in &sessions {
                write!(out, "{:<11} {:>6}", s.condition.name(), s.seed)?;
                for m in shown {
                    let cell = m.of(&s.measures).map_or(String::new(), |v| {
                        if v.fract() == 0.0 {
                            format!("{v}")
                        } else {
                            format!("{v:.1}")
                        }
                    });
                    write!(out, " {cell:>9}")?;
                }
                let outcome = s.measures.test_outcome.map_or("", |o| match o {
                    shared::TestOutcome::Goal => "goal",
                    shared::TestOutcome::Disaster => "disaster",
                    shared::TestOutcome::Truncated => "truncated",
                });
                writeln!(out, " {outcome:>9}")?;
            }
            for (view, rows) in &tables {
                writeln!(out, "\n{}", render(view.a, view.b, rows))?;
            }
            if tables.is_empty() {
                writeln!(
                    out,
                    "\n(no comparison table: simulate two conditions of one of the source's tables)"
                )?;
            }
        }
    }
    Ok(())
}

fn fill(args: &Args) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let participants = runtime.block_on(async {
        match (&args.into, &args.db) {
            (Some(url), _) => super::fill::fill(url, args.teacher, args.sessions, args.seed).await,
            (None, Some(db)) => super::fill::fill_database(db, args.teacher, args.sessions, args.seed).await,
            (None, None) => unreachable!("checked by the caller"),
        }
    })?;
    let mut out = std::io::stdout().lock();
    for p in &participants {
        writeln!(
            out,
            "{}\t{}\t{} events",
            p.created.session_id, p.condition, p.events
        )?;
    }
    writeln!(
        out,
        "{} simulated participants played through the API",
        participants.len()
    )?;
    Ok(())
}
