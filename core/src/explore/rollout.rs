//! The planning rollout (docs/design.md, cycle steps 1, 4 and 8): the model simulated under μ — or under a
//! trial exploratory window — from the measured state, and the discretised objective
//!
//!   J = Σ_{k<H} ℓ(x_k, μ(x_k))·dt + m(x_H) + w_KL·D_KL(p ‖ q(v_1..v_H)) + w_b·Σ_{k=1..H} b(v_k)·dt,
//!
//! with v_k = Π[x_k; μ(x_k)] and x_{k+1} = Φ(x_k, u_k) one planning step: `substeps` steps of
//! the chosen integrator, u_k held.

use crate::cost::TaskCost;
use crate::explore::coverage::{ColumnHelper, Coverage};
use crate::explore::domain::SearchDomain;
use crate::integrate::{Integrator, IntegratorWorkspace};
use crate::linalg::{Matrix, Vector};
use crate::plant::{Bounds, Plant};
use crate::policy::EquilibriumPolicy;
use crate::small::{self, gemv_acc, gemv_acc2};

mod closed_loop;
mod free_steps;
mod limits;

use free_steps::free_steps_fused;
use limits::inside_list;
pub(crate) use limits::LimitBox;

pub(crate) use closed_loop::ClosedLoop;

/// Steps per part of a nominal rollout's fused free steps when a helper forms kernel columns of
/// its D_KL meanwhile ([`Coverage::feed_columns`]).
const COLUMN_FEED_STEPS: usize = 64;

/// One planning step of a linear model as the affine map x⁺ = Φ_x x + Φ_u u + φ₀ — exactly the
/// integrator's result (obtained by applying it to unit vectors), at a fraction of the cost.
pub(crate) struct LinearStep {
    pub phi_0: Vector,
    /// [Φ_x Φ_u] column-major (nx × (nx + nu)).
    phi_xu: Vec<f64>,
    nx: usize,
}

impl LinearStep {
    /// Φ_x, column-major nx×nx.
    pub fn phi_x(&self) -> &[f64] {
        &self.phi_xu[..self.nx * self.nx]
    }
    /// Φ_u, column-major nx×nu.
    pub fn phi_u(&self) -> &[f64] {
        &self.phi_xu[self.nx * self.nx..]
    }
    /// x⁺ = φ₀ + Φ_x x + Φ_u u into `next`: one pass over the columns of [Φ_x Φ_u].
    pub fn apply(&self, x: &Vector, u: &Vector, next: &mut Vector) {
        gemv_acc2(
            self.phi_0.as_slice(),
            (self.phi_x(), x.as_slice()),
            (self.phi_u(), u.as_slice()),
            next.as_mut_slice(),
        );
    }

    /// The map of `substeps` steps of `integrator` over dt.
    pub fn new(model: &dyn Plant, integrator: Integrator, dt: f64, substeps: usize) -> Self {
        let d = model.dims();
        let (nx, nu) = (d.nx, d.nu);
        let mut ws = IntegratorWorkspace::new(nx);
        let (zx, zu) = (Vector::zeros(nx), Vector::zeros(nu));
        let mut phi_0 = Vector::zeros(nx);
        integrator.step_n(model, &zx, &zu, dt, substeps, &mut ws, &mut phi_0);
        let mut col = Vector::zeros(nx);
        let mut phi_x = Matrix::zeros(nx, nx);
        for i in 0..nx {
            let mut e = zx.clone();
            e[i] = 1.0;
            integrator.step_n(model, &e, &zu, dt, substeps, &mut ws, &mut col);
            phi_x.set_column(i, &(&col - &phi_0));
        }
        let mut phi_u = Matrix::zeros(nx, nu);
        for i in 0..nu {
            let mut e = zu.clone();
            e[i] = 1.0;
            integrator.step_n(model, &zx, &e, dt, substeps, &mut ws, &mut col);
            phi_u.set_column(i, &(&col - &phi_0));
        }
        Self {
            phi_0,
            phi_xu: phi_x.iter().chain(phi_u.iter()).copied().collect(),
            nx,
        }
    }
}

