use crate::importance::ImportanceMeasure;
use crate::learner::Learner;
use crate::linalg::Vector;

/// p̃(s) = 1 everywhere: uniform coverage of the search domain.
#[derive(Debug, Clone, Copy, Default)]
pub struct UniformImportance;

impl ImportanceMeasure for UniformImportance {
    fn evaluate(&self, _learner: &dyn Learner, _s: &[Vector], out: &mut [f64]) {
        out.fill(1.0);
    }
}
