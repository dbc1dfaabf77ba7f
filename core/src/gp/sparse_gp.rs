//! An incremental sparse Gaussian process with a budget of stored points (docs/design.md, the
//! learner's importance; the paper's linear-independence test, after Nguyen-Tuong & Peters).
//!
//! Stored: M ≤ budget inputs Z with targets Y (M×p), the inverse K_n⁻¹ = (K + σ²I)⁻¹ and
//! α = K_n⁻¹Y, all updated in O(M²) per add, remove or replace (block inverse / Schur complement)
//! and checked after every update (residual of K_n·K_n⁻¹ on a probe vector, with K_n kept
//! alongside); a loss of accuracy triggers a re-factorisation.
//!
//! Linear independence of z from the stored set: δ(z) = k(z, z) − kᵀK_n⁻¹k, k = k(Z, z) — the
//! predictive (latent) variance. For a stored point, δᵢ = 1/[K_n⁻¹]ᵢᵢ − σ², its δ with respect to
//! the others. At budget, a new point with δ > minᵢ δᵢ replaces that point — provided the
//! replacement does not lower the set's smallest δ (greedy max–min), else it is discarded.
//! Optionally ([`SparseGp::with_novelty_threshold`]) a point with δ(z) ≤ η·k(z, z) is discarded
//! outright, below budget too — the insertion test of Nguyen-Tuong & Peters. Without it, data at
//! a high rate (500 Hz) fills the budget with near-copies of the first positions visited.

use crate::gp::dataset::Dataset;
use crate::gp::kernel::{Kernel, Rbf};
use crate::learner::{Learner, LearnerError, Observed, Prediction};
use crate::linalg::{Matrix, Vector};

/// Why a GP could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GpError {
    /// A kernel hyperparameter is invalid.
    #[error(transparent)]
    Kernel(#[from] crate::gp::kernel::KernelError),
    /// noise variance, budget or a dimension is invalid.
    #[error("sparse GP: {field} = {value}: expected {expected}")]
    Setting {
        field: &'static str,
        value: String,
        expected: &'static str,
    },
}

/// An incremental sparse GP regression z ∈ ℝᴰ ↦ y ∈ ℝᵖ (shared inputs for the p outputs).
#[derive(Debug, Clone)]
pub struct SparseGp<K: Kernel = Rbf> {
    kernel: K,
    noise: f64,
    budget: usize,
    dim_out: usize,
    z: Vec<Vector>,
    y: Vec<Vector>,
    /// Record index of each stored point.
    ids: Vec<usize>,
    m: usize,
    /// K_n = K + σ²I of the stored points (kept alongside its inverse: checks and
    /// re-factorisations need no kernel evaluations).
    kn: Matrix,
    kinv: Matrix,
    alpha: Matrix,
    // scratch
    b: Vector,
    w: Vector,
    /// A fixed ±1 probe for the residual check ‖K_n K_n⁻¹ v − v‖.
    probe: Vector,
    probe_tmp: Vector,
    g: Vector,
    r: Vector,
    ops: usize,
    refactorisations: usize,
    jitter: f64,
    /// Residual of K_n·K_n⁻¹ − I right after the last re-factorisation.
    baseline: f64,
    dataset: Dataset,
    /// Residual tolerance of the periodic accuracy check.
    tolerance: f64,
    /// η: observations with δ(z) ≤ η·k(z, z) are discarded (0 = none).
    threshold: f64,
}

/// Smallest noise variance relative to the prior variance k(z, z).
pub const NOISE_FLOOR: f64 = 1e-6;