/// The immutable problem: model, policy, cost, domain and the sizes.
pub(crate) struct Problem {
    pub model: Box<dyn Plant>,
    pub policy: Box<dyn EquilibriumPolicy>,
    pub cost: Box<dyn TaskCost>,
    pub domain: SearchDomain,
    pub bounds: Bounds,
    pub integrator: Integrator,
    /// Integrator steps per planning step (≥ 1), each dt/substeps long.
    pub substeps: usize,
    pub dt: f64,
    pub h: usize,
    pub nx: usize,
    pub nu: usize,
    pub barrier_weight: f64,
    /// (state index, lower, upper): a trial window whose predicted path leaves one of these
    /// boxes is refused (J = +∞). Empty: no limits. Set with [`Self::set_limits`], which keeps
    /// [`Self::limit_box`] in step.
    pub state_limits: Vec<(usize, f64, f64)>,
    /// The same limits per state component, for the fused loops' branch-free test.
    pub limit_box: LimitBox,
    /// (f_x, f_u) when the model's Jacobians are constant.
    pub constant_jacobians: Option<(Matrix, Matrix)>,
    /// The step as an affine map, for a linear model.
    pub linear_step: Option<LinearStep>,
    /// With a linear model and an affine μ ([`crate::policy::EquilibriumPolicy::affine`]), the
    /// adjoint and the rollout steps outside a window take their fused loops (identical bits;
    /// false only in tests, to compare).
    pub fused_linear: bool,
    /// With the fused loops, the closed loop's powers: the free steps as independent products
    /// while μ does not saturate (None: step by step, as [`Self::fused_linear`] alone).
    pub closed_loop: Option<ClosedLoop>,
}

impl Problem {
    /// One planning step x → `next` under constant u: `substeps` integrator steps of
    /// dt/substeps; per substep s its derivatives into `k[s]`, its RK4 stage states y₂, y₃, y₄
    /// into `stages[s]`, and for s ≥ 1 its start state into `starts[s − 1]` (the slices'
    /// lengths: substeps, substeps, substeps − 1).
    pub fn advance(
        &self,
        x: &Vector,
        u: &Vector,
        next: &mut Vector,
        k: &mut [[Vector; 4]],
        stages: &mut [[Vector; 3]],
        starts: &mut [Vector],
    ) {
        if let Some(ls) = &self.linear_step {
            ls.apply(x, u, next);
            return;
        }
        let n = self.substeps;
        // dt/1 is dt: one substep is the plain step, bit for bit.
        let h = self.dt / n as f64;
        for s in 0..n {
            let (done, rest) = starts.split_at_mut(s.min(n - 1));
            let y0 = if s == 0 { x } else { &done[s - 1] };
            let out = if s + 1 == n { &mut *next } else { &mut rest[0] };
            self.substep(y0, u, h, out, &mut k[s], &mut stages[s]);
        }
    }

    /// One integrator step of length h (see [`Self::advance`]).
    fn substep(
        &self,
        x: &Vector,
        u: &Vector,
        dt: f64,
        next: &mut Vector,
        k: &mut [Vector; 4],
        stages: &mut [Vector; 3],
    ) {
        let [k1, k2, k3, k4] = k;
        match self.integrator {
            Integrator::Rk4 => {
                let [y2, y3, y4] = stages;
                self.model.dynamics(x, u, k1);
                y2.copy_from(x);
                y2.axpy(0.5 * dt, k1, 1.0);
                self.model.dynamics(y2, u, k2);
                y3.copy_from(x);
                y3.axpy(0.5 * dt, k2, 1.0);
                self.model.dynamics(y3, u, k3);
                y4.copy_from(x);
                y4.axpy(dt, k3, 1.0);
                self.model.dynamics(y4, u, k4);
                next.copy_from(x);
                next.axpy(dt / 6.0, k1, 1.0);
                next.axpy(dt / 3.0, k2, 1.0);
                next.axpy(dt / 3.0, k3, 1.0);
                next.axpy(dt / 6.0, k4, 1.0);
            }
            _ => {
                self.model.dynamics(x, u, k1);
                next.copy_from(x);
                next.axpy(dt, k1, 1.0);
            }
        }
    }
}

