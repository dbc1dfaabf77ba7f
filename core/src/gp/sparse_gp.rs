//! An incremental sparse Gaussian process with a budget of stored points (docs/design.md, the
//! learner's importance; the paper's linear-independence test, after Nguyen-Tuong & Peters).
//!
//! Stored: M ≤ budget inputs Z with targets Y (M×p), K_n = K + σ²I and its Cholesky factor
//! L (L Lᵀ = K_n), kept by O(M²) updates: an append adds a row (a forward solve), a removal
//! deletes a row and column and restores the trailing block with a rank-one Cholesky update
//! (the stable direction: nothing is subtracted). Every quantity is then a triangular solve:
//! α = K_n⁻¹Y = L⁻ᵀL⁻¹Y, δ(z) = k(z, z) − ‖L⁻¹k‖², never a product with an explicit inverse.
//! The diagonal of K_n⁻¹ (for the stored δᵢ) is updated with the same O(M²) solves, and one
//! entry per update is recomputed exactly, in turn (a drift refreshes them all). After every update a residual check ‖L Lᵀ v − K_n v‖∞
//! on a fixed probe v (O(M²), no kernel evaluations) guards the factor; a failure re-factorises
//! from K_n (counted in [`SparseGp::refactorisations`]).
//!
//! Linear independence of z from the stored set: δ(z) = k(z, z) − kᵀK_n⁻¹k, k = k(Z, z) — the
//! predictive (latent) variance. For a stored point, δᵢ = 1/[K_n⁻¹]ᵢᵢ − σ², its δ with respect to
//! the others. At budget, a new point with δ > minᵢ δᵢ replaces that point — provided the
//! replacement does not lower the set's smallest δ (greedy max–min), else it is discarded.
//! Optionally ([`SparseGp::with_novelty_threshold`]) a point with δ(z) ≤ η·k(z, z) is discarded
//! outright, below budget too — the insertion test of Nguyen-Tuong & Peters. Without it, data at
//! a high rate (500 Hz) fills the budget with near-copies of the first positions visited.

