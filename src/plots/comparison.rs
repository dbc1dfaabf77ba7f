//! Every run's metrics side by side, with 95 % error bars.

use std::path::Path;

use plotters::prelude::*;

use super::common::*;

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
