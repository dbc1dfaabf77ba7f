use crate::importance::ImportanceMeasure;
use crate::learner::Learner;
use crate::linalg::Vector;

/// p̃(s) = Σ_o Var[y_o | s], the learner's predictive variance summed over outputs.
#[derive(Debug, Clone, Copy, Default)]
pub struct GpVariance;

impl ImportanceMeasure for GpVariance {
    fn evaluate(&self, learner: &dyn Learner, s: &[Vector], out: &mut [f64]) {
        for (z, o) in s.iter().zip(out.iter_mut()) {
            *o = learner.predict(z).variance.sum();
        }
    }
}
