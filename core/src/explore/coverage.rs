//! The coverage objective: target distribution p over N samples of the search domain, the
//! time-averaged statistics q of the remembered past and the predicted rollout, their KL
//! divergence (DESIGN.md step 3–4; the paper's eq. for D_KL) and its exact gradient.
//!
//! With Σ = L Lᵀ and whitened points s̃ = L⁻¹s, ṽ = L⁻¹v:
//!   e_jk = −½ ‖s̃_j − ṽ_k‖²,  ln Q_j = LSE_k e_jk (past and predicted points),
//!   ln q_j = ln Q_j − LSE_l ln Q_l,  D = Σ_j p_j (ln p_j − ln q_j),
//!   ∂D/∂v_k = −L⁻ᵀ Σ_j c_jk (s̃_j − ṽ_k),  c_jk = p_j e^{e_jk − ln Q_j} − e^{e_jk − ln S}.
//! Everything is in log space, so q never underflows to a division by zero.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::explore::domain::SearchDomain;
use crate::linalg::{check_pd, check_shape, Matrix, MatrixError, Vector};

/// log(e^a + e^b), stable.
#[inline]
fn log_add_exp(a: f64, b: f64) -> f64 {
    if a == f64::NEG_INFINITY {
        return b;
    }
    if b == f64::NEG_INFINITY {
        return a;
    }
    let m = a.max(b);
    m + ((a - m).exp() + (b - m).exp()).ln()
}

/// Why importance values were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportanceError {
    /// A value is NaN, infinite or negative.
    #[error("importance p̃[{index}] = {value}: expected a finite value ≥ 0")]
    Invalid { index: usize, value: f64 },
}

/// Samples, target p, memory of visited points and the KL machinery; no allocation after
/// construction.
#[derive(Debug, Clone)]
pub struct Coverage {
    d: usize,
    /// L⁻¹ (d×d lower triangular), Σ = L Lᵀ.
    l_inv: Matrix,
    /// L⁻ᵀ (d×d upper triangular).
    l_inv_t: Matrix,
    samples: Vec<Vector>,
    samples_w: Vec<Vector>,
    p: Vec<f64>,
    ln_p: Vec<f64>,
    memory_w: Vec<Vector>,
    mem_len: usize,
    mem_head: usize,
    /// LSE over memory points, per sample.
    ln_mem: Vec<f64>,
    e_mem: Vec<f64>,
    ln_q_raw: Vec<f64>,
    /// e_jk for predicted points, row j (sample), column k (point).
    e: Matrix,
    predicted_w: Vec<Vector>,
    tmp: Vector,
    tmp2: Vector,
    rng: ChaCha8Rng,
    p_floor: f64,
}

impl Coverage {
    /// `n_samples` samples, memory of `memory` points, up to `max_points` predicted points,
    /// covariance Σ (d×d SPD, units of x_v²), seed for the sample generator, relative floor for p.
    pub fn new(
        domain: &SearchDomain,
        sigma: &Matrix,
        n_samples: usize,
        memory: usize,
        max_points: usize,
        seed: u64,
        p_floor: f64,
    ) -> Result<Self, MatrixError> {
        let d = domain.dim();
        check_shape("Σ (coverage sigma)", sigma, d, d)?;
        check_pd("Σ (coverage sigma)", sigma)?;
        let l = sigma.clone().cholesky().expect("checked SPD").l();
        let l_inv = l
            .solve_lower_triangular(&Matrix::identity(d, d))
            .expect("Cholesky factor is invertible");
        let l_inv_t = l_inv.transpose();
        let mut c = Self {
            d,
            l_inv,
            l_inv_t,
            samples: vec![Vector::zeros(d); n_samples],
            samples_w: vec![Vector::zeros(d); n_samples],
            p: vec![1.0 / n_samples.max(1) as f64; n_samples],
            ln_p: vec![-(n_samples.max(1) as f64).ln(); n_samples],
            memory_w: vec![Vector::zeros(d); memory],
            mem_len: 0,
            mem_head: 0,
            ln_mem: vec![f64::NEG_INFINITY; n_samples],
            e_mem: vec![0.0; memory],
            ln_q_raw: vec![0.0; n_samples],
            e: Matrix::zeros(n_samples, max_points),
            predicted_w: vec![Vector::zeros(d); max_points],
            tmp: Vector::zeros(d),
            tmp2: Vector::zeros(d),
            rng: ChaCha8Rng::seed_from_u64(seed),
            p_floor,
        };
        c.resample(domain);
        Ok(c)
    }

    /// Number of samples N.
    pub fn n_samples(&self) -> usize {
        self.samples.len()
    }
    /// The current samples s_j (length d each), in search-domain units.
    pub fn samples(&self) -> &[Vector] {
        &self.samples
    }
    /// The current normalised target p_j (sums to 1).
    pub fn p(&self) -> &[f64] {
        &self.p
    }
    /// Number of remembered points.
    pub fn memory_len(&self) -> usize {
        self.mem_len
    }

    fn whiten(l_inv: &Matrix, v: &Vector, out: &mut Vector) {
        out.gemv(1.0, l_inv, v, 0.0);
    }

