//! The exact gradient ∂D/∂v_k of the last full evaluation ([`Coverage::gradient`]).

use super::*;

impl Coverage {
    /// ∂D/∂v_k for the points of the last [`Self::kl`] call, into `grad[k]` (length d each;
    /// entries past the points are set to zero).
    pub fn gradient(&mut self, v: &[Vector], grad: &mut [Vector]) {
        self.gradient_scaled(v, grad, 1.0);
    }

    /// `scale`·∂D/∂v_k as [`Self::gradient`] computes it: each ∂D/∂v_k as it is formed, times
    /// `scale` — bit for bit the gradient scaled afterwards, in one pass (the adjoint's
    /// w_KL·∂D/∂v).
    pub fn gradient_scaled(&mut self, v: &[Vector], grad: &mut [Vector], scale: f64) {
        let kp = self.cached_points;
        assert_eq!(v.len(), kp, "gradient needs the points of the last kl call");
        let n = self.samples.len();
        for g in grad.iter_mut().skip(kp) {
            g.fill(0.0);
        }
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
        // G̃_k = Σ_j c_jk (s̃_j − ṽ_k) = G[k, :] − csum_k ṽ_k; ∂D/∂v_k = −L⁻ᵀ G̃_k.
        let (gs, vs) = (self.g_kd.as_slice(), self.v_w.as_slice());
        let (g_ld, v_ld) = (self.g_kd.nrows(), self.v_w.nrows());
        let d = self.d;
        let csum = &self.csum[..kp];
        match &self.l_inv_diag {
            Some(diag) => {
                let diag = diag.as_slice();
                for (k, g) in grad[..kp].iter_mut().enumerate() {
                    let g = g.as_mut_slice();
                    for i in 0..d {
                        let g_tilde = gs[i * g_ld + k] - csum[k] * vs[i * v_ld + k];
                        g[i] = (-diag[i] * g_tilde) * scale;
                    }
                }
            }
            None => {
                for (k, g) in grad[..kp].iter_mut().enumerate() {
                    for i in 0..d {
                        self.tmp[i] = gs[i * g_ld + k] - csum[k] * vs[i * v_ld + k];
                    }
                    self.tmp2.gemv_tr(-1.0, &self.l_inv, &self.tmp, 0.0);
                    for (gi, ti) in g.iter_mut().zip(self.tmp2.iter()) {
                        *gi = ti * scale;
                    }
                }
            }
        }
    }
}
