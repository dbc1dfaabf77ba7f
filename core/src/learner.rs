//! The `Learner` role: a model trained online from the data the robot collects.

use crate::linalg::Vector;

/// A learner's prediction at an input z.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Predicted mean of y (length = output dimension).
    pub mean: Vector,
    /// Predicted variance of each output (length = output dimension; units of y²).
    pub variance: Vector,
}

/// What a learner did with an observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observed {
    /// Added to the stored set (below budget).
    Added,
    /// Stored in place of the stored point at this index (at budget).
    Replaced { index: usize },
    /// Not stored: not informative enough (at budget).
    Discarded,
}

/// Why an observation was refused. The learner's data set is unchanged after an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnerError {
    /// Input or output has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    Dimension {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// Input or output contains NaN or ±∞.
    #[error("{what}[{index}] is {value}: observations must be finite")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    /// A numerical failure inside the learner.
    #[error("learner: {0}")]
    Numerical(String),
}

/// A regression model z ↦ y learned from observations, with a novelty score for new inputs.
pub trait Learner: Send {
    /// Input dimension (length of z).
    fn input_dim(&self) -> usize;
    /// Output dimension (length of y).
    fn output_dim(&self) -> usize;
    /// Incorporates one observation (z, y).
    fn observe(&mut self, z: &Vector, y: &Vector) -> Result<Observed, LearnerError>;
    /// Prediction at z.
    fn predict(&self, z: &Vector) -> Prediction;
    /// Novelty of z with respect to what is stored (for a GP: the linear-independence measure
    /// δ(z) = k(z, z) − kᵀK⁻¹k, in units of the kernel's signal variance). ≥ 0.
    fn novelty(&self, z: &Vector) -> f64;
    /// [`Learner::novelty`] of a batch into `out` (implementations may vectorise).
    fn novelty_batch(&self, zs: &[Vector], out: &mut [f64]) {
        for (z, o) in zs.iter().zip(out.iter_mut()) {
            *o = self.novelty(z);
        }
    }
}