impl<K: Kernel + Clone> SparseGp<K> {
    /// A GP with `kernel`, noise variance σ² > 0 (units of y²), a budget ≥ 1 of stored points and
    /// `dim_out` ≥ 1 outputs. σ² is floored at [`NOISE_FLOOR`]·k(z, z): it bounds cond(K + σ²I)
    /// by M/1e-6, which keeps the O(M²) inverse updates accurate ([`Self::noise_variance`]
    /// reports the value in use).
    pub fn new(
        kernel: K,
        noise_variance: f64,
        budget: usize,
        dim_out: usize,
    ) -> Result<Self, GpError> {
        if !(noise_variance.is_finite() && noise_variance > 0.0) {
            return Err(GpError::Setting {
                field: "noise_variance",
                value: noise_variance.to_string(),
                expected: "a finite value > 0",
            });
        }
        if budget == 0 {
            return Err(GpError::Setting {
                field: "budget",
                value: "0".into(),
                expected: "at least 1",
            });
        }
        if dim_out == 0 || kernel.dim() == 0 {
            return Err(GpError::Setting {
                field: "input/output dimension",
                value: format!("{}/{}", kernel.dim(), dim_out),
                expected: "at least 1 each",
            });
        }
        let d = kernel.dim();
        Ok(Self {
            noise: noise_variance.max(NOISE_FLOOR * kernel.prior_variance()),
            budget,
            dim_out,
            z: vec![Vector::zeros(d); budget],
            y: vec![Vector::zeros(dim_out); budget],
            ids: vec![0; budget],
            m: 0,
            kn: Matrix::zeros(budget, budget),
            kinv: Matrix::zeros(budget, budget),
            probe: Vector::from_fn(budget, |i, _| if (i * 7 + 3) % 5 < 2 { -1.0 } else { 1.0 }),
            probe_tmp: Vector::zeros(budget),
            alpha: Matrix::zeros(budget, dim_out),
            b: Vector::zeros(budget),
            w: Vector::zeros(budget),
            g: Vector::zeros(budget),
            r: Vector::zeros(dim_out),
            ops: 0,
            refactorisations: 0,
            jitter: 0.0,
            baseline: 0.0,
            dataset: Dataset::new(d, dim_out),
            tolerance: 1e-9,
            threshold: 0.0,
            kernel,
        })
    }

    /// Discards observations whose novelty δ(z) is at most `eta`·k(z, z) (η ∈ [0, 1); 0 = keep
    /// the default behaviour). Returns an error for η outside [0, 1).
    pub fn with_novelty_threshold(mut self, eta: f64) -> Result<Self, GpError> {
        if !(eta.is_finite() && (0.0..1.0).contains(&eta)) {
            return Err(GpError::Setting {
                field: "novelty_threshold",
                value: eta.to_string(),
                expected: "a value in [0, 1)",
            });
        }
        self.threshold = eta;
        Ok(self)
    }

