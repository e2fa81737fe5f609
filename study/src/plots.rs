//! The analysis' figures as SVG, drawn with `plotters`: bar charts with
//! error bars (mean ± 1 standard error) per condition, one mark per
//! participant, and reward histograms. Bars and marks have fixed colours so
//! a reader (and the tests) can tell them from the axes.

use std::ops::Range;

use crate::analysis::Histogram;
use crate::stats::Summary;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use shared::Condition;

/// Fill of the bars of a bar chart.
pub const BAR: RGBColor = RGBColor(70, 110, 170);
/// Fill of a participant's mark.
pub const MARK: RGBColor = RGBColor(200, 90, 40);
pub const POSITIVE: RGBColor = RGBColor(60, 150, 60);
pub const NEGATIVE: RGBColor = RGBColor(190, 50, 50);

const SIZE: (u32, u32) = (640, 400);

type PlotResult = Result<(), Box<dyn std::error::Error>>;

fn finish(svg: String, result: PlotResult) -> String {
    match result {
        Ok(()) => svg,
        // Drawing into a string only fails on a bug of ours; show it in the figure's place.
        Err(e) => format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"40\"><text x=\"10\" y=\"25\">plot failed: {}</text></svg>",
            e.to_string().replace('<', "&lt;")
        ),
    }
}

fn y_range(top: f64) -> Range<f64> {
    0.0..if top > 0.0 { top * 1.15 } else { 1.0 }
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The axes of a figure.
struct Axes<'a> {
    x: Range<f64>,
    /// The largest value to show; the y axis starts at 0.
    top: f64,
    /// Names of unit-wide columns along x (conditions), or none for a numeric x axis.
    columns: &'a [&'a str],
    x_desc: &'a str,
    y_desc: &'a str,
}

