//! SVG plots (plotters, SVG backend), one file per kind of figure.

mod common;
mod comparison;
mod learning;
mod run;
mod shape;

pub use comparison::{comparison_plot, MetricStats};
pub use learning::{band_panels, learning_curves_plot, BandCurve};
pub use run::{write_plots, CoverageView};
pub use shape::shape_plot;
