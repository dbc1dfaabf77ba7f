//! The learned shape against the true one.

use std::path::Path;

use plotters::prelude::*;

use super::common::*;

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
