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
    /// The data the learner keeps now: (inputs zᵢ, targets yᵢ), in its own order. A parametric
    /// learner may keep every observation. Default: nothing (a learner that stores no points).
    fn stored(&self) -> (Vec<Vector>, Vec<Vector>) {
        (Vec::new(), Vec::new())
    }
    /// The smallest importance of a stored point with respect to the others (for the sparse GP
    /// minᵢ δᵢ, in the kernel's units); `None` when the learner has no such notion or is empty.
    fn min_stored_novelty(&self) -> Option<f64> {
        None
    }
    /// Writes the learner's record of observations as CSV with the header
    /// `id,<inputs…>,<outputs…>,delta,kept,replaced_by` (`input_names` name the input columns
    /// when their count matches; outputs are `y0, y1, …`). The default writes the stored points
    /// (`delta` and `replaced_by` empty, `kept` true); the sparse GP writes every observation.
    /// Numerical diagnostics worth reporting (name, value), e.g. the sparse GP's
    /// re-factorisations. Default: none.
    fn diagnostics(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// The learner as a file a planning model can load again (JSON; for the sparse GP with an
    /// RBF kernel a [`crate::gp::GpFile`]), its inputs and outputs named as given. Default:
    /// `None` (the learner cannot be saved).
    fn save_json(&self, _input_names: &[String], _output_names: &[String]) -> Option<String> {
        None
    }
    fn write_dataset_csv(
        &self,
        w: &mut dyn std::io::Write,
        input_names: &[String],
    ) -> std::io::Result<()> {
        let (zs, ys) = self.stored();
        writeln!(
            w,
            "id,{},{},delta,kept,replaced_by",
            column_names(input_names, self.input_dim(), "z").join(","),
            column_names(&[], self.output_dim(), "y").join(",")
        )?;
        for (i, (z, y)) in zs.iter().zip(&ys).enumerate() {
            let z: Vec<String> = z.iter().map(|v| format!("{v:e}")).collect();
            let y: Vec<String> = y.iter().map(|v| format!("{v:e}")).collect();
            writeln!(w, "{i},{},{},,true,", z.join(","), y.join(","))?;
        }
        Ok(())
    }
}

/// `names` when there are `n` of them, else `prefix0, prefix1, …`.
pub fn column_names(names: &[String], n: usize, prefix: &str) -> Vec<String> {
    if names.len() == n {
        names.to_vec()
    } else {
        (0..n).map(|i| format!("{prefix}{i}")).collect()
    }
}

/// Checks an observation: z of length `nz`, y of length `ny`, every entry finite.
pub fn check_observation(z: &Vector, y: &Vector, nz: usize, ny: usize) -> Result<(), LearnerError> {
    for (what, v, n) in [("input z", z, nz), ("output y", y, ny)] {
        if v.len() != n {
            return Err(LearnerError::Dimension {
                what,
                expected: n,
                got: v.len(),
            });
        }
    }
    for (what, v) in [("input z", z), ("output y", y)] {
        if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(LearnerError::NonFinite { what, index, value });
        }
    }
    Ok(())
}
