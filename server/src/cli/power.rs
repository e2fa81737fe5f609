//! `sophie power`: how many participants per condition a study needs. For
//! one comparison (two conditions, one measure, one direction), each n of a
//! range and R simulated studies per n, a study is n participants per group
//! taught by teachers drawn from a population and tested as the source
//! tests (one-tailed pooled t at α). The power at n is the fraction of
//! studies with p < α, with its exact binomial interval; beside it, the
//! analytic power of the noncentral t for the effect size the simulation
//! implies. `--from-source` takes that effect size from the source's own
//! t instead, analytically only.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail, ensure};
use rayon::prelude::*;
use serde::Serialize;
use shared::{Condition, Event, Measure, Variant, World};
use study::analysis::default_hypothesis;
use study::population::Population;
use study::power::{analytic_power, binomial_interval, smallest_n};
use study::source::{SourceFigures, measure_named};
use study::stats::{Hypothesis, compare};

use study::plots::{PowerPoint, power_curve};
use study::simulation::{Participant, derived_seed, measure_one, pool};

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Table,
    Json,
    Csv,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Direction {
    Less,
    Greater,
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["comparison", "from_source", "measure"])))]
pub struct Args {
    /// One of the source's comparisons, as TABLE.MEASURE (`3.1.trials`,
    /// `5.1.F`): its two conditions, the measure and the direction.
    #[arg(long, conflicts_with_all = ["from_source", "a", "b", "measure"])]
    pub comparison: Option<String>,
    /// The analytic n for a replication of TABLE.MEASURE, with the effect
    /// size the source's own t implies (d = t·sqrt(1/n1 + 1/n2)); no simulation.
    #[arg(long, conflicts_with_all = ["a", "b", "measure"])]
    pub from_source: Option<String>,
    /// Condition A (the reference) of a comparison of your own.
    #[arg(long, requires_all = ["b", "measure"])]
    pub a: Option<Condition>,
    /// Condition B, compared against A.
    #[arg(long, requires_all = ["a", "measure"])]
    pub b: Option<Condition>,
    /// The measure of a comparison of your own (`trials`, `F before G`, ...).
    #[arg(long, requires_all = ["a", "b"])]
    pub measure: Option<String>,
    /// The direction of its hypothesis (B less or greater than A); the
    /// source's direction for the measure by default.
    #[arg(long, value_enum, requires = "measure")]
    pub hypothesis: Option<Direction>,
    /// Participants per group to try: `5:50:5` (from:to:step) or `10,20,40`.
    #[arg(long, default_value = "5:50:5")]
    pub n: String,
    /// Simulated studies per n.
    #[arg(long, default_value_t = 1000)]
    pub studies: u64,
    /// A preset (`expert`, `noisy`, `none`) or a teacher file (TOML).
    #[arg(long, default_value = "expert", value_parser = super::teachers::parse_teacher)]
    pub teacher: Population,
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// The power to reach.
    #[arg(long, default_value_t = 0.8)]
    pub target: f64,
    /// The kitchen: the source table's own for `--comparison` and
    /// `--from-source`, else `online`.
    #[arg(long)]
    pub variant: Option<Variant>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, value_enum, default_value = "table")]
    pub format: Format,
    /// Also draw the power curve into this SVG file.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// The source's tables from this file (TOML) instead of the built-in copy.
    #[arg(long)]
    pub source: Option<PathBuf>,
    /// Worker threads (every core by default); the results are the same
    /// for any number.
    #[arg(long)]
    pub threads: Option<usize>,
}

/// What is compared.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub a: Condition,
    pub b: Condition,
    pub measure: Measure,
    pub hypothesis: Hypothesis,
    /// The source table it comes from, if any.
    pub table: Option<String>,
}

/// The power at one n.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CurvePoint {
    pub n: u32,
    /// Simulated studies at this n (0 for an analytic-only curve).
    pub studies: u64,
    /// Studies with p < α in the hypothesis' direction.
    pub significant: u64,
    /// Studies in which a group had fewer than two defined values (no test:
    /// counted as not significant).
    pub untestable: u64,
    pub power: Option<f64>,
    pub ci_low: Option<f64>,
    pub ci_high: Option<f64>,
    /// The noncentral t's power for the effect size.
    pub analytic_power: Option<f64>,
}

