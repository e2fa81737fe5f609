//! `sophie analyze`: the researcher's analysis of a study database, for
//! scripted pipelines (the same numbers as `GET /admin/analysis`).

use std::path::PathBuf;

use anyhow::Context;
use shared::Condition;
use shared::analysis::{Request, report};

use crate::config::StudyDb;
use crate::service::analysis::{self, render};

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Csv,
    Json,
}

#[derive(clap::Args)]
pub struct Args {
    /// The study's database: its SQLite file, or a postgres:// URL.
    #[arg(long)]
    pub db: StudyDb,
    /// Condition A of one comparison on every measure (with --b).
    #[arg(long, requires = "b")]
    pub a: Option<Condition>,
    /// Condition B (compared against A).
    #[arg(long, requires = "a")]
    pub b: Option<Condition>,
    /// Count sessions that never finished training too.
    #[arg(long)]
    pub include_unfinished: bool,
    /// Directions of the pair's hypotheses per measure, in place of the
    /// defaults: `trials:greater,score:less`.
    #[arg(long)]
    pub directions: Option<String>,
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Also write every figure as an SVG file into this folder.
    #[arg(long)]
    pub figures: Option<PathBuf>,
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let (sessions, surveys) =
        super::with_study_db(&args.db, |store| async move { Ok(analysis::load(&store).await?) })?;
    let request = Request {
        pair: args.a.zip(args.b),
        include_unfinished: args.include_unfinished,
        conditions: analysis::conditions_present(&sessions),
        directions: match &args.directions {
            Some(text) => analysis::parse_directions(text).map_err(anyhow::Error::msg)?,
            None => Vec::new(),
        },
    };
    let report = report(&sessions, &surveys, &request);
    match args.format {
        Format::Table => print!("{}", render::report_text(&report)),
        Format::Csv => print!("{}", render::report_csv(&report)?),
        Format::Json => println!("{}", serde_json::to_string_pretty(&report)?),
    }
    if let Some(folder) = &args.figures {
        std::fs::create_dir_all(folder).with_context(|| format!("creating {}", folder.display()))?;
        for figure in analysis::figures(&report, &sessions) {
            let path = folder.join(format!("{}.svg", figure.name));
            std::fs::write(&path, figure.svg).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(())
}
