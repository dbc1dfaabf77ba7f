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

mod kernels;

use kernels::*;

/// The kernel columns m..N of one full evaluation as a job for another thread
/// ([`ColumnHelper`]): its inputs (copies of the whitened points of its rows and of its
/// samples), then its columns. Sized once for the coverage.
#[derive(Debug, Clone)]
pub(crate) struct KernelColumns {
    d: usize,
    /// Number of columns (samples) of the job; its rows (points); whether to sum the columns
    /// over rows ..to when they are formed (the last part).
    count: usize,
    rows: (usize, usize),
    sum: bool,
    /// Whitened points, column-major with column stride max_points (entry (k, i) at i·ld + k;
    /// the job's rows only).
    w: Vec<f64>,
    ld: usize,
    /// The job's whitened samples, d values each.
    s: Vec<f64>,
    /// Per column e^{e_jk} (each max_points long; rows ..to formed by this and the earlier
    /// parts of the evaluation), and its sum.
    cols: Vec<Vec<f64>>,
    sums: Vec<f64>,
}

impl KernelColumns {
    /// A job of up to N columns for `cov`'s sizes.
    pub(crate) fn new(cov: &Coverage) -> Self {
        let (d, n, ld) = (cov.d, cov.samples.len(), cov.v_w.nrows());
        Self {
            d,
            count: 0,
            rows: (0, 0),
            sum: false,
            w: vec![0.0; d * ld],
            ld,
            s: vec![0.0; d * n],
            cols: vec![vec![0.0; ld]; n],
            sums: vec![0.0; n],
        }
    }

    /// Forms the job's rows of its columns ([`kernels::kernel_rows`], as the caller forms its
    /// own), and their sums if it is the last part.
    pub(crate) fn form(&mut self) {
        let d = self.d;
        for c in 0..self.count {
            let (s, col) = (&self.s[c * d..(c + 1) * d], &mut self.cols[c]);
            kernel_rows(&self.w, self.ld, self.rows, s, col);
            if self.sum {
                self.sums[c] = sum(&col[..self.rows.1]);
            }
        }
    }
}

/// Another thread that forms kernel columns while the caller forms its own
/// ([`Coverage::kl_shared`], [`Coverage::feed_columns`]).
pub(crate) trait ColumnHelper {
    /// Whether it runs no job (the last one is done, or there was none).
    fn free(&self) -> bool;
    /// Posts a job whose inputs `fill` writes; false when it cannot be taken now.
    fn post_columns(&self, fill: &mut dyn FnMut(&mut KernelColumns)) -> bool;
    /// Settles the posted job: true when it is done (waiting for it if it runs), false when it
    /// had not started (it is withdrawn) or cannot finish.
    fn settle(&self) -> bool;
    /// Its job's columns, when it runs none.
    fn take_columns(&self, take: &mut dyn FnMut(&mut KernelColumns));
}

/// How far a helper has come with the kernel columns m..N of a nominal rollout's D_KL while the
/// rollout runs ([`Coverage::feed_columns`]).
#[derive(Debug, Clone, Copy, Default)]
struct ColumnFeed {
    /// A rollout feeds a helper.
    on: bool,
    /// Points whitened into `v_w` so far.
    whitened: usize,
    /// Rows of the helper's columns posted to it (done, or in `posted`).
    front: usize,
    /// Rows of the part posted last, not known to be done.
    posted: Option<(usize, usize)>,
}

/// The first of the columns a helper forms: it takes three quarters of the samples, as it
/// starts on them while the rollout runs.
fn helper_columns_from(n: usize) -> usize {
    n / 4
}