/// The effect size behind the analytic curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffectSize {
    /// Cohen's d signed towards the hypothesis (positive: an effect the
    /// test looks for).
    pub d: f64,
    /// Where d comes from: `simulation` or `source`.
    pub from: &'static str,
    pub mean_a: Option<f64>,
    pub mean_b: Option<f64>,
    pub sd_pooled: Option<f64>,
    /// Defined values behind d (simulated participants, or the source's).
    pub n_a: u64,
    pub n_b: u64,
    /// The source's t (of B − A) and df, for `--from-source`.
    pub source_t: Option<f64>,
    pub source_df: Option<f64>,
    /// The t and p as the source prints them: `t(96) = −3.76, p <.001`.
    pub source_printed: Option<String>,
    /// For `--from-source`: true when the source prints only df and n_a,
    /// n_b are the equal split of df + 2 (an assumption, not the source's).
    pub split_assumed: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SmallestN {
    /// The smallest n of the range whose simulated power reaches the target.
    pub simulated: Option<u32>,
    /// The smallest n whose analytic power reaches it.
    pub analytic: Option<u32>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PowerReport {
    pub comparison: Comparison,
    pub teacher: Option<String>,
    pub variant: Variant,
    pub alpha: f64,
    pub target: f64,
    pub seed: u64,
    pub studies_per_n: u64,
    pub effect_size: Option<EffectSize>,
    pub curve: Vec<CurvePoint>,
    pub smallest_n: SmallestN,
}

/// The largest n the analytic search tries.
const ANALYTIC_MAX_N: u32 = 100_000;

/// `5:50:5` or `10,20,40`, each n at least 2, sorted, once each.
pub fn parse_range(text: &str) -> anyhow::Result<Vec<u32>> {
    let number = |part: &str| -> anyhow::Result<u32> {
        part.trim()
            .parse::<u32>()
            .with_context(|| format!("--n {text:?}: {part:?} is not a whole number"))
    };
    let mut ns: Vec<u32> = if text.contains(':') {
        let parts: Vec<&str> = text.split(':').collect();
        let (from, to, step) = match parts.as_slice() {
            [from, to] => (number(from)?, number(to)?, 1),
            [from, to, step] => (number(from)?, number(to)?, number(step)?),
            _ => bail!("--n {text:?} is not from:to:step"),
        };
        ensure!(step > 0, "--n {text:?}: the step must be at least 1");
        ensure!(from <= to, "--n {text:?}: {from} is above {to}");
        (from..=to).step_by(step as usize).collect()
    } else {
        text.split(',').map(number).collect::<anyhow::Result<_>>()?
    };
    ns.sort_unstable();
    ns.dedup();
    ensure!(!ns.is_empty(), "--n {text:?} names no n");
    if let Some(&n) = ns.iter().find(|&&n| n < 2) {
        bail!("--n: {n} is below 2: a t-test needs at least two participants per group");
    }
    Ok(ns)
}

fn check(args: &Args) -> anyhow::Result<()> {
    ensure!(
        args.studies > 0,
        "--studies must be at least 1 (simulated studies per n)"
    );
    ensure!(
        args.alpha > 0.0 && args.alpha < 1.0,
        "--alpha {} must lie strictly between 0 and 1",
        args.alpha
    );
    ensure!(
        args.target > 0.0 && args.target < 1.0,
        "--target {} must lie strictly between 0 and 1",
        args.target
    );
    Ok(())
}

/// A source row's figures (its table's group sizes among them) and the
/// t as printed.
struct SourceEffect {
    figures: SourceFigures,
    printed: String,
    variant: Variant,
}

/// The comparison the arguments name, and the source row it is, if any.
fn comparison(args: &Args) -> anyhow::Result<(Comparison, Option<SourceEffect>)> {
    if let Some(reference) = args.comparison.as_ref().or(args.from_source.as_ref()) {
        let tables = super::simulate::source_tables(args.source.as_ref())?;
        let (table, row) = tables.find(reference)?;
        let source = SourceEffect {
            figures: table.figures(row),
            printed: format!("{}, p {}", table.printed_t(row), row.printed_p),
            variant: table.variant,
        };
        let what = Comparison {
            a: table.a,
            b: table.b,
            measure: row.measure,
            hypothesis: row.hypothesis,
            table: Some(table.id.clone()),
        };
        return Ok((what, Some(source)));
    }
    let (Some(a), Some(b), Some(name)) = (args.a, args.b, args.measure.as_deref()) else {
        bail!(
            "name a comparison: --comparison TABLE.MEASURE, --from-source TABLE.MEASURE, or --a, --b and --measure"
        );
    };
    ensure!(a != b, "--a and --b are both {a}: compare two conditions");
    let measure = measure_named(name).with_context(|| {
        format!(
            "--measure {name:?} is not a measure; the measures are {}",
            Measure::ALL.map(|m| m.column()).join(", ")
        )
    })?;
    let hypothesis = match args.hypothesis {
        Some(Direction::Less) => Hypothesis::Less,
        Some(Direction::Greater) => Hypothesis::Greater,
        None => default_hypothesis(measure),
    };
    let what = Comparison {
        a,
        b,
        measure,
        hypothesis,
        table: None,
    };
    Ok((what, None))
}

/// Mean and sum of squared deviations of a group, merged exactly as the
/// values arrive (Chan et al.), so that merging in a fixed order gives the
/// same figures on any number of threads.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Moments {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Moments {
    fn of(values: &[f64]) -> Moments {
        values.iter().fold(Moments::default(), |m, &v| {
            m.merge(Moments {
                n: 1,
                mean: v,
                m2: 0.0,
            })
        })
    }

    fn merge(self, other: Moments) -> Moments {
        if self.n == 0 {
            return other;
        }
        if other.n == 0 {
            return self;
        }
        let n = self.n + other.n;
        let delta = other.mean - self.mean;
        Moments {
            n,
            mean: self.mean + delta * other.n as f64 / n as f64,
            m2: self.m2 + other.m2 + delta * delta * (self.n as f64 * other.n as f64) / n as f64,
        }
    }
}