/// Scratch of one planning step off the stored trajectory ([`Problem::advance`]'s per-substep
/// derivatives, stage and start states), for predictions that are not kept.
#[derive(Debug, Clone)]
pub(crate) struct StepScratch {
    pub k: Vec<[Vector; 4]>,
    pub stages: Vec<[Vector; 3]>,
    pub starts: Vec<Vector>,
}

impl StepScratch {
    pub fn new(p: &Problem) -> Self {
        let z = || Vector::zeros(p.nx);
        Self {
            k: vec![[z(), z(), z(), z()]; p.substeps],
            stages: vec![[z(), z(), z()]; p.substeps],
            starts: vec![z(); p.substeps - 1],
        }
    }
}

impl Problem {
    /// Whether x (length nx) is inside every state limit (false on NaN).
    #[inline(always)]
    pub fn inside_limits(&self, x: &[f64]) -> bool {
        inside_list(&self.state_limits, x)
    }

    /// Sets the state limits (indices < nx, lower < upper, checked by the caller) and their
    /// per-component box.
    pub fn set_limits(&mut self, limits: &[(usize, f64, f64)]) {
        self.state_limits = limits.to_vec();
        self.limit_box = LimitBox::new(self.nx, limits);
    }

    /// [`Self::advance`] into scratch that is not kept.
    pub fn advance_with(&self, x: &Vector, u: &Vector, next: &mut Vector, sc: &mut StepScratch) {
        self.advance(x, u, next, &mut sc.k, &mut sc.stages, &mut sc.starts);
    }
}

/// An exploratory window inside a rollout: steps [start, start + steps) apply
/// u = sat(μ(x) + δ) (or the held value sat(μ(x_start) + δ)).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TrialWindow<'a> {
    pub start: usize,
    pub steps: usize,
    pub delta: &'a Vector,
    pub hold: bool,
    /// β_max: a window step whose rate exceeds it ends the rollout at once with J = +∞ (the
    /// line search rejects such a window whatever its J, so the rest need not be simulated).
    pub beta_cap: Option<f64>,
    /// The trajectory's last simulation was a trial with the same start, δ, hold and β cap and
    /// a window at least as long (the λ line search backtracks): its steps up to the end of
    /// this window are this trial's too and are kept, not re-simulated, and so are the KL
    /// kernels of their points (bit for bit the same results).
    pub reuse: bool,
}

/// One line-search trial's result ([`Traj::outcome`]): J(λ), the model steps and KL time it
/// took, whether a state limit refused it, its β, and whether the calling thread ran it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TrialOutcome {
    pub j: f64,
    pub steps: usize,
    pub kl_ns: u64,
    pub hit_limit: bool,
    pub beta: f64,
    pub on_caller: bool,
}