    /// The kernel.
    pub fn kernel(&self) -> &K {
        &self.kernel
    }
    /// Noise variance σ².
    pub fn noise_variance(&self) -> f64 {
        self.noise
    }
    /// The budget M_max.
    pub fn budget(&self) -> usize {
        self.budget
    }
    /// Number of stored points M.
    pub fn len(&self) -> usize {
        self.m
    }
    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }
    /// Stored inputs.
    pub fn inputs(&self) -> &[Vector] {
        &self.z[..self.m]
    }
    /// Stored targets.
    pub fn targets(&self) -> &[Vector] {
        &self.y[..self.m]
    }
    /// The maintained (K + σ²I)⁻¹ (M×M).
    pub fn inverse(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.kinv.view((0, 0), (self.m, self.m))
    }
    /// The maintained α = (K + σ²I)⁻¹Y (M×p).
    pub fn alpha(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.alpha.view((0, 0), (self.m, self.dim_out))
    }
    /// Jitter added to σ² by re-factorisations whose Cholesky failed (0 normally).
    pub fn jitter(&self) -> f64 {
        self.jitter
    }
    /// How many times accuracy loss forced a re-factorisation.
    pub fn refactorisations(&self) -> usize {
        self.refactorisations
    }
    /// Every observation seen, which are kept, and their δ.
    pub fn dataset(&self) -> &Dataset {
        &self.dataset
    }

    /// δᵢ = 1/[K_n⁻¹]ᵢᵢ − σ² of stored point i.
    pub fn stored_delta(&self, i: usize) -> f64 {
        1.0 / self.kinv[(i, i)] - self.noise
    }
    /// minᵢ δᵢ and its index (None when empty).
    pub fn min_stored_delta(&self) -> Option<(usize, f64)> {
        (0..self.m)
            .map(|i| (i, self.stored_delta(i)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// b = k(Z, z) into self.b[..m].
    fn kvec(&mut self, z: &Vector) {
        for i in 0..self.m {
            self.b[i] = self.kernel.k(&self.z[i], z);
        }
    }

    /// w = K_n⁻¹ b (m).
    fn solve_w(&mut self) {
        let m = self.m;
        let kinv = self.kinv.view((0, 0), (m, m));
        let mut w = self.w.rows_mut(0, m);
        w.gemv(1.0, &kinv, &self.b.rows(0, m), 0.0);
    }

    /// Latent predictive variance δ(z) = k(z,z) − bᵀK_n⁻¹b, with b and w computed.
    fn delta_from_bw(&self, z: &Vector) -> f64 {
        let m = self.m;
        let q = self.b.rows(0, m).dot(&self.w.rows(0, m));
        (self.kernel.k(z, z) - q).max(0.0)
    }

    /// The smallest stored δ if stored point i were replaced by z, from b = k(Z, z) and
    /// w = K_n⁻¹b in O(M) (no state change). With g = K_n⁻¹eᵢ, e = [K_n⁻¹]ᵢᵢ: removing i leaves
    /// diagonal [K_n⁻¹]ₖₖ − gₖ²/e and w'ₖ = wₖ − gₖwᵢ/e; appending z with s' = k(z,z) + σ² − b'ᵀw'
    /// adds w'ₖ²/s' to each and 1/s' for z itself.
    fn min_delta_after_replacing(&self, i: usize, z: &Vector) -> f64 {
        let m = self.m;
        let e = self.kinv[(i, i)];
        let wi = self.w[i];
        let mut bw = 0.0;
        for k in (0..m).filter(|&k| k != i) {
            let wk = self.w[k] - self.kinv[(k, i)] * wi / e;
            bw += self.b[k] * wk;
        }
        let s_new = (self.kernel.k(z, z) + self.noise - bw).max(self.noise);
        let mut min = 1.0 / (1.0 / s_new) - self.noise;
        for k in (0..m).filter(|&k| k != i) {
            let g = self.kinv[(k, i)];
            let wk = self.w[k] - g * wi / e;
            let diag = self.kinv[(k, k)] - g * g / e + wk * wk / s_new;
            min = min.min(1.0 / diag - self.noise);
        }
        min
    }

    /// Appends (z, y) with the Schur-complement update; b, w must hold k(Z, z), K_n⁻¹b.
    fn append(&mut self, z: &Vector, y: &Vector, id: usize) {
        let m = self.m;
        let s = (self.kernel.k(z, z) + self.noise - self.b.rows(0, m).dot(&self.w.rows(0, m)))
            .max(self.noise * 1e-6);
        // r = (y − αᵀb)/s  (the scaled residual of the prediction at z)
        for o in 0..self.dim_out {
            let mut mean = 0.0;
            for i in 0..m {
                mean += self.alpha[(i, o)] * self.b[i];
            }
            self.r[o] = (y[o] - mean) / s;
        }
        // K_n⁻¹ ← [[K_n⁻¹ + w wᵀ/s, −w/s], [−wᵀ/s, 1/s]];  α ← [α − w rᵀ; rᵀ].
        {
            let w = self.w.rows(0, m);
            self.kinv.view_mut((0, 0), (m, m)).ger(1.0 / s, &w, &w, 1.0);
            self.alpha
                .view_mut((0, 0), (m, self.dim_out))
                .ger(-1.0, &w, &self.r, 1.0);
        }
        for i in 0..m {
            let wi = self.w[i];
            self.kinv[(i, m)] = -wi / s;
            self.kinv[(m, i)] = -wi / s;
        }
        self.kinv[(m, m)] = 1.0 / s;
        for i in 0..m {
            self.kn[(i, m)] = self.b[i];
            self.kn[(m, i)] = self.b[i];
        }
        self.kn[(m, m)] = self.kernel.k(z, z) + self.noise;
        for o in 0..self.dim_out {
            self.alpha[(m, o)] = self.r[o];
        }
        self.z[m].copy_from(z);
        self.y[m].copy_from(y);
        self.ids[m] = id;
        self.m = m + 1;
    }

    /// Removes stored point i (moves the last into its slot, then the Schur downdate).
    fn remove(&mut self, i: usize) {
        let last = self.m - 1;
        if i != last {
            self.z.swap(i, last);
            self.y.swap(i, last);
            self.ids.swap(i, last);
            self.kinv.swap_rows(i, last);
            self.kinv.swap_columns(i, last);
            self.kn.swap_rows(i, last);
            self.kn.swap_columns(i, last);
            self.alpha.swap_rows(i, last);
        }
        // K_n⁻¹ = [[A, g], [gᵀ, e]] → A − g gᵀ/e;  α_top − g α_lastᵀ/e.
        let e = self.kinv[(last, last)];
        for k in 0..last {
            self.g[k] = self.kinv[(k, last)];
        }
        {
            let g = self.g.rows(0, last);
            self.kinv
                .view_mut((0, 0), (last, last))
                .ger(-1.0 / e, &g, &g, 1.0);
            let alpha_last = self.alpha.row(last).transpose();
            self.alpha
                .view_mut((0, 0), (last, self.dim_out))
                .ger(-1.0 / e, &g, &alpha_last, 1.0);
        }
        self.m = last;
    }

    fn check_input(&self, z: &Vector, y: &Vector) -> Result<(), LearnerError> {
        crate::learner::check_observation(z, y, self.kernel.dim(), self.dim_out)
    }

    /// Incorporates (z, y); see the module docs for the rule at budget.
    pub fn add(&mut self, z: &Vector, y: &Vector) -> Result<Observed, LearnerError> {
        self.check_input(z, y)?;
        self.kvec(z);
        self.solve_w();
        let delta = self.delta_from_bw(z);
        let id = self.dataset.push(z, y, delta);
        let outcome = if delta <= self.threshold * self.kernel.k(z, z) {
            Observed::Discarded
        } else if self.m < self.budget {
            self.append(z, y, id);
            Observed::Added
        } else {
            let (i_min, d_min) = self.min_stored_delta().expect("budget ≥ 1");
            if delta <= d_min || self.min_delta_after_replacing(i_min, z) < d_min {
                Observed::Discarded
            } else {
                let evicted = self.ids[i_min];
                self.remove(i_min);
                self.kvec(z);
                self.solve_w();
                self.append(z, y, id);
                self.dataset.evict(evicted, id);
                Observed::Replaced { index: i_min }
            }
        };
        if outcome != Observed::Discarded {
            self.dataset.keep(id);
            self.ops += 1;
            self.check_accuracy();
        }
        Ok(outcome)
    }

    /// Residual check after every update: r = K_n (K_n⁻¹ v) − v for a fixed ±1 probe v (two
    /// O(M²) products, no kernel evaluations); re-factorises when ‖r‖∞ is too large.
    fn check_accuracy(&mut self) {
        let m = self.m;
        if m == 0 {
            return;
        }
        let kinv = self.kinv.view((0, 0), (m, m));
        let mut t = self.probe_tmp.rows_mut(0, m);
        t.gemv(1.0, &kinv, &self.probe.rows(0, m), 0.0);
        // K_n is symmetric: K_n t = K_nᵀ t, column-contiguous dot products.
        let kn = self.kn.view((0, 0), (m, m));
        let mut r = self.g.rows_mut(0, m);
        r.gemv_tr(1.0, &kn, &t, 0.0);
        let mut worst: f64 = 0.0;
        for i in 0..m {
            let e = (r[i] - self.probe[i]).abs();
            if e.is_nan() || e > worst {
                worst = if e.is_nan() { f64::INFINITY } else { e };
            }
        }
        self.repair_if(worst);
    }

    /// Re-factorises when a residual of K_n·K_n⁻¹ = I exceeds the tolerance — or, for an
    /// ill-conditioned K_n, 100× what a fresh factorisation achieves.
    fn repair_if(&mut self, residual: f64) {
        if residual > self.tolerance.max(100.0 * self.baseline) {
            self.refactor();
            self.refactorisations += 1;
        }
    }

    /// Recomputes K_n from the kernel (after a hyperparameter change), then re-factorises.
    fn rebuild(&mut self) {
        let m = self.m;
        for i in 0..m {
            for j in 0..=i {
                let v = self.kernel.k(&self.z[i], &self.z[j]);
                self.kn[(i, j)] = v;
                self.kn[(j, i)] = v;
            }
            self.kn[(i, i)] += self.noise;
        }
        self.refactor();
    }

    /// Rebuilds K_n⁻¹ and α from K_n (O(M³)). If rounding makes the Cholesky factorisation fail,
    /// retries with growing jitter on the diagonal (1e-12 … 1e-6 of the prior variance), which is
    /// then kept in σ² (see [`Self::jitter`]).
    pub fn refactor(&mut self) {
        let m = self.m;
        let kn = self.kn.view((0, 0), (m, m)).clone_owned();
        let mut jitter = 0.0;
        let inv = loop {
            let mut a = kn.clone();
            for i in 0..m {
                a[(i, i)] += jitter;
            }
            if let Some(c) = a.cholesky() {
                break c.inverse();
            }
            jitter = if jitter == 0.0 {
                1e-12 * self.kernel.prior_variance()
            } else {
                jitter * 10.0
            };
            if jitter > 1e-6 * self.kernel.prior_variance() {
                break Matrix::from_element(m, m, f64::NAN);
            }
        };
        if jitter > 0.0 {
            self.noise += jitter;
            self.jitter += jitter;
            for i in 0..m {
                self.kn[(i, i)] += jitter;
            }
        }
        self.kinv.view_mut((0, 0), (m, m)).copy_from(&inv);
        let ymat = Matrix::from_fn(m, self.dim_out, |i, o| self.y[i][o]);
        let a = &inv * ymat;
        self.alpha.view_mut((0, 0), (m, self.dim_out)).copy_from(&a);
        // What a fresh factorisation achieves on this K_n (the conditioning floor of the check).
        self.baseline = 0.0;
        let kn = self.kn.view((0, 0), (m, m)).clone_owned();
        let r = kn * (&inv * self.probe.rows(0, m)) - self.probe.rows(0, m);
        self.baseline = r.amax();
    }

    /// Predictive mean (length p) into `mean`; returns the latent variance (units of y²).
    pub fn predict_into(&mut self, z: &Vector, mean: &mut Vector) -> f64 {
        self.kvec(z);
        self.solve_w();
        for o in 0..self.dim_out {
            let mut s = 0.0;
            for i in 0..self.m {
                s += self.alpha[(i, o)] * self.b[i];
            }
            mean[o] = s;
        }
        self.delta_from_bw(z)
    }

    /// ∂mean/∂z (p×D) into `jac`: Σᵢ αᵢ ∂k(z, zᵢ)/∂z.
    pub fn mean_jacobian(&self, z: &Vector, jac: &mut Matrix) {
        jac.fill(0.0);
        let d = self.kernel.dim();
        let mut grad = Vector::zeros(d);
        for i in 0..self.m {
            grad.fill(0.0);
            self.kernel.add_grad_a(z, &self.z[i], 1.0, &mut grad);
            for o in 0..self.dim_out {
                let a = self.alpha[(i, o)];
                for c in 0..d {
                    jac[(o, c)] += a * grad[c];
                }
            }
        }
    }

    /// δ(z) for a batch of inputs into `out` (the linear-independence importance):
    /// B = k(Z, zs) (M×N, [`Kernel::cross`]), W = K_n⁻¹B (one gemm), δⱼ = k(zⱼ, zⱼ) − bⱼ·wⱼ.
    pub fn novelty_batch(&self, zs: &[Vector], out: &mut [f64]) {
        let (m, n) = (self.m, zs.len());
        if m == 0 {
            for (z, o) in zs.iter().zip(out.iter_mut()) {
                *o = self.kernel.k(z, z);
            }
            return;
        }
        let mut b = Matrix::zeros(m, n);
        self.kernel.cross(&self.z[..m], zs, &mut b);
        let mut w = Matrix::zeros(m, n);
        w.gemm(1.0, &self.kinv.view((0, 0), (m, m)), &b, 0.0);
        for (j, o) in out.iter_mut().enumerate().take(n) {
            let q = crate::fast_exp::sum_products(b.column(j).as_slice(), w.column(j).as_slice());
            *o = (self.kernel.k(&zs[j], &zs[j]) - q).max(0.0);
        }
    }

    /// Replaces the hyperparameters (kernel and noise) and re-factorises.
    pub fn set_hyperparameters(&mut self, kernel: K, noise_variance: f64) -> Result<(), GpError> {
        if !(noise_variance.is_finite() && noise_variance > 0.0) {
            return Err(GpError::Setting {
                field: "noise_variance",
                value: noise_variance.to_string(),
                expected: "a finite value > 0",
            });
        }
        self.noise = noise_variance.max(NOISE_FLOOR * kernel.prior_variance());
        self.kernel = kernel;
        self.rebuild();
        Ok(())
    }
}

impl<K: Kernel + Clone> Learner for SparseGp<K> {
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
        let w = self.kinv.view((0, 0), (m, m)) * &b;
        let mean = self.alpha.view((0, 0), (m, self.dim_out)).tr_mul(&b);
        let var = (self.kernel.k(z, z) - b.dot(&w)).max(0.0);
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
    fn write_dataset_csv(
        &self,
        w: &mut dyn std::io::Write,
        input_names: &[String],
    ) -> std::io::Result<()> {
        self.dataset
            .write_csv(&mut &mut *w, Some(input_names), None)
    }
}
