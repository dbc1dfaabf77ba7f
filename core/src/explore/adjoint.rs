//! The discrete adjoint of the rollout (docs/design.md, cycle step 5): ρ_k = dJ/dx_k for the J that
//! [`super::rollout::Traj::simulate`] evaluates, exactly (reverse mode through the integrator
//! step with u_k = μ(x_k), i.e. the closed-loop Jacobian f_x + f_u μ_x at every RK4 stage).
//!
//!   ρ_H = m_x(x_H) + (Π_x + Π_u μ_x)ᵀ g_H,
//!   ρ_k = Φ_xᵀρ_{k+1} + dt·ℓ_x + μ_xᵀ(Φ_uᵀρ_{k+1} + dt·ℓ_u) + (Π_x + Π_u μ_x)ᵀ g_k,
//!
//! with g_k = w_KL ∂D/∂v_k + w_b dt ∂b/∂v_k (k ≥ 1). It also returns h(x_k)ᵀρ_{k+1}, from which
//! μ⋆ and the mode insertion gradient follow.

use std::sync::Arc;

use crate::explore::coverage::Coverage;
use crate::explore::domain::Component;
use crate::explore::rollout::{LinearStep, Problem, Traj};
use crate::explore::trial_worker::TrialWorker;
use crate::integrate::Integrator;
use crate::linalg::{Matrix, Vector};
use crate::policy::AffinePolicy;
use crate::small;

/// The model Jacobians the backward pass evaluates per planning step: four per substep for
/// RK4 (one per stage), one for the Euler forms; none for a linear step or constant Jacobians.
pub(crate) fn jacobians_per_step(p: &Problem) -> usize {
    if p.linear_step.is_some() || p.constant_jacobians.is_some() {
        return 0;
    }
    p.substeps * jacobians_per_substep(p)
}

fn jacobians_per_substep(p: &Problem) -> usize {
    match p.integrator {
        Integrator::Rk4 => 4,
        _ => 1,
    }
}

/// The point (y, ẋ = f(y, u_k)) of the backward pass's Jacobian `e` of step `k`, e = s·m + i
/// for substep s and stage i (m = 4 stages for RK4, i indexing k₁..k₄; m = 1 otherwise).
fn jacobian_point<'a>(p: &Problem, t: &'a Traj, k: usize, e: usize) -> (&'a Vector, &'a Vector) {
    let (n, m) = (p.substeps, jacobians_per_substep(p));
    let (s, i) = (e / m, e % m);
    let j = k * n + s;
    let y = match i {
        0 if s == 0 => &t.xs[k],
        0 => &t.starts[k * (n - 1) + s - 1],
        _ => &t.stages[j][i - 1],
    };
    (y, &t.kd[j][i])
}

/// The backward pass's Jacobian `e` of step `k` of `t` ([`jacobian_point`]) into `fx`, `fu` —
/// on the calling thread and in a worker's table alike.
fn eval_jacobian(p: &Problem, t: &Traj, k: usize, e: usize, fx: &mut Matrix, fu: &mut Matrix) {
    let (y, xdot) = jacobian_point(p, t, k, e);
    p.model.jacobians_with_derivative(y, &t.us[k], xdot, fx, fu);
}

/// f_x, f_u of the backward pass for a worker thread to compute ([`jacobians_per_step`] per
/// step, in the order of [`jacobian_point`], indexed by step): a worker fills chunks of it
/// ([`Self::fill`]) while the calling thread runs the rollout and the backward pass. Each is a
/// pure function of its point, so the table holds the bits the backward pass would have
/// computed itself.
pub(crate) struct JacobianTable {
    /// The steps of the posted chunk.
    pub from: usize,
    pub to: usize,
    per_step: usize,
    fx: Vec<Matrix>,
    fu: Vec<Matrix>,
}

impl JacobianTable {
    /// An empty table for `p`'s sizes (allocated on its first use).
    pub fn new(p: &Problem) -> Self {
        Self {
            from: 0,
            to: 0,
            per_step: jacobians_per_step(p),
            fx: Vec::new(),
            fu: Vec::new(),
        }
    }