/// One simulated study's outcome.
struct Study {
    /// `None` when a group had fewer than two defined values.
    p: Option<f64>,
    a: Moments,
    b: Moments,
}

/// Plays one study: `n` participants per group, each with its own seed
/// from (run seed, n, study, group, participant).
fn one_study(
    world: &World,
    teachers: &Population,
    what: &Comparison,
    seed: u64,
    n: u32,
    study: u64,
    log: &mut Vec<Event>,
) -> anyhow::Result<Study> {
    let mut group = |index: u64, condition: Condition| -> anyhow::Result<Vec<f64>> {
        let mut values = Vec::with_capacity(n as usize);
        for i in 0..u64::from(n) {
            let participant = Participant {
                condition,
                seed: derived_seed(seed, &[u64::from(n), study, index, i]),
            };
            let measures = measure_one(world, teachers, participant, log)?;
            values.extend(what.measure.of(&measures));
        }
        Ok(values)
    };
    let a = group(0, what.a)?;
    let b = group(1, what.b)?;
    Ok(Study {
        p: compare(&a, &b, what.hypothesis)
            .map(|c| c.p)
            .filter(|p| p.is_finite()),
        a: Moments::of(&a),
        b: Moments::of(&b),
    })
}

/// A progress bar on stderr that shows itself only once the run has taken
/// a second, and never when stderr is not a terminal.
struct Progress {
    bar: indicatif::ProgressBar,
    started: Instant,
    shown: bool,
}

impl Progress {
    fn new(total: u64) -> Progress {
        let bar =
            indicatif::ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::hidden());
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} studies, {eta} left")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        Progress {
            bar,
            started: Instant::now(),
            shown: false,
        }
    }

    fn advance(&mut self, n: u32, studies: u64) {
        self.bar.set_message(format!("n = {n}"));
        self.bar.inc(studies);
        if !self.shown && self.started.elapsed() > Duration::from_secs(1) && std::io::stderr().is_terminal() {
            self.bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            self.shown = true;
        }
    }
}

