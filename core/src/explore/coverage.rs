//! The coverage objective: target distribution p over N samples of the search domain, the
//! time-averaged statistics q of the remembered past and the predicted rollout, their KL
//! divergence (docs/design.md, cycle steps 3–4; the paper's D_KL) and its exact gradient.
//!
//! With Σ = L Lᵀ and whitened points s̃ = L⁻¹s, ṽ = L⁻¹v:
//!   e_jk = −½ ‖s̃_j − ṽ_k‖²,  ln Q_j = LSE_k e_jk (over remembered and predicted points),
//!   ln q_j = ln Q_j − LSE_l ln Q_l,  D = Σ_j p_j (ln p_j − ln q_j),
//!   ∂D/∂v_k = −L⁻ᵀ Σ_j c_jk (s̃_j − ṽ_k),  c_jk = (p_j − q_j) e^{e_jk − ln Q_j}
//! (the 1/K of the time average cancels in the normalisation). Distances come straight from the
//! differences for domains of up to 8 dimensions, else from one matrix product
//! (‖s̃‖² + ‖ṽ‖² − 2 s̃·ṽ); kernels from [`crate::fast_exp`] in one pass over the whole
//! points × samples block (short per-sample columns would waste most of each vector).
//! Since e_jk ≤ 0, Σ_k e^{e_jk} cannot overflow; the sums are taken unshifted, and a sample whose
//! sum falls below 1e-200 (every kernel vanishingly small or underflowed: the sample is more
//! than ~30 σ from every point) gets the exact max-shifted log-sum-exp instead, so ln q stays
//! exact and never −∞.
//!
//! Files: this one holds the samples, p, the memory and the shared evaluation pieces;
//! `coverage/columns.rs` the full evaluation ([`Coverage::kl`]) and its helper thread,
//! `coverage/partial.rs` a line-search trial's partial evaluation ([`Coverage::kl_from`]),
//! `coverage/gradient.rs` ∂D/∂v ([`Coverage::gradient`]), `coverage/kernels.rs` the kernel
//! blocks' arithmetic.

use crate::explore::domain::SearchDomain;
use crate::fast_exp::{exp, exp_in_place, exp_sum, exp_sum_into, ln_in_place, sum};
use crate::linalg::{check_pd, check_shape, Matrix, MatrixError, Vector};
use crate::splitmix::SplitMix64;

/// Why importance values were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportanceError {
    /// A value is NaN, infinite or negative.
    #[error("importance p̃[{index}] = {value}: expected a finite value ≥ 0")]
    Invalid { index: usize, value: f64 },
}