/// One simulated trajectory and what the adjoint needs of it. Preallocated. A trial simulated
/// from a prefix ([`Traj::simulate`] with a window and the nominal trajectory) writes its
/// entries from the window's start on; those before it are left as they were.
pub(crate) struct Traj {
    /// x_0..x_H. A trial of the fused loops without a running cost ([`free_steps_lean`])
    /// keeps only x_H of its free steps (after the window): nothing reads the others.
    pub xs: Vec<Vector>,
    /// Applied u_0..u_{H−1}. A trial's lean free steps (after its window) do not write them,
    /// nor `mus` and `unsaturated` ([`free_steps_lean`]): nothing reads them there.
    pub us: Vec<Vector>,
    /// μ(x_0)..μ(x_H).
    pub mus: Vec<Vector>,
    /// Whether μ(x_k) is unsaturated on every axis, k = 0..H−1, as the fused free steps found it
    /// (not written by the generic loop); the adjoint reads it.
    pub unsaturated: Vec<bool>,
    /// v_1..v_H (index k − 1).
    pub vs: Vec<Vector>,
    /// RK4 stage states y₂, y₃, y₄ per substep (index k·substeps + s).
    pub stages: Vec<[Vector; 3]>,
    /// Stage derivatives k₁..k₄ = f(y₁, u), f(y₂, u), f(y₃, u), f(y₄, u) per substep (index
    /// k·substeps + s; k₁ only for Euler; unused for a linear model), which the adjoint's
    /// Jacobians reuse.
    pub kd: Vec<[Vector; 4]>,
    /// Start states y₁ of substeps s = 1..substeps−1 (index k·(substeps − 1) + s − 1; that of
    /// s = 0 is x_k). Empty with one substep.
    pub starts: Vec<Vector>,
    /// cum[k] = Σ_{k'<k} ℓ(x_k', μ(x_k'))·dt.
    cum: Vec<f64>,
    /// β: largest [V(Φ(x, u)) − V(Φ(x, μ))]/dt over the window steps (−∞ without a window).
    pub beta: f64,
    /// D_KL of the last evaluation.
    pub kl: f64,
    /// The last trial was refused because its predicted path left a state limit.
    pub hit_limit: bool,
    /// Wall time of the last evaluation's D_KL \[ns\] (0 without KL).
    pub kl_ns: u64,
    /// Model steps the last evaluation simulated (steps copied from `prefix` not counted).
    pub steps: usize,
    /// The rate [V(Φ(x, u)) − V(Φ(x, μ))]/dt of each window step of the last trial (index k).
    rates: Vec<f64>,
    /// The last trial's (start, steps), and the step at which it was refused (J = +∞), if it
    /// was: what a following trial with a shorter window can reuse.
    last_window: Option<(usize, usize)>,
    refused_at: Option<usize>,
    /// Whether that refusal was by a state limit (else by the β cap).
    refused_by_limit: bool,
    side: StepScratch,
    x_mu: Vector,
    du: Vector,
    /// The state the closed loop's free steps start from.
    x_from: Vector,
}

impl Traj {
    pub fn new(p: &Problem, d: usize) -> Self {
        let (nx, nu, h) = (p.nx, p.nu, p.h);
        let z = || Vector::zeros(nx);
        Self {
            xs: vec![z(); h + 1],
            us: vec![Vector::zeros(nu); h],
            mus: vec![Vector::zeros(nu); h + 1],
            unsaturated: vec![false; h],
            vs: vec![Vector::zeros(d); h],
            stages: vec![[z(), z(), z()]; h * p.substeps],
            kd: vec![[z(), z(), z(), z()]; h * p.substeps],
            starts: vec![z(); h * (p.substeps - 1)],
            cum: vec![0.0; h + 1],
            beta: f64::NEG_INFINITY,
            kl: 0.0,
            hit_limit: false,
            kl_ns: 0,
            steps: 0,
            rates: vec![f64::NEG_INFINITY; h],
            last_window: None,
            refused_at: None,
            refused_by_limit: false,
            side: StepScratch::new(p),
            x_mu: z(),
            du: Vector::zeros(nu),
            x_from: z(),
        }
    }

    /// Copies what a trial simulated from the prefix `nom` reads of it (see [`Self::simulate`]):
    /// the state and running cost at `start` and, with a barrier, the points before it. A
    /// trajectory holding only these serves as the prefix of trials on another thread.
    pub fn copy_prefix_from(&mut self, nom: &Traj, start: usize, barrier: bool) {
        self.xs[start].copy_from(&nom.xs[start]);
        self.cum[start] = nom.cum[start];
        if barrier {
            for k in 0..start.saturating_sub(1) {
                self.vs[k].copy_from(&nom.vs[k]);
            }
        }
    }