/// Simulates every study of the run and computes the curve.
fn simulate(args: &Args, what: Comparison, variant: Variant, ns: &[u32]) -> anyhow::Result<PowerReport> {
    let world = World::get(variant);
    let mut progress = Progress::new(args.studies * ns.len() as u64);
    let mut by_n = Vec::with_capacity(ns.len());
    let (mut a, mut b) = (Moments::default(), Moments::default());
    pool(args.threads)?.install(|| -> anyhow::Result<()> {
        // Studies in batches so the bar moves; each batch's results are
        // merged in study order, whatever thread played them.
        const BATCH: u64 = 50;
        for &n in ns {
            let (mut significant, mut untestable) = (0, 0);
            let mut start = 0;
            while start < args.studies {
                let end = (start + BATCH).min(args.studies);
                let studies: Vec<Study> = (start..end)
                    .into_par_iter()
                    .map_init(
                        || Vec::with_capacity(1024),
                        |log, study| one_study(world, &args.teacher, &what, args.seed, n, study, log),
                    )
                    .collect::<anyhow::Result<_>>()?;
                for s in &studies {
                    match s.p {
                        Some(p) if p < args.alpha => significant += 1,
                        Some(_) => {}
                        None => untestable += 1,
                    }
                    a = a.merge(s.a);
                    b = b.merge(s.b);
                }
                progress.advance(n, end - start);
                start = end;
            }
            by_n.push((n, significant, untestable));
        }
        Ok(())
    })?;
    progress.bar.finish_and_clear();

    let effect = (a.n >= 2 && b.n >= 2).then(|| {
        let pooled = ((a.m2 + b.m2) / (a.n + b.n - 2) as f64).sqrt();
        let d = (b.mean - a.mean) / pooled;
        EffectSize {
            d: match what.hypothesis {
                Hypothesis::Less => -d,
                Hypothesis::Greater => d,
            },
            from: "simulation",
            mean_a: Some(a.mean),
            mean_b: Some(b.mean),
            sd_pooled: Some(pooled),
            n_a: a.n,
            n_b: b.n,
            source_t: None,
            source_df: None,
            source_printed: None,
            split_assumed: None,
        }
    });
    let d = effect.as_ref().map(|e| e.d).filter(|d| d.is_finite());
    let curve: Vec<CurvePoint> = by_n
        .iter()
        .map(|&(n, significant, untestable)| {
            let (low, high) = binomial_interval(significant, args.studies, 0.95);
            CurvePoint {
                n,
                studies: args.studies,
                significant,
                untestable,
                power: Some(significant as f64 / args.studies as f64),
                ci_low: Some(low),
                ci_high: Some(high),
                analytic_power: d.map(|d| analytic_power(d, n, n, args.alpha)),
            }
        })
        .collect();
    let smallest = SmallestN {
        simulated: curve
            .iter()
            .find(|p| p.power.is_some_and(|power| power >= args.target))
            .map(|p| p.n),
        analytic: d.and_then(|d| smallest_n(d, args.alpha, args.target, ANALYTIC_MAX_N)),
    };
    Ok(PowerReport {
        comparison: what,
        teacher: Some(args.teacher.name().to_owned()),
        variant,
        alpha: args.alpha,
        target: args.target,
        seed: args.seed,
        studies_per_n: args.studies,
        effect_size: effect,
        curve,
        smallest_n: smallest,
    })
}

/// The analytic curve for the effect size of the source's own t.
fn from_source(args: &Args, what: Comparison, source: SourceEffect, ns: &[u32]) -> PowerReport {
    let SourceEffect {
        figures,
        printed,
        variant,
    } = source;
    let d = figures.effect;
    let curve = ns
        .iter()
        .map(|&n| CurvePoint {
            n,
            studies: 0,
            significant: 0,
            untestable: 0,
            power: None,
            ci_low: None,
            ci_high: None,
            analytic_power: Some(analytic_power(d, n, n, args.alpha)),
        })
        .collect();
    PowerReport {
        comparison: what,
        teacher: None,
        variant: args.variant.unwrap_or(variant),
        alpha: args.alpha,
        target: args.target,
        seed: args.seed,
        studies_per_n: 0,
        effect_size: Some(EffectSize {
            d,
            from: "source",
            mean_a: Some(figures.mean_a),
            mean_b: Some(figures.mean_b),
            sd_pooled: None,
            n_a: u64::from(figures.n_a),
            n_b: u64::from(figures.n_b),
            source_t: Some(figures.t),
            source_df: Some(figures.df),
            source_printed: Some(printed),
            split_assumed: Some(figures.split_assumed),
        }),
        curve,
        smallest_n: SmallestN {
            simulated: None,
            analytic: smallest_n(d, args.alpha, args.target, ANALYTIC_MAX_N),
        },
    }
}