    /// Fills the table's steps `from..to` from `t` (allocating all H steps on the first use).
    pub fn fill(&mut self, p: &Problem, t: &Traj, from: usize, to: usize) {
        while self.fx.len() < p.h * self.per_step {
            self.fx.push(Matrix::zeros(p.nx, p.nx));
            self.fu.push(Matrix::zeros(p.nx, p.nu));
        }
        for k in from..to {
            for e in 0..self.per_step {
                let i = k * self.per_step + e;
                eval_jacobian(p, t, k, e, &mut self.fx[i], &mut self.fu[i]);
            }
        }
    }

    fn get(&self, k: usize, e: usize) -> (&Matrix, &Matrix) {
        let i = k * self.per_step + e;
        (&self.fx[i], &self.fu[i])
    }
}

/// Hands the adjoint's Jacobians to the worker threads in chunks of consecutive steps, from
/// step 0 up: while the nominal rollout runs (each chunk once its steps are simulated) and then
/// while the backward pass comes down from step H − 1 computing its own, until the two fronts
/// meet. A chunk goes to a worker that is free, so a slow or absent worker only leaves more to
/// the calling thread.
pub(crate) struct JacobianFeed {
    /// Steps per chunk: about H/32 (one step when a step's Jacobians are dear, as with contact
    /// substeps at a short horizon).
    chunk: usize,
    /// The steps below it are posted.
    front: usize,
    /// The posted chunks (from, to, worker), in the order of their steps.
    chunks: Vec<(usize, usize, usize)>,
    /// Per worker, its last posted chunk (an index into `chunks`).
    last: Vec<Option<usize>>,
    /// This cycle feeds the workers (the model's Jacobians vary and there are workers).
    on: bool,
    patient: bool,
}

impl JacobianFeed {
    pub fn new(p: &Problem) -> Self {
        Self {
            chunk: p.h.div_ceil(32).max(1),
            front: 0,
            chunks: Vec::with_capacity(p.h + 1),
            last: Vec::new(),
            on: false,
            patient: false,
        }
    }

    /// A new cycle over a nominal trajectory with `n_workers` workers; `patient` (tests): each
    /// offer waits for the workers in turn and posts every chunk it may, so that all steps
    /// reached before the backward pass go to the workers whatever their timing.
    pub fn begin(&mut self, p: &Problem, n_workers: usize, patient: bool) {
        self.front = 0;
        self.chunks.clear();
        self.last.clear();
        self.last.resize(n_workers, None);
        self.on = n_workers > 0 && jacobians_per_step(p) > 0;
        self.patient = patient;
    }

    /// Whether this cycle feeds the workers (set by [`Self::begin`]).
    pub fn is_on(&self) -> bool {
        self.on
    }

    /// Posts the next chunks of `t` that end at or below step `limit` (steps < limit are final
    /// in `t`): one to each free worker, or (`patient`) all of them, the workers in turn. A
    /// chunk is up to `most` chunk lengths of the steps available: fewer hand-offs while the
    /// rollout runs ahead of the workers, one length where the backward pass comes down to
    /// meet them (so that it never waits long for a worker's last chunk).
    pub fn offer(
        &mut self,
        p: &Arc<Problem>,
        t: &Traj,
        limit: usize,
        most: usize,
        workers: &[TrialWorker],
    ) {
        if !self.on {
            return;
        }
        let mut w = self.chunks.len() % workers.len();
        let mut tried = 0;
        while tried < workers.len() || self.patient {
            let mut to = (self.front + most * self.chunk).min(p.h);
            if to > limit {
                // The largest whole number of chunk lengths that is available.
                to = self.front + limit.saturating_sub(self.front) / self.chunk * self.chunk;
            }
            // Patient (tests): whole chunks only, so that chunks of several lengths are posted.
            if to == self.front || (self.patient && to < self.front + most * self.chunk && to < p.h)
            {
                return;
            }
            let worker = &workers[w];
            if self.patient && !worker.wait_free() {
                // This worker has ended: the others, or the caller, take the rest.
                self.patient = false;
                continue;
            }
            if worker.free() && worker.post_jacobians(p, t, self.front, to) {
                self.last[w] = Some(self.chunks.len());
                self.chunks.push((self.front, to, w));
                self.front = to;
            }
            tried += 1;
            w = (w + 1) % workers.len();
        }
    }
}