use crate::gp::cholesky::{backward, forward, forward_columns, rank_one_update};
use crate::gp::dataset::Dataset;
use crate::gp::kernel::{Kernel, Rbf};
use crate::learner::{LearnerError, Observed};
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
    /// K_n = K + σ²I of the stored points (kept alongside its factor: checks and
    /// re-factorisations need no kernel evaluations).
    kn: Matrix,
    /// The lower Cholesky factor L of K_n (the upper triangle is zero).
    l: Matrix,
    /// diag(K_n⁻¹).
    kinv_diag: Vector,
    alpha: Matrix,
    // scratch
    b: Vector,
    /// L⁻¹b.
    v: Vector,
    /// K_n⁻¹b.
    w: Vector,
    /// A fixed ±1 probe for the residual check ‖L Lᵀ v − K_n v‖.
    probe: Vector,
    probe_tmp: Vector,
    g: Vector,
    u: Vector,
    ops: usize,
    /// Updates so far (the round-robin index of the exact diag(K_n⁻¹) entry checked).
    ops_since_diag: usize,
    /// Times a drift in diag(K_n⁻¹) forced its full recomputation.
    diagonal_refreshes: usize,
    refactorisations: usize,
    jitter: f64,
    dataset: Dataset,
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
            l: Matrix::zeros(budget, budget),
            kinv_diag: Vector::zeros(budget),
            probe: Vector::from_fn(budget, |i, _| if (i * 7 + 3) % 5 < 2 { -1.0 } else { 1.0 }),
            probe_tmp: Vector::zeros(budget),
            alpha: Matrix::zeros(budget, dim_out),
            b: Vector::zeros(budget),
            v: Vector::zeros(budget),
            w: Vector::zeros(budget),
            g: Vector::zeros(budget),
            u: Vector::zeros(budget),
            ops: 0,
            ops_since_diag: 0,
            diagonal_refreshes: 0,
            refactorisations: 0,
            jitter: 0.0,
            dataset: Dataset::new(d, dim_out),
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
    /// (K + σ²I)⁻¹ (M×M), formed from the maintained factor (O(M³): for inspection and tests;
    /// the GP itself never forms it).
    pub fn inverse(&self) -> Matrix {
        let m = self.m;
        let mut inv = Matrix::identity(m, m);
        let l = self.l.view((0, 0), (m, m));
        l.solve_lower_triangular_mut(&mut inv);
        l.tr_solve_lower_triangular_mut(&mut inv);
        inv
    }
    /// The maintained lower Cholesky factor L of K + σ²I (M×M).
    pub fn factor(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.l.view((0, 0), (self.m, self.m))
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
    /// How many times a drift in diag(K_n⁻¹) forced its full recomputation.
    pub fn diagonal_refreshes(&self) -> usize {
        self.diagonal_refreshes
    }
    /// Every observation seen, which are kept, and their δ.
    pub fn dataset(&self) -> &Dataset {
        &self.dataset
    }

    /// δᵢ = 1/[K_n⁻¹]ᵢᵢ − σ² of stored point i.
    pub fn stored_delta(&self, i: usize) -> f64 {
        1.0 / self.kinv_diag[i] - self.noise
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

    /// v = L⁻¹b and w = K_n⁻¹b = L⁻ᵀv (m each), from b.
    fn solve_w(&mut self) {
        let m = self.m;
        self.v.rows_mut(0, m).copy_from(&self.b.rows(0, m));
        forward(&self.l, m, &mut self.v);
        self.w.rows_mut(0, m).copy_from(&self.v.rows(0, m));
        backward(&self.l, m, &mut self.w);
    }

    /// Latent predictive variance δ(z) = k(z,z) − ‖L⁻¹b‖², with v computed.
    fn delta_from_bw(&self, z: &Vector) -> f64 {
        let q = self.v.rows(0, self.m).norm_squared();
        (self.kernel.k(z, z) - q).max(0.0)
    }

    /// g = K_n⁻¹eᵢ (column i of the inverse, two solves) into self.g.
    fn inverse_column(&mut self, i: usize) {
        let m = self.m;
        self.g.rows_mut(0, m).fill(0.0);
        self.g[i] = 1.0;
        forward(&self.l, m, &mut self.g);
        backward(&self.l, m, &mut self.g);
    }

    /// The smallest stored δ if stored point i were replaced by z, from b = k(Z, z), w = K_n⁻¹b
    /// and g = K_n⁻¹eᵢ (no state change). With e = [K_n⁻¹]ᵢᵢ: removing i leaves diagonal
    /// [K_n⁻¹]ₖₖ − gₖ²/e and w'ₖ = wₖ − gₖwᵢ/e; appending z with s' = k(z,z) + σ² − b'ᵀw' adds
    /// w'ₖ²/s' to each and 1/s' for z itself.
    fn min_delta_after_replacing(&self, i: usize, z: &Vector) -> f64 {
        let m = self.m;
        let e = self.g[i];
        let wi = self.w[i];
        let mut bw = 0.0;
        for k in (0..m).filter(|&k| k != i) {
            let wk = self.w[k] - self.g[k] * wi / e;
            bw += self.b[k] * wk;
        }
        let s_new = (self.kernel.k(z, z) + self.noise - bw).max(self.noise);
        let mut min = s_new - self.noise;
        for k in (0..m).filter(|&k| k != i) {
            let g = self.g[k];
            let wk = self.w[k] - g * wi / e;
            let diag = self.kinv_diag[k] - g * g / e + wk * wk / s_new;
            min = min.min(1.0 / diag - self.noise);
        }
        min
    }

    /// α = K_n⁻¹Y by two triangular solves per output (O(M²p)).
    fn solve_alpha(&mut self) {
        let m = self.m;
        for o in 0..self.dim_out {
            for i in 0..m {
                self.u[i] = self.y[i][o];
            }
            forward(&self.l, m, &mut self.u);
            backward(&self.l, m, &mut self.u);
            for i in 0..m {
                self.alpha[(i, o)] = self.u[i];
            }
        }
    }

    /// Appends (z, y): a new row of L from v = L⁻¹b and w = K_n⁻¹b (computed for z).
    fn append(&mut self, z: &Vector, y: &Vector, id: usize) {
        let m = self.m;
        let kzz = self.kernel.k(z, z) + self.noise;
        let s = (kzz - self.v.rows(0, m).norm_squared()).max(self.noise * 1e-6);
        for k in 0..m {
            self.l[(m, k)] = self.v[k];
            self.kn[(k, m)] = self.b[k];
            self.kn[(m, k)] = self.b[k];
            // K_n⁻¹ ← [[K_n⁻¹ + w wᵀ/s, −w/s], [−wᵀ/s, 1/s]]: its diagonal.
            self.kinv_diag[k] += self.w[k] * self.w[k] / s;
        }
        self.l[(m, m)] = s.sqrt();
        self.kn[(m, m)] = kzz;
        self.kinv_diag[m] = 1.0 / s;
        self.z[m].copy_from(z);
        self.y[m].copy_from(y);
        self.ids[m] = id;
        self.m = m + 1;
        self.solve_alpha();
    }

    /// Removes stored point i: later points move up one place, L loses row and column i and
    /// its trailing block takes the rank-one update L₃₃L₃₃ᵀ + l₃₂l₃₂ᵀ. Needs g = K_n⁻¹eᵢ.
    fn remove(&mut self, i: usize) {
        let m = self.m;
        // diag(K_n⁻¹) without i: [K_n⁻¹]ₖₖ − gₖ²/gᵢ.
        let e = self.g[i];
        for k in 0..m {
            self.kinv_diag[k] -= self.g[k] * self.g[k] / e;
        }
        // x = l₃₂, the part of column i below the diagonal.
        for r in i + 1..m {
            self.u[r - i - 1] = self.l[(r, i)];
        }
        for r in i..m - 1 {
            self.z.swap(r, r + 1);
            self.y.swap(r, r + 1);
            self.ids.swap(r, r + 1);
            self.kinv_diag[r] = self.kinv_diag[r + 1];
        }
        for c in 0..m {
            for r in i..m - 1 {
                self.kn[(r, c)] = self.kn[(r + 1, c)];
                self.l[(r, c)] = self.l[(r + 1, c)];
            }
        }
        for c in i..m - 1 {
            for r in 0..m {
                self.kn[(r, c)] = self.kn[(r, c + 1)];
                self.l[(r, c)] = self.l[(r, c + 1)];
            }
        }
        for k in 0..m {
            self.l[(m - 1, k)] = 0.0;
            self.l[(k, m - 1)] = 0.0;
        }
        self.m = m - 1;
        rank_one_update(&mut self.l, i, self.m, &mut self.u);
        self.solve_alpha();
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
            let keep = delta > d_min && {
                self.inverse_column(i_min);
                self.min_delta_after_replacing(i_min, z) >= d_min
            };
            if !keep {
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
            self.ops_since_diag += 1;
            self.check_accuracy();
        }
        Ok(outcome)
    }

    /// Residual check after every update: r = L(Lᵀv) − K_n v for a fixed ±1 probe v (O(M²),
    /// no kernel evaluations); re-factorises when ‖r‖∞ exceeds 1e-10·M·max K_n (a
    /// backward-stable factor stays near 1e-15·‖K_n‖ whatever the conditioning).
    fn check_accuracy(&mut self) {
        let m = self.m;
        if m == 0 {
            return;
        }
        // t = Lᵀp (column dot products), then r = L t (column axpys) − K_n p (K_n symmetric:
        // its columns' dot products with p).
        let rows = self.l.nrows();
        for c in 0..m {
            let col = &self.l.as_slice()[c * rows + c..c * rows + m];
            self.probe_tmp[c] = crate::fast_exp::sum_products(col, &self.probe.as_slice()[c..m]);
        }
        self.u.rows_mut(0, m).fill(0.0);
        for c in 0..m {
            let tc = self.probe_tmp[c];
            let col = &self.l.as_slice()[c * rows + c..c * rows + m];
            for (ur, lv) in self.u.as_mut_slice()[c..m].iter_mut().zip(col) {
                *ur += lv * tc;
            }
        }
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for r in 0..m {
            let col = &self.kn.as_slice()[r * rows..r * rows + m];
            let kp = crate::fast_exp::sum_products(col, &self.probe.as_slice()[..m]);
            scale = scale.max(self.kn[(r, r)]);
            let e = (self.u[r] - kp).abs();
            worst = if e.is_nan() {
                f64::INFINITY
            } else {
                worst.max(e)
            };
        }
        if worst > 1e-10 * scale * m as f64 {
            self.refactor();
            self.refactorisations += 1;
            return;
        }
        // One entry of diag(K_n⁻¹) recomputed exactly per update, in turn (all every M
        // updates): ‖L⁻¹eⱼ‖², a forward solve from row j. A drift beyond 1e-8 refreshes all.
        let j = self.ops_since_diag % m;
        self.u.rows_mut(0, m).fill(0.0);
        self.u[j] = 1.0;
        forward(&self.l, m, &mut self.u);
        let exact = self.u.rows(j, m - j).norm_squared();
        let drift = (self.kinv_diag[j] - exact).abs() / exact;
        self.kinv_diag[j] = exact;
        if drift.is_nan() || drift > 1e-8 {
            self.refresh_inverse_diagonal();
            self.diagonal_refreshes += 1;
        }
    }

    /// diag(K_n⁻¹)ᵢ = ‖L⁻¹eᵢ‖², all i (O(M³): after a re-factorisation or a drift).
    fn refresh_inverse_diagonal(&mut self) {
        let m = self.m;
        let mut inv_l = Matrix::identity(m, m);
        self.l
            .view((0, 0), (m, m))
            .solve_lower_triangular_mut(&mut inv_l);
        for c in 0..m {
            self.kinv_diag[c] = inv_l.column(c).norm_squared();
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

    /// Re-factorises K_n (O(M³)) and recomputes α and diag(K_n⁻¹). If rounding makes the
    /// Cholesky factorisation fail, retries with growing jitter on the diagonal (1e-12 … 1e-6 of
    /// the prior variance), which is then kept in σ² (see [`Self::jitter`]).
    pub fn refactor(&mut self) {
        let m = self.m;
        let kn = self.kn.view((0, 0), (m, m)).clone_owned();
        let mut jitter = 0.0;
        let l = loop {
            let mut a = kn.clone();
            for i in 0..m {
                a[(i, i)] += jitter;
            }
            if let Some(c) = a.cholesky() {
                break c.unpack();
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
        self.l.view_mut((0, 0), (m, m)).copy_from(&l);
        self.solve_alpha();
        self.refresh_inverse_diagonal();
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
    /// B = k(Z, zs) (M×N, [`Kernel::cross`]), V = L⁻¹B (one triangular solve), δⱼ = k(zⱼ, zⱼ) −
    /// ‖vⱼ‖².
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
        forward_columns(&self.l, m, &mut b);
        for (j, o) in out.iter_mut().enumerate().take(n) {
            let v = b.column(j);
            let q = crate::fast_exp::sum_products(v.as_slice(), v.as_slice());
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

// The `Learner` role (observe, predict, novelty, the record, saving) is in `learner.rs`.
mod learner;

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(m: usize) -> SparseGp {
        let mut gp = SparseGp::new(Rbf::isotropic(2, 0.8, 1.0).unwrap(), 1e-3, m, 1).unwrap();
        for k in 0..3 * m {
            let a = k as f64 * 0.37;
            let z = Vector::from_vec(vec![a.sin() * 2.0, (1.3 * a).cos() * 2.0]);
            gp.add(&z, &Vector::from_element(1, z[0] * z[1])).unwrap();
        }
        gp
    }

    #[test]
    fn a_corrupted_factor_is_detected_and_re_factorised_by_the_check() {
        let mut gp = filled(12);
        let before = gp.refactorisations();
        gp.check_accuracy();
        assert_eq!(gp.refactorisations(), before, "an intact factor passes");
        gp.l[(5, 3)] += 1e-6;
        gp.check_accuracy();
        assert_eq!(gp.refactorisations(), before + 1);
        let m = gp.len();
        let l = gp.factor().clone_owned();
        let kn = gp.kn.view((0, 0), (m, m)).clone_owned();
        assert!((&l * l.transpose() - kn).amax() < 1e-12);
    }

    #[test]
    fn the_factor_after_removals_equals_a_fresh_cholesky() {
        let mut gp = filled(10);
        for i in [0, 4, 7] {
            gp.inverse_column(i);
            gp.remove(i);
        }
        let m = gp.len();
        let kn = gp.kn.view((0, 0), (m, m)).clone_owned();
        let fresh = kn.clone().cholesky().unwrap().unpack();
        assert!((gp.factor() - &fresh).amax() < 1e-12);
        let inv = kn.cholesky().unwrap().inverse();
        for i in 0..m {
            assert!((gp.kinv_diag[i] - inv[(i, i)]).abs() < 1e-10 * inv[(i, i)].abs());
        }
    }
}