    /// Draws N new uniform samples in the domain box.
    pub fn resample(&mut self, domain: &SearchDomain) {
        for j in 0..self.samples.len() {
            for i in 0..self.d {
                let (lo, hi) = (domain.lower()[i], domain.upper()[i]);
                self.samples[j][i] = lo + (hi - lo) * self.rng.random::<f64>();
            }
            Self::whiten(&self.l_inv, &self.samples[j], &mut self.samples_w[j]);
        }
    }

    /// Sets p from unnormalised importance p̃ ≥ 0 (one per sample):
    /// p_j = (p̃_j + ε·max p̃) / Σ (p̃ + ε·max p̃), ε = the relative floor; all-zero p̃ gives uniform p.
    pub fn set_importance(&mut self, p_tilde: &[f64]) -> Result<(), ImportanceError> {
        let mut max = 0.0f64;
        for (index, &value) in p_tilde.iter().enumerate() {
            if !value.is_finite() || value < 0.0 {
                return Err(ImportanceError::Invalid { index, value });
            }
            max = max.max(value);
        }
        let floor = if max > 0.0 { self.p_floor * max } else { 1.0 };
        let total: f64 = p_tilde.iter().map(|v| v + floor).sum();
        for j in 0..self.p.len() {
            self.p[j] = (p_tilde[j] + floor) / total;
            self.ln_p[j] = self.p[j].ln();
        }
        Ok(())
    }

    /// Remembers a visited point x_v (length d); the oldest is forgotten when memory is full.
    pub fn remember(&mut self, v: &Vector) {
        if self.memory_w.is_empty() {
            return;
        }
        Self::whiten(&self.l_inv, v, &mut self.memory_w[self.mem_head]);
        self.mem_head = (self.mem_head + 1) % self.memory_w.len();
        self.mem_len = (self.mem_len + 1).min(self.memory_w.len());
    }

    /// Forgets every remembered point.
    pub fn clear_memory(&mut self) {
        self.mem_len = 0;
        self.mem_head = 0;
    }

    /// Recomputes the memory part of ln Q_j (call once per planning cycle, after `remember` and
    /// `resample`).
    pub fn prepare(&mut self) {
        for j in 0..self.samples_w.len() {
            let s = &self.samples_w[j];
            let mut max = f64::NEG_INFINITY;
            for m in 0..self.mem_len {
                let mut d2 = 0.0;
                for i in 0..self.d {
                    let t = s[i] - self.memory_w[m][i];
                    d2 += t * t;
                }
                self.e_mem[m] = -0.5 * d2;
                max = max.max(self.e_mem[m]);
            }
            if max == f64::NEG_INFINITY {
                self.ln_mem[j] = max;
                continue;
            }
            let acc: f64 = self.e_mem[..self.mem_len]
                .iter()
                .map(|e| (e - max).exp())
                .sum();
            self.ln_mem[j] = max + acc.ln();
        }
    }

    /// D_KL(p ‖ q) for predicted points `v` (search-domain units). With `grad`, also writes
    /// ∂D/∂v_k into `grad[k]` (length d each).
    pub fn kl(&mut self, v: &[Vector], grad: Option<&mut [Vector]>) -> f64 {
        let kp = v.len();
        let n = self.samples_w.len();
        for k in 0..kp {
            Self::whiten(&self.l_inv, &v[k], &mut self.predicted_w[k]);
        }
        for j in 0..n {
            let s = &self.samples_w[j];
            let mut max = self.ln_mem[j];
            for k in 0..kp {
                let w = &self.predicted_w[k];
                let mut d2 = 0.0;
                for i in 0..self.d {
                    let t = s[i] - w[i];
                    d2 += t * t;
                }
                let e = -0.5 * d2;
                self.e[(j, k)] = e;
                max = max.max(e);
            }
            let mut acc = if self.ln_mem[j] == f64::NEG_INFINITY {
                0.0
            } else {
                (self.ln_mem[j] - max).exp()
            };
            for k in 0..kp {
                acc += (self.e[(j, k)] - max).exp();
            }
            self.ln_q_raw[j] = max + acc.ln();
        }
        let ln_s = self
            .ln_q_raw
            .iter()
            .fold(f64::NEG_INFINITY, |a, &b| log_add_exp(a, b));
        let mut kl = 0.0;
        for j in 0..n {
            kl += self.p[j] * (self.ln_p[j] - (self.ln_q_raw[j] - ln_s));
        }
        if let Some(grad) = grad {
            for k in 0..kp {
                // G̃ = Σ_j c_jk (s̃_j − ṽ_k); ∂D/∂v_k = −L⁻ᵀ G̃.
                self.tmp.fill(0.0);
                let w = &self.predicted_w[k];
                for j in 0..n {
                    let e = self.e[(j, k)];
                    let c = self.p[j] * (e - self.ln_q_raw[j]).exp() - (e - ln_s).exp();
                    if c == 0.0 {
                        continue;
                    }
                    let s = &self.samples_w[j];
                    for i in 0..self.d {
                        self.tmp[i] += c * (s[i] - w[i]);
                    }
                }
                self.tmp2.gemv(-1.0, &self.l_inv_t, &self.tmp, 0.0);
                grad[k].copy_from(&self.tmp2);
            }
        }
        kl
    }
}