/// Draws one figure into an SVG string: a white background, the caption,
/// the axes, then what `draw` adds.
fn figure(title: &str, axes: Axes, draw: impl FnOnce(&mut Chart) -> PlotResult) -> String {
    let mut svg = String::new();
    let result = (|| -> PlotResult {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(axes.x, y_range(axes.top))?;
        // A column's name sits under its middle, at x = i + 0.5.
        let column_name = |x: &f64| {
            let i = (x - 0.5).round();
            match axes.columns.get(i as usize) {
                Some(name) if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 => (*name).to_owned(),
                _ => String::new(),
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(axes.x_desc).y_desc(axes.y_desc);
        if !axes.columns.is_empty() {
            mesh.disable_x_mesh()
                .x_labels(axes.columns.len() * 2 + 1)
                .x_label_formatter(&column_name);
        }
        mesh.draw()?;
        draw(&mut chart)?;
        root.present()?;
        Ok(())
    })();
    finish(svg, result)
}

/// Mean ± 1 SE of a measure per condition: one bar per condition.
pub fn bar_chart(title: &str, groups: &[(Condition, Summary)]) -> String {
    let names: Vec<&str> = groups.iter().map(|(c, _)| c.name()).collect();
    let top = groups
        .iter()
        .map(|(_, s)| s.mean + s.se().unwrap_or(0.0))
        .fold(0.0, f64::max);
    let axes = Axes {
        x: 0.0..names.len().max(1) as f64,
        top,
        columns: &names,
        x_desc: "",
        y_desc: "mean ± 1 SE",
    };
    figure(title, axes, |chart| {
        chart.draw_series(groups.iter().enumerate().map(|(i, (_, s))| {
            let x = i as f64;
            Rectangle::new([(x + 0.2, 0.0), (x + 0.8, s.mean)], BAR.filled())
        }))?;
        chart.draw_series(groups.iter().enumerate().filter_map(|(i, (_, s))| {
            let se = s.se()?;
            let x = i as f64 + 0.5;
            Some(ErrorBar::new_vertical(
                x,
                s.mean - se,
                s.mean,
                s.mean + se,
                BLACK.stroke_width(2),
                12,
            ))
        }))?;
        Ok(())
    })
}

/// One mark per participant, in columns by condition (spread sideways so
/// equal values stay visible).
pub fn participant_marks(title: &str, conditions: &[Condition], points: &[(Condition, f64)]) -> String {
    let names: Vec<&str> = conditions.iter().map(|c| c.name()).collect();
    let axes = Axes {
        x: 0.0..names.len().max(1) as f64,
        top: points.iter().map(|(_, v)| *v).fold(0.0, f64::max),
        columns: &names,
        x_desc: "",
        y_desc: "",
    };
    figure(title, axes, |chart| {
        let mut seen_in_column = vec![0usize; conditions.len()];
        let marks: Vec<_> = points
            .iter()
            .filter_map(|(c, v)| {
                let column = conditions.iter().position(|x| x == c)?;
                let k = seen_in_column[column];
                seen_in_column[column] += 1;
                // A fixed, repeating sideways offset: deterministic figures.
                let offset = ((k * 7) % 11) as f64 / 11.0 * 0.5 - 0.25;
                Some(Circle::new((column as f64 + 0.5 + offset, *v), 4, MARK.filled()))
            })
            .collect();
        chart.draw_series(marks)?;
        Ok(())
    })
}

/// Positive and negative rewards of the first quarter of training by size.
pub fn reward_histogram(title: &str, histogram: &Histogram) -> String {
    let top = histogram
        .positive
        .iter()
        .chain(&histogram.negative)
        .copied()
        .max()
        .unwrap_or(0);
    let axes = Axes {
        x: -1.0..1.0,
        top: f64::from(top),
        columns: &[],
        x_desc: "reward value",
        y_desc: "rewards",
    };
    figure(title, axes, |chart| {
        let bins = histogram.edges.windows(2).enumerate();
        chart.draw_series(bins.clone().map(|(i, w)| {
            Rectangle::new(
                [(w[0], 0.0), (w[1], f64::from(histogram.positive[i]))],
                POSITIVE.filled(),
            )
        }))?;
        chart.draw_series(bins.map(|(i, w)| {
            Rectangle::new(
                [(-w[1], 0.0), (-w[0], f64::from(histogram.negative[i]))],
                NEGATIVE.filled(),
            )
        }))?;
        Ok(())
    })
}

/// Stroke of the analytic power curve.
pub const ANALYTIC: RGBColor = RGBColor(40, 40, 40);

/// One point of a simulated power curve: n per group, the power and its
/// interval.
pub struct PowerPoint {
    pub n: u32,
    pub power: f64,
    pub low: f64,
    pub high: f64,
}

/// A power curve: the simulated power at each n (a mark with its interval),
/// the analytic curve as a line, and the target power as a red
/// horizontal rule.
pub fn power_curve(title: &str, simulated: &[PowerPoint], analytic: &[(u32, f64)], target: f64) -> String {
    let ns = simulated
        .iter()
        .map(|p| p.n)
        .chain(analytic.iter().map(|(n, _)| *n));
    let (low, high) = ns.fold((u32::MAX, 0), |(lo, hi), n| (lo.min(n), hi.max(n)));
    let (low, high) = if low > high {
        (0, 1)
    } else {
        (low, high.max(low + 1))
    };
    let pad = f64::from(high - low) * 0.05;
    let axes = Axes {
        x: f64::from(low) - pad..f64::from(high) + pad,
        top: 1.0 / 1.15,
        columns: &[],
        x_desc: "participants per group",
        y_desc: "power",
    };
    figure(title, axes, |chart| {
        let x_range = f64::from(low) - pad..f64::from(high) + pad;
        chart.draw_series(LineSeries::new(
            [(x_range.start, target), (x_range.end, target)],
            NEGATIVE.stroke_width(1),
        ))?;
        if !analytic.is_empty() {
            chart.draw_series(LineSeries::new(
                analytic.iter().map(|&(n, p)| (f64::from(n), p)),
                ANALYTIC.stroke_width(2),
            ))?;
        }
        chart.draw_series(simulated.iter().map(|p| {
            ErrorBar::new_vertical(f64::from(p.n), p.low, p.power, p.high, BAR.stroke_width(2), 8)
        }))?;
        chart.draw_series(
            simulated
                .iter()
                .map(|p| Circle::new((f64::from(p.n), p.power), 4, MARK.filled())),
        )?;
        Ok(())
    })
}

/// The SVG colour text plotters writes for a fill, to find marks in a figure.
pub fn fill_of(color: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", color.0, color.1, color.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bar_chart_has_one_bar_per_condition() {
        let s = |mean| Summary {
            n: 5,
            mean,
            sd: Some(1.0),
        };
        let svg = bar_chart(
            "trials",
            &[(Condition::Baseline, s(4.0)), (Condition::Guidance, s(2.5))],
        );
        assert!(svg.starts_with("<svg"), "{svg}");
        assert_eq!(svg.matches(&fill_of(BAR)).count(), 2, "{svg}");
        assert!(svg.contains("baseline") && svg.contains("guidance"));
    }

    #[test]
    fn a_power_curve_has_one_mark_per_simulated_n() {
        let point = |n, power| PowerPoint {
            n,
            power,
            low: power - 0.05,
            high: power + 0.05,
        };
        let svg = power_curve(
            "power",
            &[point(5, 0.2), point(10, 0.45), point(15, 0.7)],
            &[(5, 0.21), (10, 0.44), (15, 0.69)],
            0.8,
        );
        assert!(svg.starts_with("<svg"), "{svg}");
        assert_eq!(svg.matches(&fill_of(MARK)).count(), 3, "{svg}");
        assert!(svg.contains("participants per group"));
    }
}
