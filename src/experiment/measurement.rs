//! What the robot senses for its learner: the runtime side of `[measurement]`.

use kle3_core::Vector;

/// A measurement y of each simulated step, before noise.
pub trait Measurement: Send + Sync + std::fmt::Debug {
    /// Outputs (the length of y).
    fn outputs(&self) -> usize;
    /// y for the step x → `next` of length `dt` \[s\], without noise.
    fn truth(&self, x: &Vector, next: &Vector, dt: f64) -> Vector;
    /// Amplitude a of the uniform noise U[−a, a] added to every output.
    fn noise(&self) -> f64;
    /// What the learner should predict at state x under control u, exactly (without the
    /// finite-difference error of a step): the reference of `[evaluation]`'s model error.
    fn exact(&self, world: &dyn kle3_core::Plant, x: &Vector, u: &Vector) -> Vector;
    /// The outputs' names (length `outputs()`), for the saved learner: `<state>_rate` for a
    /// state's rate. Default `y0, y1, …`.
    fn output_names(&self, _dims: &kle3_core::Dims) -> Vec<String> {
        (0..self.outputs()).map(|i| format!("y{i}")).collect()
    }
    /// For a shape under one state component (the learner's only input): that component.
    fn shape_component(&self) -> Option<usize> {
        None
    }
    /// The true shape's height at `s` (when [`Self::shape_component`] is `Some`).
    fn shape_height(&self, _s: f64) -> f64 {
        f64::NAN
    }
}
