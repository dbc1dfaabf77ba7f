//! SVG plots of a run (plotters, SVG backend): states and V(t) with the exploration windows
//! shaded, MIG and λ over time, the data set's smallest importance over time, and the coverage of
//! the search domain's first component.

use std::path::Path;

use kle3_core::explore::Mode;
use plotters::prelude::*;

use crate::experiment::StepRecord;

type PlotResult = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Shades the exploring stretches of `recs` on a chart with the given y range.
fn windows(recs: &[StepRecord]) -> Vec<(f64, f64)> {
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

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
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
fn stride(n: usize) -> usize {
    n.div_ceil(2000).max(1)
}

/// One time-series chart: each (label, values) a line; exploration windows shaded; the legend
/// in the right margin, outside the data.
fn series(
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

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn shade_windows(chart: &mut Chart<'_, '_>, recs: &[StepRecord], lo: f64, hi: f64) -> PlotResult {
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

fn legend_entry(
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

fn legend_entry_shade(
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
fn with_unit(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} [{unit}]")
    }
}

/// One small panel per component: `values(r, i)` of component i, windows shaded.
fn panels(
    path: &Path,
    title: &str,
    recs: &[StepRecord],
    names: &[String],
    units: &[String],
    values: &dyn Fn(&StepRecord, usize) -> f64,
) -> PlotResult {
    let n = names.len();
    if n == 0 {
        return Ok(());
    }
    let cols = if n > 3 { 2 } else { 1 };
    let rows = n.div_ceil(cols);
    let root =
        SVGBackend::new(path, (560 * cols as u32, 40 + 170 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (head, body) = root.split_vertically(40);
    head.draw(&Text::new(
        format!("{title} (exploration windows shaded)"),
        (10, 10),
        ("sans-serif", 18),
    ))
    .map_err(err)?;
    let t_end = recs.last().map_or(1.0, |r| r.t.max(1e-9));
    let st = stride(recs.len());
    for (i, area) in body.split_evenly((rows, cols)).iter().enumerate().take(n) {
        let vals: Vec<f64> = recs.iter().map(|r| values(r, i)).collect();
        let (lo, hi) = range(vals.iter().copied());
        let mut chart = ChartBuilder::on(area)
            .caption(
                with_unit(&names[i], units.get(i).map_or("", |u| u.as_str())),
                ("sans-serif", 14),
            )
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .max_light_lines(2)
            .draw()
            .map_err(err)?;
        shade_windows(&mut chart, recs, lo, hi)?;
        chart
            .draw_series(LineSeries::new(
                recs.iter()
                    .zip(&vals)
                    .step_by(st)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(r, v)| (r.t, *v)),
                BLUE.stroke_width(1),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// V(t) with each window's bound: over [τ, τ + λ] a segment at V(τ) + βλ (V − V_μ ≤ βλ, and
/// V_μ ≤ V(τ) on the model as μ does not raise V).
fn lyapunov_plot(path: &Path, recs: &[StepRecord]) -> PlotResult {
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (plot, legend) = root.split_horizontally(820);
    let t_end = recs.last().map_or(1.0, |r| r.t.max(1e-9));
    let mut envelopes: Vec<(f64, f64, f64)> = Vec::new();
    let mut start: Option<(f64, f64, f64)> = None;
    for r in recs {
        match (r.mode == Mode::Exploring, start) {
            (true, None) => start = Some((r.t, r.v, r.bound)),
            (false, Some((t0, v0, b))) => {
                envelopes.push((t0, r.t, v0 + b));
                start = None;
            }
            _ => {}
        }
    }
    let (lo, hi) = range(
        recs.iter()
            .map(|r| r.v)
            .chain(envelopes.iter().map(|e| e.2)),
    );
    let lo = lo.min(0.0);
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            "Lyapunov function V(x(t)) and each window's bound",
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("V (units of xᵀPx)")
        .draw()
        .map_err(err)?;
    shade_windows(&mut chart, recs, lo, hi)?;
    let st = stride(recs.len());
    chart
        .draw_series(LineSeries::new(
            recs.iter()
                .step_by(st)
                .filter(|r| r.v.is_finite())
                .map(|r| (r.t, r.v)),
            BLUE.stroke_width(2),
        ))
        .map_err(err)?;
    for (a, b, top) in &envelopes {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(*a, *top), (*b, *top)],
                RED.stroke_width(2),
            )))
            .map_err(err)?;
    }
    legend_entry(&legend, 0, "V(x(t))", BLUE.to_rgba())?;
    legend_entry(&legend, 1, "V(τ) + βλ per window", RED.to_rgba())?;
    legend_entry_shade(&legend, 2)?;
    root.present().map_err(err)
}

/// What [`write_plots`] needs to draw the coverage of the domain's first component.
pub struct CoverageView<'a> {
    /// State index of the component (or `usize::MAX` when it is a control).
    pub component: usize,
    /// Its domain bounds.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Its name and unit.
    pub name: &'a str,
    /// Unit.
    pub unit: &'a str,
    /// The target density along it, as (s, p̃(s)) (for a 1-D domain), if known.
    pub target: Option<Vec<(f64, f64)>>,
}

/// Writes states.svg, controls.svg, lyapunov.svg, mig_lambda.svg, importance.svg and
/// coverage.svg into `out`.
#[allow(clippy::too_many_arguments)]
pub fn write_plots(
    out: &Path,
    recs: &[StepRecord],
    dims: &kle3_core::Dims,
    cov: &CoverageView<'_>,
) -> PlotResult {
    if recs.is_empty() {
        return Ok(());
    }
    let nx = recs[0].x.len().min(dims.state_names.len());
    panels(
        &out.join("states.svg"),
        "states",
        recs,
        &dims.state_names[..nx],
        &dims.state_units,
        &|r, i| r.x[i],
    )?;
    let nu = recs[0].u.len().min(dims.control_names.len());
    panels(
        &out.join("controls.svg"),
        "controls applied",
        recs,
        &dims.control_names[..nu],
        &dims.control_units,
        &|r, i| r.u[i],
    )?;
    lyapunov_plot(&out.join("lyapunov.svg"), recs)?;
    series(
        &out.join("mig_lambda.svg"),
        "mode insertion gradient MIG(τ) and window length λ of each planning cycle",
        "MIG(τ) [1/s], λ [s]",
        recs,
        &[
            (
                "MIG(τ) [1/s]".into(),
                recs.iter()
                    .map(|r| if r.planned { r.mig } else { f64::NAN })
                    .collect(),
            ),
            (
                "λ [s]".into(),
                recs.iter()
                    .map(|r| if r.planned { r.lambda } else { f64::NAN })
                    .collect(),
            ),
        ],
    )?;
    series(
        &out.join("importance.svg"),
        "smallest importance δ in the data set",
        "min δᵢ [kernel units]",
        recs,
        &[("min δᵢ".into(), recs.iter().map(|r| r.min_delta).collect())],
    )?;
    coverage_plot(&out.join("coverage.svg"), recs, cov)
}

/// Visits of the domain's first component as a density (visits outside the domain included,
/// the domain's bounds marked) with the target density.
fn coverage_plot(path: &Path, recs: &[StepRecord], cov: &CoverageView<'_>) -> PlotResult {
    let vals: Vec<f64> = recs
        .iter()
        .filter_map(|r| r.x.get(cov.component).copied())
        .collect();
    let (mut lo, mut hi) = (cov.lower, cov.upper);
    for v in &vals {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    let pad = 0.02 * (hi - lo).max(1e-9);
    let (lo, hi) = (lo - pad, hi + pad);
    let bins = 60usize;
    let w = (hi - lo) / bins as f64;
    let mut h = vec![0.0f64; bins];
    for v in &vals {
        let k = (((v - lo) / w).floor() as usize).min(bins - 1);
        h[k] += 1.0;
    }
    let n = vals.len().max(1) as f64;
    let density: Vec<f64> = h.iter().map(|c| c / (n * w)).collect();
    let target: Vec<(f64, f64)> = cov.target.clone().unwrap_or_default();
    let t_area: f64 = target
        .windows(2)
        .map(|p| 0.5 * (p[0].1 + p[1].1) * (p[1].0 - p[0].0))
        .sum();
    let target: Vec<(f64, f64)> = if t_area > 0.0 {
        target.iter().map(|(s, p)| (*s, p / t_area)).collect()
    } else {
        Vec::new()
    };
    let top = density
        .iter()
        .copied()
        .chain(target.iter().map(|t| t.1))
        .fold(0.0, f64::max)
        .max(1e-9)
        * 1.1;
    let root = SVGBackend::new(path, (1000, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (plot, legend) = root.split_horizontally(790);
    let mut chart = ChartBuilder::on(&plot)
        .caption(
            format!("coverage of the search domain along {}", cov.name),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(lo..hi, 0.0..top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(with_unit(cov.name, cov.unit))
        .y_desc(if cov.unit.is_empty() {
            "density".to_string()
        } else {
            format!("density [1/{}]", cov.unit)
        })
        .draw()
        .map_err(err)?;
    chart
        .draw_series(density.iter().enumerate().map(|(k, d)| {
            let x0 = lo + k as f64 * w;
            let inside = x0 + w > cov.lower && x0 < cov.upper;
            let c = if inside {
                BLUE.mix(0.55)
            } else {
                RED.mix(0.55)
            };
            Rectangle::new([(x0, 0.0), (x0 + w, *d)], c.filled())
        }))
        .map_err(err)?;
    for b in [cov.lower, cov.upper] {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(b, 0.0), (b, top)],
                BLACK.stroke_width(2),
            )))
            .map_err(err)?;
    }
    if !target.is_empty() {
        chart
            .draw_series(LineSeries::new(
                target.iter().copied(),
                GREEN.stroke_width(3),
            ))
            .map_err(err)?;
    }
    legend
        .draw(&Rectangle::new(
            [(5, 43), (30, 57)],
            BLUE.mix(0.55).filled(),
        ))
        .map_err(err)?;
    legend
        .draw(&Text::new(
            "visits inside the domain",
            (36, 42),
            ("sans-serif", 14),
        ))
        .map_err(err)?;
    legend
        .draw(&Rectangle::new([(5, 67), (30, 81)], RED.mix(0.55).filled()))
        .map_err(err)?;
    legend
        .draw(&Text::new("visits outside", (36, 66), ("sans-serif", 14)))
        .map_err(err)?;
    legend
        .draw(&PathElement::new(
            vec![(5, 98), (30, 98)],
            BLACK.stroke_width(2),
        ))
        .map_err(err)?;
    legend
        .draw(&Text::new("domain bounds", (36, 90), ("sans-serif", 14)))
        .map_err(err)?;
    if !target.is_empty() {
        legend_entry(&legend, 3, "target density p", GREEN.to_rgba())?;
    }
    root.present().map_err(err)
}

/// The learned shape: the true height, the learner's mean ± 2σ and the stored measurements;
/// `run` names the run in the caption.
pub fn shape_plot(
    path: &Path,
    curve: &[[f64; 4]],
    points: &[(f64, f64)],
    name: &str,
    run: &str,
) -> PlotResult {
    if curve.is_empty() {
        return Ok(());
    }
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (lo, hi) = range(
        curve
            .iter()
            .flat_map(|c| [c[1], c[2] - 2.0 * c[3], c[2] + 2.0 * c[3]])
            .chain(points.iter().map(|p| p.1)),
    );
    let (x0, x1) = (curve[0][0], curve[curve.len() - 1][0]);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{run}: true shape, GP mean ± 2σ, stored points"),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(name)
        .y_desc("height")
        .draw()
        .map_err(err)?;
    let band: Vec<(f64, f64)> = curve
        .iter()
        .map(|c| (c[0], c[2] + 2.0 * c[3]))
        .chain(curve.iter().rev().map(|c| (c[0], c[2] - 2.0 * c[3])))
        .collect();
    chart
        .draw_series(std::iter::once(Polygon::new(band, BLUE.mix(0.15))))
        .map_err(err)?
        .label("GP ± 2σ")
        .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 18, y + 4)], BLUE.mix(0.15).filled()));
    chart
        .draw_series(LineSeries::new(
            curve.iter().map(|c| (c[0], c[1])),
            BLACK.stroke_width(2),
        ))
        .map_err(err)?
        .label("true shape")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
    chart
        .draw_series(LineSeries::new(
            curve.iter().map(|c| (c[0], c[2])),
            BLUE.stroke_width(2),
        ))
        .map_err(err)?
        .label("GP mean")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE));
    chart
        .draw_series(
            points
                .iter()
                .filter(|p| (x0..=x1).contains(&p.0))
                .map(|p| Circle::new(*p, 3, RED.filled())),
        )
        .map_err(err)?
        .label("stored points (inside the domain)")
        .legend(|(x, y)| Circle::new((x + 9, y), 3, RED.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// (metric name, min, mean, max) of one run over the trials.
pub type MetricStats = (String, f64, f64, f64);

/// One bar per run with its mean over trials and a min–max whisker, for each metric.
/// `rows`: (run label, its metrics).
pub fn comparison_plot(path: &Path, rows: &[(String, Vec<MetricStats>)]) -> PlotResult {
    let metrics: Vec<String> = rows
        .first()
        .map(|r| r.1.iter().map(|m| m.0.clone()).collect())
        .unwrap_or_default();
    if metrics.is_empty() {
        return Ok(());
    }
    let root = SVGBackend::new(path, (330 * metrics.len() as u32, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((1, metrics.len()));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    let labels: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
    for (mi, (panel, metric)) in panels.iter().zip(&metrics).enumerate() {
        let vals: Vec<(f64, f64, f64)> = rows
            .iter()
            .map(|r| {
                r.1.get(mi)
                    .map_or((f64::NAN, f64::NAN, f64::NAN), |m| (m.1, m.2, m.3))
            })
            .collect();
        let hi = vals
            .iter()
            .flat_map(|v| [v.1, v.2])
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let hi = if hi > 0.0 { 1.15 * hi } else { 1.0 };
        let n = rows.len();
        let mut chart = ChartBuilder::on(panel)
            .caption(metric, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..hi)
            .map_err(err)?;
        let labels = labels.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&move |x| {
                let k = x.round();
                if (x - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < labels.len() {
                    labels[k as usize].clone()
                } else {
                    String::new()
                }
            })
            .y_desc("mean ± 95 % CI over trials")
            .draw()
            .map_err(err)?;
        for (k, (lo, mean, high)) in vals.iter().enumerate() {
            if !mean.is_finite() {
                continue;
            }
            let c = colors[k % colors.len()];
            let x = k as f64;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.3, 0.0), (x + 0.3, *mean)],
                    c.mix(0.5).filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, lo.max(0.0)), (x, *high)],
                    BLACK.stroke_width(2),
                )))
                .map_err(err)?;
            for y in [lo.max(0.0), *high] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x - 0.08, y), (x + 0.08, y)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(err)?;
            }
        }
    }
    root.present().map_err(err)
}

