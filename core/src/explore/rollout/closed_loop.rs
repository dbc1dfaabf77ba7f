//! The closed loop's powers for the free steps of a linear model under an affine μ
//! (`explore.closed_loop`).

use super::LinearStep;
use crate::linalg::{Matrix, Vector};
use crate::policy::AffinePolicy;

/// The closed loop of a linear model under an affine μ = c − K x while no axis of μ saturates:
/// x_{k+1} = A x_k + b with A = Φ_x − Φ_u K, b = φ₀ + Φ_u c, so that
///   x_{k+n} = Aⁿ x_k + d_n,  d_n = Σ_{i<n} Aⁱ b,
/// with Aⁿ and d_n stored for n = 0..=H. Each predicted state is then one product with the
/// state the free steps start from, independent of its neighbours, where a step-by-step
/// rollout is a chain of H dependent products (the latency of its sums). The same map in
/// exact arithmetic; in floating point it differs from the step-by-step rollout by rounding
/// (≈ 1e-15 relative, test `closed_loop_powers_match_the_step_by_step_rollout`).
pub(crate) struct ClosedLoop {
    /// Aⁿ column-major (nx × nx), n = 0..=H, one after the other.
    powers: Vec<f64>,
    /// d_n (length nx), n = 0..=H.
    offsets: Vec<f64>,
    nx: usize,
}

impl ClosedLoop {
    /// The largest table built, (H + 1)·nx·(nx + 1) values (16 MiB); beyond it the free steps run
    /// step by step.
    pub const MAX_VALUES: usize = 1 << 21;

    /// Powers and offsets up to n = `h` for `step` under `policy`; `None` if the table would
    /// exceed [`Self::MAX_VALUES`].
    pub fn new(step: &LinearStep, policy: &AffinePolicy, h: usize) -> Option<Self> {
        let nx = step.nx;
        if (h + 1).checked_mul(nx * (nx + 1))? > Self::MAX_VALUES {
            return None;
        }
        let nu = policy.offset().len();
        let (phi_x, phi_u, k) = (step.phi_x(), step.phi_u(), policy.gain_rows());
        // A[i, j] = Φ_x[i, j] − Σ_l Φ_u[i, l] K[l, j]; b = φ₀ + Φ_u c.
        let a = Matrix::from_fn(nx, nx, |i, j| {
            phi_x[j * nx + i]
                - (0..nu)
                    .map(|l| phi_u[l * nx + i] * k[l * nx + j])
                    .sum::<f64>()
        });
        let b = Vector::from_fn(nx, |i, _| {
            step.phi_0[i]
                + (0..nu)
                    .map(|l| phi_u[l * nx + i] * policy.offset()[l])
                    .sum::<f64>()
        });
        let mut powers = Vec::with_capacity((h + 1) * nx * nx);
        let mut offsets = Vec::with_capacity((h + 1) * nx);
        let (mut an, mut dn) = (Matrix::identity(nx, nx), Vector::zeros(nx));
        for _ in 0..=h {
            powers.extend_from_slice(an.as_slice());
            offsets.extend_from_slice(dn.as_slice());
            // d_{n+1} = A d_n + b, A^{n+1} = A Aⁿ.
            dn = &a * &dn + &b;
            an = &a * &an;
        }
        Some(Self {
            powers,
            offsets,
            nx,
        })
    }

    /// A = Φ_x − Φ_u K (column-major nx × nx).
    pub fn a(&self) -> &[f64] {
        self.power(1).0
    }

    /// Aⁿ (column-major nx × nx) and d_n.
    #[inline(always)]
    pub fn power(&self, n: usize) -> (&[f64], &[f64]) {
        let (m, v) = (self.nx * self.nx, self.nx);
        (
            &self.powers[n * m..(n + 1) * m],
            &self.offsets[n * v..(n + 1) * v],
        )
    }
}