/// Scratch of the backward pass; preallocated.
pub(crate) struct Adjoint {
    /// ρ_0..ρ_H.
    pub rho: Vec<Vector>,
    /// h(x_k)ᵀρ_{k+1}, k = 0..H−1 (length nu each).
    pub g: Vec<Vector>,
    /// ∂/∂v_k of the KL and barrier terms (index k − 1).
    gv: Vec<Vector>,
    fx: Matrix,
    fu: Matrix,
    mu_x: Matrix,
    kb: [Vector; 4],
    ybar: Vector,
    xbar: Vector,
    ubar: Vector,
    lx: Vector,
    lu: Vector,
    /// Wall time of the last run's KL gradient \[ns\].
    pub kl_ns: u64,
    /// Planning steps of the last run whose Jacobians a worker thread computed.
    pub worker_steps: usize,
    /// The chunks of Jacobians given to the workers this cycle.
    pub feed: JacobianFeed,
    /// For a linear step with nx + 2nu ≤ [`small::LANES`]: the columns of Φ_x, f_u and Φ_u
    /// side by side, one row per state ([`small::Lanes`]), so that every product with
    /// ρ_{k+1} of a backward step is one lane-parallel pass; empty otherwise.
    lanes: small::Lanes,
}

impl Adjoint {
    pub fn new(p: &Problem, d: usize) -> Self {
        let (nx, nu, h) = (p.nx, p.nu, p.h);
        let (fx, fu) = match &p.constant_jacobians {
            Some((a, b)) => (a.clone(), b.clone()),
            None => (Matrix::zeros(nx, nx), Matrix::zeros(nx, nu)),
        };
        Self {
            rho: vec![Vector::zeros(nx); h + 1],
            g: vec![Vector::zeros(nu); h],
            gv: vec![Vector::zeros(d); h],
            fx,
            fu,
            mu_x: Matrix::zeros(nu, nx),
            kb: [
                Vector::zeros(nx),
                Vector::zeros(nx),
                Vector::zeros(nx),
                Vector::zeros(nx),
            ],
            ybar: Vector::zeros(nx),
            xbar: Vector::zeros(nx),
            ubar: Vector::zeros(nu),
            lx: Vector::zeros(nx),
            lu: Vector::zeros(nu),
            kl_ns: 0,
            worker_steps: 0,
            feed: JacobianFeed::new(p),
            lanes: match (&p.linear_step, &p.constant_jacobians) {
                (Some(ls), Some((_, b))) => {
                    small::Lanes::of_columns(nx, &[ls.phi_x(), b.as_slice(), ls.phi_u()])
                }
                _ => small::Lanes::default(),
            },
        }
    }

    /// f_x, f_u of the backward pass's Jacobian `e` of step `k` ([`jacobian_point`]) into `fx`,
    /// `fu`: from a worker's table when it holds step k, else computed here (already there for
    /// a constant-Jacobian model).
    fn jac(&mut self, p: &Problem, tab: Option<&JacobianTable>, t: &Traj, k: usize, e: usize) {
        if p.constant_jacobians.is_some() {
            return;
        }
        match tab {
            Some(tab) => {
                let (fx, fu) = tab.get(k, e);
                self.fx.copy_from(fx);
                self.fu.copy_from(fu);
            }
            None => eval_jacobian(p, t, k, e, &mut self.fx, &mut self.fu),
        }
    }

    /// Adds (Π_x + Π_u μ_x(x))ᵀ g_k into `out`.
    fn add_domain_pullback(&mut self, p: &Problem, k: usize, x: &Vector, out_x: &mut Vector) {
        self.ubar.fill(0.0);
        let (gv, ubar) = (&self.gv[k - 1], &mut self.ubar);
        p.domain
            .add_project_transpose(gv.as_slice(), out_x.as_mut_slice(), ubar.as_mut_slice());
        p.policy
            .add_jacobian_transpose_product(x, &self.ubar, &mut self.mu_x, out_x);
    }

