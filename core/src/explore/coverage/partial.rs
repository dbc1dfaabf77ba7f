//! The partial evaluation of a line-search trial ([`Coverage::kl_from`]): the kernels of the
//! points a trial changes only, the unchanged prefix from the last full evaluation, and the
//! copy of its inputs a worker thread's trials start from.

use super::*;

impl Coverage {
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
}