/// Computes the report the arguments ask for.
pub fn power(args: &Args) -> anyhow::Result<PowerReport> {
    check(args)?;
    let ns = parse_range(&args.n)?;
    match comparison(args)? {
        (what, Some(source)) if args.from_source.is_some() => Ok(from_source(args, what, source, &ns)),
        (what, source) => {
            let variant = args.variant.or(source.map(|s| s.variant)).unwrap_or_default();
            simulate(args, what, variant, &ns)
        }
    }
}

fn cell(value: Option<f64>, decimals: usize) -> String {
    value.map_or("n/a".to_owned(), |v| format!("{v:.decimals$}"))
}

fn title(report: &PowerReport) -> String {
    let c = &report.comparison;
    format!(
        "{} (B) vs {} (A) on {} (B {} A)",
        c.b,
        c.a,
        c.measure.label(),
        c.hypothesis.symbol()
    )
}

/// The report as aligned text.
pub fn text(report: &PowerReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let source = report
        .comparison
        .table
        .as_ref()
        .map_or(String::new(), |t| format!(", the source's table {t}"));
    let _ = writeln!(
        out,
        "Power of {}{source}: one-tailed pooled t at alpha = {}, target {}",
        title(report),
        report.alpha,
        report.target
    );
    if let Some(teacher) = &report.teacher {
        let _ = writeln!(
            out,
            "{} simulated studies per n, {teacher} teacher, {} kitchen, seed {}",
            report.studies_per_n, report.variant, report.seed
        );
    }
    match &report.effect_size {
        Some(e) if e.from == "source" => {
            let _ = writeln!(
                out,
                "The source prints {}; as t of B \u{2212} A: t({}) = {}",
                e.source_printed.as_deref().unwrap_or("n/a"),
                cell(e.source_df, 0),
                cell(e.source_t, 2),
            );
            let split = if e.split_assumed == Some(true) {
                format!(
                    "n {}/{}, an equal split of df + 2 = {} ASSUMED: the source prints only df",
                    e.n_a,
                    e.n_b,
                    e.n_a + e.n_b
                )
            } else {
                format!("n {}/{} as the source prints them", e.n_a, e.n_b)
            };
            let _ = writeln!(
                out,
                "Effect size from the source's t ({split}): d = {:.3} towards the hypothesis",
                e.d
            );
        }
        Some(e) => {
            let _ = writeln!(
                out,
                "Effect size the simulation implies: d = {:.3} towards the hypothesis (mean A {}, mean B {}, pooled sd {}; {}/{} values)",
                e.d,
                cell(e.mean_a, 2),
                cell(e.mean_b, 2),
                cell(e.sd_pooled, 2),
                e.n_a,
                e.n_b
            );
        }
        None => {
            let _ = writeln!(out, "No effect size: too few defined values in a group.");
        }
    }
    let _ = writeln!(
        out,
        "\n{:>6} {:>8} {:>18} {:>11} {:>9}",
        "n", "power", "95% CI", "untestable", "analytic"
    );
    for p in &report.curve {
        let interval = match (p.ci_low, p.ci_high) {
            (Some(low), Some(high)) => format!("[{low:.3}, {high:.3}]"),
            _ => String::new(),
        };
        let untestable = if p.studies > 0 {
            p.untestable.to_string()
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "{:>6} {:>8} {:>18} {:>11} {:>9}",
            p.n,
            p.power.map_or(String::new(), |v| format!("{v:.3}")),
            interval,
            untestable,
            cell(p.analytic_power, 3)
        );
    }
    let n = |n: Option<u32>| n.map_or("not reached".to_owned(), |n| n.to_string());
    let _ = writeln!(out, "\nSmallest n per group for power {}:", report.target);
    if report.studies_per_n > 0 {
        let _ = writeln!(
            out,
            "  simulated (of the n tried): {}",
            n(report.smallest_n.simulated)
        );
    }
    let _ = writeln!(
        out,
        "  analytic (noncentral t):    {}",
        n(report.smallest_n.analytic)
    );
    out
}