    /// Backward pass over the nominal trajectory `t` (simulated without a window, so u_k = μ(x_k)).
    /// Also fills the KL gradient (evaluates the KL once more with gradient). Returns ρ_0's
    /// finiteness (false if any ρ or g became NaN/∞).
    ///
    /// With `workers` and a model whose Jacobians vary, the workers compute the Jacobians of
    /// the lower steps ([`JacobianFeed`], begun before the rollout of `t`) while this thread
    /// runs the backward pass from the top down, reading a worker's table when it reaches its
    /// chunk (the same bits: a Jacobian depends only on its point). A chunk a worker has not
    /// started is taken back and computed here (`patient`: waited for; tests). Without
    /// workers every Jacobian is computed here.
    pub fn run(
        &mut self,
        p: &Arc<Problem>,
        cov: &mut Coverage,
        kl_weight: f64,
        t: &Traj,
        workers: &[TrialWorker],
        patient: bool,
    ) -> bool {
        let (h, dt) = (p.h, p.dt);
        if workers.is_empty() {
            self.feed.begin(p, 0, false);
        }
        self.feed.offer(p, t, h, 1, workers);
        self.worker_steps = 0;
        let t_kl = std::time::Instant::now();
        if kl_weight > 0.0 {
            // The KL kernels of `t` are the coverage cache (t is the last full evaluation); it
            // writes every g_k, scaled as it forms them.
            cov.gradient_scaled(&t.vs, &mut self.gv, kl_weight);
        } else {
            for g in &mut self.gv {
                g.fill(0.0);
            }
        }
        self.kl_ns = t_kl.elapsed().as_nanos() as u64;
        if p.barrier_weight > 0.0 {
            for k in 0..h {
                p.domain
                    .barrier(&t.vs[k], p.barrier_weight * dt, Some(&mut self.gv[k]));
            }
        }
        // ρ_H = m_x + pullback of g_H.
        let mut rho_h = std::mem::take(&mut self.rho[h]);
        p.cost.terminal_gradient(&t.xs[h], &mut rho_h);
        self.add_domain_pullback(p, h, &t.xs[h], &mut rho_h);
        self.rho[h] = rho_h;
        let mut ok = self.rho[h].iter().all(|v| v.is_finite());
        // ℓ ≡ 0: its gradient would add exact zeros.
        let zero_cost = p.cost.running_is_zero();
        if let (Some(ls), Some(a), true) = (&p.linear_step, p.policy.affine(), p.fused_linear) {
            return small::dispatch_len!(p.nx, run_linear, (self, p, ls, a, t, zero_cost)) && ok;
        }

        // The posted chunk step k is in (an index into the feed's chunks), and the table of
        // its worker once it is known to be done.
        let mut chunk: Option<usize> = None;
        let mut done = None;
        for k in (0..h).rev() {
            if k >= self.feed.front {
                self.feed.offer(p, t, k, 1, workers);
            }
            if k < self.feed.front {
                // Below the upward front: no chunk is posted any more. Entering a chunk, wait
                // for it if it is its worker's last (a worker's earlier chunks were done when it
                // took the next).
                let c = chunk.map_or(self.feed.chunks.len() - 1, |c| {
                    if k < self.feed.chunks[c].0 {
                        c - 1
                    } else {
                        c
                    }
                });
                if chunk != Some(c) {
                    chunk = Some(c);
                    done = None;
                    let (from, to, w) = self.feed.chunks[c];
                    let ready = self.feed.last[w] != Some(c) || workers[w].finish(patient);
                    if ready {
                        done = Some(workers[w].jacobian_table());
                        self.worker_steps += to - from;
                    }
                }
            }
            let tab = done.as_deref();
            let x = &t.xs[k];
            // Reverse mode through one integrator step with w = ρ_{k+1}.
            let w = std::mem::take(&mut self.rho[k + 1]);
            if let Some(ls) = &p.linear_step {
                small::gemv_tr(ls.phi_x(), w.as_slice(), self.xbar.as_mut_slice());
                small::gemv_tr(ls.phi_u(), w.as_slice(), self.ubar.as_mut_slice());
            } else {
                self.xbar.copy_from(&w);
                self.ubar.fill(0.0);
            }
            // The planning step's substeps in reverse, s = n−1..0, each of length dt/n (n = 1:
            // the plain step, the same operations as before substeps existed). On entry to
            // substep s, x̄ is the adjoint w_s of its end state; ū accumulates over all of them.
            let n = p.substeps;
            let hs = dt / n as f64;
            let substeps = if p.linear_step.is_some() { 0 } else { n };
            for s in (0..substeps).rev() {
                // The stage points y₁..y₄ of substep s are read by `jac` (`jacobian_point`).
                match p.integrator {
                    Integrator::Rk4 => {
                        for (kb, c) in
                            self.kb
                                .iter_mut()
                                .zip([hs / 6.0, hs / 3.0, hs / 3.0, hs / 6.0])
                        {
                            kb.copy_from(&self.xbar);
                            *kb *= c;
                        }
                        // Stage i at y_i: ȳ = f_xᵀ k̄_i, ū += f_uᵀ k̄_i, x̄ += ȳ, k̄_{i−1} += c ȳ.
                        for (stage, c) in [(3usize, hs), (2, 0.5 * hs), (1, 0.5 * hs)] {
                            // f(y_{stage+1}, u) = k_{stage+1}.
                            self.jac(p, tab, t, k, 4 * s + stage);
                            self.ybar.gemv_tr(1.0, &self.fx, &self.kb[stage], 0.0);
                            self.ubar.gemv_tr(1.0, &self.fu, &self.kb[stage], 1.0);
                            self.xbar += &self.ybar;
                            self.kb[stage - 1].axpy(c, &self.ybar, 1.0);
                        }
                        // Stage 1 at (y₁, u); at s = 0 (y₁ = x) its f_u is h(x) for g_k below.
                        self.jac(p, tab, t, k, 4 * s);
                        self.xbar.gemv_tr(1.0, &self.fx, &self.kb[0], 1.0);
                        self.ubar.gemv_tr(1.0, &self.fu, &self.kb[0], 1.0);
                    }
                    _ => {
                        self.jac(p, tab, t, k, s);
                        // x̄ = w_s + hs·f_xᵀw_s, ū += hs·f_uᵀw_s (w_s = ρ_{k+1} at s = n−1).
                        self.ybar.copy_from(&self.xbar);
                        self.xbar.gemv_tr(hs, &self.fx, &self.ybar, 1.0);
                        let beta = if s + 1 == n { 0.0 } else { 1.0 };
                        self.ubar.gemv_tr(hs, &self.fu, &self.ybar, beta);
                    }
                }
            }
            // g_k = h(x_k)ᵀ ρ_{k+1} (f_u at stage 1 is h(x_k) for a control-affine model).
            small::gemv_tr(self.fu.as_slice(), w.as_slice(), self.g[k].as_mut_slice());
            self.rho[k + 1] = w;
            // Direct terms at x_k, with u_k = μ(x_k).
            let mut rho_k = std::mem::take(&mut self.rho[k]);
            rho_k.copy_from(&self.xbar);
            if !zero_cost {
                p.cost
                    .running_gradient(x, &t.mus[k], &mut self.lx, &mut self.lu);
                small::axpy(dt, self.lx.as_slice(), rho_k.as_mut_slice());
                small::axpy(dt, self.lu.as_slice(), self.ubar.as_mut_slice());
            }
            // ρ_k = x̄ + Π_xᵀg_k + μ_xᵀ(ū + Π_uᵀg_k): the pullback of g_k joins ū, so one
            // product with μ_xᵀ serves both.
            if k >= 1 {
                p.domain.add_project_transpose(
                    self.gv[k - 1].as_slice(),
                    rho_k.as_mut_slice(),
                    self.ubar.as_mut_slice(),
                );
            }
            p.policy
                .add_jacobian_transpose_product(x, &self.ubar, &mut self.mu_x, &mut rho_k);
            ok &= rho_k.iter().all(|v| v.is_finite()) && self.g[k].iter().all(|v| v.is_finite());
            self.rho[k] = rho_k;
        }
        ok
    }
}

