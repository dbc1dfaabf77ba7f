//! The `ImportanceMeasure` role: the unnormalised importance p̃(s) ≥ 0 of search-domain points.

use crate::learner::Learner;
use crate::linalg::Vector;

/// Evaluates the unnormalised importance p̃(sⱼ) ≥ 0 of a batch of search-domain samples
/// (the controller normalises them into the target distribution p).
pub trait ImportanceMeasure: Send {
    /// Writes p̃(sⱼ) into `out[j]` for every sample (`out.len() == s.len()`).
    fn evaluate(&self, learner: &dyn Learner, s: &[Vector], out: &mut [f64]);
    /// Sees a new measurement y at learner input z (for measures with their own state).
    fn observe(&mut self, _z: &Vector, _y: &Vector) {}
}
