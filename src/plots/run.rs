//! One run's plots: states and controls with units, V with the windows' bounds, MIG and λ,
//! the data set's smallest importance, and the coverage of the search domain.

use std::path::Path;

use kle3_core::explore::Mode;
use plotters::prelude::*;

use crate::experiment::StepRecord;

use super::common::*;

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