/// The backward pass of [`Adjoint::run`] for a linear model under an affine μ, nx = N fixed at
/// compile time (0: run time): the same arithmetic in the same order (identical bits), on
/// slices and without the roles' dynamic calls.
/// ρ_k = Φ_xᵀρ_{k+1} + dt·ℓ_x + Π_xᵀg_k + μ_xᵀ(Φ_uᵀρ_{k+1} + dt·ℓ_u + Π_uᵀg_k), g_k = f_uᵀρ_{k+1}.
fn run_linear<const N: usize>(
    adj: &mut Adjoint,
    p: &Problem,
    ls: &LinearStep,
    a: &AffinePolicy,
    t: &Traj,
    zero_cost: bool,
) -> bool {
    let closed = p.closed_loop.as_ref().map(|cl| cl.a());
    if N > 0 && zero_cost {
        return run_linear_lean::<N>(adj, p, ls, a, t, closed);
    }
    let dt = p.dt;
    let fu = adj.fu.as_slice();
    let mut ok = true;
    for k in (0..p.h).rev() {
        let (head, tail) = adj.rho.split_at_mut(k + 1);
        let (w, rho_k) = (tail[0].as_slice(), head[k].as_mut_slice());
        let ubar = adj.ubar.as_mut_slice();
        match closed {
            // μ unsaturated at x_k: Φ_xᵀw + μ_xᵀΦ_uᵀw = Aᵀw with A = Φ_x − Φ_u K, one
            // product on the chain from ρ_{k+1} to ρ_k instead of two in sequence.
            Some(a_cl) if t.unsaturated[k] => {
                small::gemv_tr_fixed::<N>(a_cl, w, rho_k);
                ubar.fill(0.0);
            }
            _ => {
                small::gemv_tr_fixed::<N>(ls.phi_x(), w, rho_k);
                small::gemv_tr_fixed::<N>(ls.phi_u(), w, ubar);
            }
        }
        let g = adj.g[k].as_mut_slice();
        small::gemv_tr_fixed::<N>(fu, w, g);
        if !zero_cost {
            p.cost
                .running_gradient(&t.xs[k], &t.mus[k], &mut adj.lx, &mut adj.lu);
            small::axpy_fixed::<N>(dt, adj.lx.as_slice(), rho_k);
            small::axpy(dt, adj.lu.as_slice(), ubar);
        }
        if k >= 1 {
            p.domain
                .add_project_transpose(adj.gv[k - 1].as_slice(), rho_k, ubar);
        }
        a.add_jacobian_transpose_product_fixed::<N>(t.xs[k].as_slice(), ubar, rho_k);
        ok &= rho_k.iter().chain(g.iter()).all(|v| v.is_finite());
    }
    ok
}