/// Samples, target p, memory of visited points and the KL machinery; no allocation after
/// construction.
///
/// Layout: whitened samples are the columns of a d×N matrix; remembered and predicted points are
/// rows; kernel matrices are (points × samples), so each sample's kernels are one contiguous
/// column and every product is a plain `gemm`.
#[derive(Debug, Clone)]
pub struct Coverage {
    d: usize,
    /// L⁻¹ (d×d lower triangular), Σ = L Lᵀ; its diagonal alone when Σ is diagonal.
    l_inv: Matrix,
    l_inv_diag: Option<Vector>,
    samples: Vec<Vector>,
    /// Whitened samples as columns (d×N) and their squared norms.
    s_w: Matrix,
    s_sq: Vec<f64>,
    p: Vec<f64>,
    ln_p: Vec<f64>,
    /// Whitened remembered points (ring of rows, capacity×d) and squared norms.
    m_w: Matrix,
    m_sq: Vec<f64>,
    mem_len: usize,
    mem_head: usize,
    /// ln Σ_memory w_m e^{e_jm}, per sample (−∞ without memory), and the unshifted sum itself.
    ln_mem: Vec<f64>,
    mem_sum: Vec<f64>,
    /// w_m: the weight of a remembered point relative to a predicted one (1 unless they are
    /// spaced differently in time).
    memory_weight: f64,
    /// The `from` of the partial evaluation whose kernel terms `t_part` holds (None after a
    /// full evaluation), and Σ_{k<from} E_kj of the full one for that `from`.
    part_from: Option<usize>,
    prefix_sums: Vec<f64>,
    prefix_sums_from: Option<usize>,
    /// Whitened predicted points of the last full evaluation (rows, H×d) and squared norms.
    v_w: Matrix,
    v_sq: Vec<f64>,
    /// The same for a partial evaluation's changed points (rows `from..`).
    v_w_part: Matrix,
    v_sq_part: Vec<f64>,
    /// Packed column-major blocks of kernel terms e^{e_jk}, one column per sample: the memory's
    /// (mem_len × N) and a partial evaluation's (changed points × N). Each is formed in place:
    /// exponents first, then their exps in one pass.
    t_mem: Vec<f64>,
    t_part: Vec<f64>,
    /// One column of exponents, recomputed for a sample that needs the shifted sum.
    e_col: Vec<f64>,
    /// Cache of the last full evaluation: reference r_j (0 unless the sample needed the shift),
    /// E_kj = e^{e_jk − r_j} (one column of max_points per sample, rows ..points used),
    /// acc_j = Σ_k E_kj + e^{ln_mem_j − r_j}, ln Q_j, q_j. A column is its own allocation, so
    /// that columns formed on another thread ([`ColumnHelper`]) are swapped in, not copied.
    r: Vec<f64>,
    big_e: Vec<Vec<f64>>,
    acc: Vec<f64>,
    ln_q: Vec<f64>,
    q: Vec<f64>,
    cached_points: usize,
    /// Per-sample scratch (ln Q of a partial evaluation; the gradient weights (p_j − q_j)/acc_j).
    scratch: Vec<f64>,
    /// Gradient scratch: c_kj (packed points × N), csum_k = Σ_j c_kj, Σ_j c_kj s̃_j
    /// (max_points × d) and s̃ᵀ (N × d) for the gradient's matrix product.
    c_kj: Vec<f64>,
    csum: Vec<f64>,
    g_kd: Matrix,
    s_wt: Matrix,
    tmp: Vector,
    tmp2: Vector,
    rng: SplitMix64,
    /// N·d uniform numbers of one resampling.
    unit: Vec<f64>,
    p_floor: f64,
    /// A helper's progress with the kernel columns of the rollout being simulated.
    feed: ColumnFeed,
}

mod columns;
mod gradient;
mod kernels;
mod partial;