    /// Copies what the adjoint's Jacobians read of steps `from..to` of `nom` (x_k, u_k, and per
    /// substep its start state, RK4 stage states and stage derivatives; for the Euler forms
    /// only k₁): a trajectory holding only these serves Jacobians of those steps on another
    /// thread ([`crate::explore::adjoint::JacobianTable::fill`]).
    pub fn copy_steps_from(&mut self, nom: &Traj, p: &Problem, from: usize, to: usize) {
        let n = p.substeps;
        for k in from..to {
            self.xs[k].copy_from(&nom.xs[k]);
            self.us[k].copy_from(&nom.us[k]);
        }
        for i in from * n..to * n {
            if p.integrator == Integrator::Rk4 {
                for (a, b) in self.stages[i].iter_mut().zip(&nom.stages[i]) {
                    a.copy_from(b);
                }
                for (a, b) in self.kd[i].iter_mut().zip(&nom.kd[i]) {
                    a.copy_from(b);
                }
            } else {
                self.kd[i][0].copy_from(&nom.kd[i][0]);
            }
        }
        for i in from * (n - 1)..to * (n - 1) {
            self.starts[i].copy_from(&nom.starts[i]);
        }
    }

    /// Whether a trial with a window of `steps` steps from `start` is refused without being
    /// simulated, by the reuse of [`Self::simulate`]: the last trial had the same start and a
    /// window at least as long, and was refused inside this one's window (its steps up to the
    /// refusal are this trial's, so it is refused at the same step).
    pub fn refused_by_reuse(&self, start: usize, steps: usize) -> bool {
        self.last_window
            .is_some_and(|(s0, last)| s0 == start && steps <= last)
            && self.refused_at.is_some_and(|k| k < start + steps)
    }

    /// One λ line-search trial: simulates `window` from `x0` on the prefix `nom` (the nominal
    /// trajectory, or what [`Self::copy_prefix_from`] copied of it) and returns J(λ) and the
    /// trajectory's counters — on the calling thread and on a worker alike (`on_caller` true;
    /// a worker marks its own).
    pub fn run_trial(
        &mut self,
        p: &Problem,
        cov: &mut Coverage,
        kl_weight: f64,
        x0: &Vector,
        window: TrialWindow<'_>,
        nom: &Traj,
    ) -> TrialOutcome {
        let j = self.simulate(p, cov, kl_weight, x0, Some(window), Some(nom));
        TrialOutcome {
            j,
            steps: self.steps,
            kl_ns: self.kl_ns,
            hit_limit: self.hit_limit,
            beta: self.beta,
            on_caller: true,
        }
    }

    /// Simulates from `x0` and returns J (see the module docs); `kl_weight` = w_KL. With a window
    /// and `prefix` (the nominal trajectory from the same x0, whose KL is the cached one), the
    /// steps before the window are copied instead of re-simulated, and only the kernels of the
    /// changed points are evaluated.
    pub fn simulate(
        &mut self,
        p: &Problem,
        cov: &mut Coverage,
        kl_weight: f64,
        x0: &Vector,
        window: Option<TrialWindow<'_>>,
        prefix: Option<&Traj>,
    ) -> f64 {
        self.simulate_observed(p, cov, kl_weight, x0, window, prefix, &mut |_, _| {}, None)
    }

