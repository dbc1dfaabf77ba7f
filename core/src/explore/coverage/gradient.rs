//! The exact gradient ∂D/∂v_k of the last full evaluation ([`Coverage::gradient`]).

use super::*;

impl Coverage {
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