/// [`run_linear`] for N > 0 without a running cost, ρ_{k+1} carried in registers from one step
/// to the next (the same arithmetic in the same order, identical bits).
#[inline(always)]
fn run_linear_lean<const N: usize>(
    adj: &mut Adjoint,
    p: &Problem,
    ls: &LinearStep,
    a: &AffinePolicy,
    t: &Traj,
    closed: Option<&[f64]>,
) -> bool {
    if closed.is_none() && p.nu <= small::MAX_FIXED {
        return run_linear_registers::<N>(adj, p, ls, a, t);
    }
    let fu = adj.fu.as_slice();
    let mut w: [f64; N] = adj.rho[p.h].as_slice().try_into().expect("length N");
    let mut ok = true;
    for k in (0..p.h).rev() {
        let mut rho = [0.0; N];
        let ubar = adj.ubar.as_mut_slice();
        match closed {
            Some(a_cl) if t.unsaturated[k] => {
                small::gemv_tr_fixed::<N>(a_cl, &w, &mut rho);
                ubar.fill(0.0);
            }
            _ => {
                small::gemv_tr_fixed::<N>(ls.phi_x(), &w, &mut rho);
                small::gemv_tr_fixed::<N>(ls.phi_u(), &w, ubar);
            }
        }
        let g = adj.g[k].as_mut_slice();
        small::gemv_tr_fixed::<N>(fu, &w, g);
        if k >= 1 {
            p.domain
                .add_project_transpose(adj.gv[k - 1].as_slice(), &mut rho, ubar);
        }
        a.add_jacobian_transpose_product_fixed::<N>(t.xs[k].as_slice(), ubar, &mut rho);
        ok &= rho.iter().chain(g.iter()).all(|v| v.is_finite());
        adj.rho[k].as_mut_slice().copy_from_slice(&rho);
        w = rho;
    }
    ok
}