/// One run's aggregated learning curve: (label, t, mean, 95 % low, 95 % high).
pub type BandCurve = (String, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// The paper's quadrotor figure: four panels — (a) model error, (b) the data set's smallest
/// importance (log scale), (c) MIG(τ), (d) λ — each with every run's mean across trials and its
/// 95 % interval as a band; legends below the panels, outside the data.
/// `panels[k]` = (title, y-axis label, log scale, curves).
pub fn learning_curves_plot(
    path: &Path,
    panels: &[(String, String, bool, Vec<BandCurve>)],
    trials: usize,
) -> PlotResult {
    let root = SVGBackend::new(path, (1100, 820)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, legend_area) = root.split_vertically(770);
    let areas = top.split_evenly((2, 2));
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
    ];
    let mut labels: Vec<String> = Vec::new();
    for (area, (title, ylabel, log, curves)) in areas.iter().zip(panels) {
        let t_end = curves
            .iter()
            .flat_map(|c| c.1.iter().copied())
            .fold(0.0, f64::max)
            .max(1e-9);
        let vals = || {
            curves
                .iter()
                .flat_map(|c| c.3.iter().chain(c.4.iter()).chain(c.2.iter()).copied())
                .filter(|v| v.is_finite() && (!*log || *v > 0.0))
        };
        let empty = vals().next().is_none();
        let caption = if empty {
            format!("{title}: no data in this experiment")
        } else {
            format!("{title} (mean, 95% CI over {trials} trials)")
        };
        if *log {
            let (lo, hi) = vals().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            let (lo, hi) = if lo.is_finite() {
                (lo / 1.5, hi * 1.5)
            } else {
                (1e-6, 1.0)
            };
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(75)
                .build_cartesian_2d(0.0..t_end, (lo..hi).log_scale())
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(ylabel.as_str())
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .y_max_light_lines(1)
                .draw()
                .map_err(err)?;
            for (k, c) in curves.iter().enumerate() {
                let color = colors[k % colors.len()];
                let band: Vec<(f64, f64)> =
                    c.1.iter()
                        .zip(&c.4)
                        .chain(c.1.iter().zip(&c.3).rev())
                        .filter(|(_, v)| v.is_finite() && **v > 0.0)
                        .map(|(t, v)| (*t, *v))
                        .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))
                    .map_err(err)?;
                chart
                    .draw_series(LineSeries::new(
                        c.1.iter()
                            .zip(&c.2)
                            .filter(|(_, v)| v.is_finite() && **v > 0.0)
                            .map(|(t, v)| (*t, *v)),
                        color.stroke_width(2),
                    ))
                    .map_err(err)?;
            }
        } else {
            let (lo, hi) = range(vals());
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(75)
                .build_cartesian_2d(0.0..t_end, lo..hi)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(ylabel.as_str())
                .draw()
                .map_err(err)?;
            for (k, c) in curves.iter().enumerate() {
                let color = colors[k % colors.len()];
                let band: Vec<(f64, f64)> =
                    c.1.iter()
                        .zip(&c.4)
                        .chain(c.1.iter().zip(&c.3).rev())
                        .filter(|(_, v)| v.is_finite())
                        .map(|(t, v)| (*t, *v))
                        .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))
                    .map_err(err)?;
                chart
                    .draw_series(LineSeries::new(
                        c.1.iter()
                            .zip(&c.2)
                            .filter(|(_, v)| v.is_finite())
                            .map(|(t, v)| (*t, *v)),
                        color.stroke_width(2),
                    ))
                    .map_err(err)?;
            }
        }
        for c in curves {
            if !labels.contains(&c.0) {
                labels.push(c.0.clone());
            }
        }
    }
    // The legend, in its own strip below the panels.
    for (k, label) in labels.iter().enumerate() {
        let color = colors[k % colors.len()];
        let x = 80 + 260 * k as i32;
        legend_area
            .draw(&Rectangle::new(
                [(x, 18), (x + 28, 32)],
                color.mix(0.35).filled(),
            ))
            .map_err(err)?;
        legend_area
            .draw(&PathElement::new(
                vec![(x, 25), (x + 28, 25)],
                color.stroke_width(3),
            ))
            .map_err(err)?;
        legend_area
            .draw(&Text::new(
                format!("{label} (line: mean, band: 95% CI)"),
                (x + 36, 18),
                ("sans-serif", 15),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)
}