    /// [`Self::simulate`], calling `on_step(self, k + 1)` after each step k of the step-by-step
    /// loop (the steps of a linear model's fused loops are not reported): steps 0..=k are then
    /// final — the planner hands them to its workers' Jacobians as the rollout runs.
    #[allow(clippy::too_many_arguments)]
    pub fn simulate_observed(
        &mut self,
        p: &Problem,
        cov: &mut Coverage,
        kl_weight: f64,
        x0: &Vector,
        window: Option<TrialWindow<'_>>,
        prefix: Option<&Traj>,
        on_step: &mut dyn FnMut(&Traj, usize),
        helper: Option<&dyn ColumnHelper>,
    ) -> f64 {
        let dt = p.dt;
        self.beta = f64::NEG_INFINITY;
        self.hit_limit = false;
        self.kl_ns = 0;
        self.steps = 0;
        let outside = |x: &Vector| !p.inside_limits(x.as_slice());
        if window.is_some() && outside(x0) {
            self.hit_limit = true;
            self.kl = f64::NAN;
            self.last_window = None;
            return f64::INFINITY;
        }
        let lyap = p.policy.lyapunov();
        let zero_cost = p.cost.running_is_zero();
        let beta_cap = window.and_then(|w| w.beta_cap);
        let last_window = self.last_window.take();
        let refused_at = self.refused_at.take();
        self.last_window = window.map(|w| (w.start, w.steps));
        // Steps [0, first) and their KL kernels kept from the last trial (`reuse`).
        let mut kept = None;
        if let (Some(w), Some((start, steps))) = (window, last_window) {
            if w.reuse && start == w.start && w.steps <= steps {
                let end = w.start + w.steps;
                if let Some(k) = refused_at.filter(|&k| k < end) {
                    // Refused inside the shared steps: so is this trial, at the same step.
                    self.refused_at = Some(k);
                    // A limit is checked before the step's rate, the β cap after it.
                    let to = if self.refused_by_limit { k } else { k + 1 };
                    self.beta = self.rates[w.start..to.min(end)]
                        .iter()
                        .fold(f64::NEG_INFINITY, |b, &r| b.max(r));
                    self.hit_limit = self.refused_by_limit;
                    self.kl = f64::NAN;
                    return f64::INFINITY;
                }
                self.beta = self.rates[w.start..end]
                    .iter()
                    .fold(f64::NEG_INFINITY, |b, &r| b.max(r));
                kept = Some(end);
            }
        }
        let first = match (kept, window, prefix) {
            (Some(end), _, _) => end,
            (None, Some(w), Some(nom)) => {
                // What J reads of the steps before the window: the start state, the running cost
                // up to it and, for the barrier, the points v_1..v_start−1 (v_start is formed
                // again at the window's first step; the KL of the prefix is the cache's).
                self.xs[w.start].copy_from(&nom.xs[w.start]);
                self.cum[w.start] = nom.cum[w.start];
                if p.barrier_weight > 0.0 {
                    for k in 0..w.start.saturating_sub(1) {
                        self.vs[k].copy_from(&nom.vs[k]);
                    }
                }
                w.start
            }
            _ => {
                self.xs[0].copy_from(x0);
                self.cum[0] = 0.0;
                0
            }
        };
        // With a linear model under an affine μ the steps after the window (all of them without
        // one) run in a loop with nx fixed at compile time; the same arithmetic, identical bits.
        let fused = match (p.policy.affine(), &p.linear_step) {
            (Some(a), Some(ls)) if p.fused_linear => Some((a, ls)),
            _ => None,
        };
        let free_from = window.map_or(first, |w| (w.start + w.steps).max(first));
        let generic_end = if fused.is_some() { free_from } else { p.h };
        for k in first..generic_end {
            self.steps += 1;
            let (head, tail) = self.xs.split_at_mut(k + 1);
            let x = &head[k];
            let next = &mut tail[0];
            p.policy.control(x, &mut self.mus[k]);
            let u = &mut self.us[k];
            let mut in_window = false;
            match window {
                Some(w) if k >= w.start && k < w.start + w.steps => {
                    let from = if w.hold { w.start } else { k };
                    let (lo, hi) = (p.bounds.lower.as_slice(), p.bounds.upper.as_slice());
                    for (i, ui) in u.as_mut_slice().iter_mut().enumerate() {
                        *ui = (self.mus[from][i] + w.delta[i]).clamp(lo[i], hi[i]);
                    }
                    in_window = true;
                }
                _ => u.as_mut_slice().copy_from_slice(self.mus[k].as_slice()),
            }
            if k >= 1 {
                p.domain.project(x, &self.mus[k], &mut self.vs[k - 1]);
            }
            self.cum[k + 1] = if zero_cost {
                self.cum[k]
            } else {
                self.cum[k] + dt * p.cost.running(x, &self.mus[k])
            };
            let n = p.substeps;
            p.advance(
                x,
                u,
                next,
                &mut self.kd[k * n..(k + 1) * n],
                &mut self.stages[k * n..(k + 1) * n],
                &mut self.starts[k * (n - 1)..(k + 1) * (n - 1)],
            );
            if window.is_some() && outside(next) {
                self.hit_limit = true;
                self.refused_by_limit = true;
                self.refused_at = Some(k);
                self.kl = f64::NAN;
                return f64::INFINITY;
            }
            // β: the largest rate of the extra rise of V caused by u instead of μ over a window
            // step, [V(Φ(x, u)) − V(Φ(x, μ(x)))]/dt — the discrete form of the paper's
            // sup V_x h (u − μ) (Theorem 1), to which it tends as dt → 0. Summed over the window
            // it bounds V(x(t)) − V_μ(x(t)) by β·λ exactly for the model's own integrator.
            if in_window {
                self.rates[k] = f64::NEG_INFINITY;
                if let Some(v) = lyap {
                    match &p.linear_step {
                        // Linear: Φ(x, μ) = Φ(x, u) − Φ_u (u − μ).
                        Some(ls) => {
                            self.du.copy_from(&self.mus[k]);
                            self.du -= &*u;
                            self.x_mu.copy_from(next);
                            gemv_acc(ls.phi_u(), self.du.as_slice(), self.x_mu.as_mut_slice());
                        }
                        None => p.advance_with(x, &self.mus[k], &mut self.x_mu, &mut self.side),
                    }
                    let rate = v.difference(next, &self.x_mu) / dt;
                    self.rates[k] = rate;
                    self.beta = self.beta.max(rate);
                    if beta_cap.is_some_and(|cap| rate > cap) {
                        self.refused_by_limit = false;
                        self.refused_at = Some(k);
                        self.kl = f64::NAN;
                        return f64::INFINITY;
                    }
                }
            }
            on_step(self, k + 1);
        }
        if let Some((a, ls)) = fused {
            let limits = window.is_some();
            let cl = p.closed_loop.as_ref();
            // With a helper for the D_KL's kernel columns (a nominal rollout, whose x_k are all
            // stored), the steps in parts, so that it starts on the points simulated so far.
            let feed = helper.filter(|_| kl_weight > 0.0 && cl.is_none() && !limits);
            let part = if feed.is_some() {
                cov.begin_feed();
                COLUMN_FEED_STEPS
            } else {
                p.h
            };
            let mut from = free_from;
            while from < p.h {
                let to = (from + part).min(p.h);
                let range = (from, to);
                let refused = small::dispatch_len!(
                    p.nx,
                    free_steps_fused,
                    (self, p, a, ls, cl, range, limits, zero_cost)
                );
                if let Some(k) = refused {
                    self.hit_limit = true;
                    self.refused_by_limit = true;
                    self.refused_at = Some(k);
                    self.kl = f64::NAN;
                    return f64::INFINITY;
                }
                if let Some(h) = feed {
                    // v_k is formed at step k + 1: v_0..v_{to−2} are final.
                    cov.feed_columns(&self.vs, to - 1, h);
                }
                from = to;
            }
        }
        let h = p.h;
        p.policy.control(&self.xs[h], &mut self.mus[h]);
        p.domain
            .project(&self.xs[h], &self.mus[h], &mut self.vs[h - 1]);
        let mut j = self.cum[h] + p.cost.terminal(&self.xs[h]);
        if p.barrier_weight > 0.0 {
            for v in &self.vs {
                j += p.barrier_weight * dt * p.domain.barrier(v, 0.0, None);
            }
        }
        let t_kl = std::time::Instant::now();
        self.kl = match (kl_weight > 0.0, window, prefix) {
            (false, _, _) => 0.0,
            // Points v_1..v_start are the nominal ones whose kernels the cache holds.
            (true, Some(w), Some(_)) => cov.kl_from(&self.vs, w.start, kept.unwrap_or(w.start)),
            (true, _, _) => cov.kl_shared(&self.vs, helper),
        };
        self.kl_ns = t_kl.elapsed().as_nanos() as u64;
        j + kl_weight * self.kl
    }
}