/// [`run_linear_lean`] without the closed loop, the whole step in registers: ρ_k =
/// Φ_xᵀρ_{k+1} + Π_xᵀg_k, then per axis i of μ ūᵢ = Φ_u[:, i]ᵀρ_{k+1} + (Π_uᵀg_k)ᵢ and, unless μᵢ saturates
/// at x_k, ρ_k += (−ūᵢ)K_i — the additions of [`run_linear_lean`] in its order (a domain holds
/// each state and control at most once, so each entry of ρ_k and ū gets at most one projected
/// term, and the order among entries does not matter), identical bits, without storing ū and
/// the projected ρ_k and reading them back on the chain from ρ_{k+1} to ρ_k.
#[inline(always)]
fn run_linear_registers<const N: usize>(
    adj: &mut Adjoint,
    p: &Problem,
    ls: &LinearStep,
    a: &AffinePolicy,
    t: &Traj,
) -> bool {
    // The component that projects state j and control i (usize::MAX: none).
    let mut state_of = [usize::MAX; N];
    let mut control_of = [usize::MAX; small::MAX_FIXED];
    for (c, comp) in p.domain.components().iter().enumerate() {
        match *comp {
            Component::State(j) => state_of[j] = c,
            Component::Control(i) => control_of[i] = c,
        }
    }
    let (phi_x, phi_u, k_rows) = (ls.phi_x(), ls.phi_u(), a.gain_rows());
    let fu = adj.fu.as_slice();
    let mut w: [f64; N] = adj.rho[p.h].as_slice().try_into().expect("length N");
    let mut ok = true;
    let nu = p.nu;
    let lanes = adj.lanes.rows::<N>();
    for k in (0..p.h).rev() {
        let mut rho = [0.0; N];
        let g = adj.g[k].as_mut_slice();
        // Φ_xᵀρ_{k+1}, f_uᵀρ_{k+1} and Φ_uᵀρ_{k+1}: in one lane-parallel pass when they fit
        // (the same sums in the same order as the products one by one).
        let s = lanes.map(|m| small::lanes_tr::<N>(m, &w));
        match &s {
            Some(s) => {
                rho.copy_from_slice(&s[..N]);
                g.copy_from_slice(&s[N..N + nu]);
            }
            None => {
                small::gemv_tr_fixed::<N>(phi_x, &w, &mut rho);
                small::gemv_tr_fixed::<N>(fu, &w, g);
            }
        }
        let gv = (k >= 1).then(|| adj.gv[k - 1].as_slice());
        if let Some(gv) = gv {
            for (r, &c) in rho.iter_mut().zip(&state_of) {
                if c != usize::MAX {
                    *r += gv[c];
                }
            }
        }
        let x = t.xs[k].as_slice();
        for (i, (col, k_row)) in phi_u
            .chunks_exact(N)
            .zip(k_rows.chunks_exact(N))
            .enumerate()
        {
            let mut ub = match &s {
                Some(s) => s[N + nu + i],
                None => small::dot_n(col.try_into().expect("length N"), &w),
            };
            if let Some(gv) = gv {
                if control_of[i] != usize::MAX {
                    ub += gv[control_of[i]];
                }
            }
            // μ unsaturated on every axis at x_k, as the rollout found it with the same
            // arithmetic (`Traj::unsaturated`): no axis saturates, and the test is skipped
            // (adjoint 0.87×, alternated in one process on the cart).
            if ub != 0.0 && (t.unsaturated[k] || !a.saturated::<N>(i, k_row, x)) {
                let k_row: &[f64; N] = k_row.try_into().expect("length N");
                for r in 0..N {
                    rho[r] += -ub * k_row[r];
                }
            }
        }
        ok &= rho.iter().chain(g.iter()).all(|v| v.is_finite());
        adj.rho[k].as_mut_slice().copy_from_slice(&rho);
        w = rho;
    }
    ok
}