use columns::ColumnFeed;
pub(crate) use columns::{ColumnHelper, KernelColumns};
use kernels::*;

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
        let is_diag = (0..d).all(|i| (0..d).all(|j| i == j || sigma[(i, j)] == 0.0));
        let l_inv_diag = is_diag.then(|| l_inv.diagonal());
        let n = n_samples;
        let mut c = Self {
            d,
            l_inv,
            l_inv_diag,
            samples: vec![Vector::zeros(d); n],
            s_w: Matrix::zeros(d, n),
            s_sq: vec![0.0; n],
            p: vec![1.0 / n.max(1) as f64; n],
            ln_p: vec![-(n.max(1) as f64).ln(); n],
            m_w: Matrix::zeros(memory, d),
            m_sq: vec![0.0; memory],
            mem_len: 0,
            mem_head: 0,
            ln_mem: vec![f64::NEG_INFINITY; n],
            mem_sum: vec![0.0; n],
            memory_weight: 1.0,
            part_from: None,
            prefix_sums: vec![0.0; n],
            prefix_sums_from: None,
            v_w: Matrix::zeros(max_points, d),
            v_sq: vec![0.0; max_points],
            v_w_part: Matrix::zeros(max_points, d),
            v_sq_part: vec![0.0; max_points],
            t_mem: vec![0.0; memory * n],
            // Twice: a partial evaluation that keeps rows forms the fresh ones past the first half.
            t_part: vec![0.0; 2 * max_points * n],
            e_col: vec![0.0; memory.max(max_points)],
            r: vec![0.0; n],
            big_e: vec![vec![0.0; max_points]; n],
            acc: vec![0.0; n],
            ln_q: vec![0.0; n],
            q: vec![0.0; n],
            cached_points: 0,
            scratch: vec![0.0; n],
            c_kj: vec![0.0; max_points * n],
            csum: vec![0.0; max_points],
            g_kd: Matrix::zeros(max_points, d),
            s_wt: Matrix::zeros(n, d),
            tmp: Vector::zeros(d),
            tmp2: Vector::zeros(d),
            rng: SplitMix64::new(seed),
            unit: vec![0.0; n * d],
            p_floor,
            feed: ColumnFeed::default(),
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
    /// The normalised time-averaged statistics q_j of the last full evaluation (sums to 1).
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// Number of remembered points.
    pub fn memory_len(&self) -> usize {
        self.mem_len
    }
    /// L⁻¹ (d×d lower triangular) with Σ = L Lᵀ: the whitening s̃ = L⁻¹s of the kernels.
    pub fn whitening(&self) -> &Matrix {
        &self.l_inv
    }
    /// The remembered points whitened, L⁻¹v (length d each; ring order, not time order).
    pub fn whitened_memory(&self) -> Vec<Vector> {
        (0..self.mem_len)
            .map(|m| Vector::from_fn(self.d, |i, _| self.m_w[(m, i)]))
            .collect()
    }

    /// Draws N new uniform samples in the domain box.
    pub fn resample(&mut self, domain: &SearchDomain) {
        self.part_from = None;
        self.prefix_sums_from = None;
        self.rng.fill_unit(&mut self.unit);
        let d = self.d;
        let (lo, hi) = (domain.lower().as_slice(), domain.upper().as_slice());
        let s_w = self.s_w.as_mut_slice();
        for (j, (u, col)) in self
            .unit
            .chunks_exact(d)
            .zip(s_w.chunks_exact_mut(d))
            .enumerate()
        {
            let s = self.samples[j].as_mut_slice();
            for (((si, ui), l), h) in s.iter_mut().zip(u).zip(lo).zip(hi) {
                *si = l + (h - l) * ui;
            }
            // Column j of S̃ is the whitened sample.
            self.s_sq[j] = whiten(
                d,
                &self.l_inv,
                self.l_inv_diag.as_ref(),
                &self.samples[j],
                |i, v| col[i] = v,
            );
        }
        if d > DIRECT_DIMS {
            // S̃ᵀ for the gradient's matrix product (the direct path reads S̃ itself).
            self.s_w.transpose_to(&mut self.s_wt);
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
        for (j, pt) in p_tilde.iter().enumerate() {
            self.p[j] = (pt + floor) / total;
        }
        self.ln_p.copy_from_slice(&self.p);
        ln_in_place(&mut self.ln_p);
        Ok(())
    }

    /// Remembers a visited point x_v (length d); the oldest is forgotten when memory is full.
    pub fn remember(&mut self, v: &Vector) {
        if self.m_w.nrows() == 0 {
            return;
        }
        let row = self.mem_head;
        let mut m = std::mem::take(&mut self.m_w);
        self.m_sq[row] = whiten(self.d, &self.l_inv, self.l_inv_diag.as_ref(), v, |i, s| {
            m[(row, i)] = s
        });
        self.m_w = m;
        self.mem_head = (self.mem_head + 1) % self.m_w.nrows();
        self.mem_len = (self.mem_len + 1).min(self.m_w.nrows());
    }

    /// Forgets every remembered point.
    pub fn clear_memory(&mut self) {
        self.mem_len = 0;
        self.mem_head = 0;
    }

    /// Weighs each remembered point by `w` (> 0) relative to a predicted one, so that q stays a
    /// time average when the two are spaced differently: remembered every control period dt,
    /// predicted every planning step plan_dt, w = dt/plan_dt. Takes effect at [`Self::prepare`].
    pub fn set_memory_weight(&mut self, w: f64) {
        assert!(
            w.is_finite() && w > 0.0,
            "memory weight {w}: expected a finite value > 0"
        );
        self.memory_weight = w;
    }

    /// Recomputes the memory part of ln Q_j (call once per planning cycle, after `remember` and
    /// `resample`).
    pub fn prepare(&mut self) {
        let m = self.mem_len;
        if m == 0 {
            self.ln_mem.fill(f64::NEG_INFINITY);
            self.mem_sum.fill(0.0);
            return;
        }
        let (n, d) = (self.samples.len(), self.d);
        exponents(
            &self.m_w,
            0,
            m,
            &self.m_sq,
            &self.s_w,
            &self.s_sq,
            &mut self.t_mem,
        );
        exp_columns_in_place(&mut self.t_mem[..m * n], m, &mut self.mem_sum);
        let w = self.memory_weight;
        if w != 1.0 {
            for s in &mut self.mem_sum {
                *s *= w;
            }
        }
        self.ln_mem.copy_from_slice(&self.mem_sum);
        ln_in_place(&mut self.ln_mem);
        for j in 0..n {
            if self.mem_sum[j] < TINY {
                let e = &mut self.e_col[..m];
                exponent_column(&self.s_w.as_slice()[j * d..(j + 1) * d], &self.m_w, 0, e);
                self.ln_mem[j] = exact_lse(f64::NEG_INFINITY, [e, &[]]) + w.ln();
            }
        }
    }

    /// Whitens predicted points `v[from..]` into `v_w` (a full evaluation) or `v_w_part` (a
    /// partial one) with their squared norms.
    fn whiten_points(&mut self, v: &[Vector], from: usize, partial: bool) {
        let (w, w_sq) = if partial {
            (&mut self.v_w_part, &mut self.v_sq_part)
        } else {
            (&mut self.v_w, &mut self.v_sq)
        };
        // w is column-major (max points × d): entry (k, i) at i·ld + k.
        let ld = w.nrows();
        let vw = w.as_mut_slice();
        for k in from..v.len() {
            w_sq[k] = whiten(
                self.d,
                &self.l_inv,
                self.l_inv_diag.as_ref(),
                &v[k],
                |i, s| vw[i * ld + k] = s,
            );
        }
    }

    /// Whitens predicted points `v[from..]` and forms their e_jk (packed (len − from) × N) in
    /// `t_part`, for a full evaluation (from = 0, points into `v_w`) or a partial one.
    fn kernels(&mut self, v: &[Vector], from: usize, partial: bool) {
        self.whiten_points(v, from, partial);
        let w = if partial { &self.v_w_part } else { &self.v_w };
        let w_sq = if partial { &self.v_sq_part } else { &self.v_sq };
        let kp = v.len();
        exponents(
            w,
            from,
            kp - from,
            w_sq,
            &self.s_w,
            &self.s_sq,
            &mut self.t_part,
        );
    }

    fn divergence(&self, ln_q_raw: &[f64]) -> (f64, f64) {
        let max = max_of(ln_q_raw, f64::NEG_INFINITY);
        let ln_s = max + exp_sum(ln_q_raw, max).ln();
        let kl = (0..ln_q_raw.len())
            .map(|j| self.p[j] * (self.ln_p[j] - (ln_q_raw[j] - ln_s)))
            .sum();
        (kl, ln_s)
    }

    /// D_KL(p ‖ q) for predicted points `v` (search-domain units; at most the `max_points` given
    /// at construction); caches what [`Self::gradient`] and [`Self::kl_from`] reuse.
    pub fn kl(&mut self, v: &[Vector]) -> f64 {
        self.kl_shared(v, None)
    }
}

#[cfg(test)]
mod tests;
