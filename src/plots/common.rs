//! What the plots share: errors, ranges, decimation, shaded windows, legends outside the data.

use std::path::Path;

use kle3_core::explore::Mode;
use plotters::prelude::*;

use crate::experiment::StepRecord;

pub(crate) type PlotResult = Result<(), String>;

pub(crate) fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Shades the exploring stretches of `recs` on a chart with the given y range.
pub(crate) fn windows(recs: &[StepRecord]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for r in recs {
        match (r.mode == Mode::Exploring, start) {
            (true, None) => start = Some(r.t),
            (false, Some(s)) => {
                out.push((s, r.t));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(last)) = (start, recs.last()) {
        out.push((s, last.t));
    }
    out
}

pub(crate) fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        (lo - 0.5, hi + 0.5)
    } else {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    }
}

/// Every `stride`-th point, so that a plot keeps ≤ ~2000 points per line (and the last).
pub(crate) fn stride(n: usize) -> usize {
    n.div_ceil(2000).max(1)
}

/// One time-series chart: each (label, values) a line; exploration windows shaded; the legend
/// in the right margin, outside the data.
pub(crate) fn series(
    path: &Path,
    title: &str,
    y_desc: &str,
    recs: &[StepRecord],
    lines: &[(String, Vec<f64>)],
) -> PlotResult {
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (plot, legend) = root.split_horizontally(820);
    let t_end = recs.last().map_or(1.0, |r| r.t.max(1e-9));
    let (lo, hi) = range(lines.iter().flat_map(|(_, v)| v.iter().copied()));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    shade_windows(&mut chart, recs, lo, hi)?;
    let st = stride(recs.len());
    for (k, (label, vals)) in lines.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(
                recs.iter()
                    .zip(vals)
                    .step_by(st)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(r, v)| (r.t, *v)),
                color.stroke_width(2),
            ))
            .map_err(err)?;
        legend_entry(&legend, k, label, color)?;
    }
    legend_entry_shade(&legend, lines.len())?;
    root.present().map_err(err)
}

pub(crate) type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

pub(crate) fn shade_windows(
    chart: &mut Chart<'_, '_>,
    recs: &[StepRecord],
    lo: f64,
    hi: f64,
) -> PlotResult {
    for (a, b) in windows(recs) {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, lo), (b, hi)],
                RGBColor(255, 200, 120).mix(0.35).filled(),
            )))
            .map_err(err)?;
    }
    Ok(())
}

pub(crate) fn legend_entry(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    k: usize,
    label: &str,
    color: RGBAColor,
) -> PlotResult {
    let y = 50 + 24 * k as i32;
    area.draw(&PathElement::new(
        vec![(5, y), (30, y)],
        color.stroke_width(3),
    ))
    .map_err(err)?;
    area.draw(&Text::new(
        label.to_string(),
        (36, y - 8),
        ("sans-serif", 14),
    ))
    .map_err(err)
}

pub(crate) fn legend_entry_shade(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    k: usize,
) -> PlotResult {
    let y = 50 + 24 * k as i32;
    area.draw(&Rectangle::new(
        [(5, y - 7), (30, y + 7)],
        RGBColor(255, 200, 120).mix(0.35).filled(),
    ))
    .map_err(err)?;
    area.draw(&Text::new(
        "exploration window",
        (36, y - 8),
        ("sans-serif", 14),
    ))
    .map_err(err)
}

/// `name [unit]` (or just the name without a unit).
pub(crate) fn with_unit(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} [{unit}]")
    }
}
