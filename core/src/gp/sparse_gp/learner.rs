//! [`SparseGp`] in the `Learner` role: observe, predict, novelty, the observation record and
//! the saved file.

use super::SparseGp;
use crate::gp::cholesky::forward;
use crate::gp::kernel::Kernel;
use crate::learner::{Learner, LearnerError, Observed, Prediction};
use crate::linalg::Vector;

impl<K: Kernel + Clone + 'static> Learner for SparseGp<K> {
    fn input_dim(&self) -> usize {
        self.kernel.dim()
    }
    fn output_dim(&self) -> usize {
        self.dim_out
    }
    fn observe(&mut self, z: &Vector, y: &Vector) -> Result<Observed, LearnerError> {
        self.add(z, y)
    }
    fn predict(&self, z: &Vector) -> Prediction {
        let m = self.m;
        let b = Vector::from_fn(m, |i, _| self.kernel.k(&self.z[i], z));
        let mean = self.alpha.view((0, 0), (m, self.dim_out)).tr_mul(&b);
        let mut v = b;
        forward(&self.l, m, &mut v);
        let var = (self.kernel.k(z, z) - v.norm_squared()).max(0.0);
        Prediction {
            mean,
            variance: Vector::from_element(self.dim_out, var),
        }
    }
    fn novelty(&self, z: &Vector) -> f64 {
        let mut out = [0.0];
        SparseGp::novelty_batch(self, std::slice::from_ref(z), &mut out);
        out[0]
    }
    fn novelty_batch(&self, zs: &[Vector], out: &mut [f64]) {
        SparseGp::novelty_batch(self, zs, out);
    }
    fn stored(&self) -> (Vec<Vector>, Vec<Vector>) {
        (self.inputs().to_vec(), self.targets().to_vec())
    }
    fn min_stored_novelty(&self) -> Option<f64> {
        self.min_stored_delta().map(|v| v.1)
    }
    fn save_json(&self, input_names: &[String], output_names: &[String]) -> Option<String> {
        let any: &dyn std::any::Any = self;
        let gp = any.downcast_ref::<SparseGp<crate::gp::kernel::Rbf>>()?;
        serde_json::to_string(&crate::gp::GpFile::of(gp, input_names, output_names)).ok()
    }
    fn diagnostics(&self) -> Vec<(&'static str, f64)> {
        vec![
            ("updates", self.ops as f64),
            ("refactorisations", self.refactorisations as f64),
            ("diagonal_refreshes", self.diagonal_refreshes as f64),
            ("jitter", self.jitter),
        ]
    }
    fn write_dataset_csv(
        &self,
        w: &mut dyn std::io::Write,
        input_names: &[String],
    ) -> std::io::Result<()> {
        self.dataset
            .write_csv(&mut &mut *w, Some(input_names), None)
    }
}