/// The fewest new rows posted to a helper as one part while the rollout runs.
const FEED_MIN_ROWS: usize = 16;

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

    /// For a partial evaluation from `from` whose rows `..keep` (points `v[from..from + keep]`)
    /// are unchanged: whitens `v[from + keep..]` and replaces rows `keep..` of each column of
    /// `t_part` by their kernel terms e^{e_jk}.
    fn kernels_rows(&mut self, v: &[Vector], from: usize, keep: usize) {
        let kp = v.len();
        let (rows, n) = (kp - from, self.samples.len());
        let fresh = rows - keep;
        if fresh == 0 {
            return;
        }
        // v_w_part is column-major (max points × d): entry (k, i) at i·ld + k.
        let ld = self.v_w_part.nrows();
        let vw = self.v_w_part.as_mut_slice();
        for k in from + keep..kp {
            self.v_sq_part[k] = whiten(
                self.d,
                &self.l_inv,
                self.l_inv_diag.as_ref(),
                &v[k],
                |i, s| vw[i * ld + k] = s,
            );
        }
        // The fresh rows packed (`fresh` values per sample). With every row fresh that is the
        // columns' own layout; otherwise form them in the free tail of t_part (beyond rows·N)
        // and scatter into rows keep.. of each column.
        let (head, tail) = self.t_part.split_at_mut(rows * n);
        let block = if keep == 0 {
            head
        } else {
            &mut tail[..fresh * n]
        };
        exponents(
            &self.v_w_part,
            from + keep,
            fresh,
            &self.v_sq_part,
            &self.s_w,
            &self.s_sq,
            block,
        );
        exp_in_place(block);
        if keep > 0 {
            let (head, tail) = self.t_part.split_at_mut(rows * n);
            for (col, b) in head.chunks_exact_mut(rows).zip(tail.chunks_exact(fresh)) {
                col[keep..].copy_from_slice(b);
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

    /// Starts feeding `helper` the kernel columns of a nominal rollout's points as they are
    /// simulated ([`Self::feed_columns`], then [`Self::kl_shared`] with the same helper).
    pub(crate) fn begin_feed(&mut self) {
        self.feed = ColumnFeed {
            on: true,
            ..ColumnFeed::default()
        };
    }

    /// Points `v[..ready]` of the rollout being simulated are final: whitens them and, when the
    /// helper is free and at least [`FEED_MIN_ROWS`] new rows are ready, posts their rows of
    /// the helper's columns (domains of up to 8 dimensions).
    pub(crate) fn feed_columns(&mut self, v: &[Vector], ready: usize, helper: &dyn ColumnHelper) {
        if !self.feed.on {
            return;
        }
        self.whiten_points(&v[..ready], self.feed.whitened, false);
        self.feed.whitened = ready;
        let (n, front) = (self.samples.len(), self.feed.front);
        let m = helper_columns_from(n);
        if self.d > DIRECT_DIMS || m == n || ready < front + FEED_MIN_ROWS {
            return;
        }
        if self.feed.posted.is_some() {
            if !helper.free() {
                return;
            }
            self.feed.posted = None;
        }
        if helper.post_columns(&mut |job| self.column_job(job, m, (front, ready), false)) {
            self.feed.posted = Some((front, ready));
            self.feed.front = ready;
        }
    }

    /// [`Self::kl`], with the kernel columns of the upper three quarters of the samples formed
    /// by `helper` on another thread (domains of up to 8 dimensions, two samples or more) —
    /// their rows fed to it while the rollout ran ([`Self::feed_columns`]), the rest meanwhile —
    /// or here what it does not take: every entry is formed by the same function and every
    /// column summed in the same order, so the result is the same bit for bit.
    pub(crate) fn kl_shared(&mut self, v: &[Vector], helper: Option<&dyn ColumnHelper>) -> f64 {
        self.part_from = None;
        self.prefix_sums_from = None;
        let feed = std::mem::take(&mut self.feed);
        let (kp, n, d) = (v.len(), self.samples.len(), self.d);
        if d <= DIRECT_DIMS {
            let whitened = if feed.on { feed.whitened.min(kp) } else { 0 };
            self.whiten_points(v, whitened, false);
            let m = helper_columns_from(n);
            // The rows of the helper's columns done, and whether it sums them.
            let mut front = if feed.on { feed.front } else { 0 };
            let mut summed = false;
            let helper = helper.filter(|_| kp > 0 && m < n);
            if let Some(h) = helper {
                if let Some((from, _)) = feed.posted {
                    if !h.settle() {
                        front = from;
                    }
                }
                summed = h.post_columns(&mut |job| self.column_job(job, m, (front, kp), true));
            }
            let mine = if helper.is_some() { m } else { n };
            self.kernel_columns(0, mine, (0, kp), true);
            if let Some(h) = helper {
                if summed {
                    summed = h.settle();
                }
                if summed {
                    front = kp;
                }
                if front > 0 {
                    h.take_columns(&mut |job| {
                        for (c, col) in job.cols[..n - m].iter_mut().enumerate() {
                            std::mem::swap(&mut self.big_e[m + c], col);
                        }
                        if summed {
                            self.acc[m..].copy_from_slice(&job.sums[..n - m]);
                        }
                    });
                }
                if !summed {
                    // What the helper did not form (or sum), here.
                    self.kernel_columns(m, n, (front, kp), true);
                }
            }
        } else {
            // The exponents by one matrix product (packed in t_part), then column by column.
            self.kernels(v, 0, false);
            for (j, col) in self.big_e.iter_mut().enumerate() {
                let col = &mut col[..kp];
                col.copy_from_slice(&self.t_part[j * kp..(j + 1) * kp]);
                exp_in_place(col);
                self.acc[j] = sum(col);
            }
        }
        for j in 0..n {
            self.acc[j] += self.mem_sum[j];
            self.r[j] = 0.0;
            if self.acc[j] < TINY {
                // Shifted by the largest exponent, so the largest term is 1.
                let (e, big) = (&mut self.e_col[..kp], &mut self.big_e[j][..kp]);
                exponent_column(&self.s_w.as_slice()[j * d..(j + 1) * d], &self.v_w, 0, e);
                let r = max_of(e, self.ln_mem[j]);
                self.acc[j] = exp(self.ln_mem[j] - r) + exp_sum_into(e, r, big);
                self.r[j] = r;
            }
        }
        self.ln_q.copy_from_slice(&self.acc);
        ln_in_place(&mut self.ln_q);
        for (l, r) in self.ln_q.iter_mut().zip(&self.r) {
            *l += r;
        }
        self.cached_points = kp;
        let (kl, ln_s) = self.divergence(&self.ln_q);
        for j in 0..n {
            self.q[j] = exp(self.ln_q[j] - ln_s);
        }
        kl
    }

    /// Rows `rows` of columns `from..to` of E for the points whitened in `v_w` (domains of up
    /// to 8 dimensions); with `sum`, each column's sum over rows ..rows.1 into `acc`.
    fn kernel_columns(&mut self, from: usize, to: usize, rows: (usize, usize), sum_them: bool) {
        let d = self.d;
        let (ws, ld) = (self.v_w.as_slice(), self.v_w.nrows());
        let s = self.s_w.as_slice();
        for j in from..to {
            let col = &mut self.big_e[j];
            kernel_rows(ws, ld, rows, &s[j * d..(j + 1) * d], col);
            if sum_them {
                self.acc[j] = sum(&col[..rows.1]);
            }
        }
    }

    /// The inputs of rows `rows` of the kernel columns `m..N` into `job` (copies of those
    /// whitened points and of the samples); `sum`: the last part, the columns are summed.
    fn column_job(&self, job: &mut KernelColumns, m: usize, rows: (usize, usize), sum: bool) {
        let (d, n, ld) = (self.d, self.samples.len(), self.v_w.nrows());
        job.d = d;
        job.count = n - m;
        job.rows = rows;
        job.sum = sum;
        let vw = self.v_w.as_slice();
        for i in 0..d {
            let r = i * ld + rows.0..i * ld + rows.1;
            job.w[r.clone()].copy_from_slice(&vw[r]);
        }
        job.s[..(n - m) * d].copy_from_slice(&self.s_w.as_slice()[m * d..n * d]);
    }

    /// D_KL for points `v` that equal those of the last [`Self::kl`] call before index `from`:
    /// only the kernels of `v[from..]` are evaluated. Does not touch the cache. When the last
    /// call was `kl_from` with the same `from` (and no [`Self::kl`] since), `v[from..same_until]`
    /// may be declared unchanged since it: their kernels are kept, not recomputed (the result
    /// is the same bit for bit); `same_until = from` recomputes all.
    pub fn kl_from(&mut self, v: &[Vector], from: usize, same_until: usize) -> f64 {
        assert!(
            v.len() == self.cached_points && from <= v.len(),
            "kl_from needs the point count of the cached kl"
        );
        let (kp, n, d) = (v.len(), self.samples.len(), self.d);
        let rows = kp - from;
        let keep = if self.part_from == Some(from) {
            same_until.clamp(from, kp) - from
        } else {
            0
        };
        if keep == 0 {
            self.kernels(v, from, true);
            exp_columns_in_place(&mut self.t_part[..rows * n], rows, &mut self.scratch);
        } else {
            // Rows keep.. of each column recomputed in place (exponents, then exps), rows
            // ..keep kept: the column layout and its sums are those of a full recomputation.
            self.kernels_rows(v, from, keep);
            column_sums(&self.t_part[..rows * n], rows, &mut self.scratch);
        }
        self.part_from = Some(from);
        self.prepare_prefix(from);
        for j in 0..n {
            // The unchanged prefix from the cache, the rest fresh.
            let total = if self.r[j] == 0.0 {
                self.mem_sum[j] + self.prefix_sums[j] + self.scratch[j]
            } else {
                0.0
            };
            self.scratch[j] = total;
        }
        ln_in_place(&mut self.scratch);
        for j in 0..n {
            if self.scratch[j] < TINY.ln() {
                // The unchanged points from the full evaluation's, the rest from this one's.
                let s = &self.s_w.as_slice()[j * d..(j + 1) * d];
                let (prefix, fresh) = self.e_col[..kp].split_at_mut(from);
                exponent_column(s, &self.v_w, 0, prefix);
                exponent_column(s, &self.v_w_part, from, fresh);
                self.scratch[j] = exact_lse(self.ln_mem[j], [prefix, fresh]);
            }
        }
        let (kl, _) = self.divergence(&self.scratch);
        kl
    }

    /// Σ_{k<from} E_kj of the last [`Self::kl`] call, per sample: the unchanged prefix of every
    /// [`Self::kl_from`] with this `from` (formed once, then kept).
    pub(crate) fn prepare_prefix(&mut self, from: usize) {
        if self.prefix_sums_from != Some(from) {
            for (ps, col) in self.prefix_sums.iter_mut().zip(&self.big_e) {
                *ps = sum(&col[..from]);
            }
            self.prefix_sums_from = Some(from);
        }
    }

    /// Makes this copy evaluate [`Self::kl_from`] with `from` exactly as `src` does (bit for
    /// bit): copies the samples' whitened coordinates and p, the memory's sums, the last full
    /// evaluation's shifts and whitened points and its prefix sums for `from` (formed in `src`
    /// first). The big kernel block stays behind; this copy's partial state starts afresh.
    /// `src` must have the same sizes (a clone of it).
    pub(crate) fn copy_trial_inputs_from(&mut self, src: &mut Coverage, from: usize) {
        src.prepare_prefix(from);
        self.s_w.copy_from(&src.s_w);
        self.s_sq.copy_from_slice(&src.s_sq);
        self.p.copy_from_slice(&src.p);
        self.ln_p.copy_from_slice(&src.ln_p);
        self.mem_sum.copy_from_slice(&src.mem_sum);
        self.ln_mem.copy_from_slice(&src.ln_mem);
        self.r.copy_from_slice(&src.r);
        self.v_w.copy_from(&src.v_w);
        self.prefix_sums.copy_from_slice(&src.prefix_sums);
        self.prefix_sums_from = src.prefix_sums_from;
        self.cached_points = src.cached_points;
        self.part_from = None;
    }

    /// ∂D/∂v_k for the points of the last [`Self::kl`] call, into `grad[k]` (length d each).
    pub fn gradient(&mut self, v: &[Vector], grad: &mut [Vector]) {
        let kp = self.cached_points;
        assert_eq!(v.len(), kp, "gradient needs the points of the last kl call");
        let n = self.samples.len();
        // c_kj = (p_j − q_j) E_kj / acc_j (one contiguous pass over each sample's column of E),
        // csum_k = Σ_j c_kj, and G[k, :] = Σ_j c_kj s̃_jᵀ as one matrix product C·S̃ᵀ.
        if kp == 0 {
            return;
        }
        for j in 0..n {
            self.scratch[j] = (self.p[j] - self.q[j]) / self.acc[j];
        }
        let stride = self.g_kd.nrows();
        if self.d <= DIRECT_DIMS {
            // Few dimensions: csum and G accumulated directly, d + 1 passes per sample.
            direct_moments(
                &self.big_e,
                kp,
                &self.scratch,
                self.s_w.as_slice(),
                self.d,
                &mut self.csum[..kp],
                self.g_kd.as_mut_slice(),
                stride,
            );
        } else {
            let csum = &mut self.csum[..kp];
            csum.fill(0.0);
            for j in 0..n {
                let w = self.scratch[j];
                let e = &self.big_e[j][..kp];
                let c = &mut self.c_kj[j * kp..(j + 1) * kp];
                for ((ck, ek), sk) in c.iter_mut().zip(e).zip(csum.iter_mut()) {
                    *ck = w * ek;
                    *sk += *ck;
                }
            }
            let c = nalgebra::DMatrixView::from_slice(&self.c_kj[..kp * n], kp, n);
            self.g_kd.rows_mut(0, kp).gemm(1.0, &c, &self.s_wt, 0.0);
        }
        for (k, g) in grad.iter_mut().enumerate().take(kp) {
            let csum = self.csum[k];
            // G̃ = Σ_j c_jk (s̃_j − ṽ_k); ∂D/∂v_k = −L⁻ᵀ G̃.
            for i in 0..self.d {
                self.tmp[i] = self.g_kd[(k, i)] - csum * self.v_w[(k, i)];
            }
            match &self.l_inv_diag {
                Some(diag) => {
                    for i in 0..self.d {
                        g[i] = -diag[i] * self.tmp[i];
                    }
                }
                None => {
                    self.tmp2.gemv_tr(-1.0, &self.l_inv, &self.tmp, 0.0);
                    g.copy_from(&self.tmp2);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
