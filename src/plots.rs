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

/// One time-series chart: each (label, values) a line; exploration windows shaded.
fn series(
    path: &Path,
    title: &str,
    recs: &[StepRecord],
    lines: &[(String, Vec<f64>)],
) -> PlotResult {
    let root = SVGBackend::new(path, (900, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t_end = recs.last().map_or(1.0, |r| r.t.max(1e-9));
    let (lo, hi) = range(lines.iter().flat_map(|(_, v)| v.iter().copied()));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(err)?;
    chart.configure_mesh().x_desc("t [s]").draw().map_err(err)?;
    for (a, b) in windows(recs) {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, lo), (b, hi)],
                RGBColor(255, 200, 120).mix(0.35).filled(),
            )))
            .map_err(err)?;
    }
    for (k, (label, vals)) in lines.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(
                recs.iter()
                    .zip(vals)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(r, v)| (r.t, *v)),
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// Writes states.svg, lyapunov.svg, mig_lambda.svg, importance.svg and coverage.svg into `out`.
pub fn write_plots(
    out: &Path,
    recs: &[StepRecord],
    state_names: &[String],
    domain: (usize, f64, f64, &str),
) -> PlotResult {
    if recs.is_empty() {
        return Ok(());
    }
    let nx = recs[0].x.len().min(state_names.len()).min(8);
    let states: Vec<(String, Vec<f64>)> = (0..nx)
        .map(|i| {
            (
                state_names[i].clone(),
                recs.iter().map(|r| r.x[i]).collect(),
            )
        })
        .collect();
    series(
        &out.join("states.svg"),
        "states (exploration windows shaded)",
        recs,
        &states,
    )?;
    series(
        &out.join("lyapunov.svg"),
        "V(x(t)) (exploration windows shaded)",
        recs,
        &[("V".into(), recs.iter().map(|r| r.v).collect())],
    )?;
    series(
        &out.join("mig_lambda.svg"),
        "mode insertion gradient MIG(τ) and window length λ",
        recs,
        &[
            ("MIG(τ)".into(), recs.iter().map(|r| r.mig).collect()),
            ("λ [s]".into(), recs.iter().map(|r| r.lambda).collect()),
        ],
    )?;
    series(
        &out.join("importance.svg"),
        "smallest importance δ in the data set",
        recs,
        &[("min δ".into(), recs.iter().map(|r| r.min_delta).collect())],
    )?;
    // Coverage: histogram of the visited values of the domain's first component.
    let (comp, lo, hi, name) = domain;
    let bins = 40usize;
    let mut h = vec![0u32; bins];
    for r in recs {
        let v = if comp < r.x.len() {
            r.x[comp]
        } else {
            continue;
        };
        let k = (((v - lo) / (hi - lo)) * bins as f64).floor();
        if k >= 0.0 && (k as usize) < bins {
            h[k as usize] += 1;
        }
    }
    let path = out.join("coverage.svg");
    let root = SVGBackend::new(&path, (900, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let top = (*h.iter().max().unwrap_or(&1)).max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("coverage of the search domain: visits of {name}"),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, 0u32..top + top / 10 + 1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(name)
        .y_desc("steps")
        .draw()
        .map_err(err)?;
    let w = (hi - lo) / bins as f64;
    chart
        .draw_series(h.iter().enumerate().map(|(k, c)| {
            let x0 = lo + k as f64 * w;
            Rectangle::new([(x0, 0), (x0 + w, *c)], BLUE.mix(0.6).filled())
        }))
        .map_err(err)?;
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
    let root = SVGBackend::new(path, (450 * metrics.len() as u32, 380)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((1, metrics.len()));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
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
            .map(|v| v.2)
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let hi = if hi > 0.0 { 1.1 * hi } else { 1.0 };
        let n = rows.len();
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{metric} (mean, min–max over trials)"),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..n as f64, 0.0..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .draw()
            .map_err(err)?;
        for (k, (lo, mean, max)) in vals.iter().enumerate() {
            if !mean.is_finite() {
                continue;
            }
            let c = colors[k % colors.len()];
            let x = k as f64;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x + 0.2, 0.0), (x + 0.8, *mean)],
                    c.mix(0.5).filled(),
                )))
                .map_err(err)?
                .label(format!("{} {mean:.4}", rows[k].0))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 16, y + 5)], c.mix(0.5).filled())
                });
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x + 0.5, *lo), (x + 0.5, *max)],
                    BLACK.stroke_width(2),
                )))
                .map_err(err)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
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
        let caption = format!("{title} (mean, 95% CI over {trials} trials)");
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
