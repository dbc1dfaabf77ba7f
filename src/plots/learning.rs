//! The learning curves in four panels with 95 % bands (the paper's quadrotor figure).

use std::path::Path;

use plotters::prelude::*;

use super::common::*;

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
    band_panels(path, panels, trials, "t [s]", "95% CI")
}

/// Panels of mean lines with bands: one panel at 900×560, more in a 2-column grid; `x_desc`
/// labels the x axis, `band` says what the band is (`95% CI`, `±1 std`).
pub fn band_panels(
    path: &Path,
    panels: &[(String, String, bool, Vec<BandCurve>)],
    trials: usize,
    x_desc: &str,
    band: &str,
) -> PlotResult {
    let rows = panels.len().div_ceil(2).max(1);
    let (w, h) = if panels.len() == 1 {
        (900, 560)
    } else {
        (1100, 20 + 375 * rows as u32)
    };
    let mut names: Vec<&str> = Vec::new();
    for c in panels.iter().flat_map(|p| p.3.iter()) {
        if !names.contains(&c.0.as_str()) {
            names.push(&c.0);
        }
    }
    let legend_h = if names.len() <= 2 {
        50
    } else {
        14 + 22 * names.len().div_ceil(2) as u32
    };
    let root = SVGBackend::new(path, (w, h + legend_h)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, legend_area) = root.split_vertically(h);
    let areas = if panels.len() == 1 {
        vec![top]
    } else {
        top.split_evenly((rows, 2))
    };
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(127, 127, 127),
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
            format!("{title} (mean, {band} over {trials} runs)")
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
                .x_desc(x_desc)
                .y_desc(ylabel.as_str())
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .y_max_light_lines(1)
                .draw()
                .map_err(err)?;
            for (k, c) in curves.iter().enumerate() {
                let color = colors[k % colors.len()];
                let (band, line) = band_and_line(c, *log);
                chart
                    .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))
                    .map_err(err)?;
                chart
                    .draw_series(LineSeries::new(line, color.stroke_width(2)))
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
                .x_desc(x_desc)
                .y_desc(ylabel.as_str())
                .draw()
                .map_err(err)?;
            for (k, c) in curves.iter().enumerate() {
                let color = colors[k % colors.len()];
                let (band, line) = band_and_line(c, *log);
                chart
                    .draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))
                    .map_err(err)?;
                chart
                    .draw_series(LineSeries::new(line, color.stroke_width(2)))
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
        // One row for up to two runs (as the quadrotor figure has), two columns beyond.
        let (x, y) = if labels.len() <= 2 {
            (80 + 260 * k as i32, 18)
        } else {
            (80 + 440 * (k % 2) as i32, 4 + 22 * (k / 2) as i32)
        };
        legend_area
            .draw(&Rectangle::new(
                [(x, y), (x + 28, y + 14)],
                color.mix(0.35).filled(),
            ))
            .map_err(err)?;
        legend_area
            .draw(&PathElement::new(
                vec![(x, y + 7), (x + 28, y + 7)],
                color.stroke_width(3),
            ))
            .map_err(err)?;
        legend_area
            .draw(&Text::new(
                format!("{label} (line: mean, band: {band})"),
                (x + 36, y),
                ("sans-serif", 15),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// (t, value) points of a polygon or a line.
type Points = Vec<(f64, f64)>;

/// A curve's 95 % band (upper edge forward, lower edge back) and its mean line, keeping finite
/// values (and positive ones on a log axis).
fn band_and_line(c: &BandCurve, log: bool) -> (Points, Points) {
    let keep = |v: &f64| v.is_finite() && (!log || *v > 0.0);
    let band =
        c.1.iter()
            .zip(&c.4)
            .chain(c.1.iter().zip(&c.3).rev())
            .filter(|(_, v)| keep(v))
            .map(|(t, v)| (*t, *v))
            .collect();
    let line =
        c.1.iter()
            .zip(&c.2)
            .filter(|(_, v)| keep(v))
            .map(|(t, v)| (*t, *v))
            .collect();
    (band, line)
}
