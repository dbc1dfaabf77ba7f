//! The full evaluation's kernel columns ([`Coverage::kl`]): formed on the calling thread, or
//! the upper three quarters of them by a helper on another thread ([`ColumnHelper`]) — fed
//! while the nominal rollout is simulated, or all at the end — with the same bits.

use super::*;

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
pub(super) struct ColumnFeed {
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
}
