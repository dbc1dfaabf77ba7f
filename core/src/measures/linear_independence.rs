use crate::importance::ImportanceMeasure;
use crate::learner::Learner;
use crate::linalg::Vector;

/// p̃(s) = δ(s), the learner's linear independence of s from its stored set (for a GP,
/// k(s, s) − kᵀK_n⁻¹k) — the paper's importance for learning.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinearIndependence;

impl ImportanceMeasure for LinearIndependence {
    fn evaluate(&self, learner: &dyn Learner, s: &[Vector], out: &mut [f64]) {
        learner.novelty_batch(s, out);
    }
}