/// The curve as CSV rows.
pub fn csv(report: &PowerReport) -> anyhow::Result<String> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record([
        "n",
        "studies",
        "significant",
        "untestable",
        "power",
        "ci_low",
        "ci_high",
        "analytic_power",
    ])?;
    let cell = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    for p in &report.curve {
        writer.write_record([
            p.n.to_string(),
            p.studies.to_string(),
            p.significant.to_string(),
            p.untestable.to_string(),
            cell(p.power),
            cell(p.ci_low),
            cell(p.ci_high),
            cell(p.analytic_power),
        ])?;
    }
    Ok(String::from_utf8(writer.into_inner()?)?)
}

/// The curve as an SVG figure.
pub fn svg(report: &PowerReport) -> String {
    let simulated: Vec<PowerPoint> = report
        .curve
        .iter()
        .filter_map(|p| {
            Some(PowerPoint {
                n: p.n,
                power: p.power?,
                low: p.ci_low?,
                high: p.ci_high?,
            })
        })
        .collect();
    let analytic: Vec<(u32, f64)> = report
        .curve
        .iter()
        .filter_map(|p| Some((p.n, p.analytic_power?)))
        .collect();
    power_curve(
        &format!("Power: {}", title(report)),
        &simulated,
        &analytic,
        report.target,
    )
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let report = power(args)?;
    if let Some(path) = &args.svg {
        std::fs::write(path, svg(&report)).with_context(|| format!("writing {}", path.display()))?;
    }
    let mut out = std::io::stdout().lock();
    match args.format {
        Format::Table => write!(out, "{}", text(&report))?,
        Format::Json => writeln!(out, "{}", serde_json::to_string_pretty(&report)?)?,
        Format::Csv => write!(out, "{}", csv(&report)?)?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_range_is_from_to_step_or_a_list() {
        assert_eq!(parse_range("5:20:5").unwrap(), vec![5, 10, 15, 20]);
        assert_eq!(parse_range("40,10,20,10").unwrap(), vec![10, 20, 40]);
        assert_eq!(parse_range("2:4").unwrap(), vec![2, 3, 4]);
    }

    #[test]
    fn a_bad_range_says_what_is_wrong() {
        let message = |text| parse_range(text).unwrap_err().to_string();
        assert!(
            message("1:10:3").contains("1 is below 2"),
            "{}",
            message("1:10:3")
        );
        assert!(message("5,x").contains("\"x\" is not a whole number"));
        assert!(message("10:5").contains("10 is above 5"));
        assert!(message("5:10:0").contains("step"));
    }

    /// Normal groups whose true d is known: the share of simulated
    /// studies the pooled t finds (as `simulate` counts them) falls within
    /// the binomial interval around the analytic power, and vice versa.
    #[test]
    fn simulated_power_at_a_known_d_agrees_with_the_analytic_power() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let mut normal = move || {
            // Box–Muller: two uniforms in (0, 1] give one standard normal.
            let (u, v): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        for (d, n) in [(0.5, 20u32), (0.8, 12), (0.0, 10)] {
            let studies = 4000u64;
            let mut significant = 0;
            for _ in 0..studies {
                let a: Vec<f64> = (0..n).map(|_| normal()).collect();
                // B is lower by d: the hypothesis B < A.
                let b: Vec<f64> = (0..n).map(|_| normal() - d).collect();
                let p = compare(&a, &b, Hypothesis::Less).unwrap().p;
                significant += u64::from(p < 0.05);
            }
            let analytic = analytic_power(d, n, n, 0.05);
            let (low, high) = binomial_interval(significant, studies, 0.999);
            assert!(
                (low..=high).contains(&analytic),
                "d {d}, n {n}: {significant}/{studies} significant, interval [{low}, {high}], analytic {analytic}"
            );
        }
    }

    #[test]
    fn moments_merge_as_if_computed_at_once() {
        let values = [3.0, 5.0, 4.0, 10.0, 1.0, 7.0];
        let whole = Moments::of(&values);
        let parts = Moments::of(&values[..2]).merge(Moments::of(&values[2..]));
        assert_eq!(whole.n, parts.n);
        assert!((whole.mean - parts.mean).abs() < 1e-12);
        assert!((whole.m2 - parts.m2).abs() < 1e-9);
        let mean = values.iter().sum::<f64>() / 6.0;
        let m2: f64 = values.iter().map(|v| (v - mean).powi(2)).sum();
        assert!((whole.m2 - m2).abs() < 1e-9);
    }
}
