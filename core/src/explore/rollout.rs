//! The planning rollout (DESIGN.md steps 1, 4 and 8): the model simulated under μ — or under a
//! trial exploratory window — from the measured state, and the discretised objective
//!
//!   J = Σ_{k<H} ℓ(x_k, μ(x_k))·dt + m(x_H) + w_KL·D_KL(p ‖ q(v_1..v_H)) + w_b·Σ_{k=1..H} b(v_k)·dt,
//!
//! with v_k = Π[x_k; μ(x_k)] and x_{k+1} = Φ(x_k, u_k) one step of the chosen integrator.

use crate::cost::TaskCost;
use crate::explore::coverage::Coverage;
use crate::explore::domain::SearchDomain;
use crate::integrate::{Integrator, IntegratorWorkspace};
use crate::linalg::{Matrix, Vector};
use crate::plant::{Bounds, Plant};
use crate::policy::EquilibriumPolicy;

/// The immutable problem: model, policy, cost, domain and the sizes.
pub(crate) struct Problem {
    pub model: Box<dyn Plant>,
    pub policy: Box<dyn EquilibriumPolicy>,
    pub cost: Box<dyn TaskCost>,
    pub domain: SearchDomain,
    pub bounds: Bounds,
    pub integrator: Integrator,
    pub dt: f64,
    pub h: usize,
    pub nx: usize,
    pub nu: usize,
    pub barrier_weight: f64,
    /// (f_x, f_u) when the model's Jacobians are constant.
    pub constant_jacobians: Option<(Matrix, Matrix)>,
}

/// An exploratory window inside a rollout: steps [start, start + steps) apply
/// u = sat(μ(x) + δ) (or the held value sat(μ(x_start) + δ)).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TrialWindow<'a> {
    pub start: usize,
    pub steps: usize,
    pub delta: &'a Vector,
    pub hold: bool,
}

/// One simulated trajectory and what the adjoint needs of it. Preallocated.
pub(crate) struct Traj {
    /// x_0..x_H.
    pub xs: Vec<Vector>,
    /// Applied u_0..u_{H−1}.
    pub us: Vec<Vector>,
    /// μ(x_0)..μ(x_H).
    pub mus: Vec<Vector>,
    /// v_1..v_H (index k − 1).
    pub vs: Vec<Vector>,
    /// RK4 stage states y₂, y₃, y₄ per step.
    pub stages: Vec<[Vector; 3]>,
    /// Stage derivatives k₁..k₄ scratch.
    k: [Vector; 4],
    /// β: largest [V(Φ(x, u)) − V(Φ(x, μ))]/dt over the window steps (−∞ without a window).
    pub beta: f64,
    /// D_KL of the last evaluation.
    pub kl: f64,
    ws: IntegratorWorkspace,
    x_mu: Vector,
}

impl Traj {
    pub fn new(p: &Problem, d: usize) -> Self {
        let (nx, nu, h) = (p.nx, p.nu, p.h);
        Self {
            xs: vec![Vector::zeros(nx); h + 1],
            us: vec![Vector::zeros(nu); h],
            mus: vec![Vector::zeros(nu); h + 1],
            vs: vec![Vector::zeros(d); h],
            stages: vec![[Vector::zeros(nx), Vector::zeros(nx), Vector::zeros(nx)]; h],
            k: [
                Vector::zeros(nx),
                Vector::zeros(nx),
                Vector::zeros(nx),
                Vector::zeros(nx),
            ],
            beta: f64::NEG_INFINITY,
            kl: 0.0,
            ws: IntegratorWorkspace::new(nx),
            x_mu: Vector::zeros(nx),
        }
    }

    /// Simulates from `x0` and returns J (see the module docs); `kl_weight` = w_KL.
    pub fn simulate(
        &mut self,
        p: &Problem,
        cov: &mut Coverage,
        kl_weight: f64,
        x0: &Vector,
        window: Option<TrialWindow<'_>>,
    ) -> f64 {
        let dt = p.dt;
        self.xs[0].copy_from(x0);
        self.beta = f64::NEG_INFINITY;
        let lyap = p.policy.lyapunov();
        let mut j = 0.0;
        for k in 0..p.h {
            let (head, tail) = self.xs.split_at_mut(k + 1);
            let x = &head[k];
            let next = &mut tail[0];
            p.policy.control(x, &mut self.mus[k]);
            let u = &mut self.us[k];
            u.copy_from(&self.mus[k]);
            let mut in_window = false;
            if let Some(w) = window {
                if k >= w.start && k < w.start + w.steps {
                    if w.hold {
                        u.copy_from(&self.mus[w.start]);
                    }
                    *u += w.delta;
                    p.bounds.clamp(u);
                    in_window = true;
                }
            }
            if k >= 1 {
                p.domain.project(x, &self.mus[k], &mut self.vs[k - 1]);
            }
            j += dt * p.cost.running(x, &self.mus[k]);
            match p.integrator {
                Integrator::Rk4 => {
                    let [k1, k2, k3, k4] = &mut self.k;
                    let [y2, y3, y4] = &mut self.stages[k];
                    p.model.dynamics(x, u, k1);
                    y2.copy_from(x);
                    y2.axpy(0.5 * dt, k1, 1.0);
                    p.model.dynamics(y2, u, k2);
                    y3.copy_from(x);
                    y3.axpy(0.5 * dt, k2, 1.0);
                    p.model.dynamics(y3, u, k3);
                    y4.copy_from(x);
                    y4.axpy(dt, k3, 1.0);
                    p.model.dynamics(y4, u, k4);
                    next.copy_from(x);
                    next.axpy(dt / 6.0, k1, 1.0);
                    next.axpy(dt / 3.0, k2, 1.0);
                    next.axpy(dt / 3.0, k3, 1.0);
                    next.axpy(dt / 6.0, k4, 1.0);
                }
                _ => {
                    let k1 = &mut self.k[0];
                    p.model.dynamics(x, u, k1);
                    next.copy_from(x);
                    next.axpy(dt, k1, 1.0);
                }
            }
            // β: the largest rate of the extra rise of V caused by u instead of μ over a window
            // step, [V(Φ(x, u)) − V(Φ(x, μ(x)))]/dt — the discrete form of the paper's
            // sup V_x h (u − μ) (Theorem 1), to which it tends as dt → 0. Summed over the window
            // it bounds V(x(t)) − V_μ(x(t)) by β·λ exactly for the model's own integrator.
            if in_window {
                if let Some(v) = lyap {
                    p.integrator.step(
                        p.model.as_ref(),
                        x,
                        &self.mus[k],
                        dt,
                        &mut self.ws,
                        &mut self.x_mu,
                    );
                    let rate = (v.value(next) - v.value(&self.x_mu)) / dt;
                    self.beta = self.beta.max(rate);
                }
            }
        }
        let h = p.h;
        p.policy.control(&self.xs[h], &mut self.mus[h]);
        p.domain
            .project(&self.xs[h], &self.mus[h], &mut self.vs[h - 1]);
        j += p.cost.terminal(&self.xs[h]);
        if p.barrier_weight > 0.0 {
            for v in &self.vs {
                j += p.barrier_weight * dt * p.domain.barrier(v, 0.0, None);
            }
        }
        self.kl = if kl_weight > 0.0 {
            cov.kl(&self.vs, None)
        } else {
            0.0
        };
        j + kl_weight * self.kl
    }
}
